// The demo as a library function: a small simulated study, its dataset, the onset detector,
// the motion analysis, the four models of the paper beside their trees (each deploying what
// validation supports) and the report, step by step. `reachcast demo` is this with progress
// lines and a printout of each step; a test runs it without the command line.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reachcast/analysis/analysis.h"
#include "reachcast/analysis/report.h"
#include "reachcast/dataset/extract.h"
#include "reachcast/sim/simulator.h"
#include "reachcast/train/comparison.h"
#include "reachcast/train/run.h"

namespace reachcast::pipelines {

struct DemoOptions {
  // The study: 4 participants x 1 set, binned depth (the features crop and downsample either
  // way; 4x smaller recordings).
  sim::SimConfig study = DefaultStudy();
  std::string out = "reachcast_demo";
  int folds = 5;    // cross-validation folds on the training split
  int epochs = 25;  // the most per fit
  // The program that makes fits beside this process (a reachcast-nn, train/jobs.h), one per
  // core beyond the first; empty: every fit in this process (the same figures, later).
  std::string job_executable;
  static sim::SimConfig DefaultStudy();
};

// Where the demo writes, under OUT.
struct DemoPaths {
  std::string recordings, dataset, analysis, runs, report;
  static DemoPaths In(const std::string& out);
};

// What each step gave; filled step by step (a step's hook sees the steps before it).
struct DemoResult {
  DemoPaths paths;
  sim::SimSummary study;
  double longest_motion_s = 0;
  dataset::ExtractOptions extract;  // the dataset's options (its window runs past the longest motion)
  dataset::ExtractSummary dataset;
  features::OnsetEvaluation onsets;
  analysis::AnalysisResult analysis;
  train::RunOptions training;  // the comparison's options (anytime models decided at 0.5 s)
  std::vector<train::ComparisonRow> comparison;
  analysis::ReportSummary report;
};

enum class DemoStep { kSimulated, kExtracted, kAnalysed, kTrained, kReported };

// How the caller runs the long steps and sees each one end (all optional: without them the
// steps run quietly).
struct DemoHooks {
  std::function<sim::SimSummary(const sim::SimConfig&, const std::string& out)> simulate;
  std::function<dataset::ExtractSummary(const dataset::ExtractOptions&, const std::string& out)> extract;
  train::LogFn training_log;
  std::function<void(DemoStep, const DemoResult&)> after;  // called as each step ends
};

// The dataset's options for the demo's study: windows past its longest motion, so that one
// dataset serves the paper's 0.5 s window (its first rows), anytime training and the
// early-prediction curves.
dataset::ExtractOptions DemoExtractOptions(const std::string& recordings, double longest_motion_s, int threads);
// The comparison's options: the compact preset, anytime training judged at the paper's 0.5 s,
// each modality set deploying what validation on whole participants supports (--model auto).
// Each fit on one thread, `threads` of them side by side where job_executable is given.
train::RunOptions DemoTrainingOptions(const std::string& dataset, int folds, int epochs, int threads,
                                      const std::string& job_executable = "");

DemoResult RunDemo(const DemoOptions& o, const DemoHooks& hooks = {});

}  // namespace reachcast::pipelines
