// The threads that run a decision: the calling thread and LibTorch's intra-op team (the OpenMP
// threads at::parallel_for and BLAS use), scheduled together (core/scheduling.h), since a
// decision split over two threads waits for the slower of the two.
#pragma once

#include <functional>
#include <string>

#include "reachcast/core/scheduling.h"

namespace reachcast::model {

// Runs f once on each thread of the intra-op team (at::get_num_threads(), the calling thread
// among them), at the same time.
void OnEveryIntraOpThread(const std::function<void()>& f);

// The scheduling applied to the calling thread and to every other thread of the intra-op
// team; the result is the calling thread's, with the team's in its text where they differ.
SchedulingResult ScheduleDecisionThreads(const SchedulingOptions& o);

// The deciding threads of replay and the live nodes: `threads` LibTorch threads (0, auto: two
// where the machine has them and real-time scheduling is granted, else one), scheduled as
// asked; returns the count in effect, and in *text what the scheduling got.
int StartDecisionThreads(int threads, const SchedulingOptions& o, std::string* text);

}  // namespace reachcast::model
