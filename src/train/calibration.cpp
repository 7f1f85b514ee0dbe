// The simulator's calibration against the paper's Table 3 (calibration.h): each model's scores
// beside the paper's, errors shared between modalities, and the means over cohorts.
#include "reachcast/train/comparison.h"
#include "reachcast/train/calibration.h"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <sstream>

#include "reachcast/core/error.h"

namespace reachcast::train {

namespace {
// The comparison names fusion by its modalities; the calibration's tables and flags say "fusion".
constexpr const char* kFusion = "face+imu+depth";
std::string TableName(const std::string& model) { return model == kFusion ? "fusion" : model; }
}  // namespace

std::vector<std::string> ParseCalibrationModels(const std::string& list, const std::string& source,
                                                const std::string& field) {
  std::vector<std::string> asked;
  std::stringstream in(list);
  std::string item;
  while (std::getline(in, item, ',')) {
    const std::string name = item == "fusion" ? kFusion : item;
    bool known = false;
    for (const study::PaperScores& p : study::PaperTable3()) known = known || p.model == name;
    if (!known) {
      throw InputError(source, field, list, "'" + item + "' is not one of face, imu, depth, fusion");
    }
    if (std::find(asked.begin(), asked.end(), name) != asked.end()) {
      throw InputError(source, field, list, "'" + item + "' is named twice");
    }
    asked.push_back(name);
  }
  if (asked.empty()) throw InputError(source, field, list, "names no model: give a subset of face, imu, depth, fusion");
  std::vector<std::string> ordered;  // Table 3's order
  for (const study::PaperScores& p : study::PaperTable3()) {
    if (std::find(asked.begin(), asked.end(), p.model) != asked.end()) ordered.push_back(p.model);
  }
  return ordered;
}

model::ModalitySet CalibrationModalities(const std::string& model) {
  return model::ParseModalities(model, "calibration", "model");
}

std::vector<std::string> Calibration::NotRun() const {
  std::vector<std::string> out;
  for (const CalibrationRow& r : rows) {
    if (!r.ran) out.push_back(TableName(r.model));
  }
  return out;
}

bool CalibrationRow::Within(double tolerance) const { return std::abs(macro_f1 - paper.macro_f1) <= tolerance + 1e-12; }

namespace {

// A model's row: its network's scores (the folds' means, or the test split's without folds)
// beside the paper's, and its trees' macro-F1.
CalibrationRow RowFor(const study::PaperScores& p, const ComparisonRow& net, const ComparisonRow* trees) {
  CalibrationRow row;
  row.model = p.model;
  row.paper = p;
  const RunSummary& s = net.summary;
  row.from_cv = !s.folds.empty();
  row.test_macro_f1 = s.test.macro_f1;
  if (row.from_cv) {
    row.macro_f1 = s.cv_macro_f1.mean;
    row.precision = s.cv_macro_precision.mean;
    row.recall = s.cv_macro_recall.mean;
    row.ovr_accuracy = s.cv_ovr.mean;
    row.top1 = s.cv_top1.mean;
  } else {
    row.macro_f1 = s.test.macro_f1;
    row.precision = s.test.macro_precision;
    row.recall = s.test.macro_recall;
    row.ovr_accuracy = s.test.ovr_accuracy;
    row.top1 = s.test.top1;
  }
  if (trees) {
    row.baseline_macro_f1 =
        trees->summary.folds.empty() ? trees->summary.test.macro_f1 : trees->summary.cv_macro_f1.mean;
  }
  return row;
}

// Shared errors of the single modalities' networks (all but fusion, the last) on the test
// split: the same motions in the same order, one protocol plan for the whole comparison.
std::vector<SharedErrors> SharedErrorsOf(const std::vector<CalibrationRow>& rows,
                                         const std::vector<const Metrics*>& tests) {
  std::vector<SharedErrors> shared;
  for (size_t i = 0; i + 1 < tests.size(); ++i) {
    for (size_t j = i + 1; j + 1 < tests.size(); ++j) {
      if (!tests[i] || !tests[j]) continue;  // not run
      const Metrics &x = *tests[i], &y = *tests[j];
      if (x.truth.empty() || x.truth != y.truth) continue;  // Evaluate keeps as many predictions
      SharedErrors e;
      e.a = rows[i].model;
      e.b = rows[j].model;
      e.n = static_cast<int>(x.truth.size());
      int wa = 0, wb = 0, both = 0;
      for (size_t k = 0; k < x.truth.size(); ++k) {
        const bool a = x.predicted[k] != x.truth[k], b = y.predicted[k] != y.truth[k];
        wa += a, wb += b, both += a && b;
      }
      e.wrong_a = static_cast<double>(wa) / e.n;
      e.wrong_b = static_cast<double>(wb) / e.n;
      e.both = static_cast<double>(both) / e.n;
      shared.push_back(e);
    }
  }
  return shared;
}

// The errors the single modalities share, as a Markdown section ("" without any).
std::string SharedErrorsMarkdown(const std::vector<SharedErrors>& shared) {
  std::string s;
  char buf[512];
  if (shared.empty()) return s;
  std::snprintf(buf, sizeof(buf),
                "\n## Errors shared between the modalities (test split, %d motions)\n\n"
                "Fusion adds little where the single networks fail on the same motions, much where they fail "
                "independently.\n\n| pair | wrong: first | wrong: second | wrong: both | both, if independent |\n"
                "|---|---|---|---|---|\n",
                shared.front().n);
  s += buf;
  for (const SharedErrors& e : shared) {
    std::snprintf(buf, sizeof(buf), "| %s, %s | %.3f | %.3f | %.3f | %.3f |\n", e.a.c_str(), e.b.c_str(), e.wrong_a,
                  e.wrong_b, e.both, e.Independent());
    s += buf;
  }
  return s;
}

}  // namespace

Calibration Calibrate(const std::vector<ComparisonRow>& rows, double tolerance,
                      const std::vector<std::string>& models) {
  Calibration c;
  c.tolerance = tolerance;
  std::vector<const Metrics*> tests;  // each model's network on the test split, in the table's order
  for (const study::PaperScores& p : study::PaperTable3()) {
    if (!models.empty() && std::find(models.begin(), models.end(), p.model) == models.end()) {
      CalibrationRow row;
      row.model = p.model;
      row.paper = p;
      row.ran = false;
      c.rows.push_back(row);
      tests.push_back(nullptr);
      continue;
    }
    const ComparisonRow* net = nullptr;
    const ComparisonRow* trees = nullptr;
    for (const ComparisonRow& r : rows) {
      if (r.name == (r.baseline ? BaselineRowName(p.model) : p.model)) (r.baseline ? trees : net) = &r;
    }
    if (!net) {
      throw InputError("comparison", "model", p.model,
                       models.empty() ? "missing: the calibration needs face, imu, depth and fusion"
                                      : "missing: the calibration was asked for it");
    }
    tests.push_back(&net->summary.test);
    c.rows.push_back(RowFor(p, *net, trees));
  }
  c.shared = SharedErrorsOf(c.rows, tests);
  std::vector<ComparisonRow> ran;  // the rows of the models that ran, with their trees
  for (const ComparisonRow& r : rows) {
    for (const CalibrationRow& m : c.rows) {
      if (m.ran && r.name == (r.baseline ? BaselineRowName(m.model) : m.model)) ran.push_back(r);
    }
  }
  c.paired = PairedOnTestSplit(ran);
  c.all_within = true;
  for (const CalibrationRow& r : c.rows) c.all_within = c.all_within && r.ran && r.Within(tolerance);
  const CalibrationRow& fusion = c.rows.back();
  c.fusion_best = fusion.ran;
  for (size_t i = 0; i + 1 < c.rows.size(); ++i) {
    if (c.rows[i].ran) c.fusion_best = c.fusion_best && fusion.macro_f1 >= c.rows[i].macro_f1;
  }
  return c;
}

std::string Calibration::Markdown() const {
  std::string s;
  char buf[512];
  const bool cv = !rows.empty() && rows.front().from_cv;
  std::snprintf(buf, sizeof(buf),
                "Macro-averaged over the 9 classes, one class against the rest; ours: the %s.\n\n"
                "| model | macro-F1 paper / ours | precision paper / ours | recall paper / ours | one-vs-rest "
                "accuracy paper / ours | top-1 ours | test macro-F1 | trees macro-F1 | within %.2f |\n"
                "|---|---|---|---|---|---|---|---|---|\n",
                cv ? "cross-validation mean" : "test split (no cross-validation)", tolerance);
  s += buf;
  for (const CalibrationRow& r : rows) {
    const std::string table_name = TableName(r.model);
    const char* name = table_name.c_str();
    if (!r.ran) {
      std::snprintf(buf, sizeof(buf), "| %s | %.2f / not run | %.2f / - | %.2f / - | %.2f / - | - | - | - | - |\n",
                    name, r.paper.macro_f1, r.paper.precision, r.paper.recall, r.paper.ovr_accuracy);
      s += buf;
      continue;
    }
    char trees[32] = "-";
    if (r.baseline_macro_f1 >= 0) std::snprintf(trees, sizeof(trees), "%.3f", r.baseline_macro_f1);
    std::snprintf(
        buf, sizeof(buf), "| %s | %.2f / %.3f | %.2f / %.3f | %.2f / %.3f | %.2f / %.3f | %.3f | %.3f | %s | %s |\n",
        name, r.paper.macro_f1, r.macro_f1, r.paper.precision, r.precision, r.paper.recall, r.recall,
        r.paper.ovr_accuracy, r.ovr_accuracy, r.top1, r.test_macro_f1, trees, r.Within(tolerance) ? "yes" : "no");
    s += buf;
  }
  const std::vector<std::string> skipped = NotRun();
  if (skipped.empty()) {
    std::snprintf(buf, sizeof(buf),
                  "\nEvery model within %.2f of the paper's macro-F1: %s. Fusion the best of the four: %s.\n",
                  tolerance, all_within ? "yes" : "no", fusion_best ? "yes" : "no");
    s += buf;
  } else {
    std::string list;
    for (const std::string& m : skipped) list += (list.empty() ? "" : ", ") + m;
    bool ran_within = true;
    for (const CalibrationRow& r : rows) ran_within = ran_within && (!r.ran || r.Within(tolerance));
    const std::string fusion_line = rows.back().ran ? std::string(" Fusion at or above the single models that ran: ") +
                                                          (fusion_best ? "yes." : "no.")
                                                    : "";
    std::snprintf(buf, sizeof(buf),
                  "\nNot run: %s, so the target (every model within %.2f, fusion the best) is not judged. The models "
                  "that ran within %.2f of the paper's macro-F1: %s.%s\n",
                  list.c_str(), tolerance, tolerance, ran_within ? "yes" : "no", fusion_line.c_str());
    s += buf;
  }
  s += SharedErrorsMarkdown(shared);
  if (!paired.empty()) {
    std::snprintf(buf, sizeof(buf),
                  "\n## Paired on the test split (%d motions)\n\n"
                  "Motion by motion: each model against its trees, the fusion against its best single branch. "
                  "McNemar's exact test asks whether the motions only one of the two got right split more unevenly "
                  "than chance would.\n\n| model | against | right | right, against | only the model | only the "
                  "other | McNemar exact p |\n|---|---|---|---|---|---|---|\n",
                  paired.front().n);
    s += buf;
    for (const PairedTest& t : paired) {
      std::snprintf(buf, sizeof(buf), "| %s | %s (%s) | %d | %d | %d | %d | %.3g |\n", t.model.c_str(),
                    t.against.c_str(), t.relation.c_str(), t.right, t.right_against, t.only_model, t.only_against, t.p);
      s += buf;
    }
  }
  return s;
}

std::string Calibration::Json() const {
  nlohmann::ordered_json j;
  j["tolerance"] = tolerance;
  j["all_within"] = all_within;
  j["fusion_best"] = fusion_best;
  j["models"] = nlohmann::json::array();
  for (const CalibrationRow& r : rows) {
    nlohmann::ordered_json m;
    m["model"] = r.model;
    m["ran"] = r.ran;
    m["from_cv"] = r.from_cv;
    m["paper"] = {{"macro_f1", r.paper.macro_f1},
                  {"precision", r.paper.precision},
                  {"recall", r.paper.recall},
                  {"ovr_accuracy", r.paper.ovr_accuracy}};
    if (r.ran) {
      m["ours"] = {{"macro_f1", r.macro_f1},         {"precision", r.precision}, {"recall", r.recall},
                   {"ovr_accuracy", r.ovr_accuracy}, {"top1", r.top1},           {"test_macro_f1", r.test_macro_f1}};
      if (r.baseline_macro_f1 >= 0) m["trees_macro_f1"] = r.baseline_macro_f1;
      m["within"] = r.Within(tolerance);
    } else {
      m["ours"] = nullptr;
      m["within"] = nullptr;
    }
    j["models"].push_back(m);
  }
  j["shared_errors"] = nlohmann::json::array();
  for (const SharedErrors& e : shared) {
    j["shared_errors"].push_back({{"a", e.a},
                                  {"b", e.b},
                                  {"test_motions", e.n},
                                  {"wrong_a", e.wrong_a},
                                  {"wrong_b", e.wrong_b},
                                  {"wrong_both", e.both},
                                  {"both_if_independent", e.Independent()}});
  }
  j["paired_test"] = nlohmann::json::array();
  for (const PairedTest& t : paired) {
    j["paired_test"].push_back({{"model", t.model},
                                {"against", t.against},
                                {"relation", t.relation},
                                {"test_motions", t.n},
                                {"right", t.right},
                                {"right_against", t.right_against},
                                {"only_model", t.only_model},
                                {"only_against", t.only_against},
                                {"mcnemar_exact_p", t.p}});
  }
  return j.dump(2) + "\n";
}

std::string CohortCalibration::Markdown() const {
  std::string s;
  char buf[512];
  if (cohorts.empty()) return s;
  std::string seed_list;
  for (uint64_t v : seeds) seed_list += (seed_list.empty() ? "" : ", ") + std::to_string(v);
  const double tol = cohorts.front().tolerance;
  std::snprintf(buf, sizeof(buf),
                "%zu cohorts (simulator seeds %s), each simulated, extracted and trained on its own. Macro-F1, "
                "ours as mean +- SD over the cohorts (each cohort's: %s).\n\n"
                "| model | paper | ours, mean +- SD | per cohort | trees, mean +- SD | within %.2f |\n"
                "|---|---|---|---|---|---|\n",
                cohorts.size(), seed_list.c_str(),
                cohorts.front().rows.empty() || cohorts.front().rows.front().from_cv ? "the cross-validation mean"
                                                                                     : "the test split",
                tol);
  s += buf;
  const size_t models = cohorts.front().rows.size();
  for (size_t i = 0; i < models; ++i) {
    const CalibrationRow& first = cohorts.front().rows[i];
    const std::string name = TableName(first.model);
    if (!first.ran) {
      std::snprintf(buf, sizeof(buf), "| %s | %.2f | not run | - | - | - |\n", name.c_str(), first.paper.macro_f1);
      s += buf;
      continue;
    }
    std::vector<double> ours, trees;
    std::string per;
    int within = 0;
    for (const Calibration& c : cohorts) {
      const CalibrationRow& r = c.rows.at(i);
      ours.push_back(r.macro_f1);
      if (r.baseline_macro_f1 >= 0) trees.push_back(r.baseline_macro_f1);
      within += r.Within(tol);
      std::snprintf(buf, sizeof(buf), "%s%.3f", per.empty() ? "" : " / ", r.macro_f1);
      per += buf;
    }
    const MeanSd o = Summarize(ours);
    char tr[48] = "-";
    if (!trees.empty()) {
      const MeanSd t = Summarize(trees);
      std::snprintf(tr, sizeof(tr), "%.3f +- %.3f", t.mean, t.sd);
    }
    std::snprintf(buf, sizeof(buf), "| %s | %.2f | %.3f +- %.3f | %s | %s | %d of %zu |\n", name.c_str(),
                  first.paper.macro_f1, o.mean, o.sd, per.c_str(), tr, within, cohorts.size());
    s += buf;
  }
  int fusion_best = 0, all_within = 0;
  for (const Calibration& c : cohorts) {
    fusion_best += c.fusion_best;
    all_within += c.all_within;
  }
  std::snprintf(
      buf, sizeof(buf),
      "\nEvery model within %.2f of the paper's macro-F1 in %d of %zu cohorts; fusion the best in %d of %zu.\n", tol,
      all_within, cohorts.size(), fusion_best, cohorts.size());
  s += buf;
  return s;
}

std::string CohortCalibration::Json() const {
  nlohmann::ordered_json j;
  j["seeds"] = seeds;
  nlohmann::ordered_json models = nlohmann::ordered_json::object();
  if (!cohorts.empty()) {
    for (size_t i = 0; i < cohorts.front().rows.size(); ++i) {
      const CalibrationRow& first = cohorts.front().rows[i];
      if (!first.ran) continue;
      std::vector<double> ours, trees;
      for (const Calibration& c : cohorts) {
        ours.push_back(c.rows.at(i).macro_f1);
        if (c.rows.at(i).baseline_macro_f1 >= 0) trees.push_back(c.rows.at(i).baseline_macro_f1);
      }
      const MeanSd o = Summarize(ours);
      nlohmann::ordered_json x = {
          {"paper_macro_f1", first.paper.macro_f1}, {"macro_f1", ours}, {"mean", o.mean}, {"sd", o.sd}};
      if (!trees.empty()) {
        const MeanSd t = Summarize(trees);
        x["trees"] = {{"macro_f1", trees}, {"mean", t.mean}, {"sd", t.sd}};
      }
      models[TableName(first.model)] = x;
    }
  }
  j["models"] = models;
  nlohmann::json each = nlohmann::json::array();
  for (const Calibration& c : cohorts) each.push_back(nlohmann::json::parse(c.Json()));
  j["cohorts"] = each;
  return j.dump(2) + "\n";
}

}  // namespace reachcast::train
