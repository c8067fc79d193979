// Tests for sysid/memory.hpp: the heap policy is applied once and large arrays still behave.

#include "sysid/memory.hpp"

#include <boost/test/unit_test.hpp>
#include <cstdlib>
#include <cstring>
#include <vector>

BOOST_AUTO_TEST_SUITE(memory)

BOOST_AUTO_TEST_CASE(the_policy_is_applied_once_and_large_blocks_work_after_it) {
  const sysid::HeapPolicy first = sysid::TuneHeapForLargeArrays();
  const sysid::HeapPolicy second = sysid::TuneHeapForLargeArrays();
  BOOST_TEST(first.thresholds_set == second.thresholds_set);
  BOOST_TEST(first.huge_page_bytes == second.huge_page_bytes);
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
  BOOST_TEST(first.thresholds_set);  // glibc takes both thresholds
#endif
  // The reservation is at most the 128 MiB asked for, in whole huge pages.
  BOOST_TEST(first.huge_page_bytes >= 0);
  BOOST_TEST(first.huge_page_bytes <= 128L << 20);
  BOOST_TEST(first.huge_page_bytes % (2L << 20) == 0);
  // Blocks below and above the 32 MiB threshold, freed and made again, hold what is written.
  for (int round = 0; round < 3; ++round) {
    for (const std::size_t bytes : {std::size_t{1} << 20, std::size_t{40} << 20}) {
      std::vector<unsigned char> block(bytes);
      std::memset(block.data(), round + 1, bytes);
      BOOST_TEST(block.front() == round + 1);
      BOOST_TEST(block.back() == round + 1);
    }
  }
}

BOOST_AUTO_TEST_SUITE_END()
