// The classical peer of the networks (`reachcast baseline`): gradient-boosted trees
// (XGBoost's C API) on the same windows, the same folds (PlanProtocol), the same seed and
// the same metrics code, so every network result is shown beside what a non-neural method
// gets on the same data.
//
// The features (BaselineFeatures) are model::TreeFeatures (reachcast/model/trees.h).
#pragma once

#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/model/trees.h"
#include "reachcast/train/run.h"

namespace reachcast::train {

struct BaselineOptions {
  std::string dataset;
  Protocol protocol = Protocol::kPaper;
  model::ModalitySet modalities;
  int folds = 10;
  double observe_s = 0;         // seconds after onset the trees see (0: the dataset's whole window)
  bool face_per_frame = false;  // landmarks in each row's own reference (ModelConfig::face_per_frame)
  uint64_t seed = 1;
  int threads = 2;
  int rounds = 200;  // boosting rounds (one tree per class each)
  int max_depth = 4;
  double eta = 0.1;
  double subsample = 0.8, colsample = 0.5;
  int forest = 0;  // model::TreeParams::forest: 0 boosting, N a random forest of N trees
  bool IsValid(SettingProblem* error) const;
  model::TreeParams Params() const;
};

struct TensorSet;  // trainer.h (LibTorch's tensors: kept out of this header)

using model::FeatureMatrix;
// The trees' features of a set of windows (model::TreeFeatures, every row they hold).
FeatureMatrix BaselineFeatures(const TensorSet& s, const model::ModelConfig& c);

// Writes OUT/metrics.json, OUT/predictions.csv (paper: test split), OUT/cv_folds.csv or
// OUT/lopo.csv and OUT/confusion.png (paper: test split).
RunSummary RunBaseline(const BaselineOptions& o, const std::string& out, const LogFn& log = {});

// The baseline beside a network run: the same dataset, protocol, folds, window, landmarks, seed
// and threads. The run's trees candidate is this baseline fold for fold (the same features,
// parameters and fits), so a run given RunOptions::trees_run writes it instead of a second fit.
BaselineOptions BaselineFor(const RunOptions& r);

// A baseline's fits, however made (RunBaseline's own, or a network run's trees candidate): the
// trees' probabilities of each fold's held motions and (paper's protocol) of the test split.
struct BaselineFits {
  struct Fold {
    const EvalFold* fold;
    torch::Tensor probs;
  };
  std::vector<Fold> folds;
  torch::Tensor test;
  size_t features = 0;  // columns of the feature matrix
};
// The baseline's run folder from its fits (RunBaseline's files) and its summary.
RunSummary WriteBaselineRun(const BaselineOptions& o, const dataset::DatasetInfo& info, const ProtocolPlan& plan,
                            const BaselineFits& fits, const std::string& out, const LogFn& log = {});

}  // namespace reachcast::train
