// Early prediction (early.h): a run's model along the observed time and the fraction of the
// motion, and a confidence stopping rule.
#include "reachcast/train/run_artefacts.h"
#include "reachcast/train/early.h"
#include "reachcast/core/json_text.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "reachcast/analysis/analysis.h"
#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "reachcast/io/files.h"
#include "reachcast/model/deploy.h"
#include "reachcast/train/metrics.h"
#include "reachcast/train/run.h"
#include "reachcast/train/trainer.h"

namespace fs = std::filesystem;

namespace reachcast::train {

bool EarlyOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, double v, const std::string& why) {
    if (error) *error = {f, std::to_string(v), why};
    return false;
  };
  if (!(step_s > 0.0 && step_s <= 5.0)) return fail("step_s", step_s, "must be in (0, 5] seconds");
  for (double f : fractions) {
    if (!(f > 0 && f <= 1)) return fail("fractions", f, "must be in (0, 1]");
  }
  for (double t : thresholds) {
    if (!(t > 0 && t <= 1)) return fail("thresholds", t, "must be in (0, 1]");
  }
  if (batch_size < 1) return fail("batch_size", batch_size, "at least 1");
  return true;
}

namespace {

// Probabilities of every motion observed as far as its own Observation says; motions with
// the same row counts are batched together.
torch::Tensor ProbabilitiesAt(const SetProbabilities& probabilities, int classes, const TensorSet& all,
                              const std::vector<Observation>& obs) {
  std::map<std::pair<int, int>, std::vector<int64_t>> groups;
  for (size_t i = 0; i < obs.size(); ++i)
    groups[{obs[i].camera_rows, obs[i].imu_rows}].push_back(static_cast<int64_t>(i));
  torch::Tensor out = torch::zeros({all.size(), classes});
  for (const auto& [key, rows] : groups) {
    Observation o;
    o.camera_rows = key.first;
    o.imu_rows = key.second;
    const torch::Tensor p = probabilities(all.Prefix(o).Select(rows)).to(torch::kFloat);
    out.index_copy_(0, torch::tensor(rows, torch::kLong), p);
  }
  return out;
}

EarlyPoint Score(const torch::Tensor& probs, const std::vector<int>& truth, const std::vector<std::string>& classes,
                 double at, double mean_observed) {
  const auto pred = probs.argmax(1);
  std::vector<int> p(truth.size());
  for (size_t i = 0; i < truth.size(); ++i) p[i] = static_cast<int>(pred[static_cast<int64_t>(i)].item<int64_t>());
  const Metrics m = Evaluate(truth, p, classes);
  EarlyPoint e;
  e.at = at;
  e.n = m.n;
  e.mean_observed_s = mean_observed;
  e.top1 = m.top1;
  e.macro_f1 = m.macro_f1;
  e.column_accuracy = m.column_accuracy;
  e.row_accuracy = m.row_accuracy;
  return e;
}

// Clamps an observation to the stored rows of the windows.
Observation Clamp(Observation o, const TensorSet& s) {
  o.camera_rows = std::min<int>(o.camera_rows, static_cast<int>(std::max<int64_t>(1, s.camera_rows())));
  o.imu_rows = std::min<int>(o.imu_rows, static_cast<int>(std::max<int64_t>(1, s.imu_rows())));
  return o;
}

}  // namespace

EarlyResult EvaluateEarly(model::ReachNet& net, const dataset::DatasetInfo& info, const std::vector<size_t>& motions,
                          const EarlyOptions& o) {
  return EvaluateEarly([&](const TensorSet& s) { return PredictProbabilities(net, s, o.batch_size); }, net->config,
                       info, motions, o);
}

EarlyResult EvaluateEarly(const SetProbabilities& probabilities, const model::ModelConfig& config,
                          const dataset::DatasetInfo& info, const std::vector<size_t>& motions, const EarlyOptions& o) {
  SettingProblem err;
  if (!o.IsValid(&err)) throw InvalidSetting("early", err);
  if (motions.empty()) throw InputError(info.dir, "motions", "0", "no motions to evaluate");
  const TensorSet all = LoadTensors(info, motions, config);
  EarlyResult r;
  r.model = config.Modalities().Text();
  r.motions = static_cast<int>(motions.size());
  // The stored window: what the rows hold, in seconds (the longer of the two streams' spans).
  r.horizon_s = std::max(all.camera_rows() > 0 ? static_cast<double>(all.camera_rows()) / info.camera_hz : 0.0,
                         all.imu_rows() > 0 ? static_cast<double>(all.imu_rows()) / info.imu_hz : 0.0);
  std::vector<int> truth;
  std::vector<double> duration, full;  // annotated duration; what can be observed of it
  for (size_t i : motions) {
    const dataset::MotionEntry& m = info.motions[i];
    truth.push_back(m.label);
    const double d = m.duration_s > 0 ? m.duration_s : r.horizon_s;
    duration.push_back(d);
    full.push_back(std::min(d, r.horizon_s));
    if (d > r.horizon_s + 1e-9) ++r.cut;
  }
  const size_t n = motions.size();
  auto observe = [&](const std::vector<double>& seconds) {
    std::vector<Observation> obs;
    for (double s : seconds) obs.push_back(Clamp(ObserveSeconds(info, s), all));
    return obs;
  };
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / static_cast<double>(v.size());
  };

  // Time axis: k step for k = 1, 2, ... while some motion is still going, then the full motion.
  const double longest = *std::max_element(full.begin(), full.end());
  std::vector<double> grid;
  for (int k = 1; k * o.step_s < longest - 1e-9; ++k) grid.push_back(k * o.step_s);
  std::vector<torch::Tensor> grid_probs;
  for (double t : grid) {
    std::vector<double> seen(n);
    for (size_t i = 0; i < n; ++i) seen[i] = std::min(t, full[i]);
    grid_probs.push_back(ProbabilitiesAt(probabilities, config.num_classes, all, observe(seen)));
    r.by_time.push_back(Score(grid_probs.back(), truth, info.classes, t, mean(seen)));
  }
  const torch::Tensor full_probs = ProbabilitiesAt(probabilities, config.num_classes, all, observe(full));
  r.by_time.push_back(Score(full_probs, truth, info.classes, -1, mean(full)));

  for (double f : o.fractions) {
    std::vector<double> seen(n);
    for (size_t i = 0; i < n; ++i) seen[i] = std::min(f * duration[i], r.horizon_s);
    r.by_fraction.push_back(Score(ProbabilitiesAt(probabilities, config.num_classes, all, observe(seen)), truth,
                                  info.classes, f, mean(seen)));
  }

  // Confidence stopping: the first grid time (before the motion ends) whose top probability
  // reaches the threshold, else the full motion.
  std::vector<torch::Tensor> top_p, top_k;
  for (const auto& p : grid_probs) {
    auto mx = p.max(1);
    top_p.push_back(std::get<0>(mx));
    top_k.push_back(std::get<1>(mx));
  }
  const auto full_k = full_probs.argmax(1);
  for (double th : o.thresholds) {
    StoppingPoint s;
    s.threshold = th;
    s.n = static_cast<int>(n);
    double correct = 0, early = 0, when = 0, grace = 0;
    for (size_t i = 0; i < n; ++i) {
      const auto row = static_cast<int64_t>(i);
      double t = full[i];
      int64_t decision = full_k[row].item<int64_t>();
      bool decided = false;
      for (size_t k = 0; k < grid.size() && grid[k] < full[i] - 1e-9; ++k) {
        if (top_p[k][row].item<float>() >= th) {
          t = grid[k];
          decision = top_k[k][row].item<int64_t>();
          decided = true;
          break;
        }
      }
      if (!decided) ++s.at_full;
      correct += decision == truth[i];
      early += t / duration[i];
      when += t;
      grace += duration[i] - t;
    }
    s.accuracy = correct / static_cast<double>(n);
    s.earliness = early / static_cast<double>(n);
    s.harmonic_mean = s.accuracy + 1.0 - s.earliness > 0
                          ? 2.0 * s.accuracy * (1.0 - s.earliness) / (s.accuracy + 1.0 - s.earliness)
                          : 0.0;
    s.mean_decision_s = when / static_cast<double>(n);
    s.mean_grace_s = grace / static_cast<double>(n);
    r.stopping.push_back(s);
  }
  return r;
}

std::string EarlyResult::Table() const {
  std::ostringstream s;
  char b[200];
  std::snprintf(b, sizeof(b), "early prediction, model %s, %d motions (stored window %.2f s, %d motions cut at it)\n",
                model.c_str(), motions, horizon_s, cut);
  s << b;
  s << "  observed after onset | top-1   macro-F1  column  row\n";
  for (const EarlyPoint& p : by_time) {
    if (p.at < 0) {
      std::snprintf(b, sizeof(b), "  full motion (%.2f s)  | %.3f   %.3f     %.3f   %.3f\n", p.mean_observed_s, p.top1,
                    p.macro_f1, p.column_accuracy, p.row_accuracy);
    } else {
      std::snprintf(b, sizeof(b), "  %5.2f s              | %.3f   %.3f     %.3f   %.3f\n", p.at, p.top1, p.macro_f1,
                    p.column_accuracy, p.row_accuracy);
    }
    s << b;
  }
  s << "  fraction of motion   | top-1   macro-F1  column  row\n";
  for (const EarlyPoint& p : by_fraction) {
    std::snprintf(b, sizeof(b), "  %3.0f %%  (%.2f s)     | %.3f   %.3f     %.3f   %.3f\n", 100 * p.at,
                  p.mean_observed_s, p.top1, p.macro_f1, p.column_accuracy, p.row_accuracy);
    s << b;
  }
  s << "  stop when top p >=   | accuracy earliness harmonic-mean decision  grace  at-full\n";
  for (const StoppingPoint& p : stopping) {
    std::snprintf(b, sizeof(b), "  %.2f                 | %.3f    %.3f     %.3f         %.2f s    %.2f s %d\n",
                  p.threshold, p.accuracy, p.earliness, p.harmonic_mean, p.mean_decision_s, p.mean_grace_s, p.at_full);
    s << b;
  }
  s << "  (earliness: mean fraction of the motion observed at the decision; harmonic mean 2a(1-e)/(a+1-e))\n";
  return s.str();
}

void EarlyResult::Write(const std::string& out) const {
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec)
    throw InputError(out, "mkdir", ec.message(), "cannot create the output folder");  // atomic: EarlyRun stages it
  auto points = [](const std::vector<EarlyPoint>& v, const std::string& key) {
    std::ostringstream c;
    c << key << ",n,mean_observed_s,top1,macro_f1,column_accuracy,row_accuracy\n";
    for (const EarlyPoint& p : v) {
      if (p.at < 0) {
        c << "full";
      } else {
        c << p.at;
      }
      c << ',' << p.n << ',' << p.mean_observed_s << ',' << p.top1 << ',' << p.macro_f1 << ',' << p.column_accuracy
        << ',' << p.row_accuracy << '\n';
    }
    return c.str();
  };
  WriteFileAtomic((fs::path(out) / "early_time.csv").string(), points(by_time, "observed_s"));
  WriteFileAtomic((fs::path(out) / "early_fraction.csv").string(), points(by_fraction, "fraction"));
  std::ostringstream c;
  c << "threshold,n,accuracy,earliness,harmonic_mean,mean_decision_s,mean_grace_s,decided_at_full\n";
  nlohmann::ordered_json j;
  j["model"] = model;
  j["motions"] = motions;
  j["stored_window_s"] = horizon_s;
  j["motions_cut_at_window"] = cut;
  j["stopping"] = nlohmann::json::array();
  for (const StoppingPoint& p : stopping) {
    c << p.threshold << ',' << p.n << ',' << p.accuracy << ',' << p.earliness << ',' << p.harmonic_mean << ','
      << p.mean_decision_s << ',' << p.mean_grace_s << ',' << p.at_full << '\n';
    j["stopping"].push_back({{"threshold", p.threshold},
                             {"accuracy", p.accuracy},
                             {"earliness", p.earliness},
                             {"harmonic_mean", p.harmonic_mean},
                             {"mean_decision_s", p.mean_decision_s},
                             {"mean_grace_s", p.mean_grace_s},
                             {"decided_at_full", p.at_full}});
  }
  WriteFileAtomic((fs::path(out) / "early_stopping.csv").string(), c.str());
  auto json_points = [](const std::vector<EarlyPoint>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (const EarlyPoint& p : v) {
      a.push_back({{"at", p.at < 0 ? nlohmann::json("full") : nlohmann::json(p.at)},
                   {"n", p.n},
                   {"mean_observed_s", p.mean_observed_s},
                   {"top1", p.top1},
                   {"macro_f1", p.macro_f1},
                   {"column_accuracy", p.column_accuracy},
                   {"row_accuracy", p.row_accuracy}});
    }
    return a;
  };
  j["by_time"] = json_points(by_time);
  j["by_fraction"] = json_points(by_fraction);
  WriteFileAtomic((fs::path(out) / "early.json").string(),
                  JsonText(j, (fs::path(out) / "early.json").string(), 2) + "\n");
}

EarlyResult EarlyRun(const std::string& run, const std::string& dataset, const std::string& out,
                     const EarlyOptions& o) {
  LoadedRun lr = LoadRun(run, dataset);
  std::vector<size_t> test;
  for (size_t i = 0; i < lr.info.motions.size(); ++i) {
    if (lr.info.motions[i].split == dataset::Split::kTest) test.push_back(i);
  }
  if (test.empty()) throw InputError(lr.dataset_dir, "split", "test", "no test motions");
  // The deployed model (network, trees or blend), as evaluate and replay run it.
  const model::DeployedModel deployed((fs::path(run) / "reachnet.ts.pt").string());
  const int batch = o.batch_size;
  EarlyResult r = EvaluateEarly(
      [&](const TensorSet& s) {
        torch::NoGradGuard guard;
        std::vector<torch::Tensor> parts;
        for (int64_t b = 0; b < s.size(); b += batch) {
          std::vector<int64_t> rows;
          for (int64_t i = b; i < std::min<int64_t>(s.size(), b + batch); ++i) rows.push_back(i);
          parts.push_back(deployed.Probabilities(s.Select(rows).data));
        }
        return torch::cat(parts, 0);
      },
      deployed.config(), lr.info, test, o);
  r.model += " (" + std::string(model::DeployKindName(deployed.info().kind)) + ")";
  // One output: the folder appears whole (an earlier one there is replaced then).
  AtomicDirectory dir(out, [](const std::string& p) { return fs::exists(fs::path(p) / "early.json"); });
  r.Write(dir.staging());
  std::vector<analysis::Curve> t(3), f(3);
  const char* names[] = {"top-1", "macro-F1", "column"};
  for (int k = 0; k < 3; ++k) t[k].name = f[k].name = names[k];
  for (const EarlyPoint& p : r.by_time) {
    if (p.at < 0) continue;
    t[0].x.push_back(p.at), t[0].y.push_back(p.top1);
    t[1].x.push_back(p.at), t[1].y.push_back(p.macro_f1);
    t[2].x.push_back(p.at), t[2].y.push_back(p.column_accuracy);
  }
  for (const EarlyPoint& p : r.by_fraction) {
    f[0].x.push_back(p.at), f[0].y.push_back(p.top1);
    f[1].x.push_back(p.at), f[1].y.push_back(p.macro_f1);
    f[2].x.push_back(p.at), f[2].y.push_back(p.column_accuracy);
  }
  analysis::WriteEarlyFigure("score (" + r.model + ")", t, f, dir / "early.png");
  dir.Commit();
  return r;
}

}  // namespace reachcast::train
