// One self-contained HTML page of a study's results: the motion analysis (Table 1, ANOVA,
// Tukey HSD, SAD images) and the evaluation (the comparison of models, each model's
// metrics, confusion matrix, cross-validation folds and early-prediction curves). Figures
// are embedded as data URIs and tables written out, so the page reads offline and can be
// mailed as one file.
#pragma once

#include <string>
#include <vector>

namespace reachcast::analysis {

struct ReportOptions {
  // A run folder (`reachcast train`: metrics.json, ...) or a comparison folder
  // (`reachcast compare`/`demo`: comparison.csv and one run folder per model).
  std::string run;
  std::string analysis;  // `reachcast analyze` output; empty: RUN/../analysis when it exists
  std::string title = "reachcast report";
};

struct ReportSummary {
  std::string path;
  int figures = 0, tables = 0;
  std::vector<std::string> missing;  // expected inputs that were not there (named in the page too)
};

// InputError when RUN holds neither a run nor a comparison, or the page cannot be written.
ReportSummary WriteReport(const ReportOptions& options, const std::string& path);

}  // namespace reachcast::analysis
