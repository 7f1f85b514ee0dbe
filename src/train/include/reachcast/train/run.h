// The paper's evaluation protocol on a dataset: 10-fold cross-validation on the training
// split, then a model fit on the whole training split and tested on the held-out test split.
// Writes RUN/metrics.json, RUN/predictions.csv, RUN/cv_folds.csv, RUN/model.pt, RUN/run.json.
#pragma once

#include <functional>
#include <string>

#include "reachcast/model/config.h"
#include "reachcast/train/metrics.h"
#include "reachcast/train/trainer.h"

namespace reachcast::train {

struct RunOptions {
  std::string dataset;
  std::string preset = "compact";
  std::string modalities = "face,imu,depth";
  int folds = 10;  // 0 or 1: no cross-validation
  // "paper": the random test split + k-fold CV on the rest; "lopo": leave one participant
  // out (a robot meets users it was not trained on), every motion used.
  std::string protocol = "paper";
  TrainOptions train;
};

struct RunSummary {
  std::string protocol = "paper";
  std::vector<Metrics> folds;  // paper: CV folds; lopo: one per participant
  std::vector<int> fold_participants;  // lopo
  Metrics test;
  MeanSd cv_top1, cv_ovr, cv_macro_f1, cv_macro_precision, cv_macro_recall;
  double seconds = 0;
  std::string Report() const;
};

using LogFn = std::function<void(const std::string&)>;
RunSummary RunProtocol(const RunOptions& o, const std::string& out, const LogFn& log = {});

// The paper's comparison: the same protocol for several modality sets ("face", "imu",
// "face,imu,depth", ...), each into OUT/<name> (name: the set with '+'), and
// OUT/comparison.csv. Table() renders the rows for a terminal.
struct ComparisonRow {
  std::string name;
  RunSummary summary;
};
std::vector<ComparisonRow> RunComparison(const RunOptions& base, const std::vector<std::string>& modality_sets,
                                         const std::string& out, const LogFn& log = {});
std::string ComparisonTable(const std::vector<ComparisonRow>& rows);

// Loads RUN/run.json + RUN/model.pt and evaluates the motions of a dataset's split ("test",
// "train" or "all"); writes OUT/predictions.csv and OUT/metrics.json.
Metrics EvaluateRun(const std::string& run, const std::string& dataset, const std::string& split, const std::string& out);

}  // namespace reachcast::train
