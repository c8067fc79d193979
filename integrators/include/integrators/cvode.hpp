#pragma once
// SUNDIALS CVODE (6.4) behind the Integrator interface. No SUNDIALS type appears here.

#include <string_view>

#include "integrators/ode.hpp"

namespace integrators {

/// Options of the CVODE integrator (Hindmarsh et al., ACM TOMS 31:363, 2005).
struct CvodeOptions {
  enum class Method { kBdf, kAdams };
  /// BDF (stiff problems, Newton iteration with a dense linear solver) or Adams-Moulton
  /// (non-stiff problems, also with Newton iteration and the dense solver).
  Method method = Method::kBdf;
  /// Relative tolerance of the local error test (dimensionless); > 0.
  double relative_tolerance = 1e-8;
  /// Absolute tolerance of the local error test (units of x); > 0.
  double absolute_tolerance = 1e-10;
  /// Maximum internal steps between two requested output times (CVodeSetMaxNumSteps); > 0.
  long max_steps_per_interval = 10000;
  /// Maximum internal step size [s]; 0 means no limit.
  double max_step_size = 0.0;
  /// Smallest internal step, as a fraction of the shortest output interval (CVodeSetMinStep);
  /// in [0, 1), 0 means no bound. A solution through a finite-time singularity (x' = −1/x from
  /// x = 1 reaches x = 0 at t = 0.5 with |x'| → ∞) drives the step toward zero; without a bound
  /// CVODE steps across it and reports success with a meaningless state. With it the run fails
  /// there (status kSolverFailure, the time and state in the message). 1e-10 of the interval is
  /// far below any step an accurate solution of a smooth or stiff model needs.
  double min_step_relative = 1e-10;
  /// Use the system's analytic Jacobian when it has one; otherwise CVODE's difference quotients.
  bool use_jacobian = true;
  /// The control between samples: held (default) or linearly interpolated (no restarts).
  ControlHold control_hold = ControlHold::kZeroOrder;
  /// Throws std::invalid_argument naming the first field that is out of range.
  void Validate() const;
};

/// "bdf" or "adams" (what ParseCvodeMethod reads, and SimulationResult::method reports).
const char* ToString(CvodeOptions::Method method);
/// "bdf" or "adams"; throws std::invalid_argument "'x': expected bdf or adams".
CvodeOptions::Method ParseCvodeMethod(std::string_view text);

/// Integrates with CVODE. At each sample time the control may jump, so the solver is stopped
/// exactly there (CVodeSetStopTime) and re-initialised when the control changes; the state at a
/// requested time is CVODE's own solution there, not an interpolant across a jump. Consecutive
/// identical control rows form one run: no stop, no restart, CVODE interpolates inside the run.
/// A NaN or Inf from f is answered "recoverable" (CVODE retries a smaller step); if it persists the
/// result is kNonFinite. Other give-ups are kSolverFailure. Either way `message` starts with
/// CVODE's flag name (CVodeGetReturnFlagName). Integrate() keeps all solver state local, so one
/// integrator can serve several threads.
class CvodeIntegrator final : public Integrator {
 public:
  explicit CvodeIntegrator(const CvodeOptions& options = {});
  SimulationResult Integrate(const OdeSystem& system, const Eigen::VectorXd& x0,
                             const Eigen::VectorXd& times,
                             const Eigen::MatrixXd& controls) const override;
  const CvodeOptions& options() const { return options_; }

 private:
  CvodeOptions options_;
};

}  // namespace integrators
