// Tests of integrators/rk4.hpp: closed forms, fourth-order convergence, substep counts, the
// zero-order hold, and non-finite outcomes of Rk4Integrator; the step Rk4Step itself (its
// factor, stage order, refusal, a non-double scalar, and that the integrator takes it).

#include "integrators/rk4.hpp"

#include <Eigen/Core>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "test_util.hpp"

namespace {

using integrators::FunctionOde;
using integrators::Rk4Integrator;
using integrators::Rk4Options;
using integrators::SimulationResult;
using integrators::SimulationStatus;
using test_util::MessageContains;
using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;
using ConstRef = Eigen::Ref<const Eigen::VectorXd>;
using VectorRef = Eigen::Ref<Eigen::VectorXd>;

Rk4Integrator WithStep(double max_step) {
  Rk4Options options;
  options.max_step = max_step;
  return Rk4Integrator(options);
}

// x' = −k x.
FunctionOde Decay(double rate) {
  return FunctionOde(1, 0, [rate](double, const ConstRef& x, const ConstRef&, VectorRef dxdt) {
    dxdt[0] = -rate * x[0];
  });
}

// q' = p, p' = −ω² q.
FunctionOde Oscillator(double omega) {
  return FunctionOde(2, 0, [omega](double, const ConstRef& x, const ConstRef&, VectorRef dxdt) {
    dxdt[0] = x[1];
    dxdt[1] = -omega * omega * x[0];
  });
}

// Largest |q − cos ωt| over the samples of an oscillator run from (1, 0).
double OscillatorError(const SimulationResult& result, double omega) {
  const Vector q = (omega * result.times.array()).cos();
  return (result.states.col(0) - q).cwiseAbs().maxCoeff();
}

}  // namespace

BOOST_AUTO_TEST_SUITE(rk4)

// x' = −2x over [0, 5] with h = 1e-3. RK4's local error is h⁵k⁵/120 |x| ≈ 3e-16 per step, so the
// global error sits at roundoff level.
BOOST_AUTO_TEST_CASE(exponential_decay_matches_closed_form) {
  const Vector times = Vector::LinSpaced(51, 0.0, 5.0);
  const SimulationResult result =
      Rk4Integrator().Integrate(Decay(2.0), Vector::Constant(1, 3.0), times, Matrix(51, 0));
  BOOST_TEST_REQUIRE(result.ok());
  const Vector exact = 3.0 * (-2.0 * times.array()).exp();
  const double error = (result.states.col(0) - exact).cwiseAbs().maxCoeff();
  BOOST_TEST_MESSAGE("RK4 decay error " << error);
  // 5000 steps × (truncation 3e-16 + a few ulps of |x| ≤ 3) stays below 1e-11.
  BOOST_TEST(error < 1e-11);
  BOOST_TEST(result.steps == 5000);
  BOOST_TEST(result.rhs_evaluations == 4 * 5000);
  BOOST_TEST(result.time_reached == 5.0);
}

// The oscillator over 5 periods with h = 1e-3: error ≈ t ω⁵ h⁴ / 120 ≈ 5 · 9.8e3 · 1e-12 / 120
// ≈ 4e-10 (the phase error of RK4 on a rotation).
BOOST_AUTO_TEST_CASE(harmonic_oscillator_matches_closed_form) {
  const double omega = 2.0 * M_PI;
  const Vector times = Vector::LinSpaced(101, 0.0, 5.0);
  const SimulationResult result =
      Rk4Integrator().Integrate(Oscillator(omega), Vector::Unit(2, 0), times, Matrix(101, 0));
  BOOST_TEST_REQUIRE(result.ok());
  const double error_q = OscillatorError(result, omega);
  const Vector p = -omega * (omega * times.array()).sin();
  const double error_p = (result.states.col(1) - p).cwiseAbs().maxCoeff() / omega;
  BOOST_TEST_MESSAGE("RK4 oscillator errors " << error_q << " " << error_p);
  // Twice the estimate above, to allow for the constant in front of h⁴.
  BOOST_TEST(error_q < 1e-9);
  BOOST_TEST(error_p < 1e-9);
}

// Global error O(h⁴): halving h divides the error by 2⁴ = 16. Steps are large (h = 0.04 .. 0.01
// with ωh ≤ 0.25) so truncation, not roundoff, dominates.
BOOST_AUTO_TEST_CASE(error_shows_fourth_order_convergence) {
  const double omega = 2.0 * M_PI;
  const Vector times = Vector::LinSpaced(11, 0.0, 2.0);
  double previous_error = 0.0;
  for (const double h : {0.04, 0.02, 0.01}) {
    const SimulationResult result =
        WithStep(h).Integrate(Oscillator(omega), Vector::Unit(2, 0), times, Matrix(11, 0));
    BOOST_TEST_REQUIRE(result.ok());
    const double error = OscillatorError(result, omega);
    if (previous_error > 0.0) {
      const double ratio = previous_error / error;
      BOOST_TEST_MESSAGE("h = " << h << ": error " << error << ", ratio " << ratio);
      // The next term of the error expansion is O(h⁵), a (ωh)-relative correction: at ωh ≤ 0.25
      // it moves the ratio by well under 2 from 16.
      BOOST_TEST(ratio > 14.0);
      BOOST_TEST(ratio < 18.0);
    }
    previous_error = error;
  }
}

// Each interval is split into ceil(interval / max_step) equal steps; an interval that is an exact
// multiple of max_step up to roundoff (0.01 / 0.001) is not given an extra step.
BOOST_AUTO_TEST_CASE(splits_each_interval_into_equal_substeps) {
  const Vector times = (Vector(3) << 0.0, 0.01, 0.035).finished();
  const SimulationResult coarse =
      WithStep(0.003).Integrate(Decay(1.0), Vector::Ones(1), times, Matrix(3, 0));
  BOOST_TEST(coarse.steps == 4 + 9);  // ceil(0.01 / 0.003) + ceil(0.025 / 0.003)
  BOOST_TEST(coarse.rhs_evaluations == 4 * (4 + 9));
  const SimulationResult exact =
      WithStep(0.001).Integrate(Decay(1.0), Vector::Ones(1), times, Matrix(3, 0));
  BOOST_TEST(exact.steps == 10 + 25);
  // A step longer than the interval is shortened to it.
  const SimulationResult one =
      WithStep(1.0).Integrate(Decay(1.0), Vector::Ones(1), times, Matrix(3, 0));
  BOOST_TEST(one.steps == 2);
}

// x' = u with u changing at every irregular sample: RK4 integrates a constant exactly, and no step
// straddles a sample, so x is the piecewise-linear integral up to roundoff.
BOOST_AUTO_TEST_CASE(zero_order_hold_gives_the_exact_piecewise_linear_integral) {
  const FunctionOde system(
      1, 1, [](double, const ConstRef&, const ConstRef& u, VectorRef dxdt) { dxdt[0] = u[0]; });
  const Vector times = (Vector(6) << 0.0, 0.013, 0.05, 0.2, 0.2017, 0.5).finished();
  const Matrix controls = (Matrix(5, 1) << 1.0, -2.0, 0.5, 3.0, -1.0).finished();  // K − 1 rows
  const SimulationResult result =
      WithStep(0.01).Integrate(system, Vector::Zero(1), times, controls);
  BOOST_TEST_REQUIRE(result.ok());
  double exact = 0.0;
  for (Eigen::Index k = 0; k + 1 < times.size(); ++k) {
    exact += controls(k, 0) * (times[k + 1] - times[k]);
    // ~50 additions of numbers ≤ 1: a few ulps each.
    BOOST_TEST(std::abs(result.states(k + 1, 0) - exact) < 1e-14);
  }
}

// x' = x² blows up at t = 1. RK4 overflows within a few steps of the singularity and must stop
// there with kNonFinite, keeping the finite samples before it.
BOOST_AUTO_TEST_CASE(blow_up_is_non_finite_and_keeps_earlier_samples) {
  const FunctionOde system(1, 0, [](double, const ConstRef& x, const ConstRef&, VectorRef dxdt) {
    dxdt[0] = x[0] * x[0];
  });
  const Vector times = Vector::LinSpaced(21, 0.0, 2.0);
  const SimulationResult result =
      WithStep(1e-3).Integrate(system, Vector::Ones(1), times, Matrix(21, 0));
  BOOST_TEST_MESSAGE("RK4 blow-up: " << result.status << " at t = " << result.time_reached << ": "
                                     << result.message);
  BOOST_TEST(result.status == SimulationStatus::kNonFinite);
  BOOST_TEST(result.time_reached > 0.9);
  // The numerical solution lags the true one slightly, so it may overflow a little after t = 1,
  // but within the next sample interval.
  BOOST_TEST(result.time_reached < 1.1);
  BOOST_TEST(result.states.allFinite());
  BOOST_TEST(result.times.size() == result.states.rows());
  BOOST_TEST(result.times.size() >= 10);
  BOOST_TEST(result.message.find("not finite") != std::string::npos);
}

// A NaN right-hand side stops the run at once: nothing after it is computed. f is NaN for
// t > 0.557, which first happens at stage k4 (t + h = 0.56) of the step from t = 0.55; the
// threshold sits between stage times so roundoff in t cannot move it.
BOOST_AUTO_TEST_CASE(nan_right_hand_side_stops_at_once) {
  int evaluations_after_nan = 0;
  const FunctionOde system(
      1, 0, [&evaluations_after_nan](double t, const ConstRef& x, const ConstRef&, VectorRef dxdt) {
        const bool broken = t > 0.557;
        if (broken) ++evaluations_after_nan;
        dxdt[0] = broken ? std::nan("") : -x[0];
      });
  const Vector times = Vector::LinSpaced(11, 0.0, 1.0);
  const SimulationResult result =
      WithStep(0.01).Integrate(system, Vector::Ones(1), times, Matrix(11, 0));
  BOOST_TEST(result.status == SimulationStatus::kNonFinite);
  BOOST_TEST(result.times.size() == 6);  // 0, 0.1, ..., 0.5
  BOOST_TEST(result.states.rows() == 6);
  BOOST_TEST(std::abs(result.time_reached - 0.55) < 1e-12);  // the start of the failed step
  BOOST_TEST(evaluations_after_nan == 1);
  BOOST_TEST(result.message.find("right-hand side (stage k4)") != std::string::npos);
}

BOOST_AUTO_TEST_CASE(validate_names_the_field_that_is_out_of_range) {
  Rk4Options options;
  options.max_step = -1.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("Rk4Options::max_step = -1; must be > 0"));
  options.max_step = 0.0;
  BOOST_CHECK_EXCEPTION(Rk4Integrator{options}, std::invalid_argument,
                        MessageContains("Rk4Options::max_step = 0; must be > 0"));
  options.max_step = INFINITY;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("Rk4Options::max_step = inf; must be finite"));
  BOOST_CHECK_NO_THROW(Rk4Options{}.Validate());
}

// An interval that would need more than 1e15 steps is a mistake in the options, not a long run.
BOOST_AUTO_TEST_CASE(rejects_an_interval_needing_an_absurd_number_of_steps) {
  const Vector times = (Vector(2) << 0.0, 1e10).finished();
  BOOST_CHECK_EXCEPTION(WithStep(1e-6).Integrate(Decay(1.0), Vector::Ones(1), times, Matrix(2, 0)),
                        std::invalid_argument,
                        MessageContains("sample interval 0 (1e+10 s) needs"));
}

BOOST_AUTO_TEST_SUITE_END()

namespace {

// A forward-mode dual number v + d·ε (ε² = 0): the smallest scalar other than double that
// Rk4Step must accept (ceres::Jet is one with N directions).
struct Dual {
  double v = 0.0;
  double d = 0.0;
};
Dual operator+(Dual a, Dual b) { return {a.v + b.v, a.d + b.d}; }
Dual operator*(double s, Dual a) { return {s * a.v, s * a.d}; }

// RK4's growth factor for x' = λx over one step: 1 + z + z²/2 + z³/6 + z⁴/24 with z = hλ (the
// Taylor polynomial of e^z to fourth order).
double Rk4Factor(double z) { return 1.0 + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0; }

}  // namespace

BOOST_AUTO_TEST_SUITE(rk4_step)

// x' = −2x, h = 0.1: z = −0.2 and x(h) = (1 − 0.2 + 0.02 − 0.008/6 + 0.0016/24) x(0)
// = 0.8187333… · x(0), against e^−0.2 = 0.8187307…: the fourth-order polynomial, not the
// exponential.
BOOST_AUTO_TEST_CASE(one_step_of_a_linear_system_is_the_fourth_order_taylor_factor) {
  double x = 3.0;
  double work[5];
  const int failed = integrators::Rk4Step(1, 0.1, &x, work,
                                          [](integrators::Rk4Stage, const double* s, double* d) {
                                            d[0] = -2.0 * s[0];
                                            return true;
                                          });
  BOOST_TEST(failed == 0);
  BOOST_TEST(std::abs(x - 3.0 * 0.81873333333333333) < 1e-15);
  BOOST_TEST(std::abs(x - 3.0 * Rk4Factor(-0.2)) < 1e-15);
  BOOST_TEST(std::abs(x - 3.0 * std::exp(-0.2)) > 1e-6);
}

// The stages are evaluated in the order k1..k4 at the start, middle, middle and end of the step,
// at x, x + (h/2) k1, x + (h/2) k2 and x + h k3. With f = (1, 2t) written as a function of the
// stage, k = (1, 0), (1, h), (1, h), (1, 2h): x(h) = x + h (1, h), the exact integral.
BOOST_AUTO_TEST_CASE(stages_come_in_order_at_the_start_middle_and_end) {
  using integrators::Rk4Stage;
  const double h = 0.5;
  double x[2] = {1.0, 4.0};
  double work[10];
  std::vector<Rk4Stage> stages;
  std::vector<double> arguments;
  const int failed = integrators::Rk4Step(2, h, x, work, [&](Rk4Stage stage, const double* s,
                                                             double* d) {
    stages.push_back(stage);
    arguments.push_back(s[0]);
    const double t = stage == Rk4Stage::kStart ? 0.0 : stage == Rk4Stage::kMiddle ? h / 2 : h;
    d[0] = 1.0;
    d[1] = 2.0 * t;
    return true;
  });
  BOOST_TEST(failed == 0);
  BOOST_TEST_REQUIRE(stages.size() == 4u);
  BOOST_TEST((stages[0] == Rk4Stage::kStart && stages[1] == Rk4Stage::kMiddle &&
              stages[2] == Rk4Stage::kMiddle && stages[3] == Rk4Stage::kEnd));
  BOOST_TEST(arguments[0] == 1.0);
  BOOST_TEST(arguments[1] == 1.25);  // x + (h/2)·1
  BOOST_TEST(arguments[2] == 1.25);
  BOOST_TEST(arguments[3] == 1.5);   // x + h·1
  BOOST_TEST(std::abs(x[0] - 1.5) < 1e-15);
  BOOST_TEST(std::abs(x[1] - 4.25) < 1e-15);  // 4 + ∫₀^0.5 2t dt
}

// A right-hand side that refuses a stage abandons the step: the stage is returned and x is left
// as it was.
BOOST_AUTO_TEST_CASE(a_refused_stage_leaves_the_state_unchanged) {
  double x[2] = {1.0, -1.0};
  double work[10];
  int calls = 0;
  const int failed = integrators::Rk4Step(2, 0.1, x, work,
                                          [&](integrators::Rk4Stage, const double* s, double* d) {
                                            d[0] = s[1];
                                            d[1] = -s[0];
                                            return ++calls < 3;
                                          });
  BOOST_TEST(failed == 3);
  BOOST_TEST(calls == 3);
  BOOST_TEST(x[0] == 1.0);
  BOOST_TEST(x[1] == -1.0);
}

// The step is a template on the scalar: with a dual number seeded by dx(0)/dx(0) = 1 it carries
// the derivative of the step, which for x' = λx is the growth factor itself.
BOOST_AUTO_TEST_CASE(steps_an_automatic_differentiation_scalar) {
  const double lambda = -1.5, h = 0.2;
  Dual x{2.0, 1.0};
  Dual work[5];
  const int failed = integrators::Rk4Step(1, h, &x, work,
                                          [&](integrators::Rk4Stage, const Dual* s, Dual* d) {
                                            d[0] = lambda * s[0];
                                            return true;
                                          });
  BOOST_TEST(failed == 0);
  BOOST_TEST(std::abs(x.v - 2.0 * Rk4Factor(h * lambda)) < 1e-14);
  BOOST_TEST(std::abs(x.d - Rk4Factor(h * lambda)) < 1e-14);
}

// Rk4Integrator steps with Rk4Step: one sample interval of one step gives the same bits.
BOOST_AUTO_TEST_CASE(the_integrator_takes_the_same_step) {
  const FunctionOde system = Oscillator(3.0);
  const Vector times = (Vector(2) << 0.0, 0.05).finished();
  const Vector x0 = (Vector(2) << 0.3, -0.7).finished();
  const SimulationResult result = WithStep(1.0).Integrate(system, x0, times, Matrix(2, 0));
  BOOST_TEST_REQUIRE(result.ok());
  double x[2] = {0.3, -0.7};
  double work[10];
  integrators::Rk4Step(2, 0.05, x, work, [](integrators::Rk4Stage, const double* s, double* d) {
    d[0] = s[1];
    d[1] = -9.0 * s[0];
    return true;
  });
  BOOST_TEST(result.states(1, 0) == x[0]);
  BOOST_TEST(result.states(1, 1) == x[1]);
}

BOOST_AUTO_TEST_SUITE_END()
