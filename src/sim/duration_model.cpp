#include "reachcast/sim/duration_model.h"

#include <algorithm>
#include <cmath>

namespace reachcast::sim {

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

DurationModel::DurationModel(double sigma_participant) : sigma_p_(sigma_participant) {
  // Moments of f = exp(sigma_p u), u ~ N(0, 1).
  const double ef = std::exp(0.5 * sigma_p_ * sigma_p_);
  const double ef2 = std::exp(2.0 * sigma_p_ * sigma_p_);
  for (int i = 0; i < kNumRegions; ++i) {
    const RegionTiming& row = PaperTable1()[i];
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
