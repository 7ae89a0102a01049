// How a long-running service process uses the C heap (glibc malloc).
#pragma once

namespace rams::host {

/// Keeps freed heap memory for reuse instead of giving it back to the kernel at every free. A service frees and
/// allocates the same few MiB per message (JSON text, SQLite's statement and sorter memory); glibc trims the top
/// of the heap whenever 128 KiB are free there, and every page given back is faulted in again by the next
/// message. On a virtual machine that reports freed pages to its host that halves a server's ingest rate
/// (bench/server/README.md). Process-wide; call once at start. Returns false when the allocator refused.
bool keepFreedHeap();

/// What keepFreedHeap() sets: free memory the heap may keep at its top, and the size from which an allocation
/// gets pages of its own (a 1 MiB protocol message then comes from the heap like any other).
inline constexpr int kHeapTrimThresholdBytes = 16 << 20;
inline constexpr int kHeapMmapThresholdBytes = 4 << 20;

}  // namespace rams::host
