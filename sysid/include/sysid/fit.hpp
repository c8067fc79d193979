#pragma once
// The SINDy fit: from a trajectory and a library to a sparse model, with the diagnostics a user
// needs to trust it (conditioning, residuals, sample counts).

#include <Eigen/Core>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sysid/csv.hpp"
#include "sysid/derivative.hpp"
#include "sysid/library.hpp"
#include "sysid/model.hpp"
#include "sysid/provenance.hpp"
#include "sysid/selection.hpp"
#include "sysid/stlsq.hpp"
#include "sysid/trajectory.hpp"
#include "sysid/weak.hpp"

namespace sysid {

/// How the sparse coefficients are found.
enum class FitMethod {
  /// Sequentially thresholded least squares (options.stlsq), the paper's method.
  kStlsq,
  /// Best-subset selection by an information criterion (options.subset, sysid/selection.hpp):
  /// every support of up to max_terms terms per equation by least squares, only full-rank ones,
  /// so a library that is rank-deficient on few samples (100 MountainCar steps cannot separate
  /// 1, x² and cos x) is no obstacle.
  kBestSubset,
};
const char* ToString(FitMethod method);  // "stlsq", "best-subset"
/// "stlsq" or "best-subset"; throws std::invalid_argument "--method 'x': expected ...".
FitMethod ParseFitMethod(std::string_view text);

/// An equation that holds by construction: state' = rate, a kinematic identity such as x' = v when
/// v was made from x by `--derive v=d(x)`. A fit sets its coefficients exactly (1 on the term
/// `rate`, 0 elsewhere) instead of fitting, thresholding or refining them, and `diagnose` skips
/// it: its residual is the differentiator's rounding, not a model error.
struct Identity {
  std::string state;  // the state whose equation it is
  std::string rate;   // the state equal to its derivative
};

/// The rows (of `inputs`: states then controls, one row per sample) on a switching surface of a
/// sign() term of the states in `library`: |g| <= 3σ_g (σ_g = √Σ_k (∂g/∂x_k·sigma_k)², sigma the
/// states' noise levels; g = 0 exactly when there is none), and two rows either side of a sign
/// change of g between consecutive rows of a segment (`segment_starts`: the first row of each run
/// of consecutive samples, ascending). 1 marks a row to leave out. `functions` (optional) gets the
/// switching functions' text. What FitOptions::exclude_switching_rows and the diagnosis use.
std::vector<char> SwitchingRowMask(const Library& library,
                                   const std::vector<std::string>& state_names,
                                   const std::vector<std::string>& control_names,
                                   const Eigen::VectorXd& sigma, const Eigen::MatrixXd& inputs,
                                   const std::vector<long>& segment_starts,
                                   std::vector<std::string>* functions = nullptr);

/// The identities the derived columns make: source' = name for every DerivedColumn whose name and
/// source are both in `states` (continuous models only; a discrete map has none).
std::vector<Identity> IdentitiesFrom(const std::vector<DerivedColumn>& derived,
                                     const std::vector<std::string>& states);

struct FitOptions {
  /// Continuous: targets are dx/dt from `derivative`. Discrete: targets are x[k+1] for the
  /// pairs (x[k], u[k]) of consecutive rows inside each episode; dt is the (uniform) sampling
  /// interval.
  TimeKind time = TimeKind::kContinuous;
  DerivativeOptions derivative;
  StlsqOptions stlsq;
  FitMethod method = FitMethod::kStlsq;
  /// kBestSubset: the supports, criterion and final threshold (stlsq is then used only for the
  /// conditioning report).
  SubsetSelectionOptions subset;
  /// Fit even when the library is rank-deficient on the data (the support is then not unique;
  /// the report still names the collinear terms).
  bool allow_rank_deficient = false;
  /// The weak form (sysid/weak.hpp, `--weak`): rows are integrals against test functions instead
  /// of samples of a numerical derivative; `derivative` is then unused. Continuous fits only.
  bool weak = false;
  WeakFormOptions weak_form;
  /// Equations kept exact (continuous fits; ignored for discrete ones). The library must hold
  /// each `rate` as a term (RunFitPipeline adds it when missing).
  std::vector<Identity> identities;
  /// Continuous strong fits whose library has sign() of the states: leave out the rows on its
  /// switching surfaces (|g| <= 3σ_g, σ_g the states' estimated noise through ∂g/∂x) and within
  /// two samples of a sign change of g, where sign(g) is undefined (a stuck velocity) and the
  /// derivative stencils straddle the kink (FitResult::switching). Not with --threshold-noise
  /// (its noise map is per sample). CLI `--keep-switching-rows` turns it off.
  bool exclude_switching_rows = true;
  /// Throws std::invalid_argument naming the option at fault (also for a weak discrete fit).
  void Validate() const;
};

/// The regression problem Θ(inputs)Ξ ≈ targets, before Θ is evaluated.
struct RegressionData {
  Eigen::MatrixXd inputs;   // N × (n + m): states then controls, one row per sample
  Eigen::MatrixXd targets;  // N × n: dx/dt or x[k+1]
  double dt = 0.0;          // sampling interval (uniform for discrete; median for continuous) [s]
  /// The differentiator used for a continuous fit without given derivatives (options.derivative,
  /// or what `auto` chose, with the reason); kAuto otherwise.
  DerivativeChoice derivative;
};

/// Builds the regression rows of every episode. `derivatives` (one N_e × n matrix per episode)
/// overrides the numerical differentiation of a continuous fit (user-supplied derivative
/// columns). Throws std::runtime_error for an episode too short for the method, or non-uniform
/// sampling in a discrete fit, naming the source and line.
RegressionData BuildRegression(const Trajectory& trajectory, const FitOptions& options,
                               const std::vector<Eigen::MatrixXd>* derivatives = nullptr);

/// Θ(inputs) for a library over [states, controls]: N × F, evaluated in cache-sized blocks.
Eigen::MatrixXd EvaluateLibrary(const Library& library, const std::vector<std::string>& variables,
                                const Eigen::MatrixXd& inputs);

/// The normal equations of Θ(inputs)Ξ ≈ targets, streamed block by block so that Θ is never
/// stored whole (memory O(F² + block·F) beyond the data).
NormalEquations AssembleNormalEquations(const Library& library,
                                        const std::vector<std::string>& variables,
                                        const Eigen::MatrixXd& inputs,
                                        const Eigen::MatrixXd& targets);

/// The rows a fit left out on switching surfaces (FitOptions::exclude_switching_rows).
struct SwitchingRows {
  std::size_t surfaces = 0;            // sign() arguments of the states in the library
  std::vector<std::string> functions;  // their text, e.g. "v"
  long dropped = 0;                    // rows left out
  std::string note;                    // why none were, when some would have been
};

/// Leaves out of a continuous strong fit's rows (`data`, one row per sample, episode after
/// episode) those SwitchingRowMask marks, with `noise` the states' levels; keeps them all (with a
/// note) when fewer than library.size() + 1 rows would remain. What FitModel does under
/// FitOptions::exclude_switching_rows, and the ensemble's draws repeat.
SwitchingRows DropSwitchingRows(const Trajectory& trajectory, const Library& library,
                                const NoiseEstimate& noise, RegressionData& data);

struct FitResult {
  SparseModel model;
  StlsqResult stlsq;
  /// Regression rows: samples (strong form) or test functions (weak form).
  long num_samples = 0;
  /// R² of each state's regression on the fitting data: 1 − RSS/Σ(y − ȳ)² (of the weak rows for a
  /// weak fit).
  Eigen::VectorXd r_squared;
  /// Human-readable warnings (ill-conditioning, iteration limit); empty when all is well.
  std::vector<std::string> warnings;
  /// The measurement-noise estimate of each state (sysid/noise.hpp).
  NoiseEstimate noise;
  /// Continuous strong fits: the differentiator used and why (given derivatives: kAuto, "given").
  DerivativeChoice derivative;
  /// Weak fits: the system solved (radius, test functions per episode, the reason for the radius).
  std::optional<WeakSystem> weak;
  /// With a noise-relative threshold: NormalEquations::noise_gram of the fit (else empty).
  Eigen::MatrixXd noise_gram;
  /// The rows left out on switching surfaces.
  SwitchingRows switching;
};

/// The whole fit. With FitMethod::kBestSubset a rank-deficient library is fitted (with a warning):
/// the selection never solves a singular problem. Throws std::runtime_error when the library is
/// rank-deficient on the data and options.method is kStlsq and !options.allow_rank_deficient ("the library is rank-deficient on <source>: terms ... are
/// collinear"), so that a singular problem is never silently solved.
FitResult FitModel(const Trajectory& trajectory, const Library& library, const FitOptions& options,
                   const std::vector<Eigen::MatrixXd>* derivatives = nullptr);

/// For a discrete model about to be scored or simulated on `data`: throws std::runtime_error
/// "<source>: sampled every 0.1 s, but the discrete model MODEL steps 0.05 s ..." when the data's
/// uniform sampling interval (UniformTimeStep, which also refuses non-uniform sampling) differs
/// from model.dt() by more than 1e-6 relative: its one-step map would be compared with
/// transitions of another length. Continuous models and data without two samples pass.
void CheckSamplingMatches(const SparseModel& model, const Trajectory& data);

/// Appends a column `name` holding the time derivative of column `source_column`, computed per
/// episode with `derivative` (CLI `--derive NEW=d(COLUMN)`). Throws std::runtime_error for a
/// name that exists already or a missing column.
void AddDerivedColumn(Table& table, const std::string& name, const std::string& source_column,
                      const TrajectoryColumns& layout, const DerivativeOptions& derivative);

}  // namespace sysid
