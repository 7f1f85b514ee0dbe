// The simulator's calibration against the paper's results: each model's macro-averaged
// scores on the paper's protocol beside the paper's Table 3, and whether the calibration
// target holds (every model within a tolerance of the paper's macro-F1, fusion the best).
#pragma once

#include <string>
#include <vector>

#include "reachcast/train/comparison.h"
#include "reachcast/study/facts.h"
#include "reachcast/train/run.h"

namespace reachcast::train {

// The paper's Table 3 is the study layer's (study::PaperTable3 in study/facts.h).
struct CalibrationRow {
  std::string model;
  study::PaperScores paper;
  // Ours: the cross-validation mean when there was cross-validation, else the test split.
  double macro_f1 = 0, precision = 0, recall = 0, ovr_accuracy = 0, top1 = 0;
  double test_macro_f1 = 0;
  double baseline_macro_f1 = -1;  // the trees on the same folds (-1: not run)
  bool from_cv = false;
  bool ran = true;  // false: not asked for (calibrate --models), no figures
  bool Within(double tolerance) const;
};

// How often two single-modality networks are wrong on the same test motions: fusion can add
// little where they fail together (the paper's fusion is 0.03 above its best branch) and much
// where their errors are independent.
struct SharedErrors {
  std::string a, b;
  int n = 0;                                                // test motions
  double wrong_a = 0, wrong_b = 0, both = 0;                // shares of the motions
  double Independent() const { return wrong_a * wrong_b; }  // `both` if the errors were independent
};

struct Calibration {
  std::vector<CalibrationRow> rows;
  // Per pair of the single modalities, on the test split (empty when a run has none).
  std::vector<SharedErrors> shared;
  // The models that ran, paired motion by motion on the test split: each against its trees,
  // the fusion against its best single branch (PairedOnTestSplit; empty without a test split).
  std::vector<PairedTest> paired;
  double tolerance = 0.07;
  bool all_within = false;   // every one of the four ran and is within the tolerance
  bool fusion_best = false;  // fusion ran, and its macro-F1 is at or above every single modality's that ran
  std::vector<std::string> NotRun() const;  // the models asked to be left out, in the table's order
  std::string Markdown() const;
  std::string Json() const;  // the same figures, for scripts
};

// The models a calibration runs, from a list of "face", "imu", "depth" and "fusion" (in any
// order, each once): the comparison's names (fusion is "face+imu+depth") in Table 3's order.
// InputError naming the source, the field and the list when an entry is unknown, repeated or
// the list is empty. The paper preset's depth and fusion networks take hours each at the
// paper's scale on 2 CPU cores (docs/simulator.md), so `calibrate --preset paper` runs a subset.
std::vector<std::string> ParseCalibrationModels(const std::string& list, const std::string& source,
                                                const std::string& field);
// The modality set a calibration model name trains (fusion: all three).
model::ModalitySet CalibrationModalities(const std::string& model);

// Calibrations of several simulated cohorts (calibrate --seeds 1,2,3: one study per seed):
// each model's macro-F1 as mean and SD over the cohorts beside Table 3, per cohort, and in how
// many cohorts each model is within the tolerance and fusion the best. A simulator change is
// judged on this, not on one cohort.
struct CohortCalibration {
  std::vector<uint64_t> seeds;
  std::vector<Calibration> cohorts;  // in the seeds' order
  std::string Markdown() const;
  std::string Json() const;
};

// From a comparison of the models of `models` (the comparison's names; empty: all four of
// face, imu, depth, face+imu+depth); rows of other models are left out, the four that are not
// in `models` are kept as not run, InputError when one of `models` is missing.
Calibration Calibrate(const std::vector<ComparisonRow>& rows, double tolerance = 0.07,
                      const std::vector<std::string>& models = {});

}  // namespace reachcast::train
