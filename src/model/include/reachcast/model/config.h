// Network configuration (no LibTorch here: this header is cheap to include).
// Presets (docs/model.md):
//   paper:   the layer sizes the paper states (study.md section 7)
//   compact: the same architecture small enough to train on 2 CPU cores in minutes
#pragma once

#include <string>
#include <vector>

namespace reachcast::model {

struct ModelConfig {
  std::string preset = "compact";
  bool face = true, imu = true, depth = true;  // modalities (one = a unimodal baseline)
  int num_classes = 9;
  // Inputs (from the dataset): features per row, elapsed time included.
  int face_in = 1405, imu_in = 11;
  // Each landmark as its displacement from the window's first frame with landmarks (the
  // first row whose coordinates are not all zero) instead of its position: what a reach
  // does, not where the person sits. Rows without landmarks stay zero. Off in both presets;
  // `train --relative face` or the recipe search turns it on (docs/model.md).
  bool face_relative = false;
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
  int conv1_filters = 8, conv1_kernel = 16, pool1_h = 2, pool1_w = 3;
  int conv2_filters = 16, conv2_kernel = 8, pool2_h = 8, pool2_w = 8;
  double conv_dropout = 0.25;
  int depth_latent = 2047;
  int depth_lstm_hidden = 2048;
  // Late-fusion classifier: hidden sizes and their dropouts (the paper: 0.6, 0.4, 0.2).
  std::vector<int> classifier_hidden = {1024, 256, 64};
  std::vector<double> classifier_dropout = {0.6, 0.4, 0.2};

  static ModelConfig Preset(const std::string& name);  // RC_CHECK on an unknown name; use IsPreset first
  static bool IsPreset(const std::string& name);
  // "face,imu,depth" -> flags; false with an error naming the bad entry.
  bool SetModalities(const std::string& list, std::string* error);
  std::string Modalities() const;
  bool IsValid(std::string* error) const;
  // Flattened size of the depth CNN's output for the configured image.
  int DepthFlatten() const;
  int FusionWidth() const;
  std::string ToJson() const;
  static ModelConfig FromJson(const std::string& json);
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

// Builds the network (LibTorch) and counts; window: camera frames and IMU samples.
ModelInfo DescribeModel(const ModelConfig& config, int camera_frames = 7, int imu_samples = 50);

}  // namespace reachcast::model
