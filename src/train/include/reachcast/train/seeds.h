// The same run made with several seeds (`train --seeds 1,2,3`), and each model's mean and SD
// over them. One seed decides the split and folds (the paper protocol), the inner validation
// folds, the networks' initial weights and batches and the trees' subsamples; on small data the
// network's score moves more from one seed to the next than between most recipes (docs/model.md,
// "The deployed model"), so a recipe is judged on several seeds, as calibrate judges a simulator
// change on several cohorts.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "reachcast/train/run.h"

namespace reachcast::train {

// "1,2,3" -> {1, 2, 3}: two or more distinct seeds. InputError naming `flag` otherwise.
std::vector<uint64_t> ParseSeedList(const std::string& text, const std::string& flag);

struct SeedRuns {
  Protocol protocol = Protocol::kPaper;
  std::vector<uint64_t> seeds;
  std::vector<RunSummary> runs;  // one per seed, in order
  // One row per model (deployed, then each candidate fitted): each seed's top-1 / macro-F1
  // (leave one participant out: over the people; paper: cross-validation and test split)
  // and their mean and SD over the seeds.
  std::string Table() const;
};

// Runs the protocol once per seed into OUT/seed<N>/ (each a complete run folder) and writes
// OUT/seeds.csv (seed, model, scored_on, top1, macro_f1; scored_on lopo, cv or test) and
// OUT/seeds.json (the same, and each model's mean and SD over the seeds).
SeedRuns RunSeeds(const RunOptions& o, const std::vector<uint64_t>& seeds, const std::string& out,
                  const LogFn& log = {});

}  // namespace reachcast::train
