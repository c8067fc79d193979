#pragma once
// Where a model fails: the residual of each state equation, binned against every state and
// control, against time and episode, and its whiteness (autocorrelation, cross-correlation with
// each control), with the worst bins named in words. The first half of `sindy diagnose`.
//
// The residual of equation i at regression row k is  r_ik = y_ik − Θ(x_k, u_k) ξ_i,  where y is
// the regression target the model was fitted to: dx_i/dt from the recorded derivative method for
// a continuous model, x_i[k+1] for a discrete one (sysid::BuildRegression rebuilds the rows).

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "sysid/derivative.hpp"
#include "sysid/model.hpp"
#include "sysid/trajectory.hpp"
#include "validation/prediction.hpp"

namespace validation {

/// The regression rows of a model on data, with the model's prediction and the residual.
struct ModelResiduals {
  /// The model's variables: states then controls (the columns of `inputs`).
  std::vector<std::string> variables;
  std::vector<std::string> state_names;
  std::vector<std::string> control_names;
  Eigen::MatrixXd inputs;           // N × (n + m): x_k then u_k
  Eigen::MatrixXd targets;          // N × n: dx/dt (continuous) or x[k+1] (discrete)
  Eigen::MatrixXd predicted;        // N × n: Θ(x_k, u_k) Ξ
  Eigen::MatrixXd residual;         // N × n: targets − predicted
  Eigen::VectorXd time;             // N: t_k [s]
  std::vector<int> episode;         // N: the episode index (0-based, in data order) of each row
  std::vector<long> sample;         // N: the sample index inside its episode
  std::vector<double> episode_ids;  // the episode column's value of each episode
  /// First row of each episode's block of rows (ascending), so that lags never cross episodes.
  std::vector<long> episode_starts;
  /// Continuous models: the derivative method of the targets (a candidate term is compared with
  /// them after passing through the same differentiator; see effects.hpp). Unset for discrete.
  std::optional<sysid::DerivativeOptions> derivative;
  /// One-step residuals (ComputeOneStepResiduals) of a continuous model: the end of each row's
  /// step, x_{k+1} with the control there (u_k under a zero-order hold, u_{k+1} under a linear
  /// one) (N × (n + m)), the step h_k [s] and h_k·∂f_i/∂x_i at row k (N × n). Empty otherwise.
  bool one_step = false;
  Eigen::MatrixXd next_inputs;
  Eigen::VectorXd step;
  Eigen::MatrixXd step_jacobian_diagonal;
  long num_rows() const { return static_cast<long>(time.size()); }
};

/// Rebuilds the rows the model was fitted on and evaluates the residual. `derivative` is used for
/// continuous models (ignored for discrete ones). Throws std::invalid_argument when the data's
/// signals differ from the model's, and what sysid::BuildRegression throws (short episodes,
/// non-uniform sampling of a discrete fit).
ModelResiduals ComputeModelResiduals(const sysid::SparseModel& model, const sysid::Trajectory& data,
                                     const sysid::DerivativeOptions& derivative);

/// The one-step prediction residual of a continuous model, in derivative units, with no numerical
/// differentiation:  r_k = (x_{k+1} − x̂_{k+1}) / h_k,  x̂_{k+1} the model's RK4 prediction
/// (validation::PredictKStep, horizon 1, options.control_hold) from the measured x_k. Targets are
/// (x_{k+1} − x_k)/h_k and predictions (x̂_{k+1} − x_k)/h_k, one row per sample pair. Use it when
/// the derivative targets are biased (fast sampling of a band-limited input: the Silverbox at
/// 610 Hz), since a missing term's contribution is then measured against the model's accurate
/// integration rather than against a differentiator's error. Throws as ComputeModelResiduals, and
/// std::invalid_argument for a discrete model.
ModelResiduals ComputeOneStepResiduals(const sysid::SparseModel& model,
                                       const sysid::Trajectory& data,
                                       const PredictionOptions& options);

/// One quantile bin of a residual against a variable.
struct ResidualBin {
  double lower = 0.0;  // the variable's range in the bin (units of the variable)
  double upper = 0.0;
  long count = 0;
  double bias = 0.0;  // mean residual (units of the target)
  double rms = 0.0;   // root-mean-square residual
};

/// The residual of one equation against one variable ("time", "episode" included).
struct BinnedResidual {
  std::string variable;
  std::vector<ResidualBin> bins;
  /// max bin RMS / min bin RMS (1 for a residual that does not depend on the variable).
  double rms_ratio = 1.0;
  /// True when two bins have biases of opposite sign, each beyond 3 standard errors
  /// (|bias| > 3·rms/√count).
  bool bias_changes_sign = false;
};

/// Bins `residual` by the quantiles of `variable` into up to `num_bins` bins of (nearly) equal
/// count; tied values never straddle two bins, so a variable with few distinct values (an episode
/// index, a dead-band input) gets fewer bins. Throws std::invalid_argument on mismatched sizes or
/// num_bins < 1.
BinnedResidual BinResidual(const std::string& variable_name,
                           const Eigen::Ref<const Eigen::VectorXd>& variable,
                           const Eigen::Ref<const Eigen::VectorXd>& residual, int num_bins);

/// A correlation function over lags −L..L: value[j] at lags[j].
struct Correlogram {
  std::string with;  // "" for the autocorrelation, else the control's name
  std::vector<int> lags;
  std::vector<double> values;
  /// The 95% bound ±1.96/√N of a white residual's sample correlation (Box & Jenkins).
  double bound = 0.0;
  /// Lags whose |value| exceeds the bound (lag 0 of the autocorrelation excluded).
  std::vector<int> significant_lags;
};

/// ρ_ab(τ) = Σ_k a_k b_{k−τ} / sqrt(Σ a² Σ b²) over the pairs inside the same episode (the means
/// of a and b removed first), for τ = −max_lag..max_lag. With b = a it is the autocorrelation.
/// `episode_starts` are the first rows of the episodes (see ModelResiduals). A positive τ pairs
/// the residual with an input τ samples earlier: a significant peak there means the input acts
/// late (a missing delay or input dynamics). Throws std::invalid_argument on mismatched sizes or
/// max_lag < 0.
Correlogram Correlate(const Eigen::Ref<const Eigen::VectorXd>& a,
                      const Eigen::Ref<const Eigen::VectorXd>& b,
                      const std::vector<long>& episode_starts, int max_lag);

/// Options of AnalyseResiduals.
struct ResidualOptions {
  /// Quantile bins per variable; >= 1.
  int num_bins = 5;
  /// Lags of the correlograms (−max_lag..max_lag) [samples]; >= 1.
  int max_lag = 25;
  /// A bin is named as a failure when its RMS is at least this many times the best bin's; > 1.
  double worst_ratio = 2.0;
  /// Equations that are identities by construction (sysid::Identity: x' = v from
  /// `--derive v=d(x)`), by state name: not analysed, and no effect is proposed for them.
  std::vector<std::string> identities;
  /// Throws std::invalid_argument naming the first field out of range.
  void Validate() const;
};

/// The residual analysis of one equation.
struct EquationResiduals {
  std::string state;
  double rms = 0.0;                         // overall RMS residual
  double target_rms = 0.0;                  // RMS of the target, for scale
  std::vector<BinnedResidual> by_variable;  // one per model variable, in ModelResiduals order
  BinnedResidual by_time;
  BinnedResidual by_episode;
  Correlogram autocorrelation;
  std::vector<Correlogram> cross_correlation;  // one per control
  /// The findings in words, worst first, e.g. "theta_dot equation: error 6.1x larger when
  /// theta_dot in [-0.21, 0.19] than in the best bin; bias changes sign with theta_dot".
  std::vector<std::string> findings;
  /// Not diagnosed, and why: an identity by construction (ResidualOptions::identities), or a
  /// residual at rounding level (rms <= kRoundingLevel · target_rms). `findings` is then empty.
  bool skipped = false;
  std::string skip_reason;
};

/// A residual at most this fraction of its target's RMS is rounding, not a model error: about
/// 1e4 machine epsilons, room for the sums and differences of the derivative and the terms.
inline constexpr double kRoundingLevel = 1e-12;

/// Bins, correlograms and findings of every equation. Throws std::invalid_argument for invalid
/// options.
std::vector<EquationResiduals> AnalyseResiduals(const ModelResiduals& residuals,
                                                const ResidualOptions& options = {});

}  // namespace validation
