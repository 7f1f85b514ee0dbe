// The Azure Kinect depth camera, rendered: a scene of capsules (body segments, chair, shelf
// frame) and planes (floor, wall) ray-cast per pixel, with the sensor's artefacts: noise that
// grows with distance, no reading (0) outside the operating range, at depth edges and at
// random, and flying pixels between foreground and background. Values are Z along the optical
// axis in millimetres (uint16), as the Azure Kinect ROS driver publishes them.
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "reachcast/core/enum_names.h"
#include "reachcast/core/samples.h"
#include "reachcast/sim/body.h"
#include "reachcast/sim/lab.h"
#include "reachcast/sim/rng.h"

namespace reachcast::sim {

// NFOV unbinned: 640 x 576, 0.5-3.86 m; NFOV 2x2 binned: 320 x 288, 0.5-5.46 m; both 75 x 65 deg.
enum class DepthMode { kNfovUnbinned, kNfovBinned };
inline constexpr EnumNames<DepthMode, 2> kDepthModeNames{
    {{DepthMode::kNfovUnbinned, "nfov_unbinned"}, {DepthMode::kNfovBinned, "nfov_binned"}}};
std::string DepthModeToString(DepthMode m);
std::optional<DepthMode> DepthModeFromString(const std::string& s);

struct PinholeCamera {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  double min_range = 0, max_range = 0;  // metres along the optical axis
  static PinholeCamera FromFov(int width, int height, double hfov_deg, double vfov_deg);
  static PinholeCamera Depth(DepthMode mode);
  static PinholeCamera Colour();  // 1280 x 720, 90 x 59 deg
  CameraIntrinsics Intrinsics(TimeNs stamp, const std::string& frame_id) const;
};

struct Capsule {  // a == b is a sphere
  Eigen::Vector3d a, b;
  double r = 0;
};

struct DepthArtefacts {
  double noise_mm_at_0 = 0.8;  // SD = noise_mm_at_0 + noise_mm_per_m2 * Z^2
  double noise_mm_per_m2 = 1.2;
  double edge_jump_m = 0.04;     // a neighbour this much farther or nearer makes an edge pixel
  double edge_invalid_p = 0.35;  // an edge pixel reads 0 with this probability
  double edge_flying_p = 0.20;   // or lies between the two surfaces with this one
  double random_invalid_p = 0.001;
};

std::vector<Capsule> StaticScene(const Participant& p, const Lab& lab);
std::vector<Capsule> BodyCapsules(const Participant& p, const BodyState& b);
// Right upper arm, forearm and hand only (occluders for the face).
std::vector<Capsule> RightArmCapsules(const Participant& p, const BodyState& b);

// Distance along a unit ray from the origin to a capsule, or a negative number for a miss.
double RayCapsule(const Eigen::Vector3d& rd, const Capsule& c);

class DepthRenderer {
 public:
  DepthRenderer(const PinholeCamera& camera, const Lab& lab, const DepthArtefacts& artefacts, uint64_t seed);
  // The parts of the scene that do not move during a set.
  void SetStaticScene(const std::vector<Capsule>& world_capsules);
  // Renders the moving capsules over the static scene and applies the sensor's artefacts.
  void Render(const std::vector<Capsule>& world_capsules, TimeNs stamp, DepthFrame* out);
  // Noise-free Z (metres, +inf = nothing) of the last Render.
  const std::vector<float>& clean_z() const { return z_; }
  const PinholeCamera& camera() const { return cam_; }
  // World point -> camera frame.
  Eigen::Vector3d ToCamera(const Eigen::Vector3d& w) const { return rot_ * (w - origin_); }

 private:
  void Raster(const Capsule& camera_capsule, std::vector<float>* z) const;
  PinholeCamera cam_;
  DepthArtefacts art_;
  Eigen::Matrix3d rot_;
  Eigen::Vector3d origin_;
  std::vector<Eigen::Vector3f> rays_;  // unit ray per pixel, camera frame
  std::vector<float> background_, z_;
  std::vector<float> normals_;  // N(0,1) table
  std::vector<float> uniforms_;
  Rng rng_;
};

}  // namespace reachcast::sim
