// The folds inside a fit's motions (private to train/): the inner validation part that
// stops a fit early, and inner folds of whole participants for the recipe search and the
// candidates' choice. The protocol's outer folds are PlanProtocol's (protocol.h).
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "reachcast/dataset/dataset.h"
#include "reachcast/train/trainer.h"

namespace reachcast::train {

// The motions' labels, in the order of idx.
std::vector<int> Labels(const dataset::DatasetInfo& info, const std::vector<size_t>& idx);

// The inner validation part of `fit` (early stopping, the recipe search): a stratified
// val_fraction of its motions, or (by_participant, when `fit` has three or more
// participants) that share of its participants, whole and seeded, so that the fit is judged
// on people it has not seen.
void InnerSplit(const dataset::DatasetInfo& info, const std::vector<size_t>& fit, const TrainOptions& o,
                bool by_participant, std::vector<size_t>* tr, std::vector<size_t>* va);

// Inner folds: (training part, validation part) each.
using InnerFolds = std::vector<std::pair<std::vector<size_t>, std::vector<size_t>>>;

// `fit` in k inner folds of whole participants (seeded, as even as the people allow): each
// fold's validation part is its people's motions, its training part everyone else's. Empty
// when `fit` has fewer than three participants. The recipe search's participant folds.
InnerFolds ParticipantFolds(const dataset::DatasetInfo& info, const std::vector<size_t>& fit, int k, uint64_t seed);

}  // namespace reachcast::train
