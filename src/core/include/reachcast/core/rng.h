// Deterministic random streams (simulator, splits, training). Nothing random is global: every stream is
// derived from the study seed and a path of integers (participant, set, stream id), so that
// the same seed gives the same bytes whatever the number of threads.
#pragma once

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <random>

namespace reachcast {

inline uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

inline uint64_t DeriveSeed(uint64_t seed, std::initializer_list<uint64_t> path) {
  uint64_t s = SplitMix64(seed);
  for (uint64_t p : path) s = SplitMix64(s ^ SplitMix64(p + 0x632BE59BD9B4E019ULL));
  return s;
}

class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}
  double Uniform(double lo = 0.0, double hi = 1.0) { return lo + (hi - lo) * Unit(); }
  // Box-Muller on our own uniforms: identical across standard libraries.
  double Normal(double mean = 0.0, double sd = 1.0) {
    if (has_spare_) {
      has_spare_ = false;
      return mean + sd * spare_;
    }
    double u1 = Unit(), u2 = Unit();
    if (u1 < 1e-300) u1 = 1e-300;
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * M_PI * u2);
    has_spare_ = true;
    return mean + sd * r * std::cos(2.0 * M_PI * u2);
  }
  double TruncatedNormal(double mean, double sd, double lo, double hi) {
    for (int i = 0; i < 64; ++i) {
      double v = Normal(mean, sd);
      if (v >= lo && v <= hi) return v;
    }
    return std::min(hi, std::max(lo, mean));
  }
  uint64_t Bits() { return engine_(); }
  // Uniform integer in [0, n).
  uint64_t Below(uint64_t n) { return static_cast<uint64_t>(Unit() * static_cast<double>(n)) % n; }

 private:
  double Unit() { return static_cast<double>(engine_() >> 11) * (1.0 / 9007199254740992.0); }
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0;
};

}  // namespace reachcast
