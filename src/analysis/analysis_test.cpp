// Tests of the motion analysis and the HTML report: the statistics against an independent
// Python oracle (scipy, statsmodels), the figures and the report's self-contained page.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "reachcast/analysis/analysis.h"
#include "reachcast/analysis/report.h"
#include "reachcast/core/error.h"
#include "reachcast/sim/simulator.h"
#include "test_util.h"

namespace reachcast::analysis {
namespace {

using testing_util::ScratchDir;

TEST(Analysis, AnovaAndTukeyEqualScipyOnTheStudysDurations) {
  ScratchDir dir("an");
  sim::SimConfig c;  // the paper's 6 x 7 sets, protocol only
  c.schedule_only = true;
  const sim::SimSummary s = sim::RunStudy(c, dir / "rec");
  const AnalysisResult r = AnalyzeDurations(s.annotations);
  const std::string script = dir / "oracle.py";
  std::ofstream(script) << R"(import csv, json, sys
from decimal import Decimal
from scipy.stats import f_oneway, tukey_hsd
names = "TL TC TR CL C CR BL BC BR".split()
g = {n: [] for n in names}
for row in csv.DictReader(open(sys.argv[1])):
    # exact differences: the absolute times do not fit a double to the nanosecond
    g[row["target"]].append(float(Decimal(row["end_s"]) - Decimal(row["onset_s"])))
groups = [g[n] for n in names]
a = f_oneway(*groups)
t = tukey_hsd(*groups)
print(json.dumps({"F": float(a.statistic), "p": float(a.pvalue), "tukey_p": t.pvalue.tolist()}))
)";
  std::string out;
  ASSERT_EQ(testing_util::RunCommand("/usr/bin/python3 " + script + " " + (dir / "rec/annotations.csv"), &out), 0)
      << out;
  const auto ref = nlohmann::json::parse(out);
  EXPECT_NEAR(r.anova.f, ref["F"].get<double>(), 1e-6);
  EXPECT_NEAR(r.anova.p, ref["p"].get<double>(), 1e-6);
  EXPECT_EQ(r.anova.df_between, 8);
  EXPECT_EQ(r.anova.df_within, 1512 - 9);
  for (const auto& p : r.tukey.pairs) EXPECT_NEAR(p.p_adj, ref["tukey_p"][p.i][p.j].get<double>(), 1e-4) << p.i << p.j;
}

TEST(Analysis, WritesTablesAndFiguresFromRecordings) {
  ScratchDir dir("an");
  sim::SimConfig c;
  c.participants = 1;
  c.sets = 1;
  c.protocol.repeats_per_region = 2;
  c.depth_mode = sim::DepthMode::kNfovBinned;
  sim::RunStudy(c, dir / "rec");
  AnalyzeOptions o;
  o.recordings = dir / "rec";
  const AnalysisResult r = RunAnalysis(o, dir / "out");
  EXPECT_EQ(r.sad_motions, 18);
  for (const char* f : {"table1.csv", "table1.json", "anova.json", "tukey.csv", "tukey.json", "reaching_times.png",
                        "tukey_shelf.png", "sad_all.png", "sad_by_region.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / (std::string("out/") + f))) << f;
  }
  const cv::Mat sad = cv::imread(dir / "out/sad_all.png");
  EXPECT_EQ(sad.cols, 320);  // the depth image's size, plus a caption band
  EXPECT_GT(sad.rows, 288);
  std::ifstream csv(dir / "out/table1.csv");
  std::string header, first;
  std::getline(csv, header);
  std::getline(csv, first);
  EXPECT_EQ(header, "region,n,mean_s,median_s,max_s,min_s,sd_s");
  EXPECT_EQ(first.substr(0, 5), "TL,2,");
  nlohmann::json tk;
  std::ifstream(dir / "out/tukey.json") >> tk;
  EXPECT_EQ(tk["pairs"].size(), 36u);
}

TEST(Analysis, ConfusionFigureIsWritten) {
  ScratchDir dir("cm");
  const std::vector<std::string> names = {"a", "b", "c"};
  WriteConfusionFigure(names, {{3, 1, 0}, {0, 2, 0}, {1, 0, 4}}, {{75, 33.3, 0}, {0, 66.7, 0}, {25, 0, 100}},
                       dir / "cm.png");
  const cv::Mat m = cv::imread(dir / "cm.png");
  EXPECT_GT(m.cols, 3 * 64);
  EXPECT_THROW(WriteConfusionFigure(names, {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {{100, 0, 0}, {0, 100, 0}, {0, 0, 100}},
                                    "/nonexistent/dir/cm.png"),
               InputError);
}

TEST(Analysis, ARegionWithoutMotionsIsAClearError) {
  std::vector<Annotation> rows(3);
  for (auto& a : rows) {
    a.target = Region::TL;
    a.onset = 0;
    a.end = kNsPerSecond;
  }
  EXPECT_THROW(AnalyzeDurations(rows), InputError);
}

// The report embeds every figure it finds (no external references), writes the tables out
// and names what it expected but did not find.
TEST(Report, OnePageWithEmbeddedFiguresAndTables) {
  ScratchDir dir("report");
  namespace fs = std::filesystem;
  fs::create_directories(dir / "runs/imu/early");
  fs::create_directories(dir / "analysis");
  const std::vector<std::string> names = {"A", "B", "C"};
  WriteConfusionFigure(names, {{3, 1, 0}, {0, 2, 0}, {1, 0, 4}}, {{75, 33.3, 0}, {0, 66.7, 0}, {25, 0, 100}},
                       dir / "runs/imu/confusion.png");
  WriteEarlyFigure("top-1", {{"imu", {0.1, 0.2}, {0.3, 0.5}}}, {{"imu", {0.5, 1.0}, {0.4, 0.6}}},
                   dir / "runs/imu/early/early.png");
  std::ofstream(dir / "runs/imu/metrics.json")
      << R"({"test": {"n": 11, "top1_accuracy": 0.8181, "ovr_accuracy_paper": 0.8787, "macro_f1": 0.8, "classes": [{"name": "A", "support": 4, "precision": 0.75, "recall": 0.75, "f1": 0.75}]},
             "cv": {"folds": 2, "top1": [0.5, 0.1], "ovr_accuracy_paper": [0.6, 0.1], "macro_f1": [0.4, 0.1]},
             "deployed": {"deployed": "trees", "reason": "trees validate higher", "validation": "3 folds of whole participants"},
             "participants": [{"participant": 1, "choice": {"validation": "3 stratified folds of one participant's motions, not across people"}}],
             "dataset": ")"
      << (dir / "ds") << R"(", "protocol": "paper", "seed": 1, "model": {"preset": "compact", "modalities": "imu"}})";
  std::ofstream(dir / "runs/imu/run.json")
      << R"({"hyperparameters": {"preset": "compact", "modalities": "imu", "epochs": 40},
             "software": {"version": "0.1.0", "git_revision": "abc1234"}, "command_line": "reachcast train --modalities imu"})";
  std::filesystem::create_directories(dir / "ds");
  std::ofstream(dir / "ds/dataset.json")
      << R"j({"study": "simulated study (paper difficulty)", "window": "0.500000 s", "motions": [{"participant": 1}, {"participant": 2}, {"participant": 2}]})j";
  std::ofstream(dir / "runs/imu/predictions.csv")
      << "motion_id,participant,true,predicted,p_A\np01_s1_t01,p01,A,A,1\np02_s1_t01,p02,A,B,0\np02_s1_t02,p02,B,B,1\n";
  std::ofstream(dir / "runs/imu/cv_folds.csv") << "fold,n,top1\n1,5,0.4\n2,6,0.6\n";
  std::ofstream(dir / "runs/comparison.csv") << "model,test_top1\nimu,0.8181\n";
  std::ofstream(dir / "analysis/table1.csv") << "region,n,mean\nA,3,1.5\n";
  const ReportSummary s = WriteReport(ReportOptions{dir / "runs", "", "test report"}, dir / "r.html");
  const std::string html = testing_util::ReadFileBytes(dir / "r.html");
  EXPECT_EQ(s.figures, 2);
  size_t embedded = 0;
  for (size_t at = html.find("data:image/png;base64,"); at != std::string::npos;
       at = html.find("data:image/png;base64,", at + 1)) {
    ++embedded;
  }
  EXPECT_EQ(embedded, 2u);
  EXPECT_EQ(html.find("src=\"http"), std::string::npos);
  EXPECT_NE(html.find("<b>top-1 0.818</b>"), std::string::npos);  // the headline: metrics.json's top1_accuracy
  EXPECT_EQ(html.find("top-1 -"), std::string::npos);
  // The summary first: what was trained on what, each model's figures, the paper's Table 3 beside.
  EXPECT_LT(html.find("id=summary"), html.find("id=evaluation"));
  EXPECT_NE(html.find("simulated study (paper difficulty): 3 motions of 2 participants"), std::string::npos);
  EXPECT_NE(html.find("<tr data-model=\"imu\">"), std::string::npos);
  EXPECT_NE(html.find("<td data-key=test-top1>0.818</td>"), std::string::npos);
  EXPECT_NE(html.find("<td data-key=cv-top1>0.500 &plusmn; 0.100</td>"), std::string::npos);
  EXPECT_NE(html.find("<td data-key=paper-macro-f1>0.660</td>"), std::string::npos);  // Table 3's IMU
  EXPECT_NE(html.find("title=\"trees validate higher\">trees</td>"), std::string::npos);
  EXPECT_NE(html.find("<nav><h2>Contents</h2>"), std::string::npos);
  EXPECT_NE(html.find("href=\"#model-imu\""), std::string::npos);
  EXPECT_NE(html.find("<td>p02</td><td>0.500 (1 / 2)</td>"), std::string::npos);  // per participant
  EXPECT_NE(html.find("revision <code>abc1234</code>"), std::string::npos);       // the run's settings
  EXPECT_NE(html.find("reachcast train --modalities imu"), std::string::npos);
  EXPECT_NE(html.find("<td>epochs</td><td>40</td>"), std::string::npos);
  EXPECT_NE(html.find("protocol paper, preset compact, seed 1"), std::string::npos);
  // A choice that could not be made across people (one training participant) is said to be so.
  EXPECT_NE(html.find("<b>imu</b>: 1 of 2 deployed-model choices had one training participant"), std::string::npos);
  // Every table scrolls inside the page rather than running off it.
  auto count = [&](const std::string& what) {
    size_t n = 0;
    for (size_t at = html.find(what); at != std::string::npos; at = html.find(what, at + 1)) ++n;
    return n;
  };
  EXPECT_GT(count("<table"), 3u);
  EXPECT_EQ(count("<table"), count("<div class=scroll><table"));
  EXPECT_NE(html.find("<td>imu</td>"), std::string::npos);  // the comparison table
  EXPECT_NE(html.find("one-vs-rest"), std::string::npos);
  // Analysis figures and the early tables were not there: named, not silently dropped.
  bool named = false;
  for (const auto& m : s.missing) named |= m.find("reaching_times.png") != std::string::npos;
  EXPECT_TRUE(named);
  EXPECT_THROW(WriteReport(ReportOptions{dir / "analysis", "", "x"}, dir / "bad.html"), InputError);
}

}  // namespace
}  // namespace reachcast::analysis
