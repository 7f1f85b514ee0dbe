// The simulator's random streams are core's (reachcast/core/rng.h).
#pragma once

#include "reachcast/core/rng.h"

namespace reachcast::sim {
using reachcast::Stream;
using reachcast::StreamSeed;
using reachcast::Rng;
using reachcast::SplitMix64;
}  // namespace reachcast::sim
