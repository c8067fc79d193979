#pragma once
// The weak (integral) form of a continuous SINDy fit: the data are never differentiated.
//
// Multiply dx/dt = Θ(x;u)·Ξ by a smooth test function φ_k that vanishes, with its derivative, at
// both ends of its support [c_k − r, c_k + r] inside an episode, and integrate by parts:
//
//   −∫ φ_k'(t) x(t) dt  =  ∫ φ_k(t) Θ(x(t);u(t)) dt · Ξ        (no boundary terms)
//
// One row per test function: the targets are integrals of the measured states against φ_k', the
// regressors integrals of the library against φ_k, both by quadrature over the samples. Noise is
// averaged over the support instead of amplified by a difference quotient (Messenger & Bortz,
// "Weak SINDy: Galerkin-based data-driven model selection", Multiscale Model. Simul. 19, 2021).
// The rows then go through the same STLSQ / best-subset / ensemble code as the strong form's.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "integrators/ode.hpp"
#include "sysid/library.hpp"
#include "sysid/noise.hpp"
#include "sysid/trajectory.hpp"

namespace sysid {

/// φ(t) = ((1 − s²)₊)^p with s = (t − c)/r: a piecewise polynomial that is p − 1 times
/// continuously differentiable at the ends of its support, so the trapezoidal rule integrates
/// φ·f (f smooth) with an error of order h^(p+1) and φ'·f of order h^p (Euler–Maclaurin: the end
/// corrections vanish).
struct TestFunction {
  double center = 0.0;  // c [s]
  double radius = 1.0;  // r [s], > 0
  int degree = 8;       // p, ≥ 2
  double Value(double t) const;
  /// dφ/dt [1/s].
  double Derivative(double t) const;
  /// ∫φ dt = r·∫_{−1}^{1}(1 − s²)^p ds = r·√π·Γ(p+1)/Γ(p+3/2) [s].
  double Integral() const;
  /// |∫φ(t)cos(ω(t − c))dt| / ∫φ dt, the frequency response at ω [rad/s] (φ is even about c):
  /// Γ(ν+1)·(2/a)^ν·J_ν(a) with ν = p + 1/2 and a = ω·r. 1 at ω = 0, first zero at a = j_{ν,1}.
  double Response(double omega) const;
};

/// The test functions of a weak fit and where they are placed.
struct WeakFormOptions {
  /// p of every test function (TestFunction::degree); 2 ≤ p ≤ 32.
  int degree = 8;
  /// Support radius r [s]. 0 (default): automatic, the smallest r whose frequency response at the
  /// data's corner frequency (NoiseEstimate::corner_frequency, the lowest over the states) is
  /// `corner_response`: the test functions pass the band where the signal is above the noise and
  /// cut the band above it. Never below kMinRadiusSamples sampling steps (so that the quadrature
  /// resolves φ) nor above a quarter of the shortest episode that is long enough for one.
  double radius = 0.0;
  /// Frequency response of φ at the corner frequency for the automatic radius; in (0, 1).
  double corner_response = 0.1;
  /// Test functions per episode. 0 (default): centres every r/4 from t₀ + r to t_end − r (each
  /// sample lies in about 8 supports), as many as fit. Otherwise exactly this many, evenly spaced.
  int per_episode = 0;
  /// How the controls vary between samples, as for simulation: kZeroOrder (u_k held over
  /// [t_k, t_{k+1}), as `sindy record` writes data) integrates each interval with u_k at both
  /// ends; kLinear with the sampled values (the trapezoidal rule on the samples).
  integrators::ControlHold hold = integrators::ControlHold::kZeroOrder;
  /// Throws std::invalid_argument naming the field out of range.
  void Validate() const;
};

/// Smallest automatic radius, in sampling steps.
inline constexpr double kMinRadiusSamples = 12.0;

/// The weak regression problem design·Ξ ≈ targets.
struct WeakSystem {
  /// K × F: row k is ∫φ_k Θ dt / ∫φ_k dt, so it is in the units of Θ and Ξ keeps its meaning,
  /// times √(N_e / K_e) (N_e samples and K_e test functions in the episode), so that the sums of
  /// squares, and with them the ridge α and the residuals, weigh as much as the strong form's.
  Eigen::MatrixXd design;
  /// K × n: −∫φ_k' x dt / ∫φ_k dt, the average of dx/dt under φ_k, with the same factor.
  Eigen::MatrixXd targets;
  /// F × F, when asked for: designᵀ·D·Dᵀ·design, D the φ'-weights that make the targets
  /// (targets = D·x), so that white measurement noise of σ on a state gives designᵀ(target noise)
  /// the covariance σ²·C (NormalEquations::noise_gram). Empty otherwise.
  Eigen::MatrixXd noise_gram;
  double radius = 0.0;                    // r used [s]
  std::vector<long> test_functions;       // K_e per episode (0 for an episode shorter than 2r)
  long skipped_episodes = 0;              // episodes too short for one test function
  /// How r was chosen: "automatic: ..." or "set: ...", for reports and the model file.
  std::string radius_reason;
  NoiseEstimate noise;                    // the estimate the automatic radius used
};

/// The radius the options give on this data, with its reason. Throws std::invalid_argument for
/// invalid options; std::runtime_error "<source>: ..." when the data has no episode of 2r.
double ChooseWeakRadius(const Trajectory& trajectory, const NoiseEstimate& noise,
                        const WeakFormOptions& options, std::string* reason = nullptr);

/// Builds the weak rows of every episode. Θ is evaluated on chunks of about 4096 samples and
/// multiplied into the rows as it goes (a banded product, about 8·N·F multiply-adds with the
/// default spacing beyond the library evaluation; memory O(K·F + 4096·F)). With `noise_gram` also
/// WeakSystem::noise_gram (O(K·F²) more). Throws std::runtime_error naming the source when no
/// episode is long enough for a test function or the rows are fewer than the library's terms.
WeakSystem BuildWeakSystem(const Trajectory& trajectory, const Library& library,
                           const WeakFormOptions& options, bool noise_gram = false);

}  // namespace sysid
