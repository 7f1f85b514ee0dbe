// Reaching durations (onset to the start of the retraction) per region, calibrated to the
// paper's Table 1 (docs/study.md §4; study::PaperTable1 in study/facts.h). See docs/simulator.md "Reaching durations".
//
// D = f_p * (shift_r + Y + T), where
//   f_p     = exp(sigma_p * u_p): the participant's speed habit; u_p is standard normal, centred
//             and scaled over the cohort so that a cohort is neither faster nor slower than the
//             table (six people cannot be a random sample of the population's speed);
//   shift_r = 0.8 * min_r: the fastest physiologically possible reach to that cell;
//   Y       ~ lognormal, the trial-to-trial variability (right-skewed, as reaction-limited
//             movement times are);
//   T       = slow final approach without a full stop: with probability p_tail an exponential
//             extra time (only BR, whose table row has the long tail).
// Y's two parameters are solved so that E[D] and SD[D] equal the table's mean and SD; D is
// then bounded to [0.9 min_r, 1.1 max_r].
#pragma once

#include <array>

#include "reachcast/core/region.h"
#include "reachcast/sim/rng.h"
#include "reachcast/study/facts.h"

namespace reachcast::sim {

struct DurationParams {
  double shift = 0;
  double mu = 0, sigma = 0;  // of the lognormal Y
  double tail_p = 0, tail_tau = 0;
  double lo = 0, hi = 0;
};

class DurationModel {
 public:
  // sigma_participant: SD of log speed between people.
  explicit DurationModel(double sigma_participant = 0.06);
  const DurationParams& params(Region r) const { return params_[RegionIndex(r)]; }
  double sigma_participant() const { return sigma_p_; }
  // One trial's duration in seconds for a participant with speed factor f_p.
  double Sample(Region r, double participant_factor, Rng& rng) const;
  // Whether the sampled trial had a slow final approach is returned through *tail.
  double Sample(Region r, double participant_factor, Rng& rng, bool* tail) const;

 private:
  double sigma_p_;
  std::array<DurationParams, kNumRegions> params_;
};

}  // namespace reachcast::sim
