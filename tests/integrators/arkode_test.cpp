// Tests of integrators/arkode.hpp: the explicit Dormand–Prince 5(4) integrator against closed
// forms (with a control that jumps at every sample), against CVODE at a tight tolerance, its
// restarts, its control holds, and the problems that must end in a status, not an exception.

#include "integrators/arkode.hpp"

#include <Eigen/Core>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <memory>
#include <stdexcept>

#include "integrators/cvode.hpp"
#include "systems.hpp"
#include "test_util.hpp"

namespace {

using integrators::ErkIntegrator;
using integrators::ErkOptions;
using integrators::FunctionOde;
using integrators::SimulationResult;
using integrators::SimulationStatus;
using test_systems::ConstRef;
using test_systems::MatrixRef;
using test_systems::VectorRef;
using test_util::MessageContains;
using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;

ErkOptions WithTolerance(double relative_tolerance) {
  ErkOptions options;
  options.relative_tolerance = relative_tolerance;
  options.absolute_tolerance = relative_tolerance * 1e-2;
  return options;
}

// q' = p, p' = −ω² q + u: a harmonic oscillator driven by a held force.
FunctionOde ForcedOscillator(double omega) {
  return FunctionOde(2, 1, [omega](double, const ConstRef& x, const ConstRef& u, VectorRef dxdt) {
    dxdt[0] = x[1];
    dxdt[1] = -omega * omega * x[0] + u[0];
  });
}

// ForcedOscillator's exact samples under a zero-order hold: over each interval the force u_k is
// constant, so the deviation from the equilibrium q* = u_k/ω² rotates,
//   q(t_k + h) = q* + (q_k − q*) cos ωh + (p_k/ω) sin ωh,  p(t_k + h) = p_k cos ωh − ω (q_k − q*) sin ωh.
Matrix ForcedOscillatorExact(double omega, const Vector& x0, const Vector& times,
                             const Matrix& controls) {
  Matrix states(times.size(), 2);
  states.row(0) = x0.transpose();
  for (Eigen::Index k = 0; k + 1 < times.size(); ++k) {
    const double h = times[k + 1] - times[k];
    const double equilibrium = controls(k, 0) / (omega * omega);
    const double q = states(k, 0) - equilibrium;
    const double p = states(k, 1);
    states(k + 1, 0) = equilibrium + q * std::cos(omega * h) + p / omega * std::sin(omega * h);
    states(k + 1, 1) = p * std::cos(omega * h) - omega * q * std::sin(omega * h);
  }
  return states;
}

// CVODE BDF at rtol 1e-12: the reference for problems without a closed form.
Matrix TightReference(const integrators::OdeSystem& system, const Vector& x0, const Vector& times,
                      const Matrix& controls) {
  integrators::CvodeOptions tight;
  tight.relative_tolerance = 1e-12;
  tight.absolute_tolerance = 1e-14;
  tight.max_steps_per_interval = 100000;
  const SimulationResult result =
      integrators::CvodeIntegrator(tight).Integrate(system, x0, times, controls);
  BOOST_REQUIRE(result.ok());
  return result.states;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(arkode)

// x' = −k x over [0, 5] (k = 2): x(t) = x0 e^{−kt}.
BOOST_AUTO_TEST_CASE(exponential_decay_matches_the_closed_form) {
  const double rate = 2.0;  // [1/s]
  const FunctionOde system(1, 0, [rate](double, const ConstRef& x, const ConstRef&, VectorRef d) {
    d[0] = -rate * x[0];
  });
  const Vector times = Vector::LinSpaced(51, 0.0, 5.0);
  const SimulationResult result = ErkIntegrator(WithTolerance(1e-10))
                                      .Integrate(system, Vector::Constant(1, 3.0), times,
                                                 Matrix(times.size(), 0));
  BOOST_TEST_REQUIRE(result.ok());
  BOOST_TEST(result.time_reached == 5.0);
  BOOST_TEST(result.method == "erk");
  BOOST_TEST(result.method_reason.empty());
  const Vector exact = 3.0 * (-rate * times.array()).exp();
  const double error = (result.states.col(0) - exact).cwiseAbs().maxCoeff();
  BOOST_TEST_MESSAGE("ERK decay error " << error);
  // rtol 1e-10 on |x| <= 3: local errors of at most 3e-10 per step, damped by the contraction, and
  // the dense output between steps is of order 4 (measured 1e-11). 1e-8 is the bound CVODE's test
  // uses too; an order-1 step or a wrong interpolant would miss it by orders of magnitude.
  BOOST_TEST(error < 1e-8);
  BOOST_TEST(result.rhs_evaluations > 0);
  BOOST_TEST(result.steps > 0);
}

// The harmonic oscillator q'' = −ω²q + u with a force that jumps at every sample (1000 samples of
// 0.01 s, ω = 2π 1/s): the exact samples come from the closed form per interval. ERK must stop at
// each jump (a step across one would be off by about Δu·h²/2 ~ 5e-5 in q) and be at least as
// accurate as CVODE BDF at the same tolerance.
BOOST_AUTO_TEST_CASE(forced_oscillator_with_a_force_that_jumps_at_every_sample_is_exact) {
  const double omega = 2.0 * M_PI;  // [1/s]
  const FunctionOde system = ForcedOscillator(omega);
  const Vector times = Vector::LinSpaced(1000, 0.0, 9.99);
  const Matrix controls = test_systems::RandomControls(times.size(), omega * omega);
  const Vector x0 = (Vector(2) << 1.0, 0.0).finished();
  const Matrix exact = ForcedOscillatorExact(omega, x0, times, controls);
  for (const double rtol : {1e-6, 1e-8}) {
    BOOST_TEST_CONTEXT("rtol " << rtol) {
      const SimulationResult erk =
          ErkIntegrator(WithTolerance(rtol)).Integrate(system, x0, times, controls);
      integrators::CvodeOptions bdf_options;
      bdf_options.relative_tolerance = rtol;
      bdf_options.absolute_tolerance = rtol * 1e-2;
      const SimulationResult bdf =
          integrators::CvodeIntegrator(bdf_options).Integrate(system, x0, times, controls);
      BOOST_TEST_REQUIRE(erk.ok());
      BOOST_TEST_REQUIRE(bdf.ok());
      const double erk_error = (erk.states - exact).cwiseAbs().maxCoeff();
      const double bdf_error = (bdf.states - exact).cwiseAbs().maxCoeff();
      BOOST_TEST_MESSAGE("rtol " << rtol << ": ERK error " << erk_error << " (" << erk.steps
                                 << " steps), BDF error " << bdf_error << " (" << bdf.steps
                                 << " steps)");
      // The samples cap the step at h = 0.01 s, below what either tolerance asks for, so the error
      // is DP5's own on a rotation by ωh = 0.063: |R(iωh) − e^{iωh}| = 2.8e-4·(ωh)^6 = 1.7e-11 of
      // the amplitude per step (from its stability function R), kept by every step of an undamped
      // oscillator: 1000 steps × |p| <= ~10 give ~2e-7 (measured 1.7e-7 at both tolerances).
      // 1e-6 is the bound; a step across a jump would cost ~5e-5.
      BOOST_TEST(erk_error < 1e-6);
      // Not less accurate than CVODE at the same tolerance (BDF restarts at order 1 at every
      // jump; measured ~1e-4 at rtol 1e-6).
      BOOST_TEST(erk_error <= bdf_error);
    }
  }
}

// The nonlinear 4-state model with a random torque at every sample: ERK at rtol 1e-6 against CVODE
// BDF at rtol 1e-12. A restart costs one step, not a new step-size search: one step per sample.
BOOST_AUTO_TEST_CASE(matches_a_tight_reference_and_restarts_with_the_step_it_had) {
  const FunctionOde system = test_systems::CoupledPendulums();
  const Vector times = Vector::LinSpaced(1000, 0.0, 9.99);
  const Matrix controls = test_systems::RandomControls(times.size(), 2.0);
  const Vector x0 = (Vector(4) << 1.0, 0.0, -0.5, 0.0).finished();
  const Matrix reference = TightReference(system, x0, times, controls);
  const SimulationResult result =
      ErkIntegrator(WithTolerance(1e-6)).Integrate(system, x0, times, controls);
  BOOST_TEST_REQUIRE(result.ok());
  const double error = (result.states - reference).cwiseAbs().maxCoeff();
  BOOST_TEST_MESSAGE("ERK rtol 1e-6 vs BDF rtol 1e-12: " << error << ", " << result.steps
                                                         << " steps, " << result.rhs_evaluations
                                                         << " evaluations");
  // |x| <= ~2 and the step is capped at the 0.01 s sample (|λ|h <= 0.04): measured 2e-9. rtol
  // itself (1e-6) is the bound: the claim is "no accuracy lost", and CVODE BDF at rtol 1e-6 is off
  // by 1.4e-3 here.
  BOOST_TEST(error < 1e-6);
  // 999 intervals: a few steps to find the first step size, then one step each (measured 1007).
  // Restarting with the last *accepted* step, which was clipped to reach the sample, would need
  // two steps per interval (2005).
  BOOST_TEST(result.steps < 1100);
  // Per step: 6 new stages (the 7th is reused, FSAL), the stage lost at each restart, and the
  // dense output's extra evaluation: 8 per interval (measured 8042).
  BOOST_TEST(result.rhs_evaluations < 9 * 1000);
}

// x' = u with u changing at every (irregular) sample time: x(t_k) = x0 + Σ_{j<k} u_j (t_{j+1} − t_j).
BOOST_AUTO_TEST_CASE(zero_order_hold_gives_the_exact_piecewise_linear_integral) {
  const FunctionOde system(1, 1, [](double, const ConstRef&, const ConstRef& u, VectorRef d) {
    d[0] = u[0];
  });
  const Vector steps = (Vector(8) << 0.1, 0.05, 0.2, 0.01, 0.3, 0.15, 0.07, 0.12).finished();
  Vector times(steps.size() + 1);
  times[0] = 0.5;
  for (Eigen::Index k = 0; k < steps.size(); ++k) times[k + 1] = times[k] + steps[k];
  const Matrix controls = (Matrix(8, 1) << 1.0, -2.0, 0.5, 3.0, 3.0, -1.0, 0.25, 2.0).finished();
  Vector exact(times.size());
  exact[0] = -0.4;
  for (Eigen::Index k = 0; k < steps.size(); ++k) exact[k + 1] = exact[k] + controls(k, 0) * steps[k];
  const SimulationResult result =
      ErkIntegrator().Integrate(system, Vector::Constant(1, -0.4), times, controls);
  BOOST_TEST_REQUIRE(result.ok());
  // Every Runge–Kutta method integrates a constant exactly once each piece starts afresh at its
  // sample: only roundoff (~1e-16 per operation) remains. Stepping across a jump: ~1e-2.
  BOOST_TEST((result.states.col(0) - exact).cwiseAbs().maxCoeff() < 1e-12);
}

// Identical control rows are one run: no restart at those samples, ERK steps across them and
// interpolates; 1000 samples of a smooth decay take far fewer than 1000 steps. When every row
// differs, each interval needs a step of its own.
BOOST_AUTO_TEST_CASE(identical_control_rows_skip_the_restart) {
  const FunctionOde system(1, 1, [](double, const ConstRef& x, const ConstRef& u, VectorRef d) {
    d[0] = -x[0] + u[0];
  });
  const Vector times = Vector::LinSpaced(1001, 0.0, 10.0);
  const ErkIntegrator integrator;
  const SimulationResult held =
      integrator.Integrate(system, Vector::Zero(1), times, Matrix::Ones(times.size(), 1));
  BOOST_TEST_REQUIRE(held.ok());
  BOOST_TEST_MESSAGE("held control: " << held.steps << " steps");
  BOOST_TEST(held.steps < 500);
  // x(t) = 1 − e^{−t}; rtol 1e-8 and the order-4 dense output between steps: 1e-6 is the bound.
  const Vector exact = 1.0 - (-times.array()).exp();
  BOOST_TEST((held.states.col(0) - exact).cwiseAbs().maxCoeff() < 1e-6);

  const SimulationResult switched = integrator.Integrate(
      system, Vector::Zero(1), times, test_systems::RandomControls(times.size(), 1.0));
  BOOST_TEST_REQUIRE(switched.ok());
  BOOST_TEST(switched.steps >= 1000);
}

// x' = u with u interpolated linearly: x(t_k) is the trapezoid rule of the samples, exactly (the
// integrand is piecewise linear, and a Runge–Kutta method of order >= 2 integrates a linear
// function exactly).
BOOST_AUTO_TEST_CASE(linear_hold_integrates_the_piecewise_linear_control) {
  const FunctionOde system(1, 1, [](double, const ConstRef&, const ConstRef& u, VectorRef d) {
    d[0] = u[0];
  });
  const int n = 50;
  Vector times(n);
  Matrix controls(n, 1);
  for (int k = 0; k < n; ++k) {
    times[k] = 0.1 * k + 0.01 * (k % 3);  // irregular sampling
    controls(k, 0) = std::cos(0.7 * k) + 0.3 * k;
  }
  ErkOptions options = WithTolerance(1e-10);
  options.control_hold = integrators::ControlHold::kLinear;
  const SimulationResult result = ErkIntegrator(options).Integrate(system, Vector::Zero(1), times,
                                                                   controls);
  BOOST_TEST_REQUIRE(result.ok());
  double trapezoid = 0.0;
  double error = 0.0;
  for (int k = 1; k < n; ++k) {
    trapezoid += 0.5 * (controls(k - 1, 0) + controls(k, 0)) * (times[k] - times[k - 1]);
    error = std::max(error, std::abs(result.states(k, 0) - trapezoid));
  }
  BOOST_TEST_MESSAGE("ERK linear hold: error " << error << ", " << result.steps << " steps");
  // ERK stops at every sample, where the slope bends, so no step straddles a kink and each
  // integrates a linear function: exact but for roundoff (|x| <= ~50, ~50 sums: ~1e-13). A step
  // across a kink would only be held to the tolerance, rtol·|x| ~ 5e-9.
  BOOST_TEST(error < 1e-11);
  BOOST_TEST(result.steps >= n - 1);
}

// x' = −1/x from x(0) = 1: x(t) = √(1 − 2t) reaches 0 at t = 0.5, where |x'| → ∞. ERK's error test
// holds too close to the singularity for the step to reach its lower bound before it: the sample
// at t = 0.5 itself may come back (≈ 1e-4, the exact value being 0), and the run fails in the next
// interval at the bound, with the time. The samples before t = 0.5 are the closed form's.
BOOST_AUTO_TEST_CASE(a_finite_time_singularity_is_a_failure_not_a_success) {
  const FunctionOde system(1, 0, [](double, const ConstRef& x, const ConstRef&, VectorRef d) {
    d[0] = -1.0 / x[0];
  });
  const Vector times = Vector::LinSpaced(11, 0.0, 1.0);
  const SimulationResult result =
      ErkIntegrator().Integrate(system, Vector::Ones(1), times, Matrix(times.size(), 0));
  BOOST_TEST_MESSAGE("ERK: " << result.status << " at t = " << result.time_reached << ": "
                             << result.message);
  BOOST_TEST(result.status == SimulationStatus::kSolverFailure);
  BOOST_TEST(result.message.find("ARK_ERR_FAILURE") == 0, result.message);
  BOOST_TEST(result.message.find("lower bound") != std::string::npos, result.message);
  BOOST_TEST(result.time_reached > 0.49);
  BOOST_TEST(result.time_reached < 0.5 + 1e-6);  // at most a hair past the singularity
  BOOST_TEST_REQUIRE(result.times.size() >= 5);
  BOOST_TEST(result.times.size() <= 6);  // t = 0 .. 0.4, perhaps 0.5
  const Vector exact = (1.0 - 2.0 * result.times.head(5).array()).sqrt();
  // rtol 1e-8 per step; the error grows as x → 0 (|x'| = 1/x): 1e-5 bounds it at x = 0.45.
  BOOST_TEST((result.states.col(0).head(5) - exact).cwiseAbs().maxCoeff() < 1e-5);
  BOOST_TEST(ErkOptions{}.min_step_relative == 1e-10);
}

// A right-hand side that becomes NaN at t = 0.5 (a learned model leaving its domain): kNonFinite
// near t = 0.5 with ARKODE's flag, after a bounded number of retries.
BOOST_AUTO_TEST_CASE(nan_right_hand_side_is_reported_as_a_failure) {
  const FunctionOde system(1, 0, [](double t, const ConstRef& x, const ConstRef&, VectorRef d) {
    d[0] = t < 0.5 ? -x[0] : std::nan("");
  });
  const Vector times = Vector::LinSpaced(11, 0.0, 1.0);
  const SimulationResult result =
      ErkIntegrator().Integrate(system, Vector::Ones(1), times, Matrix(times.size(), 0));
  BOOST_TEST_MESSAGE("ERK NaN: " << result.status << " at t = " << result.time_reached << ": "
                                 << result.message);
  BOOST_TEST(result.status == SimulationStatus::kNonFinite);
  BOOST_TEST(result.message.find("ARK_") == 0, result.message);
  BOOST_TEST(result.message.find("non-finite") != std::string::npos, result.message);
  // The retries (each from the last accepted step with a quarter of the step) crept up to the
  // boundary: the last accepted step ends within 1e-6 of t = 0.5, not at the sample t = 0.4.
  BOOST_TEST(result.time_reached <= 0.5);
  BOOST_TEST(result.time_reached > 0.5 - 1e-6);
  // Bounded work: 100 non-finite evaluations, each after a few accepted stages.
  BOOST_TEST(result.rhs_evaluations < 2000);
  BOOST_TEST(result.times.size() == 5);  // t = 0 .. 0.4; 0.5 was not reached
  BOOST_TEST(result.states.allFinite());
}

// One NaN from a trial step that overshot (f is NaN exactly once, at its first evaluation past
// t = 0.3): the step is retried smaller and the run succeeds, as CVODE's recoverable failures do.
BOOST_AUTO_TEST_CASE(a_single_non_finite_evaluation_is_retried_not_fatal) {
  auto failed = std::make_shared<bool>(false);
  const FunctionOde system(1, 0, [failed](double t, const ConstRef& x, const ConstRef&, VectorRef d) {
    if (t > 0.3 && !*failed) {
      *failed = true;
      d[0] = std::nan("");
      return;
    }
    d[0] = -x[0];
  });
  const Vector times = Vector::LinSpaced(11, 0.0, 1.0);
  const SimulationResult result =
      ErkIntegrator().Integrate(system, Vector::Ones(1), times, Matrix(times.size(), 0));
  BOOST_TEST_REQUIRE(result.ok(), result.message);
  BOOST_TEST(*failed);
  const Vector exact = (-times.array()).exp();
  // As the decay test (rtol 1e-8 on |x| <= 1); the retry repeats the interval from its sample.
  BOOST_TEST((result.states.col(0) - exact).cwiseAbs().maxCoeff() < 1e-8);
}

// NaN at the very first evaluation: nothing can be integrated.
BOOST_AUTO_TEST_CASE(nan_at_the_initial_time_is_non_finite) {
  const FunctionOde system(1, 0, [](double, const ConstRef&, const ConstRef&, VectorRef d) {
    d[0] = std::nan("");
  });
  const Vector times = Vector::LinSpaced(3, 0.0, 1.0);
  const SimulationResult result =
      ErkIntegrator().Integrate(system, Vector::Ones(1), times, Matrix(times.size(), 0));
  BOOST_TEST(result.status == SimulationStatus::kNonFinite);
  BOOST_TEST(result.message.find("ARK_RHSFUNC_FAIL") == 0, result.message);
  BOOST_TEST(result.time_reached == 0.0);
  BOOST_TEST(result.times.size() == 1);
}

// An exception thrown inside f must not unwind through ARKODE's C frames; it is rethrown from
// Integrate() once ERKStepEvolve has returned.
BOOST_AUTO_TEST_CASE(exception_in_the_right_hand_side_propagates) {
  const FunctionOde system(1, 0, [](double t, const ConstRef& x, const ConstRef&, VectorRef d) {
    if (t > 0.3) throw std::runtime_error("model evaluation failed at t > 0.3");
    d[0] = -x[0];
  });
  const Vector times = Vector::LinSpaced(11, 0.0, 1.0);
  BOOST_CHECK_EXCEPTION(
      ErkIntegrator().Integrate(system, Vector::Ones(1), times, Matrix(times.size(), 0)),
      std::runtime_error, MessageContains("model evaluation failed"));
}

// Too few steps allowed per output interval: ARK_TOO_MUCH_WORK after exactly that many steps.
BOOST_AUTO_TEST_CASE(step_limit_reports_too_much_work) {
  const double omega = 2.0 * M_PI;
  const FunctionOde system(2, 0, [omega](double, const ConstRef& x, const ConstRef&, VectorRef d) {
    d[0] = x[1];
    d[1] = -omega * omega * x[0];
  });
  const Vector times = (Vector(2) << 0.0, 10.0).finished();
  ErkOptions options;
  options.max_steps_per_interval = 20;  // 10 periods at rtol 1e-8 need hundreds of steps
  const SimulationResult result =
      ErkIntegrator(options).Integrate(system, Vector::Unit(2, 0), times, Matrix(2, 0));
  BOOST_TEST(result.status == SimulationStatus::kSolverFailure);
  BOOST_TEST(result.message.find("ARK_TOO_MUCH_WORK") == 0, result.message);
  BOOST_TEST(result.steps == 20);
  BOOST_TEST(result.times.size() == 1);
  BOOST_TEST(result.time_reached > 0.0);
  BOOST_TEST(result.time_reached < 10.0);
}

// max_step_size caps the step: 1 s at h <= 0.01 s takes at least 100 steps.
BOOST_AUTO_TEST_CASE(max_step_size_limits_the_internal_step) {
  const FunctionOde system(1, 0, [](double, const ConstRef& x, const ConstRef&, VectorRef d) {
    d[0] = -x[0];
  });
  ErkOptions options;
  options.max_step_size = 0.01;
  const SimulationResult result = ErkIntegrator(options).Integrate(
      system, Vector::Ones(1), (Vector(2) << 0.0, 1.0).finished(), Matrix(2, 0));
  BOOST_TEST_REQUIRE(result.ok());
  BOOST_TEST(result.steps >= 100);
}

BOOST_AUTO_TEST_CASE(a_single_time_returns_the_initial_state) {
  const FunctionOde system(1, 0, [](double, const ConstRef& x, const ConstRef&, VectorRef d) {
    d[0] = -x[0];
  });
  const SimulationResult result = ErkIntegrator().Integrate(
      system, Vector::Constant(1, 0.7), Vector::Constant(1, 2.0), Matrix(1, 0));
  BOOST_TEST(result.ok());
  BOOST_TEST(result.states.rows() == 1);
  BOOST_TEST(result.states(0, 0) == 0.7);
  BOOST_TEST(result.time_reached == 2.0);
}

BOOST_AUTO_TEST_CASE(validate_names_the_field_that_is_out_of_range) {
  ErkOptions options;
  options.relative_tolerance = -1.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("ErkOptions::relative_tolerance = -1; must be > 0"));
  BOOST_CHECK_EXCEPTION(ErkIntegrator{options}, std::invalid_argument,
                        MessageContains("ErkOptions::relative_tolerance"));
  options = {};
  options.absolute_tolerance = std::nan("");
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("ErkOptions::absolute_tolerance = nan"));
  options = {};
  options.max_steps_per_interval = 0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("ErkOptions::max_steps_per_interval = 0; must be > 0"));
  options = {};
  options.min_step_relative = 1.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("ErkOptions::min_step_relative = 1; must be in [0, 1)"));
  BOOST_CHECK_NO_THROW(ErkOptions{}.Validate());
}

BOOST_AUTO_TEST_SUITE_END()
