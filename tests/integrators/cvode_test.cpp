// Tests of integrators/cvode.hpp: CVODE against closed forms, against RK4, with zero-order-hold
// controls, with and without the analytic Jacobian, and on problems that must fail cleanly.

#include "integrators/cvode.hpp"

#include <Eigen/Core>
#include <boost/test/unit_test.hpp>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "integrators/rk4.hpp"
#include "test_util.hpp"

namespace {

using integrators::CvodeIntegrator;
using integrators::CvodeOptions;
using integrators::FunctionOde;
using integrators::SimulationResult;
using integrators::SimulationStatus;
using test_util::MessageContains;
using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;
using ConstRef = Eigen::Ref<const Eigen::VectorXd>;
using VectorRef = Eigen::Ref<Eigen::VectorXd>;
using MatrixRef = Eigen::Ref<Eigen::MatrixXd>;

// Tight tolerances for the closed-form checks. CVODE bounds the local error of each step by about
// rtol·|x| + atol; the global error after a few hundred steps is a small multiple of that.
CvodeOptions TightOptions(CvodeOptions::Method method) {
  CvodeOptions options;
  options.method = method;
  options.relative_tolerance = 1e-10;
  options.absolute_tolerance = 1e-12;
  return options;
}

// One state from x(0) = 1, no control, default options but the method.
SimulationResult IntegrateFromOne(const integrators::OdeSystem& system,
                                  CvodeOptions::Method method, const Vector& times) {
  CvodeOptions options;
  options.method = method;
  return CvodeIntegrator(options).Integrate(system, Vector::Ones(1), times,
                                            Matrix(times.size(), 0));
}

const std::vector<CvodeOptions::Method> kMethods = {CvodeOptions::Method::kBdf,
                                                    CvodeOptions::Method::kAdams};

const char* Name(CvodeOptions::Method method) {
  return method == CvodeOptions::Method::kBdf ? "BDF" : "Adams";
}

// x' = −k x, x(t) = x0 e^{−kt}.
FunctionOde Decay(double rate) {
  return FunctionOde(
      1, 0,
      [rate](double, const ConstRef& x, const ConstRef&, VectorRef dxdt) {
        dxdt[0] = -rate * x[0];
      },
      [rate](double, const ConstRef&, const ConstRef&, MatrixRef jacobian) {
        jacobian(0, 0) = -rate;
      });
}

// q' = p, p' = −ω² q, q(t) = cos ωt, p(t) = −ω sin ωt from (1, 0).
FunctionOde Oscillator(double omega) {
  return FunctionOde(
      2, 0,
      [omega](double, const ConstRef& x, const ConstRef&, VectorRef dxdt) {
        dxdt[0] = x[1];
        dxdt[1] = -omega * omega * x[0];
      },
      [omega](double, const ConstRef&, const ConstRef&, MatrixRef jacobian) {
        jacobian << 0.0, 1.0, -omega * omega, 0.0;
      });
}

// A damped pendulum driven by a torque u: θ' = ω, ω' = −(g/l) sin θ − c ω + u.
FunctionOde DrivenPendulum() {
  constexpr double kGravityOverLength = 9.81;  // [1/s²]
  constexpr double kDamping = 0.3;             // [1/s]
  return FunctionOde(
      2, 1,
      [](double, const ConstRef& x, const ConstRef& u, VectorRef dxdt) {
        dxdt[0] = x[1];
        dxdt[1] = -kGravityOverLength * std::sin(x[0]) - kDamping * x[1] + u[0];
      },
      [](double, const ConstRef& x, const ConstRef&, MatrixRef jacobian) {
        jacobian << 0.0, 1.0, -kGravityOverLength * std::cos(x[0]), -kDamping;
      });
}

// Van der Pol, q'' − μ (1 − q²) q' + q = 0 with μ = 5 (mildly stiff), and a Jacobian call counter.
FunctionOde VanDerPol(int* jacobian_calls) {
  constexpr double kMu = 5.0;
  return FunctionOde(
      2, 0,
      [](double, const ConstRef& x, const ConstRef&, VectorRef dxdt) {
        dxdt[0] = x[1];
        dxdt[1] = kMu * (1.0 - x[0] * x[0]) * x[1] - x[0];
      },
      [jacobian_calls](double, const ConstRef& x, const ConstRef&, MatrixRef jacobian) {
        ++*jacobian_calls;
        jacobian << 0.0, 1.0, -2.0 * kMu * x[0] * x[1] - 1.0, kMu * (1.0 - x[0] * x[0]);
      });
}

// Piecewise-constant inputs that change at every sample: a fixed, irregular pattern in [−1, 1].
Matrix SteppedControls(Eigen::Index rows) {
  Matrix controls(rows, 1);
  for (Eigen::Index k = 0; k < rows; ++k) controls(k, 0) = std::sin(1.7 * k) * std::cos(0.3 * k);
  return controls;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(cvode)

// x' = −k x over [0, 5] (k = 2, x decays by e^{−10}); each method must meet the closed form.
BOOST_AUTO_TEST_CASE(exponential_decay_matches_closed_form_for_bdf_and_adams) {
  const double rate = 2.0;
  const FunctionOde system = Decay(rate);
  const Vector times = Vector::LinSpaced(51, 0.0, 5.0);
  for (const auto method : kMethods) {
    BOOST_TEST_CONTEXT("method " << Name(method)) {
      const SimulationResult result =
          CvodeIntegrator(TightOptions(method))
              .Integrate(system, Vector::Constant(1, 3.0), times, Matrix(times.size(), 0));
      BOOST_TEST_REQUIRE(result.ok());
      BOOST_TEST(result.time_reached == 5.0);
      BOOST_TEST(result.states.rows() == times.size());
      const Vector exact = 3.0 * (-rate * times.array()).exp();
      const double error = (result.states.col(0) - exact).cwiseAbs().maxCoeff();
      BOOST_TEST_MESSAGE(Name(method) << " decay error " << error);
      // rtol 1e-10 on |x| ≤ 3 allows local errors of 3e-10 per step; on this contracting problem
      // they do not accumulate beyond a few times that (measured ~1e-9). 1e-8 is the bound.
      BOOST_TEST(error < 1e-8);
      BOOST_TEST(result.rhs_evaluations > 0);
      BOOST_TEST(result.steps > 0);
      // The result names its method, as ToString and ParseCvodeMethod spell it.
      BOOST_TEST(result.method == integrators::ToString(method));
      BOOST_TEST((integrators::ParseCvodeMethod(result.method) == method));
      BOOST_TEST(result.method_reason.empty());
    }
  }
}

// The harmonic oscillator over 5 periods, against cos ωt and −ω sin ωt.
BOOST_AUTO_TEST_CASE(harmonic_oscillator_matches_closed_form_for_bdf_and_adams) {
  const double omega = 2.0 * M_PI;  // one period per second
  const FunctionOde system = Oscillator(omega);
  const Vector times = Vector::LinSpaced(101, 0.0, 5.0);
  for (const auto method : kMethods) {
    BOOST_TEST_CONTEXT("method " << Name(method)) {
      const SimulationResult result =
          CvodeIntegrator(TightOptions(method))
              .Integrate(system, Vector::Unit(2, 0), times, Matrix(times.size(), 0));
      BOOST_TEST_REQUIRE(result.ok());
      const Vector q = (omega * times.array()).cos();
      const Vector p = -omega * (omega * times.array()).sin();
      const double error_q = (result.states.col(0) - q).cwiseAbs().maxCoeff();
      const double error_p = (result.states.col(1) - p).cwiseAbs().maxCoeff() / omega;
      BOOST_TEST_MESSAGE(Name(method) << " oscillator errors " << error_q << " " << error_p);
      // The oscillator does not damp errors: the phase error grows linearly with the number of
      // steps (~1000 here), each adding up to ~rtol. Measured ≤ 2e-8 (BDF, whose error constants
      // are larger) and ~1e-9 (Adams); 1e-6 bounds the worst case (p is scaled by 1/ω).
      BOOST_TEST(error_q < 1e-6);
      BOOST_TEST(error_p < 1e-6);
    }
  }
}

// Two independent methods on a nonlinear, controlled system: CVODE (variable order and step) and
// RK4 with h = 1e-3 (global error ~h⁴ ≈ 1e-12 here) must agree with each other.
BOOST_AUTO_TEST_CASE(agrees_with_rk4_on_a_driven_damped_pendulum) {
  const FunctionOde system = DrivenPendulum();
  const Vector times = Vector::LinSpaced(201, 0.0, 10.0);  // 0.05 s samples
  const Matrix controls = 4.0 * SteppedControls(times.size());
  const Vector x0 = (Vector(2) << 2.5, 0.0).finished();  // large swing: strongly nonlinear
  integrators::Rk4Options rk4_options;
  rk4_options.max_step = 1e-3;
  const SimulationResult reference =
      integrators::Rk4Integrator(rk4_options).Integrate(system, x0, times, controls);
  BOOST_TEST_REQUIRE(reference.ok());
  for (const auto method : kMethods) {
    BOOST_TEST_CONTEXT("method " << Name(method)) {
      const SimulationResult result =
          CvodeIntegrator(TightOptions(method)).Integrate(system, x0, times, controls);
      BOOST_TEST_REQUIRE(result.ok());
      const double difference = (result.states - reference.states).cwiseAbs().maxCoeff();
      BOOST_TEST_MESSAGE(Name(method) << " CVODE vs RK4 " << difference);
      // CVODE restarts at order 1 after each of the 200 control jumps; with rtol 1e-10 its global
      // error stays below ~1e-7 (measured 5e-8 BDF, 2e-8 Adams; the pendulum is damped). 1e-6 is
      // well above both methods' errors and far below what stepping across a control jump would
      // cost (an error of order Δu·h, with jumps Δu of up to 8 rad/s²).
      BOOST_TEST(difference < 1e-6);
    }
  }
}

// x' = u with u changing at every (irregular) sample time: x(t_k) = x0 + Σ_{j<k} u_j (t_{j+1} −
// t_j) exactly. Stepping across a jump would be off by O(Δu Δt) ≈ 1e-2.
BOOST_AUTO_TEST_CASE(zero_order_hold_gives_the_exact_piecewise_linear_integral) {
  const FunctionOde system(
      1, 1, [](double, const ConstRef&, const ConstRef& u, VectorRef dxdt) { dxdt[0] = u[0]; });
  const Vector steps = (Vector(8) << 0.1, 0.05, 0.2, 0.01, 0.3, 0.15, 0.07, 0.12).finished();
  Vector times(steps.size() + 1);
  times[0] = 0.5;
  for (Eigen::Index k = 0; k < steps.size(); ++k) times[k + 1] = times[k] + steps[k];
  const Matrix controls = (Matrix(8, 1) << 1.0, -2.0, 0.5, 3.0, 3.0, -1.0, 0.25, 2.0).finished();
  Vector exact(times.size());
  exact[0] = -0.4;
  for (Eigen::Index k = 0; k < steps.size(); ++k)
    exact[k + 1] = exact[k] + controls(k, 0) * steps[k];
  for (const auto method : kMethods) {
    BOOST_TEST_CONTEXT("method " << Name(method)) {
      const SimulationResult result =
          CvodeIntegrator(TightOptions(method))
              .Integrate(system, Vector::Constant(1, -0.4), times, controls);
      BOOST_TEST_REQUIRE(result.ok());
      const double error = (result.states.col(0) - exact).cwiseAbs().maxCoeff();
      BOOST_TEST_MESSAGE(Name(method) << " zero-order-hold error " << error);
      // A piecewise-linear solution is integrated exactly by every consistent multistep method
      // once each piece starts afresh, so only roundoff (≈ 1e-16 per operation) remains.
      BOOST_TEST(error < 1e-12);
    }
  }
}

// Identical control rows are one run: CVODE is neither stopped nor restarted at those samples, so
// 1000 samples of a smooth decay take far fewer than 1000 steps. When every row differs, each
// interval needs at least one step of its own.
BOOST_AUTO_TEST_CASE(identical_control_rows_skip_the_restart) {
  const FunctionOde system(1, 1, [](double, const ConstRef& x, const ConstRef& u, VectorRef dxdt) {
    dxdt[0] = -x[0] + u[0];
  });
  const Vector times = Vector::LinSpaced(1001, 0.0, 10.0);
  const CvodeIntegrator integrator;
  const SimulationResult held =
      integrator.Integrate(system, Vector::Zero(1), times, Matrix::Ones(times.size(), 1));
  BOOST_TEST_REQUIRE(held.ok());
  BOOST_TEST(held.steps < 500);
  // With u ≡ 1, x(t) = 1 − e^{−t}. The default tolerances (rtol 1e-8) and interpolation between
  // steps keep the error near 1e-8; 1e-6 is the bound.
  const Vector exact = 1.0 - (-times.array()).exp();
  BOOST_TEST((held.states.col(0) - exact).cwiseAbs().maxCoeff() < 1e-6);

  const SimulationResult switched =
      integrator.Integrate(system, Vector::Zero(1), times, SteppedControls(times.size()));
  BOOST_TEST_REQUIRE(switched.ok());
  BOOST_TEST(switched.steps >= 1000);
}

// With use_jacobian the system's ∂f/∂x is called; without it CVODE uses difference quotients. Both
// solve the same error-controlled problem, so they agree to the solution's accuracy.
BOOST_AUTO_TEST_CASE(uses_the_analytic_jacobian_and_matches_difference_quotients) {
  int jacobian_calls = 0;
  const FunctionOde system = VanDerPol(&jacobian_calls);
  const Vector times = Vector::LinSpaced(101, 0.0, 10.0);
  const Vector x0 = (Vector(2) << 2.0, 0.0).finished();
  CvodeOptions options = TightOptions(CvodeOptions::Method::kBdf);
  options.use_jacobian = true;
  const SimulationResult analytic =
      CvodeIntegrator(options).Integrate(system, x0, times, Matrix(times.size(), 0));
  BOOST_TEST_REQUIRE(analytic.ok());
  BOOST_TEST(jacobian_calls > 0);
  const int calls_with_jacobian = jacobian_calls;

  options.use_jacobian = false;
  const SimulationResult quotients =
      CvodeIntegrator(options).Integrate(system, x0, times, Matrix(times.size(), 0));
  BOOST_TEST_REQUIRE(quotients.ok());
  BOOST_TEST(jacobian_calls == calls_with_jacobian);  // not called again
  // Difference quotients cost n = 2 extra f evaluations per Jacobian.
  BOOST_TEST(quotients.rhs_evaluations > analytic.rhs_evaluations);
  const double difference = (analytic.states - quotients.states).cwiseAbs().maxCoeff();
  BOOST_TEST_MESSAGE("Jacobian vs difference quotients " << difference);
  // The Jacobian only steers Newton's iteration; the local error test (rtol 1e-10 on |x| ≤ ~10)
  // is the same, so the two runs differ by their global errors (measured 3e-8 on this limit
  // cycle). 1e-6 leaves room; a wrong Jacobian would not change the answer either, only the cost,
  // which is why the call count is checked separately.
  BOOST_TEST(difference < 1e-6);
}

// x' = x² from x(0) = 1 has x = 1/(1 − t), which blows up at t = 1. Asked to reach t = 2, CVODE
// must report a failure near t = 1, keep the samples before it, and return promptly.
BOOST_AUTO_TEST_CASE(blow_up_returns_a_failure_with_the_cvode_flag) {
  const FunctionOde system(1, 0, [](double, const ConstRef& x, const ConstRef&, VectorRef dxdt) {
    dxdt[0] = x[0] * x[0];
  });
  const Vector times = Vector::LinSpaced(21, 0.0, 2.0);  // 0.1 s samples
  for (const auto method : kMethods) {
    BOOST_TEST_CONTEXT("method " << Name(method)) {
      CvodeOptions options;
      options.method = method;
      options.max_steps_per_interval = 500;
      const SimulationResult result = CvodeIntegrator(options).Integrate(
          system, Vector::Ones(1), times, Matrix(times.size(), 0));
      BOOST_TEST_MESSAGE(Name(method) << " blow-up: " << result.status << " at t = "
                                      << result.time_reached << ": " << result.message);
      BOOST_TEST(!result.ok());
      // CVODE can only creep up to the singularity: it stops at most a hair past t = 1.
      BOOST_TEST(result.time_reached < 1.0 + 1e-6);
      BOOST_TEST(result.time_reached > 0.9);  // and it did integrate the smooth part
      BOOST_TEST(result.message.find("CV_") == 0);
      // Samples 0 .. 0.9 are kept (t = 1 itself cannot be reached) and are accurate.
      BOOST_TEST(result.times.size() == 10);
      BOOST_TEST(result.states.rows() == 10);
      const Vector exact = 1.0 / (1.0 - result.times.array());
      // Default rtol 1e-8 per step, but the problem amplifies errors: the variational equation
      // δ' = 2xδ makes a relative error made at s grow by (1 − s)/(1 − t), 10× by t = 0.9, on
      // top of accumulation over a few hundred steps. Measured ~4e-6; 1e-4 is the bound.
      BOOST_TEST(((result.states.col(0) - exact).array() / exact.array()).abs().maxCoeff() < 1e-4);
      // No hang: the work is bounded by the step limit (500 per interval, 11 intervals tried at
      // most), counted, not timed.
      BOOST_TEST(result.steps <= 500 * 11);
    }
  }
}

// x' = −1/x from x(0) = 1: x(t) = √(1 − 2t) reaches 0 at t = 0.5, where |x'| → ∞. Without a
// lower bound on the step CVODE crossed the singularity and reported success with x ≈ 5.6e3 at
// t = 0.5 and 9.4e9 at t = 1. With CvodeOptions::min_step_relative it stops there as a failure,
// with the time; the samples before are the closed form's.
BOOST_AUTO_TEST_CASE(a_finite_time_singularity_is_a_failure_not_a_success) {
  const FunctionOde system(1, 0, [](double, const ConstRef& x, const ConstRef&, VectorRef dxdt) {
    dxdt[0] = -1.0 / x[0];
  });
  const Vector times = Vector::LinSpaced(11, 0.0, 1.0);
  for (const auto method : kMethods) {
    BOOST_TEST_CONTEXT("method " << Name(method)) {
      const SimulationResult result = IntegrateFromOne(system, method, times);
      BOOST_TEST_MESSAGE(Name(method) << ": " << result.status << " at t = "
                                      << result.time_reached << ": " << result.message);
      BOOST_TEST(!result.ok());
      BOOST_TEST(result.time_reached > 0.49);
      BOOST_TEST(result.time_reached <= 0.5 + 1e-9);
      BOOST_TEST(result.message.find("lower bound") != std::string::npos, result.message);
      BOOST_TEST_REQUIRE(result.times.size() == 5);  // t = 0 .. 0.4
      const Vector exact = (1.0 - 2.0 * result.times.array()).sqrt();
      // rtol 1e-8 per step; the error grows as x → 0 (|x'| = 1/x): 1e-5 bounds it at x = 0.45.
      BOOST_TEST((result.states.col(0) - exact).cwiseAbs().maxCoeff() < 1e-5);
    }
  }
  // Without the bound the old behaviour comes back (the option is what makes the difference).
  CvodeOptions unbounded;
  unbounded.min_step_relative = 0.0;
  const SimulationResult crossed = CvodeIntegrator(unbounded).Integrate(
      system, Vector::Ones(1), times, Matrix(times.size(), 0));
  BOOST_TEST_MESSAGE("unbounded: " << crossed.status << ", x(1) = " << crossed.states(crossed.states.rows() - 1, 0));
  // The README quotes this run (success, x(1) ≈ 5.5e9 when measured): the bound of 1e9 holds it to
  // the order of magnitude stated there.
  BOOST_TEST((!crossed.ok() || std::abs(crossed.states(crossed.states.rows() - 1, 0)) > 1e9));
  BOOST_TEST(CvodeOptions{}.min_step_relative == 1e-10);  // the default the README states
}

// A right-hand side that becomes NaN at t = 0.5 (as a learned model leaving its domain does) is
// reported as a failure near t = 0.5 with CVODE's flag, never as success or a crash.
BOOST_AUTO_TEST_CASE(nan_right_hand_side_is_reported_as_a_failure) {
  const FunctionOde system(1, 0, [](double t, const ConstRef& x, const ConstRef&, VectorRef dxdt) {
    dxdt[0] = t < 0.5 ? -x[0] : std::nan("");
  });
  const Vector times = Vector::LinSpaced(11, 0.0, 1.0);
  for (const auto method : kMethods) {
    BOOST_TEST_CONTEXT("method " << Name(method)) {
      const SimulationResult result = IntegrateFromOne(system, method, times);
      BOOST_TEST_MESSAGE(Name(method) << " NaN: " << result.status << " at t = "
                                      << result.time_reached << ": " << result.message);
      BOOST_TEST(result.status == SimulationStatus::kNonFinite);
      BOOST_TEST(result.message.find("CV_") == 0);
      BOOST_TEST(result.message.find("non-finite") != std::string::npos);
      // Retries stop after a bounded number of non-finite evaluations, not at the step limit.
      BOOST_TEST(result.rhs_evaluations < 2000);
      BOOST_TEST(result.time_reached <= 0.5);
      BOOST_TEST(result.time_reached > 0.4);
      BOOST_TEST(result.times.size() == 5);  // t = 0, 0.1, ..., 0.4; 0.5 was not reached
      BOOST_TEST(result.states.allFinite());
    }
  }
}

// NaN at the very first evaluation: nothing can be integrated.
BOOST_AUTO_TEST_CASE(nan_at_the_initial_time_is_non_finite) {
  const FunctionOde system(1, 0, [](double, const ConstRef&, const ConstRef&, VectorRef dxdt) {
    dxdt[0] = std::nan("");
  });
  const Vector times = Vector::LinSpaced(3, 0.0, 1.0);
  const SimulationResult result =
      CvodeIntegrator().Integrate(system, Vector::Ones(1), times, Matrix(times.size(), 0));
  BOOST_TEST(result.status == SimulationStatus::kNonFinite);
  BOOST_TEST(result.message.find("CV_FIRST_RHSFUNC_ERR") == 0);
  BOOST_TEST(result.time_reached == 0.0);
  BOOST_TEST(result.times.size() == 1);
}

// An exception thrown inside the right-hand side must not unwind through CVODE's C frames; it is
// caught there and rethrown from Integrate() once CVode() has returned.
BOOST_AUTO_TEST_CASE(exception_in_the_right_hand_side_propagates_after_cvode_returns) {
  const FunctionOde system(1, 0, [](double t, const ConstRef& x, const ConstRef&, VectorRef dxdt) {
    if (t > 0.3) throw std::runtime_error("model evaluation failed at t > 0.3");
    dxdt[0] = -x[0];
  });
  const Vector times = Vector::LinSpaced(11, 0.0, 1.0);
  for (const auto method : kMethods) {
    BOOST_TEST_CONTEXT("method " << Name(method)) {
      CvodeOptions options;
      options.method = method;
      BOOST_CHECK_EXCEPTION(CvodeIntegrator(options).Integrate(system, Vector::Ones(1), times,
                                                               Matrix(times.size(), 0)),
                            std::runtime_error, MessageContains("model evaluation failed"));
    }
  }
}

BOOST_AUTO_TEST_CASE(exception_in_the_jacobian_propagates_after_cvode_returns) {
  const FunctionOde system(
      1, 0, [](double, const ConstRef& x, const ConstRef&, VectorRef dxdt) { dxdt[0] = -x[0]; },
      [](double, const ConstRef&, const ConstRef&, MatrixRef) {
        throw std::logic_error("no Jacobian today");
      });
  const Vector times = Vector::LinSpaced(3, 0.0, 1.0);
  BOOST_CHECK_EXCEPTION(
      CvodeIntegrator().Integrate(system, Vector::Ones(1), times, Matrix(times.size(), 0)),
      std::logic_error, MessageContains("no Jacobian today"));
}

// Too few steps allowed per output interval: CV_TOO_MUCH_WORK after exactly that many steps.
BOOST_AUTO_TEST_CASE(step_limit_reports_too_much_work) {
  const FunctionOde system = Oscillator(2.0 * M_PI);
  const Vector times = (Vector(2) << 0.0, 10.0).finished();
  CvodeOptions options;
  options.max_steps_per_interval = 20;  // 10 periods at rtol 1e-8 need hundreds of steps
  const SimulationResult result =
      CvodeIntegrator(options).Integrate(system, Vector::Unit(2, 0), times, Matrix(2, 0));
  BOOST_TEST(result.status == SimulationStatus::kSolverFailure);
  BOOST_TEST(result.message.find("CV_TOO_MUCH_WORK") == 0);
  BOOST_TEST(result.steps == 20);
  BOOST_TEST(result.times.size() == 1);
  BOOST_TEST(result.time_reached > 0.0);
  BOOST_TEST(result.time_reached < 10.0);
}

// max_step_size caps CVODE's internal step: 1 s at h ≤ 0.01 s takes at least 100 steps.
BOOST_AUTO_TEST_CASE(max_step_size_limits_the_internal_step) {
  const FunctionOde system = Decay(1.0);
  const Vector times = (Vector(2) << 0.0, 1.0).finished();
  CvodeOptions options;
  options.max_step_size = 0.01;
  const SimulationResult result =
      CvodeIntegrator(options).Integrate(system, Vector::Ones(1), times, Matrix(2, 0));
  BOOST_TEST_REQUIRE(result.ok());
  BOOST_TEST(result.steps >= 100);
}

// One sample time: nothing to integrate, x0 comes back.
BOOST_AUTO_TEST_CASE(a_single_time_returns_the_initial_state) {
  const FunctionOde system = Decay(1.0);
  const SimulationResult result = CvodeIntegrator().Integrate(
      system, Vector::Constant(1, 0.7), Vector::Constant(1, 2.0), Matrix(1, 0));
  BOOST_TEST(result.ok());
  BOOST_TEST(result.states.rows() == 1);
  BOOST_TEST(result.states(0, 0) == 0.7);
  BOOST_TEST(result.time_reached == 2.0);
}

BOOST_AUTO_TEST_CASE(validate_names_the_field_that_is_out_of_range) {
  CvodeOptions options;
  options.relative_tolerance = -1.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("CvodeOptions::relative_tolerance = -1; must be > 0"));
  BOOST_CHECK_EXCEPTION(CvodeIntegrator{options}, std::invalid_argument,
                        MessageContains("CvodeOptions::relative_tolerance"));
  options = {};
  options.absolute_tolerance = 0.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("CvodeOptions::absolute_tolerance = 0; must be > 0"));
  options = {};
  options.absolute_tolerance = std::nan("");
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("CvodeOptions::absolute_tolerance = nan"));
  options = {};
  options.max_steps_per_interval = 0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("CvodeOptions::max_steps_per_interval = 0; must be > 0"));
  options = {};
  options.max_step_size = -0.5;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("CvodeOptions::max_step_size = -0.5; must be >= 0"));
  BOOST_CHECK_NO_THROW(CvodeOptions{}.Validate());
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(cvode_linear_hold)

// x' = u with u interpolated linearly between samples: x(t_k) is the trapezoid rule of the
// samples, exactly (the integrand is piecewise linear), for CVODE and for RK4.
BOOST_AUTO_TEST_CASE(linear_hold_integrates_the_piecewise_linear_control) {
  const FunctionOde integrator_system(1, 1, [](double, ConstRef, ConstRef u, VectorRef dxdt) {
    dxdt[0] = u[0];
  });
  const int n = 50;
  Vector times(n);
  Matrix controls(n, 1);
  for (int k = 0; k < n; ++k) {
    times[k] = 0.1 * k + 0.01 * (k % 3);  // irregular sampling
    controls(k, 0) = std::cos(0.7 * k) + 0.3 * k;
  }
  CvodeOptions options;
  options.control_hold = integrators::ControlHold::kLinear;
  options.relative_tolerance = 1e-12;
  options.absolute_tolerance = 1e-12;
  const SimulationResult cvode = CvodeIntegrator(options).Integrate(integrator_system, Vector::Zero(1), times, controls);
  integrators::Rk4Options rk4_options;
  rk4_options.control_hold = integrators::ControlHold::kLinear;
  rk4_options.max_step = 0.01;
  const SimulationResult rk4 =
      integrators::Rk4Integrator(rk4_options).Integrate(integrator_system, Vector::Zero(1), times, controls);
  BOOST_REQUIRE(cvode.ok());
  BOOST_REQUIRE(rk4.ok());
  double trapezoid = 0.0;
  for (int k = 1; k < n; ++k) {
    trapezoid += 0.5 * (controls(k - 1, 0) + controls(k, 0)) * (times[k] - times[k - 1]);
    // RK4 is exact on a linear integrand (to rounding, ~1e-14 over these sums); CVODE's error
    // stays within its 1e-12 tolerances times the ~50 samples, and the kinks at the samples.
    BOOST_TEST(std::abs(rk4.states(k, 0) - trapezoid) < 1e-12);
    BOOST_TEST(std::abs(cvode.states(k, 0) - trapezoid) < 1e-8);
  }
}

// A continuous (linearly interpolated) control needs no restarts: far fewer CVODE steps than
// holding a control that changes at every sample.
BOOST_AUTO_TEST_CASE(linear_hold_avoids_restarts_at_every_sample) {
  const FunctionOde oscillator(2, 1, [](double, ConstRef x, ConstRef u, VectorRef dxdt) {
    dxdt[0] = x[1];
    dxdt[1] = -4.0 * x[0] - 0.2 * x[1] + u[0];
  });
  const int n = 1001;
  const Vector times = Vector::LinSpaced(n, 0.0, 10.0);
  Matrix controls(n, 1);
  for (int k = 0; k < n; ++k) controls(k, 0) = std::sin(1.7 * times[k]);
  CvodeOptions zoh;
  CvodeOptions linear;
  linear.control_hold = integrators::ControlHold::kLinear;
  const SimulationResult held = CvodeIntegrator(zoh).Integrate(oscillator, Vector::Zero(2), times, controls);
  const SimulationResult smooth = CvodeIntegrator(linear).Integrate(oscillator, Vector::Zero(2), times, controls);
  BOOST_REQUIRE(held.ok());
  BOOST_REQUIRE(smooth.ok());
  BOOST_TEST_MESSAGE("CVODE steps: zero-order hold " << held.steps << ", linear " << smooth.steps);
  // Each restart costs several order-1 steps; without restarts the solver needs < 1 per sample.
  BOOST_TEST(smooth.steps * 3 < held.steps);
  // The held input lags the interpolated one by half a sample (dt/2 = 5 ms, a phase of
  // 1.7·0.005 = 0.0085 rad); near resonance (ω = 1.7 against 2) the response amplitude is ~0.9
  // and its phase is amplified, so the two responses differ by a few percent of it, not more.
  BOOST_TEST((held.states - smooth.states).cwiseAbs().maxCoeff() < 5e-2);
}

BOOST_AUTO_TEST_SUITE_END()
