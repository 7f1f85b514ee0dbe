// The dataset cache: the features of every motion, written once from the recordings and
// loaded without parsing bags again.
//
//   DATASET/dataset.json        manifest: classes, window, feature sizes, per motion its
//                               identity, timing, split and where its rows are
//   DATASET/face.f32            float32 little-endian rows of 1405 (face_frames per motion)
//   DATASET/imu.f32             rows of channels + 1 (imu_samples per motion)
//   DATASET/depth.f32           rows of width * height + 1 (depth_frames per motion)
//   DATASET/normalization.json  per-channel mean and SD over the training split only
//
// Flat files: each can be memory-mapped; a motion's rows start at its recorded offset (in
// floats). Class names, class count and channel counts come from the manifest, never from
// constants (the nine regions are the default, not an assumption).
#pragma once

#include <cstdint>
#include <memory>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "reachcast/core/enum_names.h"
#include "reachcast/core/time.h"

namespace reachcast::dataset {

// The streams a dataset holds, each in its own flat file (DATASET/<name>.f32).
enum class Modality { kFace, kImu, kDepth };
inline constexpr EnumNames<Modality, 3> kModalityNames{
    {{Modality::kFace, "face"}, {Modality::kImu, "imu"}, {Modality::kDepth, "depth"}}};
constexpr Modality kModalities[] = {Modality::kFace, Modality::kImu, Modality::kDepth};
std::string_view ModalityName(Modality m);  // "face", "imu", "depth"
// "face", "imu" or "depth", else an InputError naming the file, field and value.
Modality ParseModality(const std::string& name, const std::string& file, const std::string& field);

// Which part of the paper's split a motion belongs to.
enum class Split { kTrain, kTest };
inline constexpr EnumNames<Split, 2> kSplitNames{{{Split::kTrain, "train"}, {Split::kTest, "test"}}};
std::string_view SplitName(Split s);  // "train", "test"
Split ParseSplit(const std::string& name, const std::string& file, const std::string& field);

// Where a motion's onset came from: the annotation (the paper's way) or the online detector.
enum class OnsetSource { kAnnotated, kDetected };
inline constexpr EnumNames<OnsetSource, 2> kOnsetSourceNames{
    {{OnsetSource::kAnnotated, "annotated"}, {OnsetSource::kDetected, "detected"}}};
std::string_view OnsetSourceName(OnsetSource s);  // "annotated", "detected"
OnsetSource ParseOnsetSource(const std::string& name, const std::string& file, const std::string& field);

// The observation window a dataset was extracted with: seconds after onset, or a fraction of
// each motion's duration. dataset.json keeps it as text ("0.500000 s", "40 % of the motion").
struct DatasetWindow {
  double seconds = 0;   // > 0: a fixed window
  double fraction = 0;  // > 0: a share of the motion
  bool known() const { return seconds > 0 || fraction > 0; }
  std::string Text() const;  // "" when not known (datasets from before it was recorded)
  // The text Text() writes, else an InputError naming the file and field.
  static DatasetWindow Parse(const std::string& text, const std::string& file, const std::string& field);
};

struct StreamRef {
  bool present = false;
  uint64_t offset = 0;  // in floats, into the modality's file
  int rows = 0;
  int missing = 0;  // face: frames without a face; others: 0
  int gaps = 0;     // samples absent from the stream, zero rows
  int filled = 0;   // landmark points a tracker missed, filled from the nearest frame (imports)
};

struct MotionEntry {
  // The participant's name: participant_name, else the number as text.
  std::string ParticipantName() const {
    return participant_name.empty() ? std::to_string(participant) : participant_name;
  }
  std::string id;  // "p01_s1_t03"
  int participant = 0, set = 0, trial = 0;
  std::string participant_name;  // as the source names them ("7", "P7", "A"); empty: the number
  int label = 0;                 // index into classes
  std::string source;            // recording it came from
  TimeNs cue = 0, onset = 0, annotated_onset = 0, end = 0;
  OnsetSource onset_source = OnsetSource::kAnnotated;
  double duration_s = 0;  // annotated onset to end
  double window_s = 0;
  Split split = Split::kTrain;
  StreamRef face, imu, depth;
  const StreamRef& Stream(Modality m) const { return m == Modality::kFace ? face : m == Modality::kImu ? imu : depth; }
  int crop[4] = {0, 0, 0, 0};  // depth crop x, y, width, height in the source image
};

struct Normalization {
  std::vector<double> imu_mean, imu_sd;    // per IMU channel (elapsed time excluded)
  std::vector<double> face_mean, face_sd;  // per coordinate x, y, z over all landmarks of detected faces
  double depth_mean = 0, depth_sd = 1;     // over valid (non-zero) depth pixels
  int motions = 0;                         // how many training motions they come from
};

struct DatasetInfo {
  std::string dir;
  std::vector<std::string> classes;
  int face_size = 0, imu_size = 0, depth_size = 0;  // floats per row (elapsed time included)
  int depth_width = 0, depth_height = 0;
  // How the depth frames were cropped (features::DepthCropRule; "" before it was recorded).
  std::string depth_crop;
  int imu_channels = 0;
  // The IMU channel groups the motions hold (ImuGroupsToString: "accel,gyro" from a 6-axis
  // IMU); the channels of the others are zero. Datasets from before it was recorded: all.
  std::string imu_groups = "accel,gyro,mag,pressure";
  // Nominal stream rates of the windows (row counts of a window of t seconds are
  // floor(t x rate), as features::CameraFramesInWindow): 15 and 100 Hz in the study.
  double camera_hz = 15.0, imu_hz = 100.0;
  DatasetWindow window;
  uint64_t split_seed = 0;
  std::string created_by;
  // What the recordings were: "simulated study (paper difficulty)" where they are the
  // simulator's (its study.json beside them), "" for a lab's recordings and older datasets.
  std::string study;
  std::vector<MotionEntry> motions;
  Normalization normalization;
  // Floats per row of a modality's file (elapsed time included).
  int RowSize(Modality m) const {
    return m == Modality::kFace ? face_size : m == Modality::kImu ? imu_size : depth_size;
  }
};

// Append-only writer of the three flat files and, on Finish, the manifests.
class DatasetWriter {
 public:
  DatasetWriter(const std::string& dir, DatasetInfo info);
  ~DatasetWriter();
  // Rows are copied; the entry's offsets are filled in.
  void Add(MotionEntry entry, const std::vector<float>& face, const std::vector<float>& imu,
           const std::vector<float>& depth);
  // The windows' stream rates, when they are known only once every motion was read.
  void SetRates(double camera_hz, double imu_hz);
  // Computes the normalisation over the training split and writes the manifests.
  DatasetInfo Finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;  // owned even when the constructor throws
};

// Reads the manifests (InputError on anything malformed, naming the field).
DatasetInfo LoadDatasetInfo(const std::string& dir);
// Reads one motion's rows of a modality.
std::vector<float> ReadRows(const DatasetInfo& info, const MotionEntry& m, Modality modality);
// Reads many motions' rows of one modality from its file, opened once: each straight into the
// caller's memory (a tensor's), without a buffer between (LoadTensors reads a fit's windows so).
class RowReader {
 public:
  RowReader(const DatasetInfo& info, Modality modality);
  // The first `rows` rows of the motion (at most its own) into dst, rows * RowSize floats.
  void Read(const MotionEntry& m, int rows, float* dst);
  int row_size() const { return size_; }

 private:
  Modality modality_;
  int size_;
  std::string path_;
  std::ifstream in_;
};

// The paper's random split (docs/study.md §8): a held-out test set of round(n * 197/1538)
// motions, stratified by class, seeded; the rest is training data.
void AssignPaperSplit(std::vector<MotionEntry>* motions, int num_classes, uint64_t seed);

}  // namespace reachcast::dataset
