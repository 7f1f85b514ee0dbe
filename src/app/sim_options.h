// Flags of the simulator, shared by `simulate` and `demo`.
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "reachcast/dataset/extract.h"
#include "reachcast/sim/simulator.h"

namespace reachcast::app {

struct SimFlags {
  sim::SimConfig config;
  sim::Difficulty difficulty = sim::Difficulty::kPaper;  // applied by ResolveSimFlags (SetDifficulty)
  std::string topic_map;
};

void AddSimFlags(CLI::App* cmd, SimFlags* f);
// Applies the difficulty and the topic map to the config and checks it; InputError naming
// the flag on a bad value.
void ResolveSimFlags(SimFlags* f);
// Runs the study with a progress line per bag, and prints the summary.
sim::SimSummary RunStudyWithProgress(const sim::SimConfig& config, const std::string& out);
// Extracts a dataset with a progress line per bag (on a terminal), and prints the summary.
dataset::ExtractSummary ExtractWithProgress(const dataset::ExtractOptions& options, const std::string& out);

}  // namespace reachcast::app
