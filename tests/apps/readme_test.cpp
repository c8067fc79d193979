// The README's walk-through on the Silverbox measurements (docs/data), run as written, so its
// numbers cannot go stale: the fit keeps the cubic spring, and refinement brings the free-run test
// RMSE below 1 mV.
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "readme_util.hpp"
#include "sanitized.hpp"
#include "sysid/csv.hpp"
#include "sysid/model.hpp"
#include "test_util.hpp"

using test_util::Contains;
using test_util::RunSindy;

BOOST_AUTO_TEST_SUITE(readme)

// The shapes by which scripts/results finds a stale text to rewrite: numbers free (signs,
// thousands groups, exponents), words and units fixed, a line break read as a space.
BOOST_AUTO_TEST_CASE(a_stale_text_is_found_by_its_shape_with_only_the_numbers_free) {
  const auto matches = [](const std::string& pattern_of, const std::string& text) {
    return std::regex_search(text, std::regex(test_util::ShapePattern(pattern_of)));
  };
  BOOST_TEST(matches("RMSE 0.92 mV (98.3% fit)", "RMSE 1.5 mV (97% fit)"));
  BOOST_TEST(!matches("RMSE 0.92 mV (98.3% fit)", "RMSE 0.92 V (98.3% fit)"));
  BOOST_TEST(matches("1,220 real steps", "12,345,678 real steps"));
  BOOST_TEST(matches("an offset of \xE2\x88\x92" "4.4 mV", "an offset of -4.75 mV"));
  BOOST_TEST(matches("error 1.03e-15 on", "error 2.2e-16 on"));
  BOOST_TEST(matches("stops at 7.0 mV.", "stops\nat 6.9 mV."));
  BOOST_TEST(!matches("stops at 7.0 mV.", "stops at 7.0 mV!"));
  const std::vector<std::string> pieces = test_util::SplitNumbers("x1-10.69 from 1,220 to -3e-2");
  BOOST_TEST(pieces == (std::vector<std::string>{"x", "1", "", "-10.69", " from ", "1,220",
                                                 " to ", "-3e-2", ""}),
             boost::test_tools::per_element());
}

BOOST_AUTO_TEST_CASE(silverbox_walk_through) {
  test_util::TempDir dir;
  const std::string data = std::string(SINDY_DOCS_DIR) + "/data/";
  const std::string common = "fit '" + data + "Silverbox_train_multisine.csv' --time t_s --state V2_V,ydot "
                             "--control V1_V --derive 'ydot=d(V2_V)' --derivative fd4 --library poly:3 "
                             "--normalize --threshold 0.01";
  const auto fit = RunSindy(common + " -o '" + (dir / "sb.json").string() + "'", dir.path());
  BOOST_TEST_REQUIRE(fit.exit_code == 0, fit.err);
  const sysid::SparseModel model = sysid::SparseModel::Load(dir / "sb.json");
  const int cubic = model.library().IndexOf("V2_V^3");
  // The Duffing structure: the cubic stiffness term is kept, with a hardening (negative) sign.
  BOOST_TEST(model.coefficients()(cubic, 1) < -1e5);
  BOOST_TEST(model.num_nonzero() <= 8);

  const std::string test_file = "'" + data + "Silverbox_test_multisine.csv'";
  const auto plain = RunSindy("compare '" + (dir / "sb.json").string() + "' " + test_file +
                                  " --hold linear --skip 50 --json",
                              dir.path());
  BOOST_TEST_REQUIRE(plain.exit_code == 0, plain.err);
  const double plain_rmse =
      nlohmann::json::parse(plain.out)["states"]["V2_V"]["simulation"]["rmse"].get<double>();

  const auto refined_fit = RunSindy(common + " --refine --refine-hold linear --refine-segment 50 -o '" +
                                        (dir / "refined.json").string() + "'",
                                    dir.path());
  BOOST_TEST_REQUIRE(refined_fit.exit_code == 0, refined_fit.err);
  const auto refined = RunSindy("compare '" + (dir / "refined.json").string() + "' " + test_file +
                                    " --hold linear --skip 50 --json",
                                dir.path());
  BOOST_TEST_REQUIRE(refined.exit_code == 0, refined.err);
  const double refined_rmse =
      nlohmann::json::parse(refined.out)["states"]["V2_V"]["simulation"]["rmse"].get<double>();
  BOOST_TEST_MESSAGE("Silverbox free-run test RMSE: STLSQ " << plain_rmse * 1e3 << " mV, refined "
                                                            << refined_rmse * 1e3 << " mV");
  // The next case checks the README's values (16.5 mV and 0.92 mV) at their printed digits; this
  // one also runs under the sanitizers (which skip that one) and checks the result's class only:
  // the STLSQ model's free run within 20 mV, the refined one's below 1 mV.
  BOOST_TEST(plain_rmse < 0.020);
  BOOST_TEST(refined_rmse < 0.0010);
}

// Every output line the walk-through quotes (its ```text blocks) is printed by its commands, and
// every number its prose gives is what they compute, at the precision printed: 16.5 mV (the
// STLSQ model), 30.2 mV (the same with the input held), 0.92 mV and 98.3% (refined), 7.0 mV (the
// refined linear model). Skipped under the sanitizers (numbers only; the case above runs the
// same commands there).
BOOST_AUTO_TEST_CASE(silverbox_readme_numbers_are_what_the_commands_print,
                     *test_util::kNotSanitized) {
  const std::vector<std::string> quoted = test_util::ReadmeTextLines("## Walk-through: the Silverbox");
  BOOST_TEST_REQUIRE(quoted.size() >= 10u, "the README's Silverbox section was not found");
  test_util::TempDir dir;
  const std::string data = std::string(SINDY_DOCS_DIR) + "/data/";
  const std::string test_file = "'" + data + "Silverbox_test_multisine.csv'";
  const auto common = [&](const char* library) {
    return "fit '" + data + "Silverbox_train_multisine.csv' --time t_s --state V2_V,ydot "
           "--control V1_V --derive 'ydot=d(V2_V)' --derivative fd4 --library " + std::string(library) +
           " --normalize --threshold 0.01";
  };
  const std::string refine = " --refine --refine-hold linear --refine-segment 50";
  std::string printed;
  const auto run = [&](const std::string& args) {
    const auto r = RunSindy(args, dir.path());
    BOOST_TEST_REQUIRE(r.exit_code == 0, args << ": " << r.err);
    printed += r.out + r.err;
    return r.out;
  };
  const auto at = [&](const char* name) { return "'" + (dir / name).string() + "'"; };
  const auto rmse = [&](const std::string& model, const char* hold, const char* key) {
    const std::string out =
        run("compare " + model + " " + test_file + " --hold " + hold + " --skip 50 --json");
    return nlohmann::json::parse(out)["states"]["V2_V"]["simulation"][key].get<double>();
  };
  run(common("poly:3") + " -o " + at("sb.json"));
  run("compare " + at("sb.json") + " " + test_file + " --hold linear --skip 50");
  run(common("poly:3") + refine + " -o " + at("refined.json"));
  run("compare " + at("refined.json") + " " + test_file + " --hold linear --skip 50");
  run(common("poly:1") + refine + " -o " + at("linear.json"));
  const std::string heading = "## Walk-through: the Silverbox";
  test_util::CheckQuotedLines(heading, quoted, printed);
  const auto mv = [](double volts, int decimals) { return test_util::Fixed(volts * 1e3, decimals); };
  const std::string stlsq = mv(rmse(at("sb.json"), "linear", "rmse"), 1);
  const std::string held = mv(rmse(at("sb.json"), "zoh", "rmse"), 1);
  const std::string refined = mv(rmse(at("refined.json"), "linear", "rmse"), 2);
  const std::string refined_fit = test_util::Fixed(rmse(at("refined.json"), "linear", "fit_percent"), 1);
  const std::string linear = mv(rmse(at("linear.json"), "linear", "rmse"), 1);
  // The Duffing parameters the prose reads off the fitted equation, at the digits it gives.
  const sysid::SparseModel sb = sysid::SparseModel::Load(dir.path() / "sb.json");
  const auto coefficient = [&](const char* term) {
    return sb.coefficients()(sb.library().IndexOf(term), 1);
  };
  const auto times_1e5 = [](double value) {
    return test_util::Fixed(value / 1e5, 2) + "·" "10⁵";  // "1.79·10⁵"
  };
  const double stiffness = -coefficient("V2_V");
  const std::string resonance =
      test_util::Fixed(std::sqrt(stiffness) / (2.0 * 3.14159265358979323846), 1);
  const std::string offset_mv = test_util::Fixed(coefficient("1") / stiffness * 1e3, 1);
  const std::string minus = "−";
  for (const std::string& text :
       {"a/m = " + times_1e5(stiffness) + " s⁻² (a resonance at",
        "= " + resonance + " Hz), d/m = " + test_util::Fixed(-coefficient("ydot"), 0) + " s",
        "an input gain 1/m = " + times_1e5(coefficient("V1_V")) + " s",
        "the hardening cubic spring b/m = " + times_1e5(-coefficient("V2_V^3")),
        "an offset of " + (offset_mv[0] == '-' ? minus + offset_mv.substr(1) : offset_mv) +
            " mV in the output",
        "A free-run RMSE of " + stlsq + " mV.", "nearly doubles the error, " + held + " mV)",
        "**Free-run test RMSE " + refined + " mV** (" + refined_fit + "% fit), from " + stlsq + " mV",
        "the same refinement of the linear model (`--library poly:1`) stops at " + linear + " mV."}) {
    test_util::CheckReadmeText(heading, text);
  }
}

// The diagnosis walk-through ("## Where does a model fail"): the Silverbox model without the cubic
// spring, refined; its diagnosis; the refit it prints, run as printed; the comparison against the
// old model. Every quoted line is printed, and the prose's errors are the comparison's. Commands
// run in the source folder with its relative data paths, as the README's do; the printed
// temporary folder and program path are written as the README writes them.
BOOST_AUTO_TEST_CASE(diagnose_walk_through_prints_what_the_readme_quotes,
                     *test_util::kNotSanitized) {
  const std::string heading = "## Where does a model fail";
  const std::vector<std::string> quoted = test_util::ReadmeTextLines(heading);
  BOOST_TEST_REQUIRE(quoted.size() >= 10u, "the README's diagnose section was not found");
  test_util::TempDir dir;
  const std::string tmp = dir.path().string() + "/";
  const std::string exe = test_util::SindyExe();
  const auto in_source = [&](const std::string& command) {
    const auto r = test_util::RunCommand(
        "cd " + test_util::Quote(SINDY_SOURCE_DIR) + " && " + command, dir.path());
    BOOST_TEST_REQUIRE(r.exit_code == 0, command << ": " << r.err);
    return r.out + r.err;
  };
  const std::string train = "docs/data/Silverbox_train_multisine.csv";
  in_source(exe + " fit " + train + " --time t_s --state V2_V,ydot --control V1_V --derive "
            "'ydot=d(V2_V)' --derivative fd4 --library poly:1 --normalize --threshold 0.01 "
            "--refine --refine-hold linear --refine-segment 50 -o '" + tmp + "linear.json'");
  std::string printed = in_source(exe + " diagnose '" + tmp + "linear.json' " + train + " --hold linear");
  // The refit command it prints, run as printed (with this build's program).
  const std::size_t refit = printed.find("Refit with it:\n  ");
  BOOST_TEST_REQUIRE(refit != std::string::npos, printed);
  std::string command = printed.substr(refit + 17, printed.find('\n', refit + 17) - refit - 17);
  BOOST_TEST_REQUIRE(command.rfind(exe + " fit ", 0) == 0, command);
  in_source(command);
  const std::string test_file = "docs/data/Silverbox_test_multisine.csv";
  const std::string compare = in_source(exe + " compare '" + tmp + "linear_stiffness.json' " +
                                        test_file + " --baseline '" + tmp +
                                        "linear.json' --hold linear --skip 50");
  printed += compare;
  const auto as_in_readme = [&](std::string line) {
    for (const std::string& from : {exe, tmp}) {
      const std::string to = from == exe ? "build/sindy" : "";
      for (std::size_t at = line.find(from); at != std::string::npos; at = line.find(from, at)) {
        line.replace(at, from.size(), to);
        at += to.size();
      }
    }
    return line;
  };
  test_util::CheckQuotedLines(
      heading, quoted, printed, [](const std::string&) { return false; }, as_in_readme);
  // The prose's free-run errors [mV], from the comparison's JSON.
  const nlohmann::json j = nlohmann::json::parse(in_source(
      exe + " compare '" + tmp + "linear_stiffness.json' " + test_file + " --baseline '" + tmp +
      "linear.json' --hold linear --skip 50 --json"));
  const auto mv = [](const nlohmann::json& state, int decimals) {
    return test_util::Fixed(state.at("simulation").at("rmse").get<double>() * 1e3, decimals);
  };
  const std::string before = mv(j.at("baseline").at("states").at("V2_V"), 1);
  const std::string after = mv(j.at("states").at("V2_V"), 2);
  test_util::CheckReadmeText(heading, before + " mV on the test file), and ask what it lacks");
  // The tie with sin(V2_V): the output's amplitude, and the role that removes it.
  const sysid::Table measured = sysid::ReadCsv(std::string(SINDY_SOURCE_DIR) + "/" + train);
  const double amplitude = measured.values.col(measured.RequireColumn("V2_V", "output")).cwiseAbs().maxCoeff();
  test_util::CheckReadmeText(heading, "the output stays within \u00B1" +
                                          test_util::Fixed(amplitude, 2) + " V, where sin y");
  const std::string positioned = in_source(exe + " diagnose '" + tmp + "linear.json' " + train +
                                           " --hold linear --role V2_V=position");
  BOOST_TEST(!Contains(positioned, "rotated frame"));
  BOOST_TEST(!Contains(positioned, "a tie:"));
  BOOST_TEST(Contains(positioned, "Most likely missing: cubic stiffness in V2_V"));
  test_util::CheckReadmeText(heading, "The free-run test RMSE falls from " + before + " mV to " +
                                          after + " mV.");
}

// The demo's output lines that the README quotes ("## Two commands"), from the commands
// scripts/demo runs; the wall time ("0:00:04 wall") is the machine's and is not compared.
BOOST_AUTO_TEST_CASE(demo_lines_are_what_the_demo_prints, *test_util::kNotSanitized) {
  std::vector<std::string> quoted = test_util::ReadmeTextLines("## Two commands");
  BOOST_TEST_REQUIRE(quoted.size() >= 8u, "the README's demo output was not found");
  test_util::TempDir dir;
  const auto at = [&](const char* name) { return "'" + (dir / name).string() + "'"; };
  const std::string examples = std::string(SINDY_DOCS_DIR) + "/examples/";
  std::string printed;
  for (const std::string& args :
       {"simulate '" + examples + "lorenz_true.json' --x0 -8,8,27 --t-end 10 --dt 0.002 "
            "--rtol 1e-12 --atol 1e-12 -o " + at("lorenz.csv"),
        "fit " + at("lorenz.csv") + " --state x,y,z --library poly:2 --derivative fd4 "
            "--threshold 0.1 -o " + at("lorenz_model.json"),
        "record --env Pendulum-v1 --steps 20 --episodes 1 --seed 1 --policy random -o " +
            at("pendulum.csv"),
        "fit " + at("pendulum.csv") + " --state theta,theta_dot --control torque --discrete "
            "--library poly:1 --term 'sin(theta)' --term 'cos(theta)' --threshold 0.0009 -o " +
            at("pendulum_model.json"),
        "train --env Pendulum-v1 --agent dyna-sindy --seed 1 --steps 10000 --hidden 64,64 "
            "--eval-interval 2500 --out " + at("train")}) {
    const auto r = RunSindy(args, dir.path());
    BOOST_TEST_REQUIRE(r.exit_code == 0, args << ": " << r.err);
    printed += r.out + r.err;
  }
  const auto without_wall = [](std::string line) {
    const auto wall = line.find(" wall");
    const auto comma = line.rfind(", ", wall);
    if (wall != std::string::npos && comma != std::string::npos) line.erase(comma, wall - comma);
    return line;
  };
  test_util::CheckQuotedLines(
      "## Two commands", quoted, printed,
      [](const std::string& q) {
        return q == "..." || q.rfind("-- ", 0) == 0;  // elisions and the demo's own headings
      },
      without_wall);
}

BOOST_AUTO_TEST_SUITE_END()
