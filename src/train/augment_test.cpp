// Tests of augmentation: nothing drawn leaves a batch as it is, excursions scale, padding stays
// zero and the modalities in step on the new timelines, bad options are named.
#include <gtest/gtest.h>

#include "augment.h"

namespace reachcast::train {
namespace {

// A batch of two windows: face rows of 2 landmarks (6 coordinates + elapsed), the second
// window 4 rows long with no landmarks in its first row; IMU rows of 2 channels + elapsed.
model::Batch TwoWindows() {
  model::Batch b;
  b.face = torch::zeros({2, 6, 7});
  b.imu = torch::zeros({2, 30, 3});
  for (int64_t i = 0; i < 2; ++i) {
    for (int64_t t = 0; t < 6; ++t) {
      for (int64_t k = 0; k < 6; ++k) b.face[i][t][k] = 100.0f + 10.0f * k + 2.0f * t * (i + 1);
      b.face[i][t][6] = t / 15.0f;
    }
    for (int64_t t = 0; t < 30; ++t) {
      b.imu[i][t][0] = 9.8f + 0.1f * t;
      b.imu[i][t][1] = -0.05f * t * (i + 1);
      b.imu[i][t][2] = t / 100.0f;
    }
  }
  b.face[1].narrow(0, 4, 2).zero_();  // padding beyond the second window's 4 rows
  b.face[1][0].narrow(0, 0, 6).zero_();
  b.imu[1].narrow(0, 20, 10).zero_();
  b.face_lengths = torch::tensor(std::vector<int64_t>{6, 4}, torch::kLong);
  b.imu_lengths = torch::tensor(std::vector<int64_t>{30, 20}, torch::kLong);
  b.labels = torch::tensor(std::vector<int64_t>{0, 2}, torch::kLong);
  return b;
}

dataset::Normalization Norm() {
  dataset::Normalization n;
  n.face_sd = {5, 5, 1};
  n.imu_sd = {0.5, 0.2};
  return n;
}

TEST(Augment, NothingDrawnLeavesTheBatchAsItIs) {
  const model::Batch b = TwoWindows();
  AugmentOptions o;
  o.stretch = o.shift_s = o.scale = o.noise = 0;
  Rng rng(1);
  const model::Batch a = Augment(b, o, Norm(), 15, 100, &rng);
  EXPECT_TRUE(torch::allclose(a.face, b.face, 1e-6, 1e-5));
  EXPECT_TRUE(torch::allclose(a.imu, b.imu, 1e-6, 1e-5));
  EXPECT_TRUE(torch::equal(a.face_lengths, b.face_lengths));
  EXPECT_TRUE(torch::equal(a.imu_lengths, b.imu_lengths));
  EXPECT_TRUE(torch::equal(a.labels, b.labels));
}

TEST(Augment, ExcursionsFromTheFirstRowWithLandmarksScale) {
  const model::Batch b = TwoWindows();
  AugmentOptions o;
  o.stretch = o.shift_s = o.noise = 0;
  o.scale = 0.4;
  Rng rng(3);
  const model::Batch a = Augment(b, o, Norm(), 15, 100, &rng);
  for (int64_t i = 0; i < 2; ++i) {
    const int64_t first = i == 0 ? 0 : 1;  // the second window's first row has no landmarks
    const auto before = b.face[i].narrow(0, first, 3).narrow(1, 0, 6) - b.face[i][first].narrow(0, 0, 6);
    const auto after = a.face[i].narrow(0, first, 3).narrow(1, 0, 6) - a.face[i][first].narrow(0, 0, 6);
    const double gain = (after[2][0] / before[2][0]).item<double>();
    EXPECT_GE(gain, 0.6);
    EXPECT_LE(gain, 1.4);
    EXPECT_TRUE(torch::allclose(after, before * gain, 1e-5, 1e-3)) << i;
    // The same gain for the IMU excursions of that motion.
    const auto ib = b.imu[i].narrow(0, 0, 10).narrow(1, 0, 2) - b.imu[i][0].narrow(0, 0, 2);
    const auto ia = a.imu[i].narrow(0, 0, 10).narrow(1, 0, 2) - a.imu[i][0].narrow(0, 0, 2);
    EXPECT_TRUE(torch::allclose(ia, ib * gain, 1e-5, 1e-4)) << i;
  }
  EXPECT_EQ(a.face[1][0].abs().sum().item<float>(), 0.0f);  // still no landmarks there
}

TEST(Augment, NewTimelinesKeepPaddingZeroAndTheModalitiesInStep) {
  const model::Batch b = TwoWindows();
  AugmentOptions o;
  o.stretch = 0.3;
  o.shift_s = 0.05;
  o.noise = 0.1;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    Rng rng(seed);
    const model::Batch a = Augment(b, o, Norm(), 15, 100, &rng);
    ASSERT_EQ(a.face.sizes(), b.face.sizes());
    ASSERT_EQ(a.imu.sizes(), b.imu.sizes());
    const auto fl = a.face_lengths.defined() ? a.face_lengths : torch::full({2}, 6, torch::kLong);
    const auto il = a.imu_lengths.defined() ? a.imu_lengths : torch::full({2}, 30, torch::kLong);
    for (int64_t i = 0; i < 2; ++i) {
      const int64_t nf = fl[i].item<int64_t>(), ni = il[i].item<int64_t>();
      ASSERT_GE(nf, 1);
      ASSERT_GE(ni, 1);
      if (nf < 6) EXPECT_EQ(a.face[i].narrow(0, nf, 6 - nf).abs().max().item<float>(), 0.0f) << seed;
      if (ni < 30) EXPECT_EQ(a.imu[i].narrow(0, ni, 30 - ni).abs().max().item<float>(), 0.0f) << seed;
      // The two modalities cover the same stretch of the motion: lengths in seconds within a camera row.
      const double full_s = (i == 0 ? 6 : 4) / 15.0, imu_full_s = (i == 0 ? 30 : 20) / 100.0;
      EXPECT_NEAR(nf / 15.0 / full_s, ni / 100.0 / imu_full_s, 0.35) << seed;
      // The elapsed time rises row by row.
      for (int64_t t = 1; t < nf; ++t) EXPECT_GT(a.face[i][t][6].item<float>(), a.face[i][t - 1][6].item<float>());
      for (int64_t t = 1; t < ni; ++t) EXPECT_GT(a.imu[i][t][2].item<float>(), a.imu[i][t - 1][2].item<float>());
      EXPECT_FALSE(torch::isnan(a.face).any().item<bool>());
    }
    EXPECT_TRUE(torch::equal(a.labels, b.labels));
  }
}

TEST(Augment, OptionsOutOfRangeAreNamed) {
  AugmentOptions o;
  SettingProblem err;
  EXPECT_TRUE(o.IsValid(&err));
  o.stretch = 0.7;
  EXPECT_FALSE(o.IsValid(&err));
  EXPECT_NE(err.Text().find("augment.stretch"), std::string::npos) << err.Text();
  o = AugmentOptions{};
  o.noise = -1;
  EXPECT_FALSE(o.IsValid(&err));
  EXPECT_NE(err.Text().find("augment.noise"), std::string::npos) << err.Text();
}

}  // namespace
}  // namespace reachcast::train
