#pragma once
// The model-rollout parts of MBPO (Janner, Fu, Zhang & Levine 2019, "When to Trust Your Model:
// Model-Based Policy Optimization", Algorithm 2): short rollouts of length k of the current policy
// in the learned model (rl::GaussianEnsemble), branched from states of the real data, with k
// growing over training by a linear schedule.
//
// Rollout: from start states s_0 (real observations), for t = 0..k−1:
//   a_t = π(s_t);  [Δ, r_t] ~ p_θ(· | s_t, a_t) (GaussianEnsemble::Sample: a random elite per
//   sample);  s_{t+1} = s_t + Δ;  done_t = terminated(s_t, a_t, s_{t+1});
// every transition (s_t, a_t, r_t, s_{t+1}, done_t) is kept, and a branch that terminated is not
// continued (MBPO's code drops it from the batch). The model's output layout is [Δstate; reward].
// Units: those of the env's observations, actions and rewards.

#include <Eigen/Core>
#include <functional>
#include <random>
#include <vector>

#include "rl/gaussian_ensemble.hpp"
#include "rl/mlp.hpp"
#include "rl/replay_buffer.hpp"

namespace rl {

/// MBPO's rollout-length schedule [first_epoch, last_epoch, min_length, max_length]: k =
/// min_length up to first_epoch, max_length from last_epoch on, and in between
///   k(e) = ⌊min_length + (e − first_epoch)/(last_epoch − first_epoch) · (max_length − min_length)⌋
/// (the published code's int() of the interpolation). An epoch is MBPO's: a fixed number of real
/// env steps (1000 in most of its configs, 250 for InvertedPendulum). Defaults: Hopper's in the
/// published configs (examples/config/hopper: [20, 150, 1, 15]); InvertedPendulum's there is
/// [1, 15, 1, 1], a constant k = 1. Per-env values belong to the env table.
struct RolloutSchedule {
  /// Epochs, 0 <= first_epoch < last_epoch.
  int first_epoch = 20;
  int last_epoch = 150;
  /// Lengths in model steps, 1 <= min_length <= max_length.
  int min_length = 1;
  int max_length = 15;
  /// Throws std::invalid_argument naming the first field out of range.
  void Validate() const;
};

/// k(epoch) of the schedule (any integer epoch; clamped at both ends). Exact integer arithmetic.
/// Throws std::invalid_argument on an invalid schedule.
int RolloutLength(int epoch, const RolloutSchedule& schedule);

/// MBPO's training loop (Janner et al. 2019, Algorithm 2, and its published code), as
/// rl::Trainer runs it for AgentKind::kMbpo (units: real env steps unless stated):
/// - `learning_starts` real steps with uniformly random actions (TrainOptions::learning_starts:
///   MBPO's initial exploration);
/// - then every `model_train_interval` real steps, before the step: the ensemble is trained on
///   every real transition so far (early stopping, at most `max_model_epochs` epochs), and
///   `rollout_batch_size` start observations drawn from the real data (with replacement) are
///   rolled out for k = RolloutLength(epoch, schedule) steps (BranchedRollouts) into the model
///   buffer, whose capacity is ModelBufferCapacity (the rollouts of `model_retain_epochs`
///   epochs), the epoch being ⌊(real steps − learning_starts)/epoch_length⌋;
/// - each real step, TrainOptions::updates_per_step (MBPO's G) SAC updates on minibatches of
///   ⌊batch · real_ratio⌋ real and the rest model transitions (SampleMixed).
/// Defaults: MBPO's (rollout_batch_size 100,000, model_train_interval 250, real_ratio 0.05,
/// epoch_length 1000, one retained epoch); per-env values are EnvTrainOptions' (rl/dyna.hpp).
struct MbpoOptions {
  GaussianEnsembleOptions ensemble;
  RolloutSchedule schedule;
  /// Real steps per MBPO epoch (>= 1): the unit of the rollout schedule and of the retention.
  int epoch_length = 1000;
  /// Real steps between model trainings and rollout rounds (>= 1).
  int model_train_interval = 250;
  /// Start observations per rollout round (>= 1).
  long rollout_batch_size = 100000;
  /// Epochs of rollouts the model buffer keeps (>= 1).
  int model_retain_epochs = 1;
  /// The real share of each SAC minibatch, in [0, 1].
  double real_ratio = 0.05;
  /// The most epochs one model training may run (>= 1); early stopping normally ends it sooner
  /// (MBPO's code has no limit).
  int max_model_epochs = 400;
  /// Throws std::invalid_argument naming the first field out of range.
  void Validate() const;
};

/// The model buffer's capacity for rollouts of `rollout_length` steps: rollout_batch_size ×
/// (epoch_length / model_train_interval rounds per epoch, at least 1) × rollout_length ×
/// model_retain_epochs (MBPO's rule).
long ModelBufferCapacity(const MbpoOptions& options, int rollout_length);

/// A SAC minibatch of `batch_size` transitions: ⌊batch_size · real_ratio⌋ drawn from `real`, the
/// rest from `model` (all from `real` while `model` is empty), each uniformly with replacement,
/// real ones first. `real_part` and `model_part` are scratch.
void SampleMixed(const ReplayBuffer& real, const ReplayBuffer& model, int batch_size,
                 double real_ratio, std::mt19937_64& rng, Batch& real_part, Batch& model_part,
                 Batch& batch);

/// The policy of the rollouts: actions (A × n) for states (S × n), one per column. It draws its
/// own randomness (e.g. a stochastic SAC policy with its own seeded generator).
using RolloutPolicy = std::function<void(const MatrixF& states, MatrixF& actions)>;
/// The env's termination, known to the caller (MBPO uses each env's termination function): true
/// ends the branch after this transition.
using TerminationFunction =
    std::function<bool(const Eigen::Ref<const VectorF>& state, const Eigen::Ref<const VectorF>& action,
                       const Eigen::Ref<const VectorF>& next_state)>;

/// The transitions of a batch of branched rollouts, one per column, ordered by step then by start
/// state.
struct ModelTransitions {
  MatrixF states;       // S × T
  MatrixF actions;      // A × T
  VectorF rewards;      // T
  MatrixF next_states;  // S × T
  VectorF dones;        // T: 1 where terminated() was true
  std::vector<int> start;  // T: the column of the start state the branch began at
  std::vector<int> step;   // T: t, the transition's step within its branch (0-based)
  long size() const { return static_cast<long>(rewards.size()); }
  /// Stores every transition in `buffer` (done → terminated; none is truncated).
  void AddTo(ReplayBuffer& buffer) const;
};

/// Branched rollouts of `length` steps (>= 0) from every column of `start_states` (S × n) in
/// `model` (input S + A, output S + 1), with `policy` and `terminated`; the model's samples draw
/// from `rng`. Throws std::invalid_argument on mismatched dimensions, a negative length or a policy
/// that returns actions of the wrong size.
ModelTransitions BranchedRollouts(GaussianEnsemble& model, const MatrixF& start_states, int length,
                                  const RolloutPolicy& policy,
                                  const TerminationFunction& terminated, std::mt19937_64& rng);

}  // namespace rl
