// Network configuration (no LibTorch here: this header is cheap to include).
// Presets (docs/model.md):
//   paper:   the layer sizes the paper states (docs/study.md §7)
//   compact: the same architecture small enough to train on 2 CPU cores in minutes
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "reachcast/core/enum_names.h"
#include "reachcast/core/error.h"

namespace reachcast::model {

// The network's three branches, one per modality.
enum class Branch { kFace, kImu, kDepth };
inline constexpr Branch kAllBranches[] = {Branch::kFace, Branch::kImu, Branch::kDepth};
std::string_view BranchName(Branch b);  // "face", "imu", "depth"

// A set of modalities: one is a unimodal model, all three the paper's fusion.
struct ModalitySet {
  bool face = true, imu = true, depth = true;
  bool Has(Branch b) const;
  int Count() const { return int(face) + int(imu) + int(depth); }
  // "face,imu,depth" (sep ','), "face+imu" (sep '+'): the branches in order.
  std::string Text(char sep = ',') const;
  // From "face,imu" or "face+imu" ("motion" is a name for imu); false and *error naming the
  // bad entry when an entry is unknown or the set is empty.
  static bool Parse(const std::string& list, ModalitySet* out, std::string* error);
  bool operator==(const ModalitySet& o) const { return face == o.face && imu == o.imu && depth == o.depth; }
  bool operator!=(const ModalitySet& o) const { return !(*this == o); }
};

// ModalitySet::Parse, or an InputError naming the source, the field and the list.
ModalitySet ParseModalities(const std::string& list, const std::string& source = "modalities",
                            const std::string& field = "modalities");

// The two sizes of the network (docs/model.md).
enum class Preset { kCompact, kPaper };
inline constexpr EnumNames<Preset, 2> kPresetNames{{{Preset::kPaper, "paper"}, {Preset::kCompact, "compact"}}};
std::string_view PresetName(Preset p);  // "compact", "paper"
std::optional<Preset> PresetFromName(std::string_view name);
// PresetFromName, or an InputError naming the source, the field and the value.
Preset ParsePreset(const std::string& name, const std::string& source, const std::string& field);

struct ModelConfig {
  model::Preset preset = model::Preset::kCompact;
  bool face = true, imu = true, depth = true;  // modalities (one = a unimodal baseline)
  int num_classes = 9;
  // Inputs (from the dataset): features per row, elapsed time included.
  int face_in = 1405, imu_in = 11;
  // Each landmark as its displacement from the window's first frame with landmarks (the
  // first row whose coordinates are not all zero) instead of its position: what a reach
  // does, not where the person sits. Rows without landmarks stay zero. Off in both presets;
  // `train --face-relative` or the recipe search turns it on (docs/model.md).
  bool face_relative = false;
  // Each frame's landmarks in the frame's own reference: centred on their mean and divided
  // by their RMS distance from it (LandmarksInOwnFrame, networks.h), before the positions'
  // or displacements' standardisation. Where the person sits in the image and how large
  // they appear (camera distance, body size) leave the input; the pose's shape stays.
  // Off in both presets; `train --face-per-frame` (docs/model.md). Artefacts without the
  // key predate it (false).
  bool face_per_frame = false;
  int depth_width = 256, depth_height = 188;
  // Sequence branches: bidirectional LSTM (hidden per direction) + multi-head self-attention.
  int face_hidden = 1024, face_heads = 8;
  int imu_hidden = 256, imu_heads = 8;
  // Depth branch: optional input average pooling, the paper's two conv blocks, a fully
  // connected layer to the frame's latent vector (+ elapsed time), an LSTM over frames.
  int depth_input_pool = 1;
  // Each frame as its change from the window's first frame (pixels valid in both, 0
  // elsewhere) instead of as it is: the static scene dominates raw frames and leaves the
  // branch on its initial plateau (docs/model.md). Both presets; artefacts without the key
  // predate it (false).
  bool depth_relative = true;
  // How the training frames were cropped (the dataset's features::DepthCropRule; "": a
  // dataset from before the rule was recorded). The streaming predictor crops by its own
  // rule and refuses a depth model of another; so does offline evaluation on a dataset of
  // another (DepthCropMatches).
  std::string depth_crop;
  // The IMU channel groups the model learnt from (the dataset's imu_groups, e.g. "accel,gyro"
  // from a 6-axis IMU; "": every group, as artefacts from before it was recorded). The
  // predictor joins and feeds only those (the others zero, as in training), and a recording
  // that lacks one of them is refused, naming it.
  std::string imu_groups;
  unsigned ImuGroups() const;
  int conv1_filters = 8, conv1_kernel = 16, pool1_h = 2, pool1_w = 3;
  int conv2_filters = 16, conv2_kernel = 8, pool2_h = 8, pool2_w = 8;
  double conv_dropout = 0.25;
  int depth_latent = 2047;
  int depth_lstm_hidden = 2048;
  // Late-fusion classifier: hidden sizes and their dropouts (the paper: 0.6, 0.4, 0.2).
  std::vector<int> classifier_hidden = {1024, 256, 64};
  std::vector<double> classifier_dropout = {0.6, 0.4, 0.2};

  static ModelConfig For(model::Preset p);
  void SetModalities(const ModalitySet& m);
  ModalitySet Modalities() const;
  bool IsValid(SettingProblem* error) const;
  // Flattened size of the depth CNN's output for the configured image.
  int DepthFlatten() const;
  int FusionWidth() const;
  // Whether frames cropped by `rule` are those the model learnt from (always without depth).
  bool DepthCropMatches(const std::string& rule) const { return !depth || depth_crop == rule; }
  // A crop rule as an error shows it: "" is the rule of before rules were recorded.
  static std::string DepthCropText(const std::string& rule);
  nlohmann::ordered_json ToJson() const;  // an object (keys in a stable order); .dump(2) for text
  static ModelConfig FromJson(const std::string& json);
  static ModelConfig FromJson(const nlohmann::json& j);
};

struct BranchCount {
  std::string name;
  long long ours = 0;
  long long paper = 0;  // 0 when the paper gives none
};

struct ModelInfo {
  std::vector<BranchCount> branches;  // face, motion, depth, classifier, total
  double flops_per_prediction = 0;    // multiply-adds x 2, batch 1, the default window
  double weight_bytes = 0;
  // The streaming predictor's decision, once the per-input work ran as inputs arrived
  // (docs/realtime.md): the reverse LSTM directions, attention and the classifier.
  double decision_flops = 0, decision_weight_bytes = 0;
  std::string Report() const;
};

// The network's size (from the tensor table, parameters.h: nothing is made) and its
// arithmetic per prediction; window: camera frames and IMU samples.
ModelInfo DescribeModel(const ModelConfig& config, int camera_frames = 7, int imu_samples = 50);

}  // namespace reachcast::model
