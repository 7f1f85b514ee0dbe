// Flags of the training recipe and the decision window, the same for every command that
// trains (train, compare, calibrate).
#pragma once

#include <CLI/CLI.hpp>

#include "reachcast/core/progress.h"
#include "reachcast/train/run.h"

namespace reachcast::app {

void AddWindowFlags(CLI::App* cmd, train::RunOptions* o);
void AddRecipeFlags(CLI::App* cmd, train::RunOptions* o);
// A comparison's log: each model's line logged, the epochs on the progress line (a terminal)
// and, with debug_epochs, at debug level too.
train::LogFn TrainingLog(ProgressLine* progress, bool debug_epochs = false);

}  // namespace reachcast::app
