// Tuning glibc's allocator for tensor work (allocator.h): large blocks kept on the heap instead
// of mmapped and returned at every free, which costs each training step its page faults.
#include "reachcast/core/allocator.h"

#include <malloc.h>
#include <sys/mman.h>
#include <sys/resource.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <string>

namespace reachcast {

void KeepLargeAllocationsOnTheHeap() {
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

namespace {
// Whether the process holds CAP_IPC_LOCK (bit 14 of /proc/self/status's CapEff), which lifts
// the locked-memory limit.
bool CanLockWithoutLimit() {
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);) {
    if (line.rfind("CapEff:", 0) == 0) {
      try {
        return (std::stoull(line.substr(7), nullptr, 16) >> 14) & 1ULL;
      } catch (const std::exception&) {
        return false;
      }
    }
  }
  return false;
}
}  // namespace

std::string LockMemory() {
  rlimit limit{};
  if (getrlimit(RLIMIT_MEMLOCK, &limit) != 0)
    return std::string("memory not locked: getrlimit: ") + std::strerror(errno);
  const bool unlimited = limit.rlim_cur == RLIM_INFINITY || CanLockWithoutLimit();
  // MCL_ONFAULT: a page is locked once it is touched, not when it is mapped. LibTorch maps
  // about a gigabyte of code and data the node never runs; locking all of it made the node's
  // resident memory 1 GiB, where locking what it touches keeps what decisions use.
  int flags = (unlimited ? (MCL_CURRENT | MCL_FUTURE) : MCL_CURRENT) | MCL_ONFAULT;
  bool on_fault = true;
  int rc = mlockall(flags);
  if (rc != 0 && errno == EINVAL) {  // a kernel before 4.4: no MCL_ONFAULT
    flags &= ~MCL_ONFAULT;
    on_fault = false;
    rc = mlockall(flags);
  }
  if (rc != 0) {
    const int err = errno;
    const std::string lim =
        limit.rlim_cur == RLIM_INFINITY ? "unlimited" : std::to_string(limit.rlim_cur / 1024) + " KiB";
    return "memory not locked (mlockall: " + std::string(std::strerror(err)) + "; RLIMIT_MEMLOCK " + lim +
           "): a page the kernel reclaims can delay a decision; `ulimit -l unlimited` or CAP_IPC_LOCK allows it";
  }
  const std::string how = on_fault ? "each page once touched" : "every mapped page";
  return unlimited ? "memory locked (mlockall: " + how + ", now and later)"
                   : "memory locked (mlockall: " + how +
                         " of those mapped now; RLIMIT_MEMLOCK is finite, later ones "
                         "are not)";
}

long MajorPageFaults() {
  rusage u{};
  return getrusage(RUSAGE_SELF, &u) == 0 ? u.ru_majflt : -1;
}

}  // namespace reachcast
