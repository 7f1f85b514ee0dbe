// One run of the protocol (run.h): the options checked, the folds fitted with every candidate,
// the deployed model chosen by validation (on whole participants, or, for the people it was
// trained on, on the paper protocol's cross-validation folds), and the run's files written.
// The pieces it uses live by job: protocol.cpp (folds), recipe_search.cpp (the network's fits),
// candidates.cpp (the choice), records.cpp (what is written), run_artefacts.cpp (reading back).
#include "reachcast/train/run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <nlohmann/json.hpp>
#include <sstream>

#include "candidates.h"
#include "folds.h"
#include "recipe_search.h"
#include "run_fits.h"
#include "records.h"
#include "reachcast/analysis/analysis.h"
#include "reachcast/core/error.h"
#include "reachcast/core/json_text.h"
#include "reachcast/io/files.h"
#include "reachcast/model/deploy.h"
#include "reachcast/model/export.h"
#include "reachcast/train/baseline.h"
#include "reachcast/train/jobs.h"

namespace fs = std::filesystem;

namespace reachcast::train {

namespace {

// The progress a run reports (RunProgress): fits counted as they start, once each.
struct ProgressState {
  ProgressFn fn;
  RunProgress now;
  std::set<std::string> started;
  void Started(const std::string& name, bool trees, const std::string& tag) {
    if (!fn || !started.insert(name + (trees ? " trees" : " network")).second) return;
    ++now.fit;
    now.what = (trees ? "trees " : "network ") + tag;
    now.detail = trees ? "fitting the gradient-boosted trees" : "starting";
    fn(now);
  }
  void Detail(const std::string& detail) {
    if (!fn) return;
    now.detail = detail;
    fn(now);
  }
  // A trees fit's rounds as its detail ("trees of face: round 40/200").
  std::function<void(int, int)> Rounds(const std::string& what) {
    if (!fn) return {};
    return [this, what](int k, int n) { Detail(what + ": round " + std::to_string(k) + "/" + std::to_string(n)); };
  }
};

// What every step of a protocol run shares: the options, the dataset, the fitted model
// configuration, the window limit, the folds, and the trees' features (when the run fits them).
struct ProtocolRun {
  const RunOptions& o;
  const std::string& out;
  const LogFn& log;
  dataset::DatasetInfo info;
  model::ModelConfig c;
  Observation limit;
  ProtocolPlan plan;
  TreeData trees;
  StreamTrees stream_trees;  // each stream's alone, in a run on more than one (PrepareTrees)
  bool fits_network = true, fits_trees = true;
  bool writes_trees_run = false;  // the trees candidate as the tree baseline's run (o.trees_run)
  std::shared_ptr<ProgressState> progress = std::make_shared<ProgressState>();  // RunProtocol's, or none
  std::string Path(const std::string& name) const { return (fs::path(out) / name).string(); }
  // The validation fits named so far, by the motions each is fitted on (in their order).
  mutable std::map<std::vector<size_t>, std::string> validation_fits = {};
  // The name of the validation fit on `motions`: `name`, unless an earlier validation fold of
  // this run is fitted on the same motions, in which case it is that fit (the same options on
  // the same motions give the same weights and trees), made once. Leave-one-participant-out
  // runs have such folds: the others of two people next to each other in order differ in one
  // person, so the inner fold that holds out that person trains both on the same people (8 of
  // 24 validation fits repeated on reach-to-grasp's 8 people).
  std::string ValidationFitName(const std::vector<size_t>& motions, const std::string& name) const {
    return validation_fits.emplace(motions, name).first->second;
  }
  // The trees of the fit called `name` (its checkpoint's name) on `fit`: read where a fit job
  // left them (RunOptions::fit_cache, jobs.h), else fitted.
  model::TreeModel Trees(const std::vector<size_t>& fit, const std::string& name) const {
    if (!o.fit_cache.empty()) {
      const std::string file = CachedTreesPath(o.fit_cache, name);
      if (fs::exists(file)) {
        return model::TreeModel::FromBytes(ReadWholeFile(file), trees.spec, static_cast<int>(info.classes.size()),
                                           file);
      }
    }
    return FitTrees(trees, info, fit, progress->Rounds("trees on " + std::to_string(fit.size()) + " motions"));
  }
  // Stream k's trees alone, fitted on `fit`, their probabilities of `held` into c's
  // stream_trees[k] (the others left undefined until fitted); the model returned.
  model::TreeModel StreamTreesInto(size_t k, const std::vector<size_t>& fit, const std::vector<size_t>& held,
                                   CandidateProbs* c) const {
    c->stream_trees.resize(stream_trees.size());
    c->stream_names.clear();
    for (const auto& st : stream_trees) c->stream_names.push_back(st.first);
    model::TreeModel m =
        FitTrees(stream_trees[k].second, info, fit, progress->Rounds("trees of " + stream_trees[k].first));
    c->stream_trees[k] = m.Predict(stream_trees[k].second.features.Rows(held));
    return m;
  }
  // The trees candidate's fits written as the baseline's run folder, when asked for.
  void WriteTreesRun(BaselineFits fits, RunSummary* s) const {
    if (!writes_trees_run) return;
    fits.features = trees.features.cols;
    s->trees_run = std::make_shared<RunSummary>(WriteBaselineRun(BaselineFor(o), info, plan, fits, o.trees_run));
  }
};

// The choice without validation folds: a forced network or trees (nothing to weigh).
bool NeedsValidation(ModelChoice m) { return m == ModelChoice::kAuto || m == ModelChoice::kBlend; }

// The trees' features, which the trees see as the network's recipe starts (per frame or not);
// with `streams`, each stream's too where the choice may take them (a fusion's fallback). A fit
// job fits only the trees on all streams (the run fits each stream's itself), so it asks for none.
void PrepareRunTrees(ProtocolRun* r, bool streams) {
  model::ModelConfig tc = r->c;
  tc.face_per_frame = r->c.face && r->o.face_per_frame;
  r->trees = PrepareTrees(r->info, tc, r->limit, BaselineFor(r->o).Params(),
                          streams && NeedsValidation(r->o.model) ? &r->stream_trees : nullptr);
}

// Step 1: the options checked against each other and the dataset, the model fitted to it (and
// the trees' features, unless !trees_now: a fit job prepares them when it fits trees).
ProtocolRun PrepareProtocolRun(const RunOptions& o, const std::string& out, const LogFn& log, bool trees_now = true) {
  if (o.folds < 0 || o.folds == 1 || o.folds > 50)
    throw InputError("train", "--folds", std::to_string(o.folds), "0 or 2..50");
  if (!(o.observe_s >= 0)) throw InputError("train", "--observe", std::to_string(o.observe_s), "must be >= 0 seconds");
  if (o.validation_epochs < 0 || o.validation_epochs > 10000) {
    throw InputError("train", "--validation-epochs", std::to_string(o.validation_epochs),
                     "0 (those of --epochs) or 1..10000");
  }
  if (o.protocol == Protocol::kPaper && o.only_fold > 0 && o.folds < 2) {
    throw InputError("train", "--only-fold", std::to_string(o.only_fold), "needs --folds 2 or more");
  }
  if (o.only_fold < 0 || (o.folds >= 2 && o.only_fold > o.folds)) {
    throw InputError("train", "--only-fold", std::to_string(o.only_fold), "must be 1.." + std::to_string(o.folds));
  }
  ProtocolRun r{o, out, log, dataset::LoadDatasetInfo(o.dataset), model::ModelConfig::For(o.preset), {}, {}, {}, {}};
  r.c.SetModalities(o.modalities);
  if (o.depth_input_pool < 0 || o.depth_input_pool > 16) {
    throw InputError("train", "--depth-pool", std::to_string(o.depth_input_pool), "must be 1..16 (0: the preset's)");
  }
  if (o.depth_input_pool > 0) r.c.depth_input_pool = o.depth_input_pool;
  FitToDataset(&r.c, r.info);
  SettingProblem err;
  if (!r.c.IsValid(&err)) throw InvalidSetting("train", err, "model");
  r.limit = o.observe_s > 0 ? ObserveSeconds(r.info, o.observe_s) : Observation{};
  r.plan = PlanProtocol(r.info, o.protocol, o.folds, o.train.seed);
  r.fits_network = o.model != ModelChoice::kTrees;
  r.fits_trees = o.model != ModelChoice::kNetwork;
  r.writes_trees_run = r.fits_trees && !o.trees_run.empty() && o.only_fold == 0;
  if (r.fits_trees && trees_now) PrepareRunTrees(&r, /*streams=*/true);
  return r;
}

// One fold's candidates on its held motions, and what it deployed.
struct FoldResult {
  Choice choice;
  CandidateProbs held;            // each candidate's probabilities of the held motions
  torch::Tensor deployed;         // the chosen candidate's
  Metrics metrics;                // the deployed model's on the held motions
  nlohmann::ordered_json recipe;  // the network's
  TrainResult net;                // the fits, for the final export
  model::TreeModel trees;
};

// The options of a validation fold's network: the run's recipe (a recipe search is not
// repeated in every validation fold), with the validation fits' epochs.
RunOptions ValidationFitOptions(const RunOptions& o) {
  RunOptions inner = o;
  inner.recipe_search = false;
  inner.train = ValidationTrainOptions(o);
  return inner;
}

// A validation fold's fits are called after the fit they choose for: NAME.val<g + 1>.
std::string ValidationSuffix(size_t g) { return ".val" + std::to_string(g + 1); }

// Each candidate's probabilities of several folds' held motions, joined in the folds' order
// (every fold holds the same candidates).
CandidateProbs JoinFolds(const std::vector<CandidateProbs>& folds) {
  CandidateProbs v;
  if (folds.empty()) return v;
  auto join = [&](const auto& part) {
    std::vector<torch::Tensor> parts;
    for (const CandidateProbs& f : folds) parts.push_back(part(f));
    return torch::cat(parts, 0);
  };
  const CandidateProbs& first = folds.front();
  if (first.network.defined()) v.network = join([](const CandidateProbs& f) { return f.network; });
  if (first.trees.defined()) v.trees = join([](const CandidateProbs& f) { return f.trees; });
  for (size_t k = 0; k < first.stream_trees.size(); ++k)
    v.stream_trees.push_back(join([k](const CandidateProbs& f) { return f.stream_trees.at(k); }));
  v.stream_names = first.stream_names;
  return v;
}

// The candidates' probabilities of the motions each validation fold of `fit` holds out, each
// fitted on the rest (the network with the run's recipe: a recipe search is not repeated in
// every validation fold), in the order of the folds' motions (*motions; *fold_sizes: each
// fold's count).
CandidateProbs ValidationProbs(const ProtocolRun& p, const std::vector<size_t>& fit, const std::string& name,
                               const std::string& tag, std::vector<size_t>* motions, std::string* by,
                               std::vector<size_t>* fold_sizes) {
  const ValidationFolds vf = CandidateFolds(p.info, fit, p.o.train.seed);
  *by = vf.by;
  if (!vf.across_people && ResolveRecipeFor(p.o.recipe_for, p.o.protocol) == RecipeFor::kNewPeople) {
    // The model is for new people, but one person cannot be held out from one person.
    p.log(tag + ": one training participant: the deployed model is chosen on " + vf.by +
          ", which cannot show how a candidate does on someone else");
  }
  const RunOptions inner = ValidationFitOptions(p.o);
  std::vector<CandidateProbs> held;
  for (size_t g = 0; g < vf.folds.size(); ++g) {
    const auto& [tr, va] = vf.folds[g];
    const std::string gs = ValidationSuffix(g);
    const std::string fit_name = p.ValidationFitName(tr, name + gs);
    if (fit_name != name + gs) p.log(tag + gs + ": the same motions as " + fit_name + ", one fit for both");
    CandidateProbs h;
    if (p.fits_network) {
      p.progress->Started(fit_name, false, tag + gs);
      Recipe recipe;
      TrainResult r = FitWithRecipe(p.info, p.c, inner, tr, p.Path(fit_name), p.log, tag + gs, p.limit, &recipe);
      h.network = PredictProbabilities(r.net, LoadTensors(p.info, va, p.c, p.limit));
    }
    if (p.fits_trees) {
      p.progress->Started(fit_name, true, tag + gs);
      h.trees = p.Trees(tr, fit_name).Predict(p.trees.features.Rows(va));
      for (size_t k = 0; k < p.stream_trees.size(); ++k) p.StreamTreesInto(k, tr, va, &h);
    }
    held.push_back(std::move(h));
    motions->insert(motions->end(), va.begin(), va.end());
    fold_sizes->push_back(va.size());
  }
  return JoinFolds(held);
}

// The deployed probabilities of a choice.
torch::Tensor Deployed(const CandidateProbs& c, const Choice& choice) {
  switch (choice.kind) {
    case model::DeployKind::kNetwork: return c.network;
    case model::DeployKind::kTrees: return c.TreesOf(choice.trees_stream);
    case model::DeployKind::kBlend: return Blend(c, choice.network_weight, choice.trees_stream);
  }
  return c.network;
}

// What a choice deploys, in words for a table: "network", "trees", "trees of face" (one
// stream's), "blend (network weight 0.2)", "blend (network weight 0.2; trees of face)" (no comma:
// it is a CSV field).
std::string DeployedText(const CandidateProbs& c, const Choice& choice) {
  std::string stream;
  if (choice.kind != model::DeployKind::kNetwork && choice.trees_stream >= 0 &&
      static_cast<size_t>(choice.trees_stream) < c.stream_names.size())
    stream = "trees of " + c.stream_names[static_cast<size_t>(choice.trees_stream)];
  if (choice.kind == model::DeployKind::kNetwork) return "network";
  if (choice.kind == model::DeployKind::kTrees) return stream.empty() ? "trees" : stream;
  char w[48];
  std::snprintf(w, sizeof(w), "blend (network weight %.1f", choice.network_weight);
  return std::string(w) + (stream.empty() ? "" : "; " + stream) + ")";
}

// The protocol's fold fits, named by their checkpoints (RUN/NAME.ckpt) and logged by their tags:
// a left-out participant's, a cross-validation fold's, and the final fit on the training split.
std::string LopoName(const EvalFold& f) { return "lopo_p" + std::to_string(f.participant); }
std::string LopoTag(const EvalFold& f) { return "participant " + f.name + " out"; }
std::string FoldName(const EvalFold& f) { return "fold" + f.name; }
std::string FoldTag(const ProtocolRun& p, const EvalFold& f) {
  return "fold " + f.name + "/" + std::to_string(p.o.folds);
}
// Whether the cross-validation fold i is fitted (all of them, or --only-fold's; not an empty one).
bool FitsFold(const ProtocolRun& p, size_t i) {
  return (p.o.only_fold == 0 || static_cast<int>(i) + 1 == p.o.only_fold) && !p.plan.folds[i].held.empty();
}
// Whether the paper protocol's final fit chooses its deployed model on the run's own
// cross-validation folds of the training split rather than on folds of whole participants:
// when the model is for the people it was trained on (RecipeFor kSeenPeople, the paper
// protocol's default), as the test split holds other motions of those people; it needs two or
// more folds fitted (not an --only-fold job) and a choice to make.
bool ChoosesOnCrossValidation(const ProtocolRun& p) {
  if (p.o.protocol != Protocol::kPaper || !NeedsValidation(p.o.model) || p.o.only_fold != 0) return false;
  if (ResolveRecipeFor(p.o.recipe_for, p.o.protocol) != RecipeFor::kSeenPeople) return false;
  size_t fitted = 0;
  for (size_t i = 0; i < p.plan.folds.size(); ++i) fitted += FitsFold(p, i) ? 1 : 0;
  return fitted >= 2;
}
EvalFold FinalFold(const ProtocolRun& p) {
  EvalFold f;
  f.name = "final";
  f.fit = p.plan.train;
  f.held = p.plan.test;
  return f;
}

// One fold: the candidates fitted on its motions and tested on the held ones; with `choose`,
// the deployed one `chosen` (made on the run's cross-validation folds) or, without it, chosen on
// validation folds of its own motions (else the caller chooses).
FoldResult FitAndTestFold(const ProtocolRun& p, const EvalFold& f, const std::string& checkpoint,
                          const std::string& tag, bool choose, const Choice* chosen = nullptr) {
  FoldResult r;
  if (choose && chosen) {
    r.choice = *chosen;
  } else if (choose && NeedsValidation(p.o.model)) {
    std::vector<size_t> motions;
    std::string by;
    std::vector<size_t> sizes;
    const CandidateProbs v = ValidationProbs(p, f.fit, checkpoint, tag, &motions, &by, &sizes);
    // Scored as the protocol scores what it holds out: per participant when it leaves one out.
    r.choice = ChooseCandidate(p.info, motions, v, p.o.model, by, sizes, ScoringFor(p.o.protocol));
  } else {
    r.choice.kind = p.o.model == ModelChoice::kTrees ? model::DeployKind::kTrees : model::DeployKind::kNetwork;
    r.choice.forced = p.o.model != ModelChoice::kAuto;
    r.choice.reason = r.choice.forced ? "--model " + std::string(ModelChoiceName(p.o.model)) : "";
  }
  if (p.fits_network) {
    p.progress->Started(checkpoint, false, tag);
    Recipe recipe;
    r.net = FitWithRecipe(p.info, p.c, p.o, f.fit, p.Path(checkpoint), p.log, tag, p.limit, &recipe);
    r.recipe = recipe.Json();
    r.held.network = PredictProbabilities(r.net.net, LoadTensors(p.info, f.held, p.c, p.limit));
  }
  if (p.fits_trees) {
    p.progress->Started(checkpoint, true, tag);
    r.trees = p.Trees(f.fit, checkpoint);
    r.held.trees = r.trees.Predict(p.trees.features.Rows(f.held));
    // The trees deployed are one stream's where the choice took them (a cross-validation fold,
    // which does not choose, gets them once the final fit has: RunFinalFit).
    if (choose && r.choice.trees_stream >= 0)
      r.trees = p.StreamTreesInto(static_cast<size_t>(r.choice.trees_stream), f.fit, f.held, &r.held);
  }
  if (choose) {
    r.deployed = Deployed(r.held, r.choice);
    r.metrics = EvaluateProbabilities(p.info, f.held, r.deployed);
  }
  return r;
}

// Each fitted candidate's probabilities of the same motions, by name, in the order the run's
// files list them: the network, the trees (every stream's), and their blend at `weight` with the trees
// of `stream` (a fold's chosen ones; CandidateProbs::TreesOf).
using NamedProbs = std::vector<std::pair<std::string, torch::Tensor>>;
NamedProbs NamedCandidates(const CandidateProbs& c, double weight, int stream) {
  NamedProbs v;
  if (c.network.defined()) v.emplace_back("network", c.network);
  if (c.trees.defined()) v.emplace_back("trees", c.trees);
  if (c.network.defined() && c.trees.defined()) v.emplace_back("blend", Blend(c, weight, stream));
  return v;
}

// Each candidate's metrics on the held motions, by name.
std::map<std::string, Metrics> CandidateMetrics(const dataset::DatasetInfo& info, const std::vector<size_t>& held,
                                                const NamedProbs& c) {
  std::map<std::string, Metrics> m;
  for (const auto& [name, probs] : c) m[name] = EvaluateProbabilities(info, held, probs);
  return m;
}

// Each candidate's metrics over the folds (the blend's at each fold's own weight, or at the
// final fit's when the folds do not choose), and on the test split.
struct CandidateTally {
  std::map<std::string, FoldStats> stats;
  std::map<std::string, std::vector<Metrics>> folds;
  void Add(const dataset::DatasetInfo& info, const std::vector<size_t>& held, const NamedProbs& c) {
    for (const auto& [name, m] : CandidateMetrics(info, held, c)) {
      stats[name].Add(m);
      folds[name].push_back(m);
    }
  }
  void Into(RunSummary* s, const std::map<std::string, Metrics>& test) const {
    for (const char* name : {"network", "trees", "blend"}) {
      const auto it = folds.find(name);
      const auto t = test.find(name);
      if (it == folds.end() && t == test.end()) continue;
      CandidateSummary c;
      c.name = name;
      if (it != folds.end()) {
        c.folds = it->second;
        RunSummary tmp;
        stats.at(name).Into(&tmp);
        c.cv_top1 = tmp.cv_top1;
        c.cv_ovr = tmp.cv_ovr;
        c.cv_macro_f1 = tmp.cv_macro_f1;
      }
      if (t != test.end()) c.test = t->second;
      s->candidates.push_back(c);
    }
  }
};

// validation folds of the other participants; OUT/lopo.csv and OUT/metrics.json.
void RunLeaveOneOut(const ProtocolRun& p, RunSummary* s) {
  FoldStats stats;
  CandidateTally tally;
  std::vector<nlohmann::ordered_json> recipes(p.plan.folds.size()), choices(p.plan.folds.size());
  std::map<std::string, int> chosen;
  BaselineFits trees;
  // Every left-out motion's probabilities, by the deployed model and by each candidate (the
  // blend at its fold's weight), in the folds' order.
  std::vector<size_t> held;
  std::vector<torch::Tensor> deployed;
  std::vector<NamedProbs> fold_candidates;
  std::ostringstream lp;
  lp << "participant,n,top1,ovr_accuracy,macro_precision,macro_recall,macro_f1,deployed\n";
  for (size_t i = 0; i < p.plan.folds.size(); ++i) {
    const EvalFold& f = p.plan.folds[i];
    const FoldResult r = FitAndTestFold(p, f, LopoName(f), LopoTag(f), /*choose=*/true);
    held.insert(held.end(), f.held.begin(), f.held.end());
    deployed.push_back(r.deployed);
    fold_candidates.push_back(NamedCandidates(r.held, r.choice.network_weight, r.choice.trees_stream));
    recipes[i] = r.recipe;
    choices[i] = r.choice.ToJson();
    ++chosen[std::string(model::DeployKindName(r.choice.kind))];
    tally.Add(p.info, f.held, fold_candidates.back());
    if (r.held.trees.defined()) trees.folds.push_back({&f, r.held.trees});
    s->folds.push_back(r.metrics);
    s->fold_participants.push_back(f.participant);
    stats.Add(r.metrics);
    std::string row = MetricsCsvRow(f.name, r.metrics);
    row.pop_back();
    lp << row << ',' << DeployedText(r.held, r.choice) << '\n';
    if (p.log) {
      p.log("participant " + f.name + " out: deployed " + std::string(model::DeployKindName(r.choice.kind)) +
            ", top-1 " + std::to_string(r.metrics.top1) + ", macro-F1 " + std::to_string(r.metrics.macro_f1));
    }
  }
  stats.Into(s);
  tally.Into(s, {});
  for (const auto& [kind, n] : chosen)
    s->deployed += (s->deployed.empty() ? "" : ", ") + kind + " " + std::to_string(n);
  s->deployed_reason = "chosen per left-out participant on validation folds of the others";
  WriteFileAtomic(p.Path("lopo.csv"), lp.str());
  if (!held.empty()) {
    WritePredictions(p.info, held, torch::cat(deployed, 0), p.Path("predictions.csv"));
    // Every fold fits the same candidates: each one's folds joined in order.
    NamedProbs all;
    for (size_t k = 0; k < fold_candidates.front().size(); ++k) {
      std::vector<torch::Tensor> parts;
      for (const NamedProbs& fold : fold_candidates) parts.push_back(fold.at(k).second);
      all.emplace_back(fold_candidates.front()[k].first, torch::cat(parts, 0));
    }
    WriteCandidatePredictions(p.info, held, all, p.Path("candidate_predictions.csv"));
  }
  nlohmann::ordered_json j;
  j["protocol"] = ProtocolDescription(Protocol::kLopo, p.o.folds);
  j["model_choice"] = std::string(ModelChoiceName(p.o.model));
  j["validation"] = std::string(ValidationName(p.o.validation));
  j["dataset"] = p.o.dataset;
  j["model"] = p.c.ToJson();
  j["deployed"] = s->deployed;
  j["participants"] = nlohmann::json::array();
  for (size_t i = 0; i < s->folds.size(); ++i) {
    j["participants"].push_back({{"participant", s->fold_participants[i]},
                                 {"choice", choices[i]},
                                 {"recipe", recipes[i]},
                                 {"metrics", s->folds[i].ToJson()}});
  }
  j["mean_sd"] = FoldMeansJson(*s);
  j["candidates"] = CandidatesJson(*s);
  AddProvenance(p.o, &j);
  WriteFileAtomic(p.Path("metrics.json"), JsonText(j, p.Path("metrics.json"), 2) + "\n");
  p.WriteTreesRun(trees, s);
}

// The paper's cross-validation folds on the training split (or the one --only-fold asks
// for): each fold's candidates, kept for the deployed model's cross-validation figures once
// the final fit has chosen it.
struct CrossValidation {
  std::vector<const EvalFold*> folds;
  std::vector<CandidateProbs> held;
  std::vector<nlohmann::ordered_json> recipes;
};
CrossValidation RunCrossValidationFits(const ProtocolRun& p) {
  CrossValidation cv;
  for (size_t f = 0; f < p.plan.folds.size(); ++f) {
    if (!FitsFold(p, f)) continue;
    const EvalFold& fold = p.plan.folds[f];
    FoldResult r = FitAndTestFold(p, fold, FoldName(fold), FoldTag(p, fold), /*choose=*/false);
    // Each stream's trees alone too where these folds make the choice (a fusion's fallback).
    if (p.fits_trees && ChoosesOnCrossValidation(p)) {
      for (size_t k = 0; k < p.stream_trees.size(); ++k) p.StreamTreesInto(k, fold.fit, fold.held, &r.held);
    }
    cv.folds.push_back(&fold);
    cv.held.push_back(r.held);
    cv.recipes.push_back(r.recipe);
  }
  return cv;
}

// The deployed model chosen on the cross-validation folds' held motions (ChoosesOnCrossValidation):
// each candidate's predictions of them, joined in the folds' order, scored pooled as the test
// split is, the one-standard-error rule taken over the folds.
Choice ChooseOnCrossValidation(const ProtocolRun& p, const CrossValidation& cv) {
  std::vector<size_t> motions, sizes;
  for (const EvalFold* f : cv.folds) {
    motions.insert(motions.end(), f->held.begin(), f->held.end());
    sizes.push_back(f->held.size());
  }
  const CandidateProbs v = JoinFolds(cv.held);
  const std::string by = std::to_string(cv.folds.size()) +
                         " cross-validation folds of the training split (other motions of the same people, as the "
                         "test split holds)";
  return ChooseCandidate(p.info, motions, v, p.o.model, by, sizes, ValidationScoring::kPooled);
}

// Whether the deployed model's cross-validation folds are each judged by the choice the other
// folds make: where the run chose on them, with `folds` (two or more) to judge.
bool NestsTheChoice(const ProtocolRun& p, size_t folds) { return ChoosesOnCrossValidation(p) && folds >= 2; }

// The choice the cross-validation folds other than fold i make (ChooseOnCrossValidation on them).
Choice ChoiceWithoutFold(const ProtocolRun& p, const CrossValidation& cv, size_t i) {
  CrossValidation others;
  for (size_t j = 0; j < cv.folds.size(); ++j) {
    if (j == i) continue;
    others.folds.push_back(cv.folds[j]);
    others.held.push_back(cv.held[j]);
  }
  return ChooseOnCrossValidation(p, others);
}

// The deployed model's folds (OUT/cv_folds.csv, or OUT/fold<k>_metrics.csv for an
// independent fold job) and every candidate's. Where the run chose on these folds
// (ChoosesOnCrossValidation), fold i is judged by the choice the other folds make (kind, blend
// weight and trees), so the deployed row's figures are those of the choosing procedure on motions
// it did not choose on, not of a choice made on them (nested cross-validation of the choice);
// each candidate's blend too is at the weight the other folds chose. Else every fold is judged
// by `choice`, the final fit's.
void WriteCrossValidation(const ProtocolRun& p, const CrossValidation& cv, const Choice& choice, RunSummary* s,
                          CandidateTally* tally) {
  std::ostringstream csv;
  csv << "fold,n,top1,ovr_accuracy,macro_precision,macro_recall,macro_f1,deployed\n";
  FoldStats stats;
  const bool nested = NestsTheChoice(p, cv.folds.size());
  for (size_t i = 0; i < cv.folds.size(); ++i) {
    const Choice fold_choice = nested ? ChoiceWithoutFold(p, cv, i) : choice;
    const Metrics m = EvaluateProbabilities(p.info, cv.folds[i]->held, Deployed(cv.held[i], fold_choice));
    s->folds.push_back(m);
    s->fold_deployed.push_back(DeployedText(cv.held[i], fold_choice));
    stats.Add(m);
    tally->Add(p.info, cv.folds[i]->held,
               NamedCandidates(cv.held[i], fold_choice.network_weight, fold_choice.trees_stream));
    std::string row = MetricsCsvRow(cv.folds[i]->name, m);
    row.pop_back();
    csv << row << ',' << s->fold_deployed.back() << '\n';
    if (p.log) {
      p.log("fold " + cv.folds[i]->name + ": top-1 " + std::to_string(m.top1) + ", macro-F1 " +
            std::to_string(m.macro_f1));
    }
  }
  if (!cv.folds.empty()) stats.Into(s);
  const std::string name =
      p.o.only_fold > 0 ? "fold" + std::to_string(p.o.only_fold) + "_metrics.csv" : std::string("cv_folds.csv");
  WriteFileAtomic(p.Path(name), csv.str());
}

// The window the deployed model was trained on: --observe, else the dataset's when every
// motion has the same (a fixed-seconds window), else 0 (windows that follow the motion).
double TrainedWindow(const ProtocolRun& p) {
  if (p.o.observe_s > 0) return p.o.observe_s;
  double w = -1;
  for (const dataset::MotionEntry& m : p.info.motions) {
    if (w < 0) w = m.window_s;
    if (std::fabs(m.window_s - w) > 1e-6) return 0;
  }
  return std::max(0.0, w);
}

// The final fit's metrics.json: the protocol, the deployed choice, every candidate's scores, the
// recipe, the test split's metrics and the folds' means.
void WriteFinalMetrics(const ProtocolRun& p, const RunSummary& s, const FoldResult& r, const model::ModelConfig& fc,
                       const CrossValidation& cv) {
  const RunOptions& o = p.o;
  nlohmann::ordered_json j;
  j["protocol"] = ProtocolDescription(Protocol::kPaper, o.folds);
  j["dataset"] = o.dataset;
  j["model"] = fc.ToJson();
  j["seed"] = o.train.seed;
  j["model_choice"] = std::string(ModelChoiceName(o.model));
  j["deployed"] = r.choice.ToJson();
  j["candidates"] = CandidatesJson(s);
  j["recipe"] = r.recipe;
  j["validation"] = std::string(ValidationName(o.validation));
  j["test"] = s.test.ToJson();
  j["cv"] = {{"folds", s.folds.size()}};
  j["cv"].update(FoldMeansJson(s));
  // What each fold deployed: the choice of the other folds where the run chose on them.
  if (!s.fold_deployed.empty()) {
    j["cv"]["deployed_per_fold"] = s.fold_deployed;
    j["cv"]["deployed_chosen"] =
        NestsTheChoice(p, s.folds.size())
            ? "each fold's on the other folds (nested: the folds the final choice was made on, "
              "each judged by a choice made without it)"
            : "the final fit's choice on every fold";
  }
  if (!cv.recipes.empty()) j["cv"]["recipes"] = cv.recipes;
  WriteFileAtomic(p.Path("metrics.json"), JsonText(j, p.Path("metrics.json"), 2) + "\n");
}

// The final fit's run.json (what `evaluate`, `replay` and the Python package read back), with
// the deployed network's history.csv and learning curves.
void WriteRunManifest(const ProtocolRun& p, const FoldResult& r, const model::ModelConfig& fc, double window_s) {
  const RunOptions& o = p.o;
  nlohmann::ordered_json run = {{"model", fc.ToJson()},
                                {"classes", p.info.classes},
                                {"dataset", o.dataset},
                                {"observe_s", o.observe_s},
                                {"window_s", window_s},
                                {"anytime", o.train.anytime},
                                {"deployed", std::string(model::DeployKindName(r.choice.kind))},
                                {"choice", r.choice.ToJson()},
                                {"modality_dropout", r.net.net ? r.recipe.value("modality_dropout", 0.0) : 0.0},
                                {"recipe", r.recipe},
                                {"best_epoch", r.net.best_epoch},
                                {"plateau_restarts", r.net.restarts},
                                {"torchscript", "reachnet.ts.pt"}};
  if (r.net.net) {
    run["weights"] = "model.pt";
    // The deployed network's epochs, and its learning curves.
    WriteHistory(r.net.log, p.Path("history.csv"));
    WriteLearningCurves(r.net.log, p.Path("learning_curve.png"));
    run["history"] = "history.csv";
    run["epochs_run"] = r.net.log.size();
  }
  run["seed"] = o.train.seed;
  AddProvenance(o, &run);
  WriteFileAtomic(p.Path("run.json"), JsonText(run, p.Path("run.json"), 2) + "\n");
}

// The deployed artefact's description: the kind chosen, the blend's weight, the trained window.
model::DeployInfo DeployedInfo(const ProtocolRun& p, const FoldResult& r, const RunSummary& s) {
  model::DeployInfo deploy;
  deploy.kind = r.choice.kind;
  deploy.network_weight = r.choice.kind == model::DeployKind::kBlend ? r.choice.network_weight : 1.0;
  deploy.window_s = TrainedWindow(p);
  if (p.o.train.anytime) {
    deploy.anytime_min_s = p.o.train.anytime_min_s;
    for (const dataset::MotionEntry& m : p.info.motions)
      deploy.anytime_max_s = std::max(deploy.anytime_max_s, m.window_s);
  }
  deploy.trees_features = r.trees.defined() ? r.trees.spec() : p.trees.spec;
  deploy.chosen = r.choice.ToJson();
  deploy.chosen["candidates"] = CandidatesJson(s);
  return deploy;
}

// The final fit on the whole training split, tested on the test split, its deployed model
// chosen on the run's cross-validation folds (a model for the people it was trained on:
// ChoosesOnCrossValidation) or else on validation folds of whole participants of the training
// split: the weights, the deployed artefact, predictions, the confusion figure, metrics.json
// and run.json.
void RunFinalFit(const ProtocolRun& p, RunSummary* s, CrossValidation cv) {
  const EvalFold final_fold = FinalFold(p);
  std::optional<Choice> on_cv;
  if (ChoosesOnCrossValidation(p)) on_cv = ChooseOnCrossValidation(p, cv);
  FoldResult r =
      FitAndTestFold(p, final_fold, final_fold.name, final_fold.name, /*choose=*/true, on_cv ? &*on_cv : nullptr);
  // The cross-validation folds report the chosen kind: with one stream's trees, theirs too
  // (already fitted where the folds made the choice).
  if (r.choice.trees_stream >= 0) {
    const auto k = static_cast<size_t>(r.choice.trees_stream);
    for (size_t i = 0; i < cv.folds.size(); ++i) {
      const auto& st = cv.held[i].stream_trees;
      if (k >= st.size() || !st[k].defined()) p.StreamTreesInto(k, cv.folds[i]->fit, cv.folds[i]->held, &cv.held[i]);
    }
  }
  s->test = r.metrics;
  s->deployed = std::string(model::DeployKindName(r.choice.kind));
  s->deployed_reason = r.choice.reason;
  CandidateTally tally;
  WriteCrossValidation(p, cv, r.choice, s, &tally);
  const NamedProbs test = NamedCandidates(r.held, r.choice.network_weight, r.choice.trees_stream);
  tally.Into(s, CandidateMetrics(p.info, p.plan.test, test));

  const model::DeployInfo deploy = DeployedInfo(p, r, *s);
  const model::ModelConfig fc = r.net.net ? r.net.net->config : p.c;  // the chosen recipe's
  if (r.net.net) WriteFileAtomic(p.Path("model.pt"), r.net.net->Serialized());
  model::ExportDeployed(r.net.net ? &r.net.net : nullptr, r.trees.defined() ? &r.trees : nullptr, fc, p.info.classes,
                        deploy, p.Path("reachnet.ts.pt"));
  WritePredictions(p.info, p.plan.test, r.deployed, p.Path("predictions.csv"));
  if (!p.plan.test.empty()) WriteCandidatePredictions(p.info, p.plan.test, test, p.Path("candidate_predictions.csv"));
  analysis::WriteConfusionFigure(p.info.classes, s->test.confusion, s->test.precision_pct, p.Path("confusion.png"));
  WriteFinalMetrics(p, *s, r, fc, cv);
  WriteRunManifest(p, r, fc, deploy.window_s);
  BaselineFits trees;
  for (size_t i = 0; i < cv.folds.size(); ++i) trees.folds.push_back({cv.folds[i], cv.held[i].trees});
  trees.test = r.held.trees;
  p.WriteTreesRun(trees, s);
}

// Every fit a run makes, in its order (FitAndTestFold's): for each fold fit, its validation
// folds' fits (where the fold chooses its deployed model) and then its own; each a network and
// trees fit, as the run fits them.
std::vector<PlannedFit> PlanFits(const ProtocolRun& p) {
  std::vector<PlannedFit> v;
  auto add = [&](const std::vector<size_t>& motions, const std::string& name, const std::string& tag, bool validation) {
    if (p.fits_network) v.push_back({name, tag, false, motions, validation});
    if (p.fits_trees) v.push_back({name, tag, true, motions, validation});
  };
  auto fold = [&](const EvalFold& f, const std::string& name, const std::string& tag, bool choose) {
    if (choose && NeedsValidation(p.o.model)) {
      const ValidationFolds vf = CandidateFolds(p.info, f.fit, p.o.train.seed);
      for (size_t g = 0; g < vf.folds.size(); ++g) {
        const std::string own = name + ValidationSuffix(g);
        if (p.ValidationFitName(vf.folds[g].first, own) == own)
          add(vf.folds[g].first, own, tag + ValidationSuffix(g), true);
      }
    }
    add(f.fit, name, tag, false);
  };
  if (p.o.protocol == Protocol::kLopo) {
    for (const EvalFold& f : p.plan.folds) fold(f, LopoName(f), LopoTag(f), true);
    return v;
  }
  for (size_t i = 0; i < p.plan.folds.size(); ++i) {
    if (FitsFold(p, i)) fold(p.plan.folds[i], FoldName(p.plan.folds[i]), FoldTag(p, p.plan.folds[i]), false);
  }
  if (p.o.only_fold == 0) {
    const EvalFold f = FinalFold(p);
    fold(f, f.name, f.name, /*choose=*/!ChoosesOnCrossValidation(p));  // the folds above choose
  }
  return v;
}

}  // namespace

std::string CachedTreesPath(const std::string& cache, const std::string& name) {
  return (fs::path(cache) / (name + ".trees.ubj")).string();
}

struct RunFits::State {
  RunOptions o;
  std::string out;
  LogFn log;
  std::optional<ProtocolRun> p;
  bool trees_ready = false;
};

RunFits::RunFits(const RunOptions& o, const std::string& out, const LogFn& log) : state_(new State{o, out, log, {}}) {
  state_->p.emplace(PrepareProtocolRun(state_->o, state_->out, state_->log, /*trees_now=*/false));
  fits_ = PlanFits(*state_->p);
}

RunFits::~RunFits() = default;

void RunFits::Fit(size_t i) {
  ProtocolRun& p = *state_->p;
  const PlannedFit& f = fits_.at(i);
  if (f.trees) {
    if (p.o.fit_cache.empty()) throw std::logic_error("RunFits::Fit: trees need RunOptions::fit_cache");
    if (!state_->trees_ready) PrepareRunTrees(&p, /*streams=*/false), state_->trees_ready = true;
    fs::create_directories(p.o.fit_cache);
    WriteFileAtomic(CachedTreesPath(p.o.fit_cache, f.name), FitTrees(p.trees, p.info, f.motions).Bytes());
    return;
  }
  fs::create_directories(p.out);
  Recipe recipe;
  FitWithRecipe(p.info, p.c, f.validation ? ValidationFitOptions(p.o) : p.o, f.motions, p.Path(f.name), p.log, f.tag,
                p.limit, &recipe);
}

TrainOptions ValidationTrainOptions(const RunOptions& o) {
  TrainOptions t = o.train;
  t.epochs = o.validation_epochs > 0 ? o.validation_epochs : o.train.epochs;
  if (o.train.epochs > 0 && t.epochs < o.train.epochs) {
    t.min_epochs = static_cast<int>(std::lround(static_cast<double>(o.train.min_epochs) * t.epochs / o.train.epochs));
  }
  t.min_epochs = std::min(t.min_epochs, t.epochs);
  return t;
}

std::string CandidatesPlanLine(const RunOptions& o) {
  const bool lopo = o.protocol == Protocol::kLopo;
  const bool seen = ResolveRecipeFor(o.recipe_for, o.protocol) == RecipeFor::kSeenPeople;
  switch (o.model) {
    case ModelChoice::kNetwork: return "deploying the network (--model network): no candidates compared";
    case ModelChoice::kTrees: return "deploying the gradient-boosted trees (--model trees): no candidates compared";
    case ModelChoice::kBlend:
    case ModelChoice::kAuto: break;
  }
  std::string line = o.model == ModelChoice::kBlend
                         ? "comparing blends of the network and the gradient-boosted trees (--model blend)"
                         : "comparing the network, the gradient-boosted trees and their blend (--model auto)";
  line += ", each fitted and scored on validation folds ";
  const bool on_cv = !lopo && seen && o.folds >= 2 && o.only_fold == 0;  // ChoosesOnCrossValidation's case
  if (lopo) {
    line += "of whole participants, for each left-out person (the model is for new people)";
  } else if (on_cv) {
    line += "(the run's " + std::to_string(o.folds) +
            " cross-validation folds of the training split: the model is for the people it was trained on)";
  } else {
    line += seen ? "of the training split's motions" : "of whole participants of the training split (new people)";
  }
  const int validation_epochs = ValidationTrainOptions(o).epochs;
  if (!on_cv && validation_epochs != o.train.epochs) {
    line += ", the validation networks fitted for " + std::to_string(validation_epochs) + " epochs (the deployed one " +
            std::to_string(o.train.epochs) + ")";
  }
  return line + "; the trees are deployed unless another beats them by more than one standard error";
}

namespace {

// The run in this process (its fits made here, or found where fit jobs left them); `announce`:
// it says first what it compares (a run whose fits were made in jobs has said so already).
RunSummary RunInProcess(const RunOptions& o, const std::string& out, const LogFn& log, const ProgressFn& progress,
                        bool announce) {
  const auto t0 = std::chrono::steady_clock::now();
  // Epoch lines update the progress beside the log.
  std::shared_ptr<ProgressState> state = std::make_shared<ProgressState>();
  state->fn = progress;
  const LogFn logged = [&log, state](const std::string& line) {
    if (state->fn && line.find(" epoch ") != std::string::npos) state->Detail(line);
    if (log) log(line);
  };
  ProtocolRun p = PrepareProtocolRun(o, out, logged);
  p.progress = state;
  if (progress) state->now.fits = PlanFits(p).size();
  if (announce && o.only_fold == 0) logged(CandidatesPlanLine(o));
  // Each output is written atomically; checkpoints survive a failure for a later resume, and
  // a run folder this run created is removed again if the run fails before writing anything.
  OutputFolder folder(out);
  RunSummary s;
  s.protocol = o.protocol;
  if (o.protocol == Protocol::kLopo) {
    RunLeaveOneOut(p, &s);
  } else {
    const CrossValidation cv = RunCrossValidationFits(p);
    if (o.only_fold == 0) {
      RunFinalFit(p, &s, cv);
    } else {
      // One independent fold job stops here (the full run reuses its checkpoint): the fold's
      // candidates, the network's as the deployed one's stand-in.
      Choice network;
      network.kind = p.fits_network ? model::DeployKind::kNetwork : model::DeployKind::kTrees;
      CandidateTally tally;
      WriteCrossValidation(p, cv, network, &s, &tally);
    }
  }
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  folder.Keep();
  return s;
}

}  // namespace

RunSummary RunProtocol(const RunOptions& o, const std::string& out, const LogFn& log, const ProgressFn& progress) {
  if (!o.FitsInProcesses()) return RunInProcess(o, out, log, progress, /*announce=*/true);
  // Every fit made first, in processes side by side (jobs.h); then the run, which finds them.
  if (log && o.only_fold == 0) log(CandidatesPlanLine(o));
  std::vector<JobRun> runs = {{o, out}};
  const std::string job_dir = (fs::path(out) / ".fit_jobs").string();
  FitSideBySide(&runs, o.jobs, job_dir, o.job_executable, log);
  RunOptions single = runs.front().options;
  single.jobs = 1;
  const RunSummary s = RunInProcess(single, out, log, progress, /*announce=*/false);
  fs::remove_all(job_dir);
  return s;
}

}  // namespace reachcast::train
