#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "reachcast/analysis/analysis.h"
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
  ASSERT_EQ(testing_util::RunCommand("/usr/bin/python3 " + script + " " + (dir / "rec/annotations.csv"), &out), 0) << out;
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
  WriteConfusionFigure(names, {{3, 1, 0}, {0, 2, 0}, {1, 0, 4}}, {{75, 33.3, 0}, {0, 66.7, 0}, {25, 0, 100}}, dir / "cm.png");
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

}  // namespace
}  // namespace reachcast::analysis
