// Process-wide allocator tuning for tensor work.
#pragma once

namespace reachcast {

// Large tensors (a batch of depth windows is ~100 MB) come and go every training step; by
// default glibc maps each with mmap and unmaps it on free, so every step pays page faults
// on fresh memory (measured on an anytime depth epoch: 8.7 s, mostly system time, against
// 0.5 s with this). Keeps large blocks on the heap for reuse instead. Call once, early.
void KeepLargeAllocationsOnTheHeap();

}  // namespace reachcast
