// What the scheduler did while work ran (cpu_clock.h): the thread's CPU time, the process's
// involuntary switches and the host's steal, read from the kernel, so a slow decision can be explained.
#include "reachcast/core/cpu_clock.h"

#include <sys/resource.h>
#include <unistd.h>

#include <ctime>
#include <fstream>
#include <sstream>
#include <string>

namespace reachcast {

CpuClock ReadCpuClock() {
  CpuClock c;
  timespec ts{};
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) == 0) c.thread_cpu_ns = ts.tv_sec * 1000000000LL + ts.tv_nsec;
  rusage u{};
  if (getrusage(RUSAGE_SELF, &u) == 0) c.involuntary_switches = u.ru_nivcsw;
  return c;
}

double HostStealSeconds() {
  // The first line: "cpu  user nice system idle iowait irq softirq steal guest guest_nice",
  // in clock ticks (USER_HZ).
  std::ifstream stat("/proc/stat");
  std::string line;
  if (!std::getline(stat, line) || line.rfind("cpu ", 0) != 0) return -1;
  std::istringstream in(line.substr(4));
  long long v[8] = {};
  for (long long& x : v) {
    if (!(in >> x)) return -1;
  }
  const long hz = sysconf(_SC_CLK_TCK);
  return hz > 0 ? static_cast<double>(v[7]) / static_cast<double>(hz) : -1;
}

}  // namespace reachcast
