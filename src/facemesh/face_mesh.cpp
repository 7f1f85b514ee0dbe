// MediaPipe's face mesh pipeline (face_mesh.h): detection, the region of interest, the landmark
// model and tracking between frames, on MediaPipe's own models through our TFLite interpreter.
#include "reachcast/facemesh/face_mesh.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <opencv2/imgproc.hpp>

#include "reachcast/core/error.h"
#include "reachcast/core/install_paths.h"

namespace reachcast::facemesh {

namespace {
constexpr int kDetectorSize = 128, kLandmarkSize = 192, kBoxes = 896, kCoords = 16;
constexpr float kRoiScale = 1.5f;

float NormalizeRadians(float a) {
  return a - 2.0f * static_cast<float>(M_PI) *
                 std::floor((a + static_cast<float>(M_PI)) / (2.0f * static_cast<float>(M_PI)));
}

// The rect of a box with the rotation of the vector between two keypoints (pixels), made
// square on its long side and scaled (MediaPipe's DetectionsToRects + RectTransformation).
FaceRoi Roi(float xmin, float ymin, float w, float h, float x0, float y0, float x1, float y1, int width, int height) {
  FaceRoi r;
  r.x_center = xmin + w / 2;
  r.y_center = ymin + h / 2;
  r.rotation = NormalizeRadians(0.0f - std::atan2(-(y1 - y0) * height, (x1 - x0) * width));
  const float long_side = std::max(w * width, h * height);
  r.width = long_side / width * kRoiScale;
  r.height = long_side / height * kRoiScale;
  return r;
}

float Iou(const FaceDetection& a, const FaceDetection& b) {
  const float x0 = std::max(a.xmin, b.xmin), y0 = std::max(a.ymin, b.ymin);
  const float x1 = std::min(a.xmin + a.width, b.xmin + b.width), y1 = std::min(a.ymin + a.height, b.ymin + b.height);
  const float inter = std::max(0.0f, x1 - x0) * std::max(0.0f, y1 - y0);
  const float uni = a.width * a.height + b.width * b.height - inter;
  return uni > 0 ? inter / uni : 0.0f;
}

// An 8-bit RGB image as float32 in [0, 1] (once per frame: detection and landmarks share it).
cv::Mat ToFloat(const cv::Mat& rgb) {
  RC_CHECK(rgb.type() == CV_8UC3 && !rgb.empty(), "an 8-bit RGB image is expected");
  cv::Mat f;
  rgb.convertTo(f, CV_32FC3, 1.0 / 255.0);
  return f;
}

// A float RGB image sampled through an affine map (destination -> source, OpenCV pixel
// centres), bilinear.
cv::Mat Sample(const cv::Mat& f32, const cv::Matx23d& m, int size, int border) {
  cv::Mat out;
  cv::warpAffine(f32, out, m, cv::Size(size, size), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, border,
                 cv::Scalar::all(0));
  return out;
}

// The pixels as a [1, H, W, 3] tensor over the image's memory (valid while the image is).
torch::Tensor Nhwc(const cv::Mat& f32) {
  RC_CHECK(f32.isContinuous(), "a continuous image is expected");
  return torch::from_blob(const_cast<float*>(f32.ptr<float>()), {1, f32.rows, f32.cols, 3}, torch::kFloat);
}

// The landmark model's crop of a frame: the affine map from its 192 x 192 input to the
// frame's pixels (OpenCV pixel centres), for warpAffine's WARP_INVERSE_MAP.
cv::Matx23d LandmarkCrop(const FaceRoi& roi, cv::Size frame) {
  const double w = roi.width * frame.width, h = roi.height * frame.height;
  const double cx = roi.x_center * frame.width, cy = roi.y_center * frame.height;
  const double cs = std::cos(roi.rotation), sn = std::sin(roi.rotation);
  const double a = cs * w / kLandmarkSize, b = -sn * h / kLandmarkSize;
  const double c = sn * w / kLandmarkSize, d = cs * h / kLandmarkSize;
  const double o = 0.5 - kLandmarkSize / 2.0;
  return cv::Matx23d(a, b, cx - 0.5 + o * (a + b), c, d, cy - 0.5 + o * (c + d));
}

// The frame's pixels that the crop's bilinear samples read (two pixels of margin), within
// the frame: where the crop runs past the frame's edge, the rectangle ends at that edge, so
// that the replicated border is the frame's. Empty when the crop misses the frame.
cv::Rect CropSource(const cv::Matx23d& m, cv::Size frame) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const double u : {0.0, kLandmarkSize - 1.0}) {
    for (const double v : {0.0, kLandmarkSize - 1.0}) {
      const double x = m(0, 0) * u + m(0, 1) * v + m(0, 2), y = m(1, 0) * u + m(1, 1) * v + m(1, 2);
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
    }
  }
  if (!(std::isfinite(x0) && std::isfinite(x1) && std::isfinite(y0) && std::isfinite(y1))) return {};
  const int left = static_cast<int>(std::clamp(std::floor(x0) - 2, 0.0, static_cast<double>(frame.width)));
  const int top = static_cast<int>(std::clamp(std::floor(y0) - 2, 0.0, static_cast<double>(frame.height)));
  const int right = static_cast<int>(std::clamp(std::ceil(x1) + 3, 0.0, static_cast<double>(frame.width)));
  const int bottom = static_cast<int>(std::clamp(std::ceil(y1) + 3, 0.0, static_cast<double>(frame.height)));
  return cv::Rect(left, top, std::max(0, right - left), std::max(0, bottom - top));
}
}  // namespace

bool FaceMeshOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, double v) {
    if (error) *error = {f, std::to_string(v), "must be in [0, 1]"};
    return false;
  };
  if (!(min_detection_confidence >= 0 && min_detection_confidence <= 1)) {
    return fail("min_detection_confidence", min_detection_confidence);
  }
  if (!(min_presence >= 0 && min_presence <= 1)) return fail("min_presence", min_presence);
  return true;
}

FaceMeshOptions DefaultFaceMeshOptions() {
  FaceMeshOptions o;
  const std::string dir = DataPath("REACHCAST_FACEMESH_MODELS", "models", REACHCAST_FACEMESH_MODELS_DIR);
  o.detector = dir + "/face_detection_short_range.tflite";
  o.landmarks = dir + "/face_landmark.tflite";
  return o;
}

std::vector<std::array<float, 2>> FaceDetectorAnchors() {
  // SSD anchors: 4 layers, strides 8, 16, 16, 16, aspect ratio 1 plus the interpolated one
  // (2 anchors per layer and cell), offset 0.5, fixed anchor size; layers of one stride share
  // their cells.
  const int strides[] = {8, 16, 16, 16};
  std::vector<std::array<float, 2>> a;
  for (int layer = 0; layer < 4;) {
    int last = layer, per_cell = 0;
    while (last < 4 && strides[last] == strides[layer]) {
      per_cell += 2;
      ++last;
    }
    const int fm = (kDetectorSize + strides[layer] - 1) / strides[layer];
    for (int y = 0; y < fm; ++y) {
      for (int x = 0; x < fm; ++x) {
        for (int k = 0; k < per_cell; ++k) a.push_back({(x + 0.5f) / fm, (y + 0.5f) / fm});
      }
    }
    layer = last;
  }
  return a;
}

std::vector<FaceDetection> WeightedNms(std::vector<FaceDetection> d, float iou) {
  std::stable_sort(d.begin(), d.end(),
                   [](const FaceDetection& a, const FaceDetection& b) { return a.score > b.score; });
  std::vector<FaceDetection> out;
  while (!d.empty()) {
    const FaceDetection top = d.front();
    std::vector<FaceDetection> rest;
    FaceDetection w;
    float total = 0;
    // The top detection is always in its own cluster, whatever its overlap with itself says
    // (a box of NaN or no area overlaps nothing): every pass removes at least one.
    for (size_t i = 0; i < d.size(); ++i) {
      const FaceDetection& c = d[i];
      if (i == 0 || Iou(top, c) > iou) {
        total += c.score;
        w.xmin += c.score * c.xmin;
        w.ymin += c.score * c.ymin;
        w.width += c.score * (c.xmin + c.width);    // x max for now
        w.height += c.score * (c.ymin + c.height);  // y max for now
        for (size_t k = 0; k < w.keypoints.size(); ++k) w.keypoints[k] += c.score * c.keypoints[k];
      } else {
        rest.push_back(c);
      }
    }
    FaceDetection r = top;
    if (total > 0) {
      r.xmin = w.xmin / total;
      r.ymin = w.ymin / total;
      r.width = w.width / total - r.xmin;
      r.height = w.height / total - r.ymin;
      for (size_t k = 0; k < w.keypoints.size(); ++k) r.keypoints[k] = w.keypoints[k] / total;
    }
    out.push_back(r);
    d = std::move(rest);
  }
  return out;
}

FaceRoi RoiFromDetection(const FaceDetection& d, int width, int height) {
  return Roi(d.xmin, d.ymin, d.width, d.height, d.keypoints[0], d.keypoints[1], d.keypoints[2], d.keypoints[3], width,
             height);
}

FaceRoi RoiFromLandmarks(const std::vector<float>& xyz, int width, int height) {
  RC_CHECK(xyz.size() == static_cast<size_t>(468 * 3), "468 landmarks expected");
  float x0 = 1e9f, y0 = 1e9f, x1 = -1e9f, y1 = -1e9f;
  for (size_t i = 0; i < 468; ++i) {
    x0 = std::min(x0, xyz[3 * i]);
    x1 = std::max(x1, xyz[3 * i]);
    y0 = std::min(y0, xyz[3 * i + 1]);
    y1 = std::max(y1, xyz[3 * i + 1]);
  }
  // Rotation from the outer eye corners (landmarks 33 and 263).
  return Roi(x0, y0, x1 - x0, y1 - y0, xyz[3 * 33], xyz[3 * 33 + 1], xyz[3 * 263], xyz[3 * 263 + 1], width, height);
}

FaceMesher::FaceMesher(const FaceMeshOptions& o) : o_(o) {
  SettingProblem err;
  if (!o_.IsValid(&err)) throw InvalidSetting("facemesh", err);
  detector_ = std::make_unique<TfliteModel>(o_.detector);
  landmarks_ = std::make_unique<TfliteModel>(o_.landmarks);
  // The outputs by name and size (the interpreter has checked at load that the declared
  // shapes are what the graph computes, so these are the sizes a run returns).
  auto expect = [](const TfliteModel& m, const std::vector<int>& input,
                   const std::vector<std::pair<std::string, int64_t>>& outputs) {
    if (m.inputs().size() != 1 || m.inputs()[0].shape != input) {
      throw InputError(m.path(), "inputs", m.inputs().empty() ? "none" : m.inputs()[0].name,
                       "not the expected model (input of another shape)");
    }
    for (const auto& wanted : outputs) {
      const std::string& name = wanted.first;  // a named variable: lambdas cannot capture structured bindings in C++17
      const int64_t size = wanted.second;
      const auto t =
          std::find_if(m.outputs().begin(), m.outputs().end(), [&](const auto& o) { return o.name == name; });
      if (t == m.outputs().end()) throw InputError(m.path(), "outputs", name, "the model has no output of this name");
      int64_t n = 1;
      for (int d : t->shape) n *= d;
      if (n != size) {
        throw InputError(m.path(), "outputs[" + name + "].shape", std::to_string(n) + " values",
                         "the face mesh reads " + std::to_string(size));
      }
    }
  };
  expect(*detector_, {1, kDetectorSize, kDetectorSize, 3},
         {{"regressors", kBoxes * kCoords}, {"classificators", kBoxes}});
  expect(*landmarks_, {1, kLandmarkSize, kLandmarkSize, 3}, {{"conv2d_21", 468 * 3}, {"conv2d_31", 1}});
  anchors_ = FaceDetectorAnchors();
}

std::vector<FaceDetection> FaceMesher::Detect(const cv::Mat& rgb) const { return DetectFloat(ToFloat(rgb)); }

FaceMeshResult FaceMesher::Landmarks(const cv::Mat& rgb, const FaceRoi& roi) const {
  RC_CHECK(rgb.type() == CV_8UC3 && !rgb.empty(), "an 8-bit RGB image is expected");
  // Only the pixels the crop reads, as float: the same values where it samples (the
  // conversion is per pixel), a fraction of the frame's conversion.
  cv::Matx23d crop = LandmarkCrop(roi, rgb.size());
  const cv::Rect source = CropSource(crop, rgb.size());
  if (source.area() == 0 || source.area() == rgb.rows * rgb.cols) return LandmarksFloat(ToFloat(rgb), roi, crop);
  crop(0, 2) -= source.x;
  crop(1, 2) -= source.y;
  return LandmarksFloat(ToFloat(rgb(source)), roi, crop);
}

std::vector<FaceDetection> FaceMesher::DetectFloat(const cv::Mat& image) const {
  const int w = image.cols, h = image.rows;
  // Letterbox: the whole image, its long side to 128, centred, black around it.
  const double s = std::max(w, h) / static_cast<double>(kDetectorSize);
  const cv::Matx23d m(s, 0, w / 2.0 - 0.5 + (0.5 - kDetectorSize / 2.0) * s, 0, s,
                      h / 2.0 - 0.5 + (0.5 - kDetectorSize / 2.0) * s);
  const cv::Mat pixels = Sample(image, m, kDetectorSize, cv::BORDER_CONSTANT);
  const torch::Tensor input = Nhwc(pixels) * 2.0 - 1.0;
  const auto out = detector_->Run({input});
  const torch::Tensor reg = out.at("regressors").reshape({kBoxes, kCoords}).contiguous();
  const torch::Tensor cls = out.at("classificators").reshape({kBoxes}).contiguous();
  const float* r = reg.data_ptr<float>();
  const float* c = cls.data_ptr<float>();
  // Letterbox padding, normalised, to map back to the image.
  const float pad_x = static_cast<float>((std::max(w, h) - w) / (2.0 * std::max(w, h)));
  const float pad_y = static_cast<float>((std::max(w, h) - h) / (2.0 * std::max(w, h)));
  auto unbox_x = [&](float x) { return (x - pad_x) / (1 - 2 * pad_x); };
  auto unbox_y = [&](float y) { return (y - pad_y) / (1 - 2 * pad_y); };
  std::vector<FaceDetection> found;
  for (int i = 0; i < kBoxes; ++i) {
    const float score = 1.0f / (1.0f + std::exp(-std::clamp(c[i], -100.0f, 100.0f)));
    if (!(score >= o_.min_detection_confidence)) continue;  // NaN from a corrupt model too
    const float* b = r + static_cast<size_t>(i) * kCoords;
    const float ax = anchors_[static_cast<size_t>(i)][0], ay = anchors_[static_cast<size_t>(i)][1];
    const float xc = b[0] / kDetectorSize + ax, yc = b[1] / kDetectorSize + ay;
    const float bw = b[2] / kDetectorSize, bh = b[3] / kDetectorSize;
    FaceDetection d;
    d.score = score;
    d.xmin = unbox_x(xc - bw / 2);
    d.ymin = unbox_y(yc - bh / 2);
    d.width = bw / (1 - 2 * pad_x);
    d.height = bh / (1 - 2 * pad_y);
    for (int k = 0; k < 6; ++k) {
      d.keypoints[2 * k] = unbox_x(b[4 + 2 * k] / kDetectorSize + ax);
      d.keypoints[2 * k + 1] = unbox_y(b[5 + 2 * k] / kDetectorSize + ay);
    }
    // A box a corrupt model made (not finite, or of no area) is no detection.
    bool finite = std::isfinite(d.xmin) && std::isfinite(d.ymin) && d.width > 0 && d.height > 0 &&
                  std::isfinite(d.width) && std::isfinite(d.height);
    for (float k : d.keypoints) finite = finite && std::isfinite(k);
    if (finite) found.push_back(d);
  }
  return WeightedNms(std::move(found), 0.3f);
}

FaceMeshResult FaceMesher::LandmarksFloat(const cv::Mat& image, const FaceRoi& roi, const cv::Matx23d& m) const {
  const double cs = std::cos(roi.rotation), sn = std::sin(roi.rotation);
  const cv::Mat input = Sample(image, m, kLandmarkSize, cv::BORDER_REPLICATE);
  const auto out = landmarks_->Run({Nhwc(input)});
  FaceMeshResult res;
  res.roi = roi;
  res.presence = 1.0f / (1.0f + std::exp(-out.at("conv2d_31").reshape({1}).item<float>()));
  res.found = res.presence >= o_.min_presence;
  const torch::Tensor raw = out.at("conv2d_21").reshape({468, 3}).contiguous();
  const float* p = raw.data_ptr<float>();
  res.xyz.resize(468 * 3);
  for (int i = 0; i < 468; ++i) {
    const float x = p[3 * i] / kLandmarkSize - 0.5f, y = p[3 * i + 1] / kLandmarkSize - 0.5f;
    const float z = p[3 * i + 2] / kLandmarkSize;
    res.xyz[3 * i] = static_cast<float>(cs * x - sn * y) * roi.width + roi.x_center;
    res.xyz[3 * i + 1] = static_cast<float>(sn * x + cs * y) * roi.height + roi.y_center;
    res.xyz[3 * i + 2] = z * roi.width;
  }
  if (!res.found) res.xyz.clear();
  return res;
}

FaceMeshResult FaceMesher::Process(const cv::Mat& rgb) {
  if (o_.tracking && previous_) {
    FaceMeshResult r = Landmarks(rgb, *previous_);
    if (r.found) {
      r.tracked = true;
      previous_ = RoiFromLandmarks(r.xyz, rgb.cols, rgb.rows);
      return r;
    }
    previous_.reset();
  }
  const cv::Mat image = ToFloat(rgb);
  const std::vector<FaceDetection> d = DetectFloat(image);
  if (d.empty()) return FaceMeshResult();
  const FaceRoi roi = RoiFromDetection(d.front(), rgb.cols, rgb.rows);
  FaceMeshResult r = LandmarksFloat(image, roi, LandmarkCrop(roi, rgb.size()));
  r.detection_score = d.front().score;
  if (r.found && o_.tracking) previous_ = RoiFromLandmarks(r.xyz, rgb.cols, rgb.rows);
  return r;
}

}  // namespace reachcast::facemesh
