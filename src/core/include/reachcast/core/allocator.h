// Process-wide allocator tuning for tensor work.
#pragma once

#include <string>

namespace reachcast {

// Large tensors (a batch of depth windows is ~100 MB) come and go every training step; by
// default glibc maps each with mmap and unmaps it on free, so every step pays page faults
// on fresh memory (measured on an anytime depth epoch: 8.7 s, mostly system time, against
// 0.5 s with this). Keeps large blocks on the heap for reuse instead. Call once, early.
void KeepLargeAllocationsOnTheHeap();

// Keeps the process's pages in RAM (mlockall), so that a decision never waits on a page the
// kernel took back (memory reclaim such as DAMON's, or swap) and faults in again from disk:
// the likely cause of the rare 50-300 ms decisions seen on a shared VM. Where the locked-
// memory limit (RLIMIT_MEMLOCK) is unlimited or lifted (`ulimit -l unlimited`, CAP_IPC_LOCK),
// the pages mapped later are locked too; under a finite limit only those mapped now, and
// only when they fit (a finite limit with MCL_FUTURE would make later allocations fail).
// Pages are locked as they are touched (MCL_ONFAULT, where the kernel has it), so what is
// locked is what the process uses, not every page LibTorch maps.
// Call it after the model is loaded. Returns one line for the log: what was locked, or why
// nothing was (the limit, the error), which is not an error: the program runs on unlocked.
std::string LockMemory();

// Major page faults (read from disk) of this process so far (getrusage).
long MajorPageFaults();

}  // namespace reachcast
