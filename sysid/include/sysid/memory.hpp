#pragma once
// The process's heap policy for programs that allocate a few large arrays (tables, trajectories,
// regression data, network batches) and free and remake them.

namespace sysid {

/// What TuneHeapForLargeArrays did, for benchmarks and tests.
struct HeapPolicy {
  /// glibc took the thresholds (false under another allocator, e.g. a sanitizer's).
  bool thresholds_set = false;
  /// Bytes of heap reserved with transparent huge pages requested (madvise MADV_HUGEPAGE); 0 when
  /// the kernel or the allocator did not allow it.
  long huge_page_bytes = 0;
};

/// Sets the process-wide heap policy once (later calls return the first result):
/// - blocks up to 32 MiB (glibc's maximum) come from the heap instead of a mapping of their own,
///   and up to 512 MiB of freed heap is kept: the next large array reuses pages already touched
///   instead of faulting in fresh ones. On the virtual machines the benchmarks run on, the first
///   touch of a page costs more than parsing the CSV that fills it; Eigen's matrix product also
///   frees and remakes its packing buffers on every call (bench_rl's SAC update is several times
///   slower without this).
/// - 128 MiB of heap address space is reserved at once and marked for transparent huge pages, so
///   that a first touch maps 2 MiB instead of 4 KiB. This is address
///   space, not memory: pages are resident only once used.
/// Linux with glibc only; elsewhere (and under sanitizers) it does nothing. The memory kept is
/// returned when the process ends, so it suits programs (the `sindy` command, benchmarks). A
/// training run (rl::TrainingRun::Run) sets it too, also inside Python (`sindy.train`), where it
/// holds for the rest of the interpreter's life, as that function's documentation says.
HeapPolicy TuneHeapForLargeArrays();

}  // namespace sysid
