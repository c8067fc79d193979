// Tests of sysid/fit.hpp: the identification results the foundation must show, on systems whose
// coefficients are known exactly.
#include "sysid/fit.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <random>

#include "integrators/cvode.hpp"
#include "test_util.hpp"

using test_util::MessageContains;

namespace {

sysid::Trajectory OneEpisode(const std::vector<std::string>& states,
                             const std::vector<std::string>& controls, Eigen::VectorXd t,
                             Eigen::MatrixXd x, Eigen::MatrixXd u) {
  sysid::Trajectory trajectory;
  trajectory.source = "test";
  trajectory.state_names = states;
  trajectory.control_names = controls;
  sysid::Episode e;
  e.t = std::move(t);
  e.x = std::move(x);
  e.u = std::move(u);
  trajectory.episodes.push_back(std::move(e));
  return trajectory;
}

double Coefficient(const sysid::SparseModel& model, const std::string& term, int state) {
  const int j = model.library().IndexOf(term);
  BOOST_REQUIRE_MESSAGE(j >= 0, "no term " << term);
  return model.coefficients()(j, state);
}

// Checks that the model has exactly the expected non-zero coefficients, each within `tolerance`
// relative, and every other coefficient exactly zero.
void CheckSupport(const sysid::SparseModel& model,
                  const std::vector<std::tuple<std::string, int, double>>& expected,
                  double tolerance, bool relative) {
  Eigen::MatrixXd truth = Eigen::MatrixXd::Zero(model.library().size(), model.state_dim());
  for (const auto& [term, state, value] : expected) {
    const int j = model.library().IndexOf(term);
    BOOST_REQUIRE_MESSAGE(j >= 0, "no term " << term);
    truth(j, state) = value;
  }
  for (int j = 0; j < truth.rows(); ++j) {
    for (int k = 0; k < truth.cols(); ++k) {
      const double got = model.coefficients()(j, k);
      BOOST_TEST_INFO("term " << model.library().names()[j] << " in equation " << k);
      if (truth(j, k) == 0.0) {
        BOOST_TEST(got == 0.0);
      } else {
        const double error = std::abs(got - truth(j, k));
        BOOST_TEST(error <= tolerance * (relative ? std::abs(truth(j, k)) : 1.0),
                   "got " << got << ", true " << truth(j, k));
      }
    }
  }
}

}  // namespace

BOOST_AUTO_TEST_SUITE(fit)

// The paper's equation (12): a mass M under a force g, x' = v, v' = g/M.
BOOST_AUTO_TEST_CASE(mass_under_a_force_continuous_from_exact_derivatives) {
  const double mass = 2.5;
  const int n = 400;
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> force(-3.0, 3.0);
  // A smooth force g(t) = Σ a_i sin(ω_i t), integrated exactly: v and x in closed form.
  const double a[3] = {force(rng), force(rng), force(rng)};
  const double w[3] = {0.7, 1.9, 3.1};
  Eigen::VectorXd t(n);
  Eigen::MatrixXd x(n, 2), u(n, 1), dxdt(n, 2);
  for (int k = 0; k < n; ++k) {
    t[k] = 0.02 * k;
    double g = 0, v = 0.3, pos = -0.1 + 0.3 * t[k];
    for (int i = 0; i < 3; ++i) {
      g += a[i] * std::sin(w[i] * t[k]);
      v += a[i] / mass * (1 - std::cos(w[i] * t[k])) / w[i];
      pos += a[i] / mass * (t[k] / w[i] - std::sin(w[i] * t[k]) / (w[i] * w[i]));
    }
    x.row(k) << pos, v;
    u(k, 0) = g;
    dxdt.row(k) << v, g / mass;
  }
  const auto trajectory = OneEpisode({"x", "v"}, {"g"}, t, x, u);
  sysid::FitOptions options;
  options.stlsq.threshold = 0.01;
  const std::vector<Eigen::MatrixXd> derivatives{dxdt};
  const sysid::Library library = sysid::PolynomialLibrary({"x", "v", "g"}, 2);
  const auto fit = sysid::FitModel(trajectory, library, options, &derivatives);
  // Exact data: the only error is rounding amplified by the conditioning of a 10-term library
  // (κ ~ 1e3), well inside the required 1e-8.
  CheckSupport(fit.model, {{"v", 0, 1.0}, {"g", 1, 1.0 / mass}}, 1e-8, false);
}

BOOST_AUTO_TEST_CASE(mass_under_a_force_discrete_from_an_exact_zero_order_hold_map) {
  // With the force held over each step of length h: v[k+1] = v + (h/M) g, x[k+1] = x + h v +
  // (h²/2M) g. The coefficients 1, h/M and h²/(2M) carry 1/M exactly.
  const double mass = 2.5, h = 0.05;
  const int n = 200;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> force(-2.0, 2.0);
  Eigen::VectorXd t(n);
  Eigen::MatrixXd x(n, 2), u(n, 1);
  x.row(0) << 0.2, -0.4;
  for (int k = 0; k < n; ++k) {
    t[k] = h * k;
    u(k, 0) = force(rng);
    if (k + 1 < n) {
      x(k + 1, 0) = x(k, 0) + h * x(k, 1) + h * h / (2 * mass) * u(k, 0);
      x(k + 1, 1) = x(k, 1) + h / mass * u(k, 0);
    }
  }
  const auto trajectory = OneEpisode({"x", "v"}, {"g"}, t, x, u);
  sysid::FitOptions options;
  options.time = sysid::TimeKind::kDiscrete;
  options.stlsq.threshold = 1e-4;
  const auto fit = sysid::FitModel(trajectory, sysid::PolynomialLibrary({"x", "v", "g"}, 2), options);
  CheckSupport(fit.model,
               {{"x", 0, 1.0}, {"v", 0, h}, {"g", 0, h * h / (2 * mass)}, {"v", 1, 1.0},
                {"g", 1, h / mass}},
               1e-8, false);
  BOOST_TEST(std::abs(fit.model.dt() - h) < 1e-15);
  // 1/M read back from the velocity equation.
  BOOST_TEST(std::abs(Coefficient(fit.model, "g", 1) / h - 1.0 / mass) < 1e-8);
}

BOOST_AUTO_TEST_CASE(lorenz_from_a_clean_cvode_trajectory) {
  const double sigma = 10.0, rho = 28.0, beta = 8.0 / 3.0;
  const integrators::FunctionOde lorenz(
      3, 0, [&](double, const auto& s, const auto&, auto out) {
        out[0] = sigma * (s[1] - s[0]);
        out[1] = s[0] * (rho - s[2]) - s[1];
        out[2] = s[0] * s[1] - beta * s[2];
      });
  integrators::CvodeOptions cvode;
  cvode.relative_tolerance = 1e-12;
  cvode.absolute_tolerance = 1e-12;
  const int n = 5001;  // 10 s at dt = 0.002
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(n, 0.0, 10.0);
  Eigen::VectorXd x0(3);
  x0 << -8.0, 8.0, 27.0;
  const auto sim = integrators::CvodeIntegrator(cvode).Integrate(lorenz, x0, times,
                                                                 Eigen::MatrixXd(n, 0));
  BOOST_REQUIRE(sim.ok());
  const auto trajectory = OneEpisode({"x", "y", "z"}, {}, times, sim.states, Eigen::MatrixXd(n, 0));
  sysid::FitOptions options;
  options.derivative.method = sysid::DerivativeOptions::Method::kFiniteDifference4;
  options.stlsq.threshold = 0.1;
  const auto fit = sysid::FitModel(trajectory, sysid::PolynomialLibrary({"x", "y", "z"}, 2), options);
  // fd4 at h = 0.002 leaves a derivative error ~ h⁴|x⁽⁵⁾|/30 ≈ 1e-6 on a signal of size ~100:
  // coefficients come out ~1e-6 relative; 1e-4 is the required bound.
  CheckSupport(fit.model,
               {{"x", 0, -sigma}, {"y", 0, sigma}, {"x", 1, rho}, {"y", 1, -1.0},
                {"x*z", 1, -1.0}, {"x*y", 2, 1.0}, {"z", 2, -beta}},
               1e-4, true);
}

BOOST_AUTO_TEST_CASE(forced_damped_pendulum_from_noisy_data_with_savitzky_golay) {
  // θ'' = -(g/l) sin θ - c θ' + b u, with u(t) a smooth sum of sines (evaluated inside the
  // right-hand side, so the recorded u(t_k) is exactly the input at t_k); 1% measurement noise on
  // θ and θ'. Large swings (θ0 = 2.5 rad) keep sin θ distinguishable from θ.
  const double g_over_l = 9.81, damping = 0.5, gain = 2.0;
  const auto u_of_t = [](double t) { return 3.0 * std::sin(0.9 * t) + 2.0 * std::sin(2.3 * t + 1.0); };
  const integrators::FunctionOde pendulum(
      2, 1, [&](double t, const auto& s, const auto&, auto out) {
        out[0] = s[1];
        out[1] = -g_over_l * std::sin(s[0]) - damping * s[1] + gain * u_of_t(t);
      });
  const double dt = 0.01;
  const int n = 3001;
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(n, 0.0, dt * (n - 1));
  Eigen::MatrixXd controls(n, 1);
  for (int k = 0; k < n; ++k) controls(k, 0) = u_of_t(times[k]);
  integrators::CvodeOptions cvode;
  cvode.relative_tolerance = 1e-10;
  cvode.absolute_tolerance = 1e-12;
  Eigen::VectorXd x0(2);
  x0 << 2.5, 0.0;
  const auto sim = integrators::CvodeIntegrator(cvode).Integrate(pendulum, x0, times, controls);
  BOOST_REQUIRE(sim.ok());
  Eigen::MatrixXd noisy = sim.states;
  std::mt19937 rng(2024);
  std::normal_distribution<double> unit(0.0, 1.0);
  for (int k = 0; k < 2; ++k) {
    const double sd = std::sqrt((sim.states.col(k).array() - sim.states.col(k).mean()).square().mean());
    for (int i = 0; i < n; ++i) noisy(i, k) += 0.01 * sd * unit(rng);
  }
  const auto trajectory = OneEpisode({"theta", "omega"}, {"u"}, times, noisy, controls);
  sysid::FitOptions options;
  options.derivative = sysid::ParseDerivativeSpec("savgol:21:3");
  options.stlsq.threshold = 0.1;
  sysid::Library library = sysid::PolynomialLibrary({"theta", "omega", "u"}, 1)
                               .Concatenate(sysid::TrigLibrary({"theta"}, 1));
  const auto fit = sysid::FitModel(trajectory, library, options);
  BOOST_TEST_MESSAGE("noisy pendulum:\n" << fit.model.Equations());
  // Held-out requirement: support exact and each coefficient within 2%.
  CheckSupport(fit.model,
               {{"omega", 0, 1.0}, {"sin(theta)", 1, -g_over_l}, {"omega", 1, -damping},
                {"u", 1, gain}},
               0.02, true);
}

BOOST_AUTO_TEST_CASE(pendulum_v1_map_from_a_20_step_rollout) {
  // Pendulum-v1 (ENVS.md): thdot' = thdot + (3g/2l sin th + 3/(ml²) u) dt, th' = th + thdot' dt,
  // g = 10, m = l = 1, dt = 0.05; the speed clip at ±8 is not reached from this start.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> torque(-2.0, 2.0);
  const int steps = 20;
  Eigen::VectorXd t(steps + 1);
  Eigen::MatrixXd x(steps + 1, 2), u(steps + 1, 1);
  x.row(0) << 2.5, 0.4;
  for (int k = 0; k <= steps; ++k) {
    t[k] = 0.05 * k;
    u(k, 0) = static_cast<double>(static_cast<float>(torque(rng)));
    if (k < steps) {
      double thdot = x(k, 1) + (3 * 10.0 / 2 * std::sin(x(k, 0)) + 3.0 * u(k, 0)) * 0.05;
      BOOST_REQUIRE(std::abs(thdot) < 8.0);
      x(k + 1, 1) = thdot;
      x(k + 1, 0) = x(k, 0) + thdot * 0.05;
    }
  }
  const auto trajectory = OneEpisode({"theta", "theta_dot"}, {"u"}, t, x, u);
  sysid::FitOptions options;
  options.time = sysid::TimeKind::kDiscrete;
  options.stlsq.threshold = 0.0009;  // the paper's threshold
  const sysid::Library library = sysid::Library::FromStrings(
      {"1", "theta", "theta_dot", "u", "sin(theta)", "cos(theta)", "theta_dot^2"});
  const auto fit = sysid::FitModel(trajectory, library, options);
  BOOST_TEST_MESSAGE("Pendulum-v1:\n" << fit.model.Equations());
  // "All coefficients to 4 decimals": absolute error below 5e-5 and the exact support.
  CheckSupport(fit.model,
               {{"theta", 0, 1.0}, {"theta_dot", 0, 0.05}, {"sin(theta)", 0, 0.0375},
                {"u", 0, 0.0075}, {"theta_dot", 1, 1.0}, {"sin(theta)", 1, 0.75},
                {"u", 1, 0.15}},
               5e-5, false);
}

BOOST_AUTO_TEST_CASE(rank_deficient_library_is_refused_with_the_collinear_terms) {
  const int n = 50;
  Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(n, 0.0, 1.0);
  Eigen::MatrixXd x(n, 1), u = Eigen::MatrixXd::Constant(n, 1, 3.0);  // a constant control
  for (int k = 0; k < n; ++k) x(k, 0) = std::exp(-t[k]);
  const auto trajectory = OneEpisode({"x"}, {"c"}, t, x, u);
  sysid::FitOptions options;
  BOOST_CHECK_EXCEPTION(sysid::FitModel(trajectory, sysid::PolynomialLibrary({"x", "c"}, 1), options),
                        std::runtime_error,
                        MessageContains("terms '1' and 'c' are collinear"));
  options.allow_rank_deficient = true;
  const auto fit = sysid::FitModel(trajectory, sysid::PolynomialLibrary({"x", "c"}, 1), options);
  BOOST_TEST(fit.warnings.size() == 1u);
}

BOOST_AUTO_TEST_SUITE_END()
