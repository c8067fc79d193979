// `sindy validate`, run as a user runs it (build/sindy): exit codes, the JSON keys of CLI.md, and
// the markdown report.

#include <boost/test/unit_test.hpp>
#include <algorithm>
#include <filesystem>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "sanitized.hpp"
#include "readme_util.hpp"
#include "test_util.hpp"

namespace {

using test_util::RunSindy;
using test_util::TempDir;

const std::string kValidateHeading = "## Is the model right? `sindy validate`";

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

// The lines of the markdown table in `text` that starts with the line beginning with
// `header_prefix`: that header, its rule and its rows, up to the first line that is not a row.
std::vector<std::string> TableLines(const std::string& text, const std::string& header_prefix) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (lines.empty() && line.rfind(header_prefix, 0) != 0) continue;
    if (line.rfind("|", 0) != 0) break;
    lines.push_back(line);
  }
  return lines;
}

// A number as `sindy validate` prints it in its report: 3 significant digits (1.03e-15, 0.991).
std::string Short(double value) {
  std::ostringstream out;
  out << std::setprecision(3) << value;
  return out.str();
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
      if (doc.find(line) != std::string::npos) continue;
      // Update mode: the docs' row of the same system, method, recipe and noise.
      const std::string key = TableRows(line, 4).begin()->first;
      std::string row;
      std::istringstream doc_lines(doc);
      for (std::string d; std::getline(doc_lines, d) && row.empty();) {
        const auto one = TableRows(d, 4);
        if (!one.empty() && one.begin()->first == key && one.begin()->second.size() == test_util::TableCells(line).size()) row = d;
      }
      if (row.empty() || !test_util::UpdateReadmeLine("## Noisy data", line, row)) {
        BOOST_TEST(false, "README row not in the docs' tables: " << line);
      }
    }
  }
  BOOST_TEST(quoted > 0);
}

// `--ablation` is a report: it exits 0 even when no cell passes the gate (a tolerance below any
// fit's round-off), prints the JSON of CLI.md, and refuses bad options with exit 2.
BOOST_AUTO_TEST_CASE(ablation_is_a_report_that_exits_0) {
  TempDir dir;
  const auto result =
      RunSindy("validate --ablation --env pendulum --seeds 2 --tolerance 1e-30 --json", dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const nlohmann::json report = nlohmann::json::parse(result.out);
  BOOST_TEST(report.at("seeds") == nlohmann::json::parse("[0, 1]"));
  const nlohmann::json& rows = report.at("rows");
  BOOST_TEST_REQUIRE(rows.size() == 4u);
  const std::vector<std::pair<std::string, std::string>> order = {
      {"paper", "STLSQ"},
      {"paper", "best-subset"},
      {"project", "STLSQ"},
      {"project", "best-subset"}};
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const nlohmann::json& row = rows[r];
    BOOST_TEST(row.at("env").get<std::string>() == "Pendulum-v1");
    BOOST_TEST(row.at("exploration").get<std::string>() == order[r].first);
    BOOST_TEST(row.at("fitter").get<std::string>() == order[r].second);
    BOOST_TEST(row.at("policy").get<std::string>() == "random");
    BOOST_TEST(row.at("same_as_paper").get<bool>());
    BOOST_TEST(row.at("passed").get<int>() == 0);  // no fit is exact to 1e-30
    BOOST_TEST(row.at("seeds").get<int>() == 2);
    BOOST_TEST(row.at("median_P_nonzero").is_number_integer());
    BOOST_TEST(row.at("median_max_coefficient_error").is_number());
    BOOST_TEST(row.at("median_valid_horizon").is_number_integer());
    BOOST_TEST(row.at("median_never_passed").is_boolean());
    BOOST_TEST(row.at("min_valid_horizon").is_number_integer());
    BOOST_TEST(row.at("min_never_passed").is_boolean());
    BOOST_TEST_REQUIRE(row.at("per_seed").size() == 2u);
    for (const nlohmann::json& seed : row.at("per_seed")) {
      for (const char* key : {"seed", "policy", "passed", "P_nonzero", "max_coefficient_error",
                              "valid_horizon", "horizons_evaluated"}) {
        BOOST_TEST(seed.contains(key), key);
      }
    }
  }
  const auto table = RunSindy("validate --ablation --env pendulum --seeds 1", dir.path());
  BOOST_TEST(table.exit_code == 0, table.err);
  BOOST_TEST(test_util::Contains(table.out, "| Pendulum-v1 | project's = paper's (random) | "
                                            "best-subset | 1/1 | 7 |"));
  for (const char* bad : {"validate --ablation --seeds 0", "validate --seeds 3",
                          "validate --ablation --noise-table", "validate --ablation --report x"}) {
    const auto refused = RunSindy(bad, dir.path());
    BOOST_TEST(refused.exit_code == 2, bad << ": " << refused.err);
    BOOST_TEST(refused.err.find("--") != std::string::npos, refused.err);
  }
}

// The README's ablation table (header, rule and rows) is what `sindy validate --ablation` prints
// today, line for line, and the prose names its seeds.
BOOST_AUTO_TEST_CASE(readme_ablation_table_is_what_the_command_prints,
                     *test_util::kNotSanitized) {
  TempDir dir;
  const auto result = RunSindy("validate --ablation", dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const std::string header = "| env | exploration | fitter |";
  const std::vector<std::string> printed = TableLines(result.out, header);
  const std::string section = test_util::ReadmeSection("## Is the model right? `sindy validate`");
  const std::vector<std::string> written = TableLines(section, header);
  // Four cells per env and two more (the training's exploration) for MountainCar and the
  // cart-poles: 22 rows, the header and the rule.
  BOOST_TEST_REQUIRE(printed.size() == 24u, result.out);
  BOOST_TEST_REQUIRE(written.size() == printed.size(), "the README's ablation table has "
                                                           << written.size() << " lines");
  for (std::size_t i = 0; i < printed.size(); ++i) BOOST_TEST(written[i] == printed[i]);
  BOOST_TEST(test_util::Contains(result.out, "Recipe ablation over seeds 0-4"));
  // docs/paper-vs-project.md's fitter row quotes the literal and the gated recipes' passes.
  std::map<std::string, std::string> literal, gated;
  for (const std::string& line : printed) {
    const std::vector<std::string> cells = test_util::TableCells(line);
    if (cells.size() < 4 || cells[0] == "env" || cells[0].rfind("---", 0) == 0) continue;
    const std::string passed = cells[3].substr(0, cells[3].find('/'));
    if (cells[1].rfind("paper's", 0) == 0 && cells[2] == "STLSQ") literal[cells[0]] = passed;
    if (cells[1].rfind("project's", 0) == 0 && cells[2] == "best-subset") gated[cells[0]] = passed;
  }
  const std::string p = "Pendulum-v1", m = "MountainCarContinuous-v0", c = "CartPole-v1",
                    i = "InvertedPendulum-v4";
  const std::string doc =
      test_util::ReadText(std::filesystem::path(SINDY_DOCS_DIR) / "paper-vs-project.md");
  BOOST_TEST(test_util::Contains(
      doc, "the literal STLSQ passes the gate on " + literal[p] + " of 5 (Pendulum), " + literal[m] +
               " (MountainCar), " + literal[c] + " (CartPole), " + literal[i] +
               " (InvertedPendulum), the gated recipe on " + gated[p] + ", " + gated[m] + ", " +
               gated[c] + " and " + gated[i]));
  std::string flat = section;  // the prose with its line breaks as spaces
  std::replace(flat.begin(), flat.end(), '\n', ' ');
  BOOST_TEST(test_util::Contains(flat, "on seeds 0 to 4"));
}

// Every number of the README's main validate table is what `sindy validate --json` computes
// (seed 0, and seed 2 where a cell says so), at the precision the report prints (3 significant
// digits), and so are the numbers of the prose below it: the libraries' sizes and ranks on the
// data, the subset sizes, and MountainCar's refused seed of the ablation (seed 3, where
// sin(velocity) stands in for velocity).
BOOST_AUTO_TEST_CASE(readme_validate_table_is_what_validate_computes, *test_util::kNotSanitized) {
  TempDir dir;
  const auto json_of = [&](const std::string& args) {
    const auto result = RunSindy("validate " + args + " --json", dir.path());
    BOOST_TEST_REQUIRE(result.exit_code <= 1, args << ": " << result.err);
    return nlohmann::json::parse(result.out);
  };
  const nlohmann::json seed0 = json_of("").at("envs");
  const nlohmann::json pendulum2 = json_of("--env pendulum --seed 2").at("envs").at("Pendulum-v1");
  const nlohmann::json car3 =
      json_of("--env mountaincar --seed 3").at("envs").at("MountainCarContinuous-v0");
  const auto count = [](const nlohmann::json& j) { return std::to_string(j.get<long>()); };
  const auto exact_support = [](const nlohmann::json& recipe) {
    const nlohmann::json& s = recipe.at("support");
    return s.at("spurious").get<int>() == 0 && s.at("missed").get<int>() == 0;
  };
  const auto steps = [](int n) { return std::to_string(n) + (n == 1 ? " step" : " steps"); };
  // The columns every row shares: env and R, our P / P', Table 1's P / P' (CartPole's P' "varied
  // a little" in the paper, which writes it ~70).
  const auto first = [&](const std::string& id) {
    return id + ", R = " + count(seed0.at(id).at("rollout_steps"));
  };
  const auto ours = [&](const std::string& id) {
    return count(seed0.at(id).at("P")) + " / " + count(seed0.at(id).at("P_nonzero"));
  };
  const auto paper = [&](const std::string& id, const std::string& approx) {
    const nlohmann::json& t = seed0.at(id).at("paper_table1");
    return count(t.at("P")) + " / " + approx + count(t.at("P_nonzero"));
  };
  // The gated recipe of an exact env: exact support, and an error that never passes 5%.
  const auto exact_gated = [&](const std::string& id) {
    const nlohmann::json& e = seed0.at(id);
    BOOST_TEST(e.at("passed").get<bool>());
    BOOST_TEST(exact_support(e));
    BOOST_TEST(e.at("valid_horizon").is_null());
    return "exact support, max error " + Short(e.at("max_coefficient_error").get<double>()) +
           ", 5% horizon > " + std::to_string(e.at("multi_step_error").size()) + " steps";
  };
  const auto approximate_gated = [&](const std::string& id, const std::string& gate_note) {
    const nlohmann::json& e = seed0.at(id);
    BOOST_TEST(e.at("passed").get<bool>());
    return "5% horizon " + steps(e.at("valid_horizon").get<int>()) + " (gate: " +
           count(e.at("min_horizon")) + gate_note + ")";
  };
  std::map<std::string, std::vector<std::string>> expected;
  {
    const std::string id = "Pendulum-v1";
    const nlohmann::json& literal = seed0.at(id).at("literal_recipe");
    const nlohmann::json& literal2 = pendulum2.at("literal_recipe");
    BOOST_TEST(literal.at("passed").get<bool>());
    BOOST_TEST(exact_support(literal));
    BOOST_TEST(!literal2.at("passed").get<bool>());
    expected[id] = {first(id), ours(id),
                    "passes on seed 0 (exact support, error " +
                        Short(literal.at("max_coefficient_error").get<double>()) +
                        ") but fails on seed 2 (" + count(literal2.at("P_nonzero")) +
                        " non-zeros, max error " +
                        Short(literal2.at("max_coefficient_error").get<double>()) + ")",
                    exact_gated(id), paper(id, "")};
  }
  {
    const std::string id = "MountainCarContinuous-v0";
    const nlohmann::json& literal = seed0.at(id).at("literal_recipe");
    BOOST_TEST(!literal.at("passed").get<bool>());
    expected[id] = {first(id), ours(id),
                    "fails: " + count(literal.at("support").at("spurious")) + " spurious and " +
                        count(literal.at("support").at("missed")) + " missed terms, max error " +
                        Short(literal.at("max_coefficient_error").get<double>()),
                    exact_gated(id), paper(id, "")};
  }
  {
    const std::string id = "CartPole-v1";
    const nlohmann::json& e = seed0.at(id);
    const nlohmann::json& literal = e.at("literal_recipe");
    BOOST_TEST(!literal.at("passed").get<bool>());
    BOOST_TEST(e.at("policy").get<std::string>() == "alternating");
    // The env terminated after R − (steps stepped on after the termination) steps.
    const int lasted = e.at("rollout_steps").get<int>() -
                       literal.at("coverage").at("after_termination").get<int>();
    expected[id] = {first(id), ours(id),
                    "fails: the alternating pushes end the episode after " + steps(lasted) +
                        "; 5% horizon " + steps(literal.at("valid_horizon").get<int>()),
                    approximate_gated(id, ", a random policy's survival"), paper(id, "~")};
  }
  {
    const std::string id = "InvertedPendulum-v4";
    const nlohmann::json& literal = seed0.at(id).at("literal_recipe");
    BOOST_TEST(!literal.at("passed").get<bool>());
    const std::vector<double> one_step = literal.at("one_step_error").get<std::vector<double>>();
    expected[id] = {first(id), ours(id),
                    "fails: one-step error " +
                        Short(100.0 * *std::max_element(one_step.begin(), one_step.end())) +
                        "% of the range",
                    approximate_gated(id, ""), paper(id, "")};
  }
  const std::string section = test_util::ReadmeSection("## Is the model right? `sindy validate`");
  const std::vector<std::string> table = TableLines(section, "| env | P (ours) / P' |");
  BOOST_TEST_REQUIRE(table.size() == 6u, "the README's validate table was not found");
  for (std::size_t i = 2; i < table.size(); ++i) {
    const std::vector<std::string> cells = test_util::TableCells(table[i]);
    BOOST_TEST_REQUIRE(!cells.empty());
    const std::string id = cells[0].substr(0, cells[0].find(','));
    BOOST_TEST_CONTEXT(id) {
      const auto it = expected.find(id);
      BOOST_TEST_REQUIRE((it != expected.end()), "no such env in the table");
      BOOST_TEST_REQUIRE(cells.size() == it->second.size());
      std::string row = "|";
      for (const std::string& cell : it->second) row += " " + cell + " |";
      if (cells != it->second && !test_util::UpdateReadmeLine(kValidateHeading, table[i], row)) {
        for (std::size_t c = 0; c < cells.size(); ++c) BOOST_TEST(cells[c] == it->second[c]);
      }
      expected.erase(it);
    }
  }
  BOOST_TEST(expected.empty(), "envs missing from the README's table");

  // The prose: library sizes (P / number of states) and ranks on the literal recipe's samples,
  // the subset sizes of the gated descriptions.
  const auto rank_on = [&](const nlohmann::json& literal) {
    BOOST_TEST(literal.at("rank_deficient").get<bool>());
    return "rank " + count(literal.at("rank")) + " on " +
           count(literal.at("coverage").at("samples"));
  };
  const nlohmann::json& pendulum = seed0.at("Pendulum-v1");
  const nlohmann::json& car = seed0.at("MountainCarContinuous-v0");
  const nlohmann::json& cartpole = seed0.at("CartPole-v1");
  // The prose with its line breaks as spaces.
  std::string flat = section;
  std::replace(flat.begin(), flat.end(), '\n', ' ');
  const std::string prose =
      "the " + std::to_string(pendulum.at("P").get<int>() / 2) + "-term pendulum library has " +
      rank_on(pendulum.at("literal_recipe")) + " samples, the mountain-car one " +
      rank_on(car.at("literal_recipe")) + ")";
  test_util::CheckReadmeText(kValidateHeading, prose);
  const auto max_terms = [](const nlohmann::json& e) {
    const std::string d = e.at("description").get<std::string>();
    const std::size_t at = d.find("up to ") + 6;
    return d.substr(at, d.find(' ', at) - at);
  };
  test_util::CheckReadmeText(
      kValidateHeading, "up to " + max_terms(pendulum) + " terms (" + max_terms(cartpole) +
                            " for the " + std::to_string(cartpole.at("P").get<int>() / 4) +
                            "-term cart-pole library)");
  // MountainCar seed 3: the gated fit refused, with sin(velocity) in place of velocity in the
  // position equation.
  BOOST_TEST(!car3.at("passed").get<bool>());
  bool swapped = false, dropped = false;
  for (const nlohmann::json& row : car3.at("coefficients")) {
    const std::string term = row.at("term").get<std::string>();
    const double value = row.at("recovered").get<double>(), truth = row.at("true").get<double>();
    swapped = swapped || (term == "sin(velocity)" && truth == 0.0 && value != 0.0);
    dropped = dropped || (term == "velocity" && truth != 0.0 && value == 0.0);
  }
  BOOST_TEST(swapped);
  BOOST_TEST(dropped);
  BOOST_TEST(test_util::Contains(flat, "MountainCar's refused seed is seed 3"));
}

BOOST_AUTO_TEST_SUITE_END()
