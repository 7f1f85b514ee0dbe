// The study's facts (docs/study.md): the protocol's numbers, the seeded order of a set's targets,
// and the paper's published results (Table 1, the ANOVA, Table 3). One layer for what the
// simulator is calibrated to, what the analysis and the calibration print beside ours, and
// what a real session (`reachcast protocol`) shows, so none of them takes it from another.
// The nine cells themselves (names, class order, grid) are core's (core/region.h): every
// layer uses them.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "reachcast/core/region.h"
#include "reachcast/core/rng.h"

namespace reachcast::study {

// The protocol (docs/study.md §2).
inline constexpr int kParticipants = 6;
inline constexpr int kSetsPerParticipant = 7;
inline constexpr int kRepeatsPerRegion = 4;  // per set: 36 trials
inline constexpr double kCountdownS = 3.0;   // the countdown before each cue

// The generator of one set's schedule. Its first draws are the set's target order, so a real
// session shows the targets the simulator would for the same seed, participant and set.
Rng SetRng(uint64_t seed, int participant, int set);
// Each region repeats_per_region times, shuffled (Fisher-Yates on our own generator:
// std::shuffle differs between standard libraries).
std::vector<Region> TargetOrder(Rng* rng, int repeats_per_region);

// One row of the paper's Table 1 (reaching time, onset to the start of the retraction), s.
struct RegionTiming {
  int n;
  double mean, median, max, min, sd;
};
// Table 1, in class order.
const std::array<RegionTiming, kNumRegions>& PaperTable1();
// The paper's one-way ANOVA of reaching time across the regions, and the mean of all motions.
struct PaperAnova {
  static constexpr double kF = 19.87;
  static constexpr int kDfBetween = 8, kDfWithin = 1529;
  static constexpr double kAllMean = 1.47;  // seconds
};

// One row of the paper's Table 3 (0.5 s windows, macro-averaged over the 9 classes, one
// class against the rest; "accuracy" is the one-vs-rest accuracy).
struct PaperScores {
  std::string model;  // the comparison's name: face, imu, depth, face+imu+depth
  double macro_f1, precision, recall, ovr_accuracy;
};
// Table 3: face, IMU, depth and their fusion.
const std::vector<PaperScores>& PaperTable3();

}  // namespace reachcast::study
