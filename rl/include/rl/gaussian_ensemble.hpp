#pragma once
// The probabilistic ensemble of model-based policy optimisation (MBPO: Janner, Fu, Zhang & Levine
// 2019, "When to Trust Your Model: Model-Based Policy Optimization", which takes it from PETS,
// Chua, Calandra, McAllister & Levine 2018): M networks, each mapping an input x = [state, action]
// to a diagonal Gaussian over y = [Δstate, reward],
//   p_m(y | x) = N(y; μ_m(x), diag exp(ℓ_m(x))),
// trained on the same data with independent bootstrap resamples and shuffles, and the E members
// with the lowest held-out error ("elites") used for prediction.
//
// Network: input normalised per feature, x̂ = (x − mean)/std with mean and std fitted on the
// training inputs (a std below 1e-12 counts as 1, a constant feature); Mlp({I, hidden..., 2D})
// whose first D outputs are μ and next D the raw log-variance r. The log-variance is soft-bounded
// between the learned vectors ℓ_max and ℓ_min (shared by all members, as in MBPO's code):
//   ℓ' = ℓ_max − softplus(ℓ_max − r),   ℓ = ℓ_min + softplus(ℓ' − ℓ_min),
// softplus(z) = log(1 + e^z), so that ℓ < ℓ_max and ℓ > ℓ_min smoothly.
//
// Loss of the ensemble on one minibatch per member (B samples, D outputs), as MBPO's code writes
// it (twice the Gaussian negative log-likelihood without its constant D log 2π):
//   L = Σ_m (1/(B D)) Σ_{b,d} [ (μ_{m,bd} − y_bd)² e^{−ℓ_{m,bd}} + ℓ_{m,bd} ]
//       + c (Σ_d ℓ_max,d − Σ_d ℓ_min,d) + Σ_m Σ_l ½ λ_l ‖W_{m,l}‖²
// with c = bound_penalty (0.01; it pulls the bounds together so that they track the data) and λ_l
// the weight decay of layer l (weights only, not biases; MBPO's per-layer values by default).
// Gradients are by hand: dL/dμ = 2(μ − y)e^{−ℓ}/(BD), dL/dℓ = (1 − (μ − y)²e^{−ℓ})/(BD), and
// through the bounds, with s(z) = sigmoid(z) = d softplus/dz,
//   dℓ/dr = s(ℓ' − ℓ_min) s(ℓ_max − r),   dℓ/dℓ_max = s(ℓ' − ℓ_min)(1 − s(ℓ_max − r)),
//   dℓ/dℓ_min = 1 − s(ℓ' − ℓ_min);
// dL/d[μ; r] goes through Mlp::Backward. Each member and the bounds have their own Adam (Adam is
// elementwise, so this is one Adam on all of them).
//
// Layout: MBPO's code orders the outputs [reward, Δobservation]; here they are [Δstate, reward]
// (rl/mbpo.hpp), which changes nothing but the row order.
//
// Early stopping (MBPO's code): after every epoch each member's holdout MSE is compared with its
// best so far; an improvement by more than 1% (relative) makes it the new best and snapshots the
// member's network. Training stops once more than 5 epochs in a row improved no member, and every
// member's network is restored to its snapshot (the bounds and the Adam moments are not, as in
// MBPO). MBPO trains with no epoch limit otherwise; Train takes one as well.
//
// Units: those of the caller's data (states, actions, rewards as the env gives them); variances
// are in the squared units of each output.

#include <Eigen/Core>
#include <cstdint>
#include <iosfwd>
#include <random>
#include <vector>

#include "rl/mlp.hpp"

namespace rl {

/// The hyper-parameters, with MBPO's defaults (Janner et al. 2019, appendix C, and the model
/// constructor of its published code).
struct GaussianEnsembleOptions {
  /// M: ensemble members (>= 1). MBPO: 7.
  int members = 7;
  /// E: elites, the members used for prediction (1..members). MBPO: 5.
  int elites = 5;
  /// Hidden layer widths of every member (each >= 1). MBPO: four layers of 200.
  std::vector<int> hidden = {200, 200, 200, 200};
  /// The hidden nonlinearity. MBPO: swish (Activation::kSwish).
  Activation activation = Activation::kSwish;
  /// Adam step size of the networks and of the log-variance bounds. MBPO: 1e-3.
  double learning_rate = 1e-3;
  /// Minibatch size per member and step (>= 1). MBPO: 256.
  int batch_size = 256;
  /// λ_l, the L2 coefficient of each layer's weights (loss term ½ λ_l ‖W_l‖²), one entry per
  /// layer (hidden.size() + 1 entries, each >= 0), or empty for none. MBPO's for its five layers:
  /// 2.5e-5, 5e-5, 7.5e-5, 7.5e-5, 1e-4 (TensorFlow's l2_loss is ½‖W‖² as here).
  std::vector<double> weight_decay = {2.5e-5, 5e-5, 7.5e-5, 7.5e-5, 1e-4};
  /// The fraction of the data Train holds out to score members (in (0, 1)), at most
  /// `max_holdout` samples. MBPO: 0.2 and 5000.
  double holdout_fraction = 0.2;
  int max_holdout = 5000;
  /// Each member trains on its own bootstrap resample (N draws with replacement) of the training
  /// part, as MBPO's code does; false: every member sees the whole training part (in its own
  /// order).
  bool bootstrap = true;
  /// The bounds' initial values, the same for every output: ℓ_max = 0.5 and ℓ_min = −10
  /// (MBPO's), finite with max > min.
  double initial_max_log_variance = 0.5;
  double initial_min_log_variance = -10.0;
  /// c, the weight of Σ ℓ_max − Σ ℓ_min in the loss (>= 0). MBPO: 0.01.
  double bound_penalty = 0.01;
  /// Early stopping as described at the top: on by default (MBPO's); off, Train runs every epoch
  /// it is given and keeps the final weights.
  bool early_stopping = true;
  /// Training stops once more than this many consecutive epochs (>= 0) improved no member's best
  /// holdout MSE by more than `min_relative_improvement` (in (0, 1)). MBPO: 5 and 0.01.
  int max_epochs_since_update = 5;
  double min_relative_improvement = 0.01;
  /// Seeds the initialisation, the holdout split, the bootstrap draws and the shuffles.
  std::uint64_t seed = 0;
  /// Throws std::invalid_argument naming the first field out of range.
  void Validate() const;
};

/// What Train did.
struct EnsembleTrainStats {
  /// Per member: the mean over held-out samples and outputs of (μ_m − y)² (no variance: MBPO's
  /// elite criterion), after training.
  std::vector<double> holdout_mse;
  /// Per member: the mean of its loss term (NLL part, bound penalty and weight decay included)
  /// over the minibatches of the last epoch.
  std::vector<double> last_epoch_loss;
  long gradient_steps = 0;  // per member
  int epochs = 0;           // epochs run (fewer than asked when early stopping ended training)
  /// With early stopping: the holdout MSE of every member after every epoch ([epoch][member]),
  /// and per member the epoch whose network was restored (its last snapshot).
  std::vector<std::vector<double>> holdout_history;
  std::vector<int> snapshot_epoch;
  long train_samples = 0;
  long holdout_samples = 0;
};

class GaussianEnsemble {
 public:
  GaussianEnsemble() = default;
  /// input_dim I = state + action dimension, output_dim D = state dimension + 1 (Δstate and
  /// reward). Members are initialised as Mlp does from a generator seeded by options.seed; the
  /// normalisation starts as mean 0, std 1; the elites as members 0..E−1. Throws
  /// std::invalid_argument on bad dimensions or options.
  GaussianEnsemble(int input_dim, int output_dim, const GaussianEnsembleOptions& options);

  int input_dim() const { return input_dim_; }
  int output_dim() const { return output_dim_; }
  int members() const { return static_cast<int>(members_.size()); }
  const GaussianEnsembleOptions& options() const { return options_; }
  /// The parameters of all members and the bounds (for cost reports; the paper being reproduced
  /// quotes 613,036 for MBPO's model).
  long num_parameters() const;

  /// Trains every member for at most `epochs` passes over its training set (inputs I × N, targets D × N,
  /// one sample per column, N >= 2): shuffles the samples once, holds out the first
  /// min(⌊N·holdout_fraction⌋, max_holdout) (at least 1), fits the normalisation on the rest,
  /// draws each member's bootstrap, then every epoch reshuffles each member's samples
  /// independently and takes ⌈N_train/B⌉ steps, each a minibatch for every member and one Adam
  /// step of each member and of the bounds, then (with early stopping) scores the holdout and
  /// may stop. Ends by scoring the members on the holdout and
  /// selecting the elites. Training continues from the current weights (MBPO retrains the same
  /// networks on the grown data). epochs >= 0 (0: only the split, normalisation and selection).
  /// Throws std::invalid_argument on mismatched sizes or a split that leaves either part empty.
  EnsembleTrainStats Train(const MatrixF& inputs, const MatrixF& targets, int epochs);

  /// Per member: mean over samples and outputs of (μ_m(x) − y)².
  std::vector<double> MeanSquaredErrors(const MatrixF& inputs, const MatrixF& targets);
  /// The elites become the `options.elites` members with the lowest `mse` (ties: lower index),
  /// listed best first. `mse` has one entry per member.
  void SelectElites(const std::vector<double>& mse);
  const std::vector<int>& elites() const { return elites_; }

  /// μ_m and exp(ℓ_m) (D × B each) of every member m for inputs I × B.
  void Predict(const MatrixF& inputs, std::vector<MatrixF>& means, std::vector<MatrixF>& variances);
  /// One draw per column: an elite chosen uniformly at random (as MBPO's model environment does
  /// per sample), then y = μ + exp(ℓ/2) ε, ε standard normal, all from `rng`. `samples` is
  /// D × B; `chosen`, if given, receives the member index per column.
  void Sample(const MatrixF& inputs, std::mt19937_64& rng, MatrixF& samples,
              std::vector<int>* chosen = nullptr);

  /// Sets the normalisation from inputs (I × N): per-feature mean and population std.
  void FitNormalization(const MatrixF& inputs);
  const VectorF& input_mean() const { return input_mean_; }
  const VectorF& input_std() const { return input_std_; }

  /// The gradient of Loss, in the layouts of Mlp::parameters() and of the bounds.
  struct LossGradient {
    VectorF parameters;
    VectorF max_log_variance;
    VectorF min_log_variance;
  };
  /// Member m's term of L on one batch (raw inputs I × B, targets D × B) plus the bound penalty
  /// once: the loss a one-member ensemble would minimise. With `gradient`, also its derivatives
  /// with respect to member m's parameters and the two bounds. Train sums these over members and
  /// removes the M − 1 extra penalties.
  double Loss(int member, const Eigen::Ref<const MatrixF>& inputs,
              const Eigen::Ref<const MatrixF>& targets, LossGradient* gradient);

  /// The whole state after construction (binary, for checkpoints): the generator, every member's
  /// network and Adam moments, the bounds and their Adam, the normalisation and the elites. Read
  /// requires an ensemble constructed with the same dimensions and options; throws
  /// std::runtime_error for a truncated or mismatched stream.
  void Write(std::ostream& out) const;
  void Read(std::istream& in);

  /// The networks and the bounds (tests, checkpoints).
  Mlp& member(int m) { return members_[m]; }
  VectorF& max_log_variance() { return max_log_variance_; }
  VectorF& min_log_variance() { return min_log_variance_; }

 private:
  void Normalize(const Eigen::Ref<const MatrixF>& inputs, MatrixF& normalized) const;
  // The bounded log-variance ℓ from the raw outputs r (D × B).
  void BoundedLogVariance(const Eigen::Ref<const MatrixF>& raw, MatrixF& log_variance) const;

  GaussianEnsembleOptions options_;
  int input_dim_ = 0;
  int output_dim_ = 0;
  std::mt19937_64 rng_;
  std::vector<Mlp> members_;
  std::vector<Adam> adams_;
  VectorF max_log_variance_, min_log_variance_;
  Adam bound_adam_;
  VectorF input_mean_, input_std_;
  std::vector<int> elites_;
  // Scratch.
  MatrixF normalized_, log_variance_, output_gradient_;
};

}  // namespace rl
