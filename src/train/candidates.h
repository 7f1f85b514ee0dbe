// The candidates a fit chooses its deployed model from (docs/model.md, "The deployed model"):
// the network, the gradient-boosted trees and their blend, judged on validation folds (of whole
// participants inside the fit's own motions, or the paper protocol's cross-validation folds
// for the people it was trained on). Internal to the train layer (run.cpp).
#pragma once

#include <torch/torch.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <functional>
#include <string>
#include <vector>

#include "folds.h"
#include "records.h"
#include "reachcast/model/deploy.h"
#include "reachcast/model/trees.h"
#include "reachcast/train/metrics.h"
#include "reachcast/train/run.h"

namespace reachcast::train {

// Class probabilities [N, K] of the same motions by each candidate; undefined where a
// candidate was not fitted.
struct CandidateProbs {
  torch::Tensor network, trees;
  // A run on more than one stream: the trees fitted on each stream alone (stream_names[k]'s
  // features only), so that a fusion can fall back to its best branch's trees; else empty.
  std::vector<torch::Tensor> stream_trees;
  std::vector<std::string> stream_names;
  // The trees a choice deploys: every stream's (stream < 0) or stream_trees[stream].
  const torch::Tensor& TreesOf(int stream) const;
};

// p = w network + (1 - w) trees (TreesOf(stream)).
torch::Tensor Blend(const CandidateProbs& p, double network_weight, int stream = -1);

// How validation motions are scored, as the protocol scores what it holds out: pooled (the
// paper's test split: every motion counts once), or per participant (leave one participant
// out: each person's top-1 and macro-F1, averaged over the people; a candidate that gives one
// person a single class loses there what pooling would hide among the others' motions).
enum class ValidationScoring { kPooled, kPerParticipant };
// The protocol's scoring: per participant when it leaves one out, else pooled.
inline ValidationScoring ScoringFor(Protocol p) {
  return p == Protocol::kLopo ? ValidationScoring::kPerParticipant : ValidationScoring::kPooled;
}

// A candidate's validation score of the motions: pooled, or the mean over their participants
// of each one's metrics (top1 and macro_f1 averaged; n the motions, the rest pooled).
Metrics ScoreValidation(const dataset::DatasetInfo& info, const std::vector<size_t>& motions,
                        const torch::Tensor& probs, ValidationScoring scoring);

// What was chosen, from which validation scores.
struct Choice {
  model::DeployKind kind = model::DeployKind::kNetwork;
  double network_weight = 1.0;                // blend's
  bool forced = false;                        // --model network|trees|blend
  Metrics val_network, val_trees, val_blend;  // on the validation motions (empty where not fitted)
  // The trees deployed (alone or in the blend), in a run on more than one stream: the one
  // stream whose trees alone score highest on validation (macro-F1, then top-1), or every
  // stream's (-1, "all") where those are clearly better than that stream's (by the
  // one-standard-error rule below: the single stream is the simpler model, and a fusion falls
  // back to its best branch's trees unless the other streams' features clearly help; with one
  // fold, where strictly better); val_trees is theirs. Each stream's validation, by name, beside
  // the fusion's ("all"), and every stream's gain over the best stream's (NaN where not computed).
  int trees_stream = -1;
  std::vector<std::pair<std::string, Metrics>> val_trees_streams;
  double streams_gain = NAN, streams_gain_se = NAN;
  std::string validation;  // how the validation motions were held out
  ValidationScoring scoring = ValidationScoring::kPooled;
  // Per candidate other than the trees: the mean and standard error over the validation folds
  // (over the validation participants when scored per participant) of its macro-F1 minus the
  // trees' (the one-standard-error rule); NaN where not computed.
  double blend_gain = NAN, blend_gain_se = NAN, network_gain = NAN, network_gain_se = NAN;
  std::string reason;
  nlohmann::ordered_json ToJson() const;
};

// The blend weights tried (0.1 .. 0.9) and the choice. The trees are the reference (the
// cheapest and fastest to decide); the blend or the network replaces them only when it is
// better by more than one standard error: its macro-F1 minus the trees', per validation fold
// (`fold_sizes`: the motions of each fold, in `motions`' order), or per validation participant
// when `scoring` is per participant, must average above the standard error of that mean (the
// one-standard-error rule of model selection, Hastie, Tibshirani & Friedman, The Elements of
// Statistical Learning, 7.10). Among those that pass, the highest validation macro-F1 as
// `scoring` scores it (top-1 breaks a tie). With one fold (pooled) the differences have no
// spread: the highest macro-F1 alone. `forced` other than kAuto takes that kind (a blend still
// gets its weight from validation).
Choice ChooseCandidate(const dataset::DatasetInfo& info, const std::vector<size_t>& motions, const CandidateProbs& val,
                       ModelChoice forced, const std::string& validation, const std::vector<size_t>& fold_sizes = {},
                       ValidationScoring scoring = ValidationScoring::kPooled);

// The trees' features of every motion of the dataset (at the run's window), once per run, and
// their parameters (the tree baseline's: BaselineFor).
struct TreeData {
  model::TreeFeatureSpec spec;
  model::FeatureMatrix features;
  model::TreeParams params;
};
// With `streams` and more than one stream in `c`: also each stream's alone, by name, from the
// same windows (the fusion's fallback, CandidateProbs::stream_trees).
using StreamTrees = std::vector<std::pair<std::string, TreeData>>;
TreeData PrepareTrees(const dataset::DatasetInfo& info, const model::ModelConfig& c, Observation limit,
                      const model::TreeParams& params, StreamTrees* streams = nullptr);
model::TreeModel FitTrees(const TreeData& t, const dataset::DatasetInfo& info, const std::vector<size_t>& fit,
                          const std::function<void(int, int)>& round_done = {});

// How a fit part's validation folds hold motions out: kInnerParticipantFolds folds of whole
// participants (ParticipantFolds); with two participants, two folds of one person each; with
// one, as many stratified folds of that person's motions (not across people: across_people
// false, and the run says so in its log and report).
struct ValidationFolds {
  InnerFolds folds;
  std::string by;  // "3 folds of whole participants", ...
  bool across_people = true;
};
ValidationFolds CandidateFolds(const dataset::DatasetInfo& info, const std::vector<size_t>& fit, uint64_t seed);

}  // namespace reachcast::train
