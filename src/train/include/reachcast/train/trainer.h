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

namespace reachcast::train {

// Training-time augmentation (TrainOptions::augment; augment.cpp): each motion replayed a
// little faster or slower from a slightly shifted onset (the same for all its modalities),
// its landmark and IMU excursions from the window's first row scaled, and noise added.
struct AugmentOptions {
  double stretch = 0.1;   // speed factor drawn from [1 - stretch, 1 + stretch]
  double shift_s = 0.03;  // onset moved by up to this many seconds either way
  double scale = 0.1;     // excursions from the first row scaled by [1 - scale, 1 + scale]
  double noise = 0.05;    // Gaussian noise, in units of the network's SD per channel (RunNormalization)
  bool IsValid(SettingProblem* error) const;
};

struct TrainOptions {
  int epochs = 40;
  int batch_size = 16;
  double learning_rate = 0;  // 0: the preset's (compact 3e-3, paper 1e-3)
  // Cosine annealing of the learning rate from its value at epoch 1 to 0 after `epochs`
  // (a stable last stretch on small data), every epoch run (no early stop; the best epoch on
  // validation is kept); false: constant.
  bool cosine_schedule = false;
  double weight_decay = 1e-4;
  // Fusion models: probability of dropping each branch's output per sample in training
  // (ReachNet::modality_dropout); ignored by single-branch models.
  double modality_dropout = 0.0;
  bool augment = false;
  AugmentOptions augmentation;
  int patience = 8;     // epochs without a better validation macro-F1 before stopping
  int min_epochs = 20;  // no early stop before (small models sit on a plateau first)
  // A fit whose training loss has not once gone below 0.99 ln(classes) by epoch min_epochs
  // never left the initial plateau (the depth branch does so from some initialisations:
  // docs/model.md); it starts over from a new initialisation (seed StreamSeed(seed, restart,
  // {attempt})), at most this many times. 0: never. Not with distributed training.
  int plateau_restarts = 2;
  double val_fraction = 0.15;  // of the training motions, stratified, for early stopping
  uint64_t seed = 1;
  int threads = 2;
  // Where the network trains: "cpu", or "cuda" / "cuda:N" with a LibTorch built with CUDA
  // (Debian's is not: there IsValid says so). Batches are assembled (and augmented) on the
  // CPU and moved; the trained network comes back on the CPU.
  std::string device = "cpu";
  // Anytime training (for early prediction): every batch is cut to a random observed time
  // drawn uniformly from [anytime_min_s, the stored window], so that one model predicts
  // from any prefix of the motion. Rates convert seconds into rows (the dataset's).
  bool anytime = false;
  double anytime_min_s = 0.1;
  double camera_hz = 15.0, imu_hz = 100.0;
  // Data-parallel across processes (distributed.h); world size 1: one process.
  DistributedOptions distributed;
  bool IsValid(SettingProblem* error) const;
};

// Why a device name cannot be trained on here ("" when it can): cpu, or cuda / cuda:N with
// a LibTorch built with CUDA and a GPU present; not with data-parallel training (Gloo, CPU).
std::string DeviceProblem(const std::string& device, bool distributed);
// The device name, checked; InputError naming FILE, FIELD and the text otherwise.
std::string ParseDevice(const std::string& text, const std::string& file, const std::string& field);

// The Adam learning rate a preset trains with when TrainOptions::learning_rate is 0: compact
// 3e-3, paper 1e-3.
double PresetLearningRate(const model::ModelConfig& c);

// How much of a window is observed: its first camera rows and IMU rows (0: all stored).
struct Observation {
  int camera_rows = 0, imu_rows = 0;
};
// The rows of the first `seconds` after onset: floor(seconds x rate), at least one each.
Observation ObserveSeconds(double seconds, double camera_hz, double imu_hz);
Observation ObserveSeconds(const dataset::DatasetInfo& info, double seconds);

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

// One epoch of a fit: the mean training loss (class-weighted cross-entropy, as optimised),
// the validation part's cross-entropy (unweighted) and macro-F1 (anytime models: the mean
// over four observed lengths), the learning rate it ran at and its wall time.
struct EpochLog {
  int epoch = 0;
  double loss = 0, val_macro_f1 = 0, seconds = 0;
  double val_loss = 0, learning_rate = 0;
};

// A fit's epochs as CSV (epoch, train_loss, val_loss, val_macro_f1, learning_rate, seconds),
// the form of RUN/history.csv and RUN/history/<fit>.csv; written atomically.
std::string HistoryCsv(const std::vector<EpochLog>& log);
void WriteHistory(const std::vector<EpochLog>& log, const std::string& path);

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
