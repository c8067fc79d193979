// Tests of validation/compare.hpp: the comparison of a model with measurements, its warnings, its
// JSON and the report directory.
#include "validation/compare.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <nlohmann/json.hpp>

#include "sysid/csv.hpp"
#include "sysid/files.hpp"
#include "test_util.hpp"

using test_util::MessageContains;
using test_util::TempDir;

namespace {

// x(t) = sin t, v(t) = cos t sampled at h = 0.05 over [0, 400): the harmonic oscillator
// x' = v, v' = −x. Long enough (≈ 64 periods) for a 2 % frequency error to ruin a free run.
sysid::Trajectory OscillatorData() {
  const long num = 8000;
  sysid::Trajectory data;
  data.source = "oscillator";
  data.state_names = {"x", "v"};
  sysid::Episode episode;
  episode.t.resize(num);
  episode.x.resize(num, 2);
  episode.u.resize(num, 0);
  for (long k = 0; k < num; ++k) {
    episode.t[k] = 0.05 * k;
    episode.x(k, 0) = std::sin(episode.t[k]);
    episode.x(k, 1) = std::cos(episode.t[k]);
  }
  data.episodes.push_back(episode);
  return data;
}

// x' = v, v' = −stiffness·x.
sysid::SparseModel Oscillator(double stiffness) {
  Eigen::MatrixXd xi(2, 2);
  xi << 0, -stiffness, 1, 0;
  return sysid::SparseModel(sysid::TimeKind::kContinuous, 0.05, {"x", "v"}, {},
                            sysid::Library::FromStrings({"x", "v"}), xi);
}

// x(t) = 1/(1 + t) at t = 0.1 k, k < 20: the solution of x' = −x² from x(0) = 1.
sysid::Trajectory DecayData(long num = 20) {
  sysid::Trajectory data;
  data.source = "decay";
  data.state_names = {"x"};
  sysid::Episode episode;
  episode.t.resize(num);
  episode.x.resize(num, 1);
  episode.u.resize(num, 0);
  for (long k = 0; k < num; ++k) {
    episode.t[k] = 0.1 * static_cast<double>(k);
    episode.x(k, 0) = 1.0 / (1.0 + episode.t[k]);
  }
  data.episodes.push_back(episode);
  return data;
}

// x' = a·x²: a = −1 is the decay above (runs to the end); a = +1 escapes, x = 1/(1 − t) from
// x(0) = 1, to infinity at t = 1, half-way through DecayData.
sysid::SparseModel Quadratic(double a) {
  Eigen::MatrixXd xi(1, 1);
  xi << a;
  return sysid::SparseModel(sysid::TimeKind::kContinuous, 0.0, {"x"}, {},
                            sysid::Library::FromStrings({"x^2"}), xi);
}

validation::CompareOptions Fd4Options() {
  validation::CompareOptions options;
  options.horizons = {1, 10};
  options.derivative.method = sysid::DerivativeOptions::Method::kFiniteDifference4;
  return options;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(compare)

// The exact model: every fit is 100 % up to the integrators' accuracy (RK4 with h/8 = 0.00625:
// local error ~1e-13; the free run's integrator, ERK here, at rtol 1e-8 over 400 s of oscillation:
// ~1e-6 of phase at most), no warning.
BOOST_AUTO_TEST_CASE(exact_model_scores_100_percent_without_warnings) {
  const sysid::Trajectory data = OscillatorData();
  const validation::Comparison result = validation::Compare(Oscillator(1.0), data, Fd4Options());
  BOOST_REQUIRE(result.states.size() == 2u);
  for (const validation::StateComparison& state : result.states) {
    BOOST_TEST(state.one_step.fit_percent > 100.0 - 1e-6);
    BOOST_TEST(state.one_step.rmse < 1e-8);
    BOOST_TEST(state.k_step[1].fit_percent > 100.0 - 1e-5);
    BOOST_TEST(state.simulation.fit_percent > 99.9);
    BOOST_TEST(state.derivative_r_squared > 1.0 - 1e-9);  // fd4 error ~h⁴/30 ≈ 2e-7 of 1
  }
  BOOST_TEST(result.warnings.empty());
  BOOST_TEST(!result.any_diverged());
  BOOST_TEST(result.derivative_method == "fd4");
  BOOST_TEST(!result.derivative_method_recorded);
}

// v' = −1.04x: the derivative fit is nearly perfect (R² ≈ 1 − 0.04²·... > 0.99), but the frequency
// is 2 % off, so after 400 s the free run is ≈ 8 rad out of phase: fit far below 50 %. The
// "fitting the differentiator" warning must fire for that state.
BOOST_AUTO_TEST_CASE(warns_when_derivative_fit_is_good_but_simulation_is_poor) {
  const validation::Comparison result =
      validation::Compare(Oscillator(1.04), OscillatorData(), Fd4Options());
  const validation::StateComparison& v = result.states[1];
  BOOST_TEST(v.derivative_r_squared > 0.99);
  BOOST_TEST(v.simulation.fit_percent < 50.0);
  bool warned = false;
  for (const std::string& w : result.warnings) {
    warned = warned || w.find("v: derivative R^2") != std::string::npos;
  }
  BOOST_TEST(warned);
  // A short window still predicts well: the damage is in the accumulation.
  BOOST_TEST(v.one_step.fit_percent > 99.0);
}

BOOST_AUTO_TEST_CASE(json_has_the_keys_of_the_cli_contract) {
  const validation::Comparison result =
      validation::Compare(Oscillator(1.0), OscillatorData(), Fd4Options());
  const nlohmann::json doc = nlohmann::json::parse(validation::ComparisonJson(result));
  for (const char* name : {"x", "v"}) {
    const nlohmann::json& state = doc.at("states").at(name);
    for (const char* kind : {"one_step", "simulation"}) {
      BOOST_TEST(state.at(kind).at("fit_percent").is_number());
      BOOST_TEST(state.at(kind).at("rmse").is_number());
    }
    BOOST_TEST(state.at("k_step").size() == 2u);
    BOOST_TEST(state.at("k_step").at("10").at("rmse").is_number());
  }
}

BOOST_AUTO_TEST_CASE(report_directory_holds_csv_scripts_and_replaces_an_old_one) {
  const TempDir dir("compare_report");
  const sysid::Trajectory data = OscillatorData();
  const validation::Comparison result = validation::Compare(Oscillator(1.0), data, Fd4Options());
  const std::filesystem::path report = dir / "report";
  const validation::ReportOutcome outcome = validation::WriteReport(result, data, report);
  for (const char* name : {"metrics.csv", "series.csv", "series.dat", "plot_x.gp", "plot_v.gp",
                           sysid::ReportDirectory::kMarker}) {
    BOOST_TEST(std::filesystem::exists(report / name), name);
  }
  if (outcome.plots_made) {
    BOOST_TEST(std::filesystem::exists(report / "x.png"));
  } else {
    BOOST_TEST(!outcome.note.empty());
  }
  // Only the report itself is left beside it: no temporary directories.
  int entries = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir.path())) ++entries;
  BOOST_TEST(entries == 1);
  // series.csv reads back with the measured column equal to the data.
  const sysid::Table table = sysid::ReadCsv(report / "series.csv");
  BOOST_TEST(table.num_rows() == data.num_samples());
  const int measured = table.ColumnIndex("x_measured");
  BOOST_REQUIRE(measured >= 0);
  BOOST_TEST(table.values(17, measured) == data.episodes[0].x(17, 0));
  BOOST_TEST(table.ColumnIndex("v_residual") >= 0);

  // A second report into it: our files are replaced, a file of ours that the new report does
  // not write is removed, and a file the user put there is left alone.
  test_util::WriteText(report / "my notes.txt", "mine\n");
  test_util::WriteText(report / "metrics.csv", "old\n");
  test_util::WriteText(report / "plot_old.gp", "old\n");
  std::string marker = test_util::ReadText(report / sysid::ReportDirectory::kMarker);
  test_util::WriteText(report / sysid::ReportDirectory::kMarker, marker + "plot_old.gp\n");
  validation::WriteReport(result, data, report);
  BOOST_TEST(test_util::ReadText(report / "my notes.txt") == "mine\n");
  BOOST_TEST(test_util::ReadText(report / "metrics.csv") != "old\n");
  BOOST_TEST(!std::filesystem::exists(report / "plot_old.gp"));
}

// A directory that holds files of the user's but no marker is refused, and nothing in it changes.
BOOST_AUTO_TEST_CASE(report_into_a_directory_of_other_files_is_refused_untouched) {
  const TempDir dir("compare_report_foreign");
  test_util::WriteText(dir / "data.csv", "t,x\n0,1\n");
  std::filesystem::create_directories(dir / "results");
  const sysid::Trajectory data = OscillatorData();
  const validation::Comparison result = validation::Compare(Oscillator(1.0), data, Fd4Options());
  BOOST_CHECK_EXCEPTION(validation::WriteReport(result, data, dir.path()), std::invalid_argument,
                        MessageContains("not a sindy report"));
  BOOST_TEST(test_util::ReadText(dir / "data.csv") == "t,x\n0,1\n");
  BOOST_TEST(std::filesystem::is_directory(dir / "results"));
  int entries = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir.path())) ++entries;
  BOOST_TEST(entries == 2);  // no staging directory left either
}

BOOST_AUTO_TEST_CASE(report_into_a_file_path_is_an_error_naming_it) {
  const TempDir dir("compare_report_file");
  test_util::WriteText(dir / "taken", "x");
  const sysid::Trajectory data = OscillatorData();
  const validation::Comparison result = validation::Compare(Oscillator(1.0), data, Fd4Options());
  BOOST_CHECK_EXCEPTION(validation::WriteReport(result, data, dir / "taken"), std::invalid_argument,
                        MessageContains("taken: exists and is not a directory"));
  BOOST_TEST(test_util::ReadText(dir / "taken") == "x");
}

// The failure this guards against: the model's free run stops at t ≈ 1 (an infinite state), the
// baseline's runs to t = 1.9, and each used to be scored on its own samples (9 against 19): two
// fits of different stretches of the data side by side. Beside a baseline both are scored on the
// samples where both predictions exist, and the early stop is named.
BOOST_AUTO_TEST_CASE(baseline_and_model_are_scored_on_the_same_samples) {
  const sysid::Trajectory data = DecayData();
  validation::CompareOptions options;
  options.horizons = {1, 5};
  const validation::BaselineComparison result =
      validation::CompareWithBaseline(Quadratic(1.0), data, Quadratic(-1.0), data, options);

  // Where the model's free run stops: t = 1.0 (sample 10) cannot be finite, and ERK at rtol 1e-8
  // reaches t = 0.9 (x = 10) with ease (prediction_test's integrator_failure_counts_as_divergence
  // measures the same run), so rows 0..9 hold a state.
  const Eigen::MatrixXd& escaping = result.model.free_runs.at(0).states;
  long reached = 0;
  while (reached < escaping.rows() && std::isfinite(escaping(reached, 0))) ++reached;
  BOOST_TEST_REQUIRE(reached == 10);
  // Alone, each is scored on its own samples (sample 0, the initial condition, never counts).
  BOOST_TEST(result.model.states.at(0).simulation.samples == reached - 1);
  BOOST_TEST(result.baseline.states.at(0).simulation.samples == 19);

  // Side by side: the same samples for both, per prediction kind.
  BOOST_TEST_REQUIRE(result.states.size() == 1u);
  const validation::PairedState& x = result.states[0];
  BOOST_TEST(x.name == "x");
  BOOST_TEST(x.model.simulation.samples == reached - 1);
  BOOST_TEST(x.baseline.simulation.samples == reached - 1);
  BOOST_TEST(x.model.one_step.samples == x.baseline.one_step.samples);
  BOOST_REQUIRE(x.model.k_step.size() == 2u);
  for (std::size_t h = 0; h < 2; ++h) {
    BOOST_TEST(x.model.k_step[h].samples == x.baseline.k_step[h].samples);
  }
  // The baseline's paired free-run RMSE is its RMSE over exactly samples 1..9, recomputed here;
  // the same sums in another order, so equal to rounding (1e-12 relative).
  const Eigen::MatrixXd& exact = result.baseline.free_runs.at(0).states;
  double squares = 0.0;
  for (long k = 1; k < reached; ++k) {
    squares += std::pow(exact(k, 0) - data.episodes[0].x(k, 0), 2);
  }
  const double rmse = std::sqrt(squares / static_cast<double>(reached - 1));
  BOOST_TEST(x.baseline.simulation.rmse == rmse, boost::test_tools::tolerance(1e-12));
  // The exact model at rtol 1e-8: both its RMSEs are integration error, far below the data's
  // values (0.5 to 1); they differ, being over different samples.
  BOOST_TEST(x.baseline.simulation.rmse < 1e-6);
  BOOST_TEST(result.baseline.states[0].simulation.rmse < 1e-6);

  // The flag: which model stopped, where, and that both are scored up to there.
  BOOST_TEST_REQUIRE(result.early_stops.size() == 1u);
  const validation::EarlyStop& stop = result.early_stops[0];
  BOOST_TEST((stop.which == validation::ComparedModel::kModel));
  BOOST_TEST(stop.episode_id == 0.0);
  BOOST_TEST(stop.samples_reached == reached);
  BOOST_TEST(stop.episode_samples == 20);
  BOOST_TEST(stop.last_time == data.episodes[0].t[reached - 1]);
  BOOST_TEST_REQUIRE(result.notes.size() == 1u);
  BOOST_TEST(result.notes[0].find("the model's free run of episode 0 stopped early after t = 0.9 "
                                  "(a finite state in 10 of its 20 samples") == 0,
             result.notes[0]);
  BOOST_TEST(result.notes[0].find("the free runs of both models are scored only up to there") !=
                 std::string::npos,
             result.notes[0]);

  // The JSON: "states" paired, "own_states" each alone, "early_stops" and "notes" added.
  const nlohmann::json doc = nlohmann::json::parse(validation::BaselineComparisonJson(result));
  BOOST_TEST(doc.at("states").at("x").at("simulation").at("samples").get<long>() == reached - 1);
  BOOST_TEST(doc.at("baseline").at("states").at("x").at("simulation").at("samples").get<long>() ==
             reached - 1);
  BOOST_TEST(doc.at("own_states").at("x").at("simulation").at("samples").get<long>() ==
             reached - 1);
  BOOST_TEST(
      doc.at("baseline").at("own_states").at("x").at("simulation").at("samples").get<long>() == 19);
  const auto five_step = [](const nlohmann::json& side) {
    return side.at("states").at("x").at("k_step").at("5").at("samples").get<long>();
  };
  BOOST_TEST(five_step(doc) == five_step(doc.at("baseline")));
  BOOST_TEST(doc.at("free_runs").size() == 1u);  // ComparisonJson's keys stay
  BOOST_TEST_REQUIRE(doc.at("early_stops").size() == 1u);
  const nlohmann::json& flag = doc["early_stops"][0];
  BOOST_TEST(flag.at("run").get<std::string>() == "model");
  BOOST_TEST(flag.at("samples_reached").get<long>() == reached);
  BOOST_TEST(flag.at("last_time").get<double>() == data.episodes[0].t[reached - 1]);
  BOOST_TEST(doc.at("notes").size() == 1u);

  // The other way round, the flag names the baseline.
  const validation::BaselineComparison swapped =
      validation::CompareWithBaseline(Quadratic(-1.0), data, Quadratic(1.0), data, options);
  BOOST_TEST_REQUIRE(swapped.early_stops.size() == 1u);
  BOOST_TEST((swapped.early_stops[0].which == validation::ComparedModel::kBaseline));
  BOOST_TEST(swapped.states.at(0).model.simulation.samples == reached - 1);
  BOOST_TEST(swapped.states.at(0).baseline.simulation.samples == reached - 1);
  BOOST_TEST(swapped.notes.at(0).find("the baseline's free run of episode 0 stopped early") == 0,
             swapped.notes.at(0));
}

// Two runs that both reach the end are scored on all samples, as each alone: the paired numbers
// are then exactly Compare()'s.
BOOST_AUTO_TEST_CASE(baseline_without_early_stops_scores_as_compare_does) {
  const sysid::Trajectory data = OscillatorData();
  const validation::BaselineComparison result = validation::CompareWithBaseline(
      Oscillator(1.0), data, Oscillator(1.04), data, Fd4Options());
  BOOST_TEST(result.early_stops.empty());
  BOOST_TEST(result.notes.empty());
  BOOST_REQUIRE(result.states.size() == 2u);
  for (std::size_t s = 0; s < 2; ++s) {
    const validation::PairedState& state = result.states[s];
    const validation::StateComparison& own = result.model.states[s];
    const validation::StateComparison& old = result.baseline.states[s];
    BOOST_TEST(state.model.simulation.rmse == own.simulation.rmse);
    BOOST_TEST(state.model.simulation.samples == own.simulation.samples);
    BOOST_TEST(state.baseline.simulation.rmse == old.simulation.rmse);
    BOOST_TEST(state.baseline.one_step.fit_percent == old.one_step.fit_percent);
    BOOST_TEST(state.baseline.k_step[1].rmse == old.k_step[1].rmse);
    BOOST_TEST(state.baseline.derivative_r_squared == old.derivative_r_squared);
  }
}

BOOST_AUTO_TEST_CASE(baseline_data_must_hold_the_same_samples) {
  validation::CompareOptions options;
  options.horizons = {1};
  BOOST_CHECK_EXCEPTION(
      validation::CompareWithBaseline(Quadratic(-1.0), DecayData(20), Quadratic(-1.0),
                                      DecayData(19), options),
      std::invalid_argument,
      MessageContains("CompareWithBaseline: episode 0 of the baseline's data has 19 samples but "
                      "the model's has 20; both models must be scored on the same samples"));
  sysid::Trajectory shifted = DecayData(20);
  shifted.episodes[0].t[3] += 0.01;
  BOOST_CHECK_EXCEPTION(
      validation::CompareWithBaseline(Quadratic(-1.0), DecayData(20), Quadratic(-1.0), shifted,
                                      options),
      std::invalid_argument, MessageContains("CompareWithBaseline: sample 3 of episode 0 is at t"));
}

BOOST_AUTO_TEST_CASE(options_reject_bad_horizons) {
  validation::CompareOptions options;
  options.horizons = {5, 0};
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("CompareOptions::horizons contains 0"));
  options.horizons.clear();
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("CompareOptions::horizons is empty"));
}

BOOST_AUTO_TEST_SUITE_END()
