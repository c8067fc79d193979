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
