// A run's options as JSON and back (records.cpp): run.json's "hyperparameters", and how a fit
// job (jobs.cpp) hands a run's options to another process.
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "reachcast/train/run.h"

namespace reachcast::train {

// Every option a run was started with that changes what it fits (not its dataset, its
// output folders or its distributed ranks).
nlohmann::ordered_json HyperparametersJson(const RunOptions& o);
// The options HyperparametersJson wrote, over `base` (what it does not hold: the dataset, the
// folders); an InputError naming `file` and the field for a missing or wrong value.
RunOptions RunOptionsFromHyperparameters(const nlohmann::json& j, const std::string& file, RunOptions base = {});

}  // namespace reachcast::train
