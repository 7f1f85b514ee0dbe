// The network's fits and the recipe search (recipe_search.h): a file of its own so that the
// protocol (run.cpp) reads as folds and candidates, and a recipe change is a type, not a text.
#include "recipe_search.h"

#include <cstdio>
#include <filesystem>
#include <optional>

#include "candidates.h"
#include "folds.h"
#include "reachcast/core/enum_names.h"

namespace fs = std::filesystem;

namespace reachcast::train {

namespace {

// Where the fit checkpointed at RUN/NAME (RUN/NAME.ckpt) records its epochs: RUN/history/NAME.csv.
std::string HistoryPath(const std::string& checkpoint) {
  const fs::path c(checkpoint);
  return (c.parent_path() / "history" / (c.filename().string() + ".csv")).string();
}

// Fits on `fit` with an inner validation part (InnerSplit) for early stopping.
TrainResult FitOnce(const dataset::DatasetInfo& info, const model::ModelConfig& c, const TrainOptions& o,
                    const std::vector<size_t>& fit, bool by_participant, const std::string& checkpoint,
                    const LogFn& log, const std::string& tag, Observation limit) {
  std::vector<size_t> tr, va;
  InnerSplit(info, fit, o, by_participant, &tr, &va);
  return FitOnSplit(info, c, o, tr, va, checkpoint, log, tag, limit);
}

// The search over one fit's motions: how a recipe is fitted and scored.
class RecipeSearch {
 public:
  RecipeSearch(const dataset::DatasetInfo& info, const model::ModelConfig& base, const RunOptions& o,
               const std::vector<size_t>& fit, const std::string& checkpoint, const LogFn& log, const std::string& tag,
               Observation limit)
      : info_(info), base_(base), o_(o), fit_(fit), checkpoint_(checkpoint), log_(log), tag_(tag), limit_(limit) {
    // A recipe's score: the validation macro-F1 of its fit on `fit` (which is kept), or
    // (participant folds) the mean over inner folds of whole people of its macro-F1 on each
    // fold's people, fitted without them: what the recipe does for people it has not seen.
    // Such a fit stops early on a part of its own motions (InnerSplit), not on the people it
    // is scored on: the best epoch's macro-F1 on the motions that chose the epoch is the
    // largest of some 40 noisy scores and favours the recipes whose scores jump most. Scored
    // as the protocol scores (per participant when it leaves one out). Then only the chosen
    // recipe is fitted on the whole of `fit`, at the end.
    if (o.validation == Validation::kParticipantFolds) {
      people_folds_ = ParticipantFolds(info, fit, kInnerParticipantFolds, o.train.seed);
    }
  }

  // The recipe's fit on the whole of `fit`.
  TrainResult Run(const Recipe& r, const std::string& suffix) const {
    model::ModelConfig c;
    TrainOptions t;
    r.Into(base_, o_.train, &c, &t);
    return FitOnce(info_, c, t, fit_, o_.ValidationByParticipant(), WithSuffix(checkpoint_, suffix), log_,
                   tag_ + suffix, limit_);
  }

  // The recipe's score; *whole is its fit on `fit` where the score came from one.
  double Score(const Recipe& r, const std::string& suffix, std::optional<TrainResult>* whole) const {
    if (people_folds_.empty()) {
      *whole = Run(r, suffix);
      return (*whole)->best_val_macro_f1;
    }
    model::ModelConfig c;
    TrainOptions t;
    r.Into(base_, o_.train, &c, &t);
    const ValidationScoring scoring = ScoringFor(o_.protocol);
    double sum = 0;
    for (size_t g = 0; g < people_folds_.size(); ++g) {
      const std::string gs = suffix + ".people" + std::to_string(g + 1);
      const auto& [train, held] = people_folds_[g];
      TrainResult fitted =
          FitOnce(info_, c, t, train, /*by_participant=*/false, WithSuffix(checkpoint_, gs), log_, tag_ + gs, limit_);
      const torch::Tensor probs = PredictProbabilities(fitted.net, LoadTensors(info_, held, c, limit_));
      sum += ScoreValidation(info_, held, probs, scoring).macro_f1;
    }
    return sum / static_cast<double>(people_folds_.size());
  }

  std::string JudgedBy() const {
    return people_folds_.empty()
               ? "inner validation macro-F1"
               : "mean macro-F1 on the held-out people of " + std::to_string(people_folds_.size()) +
                     " inner folds of whole participants" +
                     (ScoringFor(o_.protocol) == ValidationScoring::kPerParticipant ? " (per participant)" : "");
  }

  void Log(const std::string& trial, double score, double to_beat) const {
    if (!log_) return;
    char b[200];
    std::snprintf(b, sizeof(b), "%s recipe: + %s: validation macro-F1 %.3f against %.3f", tag_.c_str(), trial.c_str(),
                  score, to_beat);
    log_(b);
  }

 private:
  const dataset::DatasetInfo& info_;
  const model::ModelConfig& base_;
  const RunOptions& o_;
  const std::vector<size_t>& fit_;
  const std::string& checkpoint_;
  const LogFn& log_;
  const std::string& tag_;
  Observation limit_;
  InnerFolds people_folds_;
};

}  // namespace

std::string WithSuffix(const std::string& checkpoint, const std::string& suffix) {
  return checkpoint.empty() ? checkpoint : checkpoint + suffix;
}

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

namespace {
constexpr EnumNames<RecipeChange, 5> kRecipeChangeNames{{{RecipeChange::kSlowCosineLr, "slow_cosine_lr"},
                                                         {RecipeChange::kFaceRelative, "face_relative"},
                                                         {RecipeChange::kFacePerFrame, "face_per_frame"},
                                                         {RecipeChange::kAugment, "augment"},
                                                         {RecipeChange::kModalityDropout, "modality_dropout"}}};
}  // namespace

std::string_view RecipeChangeName(RecipeChange c) { return NameOf(kRecipeChangeNames, c); }

std::string RecipeTrialName(const RecipeTrial& t) {
  std::string name;
  for (RecipeChange c : t) name += (name.empty() ? "" : "+") + std::string(RecipeChangeName(c));
  return name.empty() ? "none" : name;
}

Recipe Recipe::From(const RunOptions& o, const model::ModelConfig& base) {
  Recipe r;
  r.made_for = ResolveRecipeFor(o.recipe_for, o.protocol);
  r.face_relative = base.face && o.face_relative;
  r.face_per_frame = base.face && o.face_per_frame;
  r.augment = o.train.augment;
  r.modality_dropout = o.train.modality_dropout;
  r.learning_rate = o.train.learning_rate;
  r.cosine = o.train.cosine_schedule;
  if (base.face && r.made_for == RecipeFor::kNewPeople) {
    // The recipe search's "slow_cosine_lr+face_relative", which these two need together.
    r.Apply(RecipeChange::kFaceRelative, PresetLearningRate(base));
    if (!r.cosine) r.Apply(RecipeChange::kSlowCosineLr, PresetLearningRate(base));
  }
  return r;
}

void Recipe::Apply(RecipeChange c, double preset_learning_rate) {
  switch (c) {
    case RecipeChange::kSlowCosineLr:
      // A third of the preset's learning rate, annealed to 0 (positions relative to the first
      // row sit on the initial plateau at the compact preset's 3e-3).
      learning_rate = (learning_rate > 0 ? learning_rate : preset_learning_rate) / 3;
      cosine = true;
      return;
    case RecipeChange::kFaceRelative: face_relative = true; return;
    case RecipeChange::kFacePerFrame: face_per_frame = true; return;
    case RecipeChange::kAugment: augment = true; return;
    case RecipeChange::kModalityDropout: modality_dropout = 0.3; return;
  }
}

void Recipe::Into(const model::ModelConfig& base, const TrainOptions& train, model::ModelConfig* c,
                  TrainOptions* t) const {
  *c = base;
  c->face_relative = face_relative;
  c->face_per_frame = face_per_frame;
  *t = train;
  t->augment = augment;
  t->modality_dropout = modality_dropout;
  t->learning_rate = learning_rate;
  t->cosine_schedule = cosine;
}

nlohmann::ordered_json Recipe::Json() const {
  nlohmann::ordered_json j = {{"for", std::string(RecipeForName(made_for))},
                              {"face_relative", face_relative},
                              {"face_per_frame", face_per_frame},
                              {"augment", augment},
                              {"modality_dropout", modality_dropout},
                              {"learning_rate", learning_rate},
                              {"cosine_schedule", cosine}};
  if (!trials.empty()) j["chosen_by"] = chosen_by, j["trials"] = trials;
  return j;
}

std::vector<std::vector<RecipeTrial>> RecipeStages(const Recipe& from, const model::ModelConfig& base) {
  using C = RecipeChange;
  std::vector<std::vector<RecipeTrial>> stages;
  std::vector<RecipeTrial> first;
  if (!from.cosine) first.push_back({C::kSlowCosineLr});
  if (base.face && !from.face_relative) {
    first.push_back({C::kFaceRelative});
    if (!from.cosine) first.push_back({C::kSlowCosineLr, C::kFaceRelative});
  }
  // Each row's landmarks in their own reference: where a person sits and how large they
  // appear leave the input (docs/model.md).
  if (base.face && !from.face_per_frame) first.push_back({C::kFacePerFrame});
  stages.push_back(first);
  if (!from.augment) stages.push_back({{C::kAugment}});
  const int branches = int(base.face) + int(base.imu) + int(base.depth);
  if (branches > 1 && from.modality_dropout == 0) stages.push_back({{C::kModalityDropout}});
  return stages;
}

TrainResult FitWithRecipe(const dataset::DatasetInfo& info, const model::ModelConfig& base, const RunOptions& o,
                          const std::vector<size_t>& fit, const std::string& checkpoint, const LogFn& log,
                          const std::string& tag, Observation limit, Recipe* chosen) {
  const RecipeSearch search(info, base, o, fit, checkpoint, log, tag, limit);
  Recipe cur = Recipe::From(o, base);
  if (!o.recipe_search) {
    *chosen = cur;
    return search.Run(cur, "");
  }
  std::optional<TrainResult> best;
  double best_score = search.Score(cur, "", &best);
  nlohmann::ordered_json trials = nlohmann::json::array();
  trials.push_back({{"change", RecipeTrialName({})}, {"val_macro_f1", best_score}, {"kept", true}});
  for (const std::vector<RecipeTrial>& stage : RecipeStages(cur, base)) {
    const Recipe from = cur;
    const double to_beat = best_score;
    size_t kept = 0;  // the trial kept in this stage, 0: none
    for (const RecipeTrial& trial : stage) {
      Recipe next = from;
      for (RecipeChange c : trial) next.Apply(c, PresetLearningRate(base));
      const std::string name = RecipeTrialName(trial);
      std::optional<TrainResult> r;
      const double sc = search.Score(next, "+" + name, &r);
      trials.push_back({{"change", name}, {"val_macro_f1", sc}, {"kept", false}});
      search.Log(name, sc, to_beat);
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
  cur.chosen_by = search.JudgedBy();
  *chosen = cur;
  if (!best) best = search.Run(cur, ".chosen");
  return std::move(*best);
}

}  // namespace reachcast::train
