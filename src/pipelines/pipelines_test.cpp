// Tests of the pipelines without the command line: the demo's steps in order, each from the
// one before, and a calibration cohort's Table 3 beside the paper's, its reuse of a study, and
// its refusals.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/pipelines/calibrate.h"
#include "reachcast/pipelines/demo.h"
#include "test_util.h"

namespace reachcast::pipelines {
namespace {

namespace fs = std::filesystem;
using testing_util::ReadFileBytes;
using testing_util::ScratchDir;

// The demo's report as a person sees it, in Debian's headless Chromium driven by
// tests/report_browser: the summary's figures are each run's metrics.json's, every chart is
// drawn by the page's script, hovering a point shows its values, a legend entry hides and
// shows its series, every table fits the page, and nothing is fetched from outside the file.
void ExpectTheReportReadsInABrowser(const std::string& report, const std::string& runs, const std::string& shot) {
  const std::string script = testing_util::SourcePath("tests/report_browser/report_check.js");
  if (!fs::exists(testing_util::SourcePath("tests/report_browser/node_modules/playwright-core/package.json")))
    GTEST_FAIL() << "tests/report_browser is not installed: run scripts/fetch-assets.sh";
  if (!fs::exists("/usr/bin/chromium")) GTEST_FAIL() << "Chromium is not installed: run scripts/install-deps.sh";
  std::string out;
  ASSERT_EQ(testing_util::RunCommand("node " + script + " " + report + " " + shot + " 2>&1", &out), 0) << out;
  const nlohmann::json page = nlohmann::json::parse(out);
  EXPECT_TRUE(page["errors"].empty()) << page["errors"].dump();
  auto three = [](double v) {
    char b[32];
    std::snprintf(b, sizeof(b), "%.3f", v);
    return std::string(b);
  };
  size_t models = 0;
  for (const auto& e : fs::directory_iterator(runs)) {
    if (!fs::exists(e.path() / "metrics.json")) continue;
    const std::string name = e.path().filename().string();
    const nlohmann::json m = nlohmann::json::parse(ReadFileBytes((e.path() / "metrics.json").string()));
    ASSERT_TRUE(page["summary"].contains(name)) << name << " " << out;
    const nlohmann::json& row = page["summary"][name];
    EXPECT_EQ(row["test-top1"], three(m["test"]["top1_accuracy"].get<double>())) << name;
    EXPECT_EQ(row["test-macro-f1"], three(m["test"]["macro_f1"].get<double>())) << name;
    ++models;
  }
  EXPECT_EQ(models, 8u);
  EXPECT_EQ(page["summary"]["face"]["paper-macro-f1"], "0.590");  // Table 3 beside the simulated study's
  ASSERT_GE(page["charts"].size(), 2u);
  for (const auto& c : page["charts"]) {
    EXPECT_GT(c["drawn"].get<int>(), 0) << c.dump();
    EXPECT_EQ(c["drawn"].get<size_t>(), c["series"].size()) << c.dump();
  }
  EXPECT_EQ(page["charts"][0]["series"].size(), 4u);  // the four models' early curves
  EXPECT_EQ(page["hover"]["shown"], page["hover"]["expected"]);
  EXPECT_TRUE(page["toggle"]["hidden"].get<bool>());
  EXPECT_EQ(page["toggle"]["pressed"], "false");
  EXPECT_TRUE(page["toggle"]["shown_again"].get<bool>());
  EXPECT_EQ(page["tables_outside_scroll"].get<int>(), 0);
  EXPECT_LE(page["page_width"].get<int>(), 1400);  // nothing runs off a 1400-pixel page
  EXPECT_EQ(page["sections"][0], "summary");
}

TEST(Pipelines, TheDemoRunsEveryStepInOrderEachFromTheOneBefore) {
  ScratchDir dir("demo");
  DemoOptions o;  // the demo's study, of one participant and with one epoch per fit
  o.study.participants = 1;
  o.study.threads = 2;
  o.out = dir / "demo";
  o.folds = 0;
  o.epochs = 1;
  std::vector<DemoStep> steps;
  DemoHooks hooks;
  hooks.after = [&](DemoStep s, const DemoResult& r) {
    steps.push_back(s);
    if (s == DemoStep::kSimulated) {
      // The dataset's window runs past the study's longest motion.
      EXPECT_GT(r.extract.features.window_s, r.longest_motion_s);
      EXPECT_TRUE(fs::exists(fs::path(r.paths.recordings) / "annotations.csv"));
    }
    if (s == DemoStep::kExtracted) EXPECT_EQ(r.dataset.motions, r.study.annotations.size());
  };
  const DemoResult r = RunDemo(o, hooks);
  EXPECT_EQ(steps, (std::vector<DemoStep>{DemoStep::kSimulated, DemoStep::kExtracted, DemoStep::kAnalysed,
                                          DemoStep::kTrained, DemoStep::kReported}));
  EXPECT_EQ(r.study.annotations.size(), 36u);  // one set of 36 trials
  EXPECT_EQ(r.analysis.classes.size(), 9u);
  // The paper's four models, each beside its trees, each deploying an artefact.
  ASSERT_EQ(r.comparison.size(), 8u);
  for (const auto& row : r.comparison) {
    EXPECT_GT(row.summary.test.n, 0) << row.name;
    if (!row.baseline) {
      EXPECT_TRUE(fs::exists(fs::path(r.paths.runs) / row.name / "reachnet.ts.pt")) << row.name;
      EXPECT_FALSE(row.summary.deployed.empty()) << row.name;
    }
  }
  EXPECT_TRUE(fs::exists(fs::path(r.paths.runs) / "comparison.csv"));
  // Paired on the test split: each of the four against its trees, the fusion against its best
  // branch; the same pairs in the file, the table and the report.
  const std::vector<train::PairedTest> paired = train::PairedOnTestSplit(r.comparison);
  ASSERT_EQ(paired.size(), 5u);
  EXPECT_EQ(paired.back().model, "face+imu+depth (deployed)");
  EXPECT_EQ(paired.back().relation, "its best single branch");
  std::ifstream csv(fs::path(r.paths.runs) / "paired_test.csv");
  std::vector<std::string> lines;
  for (std::string l; std::getline(csv, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 6u);
  EXPECT_EQ(lines.back().rfind("face+imu+depth (deployed),", 0), 0u) << lines.back();
  EXPECT_NE(train::ComparisonTable(r.comparison).find("paired on the test split"), std::string::npos);
  std::ifstream html(r.paths.report);
  const std::string page((std::istreambuf_iterator<char>(html)), std::istreambuf_iterator<char>());
  EXPECT_NE(page.find("exact McNemar p"), std::string::npos);
  EXPECT_EQ(r.report.path, r.paths.report);
  EXPECT_GT(r.report.figures, 0);
  EXPECT_TRUE(r.report.missing.empty());
  ExpectTheReportReadsInABrowser(r.paths.report, r.paths.runs, dir / "report.png");
}

TEST(Pipelines, ACalibrationCohortWritesTable3BesideThePapersAndReusesItsStudy) {
  ScratchDir dir("calibrate");
  CalibrationOptions o;
  o.study.participants = 2;
  o.study.sets = 1;
  o.study.threads = 2;
  o.run.folds = 0;
  o.run.train.epochs = 2;
  o.run.train.min_epochs = 1;
  o.models = {"face", "imu"};
  std::vector<std::string> notes;
  CalibrationHooks hooks;
  hooks.note = [&](const std::string& line) { notes.push_back(line); };
  const CohortResult r = CalibrateCohort(o, dir / "cal", hooks);
  ASSERT_EQ(r.calibration.rows.size(), 4u);  // Table 3's four models, two of them not run
  EXPECT_TRUE(r.calibration.rows[0].ran);
  EXPECT_TRUE(r.calibration.rows[1].ran);
  EXPECT_FALSE(r.calibration.rows[2].ran);
  EXPECT_FALSE(r.calibration.rows[3].ran);
  EXPECT_EQ(ReadFileBytes(dir / "cal/calibration.md"), r.markdown);
  EXPECT_NE(r.markdown.find("--models face,imu"), std::string::npos) << r.markdown;
  EXPECT_NE(r.markdown.find("## Table 1"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir / "cal/calibration.json"));

  // A rerun with reuse keeps the study and the dataset, and says so.
  o.reuse = true;
  notes.clear();
  const auto study_time = fs::last_write_time(dir / "cal/study/annotations.csv");
  CalibrateCohort(o, dir / "cal", hooks);
  EXPECT_EQ(fs::last_write_time(dir / "cal/study/annotations.csv"), study_time);
  ASSERT_GE(notes.size(), 3u);
  EXPECT_NE(notes[1].find("reusing the study"), std::string::npos) << notes[1];
  EXPECT_NE(notes[2].find("reusing the dataset"), std::string::npos) << notes[2];
}

TEST(Pipelines, CalibrationOptionsOutOfRangeAreNamed) {
  CalibrationOptions o;
  o.tolerance = 2;
  EXPECT_THROW(o.Check(), InputError);
  o.tolerance = 0.07;
  o.models = {"face", "smell"};
  EXPECT_THROW(o.Check(), InputError);
  o.models = {"face"};
  try {
    CalibrateCohorts(o, {1}, "1", "unused");
    FAIL() << "one seed was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "--seeds");
  }
}

}  // namespace
}  // namespace reachcast::pipelines
