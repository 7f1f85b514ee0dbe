// The paper's motion analysis: reaching-time statistics per region (Table 1), a one-way
// ANOVA across regions, Tukey's HSD between every pair, and SAD motion images (the sum of
// absolute differences between consecutive depth frames over the first 10 camera frames
// after onset, per motion and aggregated). Tables as CSV and JSON, figures as PNG.
#pragma once

#include <string>
#include <vector>

#include "reachcast/io/annotations.h"
#include "reachcast/io/topic_map.h"
#include "reachcast/stats/stats.h"

namespace reachcast::analysis {

struct AnalyzeOptions {
  std::string recordings;   // folder of bags + annotations.csv
  std::string annotations;  // default RECORDINGS/annotations.csv
  TopicMap topics;
  int sad_frames = 10;  // camera frames after onset
  bool sad = true;      // compute SAD images (reads depth from the bags)
  bool sad_per_motion = true;
  double alpha = 0.05;
};

struct AnalysisResult {
  std::vector<std::string> classes;
  std::vector<stats::Descriptive> table;  // per class
  stats::Descriptive all;
  stats::AnovaResult anova;
  stats::TukeyResult tukey;
  int sad_motions = 0;
  std::vector<std::string> files;  // written, relative to the output folder
  std::string Table1Text() const;
  std::string AnovaLine() const;
};

// Statistics of annotated durations (no bags needed).
AnalysisResult AnalyzeDurations(const std::vector<Annotation>& rows, double alpha = 0.05);

// A confusion matrix as a PNG: rows true, columns predicted, each cell its count and the
// percentage of its predicted column (the paper's view); a 3 x 3 shelf inset per predicted
// class when there are nine classes. InputError when the file cannot be written.
void WriteConfusionFigure(const std::vector<std::string>& names, const std::vector<std::vector<int>>& counts,
                          const std::vector<std::vector<double>>& precision_pct, const std::string& path);

// Early-prediction curves as a PNG: a panel of a score against the observed time after
// onset (seconds) and one against the fraction of the motion completed, a curve per model.
struct Curve {
  std::string name;
  std::vector<double> x, y;
};
void WriteEarlyFigure(const std::string& score_name, const std::vector<Curve>& by_time,
                      const std::vector<Curve>& by_fraction, const std::string& path);

// A fit's learning curves as a PNG: a panel of the losses against the epoch (training and
// validation) and one of the validation scores (macro-F1), a curve each.
void WriteLearningCurveFigure(const std::vector<Curve>& losses, const std::vector<Curve>& scores,
                              const std::string& path);

// Everything, written into out_dir.
AnalysisResult RunAnalysis(const AnalyzeOptions& options, const std::string& out_dir);

}  // namespace reachcast::analysis
