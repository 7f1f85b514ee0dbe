// The simulator's random streams are core's (reachcast/core/rng.h).
#pragma once

#include "reachcast/core/rng.h"

namespace reachcast::sim {
using reachcast::Rng;
using reachcast::SplitMix64;
using reachcast::Stream;
using reachcast::StreamSeed;
}  // namespace reachcast::sim
