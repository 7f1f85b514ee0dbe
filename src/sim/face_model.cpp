// The face mesh stream (face_model.h): MediaPipe's canonical face posed by the head, projected
// and with the tracker's noise and dropouts.
#include "reachcast/sim/face_model.h"
#include "reachcast/core/install_paths.h"

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "reachcast/core/error.h"

#ifndef REACHCAST_MEDIAPIPE_DIR
#define REACHCAST_MEDIAPIPE_DIR ""
#endif

namespace reachcast::sim {
namespace {

constexpr const char* kGeometryFile = "geometry_pipeline_metadata_landmarks.binarypb";

// Minimal protobuf wire-format reader: just what GeometryPipelineMetadata needs.
struct Wire {
  const std::string& b;
  size_t i = 0;
  const std::string& src;
  uint64_t Varint() {
    uint64_t r = 0;
    for (int s = 0; s < 64; s += 7) {
      if (i >= b.size()) throw InputError(src, "protobuf", "varint", "truncated face geometry");
      const uint8_t c = static_cast<uint8_t>(b[i++]);
      r |= static_cast<uint64_t>(c & 0x7F) << s;
      if (c < 0x80) return r;
    }
    throw InputError(src, "protobuf", "varint", "malformed face geometry");
  }
  std::string Bytes(size_t n) {
    if (i + n > b.size()) throw InputError(src, "protobuf", std::to_string(n), "field runs past the end");
    std::string s = b.substr(i, n);
    i += n;
    return s;
  }
  void Skip(int wire_type) {
    switch (wire_type) {
      case 0: Varint(); break;
      case 1: Bytes(8); break;
      case 2: Bytes(Varint()); break;
      case 5: Bytes(4); break;
      default: throw InputError(src, "protobuf", std::to_string(wire_type), "unsupported wire type");
    }
  }
};

float ToFloat(const std::string& four) {
  float f;
  std::memcpy(&f, four.data(), 4);
  return f;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

std::string DefaultMediaPipeDir() {
  return DataPath("REACHCAST_MEDIAPIPE_DIR", "mediapipe/face_mesh", REACHCAST_MEDIAPIPE_DIR);
}

FaceGeometry ParseFaceGeometryProto(const std::string& bytes, const std::string& source) {
  Wire top{bytes, 0, source};
  std::string mesh;
  while (top.i < bytes.size()) {
    const uint64_t key = top.Varint();
    if ((key >> 3) == 1 && (key & 7) == 2) {
      mesh = top.Bytes(top.Varint());
    } else {
      top.Skip(static_cast<int>(key & 7));
    }
  }
  if (mesh.empty()) throw InputError(source, "canonical_mesh", "", "missing in the face geometry");
  Wire m{mesh, 0, source};
  std::vector<float> buf;
  uint64_t vertex_type = 0;
  while (m.i < mesh.size()) {
    const uint64_t key = m.Varint();
    const uint64_t field = key >> 3, wt = key & 7;
    if (field == 1 && wt == 0) {
      vertex_type = m.Varint();
    } else if (field == 3 && wt == 5) {
      buf.push_back(ToFloat(m.Bytes(4)));
    } else if (field == 3 && wt == 2) {  // packed
      const std::string packed = m.Bytes(m.Varint());
      for (size_t k = 0; k + 4 <= packed.size(); k += 4) buf.push_back(ToFloat(packed.substr(k, 4)));
    } else {
      m.Skip(static_cast<int>(wt));
    }
  }
  if (vertex_type != 0) {
    throw InputError(source, "canonical_mesh.vertex_type", std::to_string(vertex_type), "expected VERTEX_PT (0)");
  }
  if (buf.size() != static_cast<size_t>(kFaceLandmarks) * 5) {
    throw InputError(source, "canonical_mesh.vertex_buffer", std::to_string(buf.size()),
                     "expected 468 vertices x 5 floats = 2340");
  }
  FaceGeometry g;
  g.source = source;
  for (int i = 0; i < kFaceLandmarks; ++i) g.vertices_cm.emplace_back(buf[5 * i], buf[5 * i + 1], buf[5 * i + 2]);
  return g;
}

FaceGeometry LoadMediaPipeFaceGeometry(const std::string& package_dir) {
  namespace fs = std::filesystem;
  const std::string loader = (fs::path(package_dir) / "face_mesh_solution_packed_assets_loader.js").string();
  const std::string data = (fs::path(package_dir) / "face_mesh_solution_packed_assets.data").string();
  const std::string hint =
      "; the setup step installs the npm package @mediapipe/face_mesh (scripts/setup.sh, or "
      "'npm ci --prefix third_party/mediapipe'), or point REACHCAST_MEDIAPIPE_DIR or --mediapipe-dir at it";
  if (!fs::exists(loader)) throw InputError(loader, "file", "missing", "MediaPipe face mesh package not found" + hint);
  if (!fs::exists(data)) throw InputError(data, "file", "missing", "MediaPipe face mesh package not found" + hint);
  const std::string js = ReadAll(loader);
  const std::regex entry(std::string("\"filename\"\\s*:\\s*\"[^\"]*") + kGeometryFile +
                         "\"\\s*,\\s*\"start\"\\s*:\\s*([0-9]+)\\s*,\\s*\"end\"\\s*:\\s*([0-9]+)");
  std::smatch match;
  if (!std::regex_search(js, match, entry)) {
    throw InputError(loader, "files", kGeometryFile, "not listed in the package's asset loader");
  }
  const size_t start = std::stoull(match[1]), end = std::stoull(match[2]);
  std::ifstream in(data, std::ios::binary);
  in.seekg(0, std::ios::end);
  const size_t size = static_cast<size_t>(in.tellg());
  if (end <= start || end > size) {
    throw InputError(data, kGeometryFile, std::to_string(start) + ".." + std::to_string(end),
                     "byte range outside the file (" + std::to_string(size) + " bytes)");
  }
  std::string bytes(end - start, '\0');
  in.seekg(static_cast<std::streamoff>(start));
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return ParseFaceGeometryProto(bytes, data + ":" + kGeometryFile);
}

FaceMeshModel::FaceMeshModel(const FaceGeometry& geometry, const PinholeCamera& colour, const Lab& lab,
                             const FaceOptions& options, uint64_t seed)
    : geometry_(geometry), cam_(colour), options_(options), rng_(seed) {
  rot_ = lab.CameraFromWorld();
  origin_ = lab.camera_position;
}

void FaceMeshModel::LandmarksWorld(const Participant& p, const BodyState& b, std::vector<Eigen::Vector3d>* out) const {
  // Model axes in the head-neutral world frame: model x = the face's left = world -x,
  // model y = up = world z, model z = out of the face = world y (forward).
  Eigen::Matrix3d m;
  m << -1, 0, 0, 0, 0, 1, 0, 1, 0;
  const Eigen::Matrix3d r = b.head * m * (0.01 * p.face_scale);
  out->resize(geometry_.vertices_cm.size());
  for (size_t i = 0; i < geometry_.vertices_cm.size(); ++i) (*out)[i] = b.head_centre + r * geometry_.vertices_cm[i];
}

FaceMesh FaceMeshModel::Observe(const Participant& p, const BodyState& b, TimeNs stamp, double* occluded) {
  FaceMesh mesh;
  mesh.stamp = stamp;
  LandmarksWorld(p, b, &scratch_);
  // Face direction relative to the line of sight.
  const Eigen::Vector3d centre_c = ToCamera(b.head_centre);
  const Eigen::Vector3d facing_c = rot_ * (b.head * Eigen::Vector3d(0, 1, 0));
  const Eigen::Vector3d to_cam = -centre_c.normalized();
  // Face turned away from the line of sight, horizontally and vertically (camera frame).
  const double yaw =
      std::remainder(std::atan2(facing_c.x(), facing_c.z()) - std::atan2(to_cam.x(), to_cam.z()), 2.0 * M_PI);
  const double pitch = std::asin(std::clamp(facing_c.y(), -1.0, 1.0)) - std::asin(std::clamp(to_cam.y(), -1.0, 1.0));
  // The arm in front of the face: landmarks whose line of sight hits an arm segment first.
  std::vector<Capsule> arm = RightArmCapsules(p, b);
  for (Capsule& c : arm) c = {ToCamera(c.a), ToCamera(c.b), c.r};
  int hidden = 0;
  for (const Eigen::Vector3d& w : scratch_) {
    const Eigen::Vector3d pc = ToCamera(w);
    const double dist = pc.norm();
    const Eigen::Vector3d rd = pc / dist;
    for (const Capsule& c : arm) {
      const double t = RayCapsule(rd, c);
      if (t > 0 && t < dist) {
        ++hidden;
        break;
      }
    }
  }
  const double frac = static_cast<double>(hidden) / static_cast<double>(scratch_.size());
  if (occluded) *occluded = frac;
  const double u = rng_.Uniform();
  if (frac > options_.occluded_miss_fraction || std::abs(yaw) > options_.max_yaw_deg * M_PI / 180.0 ||
      std::abs(pitch) > options_.max_pitch_deg * M_PI / 180.0 || u < options_.random_miss_p || centre_c.z() <= 0.1) {
    return mesh;  // no face found: an empty cloud
  }
  const double jx = rng_.Normal(0, options_.frame_jitter_px), jy = rng_.Normal(0, options_.frame_jitter_px);
  mesh.xyz.resize(scratch_.size() * 3);
  for (size_t i = 0; i < scratch_.size(); ++i) {
    const Eigen::Vector3d pc = ToCamera(scratch_[i]);
    const double px = cam_.fx * pc.x() / pc.z() + cam_.cx + jx + rng_.Normal(0, options_.jitter_px);
    const double py = cam_.fy * pc.y() / pc.z() + cam_.cy + jy + rng_.Normal(0, options_.jitter_px);
    // MediaPipe: z is depth relative to the head centre, smaller = closer, on the scale of x.
    const double pz = (pc.z() - centre_c.z()) * cam_.fx / centre_c.z() + rng_.Normal(0, options_.jitter_px);
    mesh.xyz[3 * i] = static_cast<float>((px + 0.5) / cam_.width);
    mesh.xyz[3 * i + 1] = static_cast<float>((py + 0.5) / cam_.height);
    mesh.xyz[3 * i + 2] = static_cast<float>(pz / cam_.width);
  }
  return mesh;
}

}  // namespace reachcast::sim
