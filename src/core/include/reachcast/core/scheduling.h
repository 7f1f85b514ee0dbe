// How the threads that decide are scheduled. On a busy robot computer (perception, planning
// and ROS beside the predictor) a fair scheduler gives every runnable process its share, so a
// decision of 2 ms that meets a busy core waits for that core's other work, a slice or more
// (docs/realtime.md: p99 2.0 -> 7.0 ms with two busy processes on two cores, one thread).
// Real-time scheduling (SCHED_FIFO) lets the deciding thread take a core the moment its input
// arrives, which is what ROS 2's real-time guides ask of control nodes (with mlockall); a
// negative nice value is the weaker form where SCHED_FIFO is not permitted.
#pragma once

#include <optional>
#include <string>

#include "reachcast/core/enum_names.h"
#include "reachcast/core/error.h"

namespace reachcast {

enum class Scheduling {
  kAuto,      // realtime where permitted, else nice, else normal (and say why)
  kRealtime,  // SCHED_FIFO at SchedulingOptions::priority; refused if not permitted
  kNice,      // SCHED_OTHER at SchedulingOptions::nice; refused if not permitted
  kNormal,    // leave the thread as it is
};
inline constexpr EnumNames<Scheduling, 4> kSchedulingNames{{{Scheduling::kAuto, "auto"},
                                                            {Scheduling::kRealtime, "realtime"},
                                                            {Scheduling::kNice, "nice"},
                                                            {Scheduling::kNormal, "normal"}}};

// The CPUs this process may run on (its affinity mask, which a container's or a job's cpuset
// limits), at least 1: the default of the commands' --threads, as PyTorch and XGBoost default
// to the machine's cores.
int AvailableCores();

std::string SchedulingName(Scheduling s);
std::optional<Scheduling> SchedulingFromName(const std::string& name);  // auto, realtime, nice, normal

struct SchedulingOptions {
  Scheduling policy = Scheduling::kAuto;
  // SCHED_FIFO priority (1..99): 10 stays below the kernel's interrupt threads (50), so the
  // devices that bring the inputs still run first.
  int priority = 10;
  int nice = -10;  // -20..19
  bool IsValid(SettingProblem* error) const;
};

// What a thread got.
struct SchedulingResult {
  Scheduling got = Scheduling::kNormal;
  std::string text;  // one line: what was asked, what was granted, why not (RLIMIT_RTPRIO ...)
  bool realtime() const { return got == Scheduling::kRealtime; }
};

// Applies the options to the calling thread only (threads it starts later inherit them).
// kAuto falls back quietly to what is permitted and says so in text; kRealtime and kNice that
// are not permitted leave the thread as it was, with got = kNormal and the reason in text.
SchedulingResult ApplyScheduling(const SchedulingOptions& o);

// The calling thread's policy now, as text ("SCHED_FIFO 10", "SCHED_OTHER nice -10").
std::string CurrentScheduling();

}  // namespace reachcast
