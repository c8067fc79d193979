#pragma once
// The decorator of the test cases that check numbers only and are skipped under the sanitizers
// (their code paths are run there by other cases). It is a run-time precondition, not
// boost::unit_test::enable_if: CTest selects each suite with --run_test=<suite>, and an explicit
// selection enables every test case below it, whatever its default status, so enable_if<false>
// cases ran under the sanitizers anyway (the noise table alone took 314 s there).

#include <boost/test/unit_test.hpp>

#ifndef SINDY_SANITIZED
#define SINDY_SANITIZED 0
#endif

namespace test_util {

inline boost::test_tools::assertion_result NotSanitized(boost::unit_test::test_unit_id) {
  boost::test_tools::assertion_result result(!SINDY_SANITIZED);
  result.message() << "skipped under the sanitizers (it checks numbers only)";
  return result;
}

/// `*test_util::kNotSanitized` on a test case.
inline const auto kNotSanitized = boost::unit_test::precondition(NotSanitized);

}  // namespace test_util
