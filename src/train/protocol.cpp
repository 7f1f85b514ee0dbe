// The evaluation protocol (protocol.h): the outer folds a run evaluates on, the inner folds
// inside a fit's motions (folds.h), and the protocol's names as flags and files spell them.
#include "reachcast/train/protocol.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "folds.h"
#include "reachcast/core/enum_names.h"
#include "reachcast/core/error.h"
#include "reachcast/core/rng.h"
#include "reachcast/train/metrics.h"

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

std::vector<model::ModalitySet> PaperModels() {
  return {{true, false, false}, {false, true, false}, {false, false, true}, {true, true, true}};
}

std::string_view ProtocolName(Protocol p) { return NameOf(kProtocolNames, p); }
Protocol ParseProtocol(const std::string& name, const std::string& source, const std::string& field) {
  return ParseName(kProtocolNames, name, source, field);
}
std::string_view ValidationName(Validation v) { return NameOf(kValidationNames, v); }
Validation ParseValidation(const std::string& name, const std::string& source, const std::string& field) {
  return name.empty() ? Validation::kMotions : ParseName(kValidationNames, name, source, field);  // "": the default
}
std::string_view RecipeForName(RecipeFor r) { return NameOf(kRecipeForNames, r); }
RecipeFor ParseRecipeFor(const std::string& name, const std::string& source, const std::string& field) {
  return ParseName(kRecipeForNames, name, source, field);
}
RecipeFor ResolveRecipeFor(RecipeFor r, Protocol p) {
  if (r != RecipeFor::kAuto) return r;
  return p == Protocol::kLopo ? RecipeFor::kNewPeople : RecipeFor::kSeenPeople;
}
std::string_view ModelChoiceName(ModelChoice m) { return NameOf(kModelChoiceNames, m); }
ModelChoice ParseModelChoice(const std::string& name, const std::string& source, const std::string& field) {
  return ParseName(kModelChoiceNames, name, source, field);
}

std::string ProtocolDescription(Protocol p, int folds) {
  if (p == Protocol::kLopo) return "leave one participant out";
  return "paper: stratified random test split of the dataset; " + std::to_string(folds) +
         "-fold cross-validation on the training split";
}

ProtocolPlan PlanProtocol(const dataset::DatasetInfo& info, Protocol protocol, int folds, uint64_t seed) {
  ProtocolPlan plan;
  if (protocol == Protocol::kLopo) {
    std::map<int, std::vector<size_t>> by_participant;
    for (size_t i = 0; i < info.motions.size(); ++i) by_participant[info.motions[i].participant].push_back(i);
    if (by_participant.size() < 2) {
      throw InputError(info.dir, "participants", std::to_string(by_participant.size()),
                       "leave-one-out needs two or more");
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
  for (size_t i = 0; i < info.motions.size(); ++i)
    (info.motions[i].split == dataset::Split::kTest ? plan.test : plan.train).push_back(i);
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

}  // namespace reachcast::train
