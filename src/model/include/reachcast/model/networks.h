// The paper's networks (docs/study.md §7; choices in docs/model.md), defined once as
// TorchScript source in src/model/reachnet.ts.in: face and motion branches are a bidirectional
// LSTM followed by multi-head self-attention (mean-pooled over time); the depth branch runs
// the paper's CNN (Table 2) on every frame, joins the frame's elapsed time to its latent
// vector and runs an LSTM over the frames; the late-fusion classifier concatenates the
// branch outputs. A model with one modality is that branch with its own classifier (the
// unimodal baselines). This header is the typed C++ side: the batch, the network handle
// that training and evaluation use, and the helpers around them.
#pragma once

#include <torch/script.h>
#include <torch/torch.h>

#include <sstream>
#include <string>

#include "reachcast/model/config.h"
#include "reachcast/model/parameters.h"

namespace reachcast::model {

// A batch of windows, rows as the dataset stores them (elapsed time last in each row).
// Windows of different lengths are padded at the end to the longest; their lengths say how
// many rows each one holds, and the networks ignore the rest (masks in the attention and
// the time mean, each window's own last step in the LSTMs): a padded window gets the logits
// it gets alone.
struct Batch {
  torch::Tensor face;    // [B, T_cam, face_in]
  torch::Tensor imu;     // [B, T_imu, imu_in]
  torch::Tensor depth;   // [B, T_cam, H * W + 1]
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
// Landmark rows xyz [B, T, 3L] (no elapsed-time column) in each row's own reference: the
// row's landmarks centred on their mean and divided by their RMS distance from it
// (ModelConfig::face_per_frame; the network's face_in_frame, reachnet.ts.in, computes the
// same). Rows without landmarks stay zero.
torch::Tensor LandmarksInOwnFrame(const torch::Tensor& xyz);
// Landmark rows as the dataset stores them ([B, T, 3L + 1], elapsed time last), copied with
// their coordinates in each row's own reference (LandmarksInOwnFrame); elapsed time as is.
torch::Tensor FaceRowsInOwnFrame(const torch::Tensor& rows);

// The TorchScript source of the network for a configuration: src/model/reachnet.ts.in, the
// network's one definition, with its template directives applied (definition.cpp).
std::string TorchScriptSource(const ModelConfig& c);

// Logits [B, K] of a batch through a module of that definition: its forward, or
// forward_lengths when the batch holds windows of different lengths. `source` names the
// module in errors (an artefact that predates forward_lengths).
torch::Tensor ForwardBatch(torch::jit::Module& module, const Batch& b, const std::string& source);

// The network: a TorchScript module compiled from the one definition, holding the weights
// and the normalisation, trained through autograd and saved as it is (the checkpoint, the
// run's model.pt and the deployment artefact are the same format). ReachNet is the shared
// handle (as LibTorch's module holders: copies share the network).
class ReachNetImpl {
 public:
  // A new network: the definition compiled for `c`, its parameters initialised as LibTorch's
  // layers (nn::LSTM, nn::MultiheadAttention, nn::Conv2d, nn::Linear) initialise theirs,
  // with the same draws from torch's generator in the same order.
  explicit ReachNetImpl(const ModelConfig& c);
  // A saved network (Serialized's bytes in a file). InputError naming the file when it is
  // not one; a file LibTorch's torch::save wrote from the C++ modules of earlier versions is
  // refused with the remedy (train again).
  static std::shared_ptr<ReachNetImpl> Load(const std::string& path);

  // Logits [B, num_classes]; autograd records it unless the caller turned gradients off.
  torch::Tensor forward(const Batch& b);
  // Normalisation of the inputs (from the training split), saved with the model. Landmarks:
  // face_mean and face_sd hold 3 values (per coordinate x, y, z, the same for every
  // landmark) or 3 per landmark (x, y, z of landmark 0, then landmark 1, ...).
  void SetNormalization(const std::vector<double>& imu_mean, const std::vector<double>& imu_sd,
                        const std::vector<double>& face_mean, const std::vector<double>& face_sd, double depth_mean,
                        double depth_sd);
  std::vector<torch::Tensor> parameters() const;
  // The module's parameters of one block of the tensor table (parameters.h), or of all.
  long long CountParameters(std::optional<Block> block = std::nullopt) const;
  void train(bool on = true);
  void eval() { train(false); }
  bool is_training() const;
  void to(const torch::Device& device);
  torch::Device device() const;
  // The weights and buffers of another network of the same configuration, copied in place
  // (an optimiser holding these parameters keeps them). InputError naming `source` when the
  // other lacks one of them.
  void CopyFrom(const ReachNetImpl& other, const std::string& source = "network");
  // The module's bytes (what Load reads), serialised in memory so that outputs are written
  // atomically.
  std::string Serialized() const;
  torch::jit::Module& module() { return module_; }
  const torch::jit::Module& module() const { return module_; }

  ModelConfig config;
  // Training only: each branch's output is zeroed for a sample with this probability (at
  // least one branch kept), so that the fusion classifier learns to decide from every branch
  // alone as well as together (ModDrop). A training option, not part of the model.
  double modality_dropout = 0.0;

 private:
  ReachNetImpl(torch::jit::Module m, ModelConfig c) : config(std::move(c)), module_(std::move(m)) {}
  torch::jit::Module module_;
};

class ReachNet {
 public:
  ReachNet(std::nullptr_t) {}
  explicit ReachNet(const ModelConfig& c) : impl_(std::make_shared<ReachNetImpl>(c)) {}
  explicit ReachNet(std::shared_ptr<ReachNetImpl> impl) : impl_(std::move(impl)) {}
  ReachNetImpl* operator->() const { return impl_.get(); }
  ReachNetImpl& operator*() const { return *impl_; }
  explicit operator bool() const { return impl_ != nullptr; }

 private:
  std::shared_ptr<ReachNetImpl> impl_;
};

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
