// End-to-end tests of `sindy compare` (docs/CLI.md): exit codes, the --json keys of the
// contract, the report directory, and errors that name the place.
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "sysid/csv.hpp"
#include "sysid/model.hpp"
#include "test_util.hpp"

using test_util::Quote;
using test_util::RunSindy;
using test_util::TempDir;
using test_util::WriteText;

namespace {

// Samples of x = sin t, v = cos t (the oscillator x' = v, v' = −x) at h = 0.05 for 20 s, with a
// time column `time_column`.
std::string OscillatorCsv(const std::string& time_column = "t", bool with_v = true) {
  std::ostringstream csv;
  csv << time_column << ",x" << (with_v ? ",v" : "") << "\n";
  for (int k = 0; k < 400; ++k) {
    const double t = 0.05 * k;
    csv << sysid::FormatDouble(t) << ',' << sysid::FormatDouble(std::sin(t));
    if (with_v) csv << ',' << sysid::FormatDouble(std::cos(t));
    csv << '\n';
  }
  return csv.str();
}

// x' = v, v' = −stiffness·x + damping·v, saved with `extra` metadata.
void SaveOscillator(const std::filesystem::path& path, double stiffness, double damping = 0.0,
                    const std::string& extra = "{}") {
  Eigen::MatrixXd xi(2, 2);
  xi << 0, -stiffness, 1, damping;
  const sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.05, {"x", "v"}, {},
                                 sysid::Library::FromStrings({"x", "v"}), xi);
  model.Save(path, extra);
}

std::set<std::string> Keys(const nlohmann::json& object) {
  std::set<std::string> keys;
  for (auto it = object.begin(); it != object.end(); ++it) keys.insert(it.key());
  return keys;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(compare_cli)

BOOST_AUTO_TEST_CASE(json_has_exactly_the_contract_keys_per_state) {
  const TempDir dir("compare_cli_json");
  WriteText(dir / "d.csv", OscillatorCsv());
  SaveOscillator(dir / "m.json", 1.0);
  const auto run = RunSindy("compare " + Quote(dir / "m.json") + " " + Quote(dir / "d.csv") +
                                " --json",
                            dir.path());
  BOOST_TEST_REQUIRE(run.exit_code == 0, run.err);
  const nlohmann::json doc = nlohmann::json::parse(run.out);
  BOOST_TEST((Keys(doc.at("states")) == std::set<std::string>{"x", "v"}));
  for (const char* name : {"x", "v"}) {
    const nlohmann::json& state = doc["states"][name];
    for (const char* kind : {"one_step", "simulation"}) {
      BOOST_TEST(state.at(kind).at("fit_percent").is_number());
      BOOST_TEST(state.at(kind).at("rmse").is_number());
    }
    // Default horizons 1, 10, 50.
    BOOST_TEST((Keys(state.at("k_step")) == std::set<std::string>{"1", "10", "50"}));
    // The exact model: 100 % to the integrator's accuracy (rtol 1e-8 over 20 s).
    BOOST_TEST(state["simulation"]["fit_percent"].get<double>() > 99.99);
  }

  const auto custom = RunSindy("compare " + Quote(dir / "m.json") + " " + Quote(dir / "d.csv") +
                                   " --json --horizon 5 --horizon 7",
                               dir.path());
  BOOST_TEST_REQUIRE(custom.exit_code == 0, custom.err);
  const nlohmann::json k = nlohmann::json::parse(custom.out)["states"]["x"]["k_step"];
  BOOST_TEST((Keys(k) == std::set<std::string>{"5", "7"}));
}

// Each free run names its integrator and why: the automatic choice (ERK for this oscillator, whose
// eigenvalues ±i 1/s do not decay) by default, the one --method asks for otherwise.
BOOST_AUTO_TEST_CASE(free_runs_name_their_integrator) {
  const TempDir dir("compare_cli_method");
  WriteText(dir / "d.csv", OscillatorCsv());
  SaveOscillator(dir / "m.json", 1.0);
  const std::string args = "compare " + Quote(dir / "m.json") + " " + Quote(dir / "d.csv");
  const auto automatic = RunSindy(args + " --json", dir.path());
  BOOST_TEST_REQUIRE(automatic.exit_code == 0, automatic.err);
  const nlohmann::json doc = nlohmann::json::parse(automatic.out);
  BOOST_TEST(doc.at("free_run_method").get<std::string>() == "auto");
  const nlohmann::json& run = doc.at("free_runs").at(0);
  BOOST_TEST(run.at("method").get<std::string>() == "erk");
  const std::string reason = run.at("method_reason").get<std::string>();
  BOOST_TEST(reason.find("auto: not stiff at t = 0") == 0, reason);

  const auto bdf = RunSindy(args + " --method bdf --json", dir.path());
  BOOST_TEST_REQUIRE(bdf.exit_code == 0, bdf.err);
  const nlohmann::json bdf_doc = nlohmann::json::parse(bdf.out);
  BOOST_TEST(bdf_doc["free_runs"][0]["method"].get<std::string>() == "bdf");
  BOOST_TEST(bdf_doc["free_runs"][0]["method_reason"].get<std::string>() == "requested");
  // Both integrators reproduce the exact model's samples (rtol 1e-8 over 20 s).
  BOOST_TEST(bdf_doc["states"]["x"]["simulation"]["fit_percent"].get<double>() > 99.99);

  const auto human = RunSindy(args, dir.path());
  BOOST_TEST_REQUIRE(human.exit_code == 0, human.err);
  BOOST_TEST(human.out.find("no divergence; integrator erk (auto: not stiff") != std::string::npos,
             human.out);
  const auto bad = RunSindy(args + " --method rk45", dir.path());
  BOOST_TEST(bad.exit_code == 2);
  BOOST_TEST(bad.err.find("--method 'rk45': expected auto, erk, bdf or adams") != std::string::npos,
             bad.err);
}

BOOST_AUTO_TEST_CASE(human_report_and_baseline_side_by_side) {
  const TempDir dir("compare_cli_baseline");
  WriteText(dir / "d.csv", OscillatorCsv());
  SaveOscillator(dir / "m.json", 1.0);
  SaveOscillator(dir / "old.json", 1.1);
  const std::string args = "compare " + Quote(dir / "m.json") + " " + Quote(dir / "d.csv") +
                           " --baseline " + Quote(dir / "old.json");
  const auto human = RunSindy(args, dir.path());
  BOOST_TEST_REQUIRE(human.exit_code == 0, human.err);
  BOOST_TEST(human.out.find("base fit [%]") != std::string::npos);
  BOOST_TEST(human.out.find("free run") != std::string::npos);
  // The default horizons are 1, 10 and 50: horizon 1 is the one-step row, printed once.
  BOOST_TEST(human.out.find("  one-step ") != std::string::npos);
  BOOST_TEST(human.out.find("  10-step ") != std::string::npos);
  BOOST_TEST(human.out.find("  1-step ") == std::string::npos, human.out);
  const auto json = RunSindy(args + " --json", dir.path());
  BOOST_TEST_REQUIRE(json.exit_code == 0, json.err);
  const nlohmann::json doc = nlohmann::json::parse(json.out);
  const double fit = doc["states"]["x"]["simulation"]["fit_percent"].get<double>();
  const double old = doc.at("baseline").at("states").at("x").at("simulation").at("fit_percent").get<double>();
  BOOST_TEST(fit > old);  // the exact model beats the 5 % off-frequency one
}

// The model x' = x² escapes to infinity at t = 1, half-way through data of x' = −x² (x = 1/(1 + t),
// t = 0, 0.1, ..., 1.9), so its free run has a state at samples 0..9 only; the baseline x' = −x²
// runs to the end. Both columns of the table are scored on samples 1..9 (sample 0 is the initial
// condition), and the report says which model stopped and when.
BOOST_AUTO_TEST_CASE(baseline_and_model_are_scored_on_the_same_samples_when_one_stops_early) {
  const TempDir dir("compare_cli_baseline_stop");
  std::ostringstream csv;
  csv << "t,x\n";
  for (int k = 0; k < 20; ++k) {
    const double t = 0.1 * k;
    csv << sysid::FormatDouble(t) << ',' << sysid::FormatDouble(1.0 / (1.0 + t)) << '\n';
  }
  WriteText(dir / "d.csv", csv.str());
  const auto save = [&](const std::string& name, double a) {
    const sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.0, {"x"}, {},
                                   sysid::Library::FromStrings({"x^2"}),
                                   Eigen::MatrixXd::Constant(1, 1, a));
    model.Save(dir / name, "{}");
  };
  save("escape.json", 1.0);
  save("decay.json", -1.0);
  const std::string args = "compare " + Quote(dir / "escape.json") + " " + Quote(dir / "d.csv") +
                           " --baseline " + Quote(dir / "decay.json");

  // The model diverges: exit 1, after the metrics.
  const auto json = RunSindy(args + " --json", dir.path());
  BOOST_TEST_REQUIRE(json.exit_code == 1, json.err);
  const nlohmann::json doc = nlohmann::json::parse(json.out);
  const auto samples = [](const nlohmann::json& side, const char* key, const char* kind) {
    return side.at(key).at("x").at(kind).at("samples").get<long>();
  };
  BOOST_TEST(samples(doc, "states", "simulation") == 9);
  BOOST_TEST(samples(doc.at("baseline"), "states", "simulation") == 9);
  BOOST_TEST(samples(doc, "states", "one_step") ==
             samples(doc.at("baseline"), "states", "one_step"));
  // Each alone, for transparency: the baseline has all 19.
  BOOST_TEST(samples(doc, "own_states", "simulation") == 9);
  BOOST_TEST(samples(doc.at("baseline"), "own_states", "simulation") == 19);
  BOOST_TEST_REQUIRE(doc.at("early_stops").size() == 1u);
  BOOST_TEST(doc["early_stops"][0].at("run").get<std::string>() == "model");
  BOOST_TEST(doc["early_stops"][0].at("samples_reached").get<long>() == 10);
  BOOST_TEST(doc["early_stops"][0].at("last_time").get<double>() == 0.9);
  BOOST_TEST(doc.at("baseline").at("model").get<std::string>() == (dir / "decay.json").string());

  const auto human = RunSindy(args, dir.path());
  BOOST_TEST_REQUIRE(human.exit_code == 1, human.err);
  BOOST_TEST(human.out.find("both models are scored on the same samples") != std::string::npos,
             human.out);
  BOOST_TEST(human.out.find("         9*\n") != std::string::npos, human.out);  // the free run row
  BOOST_TEST(human.out.find("note: the model's free run of episode 0 stopped early after "
                            "t = 0.9") != std::string::npos,
             human.out);
  // Below the table, each model's own score on its own samples.
  BOOST_TEST(human.out.find("  * free run, each alone: model fit ") != std::string::npos,
             human.out);
  BOOST_TEST(human.out.find(" (9 samples); baseline fit 100 %, RMSE ") != std::string::npos,
             human.out);
  BOOST_TEST(human.out.find(" (19 samples)\n") != std::string::npos, human.out);

  // The other way round: the model runs to the end (exit 0), the flag names the baseline.
  const auto swapped =
      RunSindy("compare " + Quote(dir / "decay.json") + " " + Quote(dir / "d.csv") +
                   " --baseline " + Quote(dir / "escape.json") + " --json",
               dir.path());
  BOOST_TEST_REQUIRE(swapped.exit_code == 0, swapped.err);
  const nlohmann::json other = nlohmann::json::parse(swapped.out);
  BOOST_TEST(samples(other, "states", "simulation") == 9);
  BOOST_TEST(samples(other.at("baseline"), "states", "simulation") == 9);
  BOOST_TEST(samples(other, "own_states", "simulation") == 19);
  BOOST_TEST_REQUIRE(other.at("early_stops").size() == 1u);
  BOOST_TEST(other["early_stops"][0].at("run").get<std::string>() == "baseline");
}

BOOST_AUTO_TEST_CASE(report_directory_files_exist) {
  const TempDir dir("compare_cli_report");
  WriteText(dir / "d.csv", OscillatorCsv());
  SaveOscillator(dir / "m.json", 1.0);
  const auto run = RunSindy("compare " + Quote(dir / "m.json") + " " + Quote(dir / "d.csv") +
                                " --report " + Quote(dir / "out") + " --skip 5 --hold linear",
                            dir.path());
  BOOST_TEST_REQUIRE(run.exit_code == 0, run.err);
  for (const char* name : {"metrics.csv", "series.csv", "series.dat", "plot_x.gp", "plot_v.gp"}) {
    BOOST_TEST(std::filesystem::exists(dir / "out" / name), name);
  }
  BOOST_TEST(run.out.find("report written to") != std::string::npos);
}

BOOST_AUTO_TEST_CASE(time_column_defaults_to_the_models_provenance) {
  const TempDir dir("compare_cli_time");
  WriteText(dir / "d.csv", OscillatorCsv("time_s"));
  SaveOscillator(dir / "m.json", 1.0, 0.0, R"({"provenance": {"time_column": "time_s"}})");
  const auto run = RunSindy("compare " + Quote(dir / "m.json") + " " + Quote(dir / "d.csv"),
                            dir.path());
  BOOST_TEST(run.exit_code == 0, run.err);
}

BOOST_AUTO_TEST_CASE(bad_inputs_exit_2_naming_the_place) {
  const TempDir dir("compare_cli_bad");
  WriteText(dir / "d.csv", OscillatorCsv());
  WriteText(dir / "no_v.csv", OscillatorCsv("t", false));
  WriteText(dir / "broken.json", "{ not json");
  SaveOscillator(dir / "m.json", 1.0);
  const std::string base = "compare " + Quote(dir / "m.json") + " " + Quote(dir / "d.csv");

  auto expect_2 = [&](const std::string& args, const std::string& needle) {
    const auto run = RunSindy(args, dir.path());
    BOOST_TEST(run.exit_code == 2, args);
    BOOST_TEST(run.err.find(needle) != std::string::npos, args << " -> " << run.err);
  };
  expect_2(base + " --hold cubic", "--hold 'cubic'");
  expect_2(base + " --horizon 0", "--horizon 0");
  expect_2(base + " --horizon ten", "--horizon");
  expect_2(base + " --skip -3", "--skip -3");
  expect_2(base + " --skip 400", "--skip 400");
  expect_2(base + " --derivative fd7", "--derivative");
  expect_2("compare " + Quote(dir / "m.json") + " " + Quote(dir / "no_v.csv"), "no column 'v'");
  expect_2("compare " + Quote(dir / "broken.json") + " " + Quote(dir / "d.csv"), "broken.json");
}

// x' = v, v' = −x + 3v grows like e^{2.6 t}: it leaves the data's band within seconds, so the
// command prints its report and exits 1.
BOOST_AUTO_TEST_CASE(diverging_model_exits_1_after_the_report) {
  const TempDir dir("compare_cli_diverge");
  WriteText(dir / "d.csv", OscillatorCsv());
  SaveOscillator(dir / "m.json", 1.0, 3.0);
  const auto run = RunSindy("compare " + Quote(dir / "m.json") + " " + Quote(dir / "d.csv") +
                                " --json",
                            dir.path());
  BOOST_TEST(run.exit_code == 1, run.err);
  BOOST_TEST(run.err.find("diverged at t =") != std::string::npos);
  const nlohmann::json doc = nlohmann::json::parse(run.out);
  BOOST_TEST(doc["free_runs"][0]["diverged"].get<bool>());
  BOOST_TEST(doc["free_runs"][0]["divergence_time"].get<double>() < 5.0);
}

BOOST_AUTO_TEST_SUITE_END()
