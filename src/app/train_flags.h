// Flags of the training recipe and the decision window, the same for every command that
// trains (train, compare, calibrate).
#pragma once

#include <CLI/CLI.hpp>

#include "reachcast/train/run.h"

namespace reachcast::app {

void AddWindowFlags(CLI::App* cmd, train::RunOptions* o);
void AddRecipeFlags(CLI::App* cmd, train::RunOptions* o);

}  // namespace reachcast::app
