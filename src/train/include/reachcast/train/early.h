// Early prediction: how good the decision is after only part of the motion has been seen
// (docs/study.md §9: act on the column early, refine to the cell as more arrives).
//
// A model is evaluated on prefixes of every motion's window: against the time observed
// after onset (0.1 s, 0.2 s, ... and the full motion) and against the fraction of the motion
// completed (observed time / annotated duration). A confidence-based stopping rule decides
// at the first prefix whose top probability reaches a threshold (at the full motion
// otherwise) and is scored the way the early-classification literature scores it: accuracy,
// earliness (mean fraction of the motion observed at the decision) and their harmonic
// mean, 2 a (1 - e) / (a + 1 - e).
//
// The dataset must hold windows at least as long as the motions (extract with, say,
// --window 2.6s); motions longer than the stored window are cut at it and counted.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/dataset/dataset.h"

namespace at {
class Tensor;  // torch::Tensor (kept out of this header: <torch/torch.h> is costly to compile)
}
namespace reachcast::model {
class ReachNet;
struct ModelConfig;
}  // namespace reachcast::model

namespace reachcast::train {

struct EarlyOptions {
  double step_s = 0.1;  // time axis: step, 2 step, ... up to the longest motion, then the full motion
  std::vector<double> fractions = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0};
  std::vector<double> thresholds = {0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99};
  int batch_size = 64;
  bool IsValid(SettingProblem* error) const;
};

struct EarlyPoint {
  double at = 0;  // seconds (time axis; -1 = the full motion) or fraction
  int n = 0;
  double mean_observed_s = 0;  // mean time observed over the motions (capped at each motion's end)
  double top1 = 0, macro_f1 = 0, column_accuracy = -1, row_accuracy = -1;
};

struct StoppingPoint {
  double threshold = 0;
  int n = 0;
  int at_full = 0;             // motions never confident enough, decided at the full motion
  double accuracy = 0;         // top-1 of the decisions
  double earliness = 0;        // mean (decision time / motion duration)
  double harmonic_mean = 0;    // 2 a (1 - e) / (a + 1 - e)
  double mean_decision_s = 0;  // after onset
  double mean_grace_s = 0;     // motion end minus decision time (inference not counted)
};

struct EarlyResult {
  std::string model;
  double horizon_s = 0;  // stored window
  int motions = 0, cut = 0;
  std::vector<EarlyPoint> by_time, by_fraction;
  std::vector<StoppingPoint> stopping;
  std::string Table() const;  // for a terminal
  // OUT/early_time.csv, early_fraction.csv, early_stopping.csv, early.json.
  void Write(const std::string& out) const;
};

// Evaluates `net` on the given motions (their full stored windows are loaded).
EarlyResult EvaluateEarly(model::ReachNet& net, const dataset::DatasetInfo& info, const std::vector<size_t>& motions,
                          const EarlyOptions& o = {});
// The same for any model: `probabilities` of a set of windows [N, K] (the deployed model of
// a run: network, trees or blend); `config` says which modalities and inputs it reads.
struct TensorSet;
using SetProbabilities = std::function<at::Tensor(const TensorSet&)>;
EarlyResult EvaluateEarly(const SetProbabilities& probabilities, const model::ModelConfig& config,
                          const dataset::DatasetInfo& info, const std::vector<size_t>& motions,
                          const EarlyOptions& o = {});

// The curves of a trained run (RUN/run.json + RUN/model.pt) on a dataset's test split (the
// run's dataset by default), written into OUT with a figure (early.png).
EarlyResult EarlyRun(const std::string& run, const std::string& dataset, const std::string& out,
                     const EarlyOptions& o = {});

}  // namespace reachcast::train
