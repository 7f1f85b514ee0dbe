// What a fit is asked to do, without LibTorch (cheap to include): the training options,
// the augmentation's and data-parallel training's, how much of a window is observed, and a
// fit's per-epoch record. The training itself is in trainer.h.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/dataset/dataset.h"
#include "reachcast/model/config.h"

namespace reachcast::train {

// Data-parallel training across processes (distributed.h), as the flags or a launcher give it.
struct DistributedOptions {
  int world_size = 1;  // 1: not distributed
  int rank = 0;
  std::string master = "127.0.0.1:29500";  // host:port of rank 0's rendezvous store
  int timeout_s = 120;
  // The rendezvous store runs outside (torchrun's agent hosts it on master: its workers see
  // TORCHELASTIC_USE_AGENT_STORE=True); every rank, rank 0 too, is then a client of it.
  bool store_hosted = false;
  bool enabled() const { return world_size > 1; }
  bool IsValid(SettingProblem* error) const;
};

// The rendezvous as a launcher gives it in the environment (PyTorch's env:// method):
// torchrun's WORLD_SIZE, RANK, MASTER_ADDR and MASTER_PORT; or SLURM's SLURM_NTASKS and
// SLURM_PROCID with MASTER_ADDR (and MASTER_PORT, default 29500) set in the job script.
// `get` reads a variable (nullptr: unset; std::getenv in the command). Returns false and
// leaves *o as it is when neither launcher's variables are set; *source names the launcher.
// InputError naming the variable and its text when a value is malformed, or when a launcher
// asks for several ranks without MASTER_ADDR.
bool FromLauncherEnvironment(const std::function<const char*(const char*)>& get, DistributedOptions* o,
                             std::string* source);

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

}  // namespace reachcast::train
