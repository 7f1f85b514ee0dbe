// Tests of the study's facts: the protocol's counts and timings, the seeded order of targets.
#include <gtest/gtest.h>

#include <map>

#include "reachcast/study/facts.h"

namespace reachcast::study {
namespace {

TEST(Study, TargetOrderShowsEveryCellEquallyOftenAndDependsOnTheSetOnly) {
  Rng a = SetRng(1, 2, 3), b = SetRng(1, 2, 3), c = SetRng(1, 2, 4);
  const std::vector<Region> order = TargetOrder(&a, kRepeatsPerRegion);
  ASSERT_EQ(order.size(), static_cast<size_t>(kNumRegions * kRepeatsPerRegion));
  std::map<Region, int> count;
  for (Region r : order) ++count[r];
  for (Region r : AllRegions()) EXPECT_EQ(count[r], kRepeatsPerRegion) << RegionToString(r);
  EXPECT_EQ(TargetOrder(&b, kRepeatsPerRegion), order);
  EXPECT_NE(TargetOrder(&c, kRepeatsPerRegion), order);
}

TEST(Study, PaperTablesAgreeWithThemselves) {
  // Table 1's counts add up to the study's motions within the paper's own rounding (its
  // ANOVA has 1538 motions, its table 1540), and the all-motion mean is the weighted mean.
  int n = 0;
  double sum = 0;
  for (const RegionTiming& t : PaperTable1()) {
    n += t.n;
    sum += t.n * t.mean;
    EXPECT_LE(t.min, t.median);
    EXPECT_LE(t.median, t.max);
  }
  const int anova_n = PaperAnova::kDfBetween + PaperAnova::kDfWithin + 1;
  EXPECT_EQ(PaperAnova::kDfBetween, kNumRegions - 1);
  EXPECT_NEAR(n, anova_n, 2);
  EXPECT_NEAR(sum / n, PaperAnova::kAllMean, 0.01);
  EXPECT_EQ(kParticipants * kSetsPerParticipant * kRepeatsPerRegion * kNumRegions, 1512);
  // Table 3: fusion is the best of the four.
  ASSERT_EQ(PaperTable3().size(), 4u);
  EXPECT_EQ(PaperTable3().back().model, "face+imu+depth");
  for (const PaperScores& s : PaperTable3()) EXPECT_LE(s.macro_f1, PaperTable3().back().macro_f1) << s.model;
}

}  // namespace
}  // namespace reachcast::study
