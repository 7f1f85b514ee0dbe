// Real-time and nice scheduling of the calling thread (scheduling.h), with the reason when the
// system does not permit it: a file of its own because it is the one place that talks to the
// scheduler, for replay, both nodes and their worker threads.
#include "reachcast/core/scheduling.h"

#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace reachcast {

namespace {

pid_t ThreadId() { return static_cast<pid_t>(syscall(SYS_gettid)); }

std::string Limit(int resource) {
  rlimit l{};
  if (getrlimit(resource, &l) != 0) return "unknown";
  return l.rlim_cur == RLIM_INFINITY ? "unlimited" : std::to_string(l.rlim_cur);
}

// SCHED_FIFO for the calling thread; "" or why not.
std::string TryRealtime(int priority) {
  sched_param p{};
  p.sched_priority = priority;
  const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p);
  if (err == 0) return "";
  return std::string("SCHED_FIFO ") + std::to_string(priority) + " not permitted (" + std::strerror(err) +
         "; RLIMIT_RTPRIO " + Limit(RLIMIT_RTPRIO) + ")";
}

// A nice value for the calling thread (Linux: per thread); "" or why not.
std::string TryNice(int nice) {
  if (setpriority(PRIO_PROCESS, static_cast<id_t>(ThreadId()), nice) == 0) return "";
  const int err = errno;
  return "nice " + std::to_string(nice) + " not permitted (" + std::strerror(err) + "; RLIMIT_NICE " +
         Limit(RLIMIT_NICE) + ")";
}

}  // namespace

std::string SchedulingName(Scheduling s) { return std::string(NameOf(kSchedulingNames, s)); }

std::optional<Scheduling> SchedulingFromName(const std::string& name) { return FindName(kSchedulingNames, name); }

bool SchedulingOptions::IsValid(SettingProblem* error) const {
  if (priority < 1 || priority > 99) {
    *error = {"priority", std::to_string(priority), "SCHED_FIFO priorities are 1..99"};
    return false;
  }
  if (nice < -20 || nice > 19) {
    *error = {"nice", std::to_string(nice), "nice values are -20..19"};
    return false;
  }
  return true;
}

std::string CurrentScheduling() {
  int policy = 0;
  sched_param p{};
  if (pthread_getschedparam(pthread_self(), &policy, &p) != 0) return "unknown";
  if (policy == SCHED_FIFO || policy == SCHED_RR) {
    return std::string(policy == SCHED_FIFO ? "SCHED_FIFO " : "SCHED_RR ") + std::to_string(p.sched_priority);
  }
  errno = 0;
  const int nice = getpriority(PRIO_PROCESS, static_cast<id_t>(ThreadId()));
  return "SCHED_OTHER nice " + std::to_string(errno ? 0 : nice);
}

SchedulingResult ApplyScheduling(const SchedulingOptions& o) {
  SchedulingResult r;
  if (o.policy == Scheduling::kNormal) {
    r.text = "scheduling left as it is (" + CurrentScheduling() + ")";
    return r;
  }
  std::string why;
  if (o.policy == Scheduling::kAuto || o.policy == Scheduling::kRealtime) {
    why = TryRealtime(o.priority);
    if (why.empty()) {
      r.got = Scheduling::kRealtime;
      r.text = "real-time scheduling (" + CurrentScheduling() + ")";
      return r;
    }
    if (o.policy == Scheduling::kRealtime) {
      r.text = "scheduling normal: " + why +
               "; a robot computer grants it in /etc/security/limits.conf (rtprio) or "
               "with CAP_SYS_NICE";
      return r;
    }
  }
  const std::string nice_why = TryNice(o.nice);
  if (nice_why.empty()) {
    r.got = Scheduling::kNice;
    r.text = "scheduling " + CurrentScheduling() + (why.empty() ? "" : " (" + why + ")");
    return r;
  }
  r.text = "scheduling normal: " + (why.empty() ? "" : why + ", ") + nice_why +
           "; decisions share a busy core with other processes (limits.conf rtprio or nice, or CAP_SYS_NICE, allows "
           "more)";
  return r;
}

int AvailableCores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof(set), &set) == 0) return std::max(1, CPU_COUNT(&set));
  const long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n > 0 ? static_cast<int>(n) : 1;
}

}  // namespace reachcast
