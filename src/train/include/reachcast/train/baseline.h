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
  bool IsValid(SettingProblem* error) const;
  model::TreeParams Params() const;
};

struct TensorSet;  // trainer.h (LibTorch's tensors: kept out of this header)

using model::FeatureMatrix;
// The trees' features of a set of windows (model::TreeFeatures, every row they hold).
FeatureMatrix BaselineFeatures(const TensorSet& s, const model::ModelConfig& c);

// Writes OUT/metrics.json, OUT/predictions.csv (paper: test split), OUT/cv_folds.csv or
// OUT/lopo.csv, OUT/confusion.png and OUT/baseline.json (parameters and features).
RunSummary RunBaseline(const BaselineOptions& o, const std::string& out, const LogFn& log = {});

}  // namespace reachcast::train
