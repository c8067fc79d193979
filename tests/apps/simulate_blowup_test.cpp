// Numerical failures are reported, not hidden: a learned model that blows up in `sindy simulate`
// ends with exit 1 and a message naming the time and the state, and the samples before the failure go to NAME.partial.EXT
// computed before; `sindy compare` names the time at which the free run diverges.
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "sysid/csv.hpp"
#include "sysid/model.hpp"
#include "sysid/trajectory.hpp"
#include "test_util.hpp"
#include "validation/simulation.hpp"

namespace {

using test_util::Quote;

using test_util::ReadText;
using test_util::RunSindy;
using test_util::TempDir;
using test_util::WriteText;

// The number after `prefix` in `text` (NaN if absent).
double NumberAfter(const std::string& text, const std::string& prefix) {
  const std::size_t pos = text.find(prefix);
  if (pos == std::string::npos) return NAN;
  return std::stod(text.substr(pos + prefix.size()));
}

}  // namespace

// dx/dt = x^2: from x(0) = 1, x(t) = 1 / (1 - t) escapes to infinity at t = 1.
const char* const kEscapeModel = R"({"format": "sindy-model", "version": 1, "time": "continuous",
 "state": ["x"], "control": [], "terms": ["x^2"], "coefficients": [[1]]})";

BOOST_AUTO_TEST_SUITE(simulate_blowup)

// x[k+1] = 1e30 x[k], v[k+1] = v[k] / 2 from (1, 1): x[k] = 1e30^k is finite up to k = 10
// (1e300 < DBL_MAX = 1.8e308) and overflows at k = 11, t = 11 * 0.5 = 5.5.
BOOST_AUTO_TEST_CASE(a_discrete_model_that_overflows_stops_with_the_time_and_the_state) {
  TempDir dir;
  WriteText(dir / "model.json",
            R"({"format": "sindy-model", "version": 1, "time": "discrete", "dt": 0.5,
 "state": ["x", "v"], "control": [], "terms": ["x", "v"], "coefficients": [[1e30, 0], [0, 0.5]]})");
  const auto out = dir / "sim.csv";
  const auto result = RunSindy("simulate " + Quote(dir / "model.json") +
                                   " --x0 1,1 --steps 40 -o " + Quote(out),
                               dir.path());
  BOOST_TEST(result.exit_code == 1, result.err);
  BOOST_TEST(result.err.find("t = 5.5") != std::string::npos, result.err);  // the time
  BOOST_TEST(result.err.find("not finite") != std::string::npos, result.err);
  BOOST_TEST(result.err.find("x=1e+300") != std::string::npos, result.err);  // the last state
  BOOST_TEST(result.err.find("11 samples") != std::string::npos, result.err);

  // The partial result goes beside the output, named so; the output itself is not written.
  BOOST_TEST(!std::filesystem::exists(out));
  BOOST_TEST(result.err.find("sim.partial.csv") != std::string::npos, result.err);
  const sysid::Table table = sysid::ReadCsv(dir / "sim.partial.csv");
  BOOST_TEST_REQUIRE(table.values.rows() == 11);  // k = 0..10, all finite
  for (Eigen::Index k = 0; k < 11; ++k) {
    const double kd = static_cast<double>(k);
    BOOST_TEST(table.values(k, 0) == 0.5 * kd);
    // k roundings of a product: relative error <= k * 2^-53 < 2e-15; 1e-13 leaves margin.
    BOOST_TEST(table.values(k, 1) == std::pow(1e30, kd), boost::test_tools::tolerance(1e-13));
    BOOST_TEST(table.values(k, 2) == std::ldexp(1.0, -static_cast<int>(k)));  // exact halvings
  }
}

// dx/dt = x^2 from x(0) = 1: x(t) = 1 / (1 - t), which blows up at t = 1.
BOOST_AUTO_TEST_CASE(a_continuous_model_with_a_finite_escape_time_stops_there) {
  TempDir dir;
  WriteText(dir / "model.json", kEscapeModel);
  const auto out = dir / "sim.csv";
  const auto result = RunSindy("simulate " + Quote(dir / "model.json") +
                                   " --x0 1 --t-end 2 --dt 0.1 -o " + Quote(out),
                               dir.path());
  BOOST_TEST(result.exit_code == 1, result.err);
  const double stopped = NumberAfter(result.err, "stopped at t = ");
  // The solver cannot pass the escape time t = 1 and gets past the last finite sample, t = 0.9.
  BOOST_TEST(stopped > 0.9, result.err);
  BOOST_TEST(stopped <= 1.0, result.err);
  BOOST_TEST(result.err.find("x=") != std::string::npos, result.err);

  BOOST_TEST(!std::filesystem::exists(out));
  const sysid::Table table = sysid::ReadCsv(dir / "sim.partial.csv");
  BOOST_TEST_REQUIRE(table.values.rows() == 10);  // t = 0, 0.1, ..., 0.9
  for (Eigen::Index k = 0; k < 10; ++k) {
    const double t = table.values(k, 0);
    BOOST_TEST(t == 0.1 * static_cast<double>(k), boost::test_tools::tolerance(1e-12));
    // The integrator's local error control; the error grows with x^2 toward the singularity (4e-6
    // at t = 0.9 with CVODE BDF, 2e-9 with the default ERK, whose failure after t = 0.9 makes BDF
    // repeat the last stretch); 1e-3 is far below the 10x change over the last samples.
    BOOST_TEST(table.values(k, 1) == 1.0 / (1.0 - t), boost::test_tools::tolerance(1e-3));
  }
}

// A failed run keeps the user's earlier result: the existing output is byte-identical after it.
BOOST_AUTO_TEST_CASE(a_failed_run_never_replaces_an_existing_output) {
  TempDir dir;
  WriteText(dir / "model.json", kEscapeModel);
  const auto out = dir / "earlier run.csv";
  WriteText(out, "t,x\n0,1\n");
  const auto result = RunSindy("simulate " + Quote(dir / "model.json") +
                                   " --x0 1 --t-end 2 --dt 0.1 -o " + Quote(out),
                               dir.path());
  BOOST_TEST(result.exit_code == 1, result.err);
  BOOST_TEST(ReadText(out) == "t,x\n0,1\n");
  BOOST_TEST(std::filesystem::exists(dir / "earlier run.partial.csv"));
  // A successful run replaces it as usual.
  const auto ok = RunSindy("simulate " + Quote(dir / "model.json") +
                               " --x0 1 --t-end 0.5 --dt 0.1 -o " + Quote(out),
                           dir.path());
  BOOST_TEST(ok.exit_code == 0, ok.err);
  BOOST_TEST(sysid::ReadCsv(out).values.rows() == 6);
}

// x[k+1] = 1.5 x[k] + 0.1 against data x[k] = k / 10 (k = 0..10): the free run from x = 0 leaves
// the data's range widened by one range per side, [-1, 2], at the first k where the recurrence
// exceeds 2, computed here by iterating it.
BOOST_AUTO_TEST_CASE(compare_reports_when_the_free_run_diverges) {
  TempDir dir;
  WriteText(dir / "model.json",
            R"({"format": "sindy-model", "version": 1, "time": "discrete", "dt": 0.5,
 "state": ["x"], "control": [], "terms": ["x", "1"], "coefficients": [[1.5, 0.1]]})");
  std::string csv = "t,x\n";
  for (int k = 0; k <= 10; ++k) {
    csv += sysid::FormatDouble(0.5 * k) + "," + sysid::FormatDouble(k / 10.0) + "\n";
  }
  WriteText(dir / "data.csv", csv);
  int first_outside = -1;
  double x = 0.0;
  for (int k = 1; k <= 10 && first_outside < 0; ++k) {
    x = 1.5 * x + 0.1;
    if (x < -1.0 || x > 2.0) first_outside = k;
  }
  BOOST_TEST_REQUIRE(first_outside == 6);  // 0.1, 0.25, 0.475, 0.8125, 1.31875, 2.078...
  const double expected_time = 0.5 * first_outside;

  const auto result = RunSindy(
      "compare " + Quote(dir / "model.json") + " " + Quote(dir / "data.csv") + " --json",
      dir.path());
  BOOST_TEST(result.exit_code == 1, result.err);
  BOOST_TEST(result.err.find("diverged at t = " + sysid::FormatDouble(expected_time)) !=
                 std::string::npos,
             result.err);
  const auto doc = nlohmann::json::parse(result.out);  // the metrics come before the failure
  BOOST_TEST_REQUIRE(doc["free_runs"].size() == 1u);
  BOOST_TEST(doc["free_runs"][0]["diverged"].get<bool>());
  BOOST_TEST(doc["free_runs"][0]["divergence_time"].get<double>() == expected_time);
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(simulate_library)

// The command is validation::SimulateOnData and sysid::FormatCsv: a C++ program gets the same
// samples (the same bytes), the same free-run error and the same failure message.
BOOST_AUTO_TEST_CASE(simulate_from_writes_what_simulate_on_data_returns) {
  TempDir dir;
  // x[k+1] = 0.9 x + 0.2 v + u, v[k+1] = -0.3 x + 0.95 v, against two noisy episodes.
  WriteText(dir / "model.json",
            R"({"format": "sindy-model", "version": 1, "time": "discrete", "dt": 0.5,
 "state": ["x", "v"], "control": ["u"], "terms": ["x", "v", "u"],
 "coefficients": [[0.9, 0.2, 1], [-0.3, 0.95, 0]]})");
  std::string csv = "episode,t,x,v,u\n";
  for (int e = 0; e < 2; ++e) {
    for (int k = 0; k < 15; ++k) {
      csv += std::to_string(e) + "," + sysid::FormatDouble(0.5 * k) + "," +
             sysid::FormatDouble(std::cos(0.3 * k + e)) + "," +
             sysid::FormatDouble(std::sin(0.2 * k) - e) + "," +
             sysid::FormatDouble(0.1 * std::cos(1.7 * k)) + "\n";
    }
  }
  WriteText(dir / "data.csv", csv);
  const auto result = RunSindy("simulate " + Quote(dir / "model.json") + " --from " +
                                   Quote(dir / "data.csv") + " --skip 2 --json -o " +
                                   Quote(dir / "sim.csv"),
                               dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);

  const sysid::SparseModel model = sysid::SparseModel::Load(dir / "model.json");
  sysid::TrajectoryColumns layout;
  layout.state = {"x", "v"};
  layout.control = {"u"};
  const sysid::Trajectory data = sysid::MakeTrajectory(sysid::ReadCsv(dir / "data.csv"), layout);
  validation::SimulationOptions options;
  options.skip = 2;
  const validation::SimulationOnData sim = validation::SimulateOnData(model, data, options);
  BOOST_TEST_REQUIRE(sim.ok());
  BOOST_TEST(ReadText(dir / "sim.csv") == sysid::FormatCsv(sim.columns, sim.values));
  const auto doc = nlohmann::json::parse(result.out);
  BOOST_TEST(doc["status"] == "success");
  BOOST_TEST(doc["free_run_error"]["x"]["rmse"].get<double>() == sim.error[0].rmse);
  BOOST_TEST(doc["free_run_error"]["v"]["fit_percent"].get<double>() == sim.error[1].fit_percent);
  BOOST_TEST(doc["free_run_error"]["v"]["samples"].get<long>() == sim.error[1].samples);
  BOOST_TEST(sim.error[1].samples == 2 * 13);  // k = 2..14 of each episode
}

BOOST_AUTO_TEST_CASE(a_failed_run_has_the_message_of_simulate_runs) {
  TempDir dir;
  WriteText(dir / "model.json", kEscapeModel);
  const auto result = RunSindy("simulate " + Quote(dir / "model.json") +
                                   " --x0 1 --t-end 2 --dt 0.1 -o " + Quote(dir / "sim.csv"),
                               dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 1, result.err);
  const sysid::SparseModel model = sysid::SparseModel::Load(dir / "model.json");
  validation::SimulationOptions options;
  options.t_end = 2.0;
  options.dt = 0.1;
  std::vector<validation::SimulationRun> runs = {{0.0, Eigen::VectorXd::Ones(1), {}, {}}};
  validation::SetSampleTimes(model, options, runs);
  const validation::SimulationOnData sim = validation::SimulateRuns(model, runs, options);
  BOOST_TEST_REQUIRE(!sim.ok());
  BOOST_TEST(result.err.find("sindy: failed: " + sim.message + "; ") == 0u, result.err);
  BOOST_TEST(ReadText(dir / "sim.partial.csv") == sysid::FormatCsv(sim.columns, sim.values));
}

BOOST_AUTO_TEST_SUITE_END()
