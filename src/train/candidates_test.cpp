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

}  // namespace
}  // namespace reachcast::train
