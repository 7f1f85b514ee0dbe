// The depth camera rendered (depth_renderer.h): capsules and planes ray-cast per pixel, with the
// Azure Kinect's noise, range limits and invalid pixels.
#include "reachcast/sim/depth_renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace reachcast::sim {

namespace {
constexpr size_t kNormalTable = 1 << 20;
constexpr size_t kUniformTable = 1 << 16;
constexpr float kInf = std::numeric_limits<float>::infinity();
}  // namespace

std::string DepthModeToString(DepthMode m) { return std::string(NameOf(kDepthModeNames, m)); }
std::optional<DepthMode> DepthModeFromString(const std::string& s) { return FindName(kDepthModeNames, s); }

PinholeCamera PinholeCamera::FromFov(int width, int height, double hfov_deg, double vfov_deg) {
  PinholeCamera c;
  c.width = width;
  c.height = height;
  c.fx = 0.5 * width / std::tan(0.5 * hfov_deg * M_PI / 180.0);
  c.fy = 0.5 * height / std::tan(0.5 * vfov_deg * M_PI / 180.0);
  c.cx = 0.5 * width - 0.5;
  c.cy = 0.5 * height - 0.5;
  return c;
}

PinholeCamera PinholeCamera::Depth(DepthMode mode) {
  PinholeCamera c = mode == DepthMode::kNfovUnbinned ? FromFov(640, 576, 75, 65) : FromFov(320, 288, 75, 65);
  c.min_range = 0.5;
  c.max_range = mode == DepthMode::kNfovUnbinned ? 3.86 : 5.46;
  return c;
}

PinholeCamera PinholeCamera::Colour() {
  PinholeCamera c = FromFov(1280, 720, 90, 59);
  c.min_range = 0.0;
  c.max_range = 100.0;
  return c;
}

CameraIntrinsics PinholeCamera::Intrinsics(TimeNs stamp, const std::string& frame_id) const {
  CameraIntrinsics i;
  i.stamp = stamp;
  i.frame_id = frame_id;
  i.width = width;
  i.height = height;
  i.fx = fx;
  i.fy = fy;
  i.cx = cx;
  i.cy = cy;
  return i;
}

std::vector<Capsule> StaticScene(const Participant& p, const Lab& lab) {
  std::vector<Capsule> c;
  // Legs and feet.
  c.push_back({p.hip_right, p.knee_right, 0.075 * p.girth});
  c.push_back({p.hip_left, p.knee_left, 0.075 * p.girth});
  c.push_back({p.knee_right, p.ankle_right, 0.05 * p.girth});
  c.push_back({p.knee_left, p.ankle_left, 0.05 * p.girth});
  c.push_back({p.ankle_right, p.ankle_right + Eigen::Vector3d(0, 0.20, -0.02), 0.04});
  c.push_back({p.ankle_left, p.ankle_left + Eigen::Vector3d(0, 0.20, -0.02), 0.04});
  // Chair: seat front edge, backrest posts and top rail, legs.
  const double seat = lab.seat_height;
  c.push_back({{-0.22, 0.20, seat - 0.03}, {0.22, 0.20, seat - 0.03}, 0.03});
  c.push_back({{-0.20, -0.24, seat}, {-0.20, -0.26, seat + 0.50}, 0.025});
  c.push_back({{0.20, -0.24, seat}, {0.20, -0.26, seat + 0.50}, 0.025});
  c.push_back({{-0.20, -0.26, seat + 0.50}, {0.20, -0.26, seat + 0.50}, 0.03});
  for (double x : {-0.21, 0.21}) {
    c.push_back({{x, 0.20, seat - 0.05}, {x, 0.20, 0.02}, 0.02});
    c.push_back({{x, -0.22, seat - 0.05}, {x, -0.22, 0.02}, 0.02});
  }
  // Open shelf: front frame of posts and rails (no back panel, so the camera sees through).
  const double half_w = 1.5 * lab.shelf_cell_w;
  const double z0 = lab.shelf_row_z[2] - 0.5 * lab.shelf_cell_h, z1 = lab.shelf_row_z[0] + 0.5 * lab.shelf_cell_h;
  const double y = lab.shelf_front_y;
  for (double x : {-half_w, -0.5 * lab.shelf_cell_w, 0.5 * lab.shelf_cell_w, half_w}) {
    c.push_back({{x, y, z0}, {x, y, z1}, x == half_w || x == -half_w ? 0.010 : 0.007});
  }
  for (int k = 0; k <= 3; ++k) {
    const double z = z0 + k * lab.shelf_cell_h;
    c.push_back({{-half_w, y, z}, {half_w, y, z}, 0.008});
  }
  // Shelf legs down to the floor.
  c.push_back({{-half_w, y, z0}, {-half_w, y, 0.0}, 0.015});
  c.push_back({{half_w, y, z0}, {half_w, y, 0.0}, 0.015});
  return c;
}

std::vector<Capsule> RightArmCapsules(const Participant& p, const BodyState& b) {
  const double g = p.girth;
  return {{b.shoulder, b.elbow, 0.045 * g}, {b.elbow, b.wrist, 0.035 * g}, {b.wrist, b.hand_tip, 0.03 * g}};
}

std::vector<Capsule> BodyCapsules(const Participant& p, const BodyState& b) {
  std::vector<Capsule> c;
  const Eigen::Vector3d& l = b.lean;
  const double hip_z = p.hip_right.z();
  const double sh_z = p.shoulder_right.z();
  const double sh_y = p.shoulder_right.y();
  const double g = p.girth;
  // Where the participant sits on the chair (the hips' midpoint; 0 in the tidy study).
  const double mx = 0.5 * (p.hip_right.x() + p.hip_left.x()), my = 0.5 * (p.hip_right.y() + p.hip_left.y());
  const double mxs = 0.5 * (p.shoulder_right.x() + p.shoulder_left.x());
  // Pelvis and trunk (two capsules side by side make a broad torso).
  c.push_back({p.hip_left + Eigen::Vector3d(0, -0.02, 0.03), p.hip_right + Eigen::Vector3d(0, -0.02, 0.03), 0.11 * g});
  for (double x : {-0.075, 0.075}) {
    c.push_back(
        {{x + mx, -0.02 + my, hip_z + 0.06}, Eigen::Vector3d(x * 1.1 + mxs, sh_y - 0.01, sh_z - 0.07) + l, 0.105 * g});
  }
  c.push_back({p.shoulder_left + l, p.shoulder_right + l, 0.06 * g});
  c.push_back({p.neck_base + l, b.head_centre - Eigen::Vector3d(0, 0.01, 0.06), 0.05});
  // Head: a sphere slightly forward of the rotation centre.
  const Eigen::Vector3d head = b.head_centre + b.head * Eigen::Vector3d(0, 0.012, 0);
  c.push_back({head, head, p.head_radius});
  for (const Capsule& a : RightArmCapsules(p, b)) c.push_back(a);
  // Left arm at rest, the hand on the left knee.
  const Eigen::Vector3d ls = p.shoulder_left + l;
  const Eigen::Vector3d lw = p.knee_left + Eigen::Vector3d(0, -0.45 * p.hand - 0.03, 0.085);
  Eigen::Vector3d w = lw;
  const Eigen::Vector3d le = SolveElbow(ls, &w, p.upper_arm, p.forearm, 0.3);
  Eigen::Vector3d le_mirror = le;
  le_mirror.x() = ls.x() - (le.x() - ls.x());  // elbow out to the left side
  c.push_back({ls, le_mirror, 0.045 * g});
  c.push_back({le_mirror, w, 0.035 * g});
  c.push_back({w, w + Eigen::Vector3d(0, 0.8 * p.hand, -0.02), 0.03 * g});
  return c;
}

double RayCapsule(const Eigen::Vector3d& rd, const Capsule& cap) {
  const Eigen::Vector3d ba = cap.b - cap.a;
  const Eigen::Vector3d oa = -cap.a;
  const double baba = ba.dot(ba), bard = ba.dot(rd), baoa = ba.dot(oa), rdoa = rd.dot(oa), oaoa = oa.dot(oa);
  const double r2 = cap.r * cap.r;
  if (baba < 1e-12) {  // sphere
    const double b = rd.dot(oa), c = oaoa - r2, h = b * b - c;
    return h < 0 ? -1.0 : -b - std::sqrt(h);
  }
  const double a = baba - bard * bard;
  double b = baba * rdoa - baoa * bard;
  double c = baba * oaoa - baoa * baoa - r2 * baba;
  double h = b * b - a * c;
  if (h >= 0.0) {
    const double t = (-b - std::sqrt(h)) / a;
    const double yy = baoa + t * bard;
    if (yy > 0.0 && yy < baba) return t;
    const Eigen::Vector3d oc = yy <= 0.0 ? oa : Eigen::Vector3d(-cap.b);
    b = rd.dot(oc);
    c = oc.dot(oc) - r2;
    h = b * b - c;
    if (h > 0.0) return -b - std::sqrt(h);
  }
  return -1.0;
}

DepthRenderer::DepthRenderer(const PinholeCamera& camera, const Lab& lab, const DepthArtefacts& artefacts,
                             uint64_t seed)
    : cam_(camera), art_(artefacts), rng_(seed) {
  rot_ = lab.CameraFromWorld();
  origin_ = lab.camera_position;
  rays_.resize(static_cast<size_t>(cam_.width) * cam_.height);
  for (int v = 0; v < cam_.height; ++v) {
    for (int u = 0; u < cam_.width; ++u) {
      Eigen::Vector3f d(static_cast<float>((u - cam_.cx) / cam_.fx), static_cast<float>((v - cam_.cy) / cam_.fy), 1.f);
      rays_[static_cast<size_t>(v) * cam_.width + u] = d.normalized();
    }
  }
  // Tables padded by one image row so that a row never wraps around their end.
  normals_.resize(kNormalTable + static_cast<size_t>(cam_.width));
  for (size_t i = 0; i < kNormalTable; ++i) normals_[i] = static_cast<float>(rng_.Normal());
  std::copy(normals_.begin(), normals_.begin() + cam_.width, normals_.begin() + kNormalTable);
  uniforms_.resize(kUniformTable + static_cast<size_t>(cam_.width));
  for (size_t i = 0; i < kUniformTable; ++i) uniforms_[i] = static_cast<float>(rng_.Uniform());
  std::copy(uniforms_.begin(), uniforms_.begin() + cam_.width, uniforms_.begin() + kUniformTable);
  background_.assign(rays_.size(), kInf);
}

void DepthRenderer::SetStaticScene(const std::vector<Capsule>& world_capsules) {
  // Planes: the floor (z = 0) and the wall behind the participant (y = -1.2 m).
  const Eigen::Matrix3d to_world = rot_.transpose();
  for (size_t i = 0; i < rays_.size(); ++i) {
    const Eigen::Vector3d dw = to_world * rays_[i].cast<double>();
    double t = kInf;
    if (dw.z() < -1e-9) t = std::min(t, -origin_.z() / dw.z());
    if (dw.y() < -1e-9) t = std::min(t, (-1.2 - origin_.y()) / dw.y());
    background_[i] = std::isfinite(t) ? static_cast<float>(t * rays_[i].z()) : kInf;
  }
  for (const Capsule& c : world_capsules) Raster({ToCamera(c.a), ToCamera(c.b), c.r}, &background_);
}

void DepthRenderer::Raster(const Capsule& c, std::vector<float>* z) const {
  int u0 = 0, u1 = cam_.width - 1, v0 = 0, v1 = cam_.height - 1;
  const double zmin = std::min(c.a.z(), c.b.z()) - c.r;
  if (std::max(c.a.z(), c.b.z()) + c.r <= 0.0) return;  // behind the camera
  if (zmin > 0.05) {
    double umin = 1e9, umax = -1e9, vmin = 1e9, vmax = -1e9;
    for (const Eigen::Vector3d* p : {&c.a, &c.b}) {
      const double u = cam_.fx * p->x() / p->z() + cam_.cx, v = cam_.fy * p->y() / p->z() + cam_.cy;
      umin = std::min(umin, u);
      umax = std::max(umax, u);
      vmin = std::min(vmin, v);
      vmax = std::max(vmax, v);
    }
    const double pad_u = 1.25 * c.r * cam_.fx / zmin + 2.0, pad_v = 1.25 * c.r * cam_.fy / zmin + 2.0;
    u0 = std::max(u0, static_cast<int>(std::floor(umin - pad_u)));
    u1 = std::min(u1, static_cast<int>(std::ceil(umax + pad_u)));
    v0 = std::max(v0, static_cast<int>(std::floor(vmin - pad_v)));
    v1 = std::min(v1, static_cast<int>(std::ceil(vmax + pad_v)));
  }
  // The ray-capsule test of RayCapsule, specialised: float, with everything that does not
  // depend on the pixel computed once per capsule.
  const Eigen::Vector3f a = c.a.cast<float>(), b = c.b.cast<float>();
  const Eigen::Vector3f ba = b - a, oa = -a, ob = -b;
  const float baba = ba.dot(ba), baoa = ba.dot(oa), oaoa = oa.dot(oa), obob = ob.dot(ob);
  const float r2 = static_cast<float>(c.r * c.r);
  const bool sphere = baba < 1e-12f;
  const float cc = baba * oaoa - baoa * baoa - r2 * baba;
  for (int v = v0; v <= v1; ++v) {
    const size_t row = static_cast<size_t>(v) * cam_.width;
    for (int u = u0; u <= u1; ++u) {
      const size_t i = row + u;
      const Eigen::Vector3f& rd = rays_[i];
      const float rdoa = rd.dot(oa);
      float t = -1.f;
      if (sphere) {
        const float h = rdoa * rdoa - (oaoa - r2);
        if (h >= 0.f) t = -rdoa - std::sqrt(h);
      } else {
        const float bard = ba.dot(rd);
        const float aa = baba - bard * bard;
        const float bb = baba * rdoa - baoa * bard;
        const float h = bb * bb - aa * cc;
        if (h < 0.f) continue;
        t = (-bb - std::sqrt(h)) / aa;
        const float y = baoa + t * bard;
        if (!(y > 0.f && y < baba)) {  // the end caps
          const bool at_a = y <= 0.f;
          const float b2 = at_a ? rdoa : rd.dot(ob);
          const float h2 = b2 * b2 - ((at_a ? oaoa : obob) - r2);
          t = h2 > 0.f ? -b2 - std::sqrt(h2) : -1.f;
        }
      }
      if (t <= 0.f) continue;
      const float depth = t * rd.z();
      if (depth < (*z)[i]) (*z)[i] = depth;
    }
  }
}

void DepthRenderer::Render(const std::vector<Capsule>& world_capsules, TimeNs stamp, DepthFrame* out) {
  z_ = background_;
  for (const Capsule& c : world_capsules) Raster({ToCamera(c.a), ToCamera(c.b), c.r}, &z_);
  out->stamp = stamp;
  out->frame_id = "depth_camera_link";
  out->width = cam_.width;
  out->height = cam_.height;
  out->depth_mm.assign(z_.size(), 0);
  const int w = cam_.width, h = cam_.height;
  const float lo = static_cast<float>(cam_.min_range), hi = static_cast<float>(cam_.max_range);
  const float a0 = static_cast<float>(art_.noise_mm_at_0), a2 = static_cast<float>(art_.noise_mm_per_m2);
  const float jump_t = static_cast<float>(art_.edge_jump_m);
  const float p_inv = static_cast<float>(art_.edge_invalid_p), p_fly = static_cast<float>(art_.edge_flying_p);
  const float p_keep = 1.0f - static_cast<float>(art_.random_invalid_p);
  auto to_mm = [&](float z, float n) {
    const float mm = z * 1000.f + (a0 + a2 * z * z) * n;
    return static_cast<uint16_t>(std::clamp(mm + 0.5f, 1.0f, 65535.0f));  // round half up
  };
  for (int v = 0; v < h; ++v) {
    const size_t noff = rng_.Bits() & (kNormalTable - 1);
    const size_t uoff = rng_.Bits() & (kUniformTable - 1);
    const float* row = z_.data() + static_cast<size_t>(v) * w;
    const float* below = v + 1 < h ? row + w : row;
    uint16_t* dst = out->depth_mm.data() + static_cast<size_t>(v) * w;
    // Pass 1, branch-free: range gate and distance-dependent noise.
    const float* nrow = normals_.data() + noff;
    const float* urow = uniforms_.data() + uoff;
    for (int u = 0; u < w; ++u) {
      const float z = row[u];
      const bool valid = z >= lo && z <= hi;
      dst[u] = valid ? to_mm(z, nrow[u]) : 0;
    }
    // Pass 2, sparse: depth edges (no reading, or a flying pixel between the two surfaces)
    // and random dropouts.
    for (int u = 0; u < w; ++u) {
      if (dst[u] == 0) continue;
      const float z = row[u];
      const float zr = u + 1 < w ? row[u + 1] : z, zb = below[u];
      const float jr = std::abs(zr - z), jb = std::abs(zb - z);
      const float ur = urow[u];
      if (!(jr > jump_t || jb > jump_t)) {
        if (ur > p_keep) dst[u] = 0;
        continue;
      }
      if (ur < p_inv) {
        dst[u] = 0;
        continue;
      }
      const float nb = jb > jr ? zb : zr;
      if (ur < p_inv + p_fly && std::isfinite(nb)) {
        const float zf = z + (nb - z) * ((ur - p_inv) / p_fly);
        dst[u] = to_mm(zf, nrow[u]);
      }
    }
  }
}

}  // namespace reachcast::sim
