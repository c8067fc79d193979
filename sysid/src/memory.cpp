#include "sysid/memory.hpp"

#include <cstdint>
#include <cstdlib>  // defines __GLIBC__ under glibc

#if defined(__GLIBC__) && defined(__linux__)
#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>
#endif

namespace sysid {
namespace {

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#else
constexpr bool kSanitized = false;
#endif

HeapPolicy Apply() {
  HeapPolicy policy;
#if defined(__GLIBC__) && defined(__linux__)
  if (kSanitized) return policy;
  constexpr int kMmapThreshold = 32 << 20;    // glibc refuses more on 64-bit
  constexpr int kTrimThreshold = 512 << 20;
  constexpr int kReserve = 128 << 20;
  constexpr std::uintptr_t kHugePage = std::uintptr_t{2} << 20;
  policy.thresholds_set = mallopt(M_MMAP_THRESHOLD, kMmapThreshold) == 1 &&
                          mallopt(M_TRIM_THRESHOLD, kTrimThreshold) == 1;
  if (!policy.thresholds_set) return policy;
  // Grow the heap by kReserve in one step (the top pad), mark the new part for huge pages, and
  // keep it (the trim threshold is above it). A failed growth (a data-size limit) leaves the
  // block elsewhere, past the break, and nothing is marked.
  if (mallopt(M_TOP_PAD, kReserve) == 1) {
    void* block = std::malloc(std::size_t{1} << 20);
    // Whole huge pages only: the 2 MiB-aligned part of the new heap.
    const auto end = reinterpret_cast<std::uintptr_t>(sbrk(0)) & ~(kHugePage - 1);
    const auto begin = (reinterpret_cast<std::uintptr_t>(block) + kHugePage - 1) & ~(kHugePage - 1);
    if (block != nullptr && end > begin + kHugePage &&
        madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE) == 0) {
      policy.huge_page_bytes = static_cast<long>(end - begin);
    }
    std::free(block);
    mallopt(M_TOP_PAD, 128 << 10);  // glibc's default again for later growth
  }
#endif
  return policy;
}

}  // namespace

HeapPolicy TuneHeapForLargeArrays() {
  static const HeapPolicy policy = Apply();
  return policy;
}

}  // namespace sysid
