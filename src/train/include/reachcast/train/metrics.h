// Honest classification metrics (docs/study.md §8). The paper's "accuracy" is the
// one-vs-rest accuracy averaged over classes, which for K classes equals
// 1 - 2 (1 - top1) / K: always reported next to the ordinary top-1 accuracy, labelled.
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

namespace reachcast::train {

struct ClassMetrics {
  std::string name;
  int support = 0;
  double precision = 0, recall = 0, f1 = 0;
};

struct Metrics {
  int n = 0, k = 0;
  double top1 = 0;          // ordinary accuracy
  double ovr_accuracy = 0;  // the paper's: one-vs-rest accuracy averaged over classes
  double macro_precision = 0, macro_recall = 0, macro_f1 = 0;  // one-vs-rest per class, averaged
  std::vector<ClassMetrics> classes;
  std::vector<std::vector<int>> confusion;         // [true][predicted] counts
  std::vector<std::vector<double>> precision_pct;  // [true][predicted] % of each predicted column (the paper's view)
  // Each motion's true and predicted class, in the order evaluated (not in ToJson).
  std::vector<int> truth, predicted;
  // Shelf layouts (9 classes in the 3 x 3 order): accuracy of the column (left / centre /
  // right) and of the row (top / middle / bottom) decisions; -1 otherwise.
  double column_accuracy = -1, row_accuracy = -1;
  nlohmann::ordered_json ToJson() const;  // an object (keys in a stable order); .dump(2) for text
};

// Undefined precision (a class never predicted) counts as 0, as scikit-learn's zero_division=0.
Metrics Evaluate(const std::vector<int>& truth, const std::vector<int>& predicted,
                 const std::vector<std::string>& names);

struct MeanSd {
  double mean = 0, sd = 0;
};
// Mean and SD (n - 1) of a metric over folds.
MeanSd Summarize(const std::vector<double>& values);

}  // namespace reachcast::train
