#pragma once
// Training drivers: model-free SAC on the real env, and the Dyna-style SINDy driver of Arora,
// da Silva & Moss 2022 (Algorithm 1): N_e real rollouts with an exploration policy, a SINDy fit with
// the env's library, a validation gate, then SAC on rollouts of the learned model using the env's
// known reward, termination, observation, state limits and reset distribution (envs::Task), with
// one real rollout every N model episodes that trains the policy and joins the SINDy data.
//
// Evaluation follows the paper: at checkpoints of training steps, the deterministic policy is run
// for `eval_episodes` episodes on the real env and the mean and standard deviation of the returns
// are recorded against the real steps so far. Real steps count every step taken on the real env
// but the evaluations': the SINDy data collection (the curve is "shifted right" by it), the real
// rollouts, and the steps the gate took to check a model (GateDecision::real_steps: the validation
// gate's fresh test rollouts). Evaluation episodes are not counted (the paper's protocol). Model
// steps and wall time are recorded too.

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "envs/env.hpp"
#include "envs/policies.hpp"
#include "envs/protocol.hpp"
#include "rl/gaussian_ensemble.hpp"
#include "rl/mbpo.hpp"
#include "rl/replay_buffer.hpp"
#include "rl/sac.hpp"
#include "sysid/fit.hpp"
#include "sysid/model.hpp"
#include "sysid/selection.hpp"
#include "sysid/trajectory.hpp"

namespace rl {

/// The box a learned model may be trusted in: the bounding box of the states it was fitted on and
/// of the env's reset distribution, widened on each side by `margin` × its width per state
/// (margin 1 → three times as wide, the rule of validation's divergence_factor). Model
/// rollouts are cut at the first state outside it or with a non-finite or |x| > 1e6 entry.
struct ModelRegion {
  Eigen::VectorXd low;
  Eigen::VectorXd high;
  bool Contains(const Eigen::Ref<const Eigen::VectorXd>& state) const;
};
/// `states` has one state per row. The reset box is estimated from 1000 draws of
/// task.SampleInitialState with a generator seeded by `seed`. Throws std::invalid_argument for a
/// negative margin or a column count that differs from the env's state dimension.
///
/// With a `model`, a state variable that the model's step does not read is left unbounded: the
/// increment x[k+1] − x[k] (discrete) or dx/dt (continuous) has a zero derivative with respect to
/// it (|∂| ≤ 1e-9, checked at every data state under the env's extreme and middle controls), so
/// leaving the data box in that variable cannot change what the model predicts. CartPole's cart
/// position is one: the fitted x[k+1] = x + 0.02 x_dot and no other equation reads x, and 30
/// samples cover a few centimetres of the ±2.4 m track, so bounding it would cut nearly every
/// model episode (measured: 400 of 451 episodes cut, seed 0).
ModelRegion DataRegion(const Eigen::MatrixXd& states, const envs::Task& task, double margin,
                       std::uint64_t seed = 0, const sysid::SparseModel* model = nullptr);

/// Why a model step ended the episode. kAtLimit: the predicted state reached a joint limit that
/// the env's state limits only approximate (Task::StateLimitsExact() is false), where neither the
/// model nor the clamp is valid (validation does not score such transitions either).
enum class ModelStepStatus { kOk, kLeftRegion, kNonFinite, kAtLimit };
const char* ToString(ModelStepStatus status);  // "ok", "left_region", "non_finite", "at_limit"
std::ostream& operator<<(std::ostream& os, ModelStepStatus status);

/// Scratch of one model step: integrators::Rk4Step's four stage derivatives and stage argument
/// (5·n values).
struct ModelStepWork {
  Eigen::VectorXd stages;
  void Resize(Eigen::Index n);
};

/// x_next = the model's step from x over h seconds with the control u held: SparseModel::Evaluate
/// itself for a discrete model, one classic RK4 step of h (integrators::Rk4Step) for a continuous
/// one. x and x_next must be distinct vectors sized like the model's state, `work` resized to it.
/// LearnedModelEnv and the free-run gate both step with this, so the gate's free run advances
/// exactly as the policy's model rollouts do (without their region cut). No allocation.
void StepModel(const sysid::SparseModel& model, const Eigen::VectorXd& x, const double* u,
               double h, ModelStepWork& work, Eigen::VectorXd& x_next);

/// A learned model dressed as an env: x' = f(x, u) from SparseModel::Evaluate (discrete models;
/// continuous ones are stepped by RK4 over the env's dt with the control held), then the env's
/// state limits (Task::ApplyStateLimits), reward, termination and observation. No allocation per
/// step.
class LearnedModelEnv {
 public:
  /// The model's states must be the env's state variables in order and its single control the
  /// env's control. Throws std::invalid_argument naming what differs.
  LearnedModelEnv(const envs::Task& task, const sysid::SparseModel& model, ModelRegion region);
  /// Starts an episode from a draw of the env's reset distribution.
  void Reset(std::mt19937_64& rng);
  void ResetToState(const Eigen::Ref<const Eigen::VectorXd>& state);
  /// One step under an env action. A step that leaves the region or blows up returns a status other
  /// than kOk: the transition must not be used (the state is left unchanged).
  ModelStepStatus Step(const Eigen::Ref<const Eigen::VectorXd>& env_action, double& reward,
                       bool& terminated);
  const Eigen::VectorXd& state() const { return state_; }
  void Observe(Eigen::Ref<Eigen::VectorXd> observation) const;
  const ModelRegion& region() const { return region_; }

 private:
  const envs::Task* task_;
  const sysid::SparseModel* model_;
  ModelRegion region_;
  Eigen::VectorXd state_, next_, control_, scratch_;
  ModelStepWork work_;
};

/// The correlated noise process of the warm-up and policy noise (envs/policies.hpp).
using envs::CorrelatedUniform;

/// The gate's verdict on a fitted model, with the reason shown to the user.
struct GateDecision {
  bool accepted = false;
  std::string reason;
  /// Steps the gate took on the real env to decide (e.g. fresh test rollouts; 0 for a gate that
  /// uses the fitting data only). The trainer adds them to its real steps, whatever the verdict.
  long real_steps = 0;
};
/// A validation gate: given the model and the trajectory it was fitted on. The command line
/// injects one built on the validation library; rl does not depend on it.
using ModelGate =
    std::function<GateDecision(const sysid::SparseModel& model, const sysid::Trajectory& data)>;
/// A self-contained gate (no real step: GateDecision::real_steps 0): the model's free run along
/// each recorded episode (from its first state,
/// with the recorded controls, the env's state limits applied) must reach a normalised-RMSE fit
/// 100·(1 − ‖x − x̂‖/‖x − mean x‖) (sysid::FitPercent) of at least `min_fit_percent` on every
/// state (states that are constant in the data are scored by the absolute error ≤ 1e-6 instead).
ModelGate FreeRunGate(const envs::Task& task, double min_fit_percent = 90.0);

/// The mean and standard deviation (population, ddof 0) of the returns of the deterministic
/// policy over `episodes` real episodes, episode k reset with seed `seed + k`.
struct EvaluationResult {
  double mean = 0.0;
  double std = 0.0;
  std::vector<double> returns;
};
EvaluationResult EvaluatePolicy(Agent& agent, envs::Env& env, int episodes, std::uint64_t seed);

/// kMbpo: model-based policy optimisation (rl/mbpo.hpp), Box actions only.
enum class AgentKind { kSac, kDynaSindy, kMbpo };
const char* ToString(AgentKind kind);  // "sac", "dyna-sindy", "mbpo"
std::ostream& operator<<(std::ostream& os, AgentKind kind);

/// How the SINDy model is selected from the candidate library: sysid's methods (the name stays
/// for the callers written when rl had its own enum). kStlsq: STLSQ with `fit.stlsq` (the paper's
/// recipe). kBestSubset: best-subset selection by BIC with `fit.subset` on the same regression,
/// the recipe the validation gate judges in `sindy validate`. On 20 random Pendulum steps the
/// library is rank-deficient and STLSQ can keep spurious collinear terms (seed 5: 15 spurious
/// terms, coefficient error 0.67); the least-squares fits of small full-rank supports recover the
/// true model. Names: sysid::ToString(FitMethod), "stlsq" and "best-subset".
using DynaFitMethod = sysid::FitMethod;

/// The Dyna-SINDy hyper-parameters (Algorithm 1 and Table 1 of the paper).
struct DynaOptions {
  /// N_e: exploration rollouts on the real env (>= 1).
  int exploration_rollouts = 1;
  /// The policy of the exploration rollouts. kind "random" draws the agent's uniformly random
  /// actions (Agent::RandomAction, independent draws); any other kind is an envs::ExplorationPolicy seeded
  /// from the run's generator (the cart-pole envs use "balance": open-loop random pushes end the
  /// episode in about 10 steps, before the R = 30 the paper records, see validation).
  envs::ExplorationOptions exploration;
  /// R: steps per exploration rollout (>= 2; the rollout also ends at termination). The defaults
  /// of this struct marked "Pendulum-v1's" are that env's row of the protocol table
  /// (envs/protocol.hpp, where each is justified); PaperDynaOptions sets any env's.
  int exploration_steps = envs::Protocol("Pendulum-v1").rollout_steps;  // Pendulum-v1's: 20
  /// N: model episodes between real rollouts; 0 means never (the paper's ∞). Only episodes that
  /// start after the warm-up (TrainOptions::learning_starts) count: a real rollout follows N
  /// episodes of the policy.
  int model_episodes_per_real = 0;
  /// The most real (fine-tuning) rollouts after the exploration ones; -1: no limit. After the
  /// last one training continues on the model only.
  int max_real_rollouts = -1;
  /// Also run a real rollout (then refit, with `refit`) as soon as a model episode's return
  /// reaches the return threshold: the policy has solved the model, and the real system shows
  /// whether that holds outside it. The rollout is the most informative then: it follows the
  /// policy's own closed-loop trajectory, where an approximate model matters.
  bool real_when_model_solved = false;
  /// Refit SINDy (and re-run the gate) after each real rollout joins the data.
  bool refit = false;
  /// The widening of the data region (ModelRegion, widths per side), >= 0: 2 makes the trusted box
  /// five times as wide as the data (and reset) box in each state. Pendulum-v1's (2).
  double region_margin = envs::Protocol("Pendulum-v1").region_margin;
  /// The candidate library (sysid::LibraryFromSpec) and the fit (discrete time by default):
  /// sysid::FitModel with fit_options(). fit.stlsq is the STLSQ recipe, fit.subset the
  /// best-subset one; fit.method is ignored: `fit_method` chooses.
  std::string library = envs::Protocol("Pendulum-v1").library_spec;  // Pendulum-v1's
  sysid::FitOptions fit;
  DynaFitMethod fit_method = DynaFitMethod::kStlsq;
  /// `fit` with method = fit_method: what the trainer passes to sysid::FitModel.
  sysid::FitOptions fit_options() const;
  /// Train on a model the gate rejected (the report says so).
  bool force_unvalidated = false;
  void Validate() const;
};

/// Everything a training run needs besides the env.
struct TrainOptions {
  AgentKind agent = AgentKind::kDynaSindy;
  SacOptions sac;
  DynaOptions dyna;
  /// AgentKind::kMbpo's ensemble, rollouts and mixing (rl/mbpo.hpp).
  MbpoOptions mbpo;
  /// Training steps (real plus model) before the run ends (>= 1).
  long total_steps = 20000;
  /// Steps with uniformly random actions before the policy acts and updates begin (SB3's
  /// learning_starts); for Dyna-SINDy they are model steps.
  long learning_starts = 1000;
  /// Gradient updates per training (>= 1); MBPO's G (20 in its configs, 10 for
  /// InvertedPendulum).
  int updates_per_step = 1;
  /// Train every this many training steps (>= 1), updates_per_step updates each time (SB3's
  /// train_freq and gradient_steps; the rl-zoo's MountainCar SAC: 32 and 32). With gSDE
  /// (sac.use_sde) the agent's exploration matrix is drawn anew at every training step that is a
  /// multiple of it, before the action (SB3 draws it at the start of each rollout collection).
  int train_frequency = 1;
  /// Temporal correlation ρ ∈ [0, 1) of the warm-up actions. 0: independent uniform draws (SB3).
  /// ρ > 0: each action component is low + (high − low)·u_k with u from CorrelatedUniform,
  /// restarted at each episode: still uniform at every step, but pushing one way for π/arccos(ρ)
  /// steps on average (16 for 0.98) with a drift that persists for ~(1 + ρ)/(1 − ρ) steps, long
  /// enough to reach states that independent draws average away (MountainCar's goal). For
  /// Discrete actions the index is ⌊n u_k⌋.
  double warmup_correlation = 0.0;
  /// Temporal correlation ρ ∈ [0, 1) of the policy's own sampling noise in training episodes
  /// after the warm-up: the standard normal ε of a = tanh(μ + σ ε) (Sac) or of the index draw
  /// (DiscreteSac) follows the AR(1) process of CorrelatedUniform, restarted at each episode
  /// (colored-noise exploration). 0: independent draws, SAC as published. The updates do not
  /// change: SAC is off-policy.
  double policy_noise_correlation = 0.0;
  long replay_capacity = 1000000;
  /// Evaluate every this many training steps (and once at the end), with `eval_episodes`
  /// episodes of the deterministic policy.
  long eval_interval = 1000;
  int eval_episodes = 10;
  /// The return that counts as solved (unless given: the env's protocol's,
  /// envs::EnvProtocol::comparison_threshold, Gymnasium's reward_threshold where it has one and
  /// −200 for Pendulum-v1, for which Gymnasium defines none).
  std::optional<double> return_threshold;
  void Validate() const;
};

/// The defaults of the paper for an env, from its protocol (envs::Protocol, envs/protocol.hpp,
/// where each value's source and measurement is stated; validate and sweep read the same table):
/// its library, R = EnvProtocol::rollout_steps (the R of `sindy validate` too; MountainCar 50),
/// the exploration (training_exploration: "random", "correlated" with ρ = 0.95, "balance")
/// and the region margin; the discrete-time fit with the paper's STLSQ threshold and ridge and a
/// rank-deficient library allowed (20 samples cannot separate 1, θ, θ² and cos θ; the gate
/// judges the result), fit_method kStlsq; fit.subset holds the protocol's best-subset settings
/// (validate's gated recipe), used when fit_method is set to kBestSubset.
DynaOptions PaperDynaOptions(const envs::EnvSpec& spec);

/// The per-env defaults of `sindy train`, for either agent (what differs from TrainOptions{} and
/// SacOptions{} is measured on seed 0 and stated):
/// - total_steps = the protocol's run length for the agent (envs::EnvProtocol::dyna_steps,
///   sac_steps, mbpo_steps: the sweep's budgets, which leave the policy solved);
/// - dyna = PaperDynaOptions(spec) with fit_method kBestSubset (the recipe the validation gate
///   accepts on every env; `sindy validate` shows the literal STLSQ recipe failing on three);
/// - return_threshold = the protocol's (envs::EnvProtocol::comparison_threshold: Gymnasium's
///   reward_threshold, and −200 for Pendulum-v1, which has none; the sweep compares with the same);
/// - CartPole-v1: gamma 0.995, for both agents (one discount for the comparison). An episode lasts
///   up to 500 steps, and with gamma 0.99 (a ~100-step horizon) the policy on the learned model
///   plateaus at a real return of ~430: slow drifts that end an episode after step 300 barely
///   count. With 0.995 it reached 488 after 30,000 model steps on 30 real steps (seed 0).
///   And target_entropy 0.7 ln 2 ≈ 0.485 nats for both agents, not discrete SAC's 0.98 ln 2:
///   with two actions 0.98 of the maximum entropy asks for a policy that takes the other action
///   42% of the time (0.7: 19%; rl::TwoActionMinorityProbability computes both), a target the
///   returns keep pushing against, and the policy decays
///   after reaching 500. In the sweep (dyna-sindy, 60,000 model steps, 10 seeds) the final real
///   return was 305.8 ± 117.7 at 0.98 ln 2 (commit 01dc40c, docs/results/rl_sweep.md of then) and
///   500 ± 0 at 0.7 ln 2, every seed at 500 in each of its last 10 evaluations.
/// - MountainCarContinuous-v0 with dyna-sindy: warmup_correlation 0.95 and learning_starts 5000
///   (model steps, free of real steps). In 999-step episodes from the env's resets, independent
///   uniform actions reach the goal in 0 of 200 episodes, correlated ones in 163 (ρ = 0.9), 165
///   (0.95), 139 (0.98), 90 (0.99) of 200. With independent warm-up SAC on the model settled in the
///   no-push optimum (return ≈ 0, seeds 0–2); with one correlated warm-up episode (ρ = 0.98, 1000
///   steps) 4 of 9 seeds reached 90 and 4 stayed at ≈ 0 (one model was refused); with five
///   episodes a warm-up without a goal visit has probability ≈ (35/200)⁵ ≈ 2e-4. And
///   policy_noise_correlation 0.9: seed 5 stayed at the no-push optimum for 30,000 model steps
///   with independent policy noise even after such a warm-up, and reached 93 with it. SAC on the
///   real env keeps SB3's settings (independent noise, 1000 warm-up steps: correlated pushes
///   there cost real steps).
TrainOptions EnvTrainOptions(const envs::EnvSpec& spec, AgentKind agent);

/// The rl-baselines3-zoo's tuned SAC for an env (its hyperparams/sac.yml, on top of
/// Stable-Baselines3's defaults), as EnvTrainOptions(spec, kSac) changed where the zoo differs;
/// none for an env the zoo has no SAC entry for here. The two this project uses:
/// - Pendulum-v1: learning rate 1e-3 (actor, critics and α), 100 random steps first (SB3's
///   learning_starts); everything else SB3's defaults, which are TrainOptions' (256×256, batch
///   256, τ 0.005, γ 0.99, automatic entropy, one update per step).
/// - MountainCarContinuous-v0: gSDE exploration (use_sde, log_std_init −3.67), networks 64×64,
///   batch 512, buffer 50,000, a fixed entropy coefficient α = 0.1, γ 0.9999, τ 0.01, 32 updates
///   every 32 steps, no random steps first, learning rate 3e-4.
/// total_steps is the zoo's n_timesteps (20,000 and 50,000).
std::optional<TrainOptions> RlZooSacOptions(const envs::EnvSpec& spec);

/// One point of the learning curve.
struct CurvePoint {
  long real_steps = 0;
  long model_steps = 0;
  double return_mean = 0.0;
  double return_std = 0.0;
  double wall_seconds = 0.0;
};

/// What the caller is shown after each episode.
struct Progress {
  long real_steps = 0;
  long model_steps = 0;
  long training_steps = 0;
  double last_episode_return = 0.0;  // the last training episode's (real or model) return
  bool last_episode_real = true;
  double wall_seconds = 0.0;
};

enum class TrainStatus {
  kRunning,
  kFinished,
  /// The gate refused the model and force_unvalidated is off: nothing was trained on it.
  kModelRejected,
  /// should_stop became true; the state at the last episode boundary can be checkpointed.
  kStopped,
};
const char* ToString(TrainStatus status);  // "finished", "model_rejected", ...
std::ostream& operator<<(std::ostream& os, TrainStatus status);

/// A training run, advanced episode by episode so that it can stop at an episode boundary,
/// write a checkpoint and later continue to exactly the same result.
class Trainer {
 public:
  /// `env` is the real env for training; evaluation uses a second instance made from its spec.
  /// `gate` may be empty (FreeRunGate with its defaults is used). The agent is Sac for Box actions
  /// and DiscreteSac for Discrete ones. Throws std::invalid_argument for bad options.
  Trainer(std::unique_ptr<envs::Env> env, const TrainOptions& options, std::uint64_t seed,
          ModelGate gate = {});

  /// Runs until the budget is spent, the gate refuses the model, or `should_stop` is set (checked
  /// between episodes). `progress` is called after every episode (may be empty).
  TrainStatus Run(const std::atomic<bool>* should_stop = nullptr,
                  const std::function<void(const Progress&)>& progress = {});

  const std::vector<CurvePoint>& curve() const { return curve_; }
  /// Every real step so far, the gate's included (see the top of this header).
  long real_steps() const { return real_steps_; }
  /// Of those, the steps the gate took (over every fit, refits included).
  long gate_real_steps() const { return gate_real_steps_; }
  long model_steps() const { return model_steps_; }
  double wall_seconds() const;
  /// The real steps of the curve's first crossing of the threshold, and of the evaluation from
  /// which it stays solved (rl/metrics.hpp; none when the last evaluation is below it); none
  /// without a threshold.
  std::optional<long> RealStepsToThreshold() const;
  std::optional<long> RealStepsToStaySolved() const;
  std::optional<double> threshold() const { return threshold_; }
  /// Dyna-SINDy: the current model (null before the fit) and the gate's report.
  const sysid::SparseModel* model() const { return model_.get(); }
  const std::string& gate_report() const { return gate_report_; }
  bool model_forced() const { return model_forced_; }
  /// Model episodes cut by leaving the data region or blowing up.
  long cut_episodes() const { return cut_episodes_; }
  long model_episodes() const { return model_episodes_; }
  /// The SINDy data collected so far: every real rollout, split at the transitions into a clip or
  /// wall (EnvSpec::AtStateLimit), which are left out.
  const sysid::Trajectory& sindy_data() const { return sindy_data_; }
  Agent& agent() { return *agent_; }
  const Agent& agent() const { return *agent_; }
  /// Gradient updates of the agent so far (each on one minibatch; the compute cost of a run).
  long updates() const { return updates_; }
  /// MBPO: the ensemble (null for the other agents), its trainings so far, their epochs in all,
  /// the elites' mean holdout MSE after the last one, the current rollout length and the model
  /// buffer (model_steps() counts every transition it received).
  const GaussianEnsemble* ensemble() const { return ensemble_.get(); }
  long model_trainings() const { return model_trainings_; }
  long model_epochs() const { return model_epochs_; }
  double model_holdout_mse() const { return model_holdout_mse_; }
  int rollout_length() const { return rollout_length_; }
  const ReplayBuffer& model_buffer() const { return model_replay_; }

  /// The whole state (binary). Read requires a Trainer built with the same env, options and seed;
  /// throws std::runtime_error for a truncated or foreign checkpoint. Checkpoints of earlier
  /// versions are read; those from before the gate's real steps were counted resume with
  /// gate_real_steps() 0 and the real steps they had, those from before updates were counted with
  /// updates() 0.
  void Write(std::ostream& out) const;
  void Read(std::istream& in);
  /// The checkpoint file: "SINDYCK1", the body's length (uint64) and zlib crc32 (uint32), then
  /// Write's body; written atomically. ReadCheckpoint verifies length and checksum before it
  /// reads: a truncated or corrupted file is refused (std::runtime_error naming the path, the
  /// stored and computed crc32), never resumed with different results. A file in the format of
  /// earlier versions (Write's body alone, which has no checksum) is still read.
  void WriteCheckpoint(const std::filesystem::path& path) const;
  void ReadCheckpoint(const std::filesystem::path& path);

 private:
  void RealEpisode(bool exploration, Progress& progress);
  // The warm-up action (before learning_starts): independent or correlated (warmup_correlation).
  void WarmupAction(bool episode_start, Eigen::Ref<Eigen::VectorXd> stored,
                    Eigen::Ref<Eigen::VectorXd> action);
  void ModelEpisode(Progress& progress);
  void AfterTrainingStep();
  void Fit();
  void Evaluate();
  void Train();
  // MBPO: trains the ensemble on the real data, then fills the model buffer with branched
  // rollouts (rl/mbpo.hpp).
  void TrainModelAndRollout();

  std::unique_ptr<envs::Env> env_;
  std::unique_ptr<envs::Env> eval_env_;
  const envs::Task* task_;
  TrainOptions options_;
  std::uint64_t seed_;
  ModelGate gate_;
  std::optional<double> threshold_;
  std::mt19937_64 rng_;
  std::unique_ptr<Agent> agent_;
  ReplayBuffer replay_;
  Batch batch_;
  // Dyna state.
  sysid::Trajectory sindy_data_;
  std::unique_ptr<sysid::SparseModel> model_;
  std::unique_ptr<LearnedModelEnv> model_env_;
  std::string gate_report_;
  bool model_forced_ = false;
  bool rejected_ = false;
  int exploration_done_ = 0;
  bool real_pending_ = false;  // a model episode reached the threshold (real_when_model_solved)
  long real_rollouts_done_ = 0;  // real rollouts after the exploration ones
  int model_episodes_since_real_ = 0;
  // MBPO state.
  std::unique_ptr<GaussianEnsemble> ensemble_;
  ReplayBuffer model_replay_;
  int rollout_length_ = 0;
  long model_trainings_ = 0;
  long model_epochs_ = 0;
  double model_holdout_mse_ = 0.0;
  Batch real_part_, model_part_, starts_;
  // Counters.
  long updates_ = 0;
  long real_steps_ = 0;
  long gate_real_steps_ = 0;  // included in real_steps_
  long model_steps_ = 0;
  long training_steps_ = 0;
  long model_episodes_ = 0;
  long cut_episodes_ = 0;
  long evaluations_ = 0;
  std::vector<CurvePoint> curve_;
  CorrelatedUniform warmup_noise_;  // the correlated warm-up, restarted at every episode start
  CorrelatedUniform policy_noise_;  // the policy's correlated noise (policy_noise_correlation)
  // The policy's training action at step k of an episode (independent or correlated noise).
  void PolicyAction(int k, const Eigen::VectorXd& observation, Eigen::Ref<Eigen::VectorXd> stored,
                    Eigen::Ref<Eigen::VectorXd> action);
  double wall_before_ = 0.0;  // wall seconds of earlier sessions (resume)
  double session_start_ = 0.0;
};

}  // namespace rl
