#include "reachcast/train/run.h"
#include "reachcast/core/samples.h"
#include "reachcast/core/json_text.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "reachcast/analysis/analysis.h"
#include "reachcast/core/build_info.h"
#include "reachcast/core/error.h"
#include "reachcast/core/rng.h"
#include "reachcast/train/early.h"
#include "reachcast/io/files.h"
#include "reachcast/model/deploy.h"
#include "reachcast/model/export.h"
#include "protocol_util.h"
#include "reachcast/train/baseline.h"
#include "candidates.h"

namespace fs = std::filesystem;

namespace reachcast::train {

std::vector<int> Labels(const dataset::DatasetInfo& info, const std::vector<size_t>& idx) {
  std::vector<int> l;
  for (size_t i : idx) l.push_back(info.motions[i].label);
  return l;
}

void InnerSplit(const dataset::DatasetInfo& info, const std::vector<size_t>& fit, const TrainOptions& o,
                bool by_participant, std::vector<size_t>* tr, std::vector<size_t>* va) {
  std::vector<int> people;
  for (size_t i : fit) people.push_back(info.motions[i].participant);
  std::sort(people.begin(), people.end());
  people.erase(std::unique(people.begin(), people.end()), people.end());
  if (by_participant && people.size() >= 3) {
    Rng rng(StreamSeed(o.seed, Stream::kValidationPeople));
    for (size_t i = people.size(); i > 1; --i) std::swap(people[i - 1], people[rng.Below(i)]);
    const size_t n = std::max<size_t>(1, static_cast<size_t>(std::lround(o.val_fraction * people.size())));
    const std::vector<int> held(people.begin(), people.begin() + static_cast<long>(n));
    for (size_t i : fit) {
      const bool out = std::find(held.begin(), held.end(), info.motions[i].participant) != held.end();
      (out ? va : tr)->push_back(i);
    }
    return;
  }
  const int k = std::max(2, static_cast<int>(std::lround(1.0 / o.val_fraction)));
  const std::vector<int> inner = StratifiedFolds(Labels(info, fit), k, o.seed + 7);
  for (size_t i = 0; i < fit.size(); ++i) (inner[i] == 0 ? va : tr)->push_back(fit[i]);
}

InnerFolds ParticipantFolds(const dataset::DatasetInfo& info, const std::vector<size_t>& fit, int k, uint64_t seed) {
  std::vector<int> people;
  for (size_t i : fit) people.push_back(info.motions[i].participant);
  std::sort(people.begin(), people.end());
  people.erase(std::unique(people.begin(), people.end()), people.end());
  InnerFolds folds;
  if (people.size() < 3) return folds;
  Rng rng(StreamSeed(seed, Stream::kValidationPeople));
  for (size_t i = people.size(); i > 1; --i) std::swap(people[i - 1], people[rng.Below(i)]);
  const size_t groups = std::min(people.size(), static_cast<size_t>(std::max(2, k)));
  std::map<int, size_t> group_of;
  for (size_t i = 0; i < people.size(); ++i) group_of[people[i]] = i % groups;
  folds.resize(groups);
  for (size_t i : fit) {
    const size_t g = group_of[info.motions[i].participant];
    for (size_t f = 0; f < groups; ++f) (f == g ? folds[f].second : folds[f].first).push_back(i);
  }
  return folds;
}

namespace {

// Where the fit checkpointed at RUN/NAME (RUN/NAME.ckpt) records its epochs: RUN/history/NAME.csv.
std::string HistoryPath(const std::string& checkpoint) {
  const fs::path c(checkpoint);
  return (c.parent_path() / "history" / (c.filename().string() + ".csv")).string();
}

// Fits on tr, stopping early on va's validation macro-F1.
TrainResult FitOnSplit(const dataset::DatasetInfo& info, const model::ModelConfig& c, TrainOptions o,
                       const std::vector<size_t>& tr, const std::vector<size_t>& va, const std::string& checkpoint,
                       const LogFn& log, const std::string& tag, Observation limit) {
  o.camera_hz = info.camera_hz;
  o.imu_hz = info.imu_hz;
  // An anytime model learns from every prefix of the stored window; a fixed-window model
  // sees the evaluation window only.
  if (o.anytime) limit = Observation{};
  const TensorSet train = LoadTensors(info, tr, c, limit), val = LoadTensors(info, va, c, limit);
  TrainResult r = Train(c, o, train, val, info.normalization, checkpoint, [&](const EpochLog& e) {
    if (!log) return;
    char b[200];
    std::snprintf(b, sizeof(b), "%s epoch %d: loss %.4f, validation loss %.4f, macro-F1 %.3f, %.1f s", tag.c_str(),
                  e.epoch, e.loss, e.val_loss, e.val_macro_f1, e.seconds);
    log(b);
  });
  // Every fit's epochs beside the checkpoints: RUN/history/<fit>.csv (rank 0 writes).
  if (!checkpoint.empty() && o.distributed.rank == 0) WriteHistory(r.log, HistoryPath(checkpoint));
  return r;
}

// Fits on `fit` with an inner validation part (InnerSplit) for early stopping.
TrainResult FitOnce(const dataset::DatasetInfo& info, const model::ModelConfig& c, const TrainOptions& o,
                    const std::vector<size_t>& fit, bool by_participant, const std::string& checkpoint,
                    const LogFn& log, const std::string& tag, Observation limit) {
  std::vector<size_t> tr, va;
  InnerSplit(info, fit, o, by_participant, &tr, &va);
  return FitOnSplit(info, c, o, tr, va, checkpoint, log, tag, limit);
}

// Every option a run was started with (run.json's "hyperparameters"; the recipe a search
// chose is in "recipe"), the software that ran it and its command line.
nlohmann::ordered_json HyperparametersJson(const RunOptions& o) {
  const TrainOptions& t = o.train;
  const AugmentOptions& a = t.augmentation;
  return {{"preset", std::string(model::PresetName(o.preset))},
          {"modalities", o.modalities.Text()},
          {"protocol", std::string(ProtocolName(o.protocol))},
          {"folds", o.folds},
          {"validation", std::string(ValidationName(o.validation))},
          {"model_choice", std::string(ModelChoiceName(o.model))},
          {"observe_s", o.observe_s},
          {"recipe_search", o.recipe_search},
          {"face_relative", o.face_relative},
          {"face_per_frame", o.face_per_frame},
          {"depth_input_pool", o.depth_input_pool},
          {"with_baseline", o.with_baseline},
          {"epochs", t.epochs},
          {"batch_size", t.batch_size},
          {"learning_rate", t.learning_rate},
          {"cosine_schedule", t.cosine_schedule},
          {"weight_decay", t.weight_decay},
          {"modality_dropout", t.modality_dropout},
          {"augment", t.augment},
          {"augmentation", {{"stretch", a.stretch}, {"shift_s", a.shift_s}, {"scale", a.scale}, {"noise", a.noise}}},
          {"patience", t.patience},
          {"min_epochs", t.min_epochs},
          {"plateau_restarts", t.plateau_restarts},
          {"val_fraction", t.val_fraction},
          {"seed", t.seed},
          {"threads", t.threads},
          {"device", t.device},
          {"anytime", t.anytime},
          {"anytime_min_s", t.anytime_min_s},
          {"world_size", t.distributed.world_size}};
}

nlohmann::ordered_json SoftwareJson() {
  return {{"name", "reachcast"}, {"version", SoftwareVersion()}, {"git_revision", GitRevision()}};
}

// The run's provenance, into a run.json or metrics.json object.
void AddProvenance(const RunOptions& o, nlohmann::ordered_json* j) {
  (*j)["hyperparameters"] = HyperparametersJson(o);
  (*j)["software"] = SoftwareJson();
  (*j)["command_line"] = CommandLineText();
}

// What a fit was trained with, as run.json and metrics.json record it.
struct Recipe {
  bool face_relative = false, face_per_frame = false, augment = false, cosine = false;
  double modality_dropout = 0, learning_rate = 0;  // 0: the preset's
  nlohmann::ordered_json trials = nlohmann::json::array();  // the search's steps (empty without one)
  std::string chosen_by;  // what judged the trials
  nlohmann::ordered_json Json() const {
    nlohmann::ordered_json j = {{"face_relative", face_relative},
                                {"face_per_frame", face_per_frame},
                                {"augment", augment},
                                {"modality_dropout", modality_dropout},
                                {"learning_rate", learning_rate},
                                {"cosine_schedule", cosine}};
    if (!trials.empty()) j["chosen_by"] = chosen_by, j["trials"] = trials;
    return j;
  }
};

// One fit with the run's options, or (recipe_search) the staged search over the recipe's
// changes, each judged on the fit's own inner validation part (or, participant folds, on
// inner folds of whole people); the chosen recipe's fit on `fit` is returned.
TrainResult Fit(const dataset::DatasetInfo& info, const model::ModelConfig& base, const RunOptions& o,
                const std::vector<size_t>& fit, const std::string& checkpoint, const LogFn& log, const std::string& tag,
                Observation limit, Recipe* chosen) {
  Recipe cur;
  cur.face_relative = base.face && o.face_relative;
  cur.face_per_frame = base.face && o.face_per_frame;
  cur.augment = o.train.augment;
  cur.modality_dropout = o.train.modality_dropout;
  cur.learning_rate = o.train.learning_rate;
  cur.cosine = o.train.cosine_schedule;
  // A recipe as the network's configuration and the training options.
  auto with = [&](const Recipe& r, model::ModelConfig* c, TrainOptions* t) {
    *c = base;
    c->face_relative = r.face_relative;
    c->face_per_frame = r.face_per_frame;
    *t = o.train;
    t->augment = r.augment;
    t->modality_dropout = r.modality_dropout;
    t->learning_rate = r.learning_rate;
    t->cosine_schedule = r.cosine;
  };
  auto run = [&](const Recipe& r, const std::string& suffix) {
    model::ModelConfig c;
    TrainOptions t;
    with(r, &c, &t);
    return FitOnce(info, c, t, fit, o.ValidationByParticipant(), checkpoint.empty() ? checkpoint : checkpoint + suffix,
                   log, tag + suffix, limit);
  };
  if (!o.recipe_search) {
    *chosen = cur;
    return run(cur, "");
  }
  // A recipe's score: the validation macro-F1 of its fit on `fit` (which is kept), or
  // (participant folds) the mean over inner folds of whole people, each fitted without its
  // people and judged on them: what the recipe does for people it has not seen. Then only
  // the chosen recipe is fitted on the whole of `fit`, at the end.
  const InnerFolds people_folds = o.validation == Validation::kParticipantFolds
                                     ? ParticipantFolds(info, fit, kInnerParticipantFolds, o.train.seed)
                                     : InnerFolds{};
  auto score = [&](const Recipe& r, const std::string& suffix, std::optional<TrainResult>* whole) {
    if (people_folds.empty()) {
      *whole = run(r, suffix);
      return (*whole)->best_val_macro_f1;
    }
    model::ModelConfig c;
    TrainOptions t;
    with(r, &c, &t);
    double sum = 0;
    for (size_t g = 0; g < people_folds.size(); ++g) {
      const std::string gs = suffix + ".people" + std::to_string(g + 1);
      sum += FitOnSplit(info, c, t, people_folds[g].first, people_folds[g].second,
                        checkpoint.empty() ? checkpoint : checkpoint + gs, log, tag + gs, limit)
                 .best_val_macro_f1;
    }
    return sum / static_cast<double>(people_folds.size());
  };
  std::optional<TrainResult> best;
  double best_score = score(cur, "", &best);
  cur.trials.push_back({{"change", "none"}, {"val_macro_f1", best_score}, {"kept", true}});
  const int branches = int(base.face) + int(base.imu) + int(base.depth);
  // The slow schedule: a third of the preset's learning rate, annealed to 0 (positions
  // relative to the first row sit on the initial plateau at the compact preset's 3e-3).
  auto slow = [&](Recipe* r) {
    r->learning_rate = (r->learning_rate > 0 ? r->learning_rate : PresetLearningRate(base)) / 3;
    r->cosine = true;
  };
  struct Change {
    std::string name;
    std::function<void(Recipe*)> apply;
  };
  // Stages, each a set of alternatives to what is kept so far; the best of them (by the inner
  // validation macro-F1) is kept when it beats the current recipe. The schedule and the
  // representation are chosen together: each needs the other.
  std::vector<std::vector<Change>> stages;
  std::vector<Change> first;
  if (!cur.cosine) first.push_back({"slow_cosine_lr", slow});
  if (base.face && !cur.face_relative) {
    first.push_back({"face_relative", [](Recipe* r) { r->face_relative = true; }});
    if (!cur.cosine) first.push_back({"slow_cosine_lr+face_relative", [&](Recipe* r) { slow(r), r->face_relative = true; }});
  }
  // Each row's landmarks in their own reference: where a person sits and how large they
  // appear leave the input (docs/model.md).
  if (base.face && !cur.face_per_frame) first.push_back({"face_per_frame", [](Recipe* r) { r->face_per_frame = true; }});
  stages.push_back(first);
  if (!cur.augment) stages.push_back({{"augment", [](Recipe* r) { r->augment = true; }}});
  if (branches > 1 && cur.modality_dropout == 0) {
    stages.push_back({{"modality_dropout", [](Recipe* r) { r->modality_dropout = 0.3; }}});
  }
  nlohmann::ordered_json trials = cur.trials;
  for (const auto& stage : stages) {
    const Recipe from = cur;
    const double to_beat = best_score;
    size_t kept = 0;  // the trial kept in this stage, 0: none
    for (const Change& ch : stage) {
      Recipe next = from;
      ch.apply(&next);
      std::optional<TrainResult> r;
      const double sc = score(next, "+" + ch.name, &r);
      trials.push_back({{"change", ch.name}, {"val_macro_f1", sc}, {"kept", false}});
      if (log) {
        char b[200];
        std::snprintf(b, sizeof(b), "%s recipe: + %s: validation macro-F1 %.3f against %.3f", tag.c_str(),
                      ch.name.c_str(), sc, to_beat);
        log(b);
      }
      if (sc > best_score) {
        kept = trials.size() - 1;
        cur = next;
        best = std::move(r);
        best_score = sc;
      }
    }
    if (kept > 0) trials[kept]["kept"] = true;
  }
  cur.trials = trials;
  cur.chosen_by = people_folds.empty() ? "inner validation macro-F1"
                                       : "mean validation macro-F1 over " + std::to_string(people_folds.size()) +
                                             " inner folds of whole participants";
  *chosen = cur;
  if (!best) best = run(cur, ".chosen");
  return std::move(*best);
}

Metrics Test(const dataset::DatasetInfo& info, const model::ModelConfig& c, TrainResult& r,
             const std::vector<size_t>& idx, torch::Tensor* probs, Observation limit) {
  const TensorSet s = LoadTensors(info, idx, c, limit);
  *probs = PredictProbabilities(r.net, s);
  const auto pred = probs->argmax(1);
  std::vector<int> truth = Labels(info, idx), p;
  for (int64_t i = 0; i < s.size(); ++i) p.push_back(static_cast<int>(pred[i].item<int64_t>()));
  return Evaluate(truth, p, info.classes);
}

}  // namespace

void WritePredictions(const dataset::DatasetInfo& info, const std::vector<size_t>& idx, const torch::Tensor& probs,
                      const std::string& path) {
  std::ostringstream pcsv;
  pcsv << "motion_id,participant,true,predicted";
  for (const auto& n : info.classes) pcsv << ",p_" << n;
  pcsv << '\n';
  const auto pred = probs.argmax(1);
  for (size_t i = 0; i < idx.size(); ++i) {
    const auto& m = info.motions[idx[i]];
    pcsv << m.id << ',' << m.ParticipantName() << ',' << info.classes[m.label] << ','
         << info.classes[pred[static_cast<int64_t>(i)].item<int64_t>()];
    for (int64_t k = 0; k < probs.size(1); ++k) pcsv << ',' << probs[static_cast<int64_t>(i)][k].item<float>();
    pcsv << '\n';
  }
  WriteFileAtomic(path, pcsv.str());
}

void FitToDataset(model::ModelConfig* c, const dataset::DatasetInfo& info) {
  c->num_classes = static_cast<int>(info.classes.size());
  c->face_in = info.face_size;
  c->imu_in = info.imu_size;
  c->depth_width = info.depth_width;
  c->depth_height = info.depth_height;
  c->depth_crop = info.depth_crop;
  c->imu_groups = info.imu_groups == reachcast::ImuGroupsToString(reachcast::kImuAllGroups) ? "" : info.imu_groups;
}

nlohmann::ordered_json FoldMeansJson(const RunSummary& s) {
  return {{"top1", {s.cv_top1.mean, s.cv_top1.sd}},
          {"ovr_accuracy_paper", {s.cv_ovr.mean, s.cv_ovr.sd}},
          {"macro_f1", {s.cv_macro_f1.mean, s.cv_macro_f1.sd}},
          {"macro_precision", {s.cv_macro_precision.mean, s.cv_macro_precision.sd}},
          {"macro_recall", {s.cv_macro_recall.mean, s.cv_macro_recall.sd}}};
}

void FoldStats::Add(const Metrics& m) {
  top1.push_back(m.top1);
  ovr.push_back(m.ovr_accuracy);
  f1.push_back(m.macro_f1);
  precision.push_back(m.macro_precision);
  recall.push_back(m.macro_recall);
}

void FoldStats::Into(RunSummary* s) const {
  s->cv_top1 = Summarize(top1);
  s->cv_ovr = Summarize(ovr);
  s->cv_macro_f1 = Summarize(f1);
  s->cv_macro_precision = Summarize(precision);
  s->cv_macro_recall = Summarize(recall);
}

std::string MetricsCsvRow(const std::string& key, const Metrics& m) {
  std::ostringstream r;
  r << key << ',' << m.n << ',' << m.top1 << ',' << m.ovr_accuracy << ',' << m.macro_precision << ',' << m.macro_recall
    << ',' << m.macro_f1 << '\n';
  return r.str();
}

Metrics EvaluateProbabilities(const dataset::DatasetInfo& info, const std::vector<size_t>& idx, const torch::Tensor& probs) {
  const auto pred = probs.argmax(1);
  std::vector<int> p;
  for (int64_t i = 0; i < probs.size(0); ++i) p.push_back(static_cast<int>(pred[i].item<int64_t>()));
  return Evaluate(Labels(info, idx), p, info.classes);
}

void CheckDepthCrop(const model::ModelConfig& c, const dataset::DatasetInfo& info, const std::string& dataset_dir) {
  if (c.DepthCropMatches(info.depth_crop)) return;
  throw InputError((fs::path(dataset_dir) / "dataset.json").string(), "depth_image.crop",
                   model::ModelConfig::DepthCropText(info.depth_crop),
                   "the model learnt from depth frames cropped by another rule (" +
                       model::ModelConfig::DepthCropText(c.depth_crop) +
                       "): evaluate it on a dataset extracted with its rule, or train again on this one");
}

LoadedRun LoadRun(const std::string& run, const std::string& dataset_dir) {
  const std::string rj = (fs::path(run) / "run.json").string();
  const nlohmann::json j = ReadJsonFile(rj, "not a run folder (no run.json; `reachcast train` writes one)");
  LoadedRun r;
  r.dir = run;
  try {
    try {
      r.config = model::ModelConfig::FromJson(j.at("model"));
    } catch (const InputError& e) {
      if (e.file() != "model config") throw;
      throw InputError(rj, "model." + e.field(), e.value(), e.problem());  // the file it is in
    }
    r.dataset_dir = dataset_dir.empty() ? j.value("dataset", "") : dataset_dir;
    r.observe_s = j.value("observe_s", 0.0);
    r.anytime = j.value("anytime", false);
    r.info = dataset::LoadDatasetInfo(r.dataset_dir);
    if (r.info.classes != j.at("classes").get<std::vector<std::string>>()) {
      throw InputError(r.dataset_dir + "/dataset.json", "classes", "", "differ from the classes the model was trained on");
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(rj, "json", e.what(), "malformed run manifest");
  }
  const model::ModelConfig& c = r.config;
  std::string err;
  if (!c.IsValid(&err)) throw InvalidSetting(rj, err, "model");
  if (r.info.face_size != c.face_in || r.info.imu_size != c.imu_in || r.info.depth_width != c.depth_width ||
      r.info.depth_height != c.depth_height) {
    throw InputError(r.dataset_dir + "/dataset.json", "feature_sizes", "", "differ from the model's inputs");
  }
  CheckDepthCrop(c, r.info, r.dataset_dir);
  const std::string weights = (fs::path(run) / "model.pt").string();
  // A run that deployed the trees alone has no network weights.
  if (j.value("deployed", "network") == "trees" && !fs::exists(weights)) return r;
  r.net = model::ReachNet(model::ReachNetImpl::Load(weights));
  if (r.net->config.ToJson() != c.ToJson()) {
    throw InputError(weights, "reachcast_config", "", "differs from the model in " + rj);
  }
  r.net->eval();
  return r;
}

Metrics EvaluateRun(const std::string& run, const std::string& dataset_dir, const std::string& split,
                    const std::string& out) {
  // The deployed model as the artefact holds it (network, trees or blend), on the run's window.
  const std::string rj = (fs::path(run) / "run.json").string();
  const nlohmann::json j = ReadJsonFile(rj, "not a run folder (no run.json; `reachcast train` writes one)");
  const std::string ds = dataset_dir.empty() ? j.value("dataset", "") : dataset_dir;
  const dataset::DatasetInfo info = dataset::LoadDatasetInfo(ds);
  const model::DeployedModel deployed((fs::path(run) / "reachnet.ts.pt").string());
  const model::ModelConfig& c = deployed.config();
  if (info.classes != deployed.classes()) {
    throw InputError(ds + "/dataset.json", "classes", "", "differ from the classes the model was trained on");
  }
  if ((c.face && info.face_size != c.face_in) || (c.imu && info.imu_size != c.imu_in) ||
      (c.depth && (info.depth_width != c.depth_width || info.depth_height != c.depth_height))) {
    throw InputError(ds + "/dataset.json", "feature_sizes", "", "differ from the model's inputs");
  }
  CheckDepthCrop(c, info, ds);
  if (split != "test" && split != "train" && split != "all") {
    throw InputError("evaluate", "--split", split, "expected test, train or all");
  }
  std::vector<size_t> idx;
  for (size_t i = 0; i < info.motions.size(); ++i) {
    if (split == "all" || info.motions[i].split == split) idx.push_back(i);
  }
  if (idx.empty()) throw InputError(ds, "split", split, "no motions in this split");
  const double observe = j.value("observe_s", 0.0);
  const TensorSet s = LoadTensors(info, idx, c, observe > 0 ? ObserveSeconds(info, observe) : Observation{});
  torch::NoGradGuard guard;
  const torch::Tensor probs = deployed.Probabilities(s.data);
  const Metrics m = EvaluateProbabilities(info, idx, probs);
  // One output: the folder appears whole (an earlier evaluation there is replaced then).
  AtomicDirectory dir(out, [](const std::string& p) { return fs::exists(fs::path(p) / "metrics.json"); });
  WritePredictions(info, idx, probs, dir / "predictions.csv");
  analysis::WriteConfusionFigure(info.classes, m.confusion, m.precision_pct, dir / "confusion.png");
  nlohmann::ordered_json mj;
  mj["run"] = run;
  mj["dataset"] = ds;
  mj["split"] = split;
  mj["deployed"] = std::string(model::DeployKindName(deployed.info().kind));
  mj["metrics"] = m.ToJson();
  WriteFileAtomic(dir / "metrics.json", JsonText(mj, dir / "metrics.json", 2) + "\n");
  dir.Commit();
  return m;
}

std::vector<ComparisonRow> RunComparison(const RunOptions& base, const std::vector<model::ModalitySet>& sets,
                                         const std::string& out, const LogFn& log, const EarlyOptions* early) {
  std::ostringstream csv;
  csv << "model,cv_top1,cv_top1_sd,cv_ovr_accuracy,cv_macro_f1,cv_macro_f1_sd,cv_macro_precision,cv_macro_recall,"
         "test_top1,test_ovr_accuracy,test_macro_f1,test_macro_precision,test_macro_recall,test_column_accuracy\n";
  std::vector<ComparisonRow> rows;
  for (const model::ModalitySet& m : sets) {
    RunOptions r = base;
    r.modalities = m;
    const std::string name = m.Text('+');
    if (log) log("model " + name);
    const RunSummary s = RunProtocol(r, (fs::path(out) / name).string(), log);
    rows.push_back({name, false, s, {}});
    if (early) {
      rows.back().early = EarlyRun((fs::path(out) / name).string(), "", (fs::path(out) / name / "early").string(), *early);
    }
    auto row = [&](const std::string& label, const RunSummary& x) {
      csv << label << ',' << x.cv_top1.mean << ',' << x.cv_top1.sd << ',' << x.cv_ovr.mean << ',' << x.cv_macro_f1.mean
          << ',' << x.cv_macro_f1.sd << ',' << x.cv_macro_precision.mean << ',' << x.cv_macro_recall.mean << ','
          << x.test.top1 << ',' << x.test.ovr_accuracy << ',' << x.test.macro_f1 << ',' << x.test.macro_precision << ','
          << x.test.macro_recall << ',' << x.test.column_accuracy << '\n';
    };
    row(name, s);
    if (base.with_baseline) {
      BaselineOptions b;
      b.dataset = base.dataset;
      b.protocol = base.protocol;
      b.modalities = m;
      b.folds = base.folds;
      b.observe_s = base.observe_s;
      b.face_per_frame = base.face_per_frame;  // the trees see the landmarks as the networks do
      b.seed = base.train.seed;
      b.threads = base.train.threads;
      if (log) log("model " + BaselineRowName(name));
      const RunSummary t = RunBaseline(b, (fs::path(out) / ("xgboost_" + name)).string(), log);
      ComparisonRow br;
      br.name = BaselineRowName(name);
      br.baseline = true;
      br.summary = t;
      rows.push_back(br);
      row(br.name, t);
    }
  }
  WriteFileAtomic((fs::path(out) / "comparison.csv").string(), csv.str());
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
          << p.mean_observed_s << ',' << p.top1 << ',' << p.macro_f1 << ',' << p.column_accuracy << ',' << p.row_accuracy
          << '\n';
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

std::string ComparisonTable(const std::vector<ComparisonRow>& rows) {
  std::ostringstream s;
  char b[256];
  // Leave one participant out has folds of people and no test split.
  const bool lopo = !rows.empty() && rows.front().summary.protocol == Protocol::kLopo;
  std::snprintf(b, sizeof(b), "%-26s | %-15s %-7s %-7s | %-6s %-7s %-6s %-6s\n", "model", lopo ? "LOPO top-1" : "CV top-1",
                lopo ? "OvR" : "CV OvR", lopo ? "F1" : "CV F1", "test", "OvR", "F1", "column");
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
    if (!x.candidates.empty() && x.protocol == Protocol::kLopo) s << "    deployed per participant: " << x.deployed << '\n';
  }
  s << "(top-1: ordinary accuracy; OvR: the paper's one-vs-rest average = 1 - 2 (1 - top-1) / K; xgboost: gradient-"
       "boosted trees on the same windows and folds)\n";
  if (chose) {
    s << "(under each model its candidates: the network, the gradient-boosted trees and their blend; * the one "
         "deployed, chosen by validation on folds of whole participants of the training split, not by the test split)\n";
  }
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
    std::snprintf(b, sizeof(b),
                  "leave-one-participant-out (%zu participants): top-1 %.3f +- %.3f, one-vs-rest (paper's) %.3f +- %.3f, "
                  "macro-F1 %.3f +- %.3f",
                  folds.size(), cv_top1.mean, cv_top1.sd, cv_ovr.mean, cv_ovr.sd, cv_macro_f1.mean, cv_macro_f1.sd);
    s << b;
    if (!candidates.empty()) s << '\n' << CandidatesReport();
    return s.str();
  }
  if (!folds.empty()) {
    std::snprintf(b, sizeof(b),
                  "cross-validation (%zu folds): top-1 %.3f +- %.3f, one-vs-rest (paper's) %.3f +- %.3f, macro-F1 %.3f +- "
                  "%.3f, precision %.3f, recall %.3f\n",
                  folds.size(), cv_top1.mean, cv_top1.sd, cv_ovr.mean, cv_ovr.sd, cv_macro_f1.mean, cv_macro_f1.sd,
                  cv_macro_precision.mean, cv_macro_recall.mean);
    s << b;
  }
  std::snprintf(b, sizeof(b),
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

std::vector<model::ModalitySet> PaperModels() {
  return {{true, false, false}, {false, true, false}, {false, false, true}, {true, true, true}};
}

std::string_view ProtocolName(Protocol p) { return p == Protocol::kLopo ? "lopo" : "paper"; }

Protocol ParseProtocol(const std::string& name, const std::string& source, const std::string& field) {
  if (name == "paper") return Protocol::kPaper;
  if (name == "lopo") return Protocol::kLopo;
  throw InputError(source, field, name, "expected paper or lopo");
}

std::string ProtocolDescription(Protocol p, int folds) {
  if (p == Protocol::kLopo) return "leave one participant out";
  return "paper: stratified random test split of the dataset; " + std::to_string(folds) +
         "-fold cross-validation on the training split";
}

std::string_view ValidationName(Validation v) {
  switch (v) {
    case Validation::kParticipants:
      return "participants";
    case Validation::kParticipantFolds:
      return "participant-folds";
    case Validation::kMotions:
      break;
  }
  return "motions";
}

Validation ParseValidation(const std::string& name, const std::string& source, const std::string& field) {
  if (name.empty() || name == "motions") return Validation::kMotions;
  if (name == "participants") return Validation::kParticipants;
  if (name == "participant-folds") return Validation::kParticipantFolds;
  throw InputError(source, field, name, "expected motions, participants or participant-folds");
}

ProtocolPlan PlanProtocol(const dataset::DatasetInfo& info, Protocol protocol, int folds, uint64_t seed) {
  ProtocolPlan plan;
  if (protocol == Protocol::kLopo) {
    std::map<int, std::vector<size_t>> by_participant;
    for (size_t i = 0; i < info.motions.size(); ++i) by_participant[info.motions[i].participant].push_back(i);
    if (by_participant.size() < 2) {
      throw InputError(info.dir, "participants", std::to_string(by_participant.size()), "leave-one-out needs two or more");
    }
    for (const auto& [pid, held] : by_participant) {
      EvalFold f;
      f.participant = pid;
      f.name = info.motions[held.front()].ParticipantName();
      f.held = held;
      for (size_t i = 0; i < info.motions.size(); ++i) {
        if (info.motions[i].participant != pid) f.fit.push_back(i);
      }
      plan.folds.push_back(std::move(f));
    }
    return plan;
  }
  for (size_t i = 0; i < info.motions.size(); ++i) (info.motions[i].split == "test" ? plan.test : plan.train).push_back(i);
  if (plan.test.empty()) throw InputError(info.dir, "split", "", "the dataset has no test motions");
  if (folds >= 2) {
    const std::vector<int> fold = StratifiedFolds(Labels(info, plan.train), folds, seed);
    for (int f = 0; f < folds; ++f) {
      EvalFold e;
      e.name = std::to_string(f + 1);
      for (size_t i = 0; i < plan.train.size(); ++i) (fold[i] == f ? e.held : e.fit).push_back(plan.train[i]);
      plan.folds.push_back(std::move(e));
    }
  }
  return plan;
}

namespace {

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
  bool fits_network = true, fits_trees = true;
  std::string Path(const std::string& name) const { return (fs::path(out) / name).string(); }
};

// Step 1: the options checked against each other and the dataset, the model fitted to it.
ProtocolRun PrepareProtocolRun(const RunOptions& o, const std::string& out, const LogFn& log) {
  if (o.folds < 0 || o.folds == 1 || o.folds > 50) throw InputError("train", "--folds", std::to_string(o.folds), "0 or 2..50");
  if (!(o.observe_s >= 0)) throw InputError("train", "--observe", std::to_string(o.observe_s), "must be >= 0 seconds");
  if (o.protocol == Protocol::kPaper && o.only_fold > 0 && o.folds < 2) {
    throw InputError("train", "--only-fold", std::to_string(o.only_fold), "needs --folds 2 or more");
  }
  if (o.only_fold < 0 || (o.folds >= 2 && o.only_fold > o.folds)) {
    throw InputError("train", "--only-fold", std::to_string(o.only_fold), "must be 1.." + std::to_string(o.folds));
  }
  ProtocolRun r{o, out, log, dataset::LoadDatasetInfo(o.dataset), model::ModelConfig::For(o.preset), {}, {}, {}};
  r.c.SetModalities(o.modalities);
  if (o.depth_input_pool < 0 || o.depth_input_pool > 16) {
    throw InputError("train", "--depth-pool", std::to_string(o.depth_input_pool), "must be 1..16 (0: the preset's)");
  }
  if (o.depth_input_pool > 0) r.c.depth_input_pool = o.depth_input_pool;
  FitToDataset(&r.c, r.info);
  std::string err;
  if (!r.c.IsValid(&err)) throw InvalidSetting("train", err, "model");
  r.limit = o.observe_s > 0 ? ObserveSeconds(r.info, o.observe_s) : Observation{};
  r.plan = PlanProtocol(r.info, o.protocol, o.folds, o.train.seed);
  r.fits_network = o.model != ModelChoice::kTrees;
  r.fits_trees = o.model != ModelChoice::kNetwork;
  if (r.fits_trees) {
    // The trees see the landmarks as the network's recipe starts (per frame or not).
    model::ModelConfig tc = r.c;
    tc.face_per_frame = r.c.face && o.face_per_frame;
    r.trees = PrepareTrees(r.info, tc, r.limit, o.train.seed, o.train.threads);
  }
  return r;
}

// One fold's candidates on its held motions, and what it deployed.
struct FoldResult {
  Choice choice;
  CandidateProbs held;       // each candidate's probabilities of the held motions
  torch::Tensor deployed;    // the chosen candidate's
  Metrics metrics;           // the deployed model's on the held motions
  nlohmann::ordered_json recipe;  // the network's
  TrainResult net;           // the fits, for the final export
  model::TreeModel trees;
};

// The candidates' probabilities of the motions each validation fold of `fit` holds out, each
// fitted on the rest (the network with the run's recipe: a recipe search is not repeated in
// every validation fold), in the order of the folds' motions (*motions; *fold_sizes: each
// fold's count).
CandidateProbs ValidationProbs(const ProtocolRun& p, const std::vector<size_t>& fit, const std::string& checkpoint,
                               const std::string& tag, std::vector<size_t>* motions, std::string* by,
                               std::vector<size_t>* fold_sizes) {
  const ValidationFolds vf = CandidateFolds(p.info, fit, p.o.train.seed);
  *by = vf.by;
  RunOptions inner = p.o;
  inner.recipe_search = false;
  std::vector<torch::Tensor> net, trees;
  for (size_t g = 0; g < vf.folds.size(); ++g) {
    const auto& [tr, va] = vf.folds[g];
    const std::string gs = ".val" + std::to_string(g + 1);
    if (p.fits_network) {
      Recipe recipe;
      TrainResult r = Fit(p.info, p.c, inner, tr, checkpoint.empty() ? checkpoint : checkpoint + gs, p.log, tag + gs,
                          p.limit, &recipe);
      net.push_back(PredictProbabilities(r.net, LoadTensors(p.info, va, p.c, p.limit)));
    }
    if (p.fits_trees) trees.push_back(FitTrees(p.trees, p.info, tr).Predict(p.trees.features.Rows(va)));
    motions->insert(motions->end(), va.begin(), va.end());
    fold_sizes->push_back(va.size());
  }
  CandidateProbs v;
  if (!net.empty()) v.network = torch::cat(net, 0);
  if (!trees.empty()) v.trees = torch::cat(trees, 0);
  return v;
}

// The deployed probabilities of a choice.
torch::Tensor Deployed(const CandidateProbs& c, const Choice& choice) {
  switch (choice.kind) {
    case model::DeployKind::kNetwork: return c.network;
    case model::DeployKind::kTrees: return c.trees;
    case model::DeployKind::kBlend: return Blend(c, choice.network_weight);
  }
  return c.network;
}

// The choice without validation folds: a forced network or trees (nothing to weigh).
bool NeedsValidation(ModelChoice m) { return m == ModelChoice::kAuto || m == ModelChoice::kBlend; }

// One fold: the candidates fitted on its motions and tested on the held ones; with `choose`,
// the deployed one chosen on validation folds of its own motions (else the caller chooses).
FoldResult FitAndTestFold(const ProtocolRun& p, const EvalFold& f, const std::string& checkpoint, const std::string& tag,
                          bool choose) {
  FoldResult r;
  if (choose && NeedsValidation(p.o.model)) {
    std::vector<size_t> motions;
    std::string by;
    std::vector<size_t> sizes;
    const CandidateProbs v = ValidationProbs(p, f.fit, p.Path(checkpoint), tag, &motions, &by, &sizes);
    r.choice = ChooseCandidate(p.info, motions, v, p.o.model, by, sizes);
  } else {
    r.choice.kind = p.o.model == ModelChoice::kTrees ? model::DeployKind::kTrees : model::DeployKind::kNetwork;
    r.choice.forced = p.o.model != ModelChoice::kAuto;
    r.choice.reason = r.choice.forced ? "--model " + std::string(ModelChoiceName(p.o.model)) : "";
  }
  if (p.fits_network) {
    Recipe recipe;
    r.net = Fit(p.info, p.c, p.o, f.fit, p.Path(checkpoint), p.log, tag, p.limit, &recipe);
    r.recipe = recipe.Json();
    r.held.network = PredictProbabilities(r.net.net, LoadTensors(p.info, f.held, p.c, p.limit));
  }
  if (p.fits_trees) {
    r.trees = FitTrees(p.trees, p.info, f.fit);
    r.held.trees = r.trees.Predict(p.trees.features.Rows(f.held));
  }
  if (choose) {
    r.deployed = Deployed(r.held, r.choice);
    r.metrics = EvaluateProbabilities(p.info, f.held, r.deployed);
  }
  return r;
}

// Each candidate's metrics over the folds (the blend's at each fold's own weight, or at
// `weight` when the folds do not choose), and on the test split.
// Each fitted candidate's metrics on the held motions (the blend's at `weight`), by name.
std::map<std::string, Metrics> CandidateMetrics(const dataset::DatasetInfo& info, const std::vector<size_t>& held,
                                                const CandidateProbs& c, double weight) {
  std::map<std::string, Metrics> m;
  if (c.network.defined()) m["network"] = EvaluateProbabilities(info, held, c.network);
  if (c.trees.defined()) m["trees"] = EvaluateProbabilities(info, held, c.trees);
  if (c.network.defined() && c.trees.defined()) m["blend"] = EvaluateProbabilities(info, held, Blend(c, weight));
  return m;
}

struct CandidateTally {
  std::map<std::string, FoldStats> stats;
  std::map<std::string, std::vector<Metrics>> folds;
  void Add(const dataset::DatasetInfo& info, const std::vector<size_t>& held, const CandidateProbs& c, double weight) {
    for (const auto& [name, m] : CandidateMetrics(info, held, c, weight)) {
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

nlohmann::ordered_json CandidatesJson(const RunSummary& s) {
  nlohmann::ordered_json j = nlohmann::json::object();
  for (const CandidateSummary& c : s.candidates) {
    nlohmann::ordered_json x;
    if (!c.folds.empty()) {
      x["folds"] = {{"top1", {c.cv_top1.mean, c.cv_top1.sd}}, {"macro_f1", {c.cv_macro_f1.mean, c.cv_macro_f1.sd}}};
    }
    if (c.test.n > 0) x["test"] = {{"top1", c.test.top1}, {"macro_f1", c.test.macro_f1}};
    j[c.name] = x;
  }
  return j;
}

// Leave one participant out: a fold per participant, each choosing its deployed model on
// validation folds of the other participants; OUT/lopo.csv and OUT/metrics.json.
void RunLeaveOneOut(const ProtocolRun& p, RunSummary* s) {
  FoldStats stats;
  CandidateTally tally;
  std::vector<nlohmann::ordered_json> recipes(p.plan.folds.size()), choices(p.plan.folds.size());
  std::map<std::string, int> chosen;
  std::ostringstream lp;
  lp << "participant,n,top1,ovr_accuracy,macro_precision,macro_recall,macro_f1,deployed\n";
  for (size_t i = 0; i < p.plan.folds.size(); ++i) {
    const EvalFold& f = p.plan.folds[i];
    const FoldResult r = FitAndTestFold(p, f, "lopo_p" + std::to_string(f.participant), "participant " + f.name + " out",
                                        /*choose=*/true);
    recipes[i] = r.recipe;
    choices[i] = r.choice.ToJson();
    ++chosen[std::string(model::DeployKindName(r.choice.kind))];
    tally.Add(p.info, f.held, r.held, r.choice.network_weight);
    s->folds.push_back(r.metrics);
    s->fold_participants.push_back(f.participant);
    stats.Add(r.metrics);
    std::string row = MetricsCsvRow(f.name, r.metrics);
    row.pop_back();
    lp << row << ',' << model::DeployKindName(r.choice.kind) << '\n';
    if (p.log) {
      p.log("participant " + f.name + " out: deployed " + std::string(model::DeployKindName(r.choice.kind)) +
            ", top-1 " + std::to_string(r.metrics.top1) + ", macro-F1 " + std::to_string(r.metrics.macro_f1));
    }
  }
  stats.Into(s);
  tally.Into(s, {});
  for (const auto& [kind, n] : chosen) s->deployed += (s->deployed.empty() ? "" : ", ") + kind + " " + std::to_string(n);
  s->deployed_reason = "chosen per left-out participant on validation folds of the others";
  WriteFileAtomic(p.Path("lopo.csv"), lp.str());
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
    const EvalFold& fold = p.plan.folds[f];
    if (p.o.only_fold > 0 && static_cast<int>(f) + 1 != p.o.only_fold) continue;
    if (fold.held.empty()) continue;
    FoldResult r = FitAndTestFold(p, fold, "fold" + fold.name, "fold " + fold.name + "/" + std::to_string(p.o.folds),
                                  /*choose=*/false);
    cv.folds.push_back(&fold);
    cv.held.push_back(r.held);
    cv.recipes.push_back(r.recipe);
  }
  return cv;
}

// The deployed model's folds (OUT/cv_folds.csv, or OUT/fold<k>_metrics.csv for an
// independent fold job) and every candidate's.
void WriteCrossValidation(const ProtocolRun& p, const CrossValidation& cv, const Choice& choice, RunSummary* s,
                          CandidateTally* tally) {
  std::ostringstream csv;
  csv << "fold,n,top1,ovr_accuracy,macro_precision,macro_recall,macro_f1\n";
  FoldStats stats;
  for (size_t i = 0; i < cv.folds.size(); ++i) {
    const Metrics m = EvaluateProbabilities(p.info, cv.folds[i]->held, Deployed(cv.held[i], choice));
    s->folds.push_back(m);
    stats.Add(m);
    tally->Add(p.info, cv.folds[i]->held, cv.held[i], choice.network_weight);
    csv << MetricsCsvRow(cv.folds[i]->name, m);
    if (p.log) {
      p.log("fold " + cv.folds[i]->name + ": top-1 " + std::to_string(m.top1) + ", macro-F1 " + std::to_string(m.macro_f1));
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

// A fit's learning curves (analysis::WriteLearningCurveFigure).
void WriteLearningCurves(const std::vector<EpochLog>& log, const std::string& path) {
  analysis::Curve train{"training", {}, {}}, val{"validation", {}, {}}, f1{"validation", {}, {}};
  for (const EpochLog& e : log) {
    train.x.push_back(e.epoch), train.y.push_back(e.loss);
    val.x.push_back(e.epoch), val.y.push_back(e.val_loss);
    f1.x.push_back(e.epoch), f1.y.push_back(e.val_macro_f1);
  }
  analysis::WriteLearningCurveFigure({train, val}, {f1}, path);
}

// The final fit on the whole training split, its deployed model chosen on validation folds of
// whole participants of the training split, tested on the test split: the weights, the
// deployed artefact, predictions, the confusion figure, metrics.json and run.json.
void RunFinalFit(const ProtocolRun& p, RunSummary* s, const CrossValidation& cv) {
  const RunOptions& o = p.o;
  EvalFold final_fold;
  final_fold.name = "final";
  final_fold.fit = p.plan.train;
  final_fold.held = p.plan.test;
  FoldResult r = FitAndTestFold(p, final_fold, "final", "final", /*choose=*/true);
  s->test = r.metrics;
  s->deployed = std::string(model::DeployKindName(r.choice.kind));
  s->deployed_reason = r.choice.reason;
  CandidateTally tally;
  WriteCrossValidation(p, cv, r.choice, s, &tally);
  tally.Into(s, CandidateMetrics(p.info, p.plan.test, r.held, r.choice.network_weight));

  model::DeployInfo deploy;
  deploy.kind = r.choice.kind;
  deploy.network_weight = r.choice.kind == model::DeployKind::kBlend ? r.choice.network_weight : 1.0;
  deploy.window_s = TrainedWindow(p);
  if (o.train.anytime) {
    deploy.anytime_min_s = o.train.anytime_min_s;
    for (const dataset::MotionEntry& m : p.info.motions) deploy.anytime_max_s = std::max(deploy.anytime_max_s, m.window_s);
  }
  deploy.trees_features = p.trees.spec;
  deploy.chosen = r.choice.ToJson();
  deploy.chosen["candidates"] = CandidatesJson(*s);
  model::ModelConfig fc = r.net.net ? r.net.net->config : p.c;  // the chosen recipe's
  if (r.net.net) WriteFileAtomic(p.Path("model.pt"), r.net.net->Serialized());
  model::ExportDeployed(r.net.net ? &r.net.net : nullptr, r.trees.defined() ? &r.trees : nullptr, fc, p.info.classes,
                        deploy, p.Path("reachnet.ts.pt"));
  WritePredictions(p.info, p.plan.test, r.deployed, p.Path("predictions.csv"));
  analysis::WriteConfusionFigure(p.info.classes, s->test.confusion, s->test.precision_pct, p.Path("confusion.png"));
  nlohmann::ordered_json j;
  j["protocol"] = ProtocolDescription(Protocol::kPaper, o.folds);
  j["dataset"] = o.dataset;
  j["model"] = fc.ToJson();
  j["seed"] = o.train.seed;
  j["model_choice"] = std::string(ModelChoiceName(o.model));
  j["deployed"] = r.choice.ToJson();
  j["candidates"] = CandidatesJson(*s);
  j["recipe"] = r.recipe;
  j["validation"] = std::string(ValidationName(o.validation));
  j["test"] = s->test.ToJson();
  j["cv"] = {{"folds", s->folds.size()}};
  j["cv"].update(FoldMeansJson(*s));
  if (!cv.recipes.empty()) j["cv"]["recipes"] = cv.recipes;
  WriteFileAtomic(p.Path("metrics.json"), JsonText(j, p.Path("metrics.json"), 2) + "\n");
  nlohmann::ordered_json run = {{"model", fc.ToJson()},
                                {"classes", p.info.classes},
                                {"dataset", o.dataset},
                                {"observe_s", o.observe_s},
                                {"window_s", deploy.window_s},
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

}  // namespace

std::string_view ModelChoiceName(ModelChoice m) {
  switch (m) {
    case ModelChoice::kNetwork: return "network";
    case ModelChoice::kTrees: return "trees";
    case ModelChoice::kBlend: return "blend";
    case ModelChoice::kAuto: break;
  }
  return "auto";
}

ModelChoice ParseModelChoice(const std::string& name, const std::string& source, const std::string& field) {
  for (ModelChoice m : {ModelChoice::kAuto, ModelChoice::kNetwork, ModelChoice::kTrees, ModelChoice::kBlend}) {
    if (ModelChoiceName(m) == name) return m;
  }
  throw InputError(source, field, name, "expected auto, network, trees or blend");
}

const CandidateSummary* RunSummary::Candidate(const std::string& name) const {
  for (const CandidateSummary& c : candidates) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

RunSummary RunProtocol(const RunOptions& o, const std::string& out, const LogFn& log) {
  const auto t0 = std::chrono::steady_clock::now();
  const ProtocolRun p = PrepareProtocolRun(o, out, log);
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

}  // namespace reachcast::train
