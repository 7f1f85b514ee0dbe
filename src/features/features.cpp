// The paper's features (features.h): the face, depth and IMU rows of a motion's window, the
// one feature path that extraction and the streaming predictor both use.
#include "reachcast/features/features.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace reachcast::features {

bool FeatureOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, double v, const std::string& why) {
    if (error) *error = {f, std::to_string(v), why};
    return false;
  };
  if (window_fraction < 0 || window_fraction > 1) return fail("window_fraction", window_fraction, "must be 0..1");
  if (window_fraction == 0 && !(window_s > 0 && window_s <= 10))
    return fail("window_s", window_s, "must be in (0, 10] s");
  if (depth_width < 8 || depth_height < 8) return fail("depth_width", depth_width, "the depth image is at least 8 x 8");
  if (!(crop_width_fraction > 0.05 && crop_width_fraction <= 1)) {
    return fail("crop_width_fraction", crop_width_fraction, "must be in (0.05, 1]");
  }
  if (!(user_band_m > 0)) return fail("user_band_m", user_band_m, "must be positive");
  if (!(user_min_share > 0 && user_min_share <= 1)) return fail("user_min_share", user_min_share, "must be in (0, 1]");
  return true;
}

double WindowSeconds(const FeatureOptions& o, double motion_duration_s) {
  return o.window_fraction > 0 ? o.window_fraction * motion_duration_s : o.window_s;
}
int CameraFramesInWindow(const FeatureOptions& o, double w) {
  return std::max(1, static_cast<int>(std::floor(w * o.camera_hz + 1e-9)));
}
int ImuSamplesInWindow(const FeatureOptions& o, double w) {
  return std::max(1, static_cast<int>(std::floor(w * o.imu_hz + 1e-9)));
}

void FaceFeature(const FaceMesh& mesh, TimeNs onset, float* out) {
  if (mesh.detected()) {
    std::copy(mesh.xyz.begin(), mesh.xyz.end(), out);
  } else {
    std::fill(out, out + kFaceLandmarks * 3, 0.0f);
  }
  out[kFaceLandmarks * 3] = static_cast<float>(ToSeconds(mesh.stamp - onset));
}

void ImuFeature(const ImuSample& s, TimeNs onset, float* out) {
  for (int k = 0; k < kImuChannels; ++k) out[k] = static_cast<float>(s.channels[k]);
  out[kImuChannels] = static_cast<float>(ToSeconds(s.stamp - onset));
}

namespace {

// The depth range [lo, hi] of the user: in the central region's readings (ascending), the
// nearest layer `band` deep that holds at least `share` of them, slid on (while it starts
// within one band of there) to where it holds the most. Nearer than the person are the
// shelf's thin frame and objects they reach for (too few readings); behind them is the
// room, often more than half of the centre (its median is then the wall, not the person).
// Without such a layer: the densest layer anywhere.
bool UserLayer(std::vector<uint16_t>* centre, double band, double share, double* lo, double* hi) {
  std::vector<uint16_t>& v = *centre;
  if (v.empty()) return false;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  const size_t need = std::max<size_t>(1, static_cast<size_t>(std::ceil(share * static_cast<double>(n))));
  size_t first = n, best = n, best_count = 0, any = 0, any_count = 0;
  for (size_t i = 0, j = 0; i < n; ++i) {
    if (i > 0 && v[i] == v[i - 1]) continue;  // a window per distinct start
    if (first < n && v[i] > v[first] + band) break;
    j = std::max(j, i);
    while (j < n && v[j] <= v[i] + band) ++j;
    const size_t count = j - i;
    if (count > any_count) any = i, any_count = count;
    if (first == n && count >= need) first = i;
    if (first < n && count > best_count) best = i, best_count = count;
  }
  const size_t at = best < n ? best : any;
  *lo = v[at];
  *hi = v[at] + band;
  return true;
}

}  // namespace

std::string DepthCropRule(const FeatureOptions& o) {
  char b[128];
  std::snprintf(b, sizeof(b), "nearest layer %.2f m, %.0f %%, width %.2f", o.user_band_m, 100.0 * o.user_min_share,
                o.crop_width_fraction);
  return b;
}

CropBox FindUserCrop(const DepthFrame& f, const FeatureOptions& o) {
  CropBox box;
  box.width = std::min(f.width, std::max(1, static_cast<int>(std::lround(o.crop_width_fraction * f.width))));
  box.height = std::min(f.height, static_cast<int>(std::lround(box.width * double(o.depth_height) / o.depth_width)));
  if (box.height == f.height)
    box.width = std::min(f.width, static_cast<int>(std::lround(box.height * double(o.depth_width) / o.depth_height)));
  // The central region's readings: the person sits in front of the camera.
  std::vector<uint16_t> centre;
  for (int y = f.height / 5; y < f.height * 4 / 5; ++y) {
    for (int x = f.width / 4; x < f.width * 3 / 4; ++x) {
      if (uint16_t d = f.at(x, y)) centre.push_back(d);
    }
  }
  double cx = 0.5 * f.width, cy = 0.5 * f.height, lo = 0, hi = 0;
  if (UserLayer(&centre, o.user_band_m * 1000.0, o.user_min_share, &lo, &hi)) {
    double sx = 0, sy = 0, n = 0;
    for (int y = 0; y < f.height; ++y) {
      for (int x = 0; x < f.width; ++x) {
        const uint16_t d = f.at(x, y);
        if (d && d >= lo && d <= hi) {
          sx += x;
          sy += y;
          n += 1;
        }
      }
    }
    if (n > 0) {
      cx = sx / n;
      cy = sy / n;
      box.found = true;
    }
  }
  box.x = std::clamp(static_cast<int>(std::lround(cx - 0.5 * box.width)), 0, f.width - box.width);
  box.y = std::clamp(static_cast<int>(std::lround(cy - 0.5 * box.height)), 0, f.height - box.height);
  return box;
}

void DepthFeature(const DepthFrame& f, const CropBox& crop, TimeNs onset, const FeatureOptions& o, float* out) {
  // A frame of another size than the one the crop was found on gets its own crop.
  const CropBox box =
      crop.x + crop.width <= f.width && crop.y + crop.height <= f.height && crop.width > 0 ? crop : FindUserCrop(f, o);
  const cv::Mat mm(f.height, f.width, CV_16UC1, const_cast<uint16_t*>(f.depth_mm.data()));
  cv::Mat metres;
  mm(cv::Rect(box.x, box.y, box.width, box.height)).convertTo(metres, CV_32F, 1e-3);
  cv::Mat dst(o.depth_height, o.depth_width, CV_32F, out);
  const bool same = box.width == o.depth_width && box.height == o.depth_height;
  if (same) {
    metres.copyTo(dst);
  } else {
    cv::resize(metres, dst, dst.size(), 0, 0, cv::INTER_AREA);
  }
  out[o.depth_width * o.depth_height] = static_cast<float>(ToSeconds(f.stamp - onset));
}

WindowAssembler::WindowAssembler(const FeatureOptions& o, TimeNs onset, double window_s, bool want_depth,
                                 bool want_face, bool want_imu)
    : o_(o), onset_(onset), want_depth_(want_depth), want_face_(want_face), want_imu_(want_imu) {
  n_cam_ = CameraFramesInWindow(o, window_s);
  n_imu_ = ImuSamplesInWindow(o, window_s);
  end_ = onset + SecondsToNs(window_s);
}

namespace {
template <typename T>
void Insert(std::vector<T>* v, T&& x, size_t max) {
  auto it = std::upper_bound(v->begin(), v->end(), x.stamp, [](TimeNs t, const T& e) { return t < e.stamp; });
  if (it != v->begin() && std::prev(it)->stamp == x.stamp) return;  // duplicate
  v->insert(it, std::move(x));
  if (v->size() > max) v->pop_back();
}
}  // namespace

void WindowAssembler::AddFace(const FaceMesh& m) {
  last_face_ = std::max(last_face_, m.stamp);
  if (m.stamp < onset_) return;
  Insert(&face_, FaceMesh(m), static_cast<size_t>(n_cam_));
}
void WindowAssembler::AddDepth(const DepthFrame& f) {
  last_depth_ = std::max(last_depth_, f.stamp);
  if (!want_depth_ || f.stamp < onset_) return;
  Insert(&depth_, DepthFrame(f), static_cast<size_t>(n_cam_));
}
void WindowAssembler::AddImu(const ImuSample& s) {
  last_imu_ = std::max(last_imu_, s.stamp);
  if (s.stamp < onset_) return;
  Insert(&imu_, ImuSample(s), static_cast<size_t>(n_imu_));
}

bool WindowAssembler::Complete() const {
  const TimeNs cam_due = onset_ + SecondsToNs((n_cam_ + 0.5) / o_.camera_hz);
  const TimeNs imu_due = onset_ + SecondsToNs((n_imu_ + 0.5) / o_.imu_hz);
  const bool face = !want_face_ || static_cast<int>(face_.size()) == n_cam_ || last_face_ >= cam_due;
  const bool depth = !want_depth_ || static_cast<int>(depth_.size()) == n_cam_ || last_depth_ >= cam_due;
  const bool imu = !want_imu_ || static_cast<int>(imu_.size()) == n_imu_ || last_imu_ >= imu_due;
  return face && depth && imu;
}

namespace {
// Slots of a stream: the samples that arrived, in stamp order, with a gap (index -1) where the
// stream skipped a sample (more than 1.5 periods) and at the end when short. Each slot has
// its sample's stamp, or for a gap the stamp it was due.
struct Slot {
  int index;
  TimeNs stamp;
};
template <typename T>
std::vector<Slot> Slots(const std::vector<T>& got, int n, double hz, TimeNs onset) {
  std::vector<Slot> slots;
  slots.reserve(static_cast<size_t>(n));
  const TimeNs period = SecondsToNs(1.0 / hz);
  size_t i = 0;
  TimeNs expect = onset;  // the first sample is due within one period after onset
  for (int slot = 0; slot < n; ++slot) {
    const TimeNs limit = (slot == 0 ? expect + period : expect) + period / 2;
    if (i < got.size() && got[i].stamp < limit) {
      slots.push_back({static_cast<int>(i), got[i].stamp});
      expect = got[i].stamp + period;
      ++i;
    } else {
      slots.push_back({-1, expect});
      expect += period;
    }
  }
  return slots;
}

// Rows from slots (zero rows with the due elapsed time for gaps); returns the gaps and, in
// *settled, the slots up to the last one a sample filled.
template <typename T, typename Fill>
int Lay(const std::vector<T>& got, int n, double hz, TimeNs onset, int size, std::vector<float>* out, Fill fill,
        int* settled = nullptr) {
  out->assign(static_cast<size_t>(n) * size, 0.0f);
  int gaps = 0, last = 0;
  const std::vector<Slot> slots = Slots(got, n, hz, onset);
  for (int k = 0; k < n; ++k) {
    float* row = out->data() + static_cast<size_t>(k) * size;
    if (slots[k].index >= 0) {
      fill(got[static_cast<size_t>(slots[k].index)], row);
      last = k + 1;
    } else {
      row[size - 1] = static_cast<float>(ToSeconds(slots[k].stamp - onset));
      ++gaps;
    }
  }
  if (settled) *settled = last;
  return gaps;
}
}  // namespace

int WindowAssembler::FaceRows(std::vector<float>* out, int* gaps) const {
  int settled = 0;
  const int g = Lay(
      face_, n_cam_, o_.camera_hz, onset_, kFaceFeature, out,
      [&](const FaceMesh& f, float* row) { FaceFeature(f, onset_, row); }, &settled);
  if (gaps) *gaps = g;
  return settled;
}

int WindowAssembler::ImuRows(std::vector<float>* out, int* gaps) const {
  int settled = 0;
  const int g = Lay(
      imu_, n_imu_, o_.imu_hz, onset_, kImuFeature, out,
      [&](const ImuSample& s, float* row) { ImuFeature(s, onset_, row); }, &settled);
  if (gaps) *gaps = g;
  return settled;
}

CropBox WindowAssembler::Crop() const {
  if (depth_.empty()) return CropBox();
  if (!crop_valid_ || crop_stamp_ != depth_.front().stamp) {
    crop_ = FindUserCrop(depth_.front(), o_);
    crop_stamp_ = depth_.front().stamp;
    crop_valid_ = true;
  }
  return crop_;
}

std::vector<WindowAssembler::DepthSlot> WindowAssembler::DepthSlots() const {
  std::vector<DepthSlot> out;
  if (!want_depth_) return out;
  for (const Slot& s : Slots(depth_, n_cam_, o_.camera_hz, onset_)) {
    out.push_back({s.index >= 0 ? &depth_[static_cast<size_t>(s.index)] : nullptr,
                   static_cast<float>(ToSeconds(s.stamp - onset_))});
  }
  return out;
}

bool WindowAssembler::HasDepth(TimeNs stamp) const {
  auto it =
      std::lower_bound(depth_.begin(), depth_.end(), stamp, [](const DepthFrame& e, TimeNs t) { return e.stamp < t; });
  return it != depth_.end() && it->stamp == stamp;
}

MotionFeatures WindowAssembler::Finish(bool depth_pixels) const {
  MotionFeatures m;
  m.face_frames = m.depth_frames = n_cam_;
  m.imu_samples = n_imu_;
  FaceRows(&m.face, &m.face_gaps);
  for (const FaceMesh& f : face_) m.face_missing += !f.detected();
  ImuRows(&m.imu, &m.imu_gaps);
  if (want_depth_) {
    m.crop = Crop();
    if (depth_pixels) {
      m.depth_gaps = Lay(depth_, n_cam_, o_.camera_hz, onset_, o_.DepthFeatureSize(), &m.depth,
                         [&](const DepthFrame& f, float* row) { DepthFeature(f, m.crop, onset_, o_, row); });
    } else {
      for (const DepthSlot& s : DepthSlots()) m.depth_gaps += s.frame == nullptr;
    }
  } else {
    m.depth_frames = 0;
  }
  return m;
}

}  // namespace reachcast::features
