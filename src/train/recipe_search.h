// The network's fits (private to train/): one fit stopped early on an inner validation part,
// and the recipe search, which tries typed changes to the training recipe in stages and keeps
// each that validation (never the held-out motions) supports.
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <string_view>
#include <vector>

#include "reachcast/dataset/dataset.h"
#include "reachcast/model/config.h"
#include "reachcast/train/run.h"
#include "reachcast/train/trainer.h"

namespace reachcast::train {

// Fits on tr, stopping early on va's validation macro-F1; the epochs go to the log and (with a
// checkpoint RUN/NAME) to RUN/history/NAME.csv.
TrainResult FitOnSplit(const dataset::DatasetInfo& info, const model::ModelConfig& c, TrainOptions o,
                       const std::vector<size_t>& tr, const std::vector<size_t>& va, const std::string& checkpoint,
                       const LogFn& log, const std::string& tag, Observation limit);

// A fit's checkpoint path with a suffix for a sub-fit; "" (no checkpoint) stays "".
std::string WithSuffix(const std::string& checkpoint, const std::string& suffix);

// One change the recipe search can make to a recipe (docs/model.md, "The recipe search").
enum class RecipeChange {
  kSlowCosineLr,     // a third of the learning rate, annealed to 0 by a cosine
  kFaceRelative,     // landmarks as displacements from the window's first row
  kFacePerFrame,     // each landmark row centred and scaled in its own reference
  kAugment,          // time-warp, shift, scale and noise augmentation
  kModalityDropout,  // (fusion) whole branches dropped at 0.3 while training
};
std::string_view RecipeChangeName(RecipeChange c);  // "slow_cosine_lr", "face_relative", ...

// One alternative the search tries: changes made together (named by their names joined with
// '+', as run.json's trials record them).
using RecipeTrial = std::vector<RecipeChange>;
std::string RecipeTrialName(const RecipeTrial& t);

// What a fit was trained with, as run.json and metrics.json record it.
struct Recipe {
  bool face_relative = false, face_per_frame = false, augment = false, cosine = false;
  double modality_dropout = 0, learning_rate = 0;           // 0: the preset's
  RecipeFor made_for = RecipeFor::kSeenPeople;              // the starting recipe's (resolved)
  nlohmann::ordered_json trials = nlohmann::json::array();  // the search's steps (empty without one)
  std::string chosen_by;                                    // what judged the trials

  // The run's options for a network `base`, from the starting recipe for the people
  // o.recipe_for names (for a face, new people: relative landmarks, the slow schedule).
  static Recipe From(const RunOptions& o, const model::ModelConfig& base);
  // The change made (preset_learning_rate: the rate a 0 stands for).
  void Apply(RecipeChange c, double preset_learning_rate);
  // The recipe as the network's configuration and the training options.
  void Into(const model::ModelConfig& base, const TrainOptions& train, model::ModelConfig* c, TrainOptions* t) const;
  nlohmann::ordered_json Json() const;
};

// The search's stages for a recipe `from` of the network `base`: each stage a set of
// alternatives to what is kept so far; a stage's best is kept when it beats the current
// recipe. The schedule and the face's representation are chosen together (each needs the
// other), then augmentation, then (fusion) modality dropout.
std::vector<std::vector<RecipeTrial>> RecipeStages(const Recipe& from, const model::ModelConfig& base);

// One fit with the run's options, or (recipe_search) the staged search, each trial judged on
// the fit's own inner validation part (or, participant folds, on inner folds of whole
// people); the chosen recipe's fit on `fit` is returned and the recipe into *chosen.
TrainResult FitWithRecipe(const dataset::DatasetInfo& info, const model::ModelConfig& base, const RunOptions& o,
                          const std::vector<size_t>& fit, const std::string& checkpoint, const LogFn& log,
                          const std::string& tag, Observation limit, Recipe* chosen);

}  // namespace reachcast::train
