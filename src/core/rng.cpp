// Deterministic random streams (rng.h): every stream seeded from the run's seed, its id and a
// path of integers, so that results never depend on the order work is done in.
#include "reachcast/core/rng.h"

#include "reachcast/core/error.h"

namespace reachcast {

std::initializer_list<Stream> AllStreams() {
  static constexpr std::initializer_list<Stream> kAll = {
      Stream::kParticipants,     Stream::kSchedule,         Stream::kImu,    Stream::kDepth,
      Stream::kFaceMesh,         Stream::kFirstFrame,       Stream::kTremor, Stream::kHabits,
      Stream::kSeating,          Stream::kTrialVariability, Stream::kSplit,  Stream::kFolds,
      Stream::kEpochOrder,       Stream::kTorchGenerator,   Stream::kPrefix, Stream::kAugment,
      Stream::kValidationPeople, Stream::kRestart};
  return kAll;
}

std::string_view StreamName(Stream s) {
  switch (s) {
    case Stream::kParticipants: return "participants";
    case Stream::kSchedule: return "schedule";
    case Stream::kImu: return "imu";
    case Stream::kDepth: return "depth";
    case Stream::kFaceMesh: return "face_mesh";
    case Stream::kFirstFrame: return "first_frame";
    case Stream::kTremor: return "tremor";
    case Stream::kHabits: return "habits";
    case Stream::kSeating: return "seating";
    case Stream::kTrialVariability: return "trial_variability";
    case Stream::kSplit: return "split";
    case Stream::kFolds: return "folds";
    case Stream::kEpochOrder: return "epoch_order";
    case Stream::kTorchGenerator: return "torch_generator";
    case Stream::kPrefix: return "prefix";
    case Stream::kAugment: return "augment";
    case Stream::kValidationPeople: return "validation_people";
    case Stream::kRestart: return "restart";
  }
  RC_CHECK(false, "unregistered random stream");
  return {};
}

uint64_t StreamSeed(uint64_t seed, Stream stream, std::initializer_list<uint64_t> path) {
  uint64_t s = DeriveSeed(seed, {static_cast<uint64_t>(stream)});
  for (uint64_t p : path) s = SeedStep(s, p);
  return s;
}

}  // namespace reachcast
