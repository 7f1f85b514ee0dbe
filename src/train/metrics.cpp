// Classification metrics (metrics.h): top-1 beside the paper's one-vs-rest accuracy, macro
// precision, recall and F1, confusion, column and row accuracy.
#include "reachcast/train/metrics.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "reachcast/core/error.h"

namespace reachcast::train {

Metrics Evaluate(const std::vector<int>& truth, const std::vector<int>& pred, const std::vector<std::string>& names) {
  RC_CHECK(truth.size() == pred.size(), "truth and predictions differ in length");
  Metrics m;
  m.n = static_cast<int>(truth.size());
  m.k = static_cast<int>(names.size());
  m.truth = truth;
  m.predicted = pred;
  const int k = m.k;
  m.confusion.assign(k, std::vector<int>(k, 0));
  int correct = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    RC_CHECK(truth[i] >= 0 && truth[i] < k && pred[i] >= 0 && pred[i] < k, "class index out of range");
    ++m.confusion[truth[i]][pred[i]];
    correct += truth[i] == pred[i];
  }
  m.top1 = m.n ? static_cast<double>(correct) / m.n : 0.0;
  double ovr = 0;
  for (int c = 0; c < k; ++c) {
    int tp = m.confusion[c][c], fp = 0, fn = 0;
    for (int j = 0; j < k; ++j) {
      if (j == c) continue;
      fp += m.confusion[j][c];
      fn += m.confusion[c][j];
    }
    const int tn = m.n - tp - fp - fn;
    ClassMetrics cm;
    cm.name = names[c];
    cm.support = tp + fn;
    cm.precision = tp + fp ? static_cast<double>(tp) / (tp + fp) : 0.0;
    cm.recall = tp + fn ? static_cast<double>(tp) / (tp + fn) : 0.0;
    cm.f1 = cm.precision + cm.recall > 0 ? 2 * cm.precision * cm.recall / (cm.precision + cm.recall) : 0.0;
    m.macro_precision += cm.precision / k;
    m.macro_recall += cm.recall / k;
    m.macro_f1 += cm.f1 / k;
    ovr += m.n ? static_cast<double>(tp + tn) / m.n : 0.0;
    m.classes.push_back(cm);
  }
  m.ovr_accuracy = ovr / k;
  m.precision_pct.assign(k, std::vector<double>(k, 0.0));
  for (int p = 0; p < k; ++p) {
    int col = 0;
    for (int t = 0; t < k; ++t) col += m.confusion[t][p];
    for (int t = 0; t < k; ++t) m.precision_pct[t][p] = col ? 100.0 * m.confusion[t][p] / col : 0.0;
  }
  if (k == 9 && m.n > 0) {
    int col_ok = 0, row_ok = 0;
    for (size_t i = 0; i < truth.size(); ++i) {
      col_ok += truth[i] % 3 == pred[i] % 3;
      row_ok += truth[i] / 3 == pred[i] / 3;
    }
    m.column_accuracy = static_cast<double>(col_ok) / m.n;
    m.row_accuracy = static_cast<double>(row_ok) / m.n;
  }
  return m;
}

MeanSd Summarize(const std::vector<double>& v) {
  MeanSd s;
  if (v.empty()) return s;
  for (double x : v) s.mean += x / v.size();
  if (v.size() > 1) {
    double q = 0;
    for (double x : v) q += (x - s.mean) * (x - s.mean);
    s.sd = std::sqrt(q / (v.size() - 1));
  }
  return s;
}

nlohmann::ordered_json Metrics::ToJson() const {
  nlohmann::ordered_json j;
  j["n"] = n;
  j["top1_accuracy"] = top1;
  j["ovr_accuracy_paper"] = ovr_accuracy;
  j["ovr_note"] = "the paper's accuracy: one-vs-rest accuracy averaged over classes = 1 - 2 (1 - top1) / K";
  j["macro_precision"] = macro_precision;
  j["macro_recall"] = macro_recall;
  j["macro_f1"] = macro_f1;
  if (column_accuracy >= 0) {
    j["column_accuracy"] = column_accuracy;
    j["row_accuracy"] = row_accuracy;
  }
  j["classes"] = nlohmann::json::array();
  for (const auto& c : classes) {
    j["classes"].push_back(
        {{"name", c.name}, {"support", c.support}, {"precision", c.precision}, {"recall", c.recall}, {"f1", c.f1}});
  }
  j["confusion_counts"] = confusion;
  j["confusion_precision_pct"] = precision_pct;
  return j;
}

}  // namespace reachcast::train
