// `sindy validate`, run as a user runs it (build/sindy): exit codes, the JSON keys of CLI.md, and
// the markdown report.

#include <boost/test/unit_test.hpp>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "sanitized.hpp"
#include "test_util.hpp"

namespace {

using test_util::RunSindy;
using test_util::TempDir;

// The cells of the markdown table rows of `text` ("| a | b |" lines, header and rule excluded),
// keyed by their first `key_columns` cells joined.
std::map<std::string, std::vector<std::string>> TableRows(const std::string& text, int key_columns) {
  std::map<std::string, std::vector<std::string>> rows;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("| ", 0) != 0 || line.find("---") != std::string::npos) continue;
    std::vector<std::string> cells;
    std::istringstream fields(line.substr(2));
    for (std::string cell; std::getline(fields, cell, '|');) {
      while (!cell.empty() && cell.back() == ' ') cell.pop_back();
      while (!cell.empty() && cell.front() == ' ') cell.erase(cell.begin());
      cells.push_back(cell);
    }
    if (cells.empty() || cells[0] == "system") continue;
    std::string key;
    for (int c = 0; c < key_columns && c < static_cast<int>(cells.size()); ++c) key += cells[c] + ";";
    rows[key] = cells;
  }
  return rows;
}

double Number(std::string cell) {
  if (!cell.empty() && cell.back() == '%') cell.pop_back();
  return std::stod(cell);
}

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

// docs/results/noise_robustness.md is the output of `sindy validate --noise-table` under a short
// header, and the README quotes its rows: both must be what the code computes now. Numbers are
// printed to 3 significant digits and the build is -march=native, so another CPU may round a
// last digit differently: well-posed fits (rel. err < 0.5) must agree to 2% with the same
// support; fits that fell apart (rel. err >= 0.5, ill-conditioned and sensitive to rounding)
// must still have fallen apart.
// Not under the sanitizers: there the table takes minutes (40x), and its code paths are checked
// for memory errors by sysid.weak, sysid.noise and validation.accuracy already.
BOOST_AUTO_TEST_CASE(the_noise_table_in_the_docs_is_what_the_code_computes,
                     *test_util::kNotSanitized) {
  TempDir dir;
  const auto result = RunSindy("validate --noise-table", dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const std::string doc =
      test_util::ReadText(std::filesystem::path(SINDY_DOCS_DIR) / "results" / "noise_robustness.md");
  for (int key_columns : {4}) {
    const auto computed = TableRows(result.out, key_columns);
    const auto written = TableRows(doc, key_columns);
    BOOST_TEST(computed.size() == written.size());
    for (const auto& [key, cells] : computed) {
      BOOST_TEST_CONTEXT(key) {
        const auto it = written.find(key);
        BOOST_TEST_REQUIRE((it != written.end()), "row missing from the docs");
        const std::vector<std::string>& old = it->second;
        BOOST_TEST_REQUIRE(old.size() == cells.size());
        // The main table: max err, rel. err, worst, support; the spread table: right support,
        // worst median/max, rel. err median/max.
        const bool spread = cells.size() == 9;
        const double relative = Number(spread ? cells[7] : cells[5]) / (spread ? 100.0 : 1.0);
        const double old_relative = Number(spread ? old[7] : old[5]) / (spread ? 100.0 : 1.0);
        if (cells[4] == "fit failed" || relative >= 0.5) {
          BOOST_TEST((old[4] == "fit failed" || old_relative >= 0.5));
          continue;
        }
        for (std::size_t c = 4; c < cells.size(); ++c) {
          if (cells[c].find('/') != std::string::npos) {
            BOOST_TEST(cells[c] == old[c]);
            continue;
          }
          const double a = Number(cells[c]), b = Number(old[c]);
          BOOST_TEST(std::abs(a - b) <= 0.02 * std::max(std::abs(a), std::abs(b)) + 1e-9,
                     "column " << c << ": computed " << cells[c] << ", written " << old[c]);
        }
      }
    }
  }
  // Every noise-table row the README quotes is a row of the docs' tables.
  const std::string readme = test_util::ReadText(std::filesystem::path(SINDY_SOURCE_DIR) / "README.md");
  std::istringstream in(readme);
  int quoted = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("| Lorenz |", 0) == 0 || line.rfind("| forced oscillator |", 0) == 0 ||
        line.rfind("| Pendulum-v1 (discrete", 0) == 0 || line.rfind("| Lorenz (continuous)", 0) == 0) {
      ++quoted;
      BOOST_TEST(doc.find(line) != std::string::npos, line);
    }
  }
  BOOST_TEST(quoted > 0);
}

BOOST_AUTO_TEST_SUITE_END()
