// Every input that once crashed a fuzz target (tests/fuzz/crashes/) is replayed through all three
// readers: each must return or throw its documented exception, never crash.
#include <boost/test/unit_test.hpp>
#include <filesystem>

#include "sysid/csv.hpp"
#include "sysid/expression.hpp"
#include "sysid/model.hpp"
#include "test_util.hpp"

BOOST_AUTO_TEST_SUITE(fuzz_regressions)

BOOST_AUTO_TEST_CASE(past_crashes_are_handled) {
  const std::filesystem::path dir = std::filesystem::path(SINDY_SOURCE_DIR) / "tests/fuzz/crashes";
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const std::string text = test_util::ReadText(entry.path());
    BOOST_TEST_CONTEXT(entry.path().filename().string()) {
      try {
        sysid::ParseCsv(text, "crash.csv");
      } catch (const std::runtime_error&) {
      }
      try {
        sysid::Expression::Parse(text);
      } catch (const std::invalid_argument&) {
      }
      BOOST_CHECK_THROW(sysid::SparseModel::FromJson(text, "crash.json"), std::runtime_error);
    }
    ++count;
  }
  BOOST_TEST(count >= 1);
}

BOOST_AUTO_TEST_SUITE_END()
