#pragma once
// The integrators library: vector fields, discrete maps and the simulations that step them.
// It knows nothing of SINDy; a learned model, an environment or a test system all look the same.

#include <Eigen/Core>
#include <functional>
#include <iosfwd>
#include <string>
#include <string_view>

namespace integrators {

/// A controlled vector field  dx/dt = f(t, x, u),  x ∈ R^n, u ∈ R^m.
/// Simulations hold u constant over each sample interval [t_k, t_{k+1}) (zero-order hold), as a
/// sampled system sees its inputs, so f is only ever evaluated with a constant u inside a step.
class OdeSystem {
 public:
  virtual ~OdeSystem() = default;
  /// n, the number of states.
  virtual int state_dim() const = 0;
  /// m, the number of control inputs (0 for an autonomous system).
  virtual int control_dim() const { return 0; }
  /// Writes f(t, x, u) into dxdt (size n, already allocated). x has size n, u size m.
  /// A value that cannot be computed is written as NaN; integrators report it as a failure.
  virtual void Rhs(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                   const Eigen::Ref<const Eigen::VectorXd>& u,
                   Eigen::Ref<Eigen::VectorXd> dxdt) const = 0;
  /// True when Jacobian() is implemented; CVODE and the stiffness estimate (adaptive.hpp) then use
  /// it instead of finite differences.
  virtual bool has_jacobian() const { return false; }
  /// Writes ∂f/∂x (n × n, already allocated) at (t, x, u). Only called when has_jacobian().
  virtual void Jacobian(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                        const Eigen::Ref<const Eigen::VectorXd>& u,
                        Eigen::Ref<Eigen::MatrixXd> jacobian) const;

  // ---- Discontinuous right-hand sides (integrators/switching.hpp) ----
  // A system whose f jumps or kinks where a switching function g_i(t, x, u) changes sign (the
  // argument of a sign() or abs() term: Coulomb friction sign(v), a dead zone, a saturation)
  // declares q = switch_dim() > 0 such functions. In a mode s ∈ [−1, 1]^q it evaluates each
  // discontinuous piece as on the side s_i of its surface g_i = 0 (sign(g_i) → s_i,
  // abs(g_i) → s_i·g_i), extended smoothly across it, so that f in a fixed mode is smooth. The
  // integrators then locate the crossings (events), restart there in the new mode, and hold a
  // state on a surface both sides push towards (Filippov sliding: a velocity stuck by friction).

  /// True when f, g and ∂g/∂x do not depend on t (every SINDy model: Θ(x; u) has no time
  /// column). Caches keyed on (t, x, u) then ignore t: a state stuck on a sliding surface repeats
  /// the same (x, u) at every RK4 stage, at different times. Default false.
  virtual bool time_invariant() const { return false; }

  /// q, the number of switching functions (0: f is smooth, nothing below is called).
  virtual int switch_dim() const { return 0; }
  /// Writes g(t, x, u) (size q). The default throws std::logic_error (q = 0).
  virtual void Switches(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                        const Eigen::Ref<const Eigen::VectorXd>& u,
                        Eigen::Ref<Eigen::VectorXd> g) const;
  /// Writes ∂g/∂x (q × n). The default differences Switches() forward in each state.
  virtual void SwitchJacobian(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                              const Eigen::Ref<const Eigen::VectorXd>& u,
                              Eigen::Ref<Eigen::MatrixXd> dg_dx) const;
  /// f in mode `mode` (size q, entries in [−1, 1]; ±1 on either side, values between on a
  /// sliding surface). The default throws std::logic_error (q = 0).
  virtual void RhsInMode(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                         const Eigen::Ref<const Eigen::VectorXd>& u,
                         const Eigen::Ref<const Eigen::VectorXd>& mode,
                         Eigen::Ref<Eigen::VectorXd> dxdt) const;
  /// ∂f/∂x in mode `mode` (only called when has_jacobian()). The default calls Jacobian().
  virtual void JacobianInMode(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                              const Eigen::Ref<const Eigen::VectorXd>& u,
                              const Eigen::Ref<const Eigen::VectorXd>& mode,
                              Eigen::Ref<Eigen::MatrixXd> jacobian) const;
};

/// An OdeSystem from callables, for tests and small systems. `jacobian` may be empty.
class FunctionOde final : public OdeSystem {
 public:
  using RhsFunction = std::function<void(double, const Eigen::Ref<const Eigen::VectorXd>&,
                                         const Eigen::Ref<const Eigen::VectorXd>&,
                                         Eigen::Ref<Eigen::VectorXd>)>;
  using JacobianFunction = std::function<void(double, const Eigen::Ref<const Eigen::VectorXd>&,
                                              const Eigen::Ref<const Eigen::VectorXd>&,
                                              Eigen::Ref<Eigen::MatrixXd>)>;
  FunctionOde(int state_dim, int control_dim, RhsFunction rhs, JacobianFunction jacobian = {});
  int state_dim() const override { return state_dim_; }
  int control_dim() const override { return control_dim_; }
  void Rhs(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
           const Eigen::Ref<const Eigen::VectorXd>& u,
           Eigen::Ref<Eigen::VectorXd> dxdt) const override;
  bool has_jacobian() const override { return static_cast<bool>(jacobian_); }
  void Jacobian(double t, const Eigen::Ref<const Eigen::VectorXd>& x,
                const Eigen::Ref<const Eigen::VectorXd>& u,
                Eigen::Ref<Eigen::MatrixXd> jacobian) const override;

 private:
  int state_dim_;
  int control_dim_;
  RhsFunction rhs_;
  JacobianFunction jacobian_;
};

/// A controlled discrete map  x[k+1] = g(k, x[k], u[k]).
class DiscreteMap {
 public:
  virtual ~DiscreteMap() = default;
  virtual int state_dim() const = 0;
  virtual int control_dim() const { return 0; }
  /// Writes g(k, x, u) into x_next (size n, already allocated; never aliases x).
  virtual void Step(long k, const Eigen::Ref<const Eigen::VectorXd>& x,
                    const Eigen::Ref<const Eigen::VectorXd>& u,
                    Eigen::Ref<Eigen::VectorXd> x_next) const = 0;
};

/// How a simulation reconstructs the control between samples.
enum class ControlHold {
  /// u(t) = u_k on [t_k, t_{k+1}): what a sampled (digitally controlled) system applies, e.g. an
  /// RL environment. The right-hand side jumps at every sample, so multistep solvers restart there.
  kZeroOrder,
  /// u(t) = u_k + (t − t_k)/(t_{k+1} − t_k)·(u_{k+1} − u_k): the better reconstruction of a
  /// band-limited input that was only measured at the samples (recorded laboratory data). The
  /// right-hand side stays continuous, so CVODE runs without restarts (ERK stops at each sample,
  /// where the slope bends, but needs no restart either). After the last sample the last control
  /// row is held.
  kLinear,
};
const char* ToString(ControlHold hold);  // "zoh", "linear"
/// The hold named by `text` as ToString writes it: "zoh" (kZeroOrder) or "linear" (kLinear),
/// exactly (case-sensitive). Throws std::invalid_argument "'<text>': expected zoh or linear";
/// a command line prefixes its option's name ("--hold 'x': expected zoh or linear").
ControlHold ParseControlHold(std::string_view text);

/// u at time t under `hold`, written into u (size m). `cursor` is a hint and result: the index k
/// with times[k] ≤ t < times[k+1] of the previous call (start with 0); lookups near it are O(1).
void InterpolateControl(ControlHold hold, const Eigen::VectorXd& times,
                        const Eigen::MatrixXd& controls, double t, Eigen::Index& cursor,
                        Eigen::Ref<Eigen::VectorXd> u);

/// How a simulation ended. Failures are outcomes, not exceptions: the result holds every sample
/// computed before the failure.
enum class SimulationStatus {
  kSuccess,        // every requested time was reached
  kSolverFailure,  // the integrator gave up (its flag in `message`, e.g. CV_TOO_MUCH_WORK)
  kNonFinite,      // the state or the right-hand side became NaN or infinite
};
const char* ToString(SimulationStatus status);  // "success", "solver failure", "non-finite"
std::ostream& operator<<(std::ostream& os, SimulationStatus status);

/// The output of a simulation at the requested sample times.
struct SimulationResult {
  /// The requested times that were reached, t_0 first (size K ≤ requested).
  Eigen::VectorXd times;
  /// The state at each reached time: K × n, row k is x(times[k]).
  Eigen::MatrixXd states;
  SimulationStatus status = SimulationStatus::kSuccess;
  /// The last time the integrator reached (for a failure, possibly between two samples) [s].
  double time_reached = 0.0;
  /// For a failure: the solver's own flag name and what it means, e.g. "CV_TOO_MUCH_WORK: ...".
  std::string message;
  /// Right-hand-side evaluations and internal steps taken (cost accounting for benchmarks).
  long rhs_evaluations = 0;
  long steps = 0;
  /// The method that computed the states: "erk" (ARKODE's explicit Dormand–Prince 5(4)), "bdf" or
  /// "adams" (CVODE), "rk4" (fixed-step), "map" (IterateMap), or "erk+bdf" when an automatic
  /// choice began with ERK and continued with BDF once the model turned stiff (AdaptiveIntegrator,
  /// integrators/adaptive.hpp).
  std::string method;
  /// Why that method: "requested" when the caller named it, the stiffness estimate that decided
  /// an automatic choice ("auto: not stiff at t = 0: stiffness index 0.0103 <= 10, spectral
  /// radius 3.4 1/s (analytic Jacobian)"), empty from an integrator that has no choice to make
  /// (CvodeIntegrator, ErkIntegrator, RK4, maps).
  std::string method_reason;
  bool ok() const { return status == SimulationStatus::kSuccess; }
};

/// An integrator of OdeSystems over a grid of sample times with zero-order-hold controls.
class Integrator {
 public:
  virtual ~Integrator() = default;
  /// Integrates from x(times[0]) = x0 and returns x at every entry of `times` (strictly
  /// increasing, at least one entry). `controls` is K × m (or (K-1) × m): row k is held over
  /// [times[k], times[k+1]). With m = 0 pass a K × 0 matrix (an empty matrix is accepted too).
  /// Throws std::invalid_argument on mismatched sizes, non-increasing or non-finite times, or a
  /// non-finite x0 or control. An exception thrown by the system propagates to the caller.
  /// Numerical failures are not exceptions: they come back as the result's status.
  virtual SimulationResult Integrate(const OdeSystem& system, const Eigen::VectorXd& x0,
                                     const Eigen::VectorXd& times,
                                     const Eigen::MatrixXd& controls) const = 0;
};

/// Iterates x[k+1] = g(k, x[k], u[k]) for k = 0..steps-1 from x0. `controls` has at least `steps`
/// rows (m columns; with m = 0 any K × 0 matrix, even an empty one). The result's times are
/// 0, dt, 2dt, ... (dt only labels the samples). Stops with kNonFinite at the first non-finite
/// state, keeping the samples before it. Throws std::invalid_argument on mismatched sizes,
/// steps < 0, dt ≤ 0, or a non-finite x0 or control.
SimulationResult IterateMap(const DiscreteMap& map, const Eigen::VectorXd& x0,
                            const Eigen::MatrixXd& controls, long steps, double dt = 1.0);

}  // namespace integrators
