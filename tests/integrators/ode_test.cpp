// Tests of integrators/ode.hpp: FunctionOde, the status names, IterateMap, and the input checks
// that every Integrator shares.

#include "integrators/ode.hpp"

#include <Eigen/Core>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "integrators/adaptive.hpp"
#include "integrators/arkode.hpp"
#include "integrators/cvode.hpp"
#include "integrators/rk4.hpp"
#include "test_util.hpp"

namespace {

using integrators::DiscreteMap;
using integrators::FunctionOde;
using integrators::IterateMap;
using integrators::SimulationResult;
using integrators::SimulationStatus;
using test_util::MessageContains;
using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;
using ConstRef = Eigen::Ref<const Eigen::VectorXd>;
using VectorRef = Eigen::Ref<Eigen::VectorXd>;
using MatrixRef = Eigen::Ref<Eigen::MatrixXd>;

// x[k+1] = a x[k] + u[k] (one state, one input).
class AffineMap final : public DiscreteMap {
 public:
  explicit AffineMap(double a) : a_(a) {}
  int state_dim() const override { return 1; }
  int control_dim() const override { return 1; }
  void Step(long, const ConstRef& x, const ConstRef& u, VectorRef x_next) const override {
    x_next[0] = a_ * x[0] + u[0];
  }

 private:
  double a_;
};

// x[k+1] = x[k]², autonomous: from 10 it overflows to inf at the 9th step (10^(2^9) > 1.8e308).
class SquaringMap final : public DiscreteMap {
 public:
  int state_dim() const override { return 1; }
  void Step(long, const ConstRef& x, const ConstRef&, VectorRef x_next) const override {
    x_next[0] = x[0] * x[0];
  }
};

// x' = −x + u, one state and one input, used for the shared input checks.
FunctionOde FirstOrderLag() {
  return FunctionOde(1, 1, [](double, const ConstRef& x, const ConstRef& u, VectorRef dxdt) {
    dxdt[0] = -x[0] + u[0];
  });
}

// Every Integrator, each under its own name, for checks that all must pass.
struct NamedIntegrator {
  const char* name;
  std::shared_ptr<const integrators::Integrator> integrator;
};
std::vector<NamedIntegrator> AllIntegrators() {
  integrators::CvodeOptions adams;
  adams.method = integrators::CvodeOptions::Method::kAdams;
  std::vector<NamedIntegrator> all = {
      {"CvodeIntegrator::Integrate", std::make_shared<integrators::CvodeIntegrator>()},
      {"CvodeIntegrator::Integrate", std::make_shared<integrators::CvodeIntegrator>(adams)},
      {"ErkIntegrator::Integrate", std::make_shared<integrators::ErkIntegrator>()},
      {"Rk4Integrator::Integrate", std::make_shared<integrators::Rk4Integrator>()}};
  using Method = integrators::AdaptiveOptions::Method;
  for (const auto method : {Method::kAuto, Method::kErk, Method::kBdf, Method::kAdams}) {
    integrators::AdaptiveOptions options;
    options.method = method;
    all.push_back({"AdaptiveIntegrator::Integrate",
                   std::make_shared<integrators::AdaptiveIntegrator>(options)});
  }
  return all;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(ode)

BOOST_AUTO_TEST_CASE(function_ode_forwards_to_its_callables) {
  int jacobian_calls = 0;
  const FunctionOde system(
      2, 1,
      [](double t, const ConstRef& x, const ConstRef& u, VectorRef dxdt) {
        dxdt[0] = t * x[1];
        dxdt[1] = u[0];
      },
      [&jacobian_calls](double t, const ConstRef&, const ConstRef&, MatrixRef jacobian) {
        ++jacobian_calls;
        jacobian << 0.0, t, 0.0, 0.0;
      });
  BOOST_TEST(system.state_dim() == 2);
  BOOST_TEST(system.control_dim() == 1);
  BOOST_TEST(system.has_jacobian());
  Vector dxdt(2);
  system.Rhs(2.0, Vector::Constant(2, 3.0), Vector::Constant(1, -1.0), dxdt);
  BOOST_TEST(dxdt[0] == 6.0);
  BOOST_TEST(dxdt[1] == -1.0);
  Matrix jacobian(2, 2);
  system.Jacobian(2.0, Vector::Zero(2), Vector::Zero(1), jacobian);
  BOOST_TEST(jacobian(0, 1) == 2.0);
  BOOST_TEST(jacobian_calls == 1);
}

BOOST_AUTO_TEST_CASE(a_system_without_jacobian_says_so_and_refuses_to_evaluate_one) {
  const FunctionOde system = FirstOrderLag();
  BOOST_TEST(!system.has_jacobian());
  Matrix jacobian(1, 1);
  BOOST_CHECK_EXCEPTION(system.Jacobian(0.0, Vector::Zero(1), Vector::Zero(1), jacobian),
                        std::logic_error, MessageContains("has_jacobian() is false"));
}

BOOST_AUTO_TEST_CASE(function_ode_rejects_bad_dimensions_and_an_empty_function) {
  const auto rhs = [](double, const ConstRef&, const ConstRef&, VectorRef) {};
  BOOST_CHECK_EXCEPTION(FunctionOde(0, 0, rhs), std::invalid_argument,
                        MessageContains("state_dim = 0; must be >= 1"));
  BOOST_CHECK_EXCEPTION(FunctionOde(1, -1, rhs), std::invalid_argument,
                        MessageContains("control_dim = -1; must be >= 0"));
  BOOST_CHECK_EXCEPTION(FunctionOde(1, 0, FunctionOde::RhsFunction{}), std::invalid_argument,
                        MessageContains("rhs is empty"));
}

BOOST_AUTO_TEST_CASE(status_names_print) {
  BOOST_TEST(std::string(ToString(SimulationStatus::kSuccess)) == "success");
  BOOST_TEST(std::string(ToString(SimulationStatus::kSolverFailure)) == "solver failure");
  std::ostringstream out;
  out << SimulationStatus::kNonFinite;
  BOOST_TEST(out.str() == "non-finite");
  SimulationResult result;
  BOOST_TEST(result.ok());
  result.status = SimulationStatus::kNonFinite;
  BOOST_TEST(!result.ok());
}

// The hold's names parse back to the hold (the command lines' --hold), and nothing else does.
BOOST_AUTO_TEST_CASE(control_hold_names_parse_back) {
  using integrators::ControlHold;
  using integrators::ParseControlHold;
  for (const ControlHold hold : {ControlHold::kZeroOrder, ControlHold::kLinear}) {
    BOOST_TEST((ParseControlHold(integrators::ToString(hold)) == hold));
  }
  BOOST_TEST((ParseControlHold("zoh") == ControlHold::kZeroOrder));
  BOOST_TEST((ParseControlHold("linear") == ControlHold::kLinear));
  BOOST_CHECK_EXCEPTION(ParseControlHold("cubic"), std::invalid_argument,
                        MessageContains("'cubic': expected zoh or linear"));
  BOOST_CHECK_EXCEPTION(ParseControlHold("ZOH"), std::invalid_argument,
                        MessageContains("'ZOH': expected zoh or linear"));
  BOOST_CHECK_EXCEPTION(ParseControlHold(""), std::invalid_argument,
                        MessageContains("'': expected zoh or linear"));
}

// x[k+1] = a x[k] + u[k] with constant u: x[k] = a^k x0 + u (1 − a^k) / (1 − a).
BOOST_AUTO_TEST_CASE(iterate_map_matches_the_closed_form_of_an_affine_map) {
  const double a = 0.9;
  const double u = 0.5;
  const long steps = 30;
  const SimulationResult result =
      IterateMap(AffineMap(a), Vector::Constant(1, 2.0), Matrix::Constant(steps, 1, u), steps, 0.1);
  BOOST_TEST_REQUIRE(result.ok());
  BOOST_TEST(result.states.rows() == steps + 1);
  BOOST_TEST(result.times.size() == steps + 1);
  BOOST_TEST(result.steps == steps);
  BOOST_TEST(std::abs(result.time_reached - 3.0) < 1e-15);
  for (long k = 0; k <= steps; ++k) {
    const double power = std::pow(a, static_cast<double>(k));
    const double exact = power * 2.0 + u * (1.0 - power) / (1.0 - a);
    // 30 multiply-adds of O(1) numbers against pow(): a few ulps.
    BOOST_TEST(std::abs(result.states(k, 0) - exact) < 1e-13);
    BOOST_TEST(result.times[k] == 0.1 * static_cast<double>(k));
  }
}

BOOST_AUTO_TEST_CASE(iterate_map_stops_at_the_first_non_finite_state) {
  const SimulationResult result =
      IterateMap(SquaringMap(), Vector::Constant(1, 10.0), Matrix(20, 0), 20);
  BOOST_TEST(result.status == SimulationStatus::kNonFinite);
  BOOST_TEST(result.states.rows() == 9);  // x[0] = 10 .. x[8] = 1e256; x[9] overflows
  BOOST_TEST(result.times.size() == 9);
  BOOST_TEST(result.states.allFinite());
  BOOST_TEST(result.time_reached == 8.0);
  BOOST_TEST(result.message.find("step 9") != std::string::npos);
}

BOOST_AUTO_TEST_CASE(iterate_map_with_zero_steps_returns_the_initial_state) {
  const SimulationResult result = IterateMap(SquaringMap(), Vector::Constant(1, 3.0), Matrix(), 0);
  BOOST_TEST(result.ok());
  BOOST_TEST(result.states.rows() == 1);
  BOOST_TEST(result.states(0, 0) == 3.0);
}

BOOST_AUTO_TEST_CASE(iterate_map_rejects_bad_input_with_the_value_and_the_expectation) {
  const AffineMap map(0.5);
  BOOST_CHECK_EXCEPTION(IterateMap(map, Vector::Zero(2), Matrix::Zero(5, 1), 5),
                        std::invalid_argument,
                        MessageContains("x0 has 2 entries but the map has 1 states"));
  BOOST_CHECK_EXCEPTION(IterateMap(map, Vector::Zero(1), Matrix::Zero(4, 1), 5),
                        std::invalid_argument,
                        MessageContains("controls has 4 rows but at least 5 are needed"));
  BOOST_CHECK_EXCEPTION(IterateMap(map, Vector::Zero(1), Matrix::Zero(5, 2), 5),
                        std::invalid_argument,
                        MessageContains("controls has 2 columns but the system has 1"));
  BOOST_CHECK_EXCEPTION(IterateMap(map, Vector::Zero(1), Matrix::Zero(5, 1), -1),
                        std::invalid_argument, MessageContains("steps = -1; must be >= 0"));
  BOOST_CHECK_EXCEPTION(IterateMap(map, Vector::Zero(1), Matrix::Zero(5, 1), 5, 0.0),
                        std::invalid_argument, MessageContains("dt = 0; must be finite and > 0"));
  BOOST_CHECK_EXCEPTION(IterateMap(map, Vector::Constant(1, NAN), Matrix::Zero(5, 1), 5),
                        std::invalid_argument, MessageContains("x0 is not finite"));
}

// The checks of Integrator::Integrate, for every integrator: each message names the caller, the
// offending value and what was expected.
BOOST_AUTO_TEST_CASE(integrators_reject_bad_input_with_the_value_and_the_expectation) {
  const FunctionOde system = FirstOrderLag();
  const Vector times = Vector::LinSpaced(5, 0.0, 1.0);
  const Vector x0 = Vector::Zero(1);
  const Matrix controls = Matrix::Zero(5, 1);
  for (const NamedIntegrator& named : AllIntegrators()) {
    BOOST_TEST_CONTEXT(named.name) {
      const integrators::Integrator& integrator = *named.integrator;
      const std::string name = named.name;
      BOOST_CHECK_EXCEPTION(integrator.Integrate(system, Vector::Zero(3), times, controls),
                            std::invalid_argument,
                            MessageContains(name + ": x0 has 3 entries but the system has 1"));
      BOOST_CHECK_EXCEPTION(integrator.Integrate(system, x0, Vector(), controls),
                            std::invalid_argument, MessageContains(name + ": times is empty"));
      const Vector repeated = (Vector(3) << 0.0, 0.5, 0.5).finished();
      BOOST_CHECK_EXCEPTION(
          integrator.Integrate(system, x0, repeated, controls), std::invalid_argument,
          MessageContains("times[2] = 0.5 is not greater than times[1] = 0.5; times must be "
                          "strictly increasing"));
      const Vector decreasing = (Vector(3) << 0.0, 0.5, 0.2).finished();
      BOOST_CHECK_EXCEPTION(integrator.Integrate(system, x0, decreasing, controls),
                            std::invalid_argument, MessageContains("times[2] = 0.2"));
      const Vector with_nan = (Vector(2) << 0.0, NAN).finished();
      BOOST_CHECK_EXCEPTION(integrator.Integrate(system, x0, with_nan, controls),
                            std::invalid_argument,
                            MessageContains("times[1] = nan; must be finite"));
      BOOST_CHECK_EXCEPTION(integrator.Integrate(system, x0, times, Matrix::Zero(3, 1)),
                            std::invalid_argument,
                            MessageContains("controls has 3 rows but at least 4 are needed"));
      BOOST_CHECK_EXCEPTION(integrator.Integrate(system, x0, times, Matrix::Zero(5, 2)),
                            std::invalid_argument,
                            MessageContains("controls has 2 columns but the system has 1 control"));
      BOOST_CHECK_EXCEPTION(integrator.Integrate(system, x0, times, Matrix(5, 0)),
                            std::invalid_argument,
                            MessageContains("controls has 0 columns but the system has 1 control"));
      Matrix bad_control = controls;
      bad_control(2, 0) = INFINITY;
      BOOST_CHECK_EXCEPTION(integrator.Integrate(system, x0, times, bad_control),
                            std::invalid_argument,
                            MessageContains("controls(2, 0) = inf; every control must be finite"));
      BOOST_CHECK_EXCEPTION(integrator.Integrate(system, Vector::Constant(1, NAN), times, controls),
                            std::invalid_argument, MessageContains("x0 is not finite"));
      // K − 1 control rows are enough (the last sample needs no control) ...
      BOOST_TEST(integrator.Integrate(system, x0, times, Matrix::Zero(4, 1)).ok());
      // ... and an autonomous system accepts an empty control matrix.
      const FunctionOde autonomous(
          1, 0,
          [](double, const ConstRef& x, const ConstRef&, VectorRef dxdt) { dxdt[0] = -x[0]; });
      BOOST_TEST(integrator.Integrate(autonomous, x0, times, Matrix()).ok());
    }
  }
}

BOOST_AUTO_TEST_SUITE_END()
