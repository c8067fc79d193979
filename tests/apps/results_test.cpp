// The RL results shipped with the project (docs/results/rl-runs: each run's summary.json,
// learning_curve.csv and config.json, as `sindy train` wrote them) are the source of the
// README's RL table and of docs/results/rl_sweep.md: both must be what the sweep aggregation
// computes from them today (scripts/results --quick rewrites them), so that neither can go stale.
#include <boost/test/unit_test.hpp>
#include <filesystem>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "rl/sweep.hpp"
#include "readme_util.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kResults = fs::path(SINDY_DOCS_DIR) / "results";

// The lines of `text` that are table rows ("|...").
std::vector<std::string> TableLines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("|", 0) == 0) lines.push_back(line);
  }
  return lines;
}

// The README's lines between "<!-- NAME -->" and "<!-- /NAME -->".
std::vector<std::string> ReadmeBlock(const std::string& name) {
  std::istringstream in(test_util::ReadText(fs::path(SINDY_SOURCE_DIR) / "README.md"));
  std::vector<std::string> lines;
  bool inside = false;
  for (std::string line; std::getline(in, line);) {
    if (line == "<!-- " + name + " -->") {
      inside = true;
    } else if (line == "<!-- /" + name + " -->") {
      break;
    } else if (inside) {
      lines.push_back(line);
    }
  }
  return lines;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(results)

BOOST_AUTO_TEST_CASE(rl_table_and_summary_are_the_aggregate_of_the_shipped_runs) {
  const rl::SweepAggregate aggregate = rl::AggregateSweep(kResults / "rl-runs");
  BOOST_TEST_REQUIRE(aggregate.envs.size() == 4u);
  std::set<std::string> plotted;
  for (const auto& [name, env] : aggregate.envs) {
    if (fs::exists(kResults / (name + ".png"))) plotted.insert(name);
    // Every shipped run finished (scripts/results ships no other), so no path is printed.
    for (const auto& [agent, group] : env.agents) BOOST_TEST(group.not_finished.empty());
  }
  const std::string summary = rl::SweepSummaryMarkdown(aggregate, plotted);
  BOOST_TEST(test_util::ReadText(kResults / "rl_sweep.md") == summary,
             "docs/results/rl_sweep.md is not the aggregate of docs/results/rl-runs: run "
             "scripts/results --quick");
  const std::vector<std::string> overview = TableLines(rl::SweepOverviewMarkdown(aggregate));
  const std::vector<std::string> readme = ReadmeBlock("rl-table");
  BOOST_TEST_REQUIRE(overview.size() == 6u);  // header, separator, four envs
  BOOST_TEST(readme == overview, boost::test_tools::per_element());
}

// The README says which dyna-sindy runs do not end at the threshold at the protocol's run
// lengths (envs::EnvProtocol::dyna_steps), from the shipped runs: their env, seed and final
// return.
BOOST_AUTO_TEST_CASE(readme_names_the_dyna_sindy_runs_that_do_not_end_solved) {
  const rl::SweepAggregate aggregate = rl::AggregateSweep(kResults / "rl-runs");
  std::vector<std::string> unsolved;
  for (const auto& [name, env] : aggregate.envs) {
    const auto dyna = env.agents.find("dyna-sindy");
    BOOST_TEST_REQUIRE((dyna != env.agents.end()), name);
    for (const rl::SweepRunResult& r : dyna->second.results) {
      BOOST_TEST_REQUIRE((r.threshold && r.final_return), name << " seed " << r.seed);
      if (*r.final_return >= *r.threshold) continue;
      unsolved.push_back(name + " seed " + std::to_string(r.seed) + ", which ended at " +
                         test_util::Fixed(*r.final_return, 1));
    }
  }
  const std::string heading = "## Does a policy trained on the model work on the real system?";
  if (unsolved.empty()) {
    test_util::CheckReadmeText(heading, "Every dyna-sindy run ends at the threshold at its default "
                                        "run length.");
    return;
  }
  std::string list;
  for (std::size_t i = 0; i < unsolved.size(); ++i) list += (i > 0 ? "; " : "") + unsolved[i];
  test_util::CheckReadmeText(heading, "Every dyna-sindy run ends at the threshold at its default "
                                      "run length except " + list + ":");
}

// The README's reading of MBPO on MountainCar: none of its 3 runs reaches 90, and each ends on
// not pushing: a return within 1 of 0 (the action cost is 0.1·a² per step, so full pushes over
// the 999 steps of an episode would cost about 100, and the goal pays 100).
BOOST_AUTO_TEST_CASE(mbpo_on_mountaincar_settles_on_not_pushing) {
  const rl::SweepAggregate aggregate = rl::AggregateSweep(kResults / "rl-runs");
  const rl::SweepEnv& car = aggregate.envs.at("MountainCarContinuous-v0");
  const auto mbpo = car.agents.find("mbpo");
  BOOST_TEST_REQUIRE((mbpo != car.agents.end()));
  BOOST_TEST(mbpo->second.runs.size() == 3u);
  BOOST_TEST(mbpo->second.reached() == 0u);
  for (const rl::SweepRunResult& r : mbpo->second.results) {
    BOOST_TEST_REQUIRE(r.final_return.has_value());
    BOOST_TEST((*r.final_return > -1.0 && *r.final_return <= 0.0), "seed " << r.seed);
  }
  test_util::CheckReadmeText("## Does a policy trained on the model work on the real system?",
                             "On MountainCar it never reaches 90 in 10,000 real steps (3 of 3 "
                             "seeds): its policy settles on not pushing");
}

BOOST_AUTO_TEST_SUITE_END()
