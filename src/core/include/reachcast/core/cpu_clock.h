// What the scheduler did while a piece of work ran: the calling thread's own CPU time, the
// process's involuntary context switches, and the host's steal time. A latency far above its
// CPU time, with switches or steal in the span, was spent off the CPU (the thread was
// descheduled: another process, the hypervisor), not in the work itself.
#pragma once

namespace reachcast {

struct CpuClock {
  long long thread_cpu_ns = 0;    // CLOCK_THREAD_CPUTIME_ID of the calling thread
  long involuntary_switches = 0;  // getrusage(RUSAGE_SELF): every thread of the process
};

// Both counters now (a clock_gettime and a getrusage: about a microsecond together).
CpuClock ReadCpuClock();

// The time the hypervisor ran other guests while this machine's CPUs wanted to run, summed
// over all CPUs, since boot (/proc/stat's steal column, in seconds); -1 where it cannot be
// read (not Linux, no /proc).
double HostStealSeconds();

}  // namespace reachcast
