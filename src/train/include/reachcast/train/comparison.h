// The paper's comparison of modality sets, each beside its tree baseline, and the tables
// and figures that show it (Table 3, the early-prediction curves).
#pragma once

#include <string>
#include <vector>

#include "reachcast/train/early.h"
#include "reachcast/train/run.h"

namespace reachcast::train {

// The paper's comparison: the same protocol for several modality sets (face, imu,
// face+imu+depth, ...), each into OUT/<name> (name: the set with '+'), and
// OUT/comparison.csv, each beside its classical peer (OUT/xgboost_<name>, baseline.h) unless
// base.with_baseline is false, and OUT/paired_test.csv (PairedOnTestSplit). ComparisonTable()
// renders the rows for a terminal.
// With early options, each model's early-prediction curves on the test split too
// (OUT/<name>/early/, OUT/early_comparison.csv, OUT/early_top1.png, OUT/early_column.png).
struct ComparisonRow {
  std::string name;
  bool baseline = false;          // gradient-boosted trees (OUT/xgboost_<name>), not a network
  model::ModalitySet modalities;  // the streams the row's models see
  RunSummary summary;
  EarlyResult early;  // empty without early options
};
// The name of a modality set's classical peer in a comparison ("xgboost face").
inline std::string BaselineRowName(const std::string& name) { return "xgboost " + name; }
std::vector<ComparisonRow> RunComparison(const RunOptions& base, const std::vector<model::ModalitySet>& modality_sets,
                                         const std::string& out, const LogFn& log = {},
                                         const EarlyOptions* early = nullptr);
// The rows' table; below it, where the rows have a test split, PairedTable of them.
std::string ComparisonTable(const std::vector<ComparisonRow>& rows);

// Two rows' models decided the same test motions: how many each got right, how many only one
// of them did, and McNemar's exact test of the difference (stats::McNemarExact). On a small
// test split one motion is a large step of top-1; this says whether a difference is one the
// split can tell from chance.
struct PairedTest {
  std::string model, against;
  std::string relation;  // "its tree baseline", "its best single branch"
  int n = 0, right = 0, right_against = 0, only_model = 0, only_against = 0;
  double p = 1;
};
// Every model against its tree baseline, and every fusion (more than one stream) against its
// best single branch on the test split (the row of one of its streams with the highest top-1,
// then macro-F1). Rows without a test split (leave one participant out) or whose test motions
// differ are left out.
std::vector<PairedTest> PairedOnTestSplit(const std::vector<ComparisonRow>& rows);
std::string PairedTable(const std::vector<PairedTest>& tests);  // "" without tests
std::string EarlyComparisonTable(const std::vector<ComparisonRow>& rows);
void WriteEarlyComparison(const std::vector<ComparisonRow>& rows, const std::string& out);

}  // namespace reachcast::train
