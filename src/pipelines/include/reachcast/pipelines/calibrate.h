// The simulator's calibration as a library function: a study at the paper's scale, its Table 1
// and ANOVA, the onset detector, and every model on the paper's protocol beside Table 3
// (calibration.md, calibration.json), for one cohort or one per simulator seed.
// `reachcast calibrate` is this with progress lines.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "reachcast/analysis/analysis.h"
#include "reachcast/dataset/extract.h"
#include "reachcast/sim/simulator.h"
#include "reachcast/train/calibration.h"
#include "reachcast/train/run.h"

namespace reachcast::pipelines {

struct CalibrationOptions {
  sim::SimConfig study = DefaultStudy();  // the paper's scale, binned depth
  train::RunOptions run = DefaultRun();   // the network alone (the paper's method)
  double tolerance = 0.07;                // how close each model's macro-F1 must come to the paper's
  bool reuse = false;                     // keep OUT/study and OUT/dataset when they are there
  std::vector<std::string> models = {"face", "imu", "depth", "fusion"};
  static sim::SimConfig DefaultStudy();
  static train::RunOptions DefaultRun();
  // InputError naming the option (as given by `source`: "command line" for the command) when
  // the tolerance or the models are out of range.
  void Check(const std::string& source = "calibrate") const;
};

struct CalibrationHooks {
  std::function<sim::SimSummary(const sim::SimConfig&, const std::string& out)> simulate;
  std::function<dataset::ExtractSummary(const dataset::ExtractOptions&, const std::string& out)> extract;
  train::LogFn training_log;
  std::function<void(const std::string&)> note;  // a line for the user (a cohort starts, a study is reused)
};

struct CohortResult {
  train::Calibration calibration;
  std::string markdown;  // OUT/calibration.md
};

// One cohort into OUT (study/, dataset/, runs/, calibration.md, calibration.json).
CohortResult CalibrateCohort(const CalibrationOptions& o, const std::string& out, const CalibrationHooks& hooks = {});

struct CohortsResult {
  train::CohortCalibration cohorts;
  std::string markdown;  // OUT/calibration.md: each model's mean and SD over the cohorts
};
// One cohort per seed (OUT/seed<N>/), and the models' means and SDs over them; two seeds or more.
// `seeds_text` is the list as given, for the command line calibration.md shows.
CohortsResult CalibrateCohorts(const CalibrationOptions& o, const std::vector<uint64_t>& seeds,
                               const std::string& seeds_text, const std::string& out,
                               const CalibrationHooks& hooks = {});

// Table 1 of a study beside the paper's, as Markdown.
std::string Table1Markdown(const analysis::AnalysisResult& a);

}  // namespace reachcast::pipelines
