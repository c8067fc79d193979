#pragma once
// The decorator of the test cases that check numbers only and are skipped under the sanitizers
// (their code paths are run there by other cases). It is a run-time precondition, not
// boost::unit_test::enable_if: CTest selects each suite with --run_test=<suite>, and an explicit
// selection enables every test case below it, whatever its default status, so enable_if<false>
// cases ran under the sanitizers anyway (the noise table alone took 314 s there).

#include <boost/test/unit_test.hpp>

// apps_tests gets SINDY_SANITIZED from CMake; every test executable also sees GCC's and clang's
// own marker of an AddressSanitizer build.
#ifndef SINDY_SANITIZED
#define SINDY_SANITIZED 0
#endif
#if defined(__SANITIZE_ADDRESS__)
#define SINDY_UNDER_SANITIZERS 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SINDY_UNDER_SANITIZERS 1
#endif
#endif
#ifndef SINDY_UNDER_SANITIZERS
#define SINDY_UNDER_SANITIZERS SINDY_SANITIZED
#endif

namespace test_util {

inline boost::test_tools::assertion_result NotSanitized(boost::unit_test::test_unit_id) {
  boost::test_tools::assertion_result result(!SINDY_UNDER_SANITIZERS);
  result.message() << "skipped under the sanitizers (it checks numbers only)";
  return result;
}

/// `*test_util::kNotSanitized` on a test case.
inline const auto kNotSanitized = boost::unit_test::precondition(NotSanitized);

}  // namespace test_util
