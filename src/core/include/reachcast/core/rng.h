// Deterministic random streams (simulator, splits, training). Nothing random is global: every
// stream is one of the registry below (Stream), derived from the study's or the run's seed,
// the stream's id and a path of integers (participant, set, epoch) by StreamSeed, so that the
// same seed gives the same bytes whatever the number of threads.
#pragma once

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <random>
#include <string_view>

namespace reachcast {

inline uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

// One step down a seed's path: the seed after the path entry p.
inline uint64_t SeedStep(uint64_t s, uint64_t p) { return SplitMix64(s ^ SplitMix64(p + 0x632BE59BD9B4E019ULL)); }

inline uint64_t DeriveSeed(uint64_t seed, std::initializer_list<uint64_t> path) {
  uint64_t s = SplitMix64(seed);
  for (uint64_t p : path) s = SeedStep(s, p);
  return s;
}

// The registry of named random streams: every stream in the project is one of these, derived
// from the study's (or the run's) seed and the stream's id, then a path (participant, set,
// epoch). The ids are fixed forever: a stream keeps its id so that a seed gives the same
// study and the same training in every version; a new stream takes a new id.
enum class Stream : uint64_t {
  // The simulator (the study seed).
  kParticipants = 1,       // body measures and habits of each participant
  kSchedule = 2,           // a set's target order and trial timing (shared with `protocol`)
  kImu = 3,                // IMU noise, bias and drift of a set
  kDepth = 4,              // depth noise and invalid pixels of a set
  kFaceMesh = 5,           // face-mesh jitter and dropouts of a set
  kFirstFrame = 6,         // the phase of a set's first camera frame
  kTremor = 7,             // physiological tremor phase of a set
  kHabits = 8,             // the paper difficulty's per-participant habits
  kSeating = 9,            // the paper difficulty's per-set seating
  kTrialVariability = 10,  // the paper difficulty's per-trial draws
  // The dataset and training (the run's seed).
  kSplit = 11,             // the paper's test split
  kFolds = 21,             // the stratified cross-validation folds
  kEpochOrder = 31,        // the order of the training motions, epoch after epoch
  kTorchGenerator = 41,    // LibTorch's generator, reseeded each epoch (dropout)
  kPrefix = 51,            // the anytime training's prefix lengths, per epoch
  kAugment = 61,           // augmentation, per epoch
  kValidationPeople = 71,  // which people validate under --validation participants
  kRestart = 81,           // a new initialisation after a fit stayed on the initial plateau
};

// "participants", "schedule", ...: the name a manifest or a log uses for a stream.
std::string_view StreamName(Stream s);
// Every registered stream, in id order.
std::initializer_list<Stream> AllStreams();

// The seed of a stream: DeriveSeed(seed, {id, path...}).
uint64_t StreamSeed(uint64_t seed, Stream stream, std::initializer_list<uint64_t> path = {});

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
