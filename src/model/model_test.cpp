#include <gtest/gtest.h>

#include "reachcast/model/networks.h"

namespace reachcast::model {
namespace {

TEST(Model, PaperFaceBranchHasTheStatedLayerSizes) {
  ModelConfig c = ModelConfig::Preset("paper");
  SequenceBranch face(c.face_in, c.face_hidden, c.face_heads);
  // BiLSTM 1405 -> 2 x 1024 and 8-head attention over 2048: 19,914,752 + 16,785,408.
  EXPECT_EQ(CountParameters(*face), 36700160);
  EXPECT_EQ(c.DepthFlatten(), 1296);  // the stated CNN on 256 x 188: 16 x 9 x 9, not 25,088
}

TEST(Model, CompactFusionForwardAndBackward) {
  torch::manual_seed(1);
  ModelConfig c = ModelConfig::Preset("compact");
  ReachNet net(c);
  Batch b;
  b.face = torch::rand({2, 7, c.face_in});
  b.imu = torch::rand({2, 50, c.imu_in});
  b.depth = torch::rand({2, 7, c.depth_width * c.depth_height + 1});
  b.labels = torch::tensor({1, 7}, torch::kLong);
  auto logits = net->forward(b);
  ASSERT_EQ(logits.sizes(), (std::vector<int64_t>{2, 9}));
  auto loss = torch::nn::functional::cross_entropy(logits, b.labels);
  loss.backward();
  for (const auto& p : net->parameters()) EXPECT_TRUE(p.grad().defined());
}

TEST(Model, UnimodalBaselinesHaveOnlyTheirBranch) {
  ModelConfig c = ModelConfig::Preset("compact");
  std::string err;
  ASSERT_TRUE(c.SetModalities("imu", &err));
  ReachNet net(c);
  EXPECT_FALSE(net->face);
  EXPECT_FALSE(net->depth);
  Batch b;
  b.imu = torch::rand({3, 50, c.imu_in});
  EXPECT_EQ(net->forward(b).size(0), 3);
  EXPECT_FALSE(c.SetModalities("imu,sound", &err));
  EXPECT_NE(err.find("sound"), std::string::npos);
}

TEST(Model, ConfigRoundTripsThroughJson) {
  ModelConfig c = ModelConfig::Preset("compact");
  std::string err;
  ASSERT_TRUE(c.SetModalities("face,depth", &err));
  const ModelConfig back = ModelConfig::FromJson(c.ToJson());
  EXPECT_EQ(back.ToJson(), c.ToJson());
}

}  // namespace
}  // namespace reachcast::model
