// Training and prediction of the networks on a dataset (LibTorch, CPU or CUDA when present).
// Adam, class-weighted cross-entropy, early stopping on the validation macro-F1, explicit
// seed, per-epoch progress, checkpoints (model + optimizer + state) written atomically and
// resumable.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/dataset/dataset.h"
#include "reachcast/model/networks.h"
#include "reachcast/train/distributed.h"
#include "reachcast/train/options.h"

namespace reachcast::train {

// The windows of some motions as tensors (rows as stored).
struct TensorSet {
  model::Batch data;
  std::vector<size_t> motions;  // indices into the dataset's motions
  int64_t size() const { return data.labels.defined() ? data.labels.size(0) : 0; }
  int64_t camera_rows() const;
  int64_t imu_rows() const;
  // Some windows, cut to the longest of them.
  TensorSet Select(const std::vector<int64_t>& rows) const;
  // The first rows of every window (views; rows beyond those stored are an error); a
  // shorter window keeps all it has.
  TensorSet Prefix(Observation o) const;
};
// Windows of different lengths are padded at the end and their lengths kept (model::Batch).
// InputError when a modality is absent or a window empty, or when the longest window holds
// fewer rows than `limit` asks for. Only the first `limit` rows of each window are kept.
TensorSet LoadTensors(const dataset::DatasetInfo& info, const std::vector<size_t>& motions, const model::ModelConfig& c,
                      Observation limit = {});

struct TrainResult {
  model::ReachNet net{nullptr};
  std::vector<EpochLog> log;
  int best_epoch = 0;
  double best_val_macro_f1 = -1;
  bool resumed = false;
  int restarts = 0;  // new initialisations after the initial plateau (TrainOptions::plateau_restarts)
};

using EpochFn = std::function<void(const EpochLog&)>;

// The normalisation a network trained on `train` gets, and the unit of the augmentation's
// noise: the dataset's, with the landmarks' figures replaced by the run's own (positions:
// mean and SD per landmark coordinate over the training rows with landmarks; relative
// landmarks: one SD per axis of the displacements from the window's first row).
// (A face_per_frame model's statistics are those of the landmarks in each row's own
// reference, as the network takes them.)
dataset::Normalization RunNormalization(const model::ModelConfig& config, const TensorSet& train,
                                        const dataset::Normalization& norm);
// The unit of the augmentation's noise, which is added to the recordings' values: the
// network's scale (RunNormalization), with a face_per_frame model's landmark SDs multiplied
// by the training rows' median spread of landmarks about their mean (back in the
// recordings' units).
dataset::Normalization AugmentationUnits(const model::ModelConfig& config, const TensorSet& train,
                                         const dataset::Normalization& scale);

// Trains on `train`, stopping early on `val`. With a checkpoint path, the state is saved
// after every epoch (atomically) and an existing checkpoint is resumed.
TrainResult Train(const model::ModelConfig& config, const TrainOptions& o, const TensorSet& train, const TensorSet& val,
                  const dataset::Normalization& norm, const std::string& checkpoint = "", const EpochFn& on_epoch = {});

// Class probabilities [N, K] (softmax), in batches, eval mode, no gradients.
torch::Tensor PredictProbabilities(model::ReachNet& net, const TensorSet& s, int batch_size = 64);

// Stratified k folds of the given labels: fold index per position.
std::vector<int> StratifiedFolds(const std::vector<int>& labels, int k, uint64_t seed);

}  // namespace reachcast::train
