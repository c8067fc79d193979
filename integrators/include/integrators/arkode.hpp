#pragma once
// SUNDIALS ARKODE (6.4) ERKStep, an adaptive explicit Runge–Kutta method, behind the Integrator
// interface. No SUNDIALS type appears here.

#include "integrators/ode.hpp"

namespace integrators {

/// The stability boundary of the Dormand–Prince 5(4) pair on the negative real axis: its
/// stability function R (y' = λy gives y_{n+1} = R(hλ) y_n) has |R(z)| <= 1 on [−3.306, 0]. In
/// other left-half-plane directions the boundary lies between 2.0 and 3.4 (except within 1° of the
/// imaginary axis, where the interval is [−1i, 1i]), so a mode decaying at rate ρ [1/s] bounds the
/// explicit step by h <= ~3.3/ρ whatever the tolerance: the mark of a stiff problem.
inline constexpr double kErkStabilityBoundary = 3.3;

/// Options of the explicit Runge–Kutta integrator (ARKODE ERKStep; Reynolds et al., ACM TOMS
/// 49:19, 2023). The fields mean what CvodeOptions' fields of the same names mean.
struct ErkOptions {
  /// Relative tolerance of the local error test (dimensionless); > 0.
  double relative_tolerance = 1e-8;
  /// Absolute tolerance of the local error test (units of x); > 0.
  double absolute_tolerance = 1e-10;
  /// Maximum internal steps between two requested output times (ERKStepSetMaxNumSteps); > 0.
  long max_steps_per_interval = 10000;
  /// Maximum internal step size [s]; 0 means no limit.
  double max_step_size = 0.0;
  /// Smallest internal step, as a fraction of the shortest output interval (ERKStepSetMinStep);
  /// in [0, 1), 0 means no bound. At a finite-time singularity (x' = −1/x from x = 1 at t = 0.5)
  /// the error test then fails at the bound and the run ends there (kSolverFailure, with the time
  /// and "lower bound" in the message) instead of stepping on with a meaningless state.
  double min_step_relative = 1e-10;
  /// The control between samples: held (default) or linearly interpolated (no restarts).
  ControlHold control_hold = ControlHold::kZeroOrder;
  /// Throws std::invalid_argument naming the first field that is out of range.
  void Validate() const;
};

/// Integrates with the Dormand–Prince 5(4) pair of ARKODE's ERKStep: 7 stages, the last one at the
/// new solution (first same as last, FSAL: 6 new evaluations per step), order 5 with the embedded
/// order-4 solution as the error estimate (local extrapolation), and a dense output inside a step.
/// It is the pair of MATLAB's ode45 and SciPy's RK45: small error constants for its order, and a
/// stability region that, unlike Cash–Karp's, holds a piece of the imaginary axis, so lightly
/// damped oscillators (the usual mechanical model) are not slowly amplified.
///
/// Same semantics as CvodeIntegrator: the solver stops exactly at every sample time where the
/// control changes (ERKStepSetStopTime). There the last stage, evaluated with the old control, is
/// stale, so the stepper is reset (ERKStepReset) from the state at the sample with the new control;
/// the step size the controller proposed last (ERKStepGetCurrentStep) is kept as the first step of
/// the new run, so a restart costs one evaluation, not a fresh step-size search. (The last
/// *accepted* step, ERKStepGetLastStep, is no substitute: it was clipped to reach the stop time,
/// and reusing it would split every later interval into two steps.) Identical control rows form
/// one run, interpolated at the samples inside it. A linearly interpolated control is continuous
/// but bends at every sample; a step across such a kink loses its order without the error
/// estimate noticing, so ERK stops at every sample there too (without a restart: f is continuous,
/// the last stage still holds). A NaN or Inf from f restarts the step from the
/// last accepted state with a quarter of the step, up to a bound; if it persists the result is
/// kNonFinite. Other give-ups (ARK_TOO_MUCH_WORK, ARK_ERR_FAILURE) are kSolverFailure. Either way
/// `message` starts with ARKODE's flag name. A system with switching functions
/// (OdeSystem::switch_dim() > 0) is integrated in its current modes with ERKStep's root finding on
/// the event functions of SwitchingModes, restarting at each event in the new modes, as
/// CvodeIntegrator does (integrators/switching.hpp); more than
/// SwitchingModes::kMaxEventsPerInterval events in one sample interval is a kSolverFailure
/// ("ARK_TOO_MANY_EVENTS"). Integrate() keeps all solver state local, so one integrator can serve
/// several threads.
class ErkIntegrator final : public Integrator {
 public:
  explicit ErkIntegrator(const ErkOptions& options = {});
  SimulationResult Integrate(const OdeSystem& system, const Eigen::VectorXd& x0,
                             const Eigen::VectorXd& times,
                             const Eigen::MatrixXd& controls) const override;
  const ErkOptions& options() const { return options_; }

 private:
  ErkOptions options_;
};

}  // namespace integrators
