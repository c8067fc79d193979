// `sindy validate`, run as a user runs it (build/sindy): exit codes, the JSON keys of CLI.md, and
// the markdown report.

#include <boost/test/unit_test.hpp>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "test_util.hpp"

namespace {

using test_util::RunSindy;
using test_util::TempDir;

}  // namespace

BOOST_AUTO_TEST_SUITE(validate)

BOOST_AUTO_TEST_CASE(json_has_the_keys_of_the_contract_and_exit_0_on_a_pass) {
  TempDir dir;
  const auto result = RunSindy("validate --env pendulum --json", dir.path());
  BOOST_TEST(result.exit_code == 0, result.err);
  const nlohmann::json report = nlohmann::json::parse(result.out);
  BOOST_TEST(report.at("passed").get<bool>());
  const nlohmann::json& env = report.at("envs").at("Pendulum-v1");
  BOOST_TEST(env.at("passed").get<bool>());
  BOOST_TEST(env.at("P").get<int>() == 36);
  BOOST_TEST(env.at("P_nonzero").get<int>() == 7);
  BOOST_TEST(env.at("max_coefficient_error").get<double>() <= 5e-5);
  const nlohmann::json& rows = env.at("coefficients");
  BOOST_TEST(rows.size() == 7u);
  for (const nlohmann::json& row : rows) {
    BOOST_TEST(row.at("state").is_string());
    BOOST_TEST(row.at("term").is_string());
    BOOST_TEST(row.at("true").is_number());
    BOOST_TEST(row.at("recovered").is_number());
  }
  // The literal recipe is reported beside the gated one.
  BOOST_TEST(env.at("literal_recipe").at("recipe").get<std::string>() == "paper");
}

BOOST_AUTO_TEST_CASE(approximate_env_reports_null_truth) {
  TempDir dir;
  const auto result = RunSindy("validate --env cartpole --json", dir.path());
  BOOST_TEST(result.exit_code == 0, result.err);
  const nlohmann::json env = nlohmann::json::parse(result.out).at("envs").at("CartPole-v1");
  BOOST_TEST(env.at("max_coefficient_error").is_null());
  BOOST_TEST(!env.at("coefficients").empty());
  for (const nlohmann::json& row : env.at("coefficients")) BOOST_TEST(row.at("true").is_null());
}

// A gate that fails exits 1: a tolerance below the round-off of the exact fit (~1e-16).
BOOST_AUTO_TEST_CASE(failed_gate_exits_1) {
  TempDir dir;
  const auto result = RunSindy("validate --env pendulum --tolerance 1e-30 --json", dir.path());
  BOOST_TEST(result.exit_code == 1, result.err);
  const nlohmann::json report = nlohmann::json::parse(result.out);
  BOOST_TEST(!report.at("passed").get<bool>());
  BOOST_TEST(!report.at("envs").at("Pendulum-v1").at("passed").get<bool>());
}

BOOST_AUTO_TEST_CASE(bad_env_exits_2_and_names_the_option) {
  TempDir dir;
  const auto result = RunSindy("validate --env nosuch", dir.path());
  BOOST_TEST(result.exit_code == 2);
  BOOST_TEST(result.err.find("--env") != std::string::npos, result.err);
  BOOST_TEST(result.err.find("nosuch") != std::string::npos, result.err);
}

BOOST_AUTO_TEST_CASE(report_dir_gets_markdown_and_plot_data) {
  TempDir dir;
  const std::string out = (dir / "report").string();
  const auto result = RunSindy("validate --env mountaincar --report '" + out + "'", dir.path());
  BOOST_TEST(result.exit_code == 0, result.err);
  const std::string md = test_util::ReadText(dir / "report/report.md");
  BOOST_TEST(md.find("MountainCarContinuous-v0") != std::string::npos);
  BOOST_TEST(md.find("| paper |") != std::string::npos);
  BOOST_TEST(md.find("| best-subset |") != std::string::npos);
  BOOST_TEST(std::filesystem::exists(dir / "report/mountaincar_error.dat"));
  BOOST_TEST(result.out.find("MountainCarContinuous-v0: PASSED") != std::string::npos);
}

BOOST_AUTO_TEST_SUITE_END()
