// The paper's networks in LibTorch (study.md section 7; choices in docs/model.md):
// face and motion branches are a bidirectional LSTM followed by multi-head self-attention
// (mean-pooled over time); the depth branch runs the paper's CNN (Table 2) on every frame,
// joins the frame's elapsed time to its latent vector and runs an LSTM over the frames;
// the late-fusion classifier concatenates the branch outputs. A model with one modality is
// that branch with its own classifier (the unimodal baselines).
#pragma once

#include <torch/torch.h>

#include <sstream>
#include <string>

#include "reachcast/model/config.h"

namespace reachcast::model {

// A batch of windows, rows as the dataset stores them (elapsed time last in each row).
// Windows of different lengths are padded at the end to the longest; their lengths say how
// many rows each one holds, and the networks ignore the rest (masks in the attention and
// the time mean, each window's own last step in the LSTMs): a padded window gets the logits
// it gets alone.
struct Batch {
  torch::Tensor face;   // [B, T_cam, face_in]
  torch::Tensor imu;    // [B, T_imu, imu_in]
  torch::Tensor depth;  // [B, T_cam, H * W + 1]
  torch::Tensor labels;  // [B] int64
  // [B] int64, each in 1..T; undefined: every window holds all T rows.
  torch::Tensor face_lengths, imu_lengths, depth_lengths;
  // The same batch on another device (the network's: training on a GPU takes CPU batches).
  Batch To(const torch::Device& device) const;
};

// Lengths that say nothing (every window full) are dropped, so that uniform batches take
// the unmasked path.
torch::Tensor NormalizeLengths(const torch::Tensor& lengths, int64_t rows);
// Each window's first row with a reading: values [B, T, C] (no elapsed-time column) ->
// [B, 1, C], the first row whose values are not all zero (row 0 when none is).
torch::Tensor FirstRowWithReading(const torch::Tensor& values);

struct SequenceBranchImpl : torch::nn::Module {
  SequenceBranchImpl(int input, int hidden, int heads);
  // [B, T, input] -> [B, 2 hidden]; lengths [B] (undefined: all T).
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& lengths = {});
  torch::nn::LSTM lstm{nullptr};
  torch::nn::MultiheadAttention attention{nullptr};
};
TORCH_MODULE(SequenceBranch);

struct DepthBranchImpl : torch::nn::Module {
  explicit DepthBranchImpl(const ModelConfig& c);
  // [B, T, H*W+1] -> [B, lstm hidden]: the hidden state after each window's last row.
  torch::Tensor forward(const torch::Tensor& rows, const torch::Tensor& lengths = {});
  // The per-frame part (CNN + latent), for work done as each frame arrives.
  torch::Tensor Frame(const torch::Tensor& images);  // [N, 1, H, W] -> [N, latent]
  ModelConfig c;
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};
  torch::nn::MaxPool2d pool1{nullptr}, pool2{nullptr};
  torch::nn::Dropout drop{nullptr};
  torch::nn::Linear fc{nullptr};
  torch::nn::LSTM lstm{nullptr};
};
TORCH_MODULE(DepthBranch);

struct ReachNetImpl : torch::nn::Module {
  explicit ReachNetImpl(const ModelConfig& c);
  // Logits [B, num_classes].
  torch::Tensor forward(const Batch& b);
  // Normalisation of the inputs (from the training split), saved with the model.
  void SetNormalization(const std::vector<double>& imu_mean, const std::vector<double>& imu_sd,
                        const std::vector<double>& face_mean, const std::vector<double>& face_sd, double depth_mean,
                        double depth_sd);
  ModelConfig config;
  // Training only: each branch's output is zeroed for a sample with this probability (at
  // least one branch kept), so that the fusion classifier learns to decide from every branch
  // alone as well as together (ModDrop). A training option, not part of the model.
  double modality_dropout = 0.0;
  SequenceBranch face{nullptr}, imu{nullptr};
  DepthBranch depth{nullptr};
  torch::nn::Sequential classifier{nullptr};
  torch::Tensor imu_mean, imu_sd, face_mean, face_sd, depth_stats;
};
TORCH_MODULE(ReachNet);

long long CountParameters(torch::nn::Module& m);
// The device a module's parameters are on (the CPU for one without parameters).
torch::Device ModuleDevice(torch::nn::Module& m);

// What torch::save writes, as bytes, serialised in memory: outputs are then written atomically
// (core/atomic_file.h), and a failing disk never reaches LibTorch's zip writer, which throws
// from its destructor when its stream fails and so would end the process.
template <typename T>
std::string Serialized(const T& value) {
  std::ostringstream s;
  torch::save(value, s);
  return s.str();
}

}  // namespace reachcast::model
