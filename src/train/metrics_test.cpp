// Tests of the metrics against scikit-learn, and of the calibration's tables.
#include <gtest/gtest.h>

#include <tuple>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "reachcast/train/comparison.h"
#include "reachcast/core/error.h"
#include "reachcast/core/rng.h"
#include "reachcast/train/calibration.h"
#include "reachcast/train/metrics.h"
#include "test_util.h"

namespace reachcast::train {
namespace {

TEST(Metrics, EveryMetricEqualsScikitLearn) {
  Rng rng(3);
  std::vector<int> truth, pred;
  for (int i = 0; i < 300; ++i) {
    const int t = static_cast<int>(rng.Below(9));
    int p = t;
    const double u = rng.Uniform();
    if (u < 0.25)
      p = (t / 3) * 3 + static_cast<int>(rng.Below(3));  // same row
    else if (u < 0.4)
      p = static_cast<int>(rng.Below(9));
    if (p == 8 && u < 0.7) p = 7;  // class 8 rarely predicted
    truth.push_back(t);
    pred.push_back(p);
  }
  const std::vector<std::string> names = {"TL", "TC", "TR", "CL", "C", "CR", "BL", "BC", "BR"};
  const Metrics m = Evaluate(truth, pred, names);
  testing_util::ScratchDir dir("sk");
  std::ostringstream code;
  code << "import json\nfrom sklearn.metrics import accuracy_score, precision_recall_fscore_support, confusion_matrix\n"
       << "t=[";
  for (int x : truth) code << x << ",";
  code << "]\np=[";
  for (int x : pred) code << x << ",";
  code << "]\npr,rc,f1,sup=precision_recall_fscore_support(t,p,labels=list(range(9)),zero_division=0)\n"
       << "mp,mr,mf,_=precision_recall_fscore_support(t,p,labels=list(range(9)),average='macro',zero_division=0)\n"
       << "cm=confusion_matrix(t,p,labels=list(range(9)))\n"
       << "import numpy as np\novr=np.mean([accuracy_score(np.array(t)==c, np.array(p)==c) for c in range(9)])\n"
       << "print(json.dumps({'acc':accuracy_score(t,p),'mp':mp,'mr':mr,'mf':mf,'pr':pr.tolist(),'rc':rc.tolist(),"
       << "'f1':f1.tolist(),'cm':cm.tolist(),'ovr':float(ovr),"
       << "'col':accuracy_score([x%3 for x in t],[x%3 for x in p]),'row':accuracy_score([x//3 for x in t],[x//3 for x "
          "in p])}))\n";
  std::ofstream(dir / "sk.py") << code.str();
  std::string out;
  ASSERT_EQ(testing_util::RunCommand("/usr/bin/python3 " + (dir / "sk.py"), &out), 0) << out;
  const auto r = nlohmann::json::parse(out);
  EXPECT_NEAR(m.top1, r["acc"].get<double>(), 1e-12);
  EXPECT_NEAR(m.macro_precision, r["mp"].get<double>(), 1e-12);
  EXPECT_NEAR(m.macro_recall, r["mr"].get<double>(), 1e-12);
  EXPECT_NEAR(m.macro_f1, r["mf"].get<double>(), 1e-12);
  EXPECT_NEAR(m.ovr_accuracy, r["ovr"].get<double>(), 1e-12);
  EXPECT_NEAR(m.ovr_accuracy, 1.0 - 2.0 * (1.0 - m.top1) / 9.0, 1e-12);  // the identity of docs/study.md
  EXPECT_NEAR(m.column_accuracy, r["col"].get<double>(), 1e-12);
  EXPECT_NEAR(m.row_accuracy, r["row"].get<double>(), 1e-12);
  for (int c = 0; c < 9; ++c) {
    EXPECT_NEAR(m.classes[c].precision, r["pr"][c].get<double>(), 1e-12);
    EXPECT_NEAR(m.classes[c].recall, r["rc"][c].get<double>(), 1e-12);
    EXPECT_NEAR(m.classes[c].f1, r["f1"][c].get<double>(), 1e-12);
    for (int p = 0; p < 9; ++p) EXPECT_EQ(m.confusion[c][p], r["cm"][c][p].get<int>());
  }
  // The paper's confusion view: each predicted column sums to 100 %.
  for (int p = 0; p < 9; ++p) {
    double s = 0;
    for (int t = 0; t < 9; ++t) s += m.precision_pct[t][p];
    EXPECT_NEAR(s, 100.0, 1e-9);
  }
}

TEST(Metrics, MeanAndSdOverFolds) {
  const MeanSd s = Summarize({0.5, 0.7, 0.6});
  EXPECT_NEAR(s.mean, 0.6, 1e-12);
  EXPECT_NEAR(s.sd, 0.1, 1e-12);
}

// Several cohorts: each model's macro-F1 as mean and SD over them, per cohort, and in how many
// cohorts it is within the tolerance (face: only 0.600 is within 0.07 of 0.59).
TEST(Calibration, CohortsGiveEachModelsMeanAndSd) {
  auto cohort = [](double face, double fusion) {
    Calibration c;
    for (const auto& [name, f1, paper] :
         {std::tuple<std::string, double, double>{"face", face, 0.59}, {"face+imu+depth", fusion, 0.69}}) {
      CalibrationRow r;
      r.model = name;
      r.paper.macro_f1 = paper;
      r.macro_f1 = f1;
      r.from_cv = true;
      c.rows.push_back(r);
    }
    c.fusion_best = fusion >= face;
    return c;
  };
  CohortCalibration all;
  all.seeds = {1, 2, 3};
  all.cohorts = {cohort(0.5, 0.7), cohort(0.6, 0.8), cohort(0.7, 0.6)};
  const std::string md = all.Markdown();
  EXPECT_NE(md.find("| face | 0.59 | 0.600 +- 0.100 | 0.500 / 0.600 / 0.700 | - | 1 of 3 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| fusion | 0.69 | 0.700 +- 0.100 |"), std::string::npos) << md;
  EXPECT_NE(md.find("fusion the best in 2 of 3"), std::string::npos) << md;
  const auto j = nlohmann::json::parse(all.Json());
  EXPECT_NEAR(j["models"]["face"]["mean"].get<double>(), 0.6, 1e-12);
  EXPECT_NEAR(j["models"]["face"]["sd"].get<double>(), 0.1, 1e-12);
  EXPECT_EQ(j["cohorts"].size(), 3u);
}

TEST(Calibration, TableSetsOursBesideThePapersAndJudgesTheTarget) {
  // Cross-validated macro-F1 per model (the test split differs, to see which one is used).
  auto row = [](const std::string& name, double cv_f1, double test_f1, bool trees) {
    ComparisonRow r;
    r.name = name;
    r.baseline = trees;
    r.summary.folds.resize(10);
    r.summary.cv_macro_f1 = {cv_f1, 0.02};
    r.summary.cv_macro_precision = {cv_f1 + 0.01, 0.02};
    r.summary.cv_macro_recall = {cv_f1 - 0.01, 0.02};
    r.summary.cv_top1 = {cv_f1, 0.02};
    r.summary.cv_ovr = {1 - 2 * (1 - cv_f1) / 9, 0.01};
    r.summary.test.macro_f1 = test_f1;
    return r;
  };
  std::vector<ComparisonRow> rows = {
      row("face", 0.55, 0.9, false),  row("xgboost face", 0.5, 0.5, true),     row("imu", 0.70, 0.1, false),
      row("depth", 0.60, 0.1, false), row("face+imu+depth", 0.72, 0.1, false), row("imu,depth", 0.99, 0.9, false)};
  Calibration c = Calibrate(rows);
  ASSERT_EQ(c.rows.size(), 4u);
  EXPECT_EQ(c.rows[0].model, "face");
  EXPECT_DOUBLE_EQ(c.rows[0].macro_f1, 0.55);  // the CV mean, not the test split
  EXPECT_DOUBLE_EQ(c.rows[0].baseline_macro_f1, 0.5);
  EXPECT_DOUBLE_EQ(c.rows[0].paper.macro_f1, 0.59);
  EXPECT_TRUE(c.rows[0].from_cv);
  EXPECT_TRUE(c.all_within);  // 0.04, 0.04, 0.04, 0.03 from 0.59, 0.66, 0.64, 0.69
  EXPECT_TRUE(c.fusion_best);
  const std::string md = c.Markdown();
  EXPECT_NE(md.find("| fusion | 0.69 / 0.720 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| face | 0.59 / 0.550 |"), std::string::npos) << md;
  const auto j = nlohmann::json::parse(c.Json());
  EXPECT_EQ(j["models"].size(), 4u);
  EXPECT_EQ(j["models"][1]["model"], "imu");
  EXPECT_DOUBLE_EQ(j["models"][1]["paper"]["macro_f1"].get<double>(), 0.66);
  EXPECT_TRUE(c.shared.empty());  // no test predictions in these rows
  // Shared errors of the single modalities on the test split: face wrong on motions 0-1, IMU
  // on 1-2, depth on none of four.
  const std::vector<int> truth = {0, 1, 2, 3};
  std::vector<ComparisonRow> predicted = rows;
  auto predict = [&](const std::string& model, const std::vector<int>& pred) {
    for (auto& r : predicted) {
      if (r.name == model) r.summary.test = Evaluate(truth, pred, {"a", "b", "c", "d"});
    }
  };
  predict("face", {1, 0, 2, 3});
  predict("imu", {0, 2, 0, 3});
  predict("depth", {0, 1, 2, 3});
  predict("xgboost face", {3, 3, 3, 3});  // the trees are not in it
  c = Calibrate(predicted);
  ASSERT_EQ(c.shared.size(), 3u);
  EXPECT_EQ(c.shared[0].a, "face");
  EXPECT_EQ(c.shared[0].b, "imu");
  EXPECT_EQ(c.shared[0].n, 4);
  EXPECT_DOUBLE_EQ(c.shared[0].wrong_a, 0.5);
  EXPECT_DOUBLE_EQ(c.shared[0].wrong_b, 0.5);
  EXPECT_DOUBLE_EQ(c.shared[0].both, 0.25);
  EXPECT_DOUBLE_EQ(c.shared[0].Independent(), 0.25);
  EXPECT_EQ(c.shared[2].a, "imu");
  EXPECT_EQ(c.shared[2].b, "depth");
  EXPECT_DOUBLE_EQ(c.shared[2].both, 0.0);
  EXPECT_NE(c.Markdown().find("| face, imu | 0.500 | 0.500 | 0.250 | 0.250 |"), std::string::npos) << c.Markdown();
  EXPECT_EQ(nlohmann::json::parse(c.Json())["shared_errors"].size(), 3u);
  // The face against its trees, motion by motion (the fusion's row has no test decisions).
  ASSERT_EQ(c.paired.size(), 1u);
  EXPECT_NE(c.Markdown().find("| face | xgboost face (its tree baseline) | 2 | 1 | 1 | 0 | 1 |"), std::string::npos)
      << c.Markdown();
  EXPECT_EQ(nlohmann::json::parse(c.Json())["paired_test"][0]["only_model"], 1);
  // Beyond the tolerance, or fusion below a branch, and the verdicts say so.
  rows[2].summary.cv_macro_f1.mean = 0.80;
  c = Calibrate(rows);
  EXPECT_FALSE(c.all_within);
  EXPECT_FALSE(c.rows[1].Within(0.07));
  EXPECT_FALSE(c.fusion_best);
  // Without cross-validation the test split is ours.
  for (auto& r : rows) r.summary.folds.clear();
  c = Calibrate(rows);
  EXPECT_FALSE(c.rows[0].from_cv);
  EXPECT_DOUBLE_EQ(c.rows[0].macro_f1, 0.9);
  // A comparison without one of the four models is refused, naming it.
  rows.erase(rows.begin() + 3);
  try {
    Calibrate(rows);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("depth"), std::string::npos) << e.what();
  }
  // Asked for a subset (calibrate --models), the others are kept as not run and the target is
  // not judged; fusion is compared with the single models that ran.
  const std::vector<std::string> asked = ParseCalibrationModels("fusion,imu,face", "command line", "--models");
  ASSERT_EQ(asked, (std::vector<std::string>{"face", "imu", "face+imu+depth"}));
  c = Calibrate(rows, 0.07, asked);
  ASSERT_EQ(c.rows.size(), 4u);
  EXPECT_FALSE(c.rows[2].ran);
  EXPECT_EQ(c.rows[2].model, "depth");
  EXPECT_EQ(c.NotRun(), (std::vector<std::string>{"depth"}));
  EXPECT_FALSE(c.all_within);
  EXPECT_FALSE(c.fusion_best);  // the test split's: the face 0.9 above fusion's 0.1
  EXPECT_NE(c.Markdown().find("| depth | 0.64 / not run |"), std::string::npos) << c.Markdown();
  EXPECT_NE(c.Markdown().find("Not run: depth, so the target"), std::string::npos) << c.Markdown();
  EXPECT_TRUE(nlohmann::json::parse(c.Json())["models"][2]["ours"].is_null());
  EXPECT_FALSE(nlohmann::json::parse(c.Json())["models"][2]["ran"].get<bool>());
  EXPECT_EQ(CalibrationModalities("face+imu+depth").Count(), 3);
  EXPECT_TRUE(CalibrationModalities("imu").imu);
  c = Calibrate(rows, 0.07, {"imu", "face+imu+depth"});
  EXPECT_TRUE(c.fusion_best);  // 0.1 against the IMU's 0.1: the face did not run
  EXPECT_NE(c.Markdown().find("Fusion at or above the single models that ran: yes."), std::string::npos)
      << c.Markdown();
  c = Calibrate(rows, 0.07, {"face", "imu"});
  EXPECT_FALSE(c.fusion_best);  // fusion did not run
  // A model asked for but missing from the comparison, and bad lists, are named.
  for (const std::string& list : {"face,gaze", "face,face", ""}) {
    try {
      ParseCalibrationModels(list, "command line", "--models");
      FAIL() << "no error for '" << list << "'";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--models"), std::string::npos) << e.what();
    }
  }
  try {
    Calibrate(rows, 0.07, {"depth"});
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("asked for"), std::string::npos) << e.what();
  }
}

// The paired comparison on the test split: each model against its tree baseline, each fusion
// against the best of its single streams (here the face, by top-1; the depth is not one of the
// fusion's streams and scores higher), counted motion by motion; rows of other motions, or
// without a test split, are left out. p is McNemar's exact test of the motions only one got.
TEST(Comparison, PairsEachModelWithItsTreesAndEachFusionWithItsBestBranch) {
  const std::vector<int> truth = {0, 1, 2, 3, 0, 1, 2, 3, 0, 1};
  auto row = [&](const std::string& name, const std::string& streams, bool trees, const std::vector<int>& pred) {
    ComparisonRow r;
    r.name = trees ? BaselineRowName(name) : name;
    r.baseline = trees;
    r.modalities = model::ParseModalities(streams, "test", "--modalities");
    r.summary.test = Evaluate(truth, pred, {"a", "b", "c", "d"});
    if (!trees) r.summary.deployed = "blend";
    return r;
  };
  std::vector<ComparisonRow> rows = {
      row("face", "face", false, {0, 1, 2, 3, 0, 1, 2, 0, 0, 0}),          // 8 right
      row("face", "face", true, {0, 1, 2, 3, 0, 1, 2, 3, 0, 1}),           // 10
      row("imu", "imu", false, {1, 1, 2, 3, 0, 1, 2, 3, 1, 0}),            // 7
      row("depth", "depth", false, {0, 1, 2, 3, 0, 1, 2, 3, 0, 1}),        // 10, not the fusion's
      row("face+imu", "face,imu", false, {0, 1, 2, 3, 0, 1, 0, 0, 1, 1}),  // 7
  };
  const std::vector<PairedTest> p = PairedOnTestSplit(rows);
  ASSERT_EQ(p.size(), 2u);  // the face with its trees, the fusion with the face (no trees rows for the others)
  auto expect = [](const PairedTest& t, const std::string& model, const std::string& against,
                   const std::string& relation, std::vector<int> counts, double pvalue) {
    EXPECT_EQ(t.model, model);
    EXPECT_EQ(t.against, against);
    EXPECT_EQ(t.relation, relation);
    EXPECT_EQ(t.n, 10);
    EXPECT_EQ((std::vector<int>{t.right, t.right_against, t.only_model, t.only_against}), counts) << model;
    EXPECT_DOUBLE_EQ(t.p, pvalue) << model;
  };
  // The face's trees got the two motions it missed: 2 of 2 one way, p = 2 (1/4).
  expect(p[0], "face (deployed)", "xgboost face", "its tree baseline", {8, 10, 0, 2}, 0.5);
  // Only the fusion: motion 9; only the face: motions 6 and 8.
  expect(p[1], "face+imu (deployed)", "face (deployed)", "its best single branch", {7, 8, 1, 2}, 1.0);
  const std::string table = ComparisonTable(rows);
  EXPECT_NE(table.find("face+imu (deployed) against face (deployed) (its best single branch)"), std::string::npos)
      << table;
  EXPECT_NE(table.find("  7 and   8 of  10; only one:   1 and   2; p = 1.000"), std::string::npos) << table;
  EXPECT_NE(table.find("one motion is 0.100 of top-1"), std::string::npos) << table;
  // Other motions in one row (another split): that pair is not made; no test split: no table.
  rows[1].summary.test = Evaluate({0, 1, 2, 3, 0, 1, 2, 3, 0, 2}, {0, 1, 2, 3, 0, 1, 2, 3, 0, 1}, {"a", "b", "c", "d"});
  ASSERT_EQ(PairedOnTestSplit(rows).size(), 1u);
  EXPECT_EQ(PairedOnTestSplit(rows)[0].against, "face (deployed)");
  for (ComparisonRow& r : rows) r.summary.test = Metrics{};
  EXPECT_TRUE(PairedOnTestSplit(rows).empty());
  EXPECT_EQ(ComparisonTable(rows).find("paired on the test split"), std::string::npos);
}

}  // namespace
}  // namespace reachcast::train
