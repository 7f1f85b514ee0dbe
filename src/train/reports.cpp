// The comparison of modality sets (comparison.h) and the text a run reports: Table 3's rows
// beside their tree baselines, the early-prediction curves and tables, and RunSummary's lines.
#include "reachcast/train/comparison.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "reachcast/analysis/analysis.h"
#include "reachcast/io/files.h"
#include "reachcast/stats/stats.h"
#include "reachcast/train/baseline.h"
#include "reachcast/train/jobs.h"

namespace fs = std::filesystem;

namespace reachcast::train {

std::vector<ComparisonRow> RunComparison(const RunOptions& base, const std::vector<model::ModalitySet>& sets,
                                         const std::string& out, const LogFn& log, const EarlyOptions* early) {
  std::ostringstream csv;
  csv << "model,cv_top1,cv_top1_sd,cv_ovr_accuracy,cv_macro_f1,cv_macro_f1_sd,cv_macro_precision,cv_macro_recall,"
         "test_top1,test_ovr_accuracy,test_macro_f1,test_macro_precision,test_macro_recall,test_column_accuracy\n";
  std::vector<ComparisonRow> rows;
  // Each modality set's run options; with jobs, every fit made first in processes side by side.
  std::vector<JobRun> runs;
  for (const model::ModalitySet& m : sets) {
    RunOptions r = base;
    r.modalities = m;
    runs.push_back({r, (fs::path(out) / m.Text('+')).string()});
  }
  const std::string job_dir = (fs::path(out) / ".fit_jobs").string();
  if (base.FitsInProcesses()) FitSideBySide(&runs, base.jobs, job_dir, base.job_executable, log);
  for (const JobRun& run : runs) {
    RunOptions r = run.options;
    r.jobs = 1;  // made above
    const model::ModalitySet& m = r.modalities;
    const std::string name = m.Text('+');
    const std::string baseline_dir = (fs::path(out) / ("xgboost_" + name)).string();
    // The run's trees candidate is the baseline (the same features, parameters and folds):
    // written by the run, not fitted a second time.
    if (base.with_baseline) r.trees_run = baseline_dir;
    if (log) log("model " + name);
    const RunSummary s = RunProtocol(r, run.out, log);
    rows.push_back({name, false, m, s, {}});
    if (early) {
      rows.back().early =
          EarlyRun((fs::path(out) / name).string(), "", (fs::path(out) / name / "early").string(), *early);
    }
    auto row = [&](const std::string& label, const RunSummary& x) {
      csv << label << ',' << x.cv_top1.mean << ',' << x.cv_top1.sd << ',' << x.cv_ovr.mean << ',' << x.cv_macro_f1.mean
          << ',' << x.cv_macro_f1.sd << ',' << x.cv_macro_precision.mean << ',' << x.cv_macro_recall.mean << ','
          << x.test.top1 << ',' << x.test.ovr_accuracy << ',' << x.test.macro_f1 << ',' << x.test.macro_precision << ','
          << x.test.macro_recall << ',' << x.test.column_accuracy << '\n';
    };
    row(name, s);
    if (base.with_baseline) {
      RunSummary t;
      if (s.trees_run) {
        t = *s.trees_run;
        if (log) log("model " + BaselineRowName(name) + ": the run's trees candidate, in " + baseline_dir);
      } else {
        if (log) log("model " + BaselineRowName(name));
        t = RunBaseline(BaselineFor(r), baseline_dir, log);
      }
      ComparisonRow br;
      br.name = BaselineRowName(name);
      br.baseline = true;
      br.modalities = m;
      br.summary = t;
      rows.push_back(br);
      row(br.name, t);
    }
  }
  if (base.FitsInProcesses()) fs::remove_all(job_dir);
  WriteFileAtomic((fs::path(out) / "comparison.csv").string(), csv.str());
  std::ostringstream paired;
  paired.precision(6);
  paired << "model,against,relation,n,right,right_against,only_model,only_against,mcnemar_exact_p\n";
  for (const PairedTest& t : PairedOnTestSplit(rows)) {
    paired << t.model << ',' << t.against << ',' << t.relation << ',' << t.n << ',' << t.right << ',' << t.right_against
           << ',' << t.only_model << ',' << t.only_against << ',' << t.p << '\n';
  }
  WriteFileAtomic((fs::path(out) / "paired_test.csv").string(), paired.str());
  if (early) WriteEarlyComparison(rows, out);
  return rows;
}

void WriteEarlyComparison(const std::vector<ComparisonRow>& rows, const std::string& out) {
  std::vector<analysis::Curve> top1_t, top1_f, col_t, col_f;
  std::ostringstream csv;
  csv << "model,axis,at,n,mean_observed_s,top1,macro_f1,column_accuracy,row_accuracy\n";
  for (const ComparisonRow& r : rows) {
    if (r.early.by_time.empty()) continue;
    analysis::Curve a{r.name, {}, {}}, b{r.name, {}, {}}, c{r.name, {}, {}}, d{r.name, {}, {}};
    for (const EarlyPoint& p : r.early.by_time) {
      csv << r.name << ",time," << (p.at < 0 ? std::string("full") : std::to_string(p.at)) << ',' << p.n << ','
          << p.mean_observed_s << ',' << p.top1 << ',' << p.macro_f1 << ',' << p.column_accuracy << ','
          << p.row_accuracy << '\n';
      if (p.at < 0) continue;
      a.x.push_back(p.at), a.y.push_back(p.top1);
      c.x.push_back(p.at), c.y.push_back(p.column_accuracy);
    }
    for (const EarlyPoint& p : r.early.by_fraction) {
      csv << r.name << ",fraction," << p.at << ',' << p.n << ',' << p.mean_observed_s << ',' << p.top1 << ','
          << p.macro_f1 << ',' << p.column_accuracy << ',' << p.row_accuracy << '\n';
      b.x.push_back(p.at), b.y.push_back(p.top1);
      d.x.push_back(p.at), d.y.push_back(p.column_accuracy);
    }
    top1_t.push_back(a), top1_f.push_back(b), col_t.push_back(c), col_f.push_back(d);
  }
  WriteFileAtomic((fs::path(out) / "early_comparison.csv").string(), csv.str());
  analysis::WriteEarlyFigure("top-1 accuracy", top1_t, top1_f, (fs::path(out) / "early_top1.png").string());
  analysis::WriteEarlyFigure("column accuracy", col_t, col_f, (fs::path(out) / "early_column.png").string());
}

std::string EarlyComparisonTable(const std::vector<ComparisonRow>& rows) {
  std::ostringstream s;
  char b[256];
  if (rows.empty() || rows.front().early.by_time.empty()) return "";
  s << "early prediction, top-1 accuracy on the test split against the time observed after onset\n";
  std::snprintf(b, sizeof(b), "%-16s", "observed");
  s << b;
  for (const EarlyPoint& p : rows.front().early.by_time) {
    if (p.at < 0) {
      std::snprintf(b, sizeof(b), "   full");
    } else {
      std::snprintf(b, sizeof(b), " %5.1fs", p.at);
    }
    s << b;
  }
  s << '\n';
  for (const ComparisonRow& r : rows) {
    if (r.early.by_time.empty()) continue;
    std::snprintf(b, sizeof(b), "%-16s", r.name.c_str());
    s << b;
    for (const EarlyPoint& p : r.early.by_time) {
      std::snprintf(b, sizeof(b), "  %.3f", p.top1);
      s << b;
    }
    s << '\n';
  }
  s << "confidence stopping (threshold: accuracy / earliness / harmonic mean)\n";
  for (const ComparisonRow& r : rows) {
    if (r.early.by_time.empty()) continue;
    std::snprintf(b, sizeof(b), "%-16s", r.name.c_str());
    s << b;
    for (const StoppingPoint& p : r.early.stopping) {
      if (p.threshold != 0.7 && p.threshold != 0.9 && p.threshold != 0.99) continue;
      std::snprintf(b, sizeof(b), "  %.2f: %.3f / %.2f / %.3f", p.threshold, p.accuracy, p.earliness, p.harmonic_mean);
      s << b;
    }
    s << '\n';
  }
  return s.str();
}

namespace {

bool HasTestDecisions(const ComparisonRow& r) {
  const Metrics& t = r.summary.test;
  return t.n > 0 && t.predicted.size() == static_cast<size_t>(t.n) && t.truth.size() == t.predicted.size();
}

// Every stream of `part` is one of `whole`'s.
bool StreamsWithin(const model::ModalitySet& part, const model::ModalitySet& whole) {
  for (model::Branch b : model::kAllBranches) {
    if (part.Has(b) && !whole.Has(b)) return false;
  }
  return true;
}

std::string DeployedName(const ComparisonRow& r) {
  return r.summary.deployed.empty() || r.baseline ? r.name : r.name + " (deployed)";
}

}  // namespace

std::vector<PairedTest> PairedOnTestSplit(const std::vector<ComparisonRow>& rows) {
  std::vector<PairedTest> out;
  auto pair = [&](const ComparisonRow& a, const ComparisonRow& b, const std::string& relation) {
    const Metrics &x = a.summary.test, &y = b.summary.test;
    if (x.truth != y.truth) return;  // not the same motions
    PairedTest t;
    t.model = DeployedName(a);
    t.against = DeployedName(b);
    t.relation = relation;
    t.n = x.n;
    for (size_t i = 0; i < x.truth.size(); ++i) {
      const bool ra = x.predicted[i] == x.truth[i], rb = y.predicted[i] == y.truth[i];
      t.right += ra;
      t.right_against += rb;
      t.only_model += ra && !rb;
      t.only_against += rb && !ra;
    }
    t.p = stats::McNemarExact(t.only_model, t.only_against);
    out.push_back(t);
  };
  for (const ComparisonRow& r : rows) {
    if (r.baseline || !HasTestDecisions(r)) continue;
    for (const ComparisonRow& b : rows) {
      if (b.baseline && b.name == BaselineRowName(r.name) && HasTestDecisions(b)) pair(r, b, "its tree baseline");
    }
    if (r.modalities.Count() < 2) continue;
    const ComparisonRow* best = nullptr;
    for (const ComparisonRow& s : rows) {
      if (s.baseline || !HasTestDecisions(s) || s.modalities.Count() != 1 || !StreamsWithin(s.modalities, r.modalities))
        continue;
      const Metrics& m = s.summary.test;
      if (best == nullptr || m.top1 > best->summary.test.top1 ||
          (m.top1 == best->summary.test.top1 && m.macro_f1 > best->summary.test.macro_f1))
        best = &s;
    }
    if (best != nullptr) pair(r, *best, "its best single branch");
  }
  return out;
}

std::string PairedTable(const std::vector<PairedTest>& tests) {
  if (tests.empty()) return "";
  std::ostringstream s;
  char b[320];
  s << "paired on the test split: motions right of n, and those only one of the two got right (exact McNemar "
       "test, p)\n";
  std::vector<std::string> who;
  size_t width = 0;
  for (const PairedTest& t : tests) {
    who.push_back(t.model + " against " + t.against + " (" + t.relation + ")");
    width = std::max(width, who.back().size());
  }
  for (size_t i = 0; i < tests.size(); ++i) {
    const PairedTest& t = tests[i];
    std::snprintf(b, sizeof(b), "  %-*s  %3d and %3d of %3d; only one: %3d and %3d; p = %.3f\n",
                  static_cast<int>(width), who[i].c_str(), t.right, t.right_against, t.n, t.only_model, t.only_against,
                  t.p);
    s << b;
  }
  std::snprintf(b, sizeof(b),
                "(p: how often two equally accurate models would split the motions only one gets right at least this "
                "unevenly; on %d test motions one motion is %.3f of top-1)\n",
                tests.front().n, 1.0 / std::max(1, tests.front().n));
  s << b;
  return s.str();
}

std::string ComparisonTable(const std::vector<ComparisonRow>& rows) {
  std::ostringstream s;
  char b[256];
  // Leave one participant out has folds of people and no test split.
  const bool lopo = !rows.empty() && rows.front().summary.protocol == Protocol::kLopo;
  std::snprintf(b, sizeof(b), "%-26s | %-15s %-7s %-7s | %-6s %-7s %-6s %-6s\n", "model",
                lopo ? "LOPO top-1" : "CV top-1", lopo ? "OvR" : "CV OvR", lopo ? "F1" : "CV F1", "test", "OvR", "F1",
                "column");
  s << b;
  auto line = [&](const std::string& name, const RunSummary& x) {
    char cv[64];
    std::snprintf(cv, sizeof(cv), "%-32s", "-");  // no cross-validation (--folds 0)
    if (!x.folds.empty()) {
      std::snprintf(cv, sizeof(cv), "%.3f +- %.3f   %.3f   %.3f  ", x.cv_top1.mean, x.cv_top1.sd, x.cv_ovr.mean,
                    x.cv_macro_f1.mean);
    }
    char column[16] = "-";  // classes that are not the shelf's nine cells have no column
    if (x.test.column_accuracy >= 0) std::snprintf(column, sizeof(column), "%.3f", x.test.column_accuracy);
    if (x.test.n > 0) {
      std::snprintf(b, sizeof(b), "%-26s | %s | %.3f  %.3f   %.3f  %s\n", name.c_str(), cv, x.test.top1,
                    x.test.ovr_accuracy, x.test.macro_f1, column);
    } else {
      std::snprintf(b, sizeof(b), "%-26s | %s | -      -       -      -\n", name.c_str(), cv);  // no test split
    }
    s << b;
  };
  bool chose = false;
  for (const ComparisonRow& r : rows) {
    const RunSummary& x = r.summary;
    line(x.deployed.empty() || r.baseline ? r.name : r.name + " (deployed)", x);
    // The candidates the run fitted and chose among, each on the same folds and test split.
    for (const CandidateSummary& c : x.candidates) {
      RunSummary cs;
      cs.protocol = x.protocol;
      cs.folds = c.folds;
      cs.cv_top1 = c.cv_top1;
      cs.cv_macro_f1 = c.cv_macro_f1;
      cs.cv_ovr = c.cv_ovr;
      cs.test = c.test;
      const bool deployed = x.protocol != Protocol::kLopo && x.deployed == c.name;
      line(std::string(deployed ? "  * " : "    ") + c.name, cs);
      chose = true;
    }
    if (!x.candidates.empty() && x.protocol == Protocol::kLopo)
      s << "    deployed per participant: " << x.deployed << '\n';
  }
  s << "(top-1: ordinary accuracy; OvR: the paper's one-vs-rest average = 1 - 2 (1 - top-1) / K; xgboost: gradient-"
       "boosted trees on the same windows and folds)\n";
  if (chose) {
    s << "(under each model its candidates: the network, the gradient-boosted trees and their blend; * the one "
         "deployed, chosen by validation on the training split, not by the test split: on its cross-validation "
         "folds for a model of the people it was trained on, each fold's row then judged by the choice the other "
         "folds make; on folds of whole participants for new people)\n";
  }
  s << PairedTable(PairedOnTestSplit(rows));
  return s.str();
}

std::string RunSummary::CandidatesReport() const {
  std::ostringstream s;
  char b[256];
  if (candidates.empty()) return "";
  s << "candidates (" << (protocol == Protocol::kLopo ? "per left-out participant" : "cross-validation; test split")
    << ", top-1 / macro-F1):";
  for (const CandidateSummary& c : candidates) {
    s << ' ' << c.name;
    if (!c.folds.empty()) {
      std::snprintf(b, sizeof(b), " %s %.3f / %.3f", protocol == Protocol::kLopo ? "LOPO" : "CV", c.cv_top1.mean,
                    c.cv_macro_f1.mean);
      s << b;
    }
    if (c.test.n > 0) {
      std::snprintf(b, sizeof(b), "%s test %.3f / %.3f", c.folds.empty() ? "" : ",", c.test.top1, c.test.macro_f1);
      s << b;
    }
    s << ';';
  }
  s << "\ndeployed: " << deployed;
  if (!deployed_reason.empty()) s << " (" << deployed_reason << ")";
  // The learning curves are a network's: say whose, where the network is not what deployed.
  if (deployed != "network" && Candidate("network") != nullptr)
    s << "; the learning curves (history.csv, learning_curve.png) are the network candidate's fit";
  return s.str();
}

std::string RunSummary::Report() const {
  std::ostringstream s;
  char b[256];
  if (protocol == Protocol::kLopo) {
    for (size_t i = 0; i < folds.size(); ++i) {
      std::snprintf(b, sizeof(b), "participant %d left out (%d motions): top-1 %.3f, one-vs-rest %.3f, macro-F1 %.3f\n",
                    fold_participants[i], folds[i].n, folds[i].top1, folds[i].ovr_accuracy, folds[i].macro_f1);
      s << b;
    }
    std::snprintf(
        b, sizeof(b),
        "leave-one-participant-out (%zu participants): top-1 %.3f +- %.3f, one-vs-rest (paper's) %.3f +- %.3f, "
        "macro-F1 %.3f +- %.3f",
        folds.size(), cv_top1.mean, cv_top1.sd, cv_ovr.mean, cv_ovr.sd, cv_macro_f1.mean, cv_macro_f1.sd);
    s << b;
    if (!candidates.empty()) s << '\n' << CandidatesReport();
    return s.str();
  }
  if (!folds.empty()) {
    std::snprintf(
        b, sizeof(b),
        "cross-validation (%zu folds): top-1 %.3f +- %.3f, one-vs-rest (paper's) %.3f +- %.3f, macro-F1 %.3f +- "
        "%.3f, precision %.3f, recall %.3f\n",
        folds.size(), cv_top1.mean, cv_top1.sd, cv_ovr.mean, cv_ovr.sd, cv_macro_f1.mean, cv_macro_f1.sd,
        cv_macro_precision.mean, cv_macro_recall.mean);
    s << b;
  }
  std::snprintf(
      b, sizeof(b),
      "test split (%d motions): top-1 %.3f, one-vs-rest (paper's) %.3f, macro-F1 %.3f, precision %.3f, recall "
      "%.3f",
      test.n, test.top1, test.ovr_accuracy, test.macro_f1, test.macro_precision, test.macro_recall);
  s << b;
  if (test.column_accuracy >= 0) {
    std::snprintf(b, sizeof(b), ", column %.3f, row %.3f", test.column_accuracy, test.row_accuracy);
    s << b;
  }
  if (!candidates.empty()) s << '\n' << CandidatesReport();
  return s.str();
}
const CandidateSummary* RunSummary::Candidate(const std::string& name) const {
  for (const CandidateSummary& c : candidates) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

}  // namespace reachcast::train
