// The live nodes' view of decision latency against CPU time (latency_watch.h): one small class
// that both nodes' diagnostics read, so that ROS 1 and ROS 2 report the host the same way.
#include "reachcast/realtime/latency_watch.h"

#include <cstdio>

namespace reachcast::realtime {

bool LatencyWatch::Stretched(const Decision& d) {
  const double off_cpu = d.total_ms - d.cpu_ms;
  return d.preemptions > 0 && off_cpu > 0.5 && off_cpu > 0.5 * d.cpu_ms;
}

void LatencyWatch::Add(const Decision& d) {
  ++decisions_;
  ++period_.decisions;
  period_.preemptions += d.preemptions;
  if (d.total_ms > period_.max_total_ms) {
    period_.max_total_ms = d.total_ms;
    period_.max_cpu_ms = d.cpu_ms;
  }
  if (Stretched(d)) {
    ++stretched_;
    ++period_.stretched;
  }
}

LatencyWatch::Period LatencyWatch::Take() {
  const Period p = period_;
  period_ = Period{};
  return p;
}

std::string LatencyWatch::Describe(const Period& p) {
  char b[192];
  std::snprintf(b, sizeof(b),
                "decisions stretched by the host: %ld of %ld (slowest %.1f ms for %.1f ms of CPU, %ld preemptions)",
                p.stretched, p.decisions, p.max_total_ms, p.max_cpu_ms, p.preemptions);
  return b;
}

}  // namespace reachcast::realtime
