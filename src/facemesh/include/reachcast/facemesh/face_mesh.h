// MediaPipe Face Mesh (the legacy solution's graph, docs/facemesh.md) on MediaPipe's own
// models, run by the TFLite interpreter on LibTorch: BlazeFace short-range detection on a
// 128 x 128 letterbox, the region of interest from the detection (rotated by the eye
// keypoints, 1.5x, square), the rotated 192 x 192 crop, the 468 landmarks and the
// face-present flag, projected back to MediaPipe's normalised image coordinates (x by
// width, y by height, z on the scale of x). Between frames the region comes from the previous
// landmarks (rotated by landmarks 33 and 263) until the flag says the face is gone.
#pragma once

#include <array>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/facemesh/tflite.h"

namespace reachcast::facemesh {

struct FaceMeshOptions {
  std::string detector;   // face_detection_short_range.tflite
  std::string landmarks;  // face_landmark.tflite
  float min_detection_confidence = 0.5f;
  float min_presence = 0.5f;  // face-present probability to keep tracking
  bool tracking = true;       // false: detect on every image (MediaPipe's static image mode)
  bool IsValid(SettingProblem* error) const;
};
// The models from $REACHCAST_FACEMESH_MODELS, else an installation's share/reachcast/models
// (core/install_paths.h), else the setup step's folder in the build tree.
FaceMeshOptions DefaultFaceMeshOptions();

// Normalised image coordinates.
struct FaceDetection {
  float xmin = 0, ymin = 0, width = 0, height = 0, score = 0;
  std::array<float, 12> keypoints{};  // 6 x (x, y): eyes, nose, mouth, ears
};
struct FaceRoi {
  float x_center = 0, y_center = 0, width = 0, height = 0, rotation = 0;  // radians
};
struct FaceMeshResult {
  bool found = false;
  std::vector<float> xyz;  // 468 x 3 when found
  float presence = 0;      // the landmark model's face-present probability
  float detection_score = 0;
  bool tracked = false;  // the region came from the previous frame's landmarks
  FaceRoi roi;
};

// The anchors of the short-range detector: 896 centres (x, y), normalised.
std::vector<std::array<float, 2>> FaceDetectorAnchors();
// MediaPipe's weighted non-maximum suppression (IoU threshold).
std::vector<FaceDetection> WeightedNms(std::vector<FaceDetection> d, float iou);
FaceRoi RoiFromDetection(const FaceDetection& d, int image_width, int image_height);
FaceRoi RoiFromLandmarks(const std::vector<float>& xyz, int image_width, int image_height);

class FaceMesher {
 public:
  explicit FaceMesher(const FaceMeshOptions& o);
  // rgb: CV_8UC3, RGB order.
  std::vector<FaceDetection> Detect(const cv::Mat& rgb) const;
  FaceMeshResult Landmarks(const cv::Mat& rgb, const FaceRoi& roi) const;
  // One frame of a stream: tracks from the previous frame's landmarks when it can.
  FaceMeshResult Process(const cv::Mat& rgb);
  void Reset() { previous_.reset(); }

 private:
  // Detection on the frame as float32 RGB in [0, 1].
  std::vector<FaceDetection> DetectFloat(const cv::Mat& image) const;
  // Landmarks of the ROI from float32 RGB pixels (the whole frame, or the part of it that the
  // crop reads); `crop` maps the landmark model's input to `image`'s pixels.
  FaceMeshResult LandmarksFloat(const cv::Mat& image, const FaceRoi& roi, const cv::Matx23d& crop) const;
  FaceMeshOptions o_;
  std::unique_ptr<TfliteModel> detector_, landmarks_;
  std::vector<std::array<float, 2>> anchors_;
  std::optional<FaceRoi> previous_;
};

}  // namespace reachcast::facemesh
