#pragma once
// Adaptive-step simulation with the method chosen per model: the explicit Dormand–Prince 5(4)
// pair (ErkIntegrator, integrators/arkode.hpp) for non-stiff models, CVODE's BDF (CvodeIntegrator,
// integrators/cvode.hpp) for stiff ones, or the one the caller names. What every continuous model
// of this project is simulated with (sysid::SparseModel::Simulate, validation, the CLI, Python).
//
// Why a choice at all: a control that jumps at every sample forces every solver to restart there.
// CVODE's multistep history then starts again at order 1 with small steps (about nine steps per
// sample at rtol 1e-6 on a 4-state model), while a one-step method restarts for one evaluation and
// keeps its step size. On a non-stiff model that makes ERK ~6x faster and, since the samples cap
// its order-5 steps, far more accurate (bench/bench_sysid.cpp, BM_Simulate1000). A stiff model (a
// mode decaying much faster than the sampling, which BDF steps over) holds every explicit step
// to ~3.3/ρ, ρ the fastest decay rate, whatever the tolerance: there BDF stays.
//
// The stiffness rule (Method::kAuto). With ρ the spectral radius of the decaying modes of the
// Jacobian J = ∂f/∂x, i.e. the largest |λ| over the eigenvalues λ of J with Re λ < 0 [1/s],
//
//     stiffness index  σ = ρ·Δt / β,   β = kErkStabilityBoundary = 3.3 (Dormand–Prince's
//                                        stability boundary on the negative real axis),
//
// is the number of explicit steps per sample interval Δt that stability alone forces. Growing and
// undamped modes (Re λ >= 0) are left out: they limit the step through the accuracy they need, in
// any method. J is the system's analytic Jacobian when it has one (and use_jacobian is set), else
// forward differences (n + 1 evaluations of f, counted in rhs_evaluations).
//   1. At the initial state, with Δt the median sample interval: σ > max_stiffness_index (default
//      10) runs the whole simulation with BDF. 10 is about where, with a control that jumps at
//      every sample, ERK's σ forced steps (~1 µs each on 4 states) cost what CVODE's restarts do
//      (~9 steps, ~10 µs per sample); far above it (σ = 303 for an eigenvalue −1e5 1/s at
//      Δt = 0.01 s) ERK would take ~10x longer than BDF.
//   2. Along the ERK run, after a sample interval in which ERK took s >= 2 steps (at most once
//      per 20 ERK steps, so that a model whose accuracy needs many steps pays a few percent for
//      the checks), σ is evaluated there over that interval. ERK is stability-limited when
//      s <= 2σ: its mean step is at least half the stability limit β/ρ, while steps that accuracy
//      limits are far shorter than β/ρ on the modes they resolve. A stability-limited ERK continues
//      with BDF from that sample (method "erk+bdf") when σ > max_stiffness_index, or when the
//      control does not change at that sample (held rows that repeat, a linear hold, no control),
//      since BDF, not restarted there, can step across many samples where ERK cannot.
//   3. When ERK gives up (ARK_TOO_MUCH_WORK, or error-test failures at the minimum step), BDF
//      integrates the rest from the sample before the last one ERK reached, and BDF's outcome is
//      the result: success for a problem that was too stiff for ERK, CVODE's failure at a
//      finite-time singularity. That sample is computed again because an explicit method can step
//      onto or across a singularity with its error test satisfied (DP5 reached x' = x²'s escape
//      time t = 1 with x = 2e9 before failing in the next interval; CVODE stops short of it).
// A system with switching functions (OdeSystem::switch_dim() > 0: sign/abs terms) runs, under
// kAuto, with CVODE and event location (integrators/switching.hpp): BDF when rule 1 says stiff,
// else Adams. A requested kErk locates the events too (ErkIntegrator, with ERKStep's root
// finding).
// Robertson's kinetics (ρ = 0.04 1/s at the start, ~2e3 1/s once the intermediate has formed) is
// caught by 2; a BDF run never switches back. The trade-off of the sample interval as yardstick
// in 1: a mildly stiff model (σ between ~1 and 10) whose control is held over many samples starts
// with ERK and is moved to BDF only by 2, after some samples.

#include <string>
#include <string_view>

#include "integrators/arkode.hpp"
#include "integrators/cvode.hpp"
#include "integrators/ode.hpp"

namespace integrators {

/// Options of AdaptiveIntegrator. The step-control fields mean what CvodeOptions' fields of the
/// same names mean and go to whichever solver runs.
struct AdaptiveOptions {
  enum class Method {
    kAuto,   // ERK unless the stiffness rule above says stiff, then BDF (the default)
    kErk,    // ARKODE ERKStep, Dormand–Prince 5(4)
    kBdf,    // CVODE BDF with a dense Newton solver (stiff problems)
    kAdams,  // CVODE Adams–Moulton with a dense Newton solver
  };
  Method method = Method::kAuto;
  /// Relative tolerance of the local error test (dimensionless); > 0.
  double relative_tolerance = 1e-8;
  /// Absolute tolerance of the local error test (units of x); > 0.
  double absolute_tolerance = 1e-10;
  /// Maximum internal steps between two requested output times; > 0.
  long max_steps_per_interval = 10000;
  /// Maximum internal step size [s]; 0 means no limit.
  double max_step_size = 0.0;
  /// Smallest internal step, as a fraction of the shortest output interval; in [0, 1), 0 means no
  /// bound (see CvodeOptions::min_step_relative: a finite-time singularity is then a failure).
  double min_step_relative = 1e-10;
  /// Use the system's analytic Jacobian when it has one (CVODE's Newton iteration, the stiffness
  /// estimate); otherwise difference quotients.
  bool use_jacobian = true;
  /// The control between samples: held (default) or linearly interpolated (no restarts).
  ControlHold control_hold = ControlHold::kZeroOrder;
  /// kAuto: the largest stiffness index σ = ρ·Δt/β (explicit steps per sample interval forced by
  /// stability) at which ERK is kept; > 0. Default 10: see rule 1 of the header comment.
  double max_stiffness_index = 10.0;
  /// Throws std::invalid_argument naming the first field that is out of range.
  void Validate() const;
  /// The same options for CVODE with `method` (kBdf or kAdams).
  CvodeOptions ToCvode(CvodeOptions::Method method) const;
  /// The same options for ERKStep.
  ErkOptions ToErk() const;
};

/// "auto", "erk", "bdf", "adams".
const char* ToString(AdaptiveOptions::Method method);
/// The method named by `text` as ToString writes it; throws std::invalid_argument
/// "'<text>': expected auto, erk, bdf or adams" (a command line prefixes its option's name).
AdaptiveOptions::Method ParseAdaptiveMethod(std::string_view text);

/// The stiffness of a system at one point (see the rule in the header comment).
struct StiffnessEstimate {
  /// ρ: the largest |λ| over the eigenvalues of ∂f/∂x with Re λ < 0 [1/s] (0 if none); NaN when
  /// the Jacobian was not finite there.
  double spectral_radius = 0.0;
  /// σ = ρ·interval/kErkStabilityBoundary: explicit steps per interval that stability forces.
  double stiffness_index = 0.0;
  /// True when the system's analytic Jacobian was used, false for forward differences.
  bool analytic_jacobian = false;
  /// The evaluations of f the estimate took (n for differences, 0 with the analytic Jacobian).
  long rhs_evaluations = 0;
};

/// The estimate at (t, x, u) for a sample interval `interval` [s] (> 0). Uses the system's
/// Jacobian when use_jacobian and system.has_jacobian(), else forward differences
/// (∂f/∂x_j ≈ (f(x + δ_j e_j) − f(x))/δ_j, δ_j = √ε·max(|x_j|, 1), ε the machine epsilon). The
/// eigenvalues come from Eigen's real Schur form; should it not converge, ρ is bounded by the
/// infinity norm of J instead. An exception thrown by the system propagates.
StiffnessEstimate EstimateStiffness(const OdeSystem& system, double t, const Eigen::VectorXd& x,
                                    const Eigen::VectorXd& u, double interval,
                                    bool use_jacobian = true);

/// Integrates with the method of its options: CVODE BDF or Adams, ERK, or (kAuto) the choice of
/// the stiffness rule, switching from ERK to BDF during the run when the model turns stiff. The
/// result's `method` and `method_reason` say which method ran and why ("requested", or the
/// stiffness index that decided). Everything else is the chosen integrator's semantics, which
/// are the same for all three: exact stops at control changes, statuses for numerical failures.
class AdaptiveIntegrator final : public Integrator {
 public:
  explicit AdaptiveIntegrator(const AdaptiveOptions& options = {});
  SimulationResult Integrate(const OdeSystem& system, const Eigen::VectorXd& x0,
                             const Eigen::VectorXd& times,
                             const Eigen::MatrixXd& controls) const override;
  const AdaptiveOptions& options() const { return options_; }

 private:
  SimulationResult IntegrateAuto(const OdeSystem& system, const Eigen::VectorXd& x0,
                                 const Eigen::VectorXd& times,
                                 const Eigen::MatrixXd& controls) const;
  // `head` (samples 0..from, possibly more, which are dropped) followed by BDF from sample `from`
  // with state x_from; the whole run with BDF when from = 0.
  SimulationResult ContinueWithBdf(SimulationResult head, Eigen::Index from,
                                   const OdeSystem& system, const Eigen::VectorXd& x_from,
                                   const Eigen::VectorXd& times,
                                   const Eigen::MatrixXd& controls) const;
  AdaptiveOptions options_;
};

}  // namespace integrators
