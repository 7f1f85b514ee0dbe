// Data-parallel training across processes (and machines) with LibTorch's distributed
// package: a TCP rendezvous store and a Gloo process group that all-reduces the gradients
// of every step. Every rank holds the whole model, starts from rank 0's weights, walks the
// same shuffled batches and computes the gradient of its share of each batch (rows r,
// r + world, ...); the averaged gradient then takes the same Adam step everywhere, so the
// ranks stay identical. Rank 0 writes the checkpoints and outputs.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <torch/types.h>

#include "reachcast/core/error.h"

namespace reachcast::train {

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

class ProcessGroup {
 public:
  // Blocks until every rank has joined (or the timeout passes: InputError naming --master).
  explicit ProcessGroup(const DistributedOptions& o);
  ~ProcessGroup();
  ProcessGroup(const ProcessGroup&) = delete;
  ProcessGroup& operator=(const ProcessGroup&) = delete;
  // In place: the mean over the ranks of each tensor.
  void AverageInPlace(std::vector<torch::Tensor>& tensors);
  // In place: rank 0's values everywhere.
  void BroadcastInPlace(std::vector<torch::Tensor>& tensors);
  int rank() const;
  int world_size() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace reachcast::train
