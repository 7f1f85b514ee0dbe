// The study's facts (facts.h): the protocol's numbers, the seeded target order, and the paper's
// published results.
#include "reachcast/study/facts.h"

namespace reachcast::study {

Rng SetRng(uint64_t seed, int participant, int set) {
  return Rng(StreamSeed(seed, Stream::kSchedule, {static_cast<uint64_t>(participant), static_cast<uint64_t>(set)}));
}

std::vector<Region> TargetOrder(Rng* rng, int repeats_per_region) {
  std::vector<Region> order;
  for (int k = 0; k < repeats_per_region; ++k) {
    for (Region r : AllRegions()) order.push_back(r);
  }
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng->Below(i)]);
  return order;
}

const std::array<RegionTiming, kNumRegions>& PaperTable1() {
  static const std::array<RegionTiming, kNumRegions> t = {{
      {173, 1.56, 1.56, 2.20, 1.10, 0.230},   // TL
      {169, 1.56, 1.50, 2.28, 0.969, 0.295},  // TC
      {171, 1.58, 1.56, 2.43, 1.07, 0.267},   // TR
      {174, 1.45, 1.46, 2.77, 1.00, 0.260},   // CL
      {172, 1.42, 1.37, 2.10, 0.900, 0.242},  // C
      {170, 1.48, 1.47, 2.38, 0.902, 0.289},  // CR
      {171, 1.44, 1.45, 1.97, 0.883, 0.219},  // BL
      {170, 1.33, 1.33, 1.93, 0.868, 0.227},  // BC
      {170, 1.37, 1.35, 2.57, 0.732, 0.285},  // BR
  }};
  return t;
}

const std::vector<PaperScores>& PaperTable3() {
  // Takase & Yamazaki, Table 3 (as quoted in the calibration issue): macro-F1, precision,
  // recall, one-vs-rest accuracy.
  static const std::vector<PaperScores> t = {{"face", 0.59, 0.60, 0.59, 0.91},
                                             {"imu", 0.66, 0.66, 0.68, 0.93},
                                             {"depth", 0.64, 0.65, 0.64, 0.92},
                                             {"face+imu+depth", 0.69, 0.69, 0.69, 0.93}};
  return t;
}

}  // namespace reachcast::study
