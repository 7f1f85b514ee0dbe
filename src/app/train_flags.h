// Flags of the training recipe and the decision window, the same for every command that
// trains (train, compare, calibrate).
#pragma once

#include <CLI/CLI.hpp>

#include "reachcast/core/progress.h"
#include "reachcast/train/run.h"

namespace reachcast::app {

// --preset, --modalities and --protocol as their types; a bad value is an InputError naming
// the flag and the value (status 2), like every other bad input.
CLI::Option* AddPresetFlag(CLI::App* cmd, model::Preset* p);
CLI::Option* AddModalitiesFlag(CLI::App* cmd, model::ModalitySet* m, const std::string& help);
CLI::Option* AddProtocolFlag(CLI::App* cmd, train::Protocol* p);
void AddWindowFlags(CLI::App* cmd, train::RunOptions* o);
void AddRecipeFlags(CLI::App* cmd, train::RunOptions* o);
// --threads (LibTorch's, per fit; default: this machine's cores) and --jobs (fits side by side
// in that many processes, jobs.h, whose children run this program: FitWorkerProgram).
void AddThreadFlags(CLI::App* cmd, train::RunOptions* o);
// The running reachcast-nn, which answers --fit-worker (main.cpp); "" where it cannot be read.
std::string FitWorkerProgram();
// A comparison's log: each model's line logged, the epochs on the progress line (a terminal)
// and, with debug_epochs, at debug level too.
train::LogFn TrainingLog(ProgressLine* progress, bool debug_epochs = false);

}  // namespace reachcast::app
