// Tests of validation/prediction.hpp: the fit and RMSE against hand-computed values, perfect and
// perturbed models against closed forms, divergence detection and the derivative R².
#include "validation/prediction.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <random>

#include "exact_coulomb.hpp"
#include "test_util.hpp"

using test_util::MessageContains;

namespace {

// A model over the given terms; coefficients is F × n (one column per state).
sysid::SparseModel Model(sysid::TimeKind time, double dt, std::vector<std::string> states,
                         std::vector<std::string> controls, std::vector<std::string> terms,
                         Eigen::MatrixXd coefficients) {
  return sysid::SparseModel(time, dt, std::move(states), std::move(controls),
                            sysid::Library::FromStrings(terms), std::move(coefficients));
}

sysid::Trajectory OneEpisode(std::vector<std::string> states, std::vector<std::string> controls,
                             Eigen::VectorXd t, Eigen::MatrixXd x, Eigen::MatrixXd u) {
  sysid::Trajectory data;
  data.source = "test";
  data.state_names = std::move(states);
  data.control_names = std::move(controls);
  sysid::Episode episode;
  episode.t = std::move(t);
  episode.x = std::move(x);
  episode.u = std::move(u);
  data.episodes.push_back(std::move(episode));
  return data;
}

// Seeded uniform controls in [-1, 1].
Eigen::MatrixXd RandomControls(long rows, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::MatrixXd u(rows, 1);
  for (long k = 0; k < rows; ++k) u(k, 0) = uniform(rng);
  return u;
}

// x[k+1] = a x[k] + u[k] from x0 = 1, k = 0..N-1; t_k = k.
sysid::Trajectory DiscreteData(double a, long num, unsigned seed) {
  const Eigen::MatrixXd u = RandomControls(num, seed);
  Eigen::MatrixXd x(num, 1);
  x(0, 0) = 1.0;
  for (long k = 0; k + 1 < num; ++k) x(k + 1, 0) = a * x(k, 0) + u(k, 0);
  return OneEpisode({"x"}, {"u"}, Eigen::VectorXd::LinSpaced(num, 0.0, num - 1.0), x, u);
}

sysid::SparseModel DiscreteModel(double a) {
  Eigen::MatrixXd xi(2, 1);
  xi << a, 1.0;
  return Model(sysid::TimeKind::kDiscrete, 1.0, {"x"}, {"u"}, {"x", "u"}, xi);
}

// dx/dt = -x + u with u held over each sample: exactly x[k+1] = e^{-h} x[k] + (1 - e^{-h}) u[k].
sysid::Trajectory FirstOrderZohData(long num, double h, unsigned seed) {
  const Eigen::MatrixXd u = RandomControls(num, seed);
  Eigen::MatrixXd x(num, 1);
  x(0, 0) = 0.5;
  const double decay = std::exp(-h);
  for (long k = 0; k + 1 < num; ++k) x(k + 1, 0) = decay * x(k, 0) + (1.0 - decay) * u(k, 0);
  Eigen::VectorXd t(num);
  for (long k = 0; k < num; ++k) t[k] = k * h;
  return OneEpisode({"x"}, {"u"}, t, x, u);
}

sysid::SparseModel FirstOrderModel(double rate) {
  Eigen::MatrixXd xi(2, 1);
  xi << -rate, 1.0;
  return Model(sysid::TimeKind::kContinuous, 0.0, {"x"}, {"u"}, {"x", "u"}, xi);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(prediction)

// compare's own path for a model with sign(v): a SparseModel of the mass with Coulomb friction
// (m = 2, μ = 1: x' = v, v' = F/2 − sign(v)/2), its k-step windows (RK4 with event location and
// sliding) and its free run (CVODE with root finding), against the exact piecewise solution of
// tests/exact_coulomb.hpp under a force that is sometimes below the friction and sometimes above.
BOOST_AUTO_TEST_CASE(a_coulomb_model_predicts_the_exact_stick_slip_solution) {
  Eigen::VectorXd times;
  Eigen::MatrixXd force;
  test_util::CoulombDrive(times, force);
  const Eigen::MatrixXd exact = test_util::ExactCoulomb(2.0, 1.0, times, force.col(0), 0.0, 0.0);
  long stuck = 0;
  for (Eigen::Index k = 1; k < exact.rows(); ++k) stuck += exact(k, 1) == 0.0;
  BOOST_TEST_REQUIRE(stuck > 10);  // it sticks, and it slips
  BOOST_TEST_REQUIRE(stuck < exact.rows() - 20);
  const sysid::Trajectory data = OneEpisode({"x", "v"}, {"F"}, times, exact, force);
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(3, 2);
  xi(0, 0) = 1.0;                    // x' = v
  xi(1, 1) = 0.5, xi(2, 1) = -0.5;   // v' = F/m − (μ/m) sign(v)
  const sysid::SparseModel model = Model(sysid::TimeKind::kContinuous, 0.05, {"x", "v"}, {"F"},
                                         {"v", "F", "sign(v)"}, xi);
  BOOST_TEST_REQUIRE(model.switch_dim() == 1);
  validation::PredictionOptions options;
  options.relative_tolerance = 1e-11;
  options.absolute_tolerance = 1e-12;
  const validation::KStepPredictions windows = validation::PredictKStep(model, data, {1, 10, 50}, options);
  BOOST_TEST(windows.failed_windows == 0);
  // RK4 integrates the piecewise quadratic x and linear v exactly; what remains is the event
  // times' location (1e-12 of a step) and roundoff.
  for (std::size_t h = 0; h < windows.horizons.size(); ++h) {
    const Eigen::MatrixXd& predicted = windows.predicted[h].front();
    double worst = 0.0;
    for (Eigen::Index k = 0; k < predicted.rows(); ++k) {
      if (predicted.row(k).allFinite()) worst = std::max(worst, (predicted.row(k) - exact.row(k)).cwiseAbs().maxCoeff());
    }
    BOOST_TEST(worst < 1e-9, windows.horizons[h] << "-step windows: max error " << worst);
  }
  // The free run: rtol 1e-11 over 10 s with about 60 events, as the OdeSystem test.
  const std::vector<validation::FreeRun> runs = validation::SimulateEpisodes(model, data, options);
  BOOST_TEST_REQUIRE(runs.size() == 1u);
  BOOST_TEST_REQUIRE(!runs.front().diverged(), runs.front().message);
  BOOST_TEST(runs.front().method_reason.find("event location") != std::string::npos);
  const double free_error = (runs.front().states - exact).cwiseAbs().maxCoeff();
  BOOST_TEST(free_error < 1e-7, "free run: max error " << free_error);
  // Stuck samples stay exactly stuck (v' = 0 on the sliding surface, to roundoff).
  for (Eigen::Index k = 1; k < exact.rows(); ++k) {
    if (exact(k, 1) == 0.0 && exact(k - 1, 1) == 0.0) {
      BOOST_TEST(std::abs(runs.front().states(k, 1)) < 1e-12, "sample " << k);
    }
  }
}

// y = [1 2 3 4], ŷ = [1 2 3 5]: ‖y − ŷ‖ = 1, ‖y − 2.5‖ = √5, so fit = 100(1 − 1/√5) and
// RMSE = √(1/4) = 0.5.
BOOST_AUTO_TEST_CASE(fit_and_rmse_match_hand_computed_values) {
  Eigen::VectorXd y(4), y_hat(4);
  y << 1, 2, 3, 4;
  y_hat << 1, 2, 3, 5;
  BOOST_TEST(validation::FitPercent(y, y_hat) == 100.0 * (1.0 - 1.0 / std::sqrt(5.0)),
             boost::test_tools::tolerance(1e-14));  // a few roundings of O(1) numbers
  BOOST_TEST(validation::Rmse(y, y_hat) == 0.5, boost::test_tools::tolerance(1e-15));
  // The mean as the prediction scores 0; a constant measurement has no fit.
  BOOST_TEST(std::abs(validation::FitPercent(y, Eigen::VectorXd::Constant(4, 2.5))) < 1e-12);
  BOOST_TEST(std::isnan(validation::FitPercent(Eigen::VectorXd::Ones(3), Eigen::VectorXd::Zero(3))));
  BOOST_CHECK_EXCEPTION(validation::Rmse(y, Eigen::VectorXd::Zero(3)), std::invalid_argument,
                        MessageContains("4 measured values but 3 predicted"));
  // The fit is sysid's one definition (sysid/metrics.hpp), which rl's free-run gate uses too.
  BOOST_TEST((&validation::FitPercent == &sysid::FitPercent));
}

BOOST_AUTO_TEST_CASE(options_name_the_bad_field) {
  validation::PredictionOptions options;
  options.skip = -1;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("PredictionOptions::skip = -1"));
  options = {};
  options.divergence_factor = -0.5;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("PredictionOptions::divergence_factor"));
  options = {};
  options.rk4_substeps = -1;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("PredictionOptions::rk4_substeps"));
}

// The model that generated the data predicts it exactly, at every horizon and in a free run.
BOOST_AUTO_TEST_CASE(perfect_discrete_model_scores_100_percent) {
  const sysid::Trajectory data = DiscreteData(0.9, 300, 1);
  const sysid::SparseModel model = DiscreteModel(0.9);
  const validation::KStepPredictions k = validation::PredictKStep(model, data, {1, 10, 50});
  for (const auto& predicted : k.predicted) {
    for (const validation::ErrorMetrics& m : validation::ScorePredictions(data, predicted, 0)) {
      // The same arithmetic in the same order as the data generator: exact, up to the
      // evaluation order of the two terms (a few ulps of |x| <= 10).
      BOOST_TEST(m.rmse < 1e-13);
      BOOST_TEST(m.fit_percent == 100.0, boost::test_tools::tolerance(1e-10));
      BOOST_TEST(m.samples == 299);  // 300 samples; sample 0 is the initial condition, not scored
    }
  }
  const std::vector<validation::FreeRun> runs = validation::SimulateEpisodes(model, data);
  BOOST_TEST(!runs[0].diverged());
  BOOST_TEST(validation::ScorePredictions(data, {runs[0].states}, 0)[0].rmse < 1e-12);
}

// The continuous model of ZOH data: RK4 (8 sub-steps of h/8 = 0.0125 s; local error ~(0.0125)⁵/120
// ~ 3e-12 per step) and CVODE (rtol 1e-8) both reproduce the exact discretisation.
BOOST_AUTO_TEST_CASE(perfect_continuous_model_matches_exact_zoh_data_with_rk4_and_cvode) {
  const sysid::Trajectory data = FirstOrderZohData(200, 0.1, 2);
  const sysid::SparseModel model = FirstOrderModel(1.0);
  for (auto integrator : {validation::WindowIntegrator::kRk4, validation::WindowIntegrator::kCvode}) {
    validation::PredictionOptions options;
    options.window_integrator = integrator;
    const validation::KStepPredictions k = validation::PredictKStep(model, data, {1, 20}, options);
    BOOST_TEST(k.failed_windows == 0);
    for (const auto& predicted : k.predicted) {
      const validation::ErrorMetrics m = validation::ScorePredictions(data, predicted, 0)[0];
      // |x| <= 1; 20 steps of local error 1e-10 (RK4) or the CVODE tolerances: 1e-7 is ample.
      BOOST_TEST(m.rmse < 1e-7, validation::ToString(integrator) << " rmse " << m.rmse);
      BOOST_TEST(m.fit_percent > 100.0 - 1e-4);
    }
  }
  const std::vector<validation::FreeRun> runs = validation::SimulateEpisodes(model, data);
  BOOST_TEST(validation::ScorePredictions(data, {runs[0].states}, 0)[0].rmse < 1e-7);
}

// Model a' = 0.8 on data from a = 0.9: the prediction of x_k from x_{k-1} is off by exactly
// 0.1·x_{k-1}, so the one-step RMSE over k = 1..N-1 (skip 1: row 0 is x_0 itself) is
// 0.1·sqrt(mean of x_{k-1}²).
BOOST_AUTO_TEST_CASE(wrong_coefficient_gives_the_analytic_one_step_error) {
  const long num = 400;
  const sysid::Trajectory data = DiscreteData(0.9, num, 3);
  const validation::KStepPredictions k =
      validation::PredictKStep(DiscreteModel(0.8), data, {1});
  const validation::ErrorMetrics m = validation::ScorePredictions(data, k.predicted[0], 1)[0];
  const Eigen::VectorXd previous = data.episodes[0].x.col(0).head(num - 1);
  const double expected = 0.1 * std::sqrt(previous.squaredNorm() / (num - 1));
  BOOST_TEST(m.samples == num - 1);
  BOOST_TEST(m.rmse == expected, boost::test_tools::tolerance(1e-12));  // sums of 400 terms
}

// Errors compound: a model with a 5 % wrong pole predicts worse the further ahead it looks.
BOOST_AUTO_TEST_CASE(k_step_error_grows_with_the_horizon_for_a_perturbed_model) {
  const sysid::Trajectory data = FirstOrderZohData(500, 0.1, 4);
  const validation::KStepPredictions k =
      validation::PredictKStep(FirstOrderModel(1.05), data, {1, 3, 10, 30});
  double previous = 0.0;
  for (const auto& predicted : k.predicted) {
    const double rmse = validation::ScorePredictions(data, predicted, 30)[0].rmse;
    BOOST_TEST(rmse > previous);
    previous = rmse;
  }
}

// dx/dt = u with u linear between samples integrates exactly to the trapezoid rule. The linear
// hold reproduces it (RK4 is exact for a linear integrand); the zero-order hold is off by
// exactly h(u_{k+1} - u_k)/2 per step.
BOOST_AUTO_TEST_CASE(linear_hold_reproduces_interpolated_inputs_and_zoh_does_not) {
  const long num = 100;
  const double h = 0.2;
  const Eigen::MatrixXd u = RandomControls(num, 5);
  Eigen::MatrixXd x(num, 1);
  x(0, 0) = 0.0;
  for (long k = 0; k + 1 < num; ++k) x(k + 1, 0) = x(k, 0) + h * 0.5 * (u(k, 0) + u(k + 1, 0));
  Eigen::VectorXd t(num);
  for (long k = 0; k < num; ++k) t[k] = k * h;
  const sysid::Trajectory data = OneEpisode({"x"}, {"u"}, t, x, u);
  Eigen::MatrixXd xi(1, 1);
  xi << 1.0;
  const sysid::SparseModel model =
      Model(sysid::TimeKind::kContinuous, 0.0, {"x"}, {"u"}, {"u"}, xi);
  validation::PredictionOptions linear;
  linear.control_hold = integrators::ControlHold::kLinear;
  const auto exact = validation::PredictKStep(model, data, {1}, linear).predicted[0];
  BOOST_TEST(validation::ScorePredictions(data, exact, 0)[0].rmse < 1e-14);  // a few roundings
  const auto held = validation::PredictKStep(model, data, {1}).predicted[0];
  double sum_sq = 0.0;
  for (long k = 1; k < num; ++k) {
    const double error = h * 0.5 * (u(k, 0) - u(k - 1, 0));
    sum_sq += error * error;
  }
  BOOST_TEST(validation::ScorePredictions(data, held, 1)[0].rmse ==
                 std::sqrt(sum_sq / (num - 1)),
             boost::test_tools::tolerance(1e-10));
}

// x[k+1] = 1.2 x[k] from 1 against data in [-1, 1]: the run diverges at the first k with
// 1.2^k > max + f·range, found here by direct search.
BOOST_AUTO_TEST_CASE(divergence_time_of_an_unstable_discrete_model) {
  const long num = 100;
  Eigen::MatrixXd x(num, 1);
  for (long k = 0; k < num; ++k) x(k, 0) = std::cos(0.3 * k);
  Eigen::VectorXd t(num);
  for (long k = 0; k < num; ++k) t[k] = 0.5 * k;
  const sysid::Trajectory data = OneEpisode({"x"}, {}, t, x, Eigen::MatrixXd(num, 0));
  Eigen::MatrixXd xi(1, 1);
  xi << 1.2;
  const sysid::SparseModel model = Model(sysid::TimeKind::kDiscrete, 0.5, {"x"}, {}, {"x"}, xi);
  validation::PredictionOptions options;
  options.divergence_factor = 0.5;
  const double high = x.maxCoeff() + 0.5 * (x.maxCoeff() - x.minCoeff());
  long expected = 0;
  while (std::pow(1.2, expected) <= high) ++expected;
  const validation::FreeRun run = validation::SimulateEpisodes(model, data, options)[0];
  BOOST_REQUIRE(run.diverged());
  BOOST_TEST(*run.divergence_sample == expected);
  BOOST_TEST(*run.divergence_time == t[expected]);
  BOOST_TEST(run.status == integrators::SimulationStatus::kSuccess);
}

// dx/dt = x² from 1 is 1/(1 − t), which blows up at t = 1: with a band too wide to leave before
// (f = 100: x may reach 101, x(0.9) = 10), the integrator's failure is the divergence, just
// before t = 1.
BOOST_AUTO_TEST_CASE(integrator_failure_counts_as_divergence) {
  const long num = 20;
  Eigen::VectorXd t(num);
  for (long k = 0; k < num; ++k) t[k] = 0.1 * k;
  Eigen::MatrixXd x(num, 1);
  for (long k = 0; k < num; ++k) x(k, 0) = 1.0 + (k % 2);  // data in [1, 2]
  const sysid::Trajectory data = OneEpisode({"x"}, {}, t, x, Eigen::MatrixXd(num, 0));
  Eigen::MatrixXd xi(1, 1);
  xi << 1.0;
  const sysid::SparseModel model =
      Model(sysid::TimeKind::kContinuous, 0.0, {"x"}, {}, {"x^2"}, xi);
  validation::PredictionOptions options;
  options.divergence_factor = 100.0;
  const validation::FreeRun run = validation::SimulateEpisodes(model, data, options)[0];
  BOOST_REQUIRE(run.diverged());
  BOOST_TEST(run.status != integrators::SimulationStatus::kSuccess);
  BOOST_TEST(*run.divergence_time > 0.9);
  BOOST_TEST(*run.divergence_time <= 1.0 + 1e-9);
  BOOST_TEST(*run.divergence_sample == 10);  // t = 1.0 was never reached
  BOOST_TEST(std::isnan(run.states(10, 0)));
  // The samples before the blow-up follow 1/(1 − t) (the integrator's tolerances, 1e-8 relative).
  BOOST_TEST(run.states(5, 0) == 2.0, boost::test_tools::tolerance(1e-6));
}

// On samples of x(t) = sin t, v = cos t, the exact model x' = v, v' = −x has derivative R² near 1
// (fd4 error ~h⁴/30 at h = 0.01); a model v' = 0 explains none of v' (R² ≤ 0).
BOOST_AUTO_TEST_CASE(derivative_r_squared_of_exact_and_wrong_models) {
  const long num = 700;
  Eigen::VectorXd t(num);
  Eigen::MatrixXd x(num, 2);
  for (long k = 0; k < num; ++k) {
    t[k] = 0.01 * k;
    x(k, 0) = std::sin(t[k]);
    x(k, 1) = std::cos(t[k]);
  }
  const sysid::Trajectory data = OneEpisode({"x", "v"}, {}, t, x, Eigen::MatrixXd(num, 0));
  Eigen::MatrixXd exact(2, 2);
  exact << 0, -1, 1, 0;  // rows: terms x, v; columns: x', v'
  const sysid::SparseModel good =
      Model(sysid::TimeKind::kContinuous, 0.0, {"x", "v"}, {}, {"x", "v"}, exact);
  sysid::DerivativeOptions fd4;
  fd4.method = sysid::DerivativeOptions::Method::kFiniteDifference4;
  const Eigen::VectorXd r2 = validation::DerivativeRSquared(good, data, fd4);
  BOOST_TEST(r2[0] > 1.0 - 1e-12);
  BOOST_TEST(r2[1] > 1.0 - 1e-12);
  Eigen::MatrixXd wrong = exact;
  wrong(0, 1) = 0.0;
  const sysid::SparseModel bad =
      Model(sysid::TimeKind::kContinuous, 0.0, {"x", "v"}, {}, {"x", "v"}, wrong);
  BOOST_TEST(validation::DerivativeRSquared(bad, data, fd4)[1] <= 0.0);
  BOOST_CHECK_EXCEPTION(validation::DerivativeRSquared(DiscreteModel(0.5), DiscreteData(0.5, 10, 1), fd4),
                        std::invalid_argument, MessageContains("discrete"));
}

BOOST_AUTO_TEST_CASE(recorded_derivative_comes_from_the_model_provenance) {
  const sysid::SparseModel model = FirstOrderModel(1.0);
  const std::string text = model.ToJson(R"({"provenance": {"derivative": "savgol:11:3"}})");
  const auto recorded =
      validation::RecordedDerivative(sysid::SparseModel::FromJson(text, "m.json"));
  BOOST_REQUIRE(recorded.has_value());
  BOOST_TEST(sysid::ToString(*recorded) == "savgol:11:3");
  BOOST_TEST(recorded->window == 11);
  BOOST_TEST(!validation::RecordedDerivative(model).has_value());
  const std::string none = model.ToJson(R"({"provenance": {"derivative": "none"}})");
  BOOST_TEST(!validation::RecordedDerivative(sysid::SparseModel::FromJson(none, "m.json")));
}

BOOST_AUTO_TEST_CASE(rejects_data_with_other_signals_and_bad_horizons) {
  sysid::Trajectory data = DiscreteData(0.9, 20, 1);
  data.state_names = {"y"};
  BOOST_CHECK_EXCEPTION(validation::PredictKStep(DiscreteModel(0.9), data, {1}),
                        std::invalid_argument, MessageContains("the model needs states [x]"));
  BOOST_CHECK_EXCEPTION(validation::PredictKStep(DiscreteModel(0.9), DiscreteData(0.9, 20, 1), {0}),
                        std::invalid_argument, MessageContains("horizon 0"));
}

BOOST_AUTO_TEST_SUITE_END()
