// Per-modality features exactly as the paper describes them (docs/study.md §6), and the
// window of a motion. These functions are the one feature path: offline extraction and the
// real-time predictor both call them frame by frame.
//   face:  468 x 3 landmarks + elapsed time since onset = 1405 per camera frame; zeros when
//          no face was found
//   depth: the depth image cropped around the user (found from the depth image itself) and
//          resized to 256 x 188, metres (0 = no reading), + elapsed time = 48,129 per frame
//   imu:   the 10 channels + elapsed time = 11 per sample
// Raw values, no interpolation; normalisation happens in the model, with statistics from
// training data only (normalization.h).
#pragma once

#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/core/samples.h"

namespace reachcast::features {

inline constexpr int kFaceFeature = kFaceLandmarks * 3 + 1;  // 1405
inline constexpr int kImuFeature = kImuChannels + 1;         // 11

struct FeatureOptions {
  // Window: window_s seconds after onset (0.5 s = 7 camera frames and 50 IMU samples: the
  // counts are floor(window x rate)), or, when window_fraction > 0, that fraction of the
  // annotated motion (onset to end).
  double window_s = 0.5;
  double window_fraction = 0.0;
  double camera_hz = 15.0;
  double imu_hz = 100.0;
  int depth_width = 256;
  int depth_height = 188;
  // Crop: this fraction of the image width, with the output's aspect ratio, centred on the
  // user's centroid. The whole width: at the output's aspect it keeps 82 % of the height of
  // the Azure Kinect's NFOV image, the seated user from head to knees, where the reach
  // starts (80 % kept 65 % and cut the hand's rest off).
  double crop_width_fraction = 1.0;
  // The user: valid pixels in the nearest depth layer this deep that holds at least
  // user_min_share of the readings of the image's central region (the middle half of the
  // width and 60 % of the height): nearer are thin things (the shelf's frame), behind is the
  // room.
  double user_band_m = 0.45;
  double user_min_share = 0.2;

  bool IsValid(SettingProblem* error) const;
  int DepthFeatureSize() const { return depth_width * depth_height + 1; }
};

// The window's length in seconds for a motion of the given annotated duration.
double WindowSeconds(const FeatureOptions& o, double motion_duration_s);
int CameraFramesInWindow(const FeatureOptions& o, double window_s);
int ImuSamplesInWindow(const FeatureOptions& o, double window_s);

// 1405 values: landmarks (zeros if no face), then elapsed seconds since onset.
void FaceFeature(const FaceMesh& mesh, TimeNs onset, float* out);
// 11 values: the 10 channels, then elapsed seconds since onset.
void ImuFeature(const ImuSample& s, TimeNs onset, float* out);

struct CropBox {
  int x = 0, y = 0, width = 0, height = 0;
  bool found = false;  // false: no user pixels, the box is the centred default
};
CropBox FindUserCrop(const DepthFrame& frame, const FeatureOptions& o);
// The crop's rule and its settings as text ("nearest layer 0.45 m, 20 %, width 1.00"): a
// dataset records it, a model keeps it, and the streaming predictor refuses a model whose
// frames were cropped by another ("" in datasets and models from before it was recorded:
// the centre's median depth as the user, 80 % of the width).
std::string DepthCropRule(const FeatureOptions& o);
// depth_width x depth_height metres (area-averaged, 0 = no reading), then elapsed seconds.
void DepthFeature(const DepthFrame& frame, const CropBox& box, TimeNs onset, const FeatureOptions& o, float* out);

// The features of one motion's window.
struct MotionFeatures {
  int face_frames = 0, depth_frames = 0, imu_samples = 0;
  int face_missing = 0;                             // frames without a face (zero rows)
  int face_gaps = 0, depth_gaps = 0, imu_gaps = 0;  // expected samples absent from the stream (padded)
  CropBox crop;
  std::vector<float> face, depth, imu;  // frames x feature size, row-major
};

// Assembles a window from messages as they arrive (any order within a stream is accepted,
// each stream's own stamps decide membership). The window holds the first N camera frames
// and the first M IMU samples stamped at or after onset, N and M from the window length;
// a sample missing from the stream (a gap longer than 1.5 periods) becomes a zero row with
// its expected elapsed time. The depth crop is found on the first depth frame of the window.
class WindowAssembler {
 public:
  // want_*: the streams the window waits for (a stream the model does not read is not
  // waited for; its rows are still laid from what arrives).
  WindowAssembler(const FeatureOptions& o, TimeNs onset, double window_s, bool want_depth = true, bool want_face = true,
                  bool want_imu = true);
  void AddFace(const FaceMesh& m);
  void AddDepth(const DepthFrame& f);
  void AddImu(const ImuSample& s);
  // Every stream has all its samples, or has moved past the window.
  bool Complete() const;
  TimeNs window_end() const { return end_; }
  // Builds the features from what arrived (pads what is missing). Without depth_pixels the
  // depth rows are left out (depth stays empty; DepthSlots has the frames for them).
  MotionFeatures Finish(bool depth_pixels = true) const;

  // Pieces of Finish for work done as messages arrive (the streaming predictor):
  // the face or IMU rows laid as Finish lays them, returning how many leading slots are
  // settled (up to the last slot a sample filled; an out-of-order arrival can still change
  // a gap among them, so callers compare rows, not counts); *gaps: the zero rows.
  int FaceRows(std::vector<float>* out, int* gaps = nullptr) const;
  int ImuRows(std::vector<float>* out, int* gaps = nullptr) const;
  // The depth slots: the frame that fills each (nullptr: a gap, a zero row) and its elapsed
  // seconds. The pointers stay valid until the next AddDepth.
  struct DepthSlot {
    const DepthFrame* frame;
    float elapsed;
  };
  std::vector<DepthSlot> DepthSlots() const;
  // The crop, found on the window's first depth frame (the default box before one arrived).
  CropBox Crop() const;
  // The window holds a depth frame with this stamp.
  bool HasDepth(TimeNs stamp) const;

 private:
  FeatureOptions o_;
  TimeNs onset_, end_;
  int n_cam_, n_imu_;
  bool want_depth_, want_face_ = true, want_imu_ = true;
  std::vector<FaceMesh> face_;
  std::vector<DepthFrame> depth_;
  std::vector<ImuSample> imu_;
  TimeNs last_face_ = 0, last_depth_ = 0, last_imu_ = 0;
  mutable CropBox crop_;  // Crop()'s cache, for the first frame's stamp
  mutable TimeNs crop_stamp_ = 0;
  mutable bool crop_valid_ = false;
};

}  // namespace reachcast::features
