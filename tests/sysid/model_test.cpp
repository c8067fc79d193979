// Tests of sysid/model.hpp: evaluation, Jacobian, equations, model files, simulation.
#include "sysid/model.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>

#include "test_util.hpp"

using test_util::MessageContains;

namespace {

// θ'' = 0.75 sin θ + 0.15 u as a discrete-looking map, and a continuous damped pendulum.
sysid::SparseModel PendulumModel(sysid::TimeKind time) {
  const sysid::Library lib =
      sysid::Library::FromStrings({"1", "theta", "theta_dot", "sin(theta)", "u", "theta_dot^2"});
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(6, 2);
  if (time == sysid::TimeKind::kDiscrete) {
    xi(1, 0) = 1.0; xi(2, 0) = 0.05; xi(3, 0) = 0.0375; xi(4, 0) = 0.0075;
    xi(2, 1) = 1.0; xi(3, 1) = 0.75; xi(4, 1) = 0.15;
  } else {
    xi(2, 0) = 1.0;
    xi(3, 1) = -9.81; xi(2, 1) = -0.1; xi(4, 1) = 1.0 / 3.0;
  }
  return sysid::SparseModel(time, 0.05, {"theta", "theta_dot"}, {"u"}, lib, xi);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(model)

BOOST_AUTO_TEST_CASE(evaluates_the_sum_of_active_terms) {
  const auto model = PendulumModel(sysid::TimeKind::kDiscrete);
  const double x[2] = {0.3, -1.2};
  const double u[1] = {0.7};
  double out[2];
  model.Evaluate(x, u, out);
  // The same sums in the same term order as the model: bit-identical.
  BOOST_TEST(out[0] == 0.3 + 0.05 * -1.2 + 0.0375 * std::sin(0.3) + 0.0075 * 0.7);
  BOOST_TEST(out[1] == -1.2 + 0.75 * std::sin(0.3) + 0.15 * 0.7);
  BOOST_TEST(model.num_nonzero() == 7);
  Eigen::MatrixXd rows(2, 2), controls(2, 1);
  rows << 0.3, -1.2, 0.1, 0.2;
  controls << 0.7, -0.5;
  const Eigen::MatrixXd batch = model.EvaluateRows(rows, controls);
  BOOST_TEST(batch(0, 0) == out[0]);
  BOOST_TEST(batch(0, 1) == out[1]);
}

BOOST_AUTO_TEST_CASE(jacobian_matches_finite_differences) {
  const auto model = PendulumModel(sysid::TimeKind::kContinuous);
  const double x[2] = {0.4, 0.9};
  const double u[1] = {0.2};
  Eigen::MatrixXd jac(2, 2);
  model.Jacobian(x, u, jac);
  // Central differences with h = 1e-6: O(h²) truncation plus ~ε/h rounding, so 1e-8 absolute.
  const double h = 1e-6;
  for (int k = 0; k < 2; ++k) {
    double xp[2] = {x[0], x[1]}, xm[2] = {x[0], x[1]};
    xp[k] += h;
    xm[k] -= h;
    double fp[2], fm[2];
    model.Evaluate(xp, u, fp);
    model.Evaluate(xm, u, fm);
    for (int i = 0; i < 2; ++i) BOOST_TEST(std::abs(jac(i, k) - (fp[i] - fm[i]) / (2 * h)) < 1e-8);
  }
}

BOOST_AUTO_TEST_CASE(prints_readable_equations) {
  const auto model = PendulumModel(sysid::TimeKind::kDiscrete);
  BOOST_TEST(model.Equations() ==
             "theta[k+1] = theta + 0.05 theta_dot + 0.0375 sin(theta) + 0.0075 u\n"
             "theta_dot[k+1] = theta_dot + 0.75 sin(theta) + 0.15 u\n");
  const auto continuous = PendulumModel(sysid::TimeKind::kContinuous);
  BOOST_TEST(continuous.Equations() ==
             "theta' = theta_dot\n"
             "theta_dot' = -0.1 theta_dot - 9.81 sin(theta) + 0.333333 u\n");
}

BOOST_AUTO_TEST_CASE(model_file_round_trip_is_bit_identical) {
  // Coefficients with full 17-digit mantissas, to catch any lossy printing.
  const sysid::Library lib = sysid::Library::FromStrings({"1", "x", "x*v", "sin(2*x)", "v*abs(v)", "u"});
  Eigen::MatrixXd xi(6, 2);
  xi << 0.1, 1.0 / 3.0, std::sqrt(2.0), -1e-17, std::exp(1.0), 0.0, -7.0 / 9.0, 1e300,
      M_PI, 0.0, 1.0 / 7.0, -2.5e-8;
  const sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.01, {"x", "v"}, {"u"}, lib, xi);
  test_util::TempDir dir;
  model.Save(dir / "m.json", R"({"provenance": {"data": "d.csv"}})");
  const sysid::SparseModel back = sysid::SparseModel::Load(dir / "m.json");
  BOOST_TEST((back.coefficients().array() == model.coefficients().array()).all());
  BOOST_TEST(back.library().names() == model.library().names(), boost::test_tools::per_element());
  BOOST_TEST(back.metadata_json().find("d.csv") != std::string::npos);
  const double x[2] = {0.37, -1.1};
  const double u[1] = {0.25};
  double a[2], b[2];
  model.Evaluate(x, u, a);
  back.Evaluate(x, u, b);
  BOOST_TEST(a[0] == b[0]);
  BOOST_TEST(a[1] == b[1]);
}

BOOST_AUTO_TEST_CASE(malformed_model_files_are_rejected_with_the_reason) {
  const std::string good = PendulumModel(sysid::TimeKind::kDiscrete).ToJson();
  auto load = [](const std::string& text) { return sysid::SparseModel::FromJson(text, "m.json"); };
  BOOST_CHECK_EXCEPTION(load("{\"format\": \"sindy-model\",\n  \"version\": 1,,}"),
                        std::runtime_error, MessageContains("m.json:2:"));
  BOOST_CHECK_EXCEPTION(load("[1, 2]"), std::runtime_error, MessageContains("JSON object"));
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string text = good;
    const auto pos = text.find(from);
    BOOST_REQUIRE(pos != std::string::npos);
    return text.replace(pos, from.size(), to);
  };
  BOOST_CHECK_EXCEPTION(load(replace("\"sindy-model\"", "\"other\"")), std::runtime_error,
                        MessageContains("\"format\" is \"other\"; expected \"sindy-model\""));
  BOOST_CHECK_EXCEPTION(load(replace("\"version\": 1", "\"version\": 7")), std::runtime_error,
                        MessageContains("\"version\" is 7"));
  BOOST_CHECK_EXCEPTION(load(replace("\"sin(theta)\"", "\"sin(theta\"")), std::runtime_error,
                        MessageContains("\"terms\"[3]: cannot parse term 'sin(theta'"));
  BOOST_CHECK_EXCEPTION(load(replace("\"sin(theta)\"", "\"sin(phi)\"")), std::runtime_error,
                        MessageContains("uses 'phi'"));
  BOOST_CHECK_EXCEPTION(load(replace("\"theta_dot^2\"", "\"theta_dot^2\", \"theta^2\"")),
                        std::runtime_error, MessageContains("expected one per term (7)"));
  BOOST_CHECK_EXCEPTION(load(replace("\"time\": \"discrete\"", "\"time\": \"sometimes\"")),
                        std::runtime_error, MessageContains("expected \"continuous\" or \"discrete\""));
  // Found by fuzzing (tests/fuzz): a number too large for a double is an error, not a crash.
  BOOST_CHECK_EXCEPTION(load(replace("\"dt\": 0.05", "\"dt\": -266.66666666666E665")),
                        std::runtime_error, MessageContains("m.json: not a readable JSON model file"));
  BOOST_CHECK_EXCEPTION(sysid::SparseModel::Load("/nonexistent/m.json"), std::runtime_error,
                        MessageContains("/nonexistent/m.json: cannot open"));
}

BOOST_AUTO_TEST_CASE(discrete_simulation_iterates_the_map) {
  const auto model = PendulumModel(sysid::TimeKind::kDiscrete);
  Eigen::VectorXd x0(2);
  x0 << 0.1, 0.0;
  Eigen::MatrixXd controls = Eigen::MatrixXd::Constant(5, 1, 0.5);
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(5, 0.0, 0.2);
  const auto result = model.Simulate(x0, times, controls);
  BOOST_TEST(result.ok());
  BOOST_TEST(result.states.rows() == 5);
  double x[2] = {0.1, 0.0}, next[2];
  const double u[1] = {0.5};
  for (int k = 1; k < 5; ++k) {
    model.Evaluate(x, u, next);
    x[0] = next[0];
    x[1] = next[1];
    BOOST_TEST(result.states(k, 0) == x[0]);
    BOOST_TEST(result.states(k, 1) == x[1]);
  }
}

BOOST_AUTO_TEST_CASE(continuous_simulation_matches_the_small_angle_closed_form) {
  // θ'' = -ω² θ (only the linear term): θ(t) = θ0 cos(ωt). The default integrator (auto: ERK for
  // this non-stiff model) at rtol 1e-10 over 2 s keeps the global error far below 1e-7.
  const sysid::Library lib = sysid::Library::FromStrings({"theta", "theta_dot"});
  Eigen::MatrixXd xi(2, 2);
  xi << 0.0, -4.0, 1.0, 0.0;
  const sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.01, {"theta", "theta_dot"}, {},
                                 lib, xi);
  Eigen::VectorXd x0(2);
  x0 << 0.2, 0.0;
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(201, 0.0, 2.0);
  integrators::AdaptiveOptions options;
  options.relative_tolerance = 1e-10;
  options.absolute_tolerance = 1e-12;
  const auto result = model.Simulate(x0, times, Eigen::MatrixXd(201, 0), options);
  BOOST_TEST(result.ok());
  BOOST_TEST(result.method == "erk");
  for (Eigen::Index k = 0; k < times.size(); ++k) {
    BOOST_TEST(std::abs(result.states(k, 0) - 0.2 * std::cos(2.0 * times[k])) < 1e-7);
  }
}

BOOST_AUTO_TEST_CASE(constructor_rejects_inconsistent_models) {
  const sysid::Library lib = sysid::Library::FromStrings({"x", "v"});
  BOOST_CHECK_EXCEPTION(sysid::SparseModel(sysid::TimeKind::kContinuous, 0.0, {"x", "v"}, {}, lib,
                                           Eigen::MatrixXd::Zero(3, 2)),
                        std::invalid_argument, MessageContains("expected terms x states = 2x2"));
  BOOST_CHECK_EXCEPTION(sysid::SparseModel(sysid::TimeKind::kDiscrete, 0.0, {"x", "v"}, {}, lib,
                                           Eigen::MatrixXd::Zero(2, 2)),
                        std::invalid_argument, MessageContains("needs dt > 0"));
}

// The switching functions of a continuous model are the state-dependent arguments of its sign()
// and abs() terms, shared by the terms and their derivatives; in a mode they take its values, and
// off the surfaces the mode of their side gives Evaluate's result.
BOOST_AUTO_TEST_CASE(switching_functions_and_modes) {
  const sysid::Library lib =
      sysid::Library::FromStrings({"v", "u", "sign(v)", "v*abs(v)", "abs(x-0.5)", "sign(u)"});
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(6, 2);
  xi(0, 0) = 1.0;
  xi(1, 1) = 2.0, xi(2, 1) = -1.5, xi(3, 1) = -0.3, xi(4, 1) = 0.7, xi(5, 1) = 0.1;
  const sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.01, {"x", "v"}, {"u"}, lib, xi);
  // v (sign(v) and abs(v) share it) and x-0.5; sign(u) depends on the control only.
  BOOST_REQUIRE(model.switch_dim() == 2);
  BOOST_TEST(model.switching_functions()[0].ToString() == "v");
  BOOST_TEST(model.switching_functions()[1].ToString() == "x-0.5");
  const double x[2] = {0.2, -0.4}, u[1] = {0.3};
  double g[2];
  model.EvaluateSwitches(x, u, g);
  BOOST_TEST(g[0] == -0.4);
  BOOST_TEST(g[1] == 0.2 - 0.5);
  double plain[2], moded[2];
  model.Evaluate(x, u, plain);
  const double side[2] = {-1.0, -1.0};
  model.EvaluateInMode(x, u, side, moded);
  BOOST_TEST(plain[0] == moded[0]);
  BOOST_TEST(std::abs(plain[1] - moded[1]) < 1e-15);
  // In a sliding mode s = 0.25 on v: sign(v) → 0.25, abs(v) → 0.25 v.
  const double sliding[2] = {0.25, -1.0};
  model.EvaluateInMode(x, u, sliding, moded);
  const double expected = 2.0 * 0.3 - 1.5 * 0.25 - 0.3 * (-0.4) * (0.25 * -0.4) +
                          0.7 * (0.5 - 0.2) + 0.1;
  BOOST_TEST(std::abs(moded[1] - expected) < 1e-15);
  // ∂g/∂x: rows (0, 1) and (1, 0); the Jacobian in the side's mode equals the plain one.
  Eigen::MatrixXd dg(2, 2), j_plain(2, 2), j_mode(2, 2);
  model.SwitchJacobian(x, u, dg);
  BOOST_TEST(dg(0, 0) == 0.0);
  BOOST_TEST(dg(0, 1) == 1.0);
  BOOST_TEST(dg(1, 0) == 1.0);
  BOOST_TEST(dg(1, 1) == 0.0);
  model.Jacobian(x, u, j_plain);
  model.JacobianInMode(x, u, side, j_mode);
  BOOST_TEST((j_plain - j_mode).cwiseAbs().maxCoeff() < 1e-15);
  // A discrete map registers none: it has no events.
  const sysid::SparseModel map(sysid::TimeKind::kDiscrete, 0.01, {"x", "v"}, {"u"}, lib, xi);
  BOOST_TEST(map.switch_dim() == 0);
}

// A mass with Coulomb friction, m v' = F − μ sign(v), as a model: held at rest while the force is
// below μ (the plain sign(v) model would chatter at v = 0), then slipping, as the closed form says.
BOOST_AUTO_TEST_CASE(a_model_with_sign_terms_sticks_and_slips) {
  const sysid::Library lib = sysid::Library::FromStrings({"v", "F", "sign(v)"});
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(3, 2);
  xi(0, 0) = 1.0;
  xi(1, 1) = 1.0, xi(2, 1) = -1.0;  // m = 1, μ = 1
  const sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.1, {"x", "v"}, {"F"}, lib, xi);
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(21, 0.0, 2.0);
  Eigen::MatrixXd force(21, 1);
  for (int k = 0; k < 21; ++k) force(k, 0) = k < 10 ? 0.8 : 1.5;
  const integrators::SimulationResult run = model.Simulate(Eigen::Vector2d(0.0, 0.0), times, force);
  BOOST_TEST_REQUIRE(run.ok(), run.message);
  BOOST_TEST(run.method_reason.find("event location") != std::string::npos);
  for (int k = 0; k <= 10; ++k) BOOST_TEST(run.states(k, 1) == 0.0);
  for (int k = 11; k < 21; ++k) {
    const double tau = times[k] - 1.0;  // slips at t = 1 with v' = 0.5
    BOOST_TEST(std::abs(run.states(k, 1) - 0.5 * tau) < 1e-7);  // the default rtol 1e-8
    BOOST_TEST(std::abs(run.states(k, 0) - 0.25 * tau * tau) < 1e-7);
  }
}

BOOST_AUTO_TEST_SUITE_END()
