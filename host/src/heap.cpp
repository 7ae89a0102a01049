#include "rams/host/heap.hpp"

#include <malloc.h>

namespace rams::host {

bool keepFreedHeap() {
  // Fixed thresholds also stop glibc's own adjustment of them, which starts from 128 KiB after every restart.
  return mallopt(M_TRIM_THRESHOLD, kHeapTrimThresholdBytes) == 1 &&
         mallopt(M_MMAP_THRESHOLD, kHeapMmapThresholdBytes) == 1;
}

}  // namespace rams::host
