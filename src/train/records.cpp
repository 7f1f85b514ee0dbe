// What a run writes (records.h): per-fold metrics, predictions, provenance and learning
// curves, in one place for the networks' runs and the classical baseline.
#include "records.h"

#include <cstdio>
#include <filesystem>
#include <sstream>
#include <type_traits>

#include "folds.h"
#include "options_json.h"
#include "reachcast/analysis/analysis.h"
#include "reachcast/core/build_info.h"
#include "reachcast/core/error.h"
#include "reachcast/core/samples.h"
#include "reachcast/io/files.h"

namespace fs = std::filesystem;

namespace reachcast::train {

namespace {

// The hyperparameters held as plain values (numbers, flags, text), as (key, member) pairs in
// run.json's order: the one list that both writing and reading walk. `O` is RunOptions or
// const RunOptions; `f(key, member)`.
template <typename O, typename F>
void ForEachPlainHyperparameter(O& o, F&& f) {
  auto& t = o.train;
  f("folds", o.folds);
  f("observe_s", o.observe_s);
  f("recipe_search", o.recipe_search);
  f("face_relative", o.face_relative);
  f("face_per_frame", o.face_per_frame);
  f("depth_input_pool", o.depth_input_pool);
  f("with_baseline", o.with_baseline);
  f("epochs", t.epochs);
  f("batch_size", t.batch_size);
  f("learning_rate", t.learning_rate);
  f("cosine_schedule", t.cosine_schedule);
  f("weight_decay", t.weight_decay);
  f("modality_dropout", t.modality_dropout);
  f("augment", t.augment);
  f("patience", t.patience);
  f("min_epochs", t.min_epochs);
  f("plateau_restarts", t.plateau_restarts);
  f("val_fraction", t.val_fraction);
  f("seed", t.seed);
  f("threads", t.threads);
  f("device", t.device);
  f("anytime", t.anytime);
  f("anytime_min_s", t.anytime_min_s);
  f("world_size", t.distributed.world_size);
}

// The augmentation's values, run.json's "augmentation" object.
template <typename O, typename F>
void ForEachAugmentationHyperparameter(O& o, F&& f) {
  auto& a = o.train.augmentation;
  f("stretch", a.stretch);
  f("shift_s", a.shift_s);
  f("scale", a.scale);
  f("noise", a.noise);
}

}  // namespace

// Every option a run was started with (run.json's "hyperparameters"; the recipe a search
// chose is in "recipe"): the named choices first, then the plain values and the augmentation.
nlohmann::ordered_json HyperparametersJson(const RunOptions& o) {
  nlohmann::ordered_json j = {{"preset", std::string(model::PresetName(o.preset))},
                              {"modalities", o.modalities.Text()},
                              {"protocol", std::string(ProtocolName(o.protocol))},
                              {"validation", std::string(ValidationName(o.validation))},
                              {"model_choice", std::string(ModelChoiceName(o.model))},
                              {"recipe_for", std::string(RecipeForName(o.recipe_for))}};
  ForEachPlainHyperparameter(o, [&](const char* key, const auto& value) { j[key] = value; });
  nlohmann::ordered_json augmentation = nlohmann::ordered_json::object();
  ForEachAugmentationHyperparameter(o, [&](const char* key, const auto& value) { augmentation[key] = value; });
  j["augmentation"] = std::move(augmentation);
  j["validation_epochs"] = o.validation_epochs;
  return j;
}

RunOptions RunOptionsFromHyperparameters(const nlohmann::json& j, const std::string& file, RunOptions o) {
  auto get = [&](const nlohmann::json& from, const char* key, auto* to, const std::string& prefix = "") {
    using T = std::remove_pointer_t<decltype(to)>;
    const std::string field = "hyperparameters." + prefix + key;
    if (!from.contains(key)) throw InputError(file, field, "", "missing");
    try {
      *to = from.at(key).get<T>();
    } catch (const nlohmann::json::exception& e) {
      throw InputError(file, field, from.at(key).dump(), e.what());
    }
  };
  auto name = [&](const char* key) {
    std::string v;
    get(j, key, &v);
    return v;
  };
  const std::string source = file;
  o.preset = model::ParsePreset(name("preset"), source, "hyperparameters.preset");
  o.modalities = model::ParseModalities(name("modalities"), source, "hyperparameters.modalities");
  o.protocol = ParseProtocol(name("protocol"), source, "hyperparameters.protocol");
  o.validation = ParseValidation(name("validation"), source, "hyperparameters.validation");
  o.model = ParseModelChoice(name("model_choice"), source, "hyperparameters.model_choice");
  // Runs before the recipe for new people started from the recipe for seen people.
  o.recipe_for = j.contains("recipe_for") ? ParseRecipeFor(name("recipe_for"), source, "hyperparameters.recipe_for")
                                          : RecipeFor::kSeenPeople;
  ForEachPlainHyperparameter(o, [&](const char* key, auto& value) { get(j, key, &value); });
  if (!j.contains("augmentation") || !j.at("augmentation").is_object()) {
    throw InputError(file, "hyperparameters.augmentation", "", "missing");
  }
  const nlohmann::json& a = j.at("augmentation");
  ForEachAugmentationHyperparameter(o, [&](const char* key, auto& value) { get(a, key, &value, "augmentation."); });
  // Runs before it fitted their validation networks for the deployed one's epochs (0).
  o.validation_epochs = 0;
  if (j.contains("validation_epochs")) get(j, "validation_epochs", &o.validation_epochs);
  return o;
}

namespace {

nlohmann::ordered_json SoftwareJson() {
  return {{"name", "reachcast"}, {"version", SoftwareVersion()}, {"git_revision", GitRevision()}};
}

}  // namespace

void AddProvenance(const RunOptions& o, nlohmann::ordered_json* j) {
  (*j)["hyperparameters"] = HyperparametersJson(o);
  (*j)["software"] = SoftwareJson();
  (*j)["command_line"] = CommandLineText();
}

namespace {
void PredictionsHeader(const dataset::DatasetInfo& info, std::ostringstream* out) {
  *out << "motion_id,participant,true,predicted";
  for (const auto& n : info.classes) *out << ",p_" << n;
  *out << '\n';
}
void PredictionRows(const dataset::DatasetInfo& info, const std::vector<size_t>& idx, const torch::Tensor& probs,
                    const std::string& lead, std::ostringstream* out) {
  if (idx.empty()) return;
  RC_CHECK(probs.dim() == 2 && probs.size(0) == static_cast<int64_t>(idx.size()),
           "predictions: one row of probabilities per motion");
  const torch::Tensor p = probs.to(torch::kFloat).contiguous();
  const auto pred = p.argmax(1);
  for (size_t i = 0; i < idx.size(); ++i) {
    const auto& m = info.motions[idx[i]];
    *out << lead << m.id << ',' << m.ParticipantName() << ',' << info.classes[m.label] << ','
         << info.classes[pred[static_cast<int64_t>(i)].item<int64_t>()];
    const float* row = p.data_ptr<float>() + static_cast<int64_t>(i) * p.size(1);
    for (int64_t k = 0; k < p.size(1); ++k) *out << ',' << row[k];
    *out << '\n';
  }
}
}  // namespace

void WritePredictions(const dataset::DatasetInfo& info, const std::vector<size_t>& idx, const torch::Tensor& probs,
                      const std::string& path) {
  std::ostringstream pcsv;
  PredictionsHeader(info, &pcsv);
  PredictionRows(info, idx, probs, "", &pcsv);
  WriteFileAtomic(path, pcsv.str());
}

void WriteCandidatePredictions(const dataset::DatasetInfo& info, const std::vector<size_t>& idx,
                               const std::vector<std::pair<std::string, torch::Tensor>>& candidates,
                               const std::string& path) {
  std::ostringstream pcsv;
  pcsv << "candidate,";
  PredictionsHeader(info, &pcsv);
  for (const auto& [name, probs] : candidates) {
    PredictionRows(info, idx, probs, name + ",", &pcsv);
  }
  WriteFileAtomic(path, pcsv.str());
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

Metrics EvaluateProbabilities(const dataset::DatasetInfo& info, const std::vector<size_t>& idx,
                              const torch::Tensor& probs) {
  const auto pred = probs.argmax(1);
  std::vector<int> p;
  for (int64_t i = 0; i < probs.size(0); ++i) p.push_back(static_cast<int>(pred[i].item<int64_t>()));
  return Evaluate(Labels(info, idx), p, info.classes);
}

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

std::string HistoryCsv(const std::vector<EpochLog>& log) {
  std::string out = "epoch,train_loss,val_loss,val_macro_f1,learning_rate,seconds\n";
  for (const EpochLog& e : log) {
    char b[200];
    std::snprintf(b, sizeof(b), "%d,%.6f,%.6f,%.6f,%.6g,%.3f\n", e.epoch, e.loss, e.val_loss, e.val_macro_f1,
                  e.learning_rate, e.seconds);
    out += b;
  }
  return out;
}

void WriteHistory(const std::vector<EpochLog>& log, const std::string& path) {
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty()) fs::create_directories(parent);
  WriteFileAtomic(path, HistoryCsv(log));
}

}  // namespace reachcast::train
