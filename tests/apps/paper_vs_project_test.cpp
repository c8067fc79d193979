// docs/paper-vs-project.md: its per-env table is the protocol table the code reads
// (envs::Protocol), cell by cell, and the MBPO parameter count it quotes is the ensemble's.
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "envs/protocol.hpp"
#include "rl/gaussian_ensemble.hpp"
#include "rl/sweep.hpp"
#include "test_util.hpp"

namespace {

std::string Shortest(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

}  // namespace

BOOST_AUTO_TEST_SUITE(paper_vs_project)

BOOST_AUTO_TEST_CASE(the_per_env_table_is_the_protocol_table) {
  const std::string doc =
      test_util::ReadText(std::filesystem::path(SINDY_DOCS_DIR) / "paper-vs-project.md");
  int rows = 0;
  std::istringstream in(doc);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("| ", 0) != 0) continue;
    const std::vector<std::string> cells = test_util::TableCells(line);
    const envs::EnvProtocol* protocol = envs::FindProtocol(cells[0]);
    if (protocol == nullptr) continue;  // the header
    BOOST_TEST_CONTEXT(protocol->env_id) {
      ++rows;
      BOOST_TEST_REQUIRE(cells.size() >= 9u);
      BOOST_TEST(cells[1] == protocol->library_spec);
      BOOST_TEST(cells[2] == std::to_string(protocol->paper_parameters) + " / " +
                                 std::to_string(protocol->paper_nonzero));
      BOOST_TEST(cells[4] == std::to_string(protocol->rollout_steps));
      std::string validate = protocol->validation_exploration;
      if (!protocol->validation_fallback_exploration.empty()) {
        validate += " (then " + protocol->validation_fallback_exploration + ")";
      }
      BOOST_TEST(cells[5] == validate);
      BOOST_TEST(cells[6] == protocol->training_exploration);
      BOOST_TEST(cells[7] == Shortest(protocol->region_margin));
      BOOST_TEST(cells[8] == Shortest(protocol->comparison_threshold));
    }
  }
  BOOST_TEST(rows == static_cast<int>(envs::Protocols().size()));
  // The MBPO ensemble it quotes: Pendulum's 3 observations and 1 action in, Δobservation and
  // reward out, MBPO's defaults.
  const rl::GaussianEnsemble pendulum(3 + 1, 3 + 1, rl::GaussianEnsembleOptions{});
  BOOST_TEST(pendulum.num_parameters() == 862464);
  BOOST_TEST(test_util::Contains(doc, "862,464"));
}

// The numbers the table of points repeats from elsewhere are those of their sources: the gate's
// share of Pendulum's real steps from the shipped runs (docs/results/rl-runs), and the gated
// fits' errors from the README's validate table (which apps.validate checks against the code).
BOOST_AUTO_TEST_CASE(the_points_quote_their_sources) {
  const std::string doc =
      test_util::ReadText(std::filesystem::path(SINDY_DOCS_DIR) / "paper-vs-project.md");
  const rl::SweepAggregate aggregate =
      rl::AggregateSweep(std::filesystem::path(SINDY_DOCS_DIR) / "results" / "rl-runs");
  const rl::SweepGroup& dyna = aggregate.envs.at("Pendulum-v1").agents.at("dyna-sindy");
  const auto grouped = [](double value) {
    std::string digits = std::to_string(std::lround(value));
    for (int at = static_cast<int>(digits.size()) - 3; at > 0; at -= 3) digits.insert(at, ",");
    return digits;
  };
  BOOST_TEST(test_util::Contains(doc, grouped(dyna.gate_real_steps.mean) + " of Pendulum's " +
                                          grouped(dyna.real_steps_to_threshold.mean) +
                                          " real steps"));
  const std::string readme =
      test_util::ReadText(std::filesystem::path(SINDY_SOURCE_DIR) / "README.md");
  const auto gated_error = [&](const std::string& row_start) {
    const std::size_t row = readme.find("\n| " + row_start);
    BOOST_TEST_REQUIRE(row != std::string::npos, row_start);
    const std::string line = readme.substr(row + 1, readme.find('\n', row + 1) - row - 1);
    const std::size_t at = line.find("exact support, max error ");
    BOOST_TEST_REQUIRE(at != std::string::npos, line);
    const std::size_t from = at + 25;
    return line.substr(from, line.find(',', from) - from);
  };
  BOOST_TEST(test_util::Contains(doc, "Pendulum's error " + gated_error("Pendulum-v1, R = ") +
                                          ", MountainCar's " +
                                          gated_error("MountainCarContinuous-v0, R = ")));
}

BOOST_AUTO_TEST_SUITE_END()
