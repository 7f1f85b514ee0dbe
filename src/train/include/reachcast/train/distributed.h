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
#include "reachcast/train/options.h"

namespace reachcast::train {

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
