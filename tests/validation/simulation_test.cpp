// Tests of validation/simulation.hpp: free runs on data against exact iterations and closed
// forms, the free-run error, the sample times of --steps / --t-end / --dt, partial results and
// the failure message, and the errors for bad options and mismatched inputs.
#include "validation/simulation.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <string>
#include <vector>

#include "test_util.hpp"

using test_util::MessageContains;

namespace {

sysid::SparseModel Model(sysid::TimeKind time, double dt, std::vector<std::string> states,
                         std::vector<std::string> controls, std::vector<std::string> terms,
                         Eigen::MatrixXd coefficients) {
  return sysid::SparseModel(time, dt, std::move(states), std::move(controls),
                            sysid::Library::FromStrings(terms), std::move(coefficients));
}

// x[k+1] = 0.5 x[k] + u[k], sampled every 0.25 s.
sysid::SparseModel HalvingModel() {
  Eigen::MatrixXd xi(2, 1);
  xi << 0.5, 1.0;
  return Model(sysid::TimeKind::kDiscrete, 0.25, {"x"}, {"u"}, {"x", "u"}, xi);
}

// An episode of the halving map from x0 with u_k = (k mod 3) / 4, t_k = t0 + 0.25 k: every value
// is a dyadic fraction, so the iteration is exact in double.
sysid::Episode HalvingEpisode(double id, double x0, double t0, long num) {
  sysid::Episode e;
  e.id = id;
  e.t.resize(num);
  e.x.resize(num, 1);
  e.u.resize(num, 1);
  double x = x0;
  for (long k = 0; k < num; ++k) {
    e.t[k] = t0 + 0.25 * static_cast<double>(k);
    e.u(k, 0) = static_cast<double>(k % 3) / 4.0;
    e.x(k, 0) = x;
    x = 0.5 * x + e.u(k, 0);
  }
  return e;
}

sysid::Trajectory Data(std::vector<sysid::Episode> episodes) {
  sysid::Trajectory data;
  data.source = "data.csv";
  data.state_names = {"x"};
  data.control_names = {"u"};
  data.episodes = std::move(episodes);
  return data;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(simulate_on_data)

// Two episodes of data that the model generated: the free runs reproduce them exactly, the table
// holds episode, t, x run after run, and the error is zero over the scored samples.
BOOST_AUTO_TEST_CASE(a_discrete_model_reproduces_its_own_data_exactly) {
  const sysid::Trajectory data =
      Data({HalvingEpisode(3.0, 1.0, 0.0, 12), HalvingEpisode(7.0, -2.0, 0.5, 9)});
  const validation::SimulationOnData sim =
      validation::SimulateOnData(HalvingModel(), data, validation::SimulationOptions{});
  BOOST_TEST(sim.ok());
  BOOST_TEST(sim.message.empty());
  const std::vector<std::string> columns = {"episode", "t", "x"};
  BOOST_TEST(sim.columns == columns, boost::test_tools::per_element());
  BOOST_TEST_REQUIRE(sim.values.rows() == 21);
  BOOST_TEST_REQUIRE(sim.runs.size() == 2u);
  long row = 0;
  for (const sysid::Episode& e : data.episodes) {
    for (long k = 0; k < e.num_samples(); ++k, ++row) {
      BOOST_TEST(sim.values(row, 0) == e.id);
      BOOST_TEST(sim.values(row, 1) == e.t[k]);
      BOOST_TEST(sim.values(row, 2) == e.x(k, 0));
    }
  }
  BOOST_TEST_REQUIRE(sim.error.size() == 1u);
  BOOST_TEST(sim.error[0].rmse == 0.0);
  BOOST_TEST(sim.error[0].fit_percent == 100.0);
  BOOST_TEST(sim.error[0].samples == 11 + 8);  // sample 0 of each episode is never scored
}

// dx/dt = -2x against x(t) = exp(-2t): the default integrator (ERK for this non-stiff model) at
// rtol 1e-10 is within 1e-8 of the closed form (so would CVODE BDF be, whose global error is ~100x
// the local tolerance), and the error summary says so.
BOOST_AUTO_TEST_CASE(a_continuous_free_run_follows_the_closed_form) {
  Eigen::MatrixXd xi(1, 1);
  xi << -2.0;
  const sysid::SparseModel model =
      Model(sysid::TimeKind::kContinuous, 0.0, {"x"}, {}, {"x"}, xi);
  sysid::Trajectory data;
  data.source = "decay.csv";
  data.state_names = {"x"};
  sysid::Episode e;
  e.t = Eigen::VectorXd::LinSpaced(21, 0.0, 2.0);
  e.x = (-2.0 * e.t.array()).exp().matrix();
  e.u.resize(21, 0);
  data.episodes.push_back(e);
  validation::SimulationOptions options;
  options.integrator.relative_tolerance = 1e-10;
  options.integrator.absolute_tolerance = 1e-12;
  options.skip = 5;
  const validation::SimulationOnData sim = validation::SimulateOnData(model, data, options);
  BOOST_TEST_REQUIRE(sim.ok());
  const std::vector<std::string> columns = {"t", "x"};  // one run: no episode column
  BOOST_TEST(sim.columns == columns, boost::test_tools::per_element());
  BOOST_TEST_REQUIRE(sim.values.rows() == 21);
  for (long k = 0; k < 21; ++k) {
    BOOST_TEST(std::abs(sim.values(k, 1) - std::exp(-2.0 * e.t[k])) < 1e-8);
  }
  BOOST_TEST(sim.error[0].samples == 16);  // k = 5..20
  BOOST_TEST(sim.error[0].rmse < 1e-8);
  BOOST_TEST(sim.error[0].fit_percent > 99.9999);
  options.skip = -1;  // no error at all
  BOOST_TEST(validation::SimulateOnData(model, data, options).error.empty());
}

// --steps and --t-end cut runs with times; runs without get t_k = k·dt and zero controls.
BOOST_AUTO_TEST_CASE(sample_times_follow_steps_t_end_and_dt) {
  const sysid::SparseModel model = HalvingModel();
  const std::vector<validation::SimulationRun> from_data =
      validation::RunsFromData(Data({HalvingEpisode(0.0, 1.0, 1.0, 11)}));
  BOOST_TEST_REQUIRE(from_data.size() == 1u);
  BOOST_TEST(from_data[0].x0[0] == 1.0);
  validation::SimulationOptions options;
  options.steps = 4;
  std::vector<validation::SimulationRun> runs = from_data;
  validation::SetSampleTimes(model, options, runs);
  BOOST_TEST(runs[0].times.size() == 5);
  BOOST_TEST(runs[0].controls.rows() == 5);
  options.steps.reset();
  options.t_end = 0.6;  // t = 1, 1.25, 1.5 (t_0 + 0.6 = 1.6)
  runs = from_data;
  validation::SetSampleTimes(model, options, runs);
  BOOST_TEST(runs[0].times.size() == 3);
  BOOST_TEST(runs[0].times[2] == 1.5);

  // No times: the grid, from the model's dt or from options.dt.
  std::vector<validation::SimulationRun> grid = {{0.0, Eigen::VectorXd::Ones(1), {}, {}}};
  options.t_end = 1.0;
  validation::SetSampleTimes(model, options, grid);
  BOOST_TEST_REQUIRE(grid[0].times.size() == 5);  // 0, 0.25, ..., 1
  BOOST_TEST(grid[0].times[3] == 0.75);
  BOOST_TEST(grid[0].controls.rows() == 5);
  BOOST_TEST(grid[0].controls.cols() == 1);
  BOOST_TEST(grid[0].controls.isZero());
  grid = {{0.0, Eigen::VectorXd::Ones(1), {}, {}}};
  options.t_end.reset();
  options.steps = 3;
  options.dt = 0.1;
  validation::SetSampleTimes(model, options, grid);
  BOOST_TEST_REQUIRE(grid[0].times.size() == 4);
  BOOST_TEST(grid[0].times[3] == 3 * 0.1);  // k·dt, as `sindy simulate` writes it
  // The iteration from x = 1 with u = 0 halves.
  const validation::SimulationOnData sim = validation::SimulateRuns(model, grid, options);
  BOOST_TEST_REQUIRE(sim.values.rows() == 4);
  BOOST_TEST(sim.values(3, 1) == 0.125);
  BOOST_TEST(sim.error.empty());  // nothing measured
}

BOOST_AUTO_TEST_CASE(sample_time_errors_name_the_option) {
  const sysid::SparseModel model = HalvingModel();
  Eigen::MatrixXd xi(1, 1);
  xi << 1.0;
  const sysid::SparseModel no_dt = Model(sysid::TimeKind::kContinuous, 0.0, {"x"}, {}, {"x"}, xi);
  const auto check = [](const sysid::SparseModel& m, std::vector<validation::SimulationRun> runs,
                        const validation::SimulationOptions& options, const std::string& message) {
    BOOST_CHECK_EXCEPTION(validation::SetSampleTimes(m, options, runs), std::invalid_argument,
                          MessageContains(message));
  };
  const std::vector<validation::SimulationRun> grid = {{0.0, Eigen::VectorXd::Ones(1), {}, {}}};
  validation::SimulationOptions options;
  check(model, grid, options, "give --steps N or --t-end T");
  options.t_end = -1.0;
  check(model, grid, options, "--t-end must be > 0");
  options.t_end = 0.1;
  check(model, grid, options, "--t-end is shorter than one step of 0.25");
  options.t_end.reset();
  options.steps = 3;
  check(no_dt, {{0.0, Eigen::VectorXd::Ones(1), {}, Eigen::MatrixXd(0, 0)}}, options,
        "the model has no sampling interval; give --dt");
  options.steps = 50;
  check(model, validation::RunsFromData(Data({HalvingEpisode(0.0, 1.0, 0.0, 11)})), options,
        "--steps 50: the data has only 10 steps");
}

BOOST_AUTO_TEST_CASE(invalid_options_name_the_option) {
  const auto check = [](const validation::SimulationOptions& options, const std::string& message) {
    BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument, MessageContains(message));
  };
  validation::SimulationOptions options;
  BOOST_CHECK_NO_THROW(options.Validate());
  options.steps = 0;
  check(options, "--steps 0: must be >= 1");
  options.steps = 5;
  options.t_end = 1.0;
  check(options, "give at most one of --steps and --t-end");
  options = {};
  options.dt = 0.0;
  check(options, "--dt 0: must be a finite number > 0");
  options = {};
  options.integrator.relative_tolerance = -1.0;
  check(options, "--rtol/--atol: ");
  // SimulateRuns and SimulateOnData check them too.
  const sysid::Trajectory data = Data({HalvingEpisode(0.0, 1.0, 0.0, 5)});
  BOOST_CHECK_EXCEPTION(validation::SimulateOnData(HalvingModel(), data, options),
                        std::invalid_argument, MessageContains("--rtol/--atol: "));
}

// x[k+1] = 1e30 x[k], v[k+1] = v[k] / 2 from (1, 1) overflows at k = 11 (t = 5.5): the samples
// k = 0..10 come back with the time, status and last state of the failure; a later run still
// runs, and the message names the episode of the first failure.
BOOST_AUTO_TEST_CASE(a_failed_run_keeps_its_samples_and_says_where_it_stopped) {
  Eigen::MatrixXd xi(2, 2);
  xi << 1e30, 0.0, 0.0, 0.5;
  const sysid::SparseModel model =
      Model(sysid::TimeKind::kDiscrete, 0.5, {"x", "v"}, {}, {"x", "v"}, xi);
  validation::SimulationOptions options;
  options.steps = 40;
  std::vector<validation::SimulationRun> runs = {
      {0.0, Eigen::Vector2d(0.0, 1.0), {}, {}}, {1.0, Eigen::Vector2d(1.0, 1.0), {}, {}},
      {2.0, Eigen::Vector2d(0.0, 2.0), {}, {}}};
  validation::SetSampleTimes(model, options, runs);
  const validation::SimulationOnData sim = validation::SimulateRuns(model, runs, options);
  BOOST_TEST(!sim.ok());
  BOOST_TEST(sim.status == integrators::SimulationStatus::kNonFinite);
  BOOST_TEST(sim.runs[0].ok());
  BOOST_TEST(!sim.runs[1].ok());
  BOOST_TEST(sim.runs[2].ok());
  BOOST_TEST_REQUIRE(sim.values.rows() == 41 + 11 + 41);
  // Ten roundings of a product: within 1e-13 relative.
  BOOST_TEST(sim.values(41 + 10, 2) == 1e300, boost::test_tools::tolerance(1e-13));
  BOOST_TEST(sim.values(41 + 10, 3) == std::ldexp(1.0, -10));  // exact halvings
  BOOST_TEST(sim.values(41 + 11, 0) == 2.0);  // the third run follows the partial second
  BOOST_TEST(sim.message.find("the simulation of episode 1 stopped at t = 5 (non-finite") == 0u,
             sim.message);
  BOOST_TEST(sim.message.find("last state: x=1e+300 v=0.000976562") != std::string::npos,
             sim.message);
  BOOST_TEST(sim.message.find("; 11 samples were computed before") != std::string::npos,
             sim.message);
  // Alone, the run's message names no episode.
  const validation::SimulationOnData one =
      validation::SimulateRuns(model, {runs[1]}, options);
  BOOST_TEST(one.message.find("the simulation stopped at t = 5") == 0u, one.message);
  BOOST_TEST(one.columns.front() == "t");
}

// dx/dt = x² from x(0) = 1 escapes at t = 1: the samples before it, and a solver failure.
BOOST_AUTO_TEST_CASE(a_continuous_escape_stops_before_the_singularity) {
  Eigen::MatrixXd xi(1, 1);
  xi << 1.0;
  const sysid::SparseModel model = Model(sysid::TimeKind::kContinuous, 0.0, {"x"}, {}, {"x^2"}, xi);
  validation::SimulationOptions options;
  options.t_end = 2.0;
  options.dt = 0.1;
  std::vector<validation::SimulationRun> runs = {{0.0, Eigen::VectorXd::Ones(1), {}, {}}};
  validation::SetSampleTimes(model, options, runs);
  const validation::SimulationOnData sim = validation::SimulateRuns(model, runs, options);
  BOOST_TEST(!sim.ok());
  BOOST_TEST_REQUIRE(sim.values.rows() == 10);  // t = 0, ..., 0.9
  for (long k = 0; k < 10; ++k) {
    const double t = sim.values(k, 0);
    // The integrator's local error control near the singularity (see
    // tests/apps/simulate_blowup_test.cpp).
    BOOST_TEST(sim.values(k, 1) == 1.0 / (1.0 - t), boost::test_tools::tolerance(1e-3));
  }
  BOOST_TEST(sim.message.find("stopped at t = ") != std::string::npos, sim.message);
}

BOOST_AUTO_TEST_CASE(mismatched_inputs_are_refused) {
  const sysid::SparseModel model = HalvingModel();
  validation::SimulationOptions options;
  options.steps = 3;
  // An initial state of the wrong size.
  std::vector<validation::SimulationRun> runs = {{0.0, Eigen::Vector2d(1.0, 2.0), {}, {}}};
  validation::SetSampleTimes(model, options, runs);
  BOOST_CHECK_EXCEPTION(validation::SimulateRuns(model, runs, options), std::invalid_argument,
                        MessageContains("run 0: the initial state has 2 values"));
  // Measurements for another number of runs.
  const sysid::Trajectory two =
      Data({HalvingEpisode(0.0, 1.0, 0.0, 5), HalvingEpisode(1.0, 1.0, 0.0, 5)});
  std::vector<validation::SimulationRun> one = validation::RunsFromData(two);
  one.pop_back();
  BOOST_CHECK_EXCEPTION(validation::SimulateRuns(model, one, {}, &two), std::invalid_argument,
                        MessageContains("data.csv: 2 episodes"));
  // Data of other signals, or sampled at another interval than the discrete model's.
  sysid::Trajectory other = two;
  other.state_names = {"y"};
  BOOST_CHECK_EXCEPTION(validation::SimulateOnData(model, other), std::invalid_argument,
                        MessageContains("not the model's"));
  sysid::Trajectory slow = two;
  for (sysid::Episode& e : slow.episodes) e.t *= 2.0;
  BOOST_CHECK_EXCEPTION(validation::SimulateOnData(model, slow), std::runtime_error,
                        MessageContains("sampled every 0.5"));
}

BOOST_AUTO_TEST_SUITE_END()
