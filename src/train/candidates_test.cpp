// Tests of the deployed model's choice: the trees are replaced only by a candidate better on
// validation by more than one standard error.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <functional>

#include "candidates.h"

namespace reachcast::train {
namespace {

// Three classes, three validation folds of 30 motions (10 per class).
dataset::DatasetInfo ThreeFolds(std::vector<size_t>* motions, std::vector<size_t>* sizes) {
  dataset::DatasetInfo info;
  info.classes = {"S", "M", "L"};
  for (int i = 0; i < 90; ++i) {
    dataset::MotionEntry m;
    m.label = i % 3;
    info.motions.push_back(m);
    motions->push_back(static_cast<size_t>(i));
  }
  *sizes = {30, 30, 30};
  return info;
}

// Probabilities that are right on the motions `right` says (one-hot, 0.8 on the class
// chosen), wrong by one class elsewhere.
torch::Tensor Probs(const dataset::DatasetInfo& info, const std::function<bool(int)>& right) {
  torch::Tensor p = torch::full({90, 3}, 0.1);
  for (int i = 0; i < 90; ++i) {
    const int label = info.motions[static_cast<size_t>(i)].label;
    p[i][right(i) ? label : (label + 1) % 3] = 0.8;
  }
  return p;
}

// The trees stay deployed unless another candidate is better by more than one standard error
// over the validation folds; one clearly better everywhere replaces them.
TEST(Candidates, TheTreesAreReplacedOnlyByACandidateBetterByMoreThanOneStandardError) {
  std::vector<size_t> motions, sizes;
  const dataset::DatasetInfo info = ThreeFolds(&motions, &sizes);
  CandidateProbs v;
  v.trees = Probs(info, [](int i) { return i % 10 < 7; });  // 70 % right in every fold
  // Better in total (one fold all right, the others as the trees, less one motion each), but
  // the gain is one fold's: its mean does not clear its standard error.
  v.network = Probs(info, [](int i) { return i < 30 || (i % 10 < 7 && i % 30 != 0 && i % 30 != 1); });
  Choice c = ChooseCandidate(info, motions, v, ModelChoice::kAuto, "3 folds", sizes);
  EXPECT_GT(c.val_network.macro_f1, c.val_trees.macro_f1);
  EXPECT_EQ(c.kind, model::DeployKind::kTrees) << c.reason;
  EXPECT_GT(c.network_gain, 0);
  EXPECT_LE(c.network_gain, c.network_gain_se);
  // Without folds (one pooled set), the higher macro-F1 alone decides.
  c = ChooseCandidate(info, motions, v, ModelChoice::kAuto, "pooled");
  EXPECT_NE(c.kind, model::DeployKind::kTrees) << c.reason;
  // Right on 9 in 10 in every fold: clearly better, deployed.
  v.network = Probs(info, [](int i) { return i % 10 < 9; });
  c = ChooseCandidate(info, motions, v, ModelChoice::kAuto, "3 folds", sizes);
  EXPECT_NE(c.kind, model::DeployKind::kTrees) << c.reason;
  EXPECT_GT(c.network_gain, c.network_gain_se);
  const auto j = c.ToJson();
  EXPECT_TRUE(j.contains("gain_over_trees")) << j.dump();
  // Forced: taken whatever validation says.
  c = ChooseCandidate(info, motions, v, ModelChoice::kTrees, "3 folds", sizes);
  EXPECT_EQ(c.kind, model::DeployKind::kTrees);
  EXPECT_TRUE(c.forced);
}

// A fusion whose trees on every stream are worse than one stream's trees alone (the other
// streams' features only noise) falls back to that stream's trees, alone and in the blend, and
// says so; every stream's trees replace the best stream's only when better by more than one
// standard error.
TEST(Candidates, AFusionFallsBackToItsBestStreamsTrees) {
  std::vector<size_t> motions, sizes;
  const dataset::DatasetInfo info = ThreeFolds(&motions, &sizes);
  CandidateProbs v;
  v.trees = Probs(info, [](int i) { return i % 10 < 5; });  // every stream's: 50 % right
  v.network = Probs(info, [](int i) { return i % 10 < 4; });
  v.stream_names = {"face", "imu"};
  v.stream_trees = {Probs(info, [](int i) { return i % 10 < 8; }),   // the face alone: 80 %
                    Probs(info, [](int i) { return i % 10 < 3; })};  // the imu alone: 30 %
  Choice c = ChooseCandidate(info, motions, v, ModelChoice::kAuto, "3 folds", sizes);
  EXPECT_EQ(c.trees_stream, 0);
  EXPECT_EQ(c.kind, model::DeployKind::kTrees) << c.reason;
  EXPECT_DOUBLE_EQ(c.val_trees.top1, 0.8);
  EXPECT_NE(c.reason.find("trees of face alone"), std::string::npos) << c.reason;
  const auto j = c.ToJson();
  EXPECT_EQ(j.at("trees_streams"), "face") << j.dump();
  EXPECT_DOUBLE_EQ(j.at("trees_streams_validation").at("all").at("top1").get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(j.at("trees_streams_validation").at("imu").at("top1").get<double>(), 0.3);
  // The blend is weighed with the stream's trees: a forced blend's validation is theirs mixed.
  const Choice b = ChooseCandidate(info, motions, v, ModelChoice::kBlend, "3 folds", sizes);
  EXPECT_EQ(b.trees_stream, 0);
  EXPECT_TRUE(torch::equal(Blend(v, b.network_weight, 0),
                           v.network * b.network_weight + v.stream_trees[0] * (1 - b.network_weight)));
  EXPECT_GE(b.val_blend.macro_f1, c.val_trees.macro_f1 - 1e-9);  // weight 0.1 is near the face's
  // Every stream's trees level with the face's alone: the single stream, the simpler model.
  v.stream_trees[0] = Probs(info, [](int i) { return i % 10 < 5; });
  c = ChooseCandidate(info, motions, v, ModelChoice::kAuto, "3 folds", sizes);
  EXPECT_EQ(c.trees_stream, 0);
  EXPECT_NEAR(c.ToJson().at("trees_streams_gain").at("mean").get<double>(), 0.0, 1e-9);
  // Every stream's clearly better, on every fold: they are deployed.
  v.trees = Probs(info, [](int i) { return i % 10 < 8; });
  c = ChooseCandidate(info, motions, v, ModelChoice::kAuto, "3 folds", sizes);
  EXPECT_EQ(c.trees_stream, -1);
  EXPECT_EQ(c.ToJson().at("trees_streams"), "all");
  EXPECT_GT(c.streams_gain, c.streams_gain_se);
  EXPECT_NE(c.reason.find("every stream's trees over the best stream's alone +"), std::string::npos) << c.reason;
  // Better on average but not by a standard error (better on the first fold, level on the
  // second, worse on the third): the face's alone.
  v.trees = Probs(info, [](int i) { return i < 30 ? i % 10 < 8 : i < 60 ? i % 10 < 5 : i % 10 < 4; });
  c = ChooseCandidate(info, motions, v, ModelChoice::kAuto, "3 folds", sizes);
  EXPECT_GT(c.streams_gain, 0.0);
  EXPECT_LE(c.streams_gain, c.streams_gain_se);
  EXPECT_EQ(c.trees_stream, 0) << c.reason;
}

// Leave one participant out scores each person on their own: a network right for half the
// people and one class for the other half beats the trees pooled (its errors are spread over
// the classes of everyone's motions) but not per participant, where those people score near
// chance. The choice scored per participant keeps the trees; pooled it would not.
TEST(Candidates, ScoredPerParticipantAPersonGivenOneClassCountsAsThatPersonsFailure) {
  dataset::DatasetInfo info;
  info.classes = {"S", "M", "L"};
  std::vector<size_t> motions;
  // Six people of 15 motions (5 per class); three validation folds of two people each: 1 and
  // 4, 2 and 5, 3 and 6, in that order.
  for (int person : {1, 4, 2, 5, 3, 6}) {
    for (int i = 0; i < 15; ++i) {
      dataset::MotionEntry m;
      m.participant = person;
      m.label = i % 3;
      motions.push_back(info.motions.size());
      info.motions.push_back(m);
    }
  }
  const std::vector<size_t> sizes = {30, 30, 30};
  CandidateProbs v;
  v.trees = torch::full({90, 3}, 0.1);
  v.network = torch::full({90, 3}, 0.1);
  for (int64_t i = 0; i < 90; ++i) {
    const auto& m = info.motions[motions[static_cast<size_t>(i)]];
    // The trees: 9 of each person's 15 right (3 per class), the others one class off.
    v.trees[i][i % 15 % 5 < 3 ? m.label : (m.label + 1) % 3] = 0.8;
    // The network: right for people 1-3, class S for every motion of people 4-6.
    v.network[i][m.participant <= 3 ? m.label : 0] = 0.8;
  }
  const Choice pooled = ChooseCandidate(info, motions, v, ModelChoice::kAuto, "3 folds", sizes);
  EXPECT_GT(pooled.val_network.macro_f1, pooled.val_trees.macro_f1 + 0.05);
  EXPECT_NE(pooled.kind, model::DeployKind::kTrees) << pooled.reason;
  const Choice per_person =
      ChooseCandidate(info, motions, v, ModelChoice::kAuto, "3 folds", sizes, ValidationScoring::kPerParticipant);
  EXPECT_LT(per_person.val_network.macro_f1, per_person.val_trees.macro_f1);
  EXPECT_NEAR(per_person.val_trees.macro_f1, 0.6, 1e-9);
  EXPECT_EQ(per_person.kind, model::DeployKind::kTrees) << per_person.reason;
  EXPECT_NE(per_person.reason.find("per participant"), std::string::npos) << per_person.reason;
  EXPECT_EQ(per_person.ToJson().at("scored"), "per participant");
  // The per-participant score is the mean of each person's own metrics.
  double f1 = 0;
  for (int k = 0; k < 6; ++k) {
    std::vector<size_t> one(motions.begin() + 15 * k, motions.begin() + 15 * (k + 1));
    f1 += EvaluateProbabilities(info, one, v.network.slice(0, 15 * k, 15 * (k + 1))).macro_f1 / 6;
  }
  EXPECT_NEAR(ScoreValidation(info, motions, v.network, ValidationScoring::kPerParticipant).macro_f1, f1, 1e-12);
}

}  // namespace
}  // namespace reachcast::train
