// Reaching durations per region (duration_model.h), calibrated to the paper's Table 1.
#include "reachcast/sim/duration_model.h"

#include <algorithm>
#include <cmath>

namespace reachcast::sim {

DurationModel::DurationModel(double sigma_participant) : sigma_p_(sigma_participant) {
  // Moments of f = exp(sigma_p u), u ~ N(0, 1).
  const double ef = std::exp(0.5 * sigma_p_ * sigma_p_);
  const double ef2 = std::exp(2.0 * sigma_p_ * sigma_p_);
  for (int i = 0; i < kNumRegions; ++i) {
    const study::RegionTiming& row = study::PaperTable1()[i];
    DurationParams p;
    if (static_cast<Region>(i) == Region::BR) {
      // BR: slow final approach in about 1 trial of 12, adding on average 0.45 s.
      p.tail_p = 0.08;
      p.tail_tau = 0.45;
    }
    const double tail_mean = p.tail_p * p.tail_tau;
    const double tail_var = 2.0 * p.tail_p * p.tail_tau * p.tail_tau - tail_mean * tail_mean;
    const double ex = row.mean / ef;
    const double varx = (row.sd * row.sd + row.mean * row.mean) / ef2 - ex * ex;
    p.shift = 0.8 * row.min;
    const double my = ex - p.shift - tail_mean;
    const double vy = std::max(1e-4, varx - tail_var);
    p.sigma = std::sqrt(std::log(1.0 + vy / (my * my)));
    p.mu = std::log(my) - 0.5 * p.sigma * p.sigma;
    p.lo = 0.9 * row.min;
    p.hi = 1.1 * row.max;
    params_[i] = p;
  }
}

double DurationModel::Sample(Region r, double participant_factor, Rng& rng) const {
  bool tail = false;
  return Sample(r, participant_factor, rng, &tail);
}

double DurationModel::Sample(Region r, double participant_factor, Rng& rng, bool* tail) const {
  const DurationParams& p = params(r);
  double x = p.shift + std::exp(p.mu + p.sigma * rng.Normal());
  *tail = false;
  if (p.tail_p > 0 && rng.Uniform() < p.tail_p) {
    *tail = true;
    x += -p.tail_tau * std::log(1.0 - rng.Uniform());
  }
  return std::clamp(participant_factor * x, p.lo, p.hi);
}

}  // namespace reachcast::sim
