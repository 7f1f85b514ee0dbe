// The evaluation protocol's vocabulary and its folds: which protocol, how each fit's
// validation part is drawn, what a run may deploy, and the one place the folds are planned
// (the networks' runs and the classical baseline use the same folds).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "reachcast/core/enum_names.h"
#include "reachcast/dataset/dataset.h"
#include "reachcast/model/config.h"

namespace reachcast::train {

// The evaluation protocol. kPaper: the random test split + k-fold CV on the rest; kLopo:
// leave one participant out (a robot meets users it was not trained on), every motion used.
enum class Protocol { kPaper, kLopo };
inline constexpr EnumNames<Protocol, 2> kProtocolNames{{{Protocol::kPaper, "paper"}, {Protocol::kLopo, "lopo"}}};
std::string_view ProtocolName(Protocol p);  // "paper", "lopo"
// "paper" or "lopo", else an InputError naming the source, field and value.
Protocol ParseProtocol(const std::string& name, const std::string& source, const std::string& field);
// The protocol as metrics.json describes it, for the networks and the trees alike.
std::string ProtocolDescription(Protocol p, int folds);

// The inner validation part of each fit (early stopping, the recipe search): a stratified
// 15 % of the fitting motions, or 15 % of the fitting participants, whole (needs three or
// more, else motions). kParticipantFolds: each fit stops early on motions, and the recipe
// search scores a recipe by the mean validation macro-F1 over kInnerParticipantFolds inner
// folds of whole participants (needs three or more, else the fit's own score): the choice is
// made on people the recipe was not fitted on, as leave one participant out judges it.
// docs/model.md has what each did on real recordings.
enum class Validation { kMotions, kParticipants, kParticipantFolds };
inline constexpr EnumNames<Validation, 3> kValidationNames{{{Validation::kMotions, "motions"},
                                                            {Validation::kParticipants, "participants"},
                                                            {Validation::kParticipantFolds, "participant-folds"}}};
constexpr int kInnerParticipantFolds = 3;
std::string_view ValidationName(Validation v);  // "motions", "participants", "participant-folds"
// "motions" ("" says the same), "participants" or "participant-folds", else an InputError.
Validation ParseValidation(const std::string& name, const std::string& source, const std::string& field);

// Whom the network's starting recipe is for (docs/model.md, "Recipes for new people"):
// kNewPeople, people the fit never saw: a face's landmarks as displacements from the window's
// first row, with the slow schedule (a third of the learning rate, cosine-annealed), because
// where a person sits and how their head and arm are built move every landmark position
// while a reach's displacements stay alike across people (measured on reach-to-grasp and on
// the simulated study, both left one participant out); kSeenPeople, the people it was trained
// on (the paper's test split): positions, standardised per coordinate, at the preset's rate.
// kAuto: the protocol's (new people when it leaves one participant out, else seen people).
// Only a model with a face branch differs; --face-relative, --lr and --cosine still apply on
// top, and the recipe search starts from it. It also says how the deployed model is
// validated: for new people on folds of whole participants; for seen people, in the paper
// protocol, on the run's cross-validation folds of the training split (other motions of the
// same people, as its test split is drawn), where there are two or more.
enum class RecipeFor { kAuto, kNewPeople, kSeenPeople };
inline constexpr EnumNames<RecipeFor, 3> kRecipeForNames{
    {{RecipeFor::kAuto, "auto"}, {RecipeFor::kNewPeople, "new-people"}, {RecipeFor::kSeenPeople, "seen-people"}}};
std::string_view RecipeForName(RecipeFor r);  // "auto", "new-people", "seen-people"
RecipeFor ParseRecipeFor(const std::string& name, const std::string& source, const std::string& field);
// kAuto resolved by the protocol: kNewPeople for kLopo, else kSeenPeople.
RecipeFor ResolveRecipeFor(RecipeFor r, Protocol p);

// What `train` deploys (docs/model.md, "The deployed model"): kAuto chooses among the
// network, the gradient-boosted trees and their blend by validation (on folds of whole
// participants inside each fit's motions, or on the paper protocol's cross-validation folds
// for the people it was trained on: RecipeFor); the others force one (a blend's weight still
// comes from validation).
enum class ModelChoice { kAuto, kNetwork, kTrees, kBlend };
inline constexpr EnumNames<ModelChoice, 4> kModelChoiceNames{{{ModelChoice::kAuto, "auto"},
                                                              {ModelChoice::kNetwork, "network"},
                                                              {ModelChoice::kTrees, "trees"},
                                                              {ModelChoice::kBlend, "blend"}}};
std::string_view ModelChoiceName(ModelChoice m);  // "auto", "network", "trees", "blend"
ModelChoice ParseModelChoice(const std::string& name, const std::string& source, const std::string& field);

// The folds a protocol evaluates on, the one place they are drawn (the networks and the
// classical baseline use the same): paper: `folds` stratified folds of the training split
// (seeded) and the final fit on the whole training split, tested on the test split; lopo:
// one fold per participant, every motion used.
struct EvalFold {
  std::string name;     // "1".. for CV folds, the participant's name for lopo
  int participant = 0;  // lopo
  std::vector<size_t> fit, held;
};
struct ProtocolPlan {
  std::vector<EvalFold> folds;
  std::vector<size_t> train, test;  // paper
};
ProtocolPlan PlanProtocol(const dataset::DatasetInfo& info, Protocol protocol, int folds, uint64_t seed);

// The paper's four models (Table 3): face, imu, depth alone, and their fusion.
std::vector<model::ModalitySet> PaperModels();

}  // namespace reachcast::train
