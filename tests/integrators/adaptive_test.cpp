// Tests of integrators/adaptive.hpp: the stiffness estimate, the automatic choice between ERK and
// CVODE BDF (at the start, during a run, after ERK gives up), the reported method and reason, and
// the options.

#include "integrators/adaptive.hpp"

#include <Eigen/Core>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <stdexcept>
#include <string>

#include "systems.hpp"
#include "test_util.hpp"

namespace {

using integrators::AdaptiveIntegrator;
using integrators::AdaptiveOptions;
using integrators::FunctionOde;
using integrators::SimulationResult;
using integrators::SimulationStatus;
using test_systems::ConstRef;
using test_systems::MatrixRef;
using test_systems::VectorRef;
using test_util::MessageContains;
using Method = AdaptiveOptions::Method;
using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;

AdaptiveOptions With(Method method, double relative_tolerance = 1e-6) {
  AdaptiveOptions options;
  options.method = method;
  options.relative_tolerance = relative_tolerance;
  options.absolute_tolerance = relative_tolerance * 1e-2;
  return options;
}

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// 1000 samples of 0.01 s.
Vector SampleTimes(Eigen::Index count = 1000, double dt = 0.01) {
  return Vector::LinSpaced(count, 0.0, static_cast<double>(count - 1) * dt);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(adaptive)

// The estimate on the stiff linear system, whose eigenvalues are −1 and −1e5 1/s: ρ = 1e5, and
// σ = ρ·Δt/3.3 at Δt = 0.01 s. Difference quotients find the same (to their O(√ε) accuracy).
BOOST_AUTO_TEST_CASE(estimate_finds_the_fastest_decay_rate) {
  const Vector x = (Vector(2) << 0.3, -0.2).finished();
  const Vector u = Vector::Constant(1, 0.5);
  const integrators::StiffnessEstimate analytic =
      integrators::EstimateStiffness(test_systems::StiffLinear(), 0.0, x, u, 0.01);
  BOOST_TEST(analytic.analytic_jacobian);
  BOOST_TEST(analytic.rhs_evaluations == 0);
  BOOST_TEST(analytic.spectral_radius == 1e5, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(analytic.stiffness_index == 1e5 * 0.01 / integrators::kErkStabilityBoundary,
             boost::test_tools::tolerance(1e-12));
  const integrators::StiffnessEstimate differences =
      integrators::EstimateStiffness(test_systems::StiffLinear(false), 0.0, x, u, 0.01);
  BOOST_TEST(!differences.analytic_jacobian);
  BOOST_TEST(differences.rhs_evaluations == 3);  // f(x) and one per state
  // Forward differences of a linear f are exact up to roundoff: ~ε·|f|/δ ~ 1e-8 relative.
  BOOST_TEST(differences.spectral_radius == 1e5, boost::test_tools::tolerance(1e-6));
  // With use_jacobian = false the analytic Jacobian is ignored.
  BOOST_TEST(!integrators::EstimateStiffness(test_systems::StiffLinear(), 0.0, x, u, 0.01, false)
                  .analytic_jacobian);
}

// Modes that do not decay are left out: an undamped oscillator (λ = ±iω) and a growing mode
// (λ = +5) give ρ = 0, however fast they are.
BOOST_AUTO_TEST_CASE(estimate_leaves_out_modes_that_do_not_decay) {
  const FunctionOde oscillator(2, 0, [](double, const ConstRef& x, const ConstRef&, VectorRef d) {
    d[0] = x[1];
    d[1] = -1e6 * x[0];
  });
  const FunctionOde growth(1, 0, [](double, const ConstRef& x, const ConstRef&, VectorRef d) {
    d[0] = 5.0 * x[0];
  });
  BOOST_TEST(integrators::EstimateStiffness(oscillator, 0.0, Vector::Ones(2), Vector(0), 0.01)
                 .spectral_radius == 0.0);
  BOOST_TEST(integrators::EstimateStiffness(growth, 0.0, Vector::Ones(1), Vector(0), 0.01)
                 .spectral_radius == 0.0);
}

// The non-stiff 4-state model with a new torque at every sample: auto takes ERK, says why, and is
// as accurate as it should be against CVODE BDF at rtol 1e-12, at about one step per sample.
BOOST_AUTO_TEST_CASE(auto_picks_erk_for_a_non_stiff_model) {
  const FunctionOde system = test_systems::CoupledPendulums();
  const Vector times = SampleTimes();
  const Matrix controls = test_systems::RandomControls(times.size(), 2.0);
  const Vector x0 = (Vector(4) << 1.0, 0.0, -0.5, 0.0).finished();
  const SimulationResult reference =
      AdaptiveIntegrator(With(Method::kBdf, 1e-12)).Integrate(system, x0, times, controls);
  const SimulationResult bdf =
      AdaptiveIntegrator(With(Method::kBdf)).Integrate(system, x0, times, controls);
  const SimulationResult automatic = AdaptiveIntegrator(With(Method::kAuto))
                                         .Integrate(system, x0, times, controls);
  BOOST_TEST_REQUIRE(reference.ok());
  BOOST_TEST_REQUIRE(bdf.ok());
  BOOST_TEST_REQUIRE(automatic.ok());
  BOOST_TEST_MESSAGE("auto: " << automatic.method << " (" << automatic.method_reason << ")");
  BOOST_TEST(automatic.method == "erk");
  BOOST_TEST(automatic.method_reason.find("auto: not stiff at t = 0") == 0,
             automatic.method_reason);
  BOOST_TEST(Contains(automatic.method_reason, "analytic Jacobian"), automatic.method_reason);
  BOOST_TEST(bdf.method == "bdf");
  BOOST_TEST(bdf.method_reason == "requested");
  const double auto_error = (automatic.states - reference.states).cwiseAbs().maxCoeff();
  const double bdf_error = (bdf.states - reference.states).cwiseAbs().maxCoeff();
  BOOST_TEST_MESSAGE("rtol 1e-6: auto error " << auto_error << " in " << automatic.steps
                                              << " steps, BDF " << bdf_error << " in "
                                              << bdf.steps);
  // As ErkIntegrator's own test: measured 2e-9, bounded by rtol; and never worse than CVODE's BDF
  // at the same tolerance (1.4e-3 here: its order-1 restarts).
  BOOST_TEST(auto_error < 1e-6);
  BOOST_TEST(auto_error <= bdf_error);
  BOOST_TEST(automatic.steps < 1100);        // one per sample (+ a few to find the first step)
  BOOST_TEST(automatic.steps * 5 < bdf.steps);  // BDF: ~11 per sample
}

// The stiff linear system (eigenvalues −1 and −1e5 1/s) sampled at 0.01 s: σ = 303 > 10, auto
// takes BDF from the start and is then exactly BDF's run; its samples match the closed form.
BOOST_AUTO_TEST_CASE(auto_picks_bdf_for_a_stiff_model) {
  const FunctionOde system = test_systems::StiffLinear();
  const Vector times = SampleTimes();
  const Matrix controls = test_systems::RandomControls(times.size(), 1.0);
  const Vector x0 = Vector::Zero(2);
  const SimulationResult automatic =
      AdaptiveIntegrator(With(Method::kAuto)).Integrate(system, x0, times, controls);
  const SimulationResult bdf =
      AdaptiveIntegrator(With(Method::kBdf)).Integrate(system, x0, times, controls);
  BOOST_TEST_REQUIRE(automatic.ok());
  BOOST_TEST_MESSAGE("auto: " << automatic.method << " (" << automatic.method_reason << ")");
  BOOST_TEST(automatic.method == "bdf");
  BOOST_TEST(automatic.method_reason.find("auto: stiff at t = 0: stiffness index 303 > 10") == 0,
             automatic.method_reason);
  BOOST_TEST(automatic.steps == bdf.steps);
  BOOST_TEST((automatic.states - bdf.states).cwiseAbs().maxCoeff() == 0.0);
  Matrix exact(times.size(), 2);
  exact.row(0) = x0.transpose();
  for (Eigen::Index k = 0; k + 1 < times.size(); ++k) {
    exact.row(k + 1) = test_systems::StiffLinearStep(exact.row(k).transpose(), controls(k, 0),
                                                     times[k + 1] - times[k])
                           .transpose();
  }
  const double error = (automatic.states - exact).cwiseAbs().maxCoeff();
  BOOST_TEST_MESSAGE("stiff, BDF at rtol 1e-6: error " << error << ", " << automatic.steps
                                                       << " steps");
  // |x| <= 1, rtol 1e-6 / atol 1e-8 per step; the system contracts at rate >= 1 1/s, so errors do
  // not accumulate beyond a few local errors; 1e-4 leaves room for the order-1 restarts.
  BOOST_TEST(error < 1e-4);
}

// The explicit choice is honoured even where it is slow: ERK on the stiff system is stable but
// limited to steps of ~3.3e-5 s (~300 per 0.01 s sample; 100 samples here).
BOOST_AUTO_TEST_CASE(an_explicit_erk_request_is_honoured_on_a_stiff_model) {
  const FunctionOde system = test_systems::StiffLinear();
  const Vector times = SampleTimes(101);
  const Matrix controls = test_systems::RandomControls(times.size(), 1.0);
  const SimulationResult erk =
      AdaptiveIntegrator(With(Method::kErk)).Integrate(system, Vector::Zero(2), times, controls);
  BOOST_TEST_REQUIRE(erk.ok());
  BOOST_TEST(erk.method == "erk");
  BOOST_TEST(erk.method_reason == "requested");
  BOOST_TEST_MESSAGE("ERK on the stiff system: " << erk.steps << " steps for 100 samples");
  BOOST_TEST(erk.steps > 100 * 100);  // stability, not accuracy, sets the step
  const SimulationResult adams =
      AdaptiveIntegrator(With(Method::kAdams)).Integrate(system, Vector::Zero(2), times, controls);
  BOOST_TEST(adams.method == "adams");
}

// Robertson's kinetics, 1001 samples over 10 s: not stiff at the start (ρ = 0.04 1/s), so auto
// begins with ERK; once the intermediate has formed ERK is held to ~6 steps per sample by stability
// while nothing restarts it, so the run continues with BDF ("erk+bdf"), at a fraction of ERK's
// cost, with BDF's accuracy.
BOOST_AUTO_TEST_CASE(auto_switches_to_bdf_when_the_model_turns_stiff) {
  const FunctionOde system = test_systems::Robertson();
  const Vector times = Vector::LinSpaced(1001, 0.0, 10.0);
  const Matrix controls(times.size(), 0);
  const Vector y0 = Vector::Unit(3, 0);
  AdaptiveOptions options = With(Method::kAuto);
  options.absolute_tolerance = 1e-10;  // y2 is ~1e-5: an absolute tolerance below it
  const SimulationResult automatic = AdaptiveIntegrator(options).Integrate(system, y0, times,
                                                                           controls);
  options.method = Method::kErk;
  const SimulationResult erk = AdaptiveIntegrator(options).Integrate(system, y0, times, controls);
  options.method = Method::kBdf;
  options.relative_tolerance = 1e-10;
  options.absolute_tolerance = 1e-14;
  const SimulationResult reference =
      AdaptiveIntegrator(options).Integrate(system, y0, times, controls);
  BOOST_TEST_REQUIRE(automatic.ok());
  BOOST_TEST_REQUIRE(erk.ok());
  BOOST_TEST_REQUIRE(reference.ok());
  BOOST_TEST_MESSAGE("auto: " << automatic.method << " (" << automatic.method_reason << ") in "
                              << automatic.steps << " steps; ERK alone " << erk.steps);
  BOOST_TEST(automatic.method == "erk+bdf");
  BOOST_TEST(Contains(automatic.method_reason, "then BDF: stiff at t = "), automatic.method_reason);
  BOOST_TEST(Contains(automatic.method_reason, "the control does not change here"),
             automatic.method_reason);
  BOOST_TEST(automatic.times.size() == times.size());
  BOOST_TEST(automatic.steps * 10 < erk.steps);
  // Each species against the tight run, relative to its own scale (y2 peaks at 3.7e-5): rtol 1e-6
  // per step over ~100 BDF steps; 1e-4 of the scale is the bound.
  for (int s = 0; s < 3; ++s) {
    const double scale = reference.states.col(s).cwiseAbs().maxCoeff();
    const double error = (automatic.states.col(s) - reference.states.col(s)).cwiseAbs().maxCoeff();
    BOOST_TEST(error < 1e-4 * scale, "species " << s << ": " << error << " of " << scale);
  }
  // Mass is conserved by every linear multistep and Runge–Kutta method: to roundoff and tolerance.
  BOOST_TEST((automatic.states.rowwise().sum().array() - 1.0).abs().maxCoeff() < 1e-9);
}

// A fast but not stiff oscillator (λ = −3 ± 300i 1/s, σ = 0.9) under a constant force: ERK needs
// ~10 steps per sample for accuracy, far more than stability forces, so the run-time check must
// not call it stiff even though nothing restarts the solver.
BOOST_AUTO_TEST_CASE(a_fast_but_accurate_erk_run_is_not_called_stiff) {
  const double omega = 300.0;  // [1/s]
  const double damping = 3.0;  // [1/s]
  const FunctionOde system(
      2, 1,
      [=](double, const ConstRef& x, const ConstRef& u, VectorRef d) {
        d[0] = x[1];
        d[1] = -omega * omega * x[0] - 2.0 * damping * x[1] + u[0];
      },
      [=](double, const ConstRef&, const ConstRef&, MatrixRef j) {
        j << 0.0, 1.0, -omega * omega, -2.0 * damping;
      });
  const Vector times = SampleTimes(101);
  const SimulationResult result = AdaptiveIntegrator(With(Method::kAuto, 1e-8))
                                      .Integrate(system, Vector::Unit(2, 0), times,
                                                 Matrix::Constant(times.size(), 1, 100.0));
  BOOST_TEST_REQUIRE(result.ok());
  BOOST_TEST_MESSAGE("fast oscillator: " << result.method << ", " << result.steps << " steps");
  BOOST_TEST(result.method == "erk");
  BOOST_TEST(result.steps > 2 * 100);  // accuracy, not stability, sets the step
}

// The bound is an option: with max_stiffness_index below the pendulums' σ = 0.0103, they count as
// stiff.
BOOST_AUTO_TEST_CASE(the_stiffness_bound_is_an_option) {
  AdaptiveOptions options = With(Method::kAuto);
  options.max_stiffness_index = 1e-3;
  const Vector times = SampleTimes(101);
  const SimulationResult result = AdaptiveIntegrator(options).Integrate(
      test_systems::CoupledPendulums(), (Vector(4) << 1.0, 0.0, -0.5, 0.0).finished(), times,
      test_systems::RandomControls(times.size(), 2.0));
  BOOST_TEST_REQUIRE(result.ok());
  BOOST_TEST(result.method == "bdf");
  BOOST_TEST(Contains(result.method_reason, "> 0.001"), result.method_reason);
}

// x' = −1/x from x(0) = 1 (x = 0 at t = 0.5): ERK gives up at its step bound after stepping onto
// the singularity; auto repeats the last stretch with BDF, so the outcome is CVODE's: a failure
// before t = 0.5 with the samples t = 0 .. 0.4, the flag CV_ERR_FAILURE and the lower bound named.
BOOST_AUTO_TEST_CASE(a_singularity_ends_as_cvode_ends_it) {
  const FunctionOde system(1, 0, [](double, const ConstRef& x, const ConstRef&, VectorRef d) {
    d[0] = -1.0 / x[0];
  });
  const Vector times = Vector::LinSpaced(11, 0.0, 1.0);
  const SimulationResult result =
      AdaptiveIntegrator().Integrate(system, Vector::Ones(1), times, Matrix(times.size(), 0));
  BOOST_TEST_MESSAGE("auto: " << result.status << " at t = " << result.time_reached << ": "
                              << result.message << " [" << result.method_reason << "]");
  BOOST_TEST(result.status == SimulationStatus::kSolverFailure);
  BOOST_TEST(result.method == "erk+bdf");
  BOOST_TEST(Contains(result.method_reason, "ERK gave up (ARK_ERR_FAILURE)"), result.method_reason);
  BOOST_TEST(result.message.find("CV_ERR_FAILURE") == 0, result.message);
  BOOST_TEST(Contains(result.message, "lower bound"), result.message);
  BOOST_TEST(result.time_reached > 0.49);
  BOOST_TEST(result.time_reached <= 0.5 + 1e-9);
  BOOST_TEST_REQUIRE(result.times.size() == 5);  // t = 0 .. 0.4
  const Vector exact = (1.0 - 2.0 * result.times.array()).sqrt();
  BOOST_TEST((result.states.col(0) - exact).cwiseAbs().maxCoeff() < 1e-5);  // as CVODE's test
}

// x' = x² from x(0) = 1 escapes at t = 1: 10 samples (t = 0 .. 0.9), stopped before t = 1.
BOOST_AUTO_TEST_CASE(a_blow_up_keeps_the_samples_before_it) {
  const FunctionOde system(1, 0, [](double, const ConstRef& x, const ConstRef&, VectorRef d) {
    d[0] = x[0] * x[0];
  });
  const Vector times = Vector::LinSpaced(21, 0.0, 2.0);
  const SimulationResult result =
      AdaptiveIntegrator().Integrate(system, Vector::Ones(1), times, Matrix(times.size(), 0));
  BOOST_TEST(!result.ok());
  BOOST_TEST(result.times.size() == 10);
  BOOST_TEST(result.time_reached > 0.9);
  BOOST_TEST(result.time_reached < 1.0 + 1e-6);
}

// A NaN is ERK's to report (BDF would meet it as well): non-finite, ARKODE's flag.
BOOST_AUTO_TEST_CASE(a_nan_is_reported_by_erk) {
  const FunctionOde system(1, 0, [](double t, const ConstRef& x, const ConstRef&, VectorRef d) {
    d[0] = t < 0.5 ? -x[0] : std::nan("");
  });
  const Vector times = Vector::LinSpaced(11, 0.0, 1.0);
  const SimulationResult result =
      AdaptiveIntegrator().Integrate(system, Vector::Ones(1), times, Matrix(times.size(), 0));
  BOOST_TEST(result.status == SimulationStatus::kNonFinite);
  BOOST_TEST(result.method == "erk");
  BOOST_TEST(result.message.find("ARK_") == 0, result.message);
  BOOST_TEST(result.times.size() == 5);
}

BOOST_AUTO_TEST_CASE(methods_parse_and_print) {
  for (const auto method : {Method::kAuto, Method::kErk, Method::kBdf, Method::kAdams}) {
    BOOST_TEST((integrators::ParseAdaptiveMethod(integrators::ToString(method)) == method));
  }
  BOOST_TEST(std::string(integrators::ToString(Method::kErk)) == "erk");
  BOOST_CHECK_EXCEPTION(integrators::ParseAdaptiveMethod("rk45"), std::invalid_argument,
                        MessageContains("'rk45': expected auto, erk, bdf or adams"));
  BOOST_CHECK_EXCEPTION(integrators::ParseAdaptiveMethod("BDF"), std::invalid_argument,
                        MessageContains("'BDF'"));
}

BOOST_AUTO_TEST_CASE(defaults_validation_and_conversions) {
  const AdaptiveOptions defaults;
  BOOST_TEST((defaults.method == Method::kAuto));
  BOOST_TEST(defaults.max_stiffness_index == 10.0);
  BOOST_CHECK_NO_THROW(defaults.Validate());
  AdaptiveOptions options;
  options.max_stiffness_index = 0.0;
  BOOST_CHECK_EXCEPTION(AdaptiveIntegrator{options}, std::invalid_argument,
                        MessageContains("AdaptiveOptions::max_stiffness_index = 0; must be finite "
                                        "and > 0"));
  options = {};
  options.relative_tolerance = -1.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("AdaptiveOptions::relative_tolerance = -1; must be > 0"));
  options = {};
  options.method = static_cast<Method>(7);
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("AdaptiveOptions::method = 7"));
  // Every shared field reaches both solvers.
  options = {};
  options.relative_tolerance = 1e-5;
  options.absolute_tolerance = 1e-9;
  options.max_steps_per_interval = 77;
  options.max_step_size = 0.5;
  options.min_step_relative = 1e-9;
  options.use_jacobian = false;
  options.control_hold = integrators::ControlHold::kLinear;
  const integrators::CvodeOptions cvode = options.ToCvode(integrators::CvodeOptions::Method::kAdams);
  BOOST_TEST((cvode.method == integrators::CvodeOptions::Method::kAdams));
  BOOST_TEST(cvode.relative_tolerance == 1e-5);
  BOOST_TEST(cvode.absolute_tolerance == 1e-9);
  BOOST_TEST(cvode.max_steps_per_interval == 77);
  BOOST_TEST(cvode.max_step_size == 0.5);
  BOOST_TEST(cvode.min_step_relative == 1e-9);
  BOOST_TEST(!cvode.use_jacobian);
  BOOST_TEST((cvode.control_hold == integrators::ControlHold::kLinear));
  const integrators::ErkOptions erk = options.ToErk();
  BOOST_TEST(erk.relative_tolerance == 1e-5);
  BOOST_TEST(erk.absolute_tolerance == 1e-9);
  BOOST_TEST(erk.max_steps_per_interval == 77);
  BOOST_TEST(erk.max_step_size == 0.5);
  BOOST_TEST(erk.min_step_relative == 1e-9);
  BOOST_TEST((erk.control_hold == integrators::ControlHold::kLinear));
}

BOOST_AUTO_TEST_SUITE_END()
