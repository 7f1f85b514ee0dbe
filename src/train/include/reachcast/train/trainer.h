// Training and prediction of the networks on a dataset (LibTorch, CPU or CUDA when present).
// Adam, class-weighted cross-entropy, early stopping on the validation macro-F1, explicit
// seed, per-epoch progress, checkpoints (model + optimizer + state) written atomically and
// resumable.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reachcast/dataset/dataset.h"
#include "reachcast/model/networks.h"

namespace reachcast::train {

struct TrainOptions {
  int epochs = 40;
  int batch_size = 16;
  double learning_rate = 1e-3;
  double weight_decay = 1e-4;
  int patience = 8;             // epochs without a better validation macro-F1 before stopping
  double val_fraction = 0.15;   // of the training motions, stratified, for early stopping
  uint64_t seed = 1;
  int threads = 2;
  bool IsValid(std::string* error) const;
};

// The windows of some motions as tensors (rows as stored).
struct TensorSet {
  model::Batch data;
  std::vector<size_t> motions;  // indices into the dataset's motions
  int64_t size() const { return data.labels.defined() ? data.labels.size(0) : 0; }
  TensorSet Select(const std::vector<int64_t>& rows) const;
};
// InputError when a modality is absent or motions differ in row counts.
TensorSet LoadTensors(const dataset::DatasetInfo& info, const std::vector<size_t>& motions, const model::ModelConfig& c);

struct EpochLog {
  int epoch = 0;
  double loss = 0, val_macro_f1 = 0, seconds = 0;
};

struct TrainResult {
  model::ReachNet net{nullptr};
  std::vector<EpochLog> log;
  int best_epoch = 0;
  double best_val_macro_f1 = -1;
  bool resumed = false;
};

using EpochFn = std::function<void(const EpochLog&)>;

// Trains on `train`, stopping early on `val`. With a checkpoint path, the state is saved
// after every epoch (atomically) and an existing checkpoint is resumed.
TrainResult Train(const model::ModelConfig& config, const TrainOptions& o, const TensorSet& train, const TensorSet& val,
                  const dataset::Normalization& norm, const std::string& checkpoint = "", const EpochFn& on_epoch = {});

// Class probabilities [N, K] (softmax), in batches, eval mode, no gradients.
torch::Tensor PredictProbabilities(model::ReachNet& net, const TensorSet& s, int batch_size = 64);

// Stratified k folds of the given labels: fold index per position.
std::vector<int> StratifiedFolds(const std::vector<int>& labels, int k, uint64_t seed);

}  // namespace reachcast::train
