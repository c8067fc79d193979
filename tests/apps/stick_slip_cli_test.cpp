// The stick-slip walk-through of the README, end to end on the command line: `sindy validate
// --stick-slip-data` writes the drive's measurements; a linear fit with --derive keeps x' = v as
// an identity; diagnose skips it and ranks Coulomb friction; the refit with sign(v) is compared
// with the linear model without diverging (it used to stop with CV_TOO_MUCH_WORK), on the same
// samples; --role x=position removes the rotated-gravity candidates; a fit whose threshold cuts
// the force warns and names --normalize.
#include <boost/test/unit_test.hpp>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sanitized.hpp"
#include "readme_util.hpp"
#include "test_util.hpp"
#include "sysid/model.hpp"
#include "validation/stick_slip.hpp"

using test_util::Contains;
using test_util::Quote;
using test_util::RunSindy;
using test_util::TempDir;

BOOST_AUTO_TEST_SUITE(stick_slip_cli)

BOOST_AUTO_TEST_CASE(the_walk_through_runs_as_documented) {
  TempDir dir("stick_slip_cli");
  const auto data = dir.path() / "drive.csv";
  auto r = RunSindy("validate --stick-slip-data " + Quote(data), dir.path());
  BOOST_TEST_REQUIRE(r.exit_code == 0, r.err);
  BOOST_TEST(Contains(r.out, "25001 samples"));
  const std::string common = Quote(data) + " --state x,v --control F --derive 'v=d(x)' --library poly:1";
  r = RunSindy("fit " + common + " -o " + Quote(dir.path() / "linear.json"), dir.path());
  BOOST_TEST_REQUIRE(r.exit_code == 0, r.err);
  BOOST_TEST(Contains(r.out, "x' = v\n"));
  // The diagnosis: the identity is not diagnosed; Coulomb friction (sign or its smooth tanh)
  // is the first effect in v's equation.
  r = RunSindy("diagnose " + Quote(dir.path() / "linear.json") + " " + Quote(data) + " --json",
               dir.path());
  BOOST_TEST_REQUIRE(r.exit_code == 0, r.err);
  const nlohmann::json d = nlohmann::json::parse(r.out);
  BOOST_TEST(d["residuals"]["x"]["skipped"].get<bool>());
  BOOST_TEST(d["residuals"]["x"]["findings"].empty());
  const std::string first = d["effects"][0]["effect"].get<std::string>();
  BOOST_TEST((first == "coulomb" || first == "smooth-coulomb"), first);
  for (const auto& e : d["effects"]) BOOST_TEST(e["state"].get<std::string>() == "v");
  r = RunSindy("diagnose " + Quote(dir.path() / "linear.json") + " " + Quote(data) + " --top 50",
               dir.path());
  BOOST_TEST(Contains(r.out, "not diagnosed: an identity by construction"));
  BOOST_TEST(Contains(r.out, "gravity in a rotated frame (cos x)"));
  r = RunSindy("diagnose " + Quote(dir.path() / "linear.json") + " " + Quote(data) +
                   " --role x=position --top 50",
               dir.path());
  BOOST_TEST_REQUIRE(r.exit_code == 0, r.err);
  BOOST_TEST(!Contains(r.out, "rotated frame"));
  // The same role declared in the data file's leading comments.
  const auto declared = dir.path() / "drive_with_roles.csv";
  test_util::WriteText(declared, "# recorded on the drive rig\n# role: x=position\n" +
                                     test_util::ReadText(data));
  r = RunSindy("diagnose " + Quote(dir.path() / "linear.json") + " " + Quote(declared) +
                   " --top 50",
               dir.path());
  BOOST_TEST_REQUIRE(r.exit_code == 0, r.err);
  BOOST_TEST(!Contains(r.out, "rotated frame"));
  // A bad role in the file names the file and the line.
  test_util::WriteText(declared, "# role: x=sideways\n" + test_util::ReadText(data));
  r = RunSindy("diagnose " + Quote(dir.path() / "linear.json") + " " + Quote(declared),
               dir.path());
  BOOST_TEST(r.exit_code != 0);
  BOOST_TEST(Contains(r.err, "drive_with_roles.csv:1: role x=sideways"), r.err);
  r = RunSindy("diagnose " + Quote(dir.path() / "linear.json") + " " + Quote(data) +
                   " --role x=linear",
               dir.path());
  BOOST_TEST(r.exit_code != 0);
  BOOST_TEST(Contains(r.err, "--role x: 'linear': expected angle, position or rate"));
  // The refit with sign(v): compared without divergence, better than the linear model in the
  // free run, both scored on the same samples.
  r = RunSindy("fit " + common + " --term 'sign(v)' -o " + Quote(dir.path() / "coulomb.json"),
               dir.path());
  BOOST_TEST_REQUIRE(r.exit_code == 0, r.err);
  r = RunSindy("compare " + Quote(dir.path() / "coulomb.json") + " " + Quote(data) +
                   " --baseline " + Quote(dir.path() / "linear.json") + " --json",
               dir.path());
  BOOST_TEST_REQUIRE(r.exit_code == 0, r.err);
  const nlohmann::json c = nlohmann::json::parse(r.out);
  // The refit left the stuck rows out; the second round proposes nothing and keeps every term.
  r = RunSindy("diagnose " + Quote(dir.path() / "coulomb.json") + " " + Quote(data), dir.path());
  BOOST_TEST_REQUIRE(r.exit_code == 0, r.err);
  BOOST_TEST(Contains(r.out, "rows on the switching surfaces of the model's sign() terms left out"));
  BOOST_TEST(Contains(r.out, "Every active term earns its place"));
  BOOST_TEST(!Contains(r.out, "Most likely missing"));
  // With those rows kept (--keep-switching-rows) a spring term x appears in v'; the second round
  // flags it and prints the command that drops it, which runs.
  r = RunSindy("fit " + common + " --term 'sign(v)' --keep-switching-rows -o " +
                   Quote(dir.path() / "kept.json"),
               dir.path());
  BOOST_TEST_REQUIRE(r.exit_code == 0, r.err);
  r = RunSindy("diagnose " + Quote(dir.path() / "kept.json") + " " + Quote(data), dir.path());
  BOOST_TEST_REQUIRE(r.exit_code == 0, r.err);
  BOOST_TEST(Contains(r.out, "Probably spurious terms"));
  const auto drop = r.out.find("drop it: ");
  BOOST_TEST_REQUIRE(drop != std::string::npos);
  const std::string command = r.out.substr(drop + 9, r.out.find('\n', drop) - drop - 9);
  BOOST_TEST(Contains(command, "--exclude 'x'"));
  const auto pruned = test_util::RunCommand(command, dir.path());
  BOOST_TEST_REQUIRE(pruned.exit_code == 0, pruned.err);
  BOOST_TEST(Contains(pruned.out, "x' = v\n"));
  BOOST_TEST(!c["free_runs"][0]["diverged"].get<bool>());
  for (const char* state : {"x", "v"}) {
    const double with = c["states"][state]["simulation"]["rmse"].get<double>();
    const double without = c["baseline"]["states"][state]["simulation"]["rmse"].get<double>();
    BOOST_TEST(with < without, state << ": " << with << " vs " << without);
    BOOST_TEST(c["states"][state]["simulation"]["samples"] ==
               c["baseline"]["states"][state]["simulation"]["samples"]);
  }
}

BOOST_AUTO_TEST_CASE(a_threshold_that_cuts_the_force_is_reported) {
  TempDir dir("stick_slip_threshold");
  const auto data = dir.path() / "drive.csv";
  BOOST_TEST_REQUIRE(RunSindy("validate --stick-slip-data " + Quote(data), dir.path()).exit_code == 0);
  // The force in millinewtons: its coefficient 1/m becomes 0.002 per mN, which the default
  // absolute threshold 0.1 cuts.
  const auto milli = dir.path() / "drive_mN.csv";
  {
    std::ifstream in(data);
    std::ofstream out(milli);
    std::string line;
    std::getline(in, line);
    out << line << '\n';
    while (std::getline(in, line)) {
      const auto comma = line.rfind(',');
      out << line.substr(0, comma + 1) << std::stod(line.substr(comma + 1)) * 1000.0 << '\n';
    }
  }
  auto r = RunSindy("fit " + Quote(milli) +
                        " --state x,v --control F --derive 'v=d(x)' --library poly:1 -o " +
                        Quote(dir.path() / "m.json"),
                    dir.path());
  BOOST_TEST_REQUIRE(r.exit_code == 0, r.err);
  BOOST_TEST(Contains(r.err + r.out, "every term of the control 'F' was removed"));
  BOOST_TEST(Contains(r.err + r.out, "try --normalize"));
}

// The README's stick-slip walk-through: every line of its output blocks is printed by the
// commands it shows, so that no number there goes stale.
// (Skipped under the sanitizers: it checks numbers, the other cases run the same code paths.)
BOOST_AUTO_TEST_CASE(readme_lines_are_what_the_commands_print,
                     *test_util::kNotSanitized) {
  const std::vector<std::string> quoted = test_util::ReadmeTextLines("## Stick-slip");
  BOOST_TEST_REQUIRE(quoted.size() >= 8u, "the README's stick-slip section was not found");
  TempDir dir("stick_slip_readme");
  const std::string data = Quote(dir.path() / "drive.csv");
  const auto at = [&](const char* name) { return Quote(dir.path() / name); };
  const std::string fit = "fit " + data + " --state x,v --control F --derive 'v=d(x)' --library poly:1";
  std::string printed;
  for (const std::string& args :
       {"validate --stick-slip-data " + data, fit + " -o " + at("linear.json"),
        "diagnose " + at("linear.json") + " " + data + " --role x=position",
        fit + " --term 'sign(v)' -o " + at("coulomb.json"),
        "compare " + at("coulomb.json") + " " + data + " --baseline " + at("linear.json"),
        "diagnose " + at("coulomb.json") + " " + data}) {
    const auto r = RunSindy(args, dir.path());
    BOOST_TEST_REQUIRE(r.exit_code == 0, args << ": " << r.err);
    printed += r.out + r.err;
  }
  const std::string heading = "## Stick-slip";
  test_util::CheckQuotedLines(heading, quoted, printed);

  // The prose's numbers, from the same commands.
  // The candidates' printed coefficient and held-out errors: "N. NAME: + C * TERM; ...; held-out
  // 10-step error A -> B, free run C -> D".
  const auto candidate = [&](const std::string& start) {
    const std::size_t at = printed.find(start);
    BOOST_TEST_REQUIRE(at != std::string::npos, start);
    return printed.substr(at, printed.find('\n', at) - at);
  };
  const auto after = [](const std::string& line, const std::string& key) {
    const std::size_t at = line.find(key);
    BOOST_TEST_REQUIRE(at != std::string::npos, key << " in " << line);
    const std::size_t from = at + key.size();
    return line.substr(from, line.find_first_of(" ,;)", from) - from);
  };
  const std::string coulomb = candidate("1. Coulomb friction in v: ");
  const std::string smooth = candidate("2. smooth Coulomb friction in v: ");
  // B of "KEY A -> B" in a candidate's line.
  const auto arrow = [&](const std::string& line, const std::string& key) {
    return after(line, key + after(line, key) + " -> ");
  };
  const double printed_coefficient = std::stod(after(coulomb, ": + "));
  test_util::CheckReadmeText(heading, "The coefficient printed with a candidate, \u2212" +
                                          test_util::Fixed(-printed_coefficient, 3) + " for sign(v)");
  test_util::CheckReadmeText(
      heading, "10-step error " + arrow(coulomb, "10-step error ") + " against " +
                   arrow(smooth, "10-step error ") + ", free run " + arrow(coulomb, "free run ") +
                   " against " + arrow(smooth, "free run "));
  // The comparison's free-run fits and samples.
  const auto json = RunSindy("compare " + at("coulomb.json") + " " + data + " --baseline " +
                                 at("linear.json") + " --json",
                             dir.path());
  BOOST_TEST_REQUIRE(json.exit_code == 0, json.err);
  const nlohmann::json c = nlohmann::json::parse(json.out);
  const auto fit_of = [&](const nlohmann::json& model, const char* state) {
    return test_util::Fixed(
        model.at("states").at(state).at("simulation").at("fit_percent").get<double>(), 1);
  };
  const long samples = c.at("states").at("x").at("simulation").at("samples").get<long>();
  std::string grouped = std::to_string(samples % 1000);
  if (samples >= 1000) {
    grouped = std::to_string(samples / 1000) + "," + std::string(3 - grouped.size(), '0') + grouped;
  }
  test_util::CheckReadmeText(
      heading, "The free-run fit goes from " + fit_of(c.at("baseline"), "x") + "% to " +
                   fit_of(c, "x") + "% in x and from " + fit_of(c.at("baseline"), "v") + "% to " +
                   fit_of(c, "v") + "% in v, with both models scored on the same " + grouped +
                   " samples.");
  // With the switching rows kept, the Coulomb coefficient against the true −F_c/m.
  const auto kept = RunSindy(fit + " --term 'sign(v)' --keep-switching-rows -o " +
                                 at("kept.json"),
                             dir.path());
  BOOST_TEST_REQUIRE(kept.exit_code == 0, kept.err);
  const sysid::SparseModel model = sysid::SparseModel::Load(dir.path() / "kept.json");
  const validation::StickSlipOptions drive;
  const double share =
      model.coefficients()(model.library().IndexOf("sign(v)"), 1) / (-drive.coulomb / drive.mass);
  test_util::CheckReadmeText(heading, "the Coulomb term comes out at " +
                                          test_util::Fixed(100.0 * share, 0) + "% of its value");
}

BOOST_AUTO_TEST_SUITE_END()
