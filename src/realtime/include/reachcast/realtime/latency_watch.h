// Whether the host is stretching decisions, for a live node's diagnostics: a decision whose
// wall time is well above its deciding thread's CPU time, with the process preempted in
// between, spent the difference waiting for a core (another process, the hypervisor), not in
// its own work (docs/realtime.md, "Where a slow decision's time went").
#pragma once

#include <string>

#include "reachcast/realtime/predictor.h"

namespace reachcast::realtime {

class LatencyWatch {
 public:
  // Stretched: preempted, and off the CPU for more than half its CPU time and 0.5 ms.
  static bool Stretched(const Decision& d);

  void Add(const Decision& d);

  // What the decisions since the last Take did.
  struct Period {
    long decisions = 0, stretched = 0;
    double max_total_ms = 0, max_cpu_ms = 0;  // of the slowest decision (by total_ms)
    long preemptions = 0;                     // over all its decisions
  };
  Period Take();
  // One line for a period with stretched decisions: "decisions stretched by the host: 2 of 9
  // (slowest 7.1 ms for 2.0 ms of CPU, 5 preemptions)".
  static std::string Describe(const Period& p);

  long decisions() const { return decisions_; }
  long stretched() const { return stretched_; }

 private:
  Period period_;
  long decisions_ = 0, stretched_ = 0;
};

}  // namespace reachcast::realtime
