// The face mesh stream as MediaPipe Face Mesh would report it from the colour camera: the 468
// vertices of MediaPipe's canonical face (shipped in the npm package @mediapipe/face_mesh,
// Apache-2.0), scaled to the participant, posed by the head, projected to normalised image
// coordinates, with landmark jitter and missed detections (head turned far, arm in front of
// the face, or at random).
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "reachcast/core/samples.h"
#include "reachcast/sim/body.h"
#include "reachcast/sim/depth_renderer.h"
#include "reachcast/sim/lab.h"
#include "reachcast/sim/rng.h"

namespace reachcast::sim {

// Canonical face: vertex i is landmark i, centimetres, in the model's frame (x to the face's
// left, i.e. image right when facing the camera; y up; z out of the face towards the viewer).
struct FaceGeometry {
  std::vector<Eigen::Vector3d> vertices_cm;
  std::string source;
};

// The folder of the installed npm package: $REACHCAST_MEDIAPIPE_DIR, else an installation's
// share/reachcast/mediapipe/face_mesh (core/install_paths.h), else the path the build was
// configured with (third_party/mediapipe/node_modules/@mediapipe/face_mesh).
std::string DefaultMediaPipeDir();
// Reads geometry_pipeline_metadata_landmarks.binarypb out of
// face_mesh_solution_packed_assets.data, at the byte range that the package's
// face_mesh_solution_packed_assets_loader.js lists. InputError names what is missing.
FaceGeometry LoadMediaPipeFaceGeometry(const std::string& package_dir);
// Parses the GeometryPipelineMetadata protobuf (canonical_mesh = 1, vertex_buffer = 3,
// 5 floats x, y, z, u, v per vertex).
FaceGeometry ParseFaceGeometryProto(const std::string& bytes, const std::string& source);

struct FaceOptions {
  double jitter_px = 1.0;        // per landmark, SD (colour pixels)
  double frame_jitter_px = 0.5;  // common to all landmarks of a frame
  double max_yaw_deg = 50.0;     // beyond this, relative to the camera, no detection
  double max_pitch_deg = 40.0;
  double occluded_miss_fraction = 0.3;  // more landmarks than this behind the arm: no detection
  double random_miss_p = 0.005;
};

class FaceMeshModel {
 public:
  FaceMeshModel(const FaceGeometry& geometry, const PinholeCamera& colour, const Lab& lab, const FaceOptions& options,
                uint64_t seed);
  // Landmarks in the world frame, metres.
  void LandmarksWorld(const Participant& p, const BodyState& b, std::vector<Eigen::Vector3d>* out) const;
  // One frame of the stream. *occluded, if given, receives the fraction of landmarks hidden by the arm.
  FaceMesh Observe(const Participant& p, const BodyState& b, TimeNs stamp, double* occluded = nullptr);
  // World point -> colour camera frame.
  Eigen::Vector3d ToCamera(const Eigen::Vector3d& w) const { return rot_ * (w - origin_); }

 private:
  FaceGeometry geometry_;
  PinholeCamera cam_;
  FaceOptions options_;
  Eigen::Matrix3d rot_;
  Eigen::Vector3d origin_;
  Rng rng_;
  std::vector<Eigen::Vector3d> scratch_;
};

}  // namespace reachcast::sim
