#include "reachcast/core/allocator.h"

#include <malloc.h>

namespace reachcast {

void KeepLargeAllocationsOnTheHeap() {
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

}  // namespace reachcast
