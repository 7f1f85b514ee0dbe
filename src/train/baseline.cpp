// The tree baseline (baseline.h): gradient-boosted trees on the same windows, folds and metrics
// as the networks, written as a run of its own.
#include "reachcast/train/baseline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "reachcast/analysis/analysis.h"
#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "reachcast/core/json_text.h"
#include "reachcast/io/files.h"
#include "folds.h"
#include "records.h"

namespace fs = std::filesystem;

namespace reachcast::train {

bool BaselineOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, double v, const std::string& why) {
    if (error) *error = {f, std::to_string(v), why};
    return false;
  };
  if (folds < 0 || folds == 1 || folds > 50) return fail("folds", folds, "0 or 2..50");
  if (!(observe_s >= 0)) return fail("observe_s", observe_s, "must be >= 0 seconds");
  return Params().IsValid(error);  // the trees' own parameters, checked where they are defined
}

FeatureMatrix BaselineFeatures(const TensorSet& s, const model::ModelConfig& c) {
  return model::TreeFeatures(s.data, model::TreeFeatureSpec::For(c, s.data));
}

model::TreeParams BaselineOptions::Params() const {
  model::TreeParams p;
  p.rounds = rounds;
  p.max_depth = max_depth;
  p.eta = eta;
  p.subsample = subsample;
  p.colsample = colsample;
  p.forest = forest;
  p.seed = seed;
  p.threads = threads;
  return p;
}

namespace {

// What every step of a baseline run shares: the dataset, the windows' features once (folds
// pick their rows), and the folds.
struct BaselineRun {
  const BaselineOptions& o;
  model::ModelConfig c;
  dataset::DatasetInfo info;
  ProtocolPlan plan;
  model::TreeFeatureSpec spec;
  FeatureMatrix features;

  // The trees fitted on `fit` and their probabilities of `held`.
  torch::Tensor Fit(const std::vector<size_t>& fit, const std::vector<size_t>& held) const {
    const model::TreeModel trees =
        model::TreeModel::Fit(features.Rows(fit), Labels(info, fit), c.num_classes, o.Params(), spec);
    return trees.Predict(features.Rows(held));
  }
};

BaselineRun PrepareBaseline(const BaselineOptions& o) {
  SettingProblem err;
  if (!o.IsValid(&err)) throw InvalidSetting("baseline", err);
  BaselineRun r{o, model::ModelConfig::For(model::Preset::kCompact), dataset::LoadDatasetInfo(o.dataset), {}, {}, {}};
  r.c.SetModalities(o.modalities);
  r.c.face_per_frame = r.c.face && o.face_per_frame;
  FitToDataset(&r.c, r.info);
  const Observation limit = o.observe_s > 0 ? ObserveSeconds(r.info, o.observe_s) : Observation{};
  r.plan = PlanProtocol(r.info, o.protocol, o.folds, o.seed);
  std::vector<size_t> all(r.info.motions.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = i;
  const TensorSet windows = LoadTensors(r.info, all, r.c, limit);
  r.spec = model::TreeFeatureSpec::For(r.c, windows.data);
  r.features = model::TreeFeatures(windows.data, r.spec);
  return r;
}

}  // namespace

BaselineOptions BaselineFor(const RunOptions& r) {
  BaselineOptions b;
  b.dataset = r.dataset;
  b.protocol = r.protocol;
  b.modalities = r.modalities;
  b.folds = r.folds;
  b.observe_s = r.observe_s;
  b.face_per_frame = r.face_per_frame;  // the trees see the landmarks as the networks do
  b.seed = r.train.seed;
  b.threads = r.train.threads;
  return b;
}

RunSummary WriteBaselineRun(const BaselineOptions& o, const dataset::DatasetInfo& info, const ProtocolPlan& plan,
                            const BaselineFits& fits, const std::string& out, const LogFn& log) {
  AtomicDirectory dir(out, [](const std::string& p) { return fs::exists(fs::path(p) / "metrics.json"); });
  const bool lopo = o.protocol == Protocol::kLopo;
  RunSummary s;
  s.protocol = o.protocol;
  // Each fold's trees on its held motions: the folds' CSV (cv_folds.csv or lopo.csv).
  FoldStats stats;
  std::ostringstream csv;
  csv << (lopo ? "participant" : "fold") << ",n,top1,ovr_accuracy,macro_precision,macro_recall,macro_f1\n";
  for (const BaselineFits::Fold& f : fits.folds) {
    const Metrics m = EvaluateProbabilities(info, f.fold->held, f.probs);
    s.folds.push_back(m);
    if (lopo) s.fold_participants.push_back(f.fold->participant);
    stats.Add(m);
    csv << MetricsCsvRow(f.fold->name, m);
    if (log) {
      log((lopo ? "participant " + f.fold->name + " out" : "fold " + f.fold->name) + ": top-1 " +
          std::to_string(m.top1) + ", macro-F1 " + std::to_string(m.macro_f1));
    }
  }
  stats.Into(&s);
  nlohmann::ordered_json j;
  j["model"] = "gradient-boosted trees (XGBoost " + model::XGBoostVersionText() + ")";
  j["modalities"] = o.modalities.Text();
  j["dataset"] = o.dataset;
  j["observe_s"] = o.observe_s;
  j["face_per_frame"] = o.modalities.face && o.face_per_frame;
  j["features"] = fits.features;
  j["parameters"] = o.Params().ToJson();
  j["protocol"] = ProtocolDescription(o.protocol, o.folds);
  if (lopo) {
    WriteFileAtomic(dir / "lopo.csv", csv.str());
    j["participants"] = nlohmann::json::array();
    for (size_t i = 0; i < s.folds.size(); ++i) {
      j["participants"].push_back({{"participant", fits.folds[i].fold->name}, {"metrics", s.folds[i].ToJson()}});
    }
  } else {
    WriteFileAtomic(dir / "cv_folds.csv", csv.str());
    s.test = EvaluateProbabilities(info, plan.test, fits.test);
    WritePredictions(info, plan.test, fits.test, dir / "predictions.csv");
    analysis::WriteConfusionFigure(info.classes, s.test.confusion, s.test.precision_pct, dir / "confusion.png");
    j["test"] = s.test.ToJson();
  }
  auto& means = j[lopo ? "mean_sd" : "cv"];
  means = {{"folds", s.folds.size()}};
  means.update(FoldMeansJson(s));
  WriteFileAtomic(dir / "metrics.json", JsonText(j, dir / "metrics.json", 2) + "\n");
  dir.Commit();
  return s;
}

RunSummary RunBaseline(const BaselineOptions& o, const std::string& out, const LogFn& log) {
  const auto t0 = std::chrono::steady_clock::now();
  const BaselineRun r = PrepareBaseline(o);
  BaselineFits fits;
  fits.features = r.features.cols;
  for (const EvalFold& f : r.plan.folds) {
    if (f.held.empty()) continue;
    fits.folds.push_back({&f, r.Fit(f.fit, f.held)});
  }
  if (o.protocol != Protocol::kLopo) fits.test = r.Fit(r.plan.train, r.plan.test);
  RunSummary s = WriteBaselineRun(o, r.info, r.plan, fits, out, log);
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

}  // namespace reachcast::train
