#pragma once
// Soft Actor-Critic (Haarnoja, Zhou, Abbeel & Levine 2018, "Soft Actor-Critic Algorithms and
// Applications", arXiv:1812.05905): twin critics with target networks averaged by Polyak, automatic
// entropy tuning, and a tanh-squashed Gaussian policy with the change-of-variables correction.
// Discrete SAC (Christodoulou 2019, arXiv:1910.07207) for Discrete action spaces shares the
// interface.
//
// Notation: o an observation, a ∈ [−1, 1]^A the squashed action (the agents' own scale; ToEnvAction
// maps it affinely onto the env's Box), u = μ(o) + σ(o)ε the pre-squash Gaussian sample, a = tanh u.
//   log π(a|o) = Σ_i [ log N(u_i; μ_i, σ_i) − log(1 − tanh² u_i) ]
//   critic target  y = r + γ (1 − done) [ min_j Q̄_j(o', a') − α log π(a'|o') ],  a' ~ π(·|o')
//   critic loss    ½ Σ_j mean (Q_j(o, a) − y)²
//   actor loss     mean [ α log π(ã|o) − min_j Q_j(o, ã) ],  ã ~ π(·|o) (reparameterised)
//   α loss         mean [ −log α · (log π(ã|o) + H̄) ],  H̄ the target entropy (default −A)
//
// generalised State-Dependent Exploration (gSDE; Raffin, Kober & Stulp 2021, "Smooth Exploration
// for Robotic Reinforcement Learning", CoRL, arXiv:2005.05719), as Stable-Baselines3's SAC has it
// (SacOptions::use_sde). The actor's last hidden layer gives the latent features z(o) (H = the
// last hidden width) and its output layer the mean alone, clipped: μ(o) = clip(W z + b, ±c). A
// learned matrix log S (H × A) sets the spread; an exploration matrix E (H × A), E_ij ~
// N(0, S_ij²), drawn by ResetExplorationNoise, fixes the noise between draws as a function of the
// state:
//   u = μ(o) + Eᵀ z(o),  a = tanh u,     so the same o gives the same a until the next draw;
//   over draws of E, u_j − μ_j ~ N(0, Σ_i z_i² S_ij²): the spread grows with |z(o)|;
//   log π(a|o) = Σ_j [ log N(u_j; μ_j, σ_j) − log(1 − tanh² u_j + 10⁻⁶) ],
//   σ_j² = Σ_i z_i² S_ij² + 10⁻⁶  (SB3 adds the 10⁻⁶ to the variance of the density).
// The tanh correction keeps SB3's ε = 10⁻⁶ (the non-gSDE path uses the exact stable form of
// SquashedGaussianLogDensity); 1 − tanh² u is computed as sech² u, without cancellation. log π is
// evaluated at u itself; SB3 recovers u as atanh of the action clamped to 1 − 2⁻²³, which is the
// same except for |u| > 8, where float tanh rounds to ±1. Each update draws its own
// E = S ∘ ε (ε standard normal, one H × A matrix for the whole minibatch), used for a' in the
// critic target and for ã in the actor loss; the loss is differentiated through E with respect
// to log S (reparameterised) as well as through σ² (Sac::ActorLoss).

#include <Eigen/Core>
#include <iosfwd>
#include <optional>
#include <random>
#include <vector>

#include "rl/mlp.hpp"
#include "rl/replay_buffer.hpp"

namespace rl {

/// The hyper-parameters, with the defaults of the common references (Haarnoja et al. 2018 Table 1;
/// Stable-Baselines3 and Spinning Up use the same).
struct SacOptions {
  /// Discount γ in [0, 1].
  double gamma = 0.99;
  /// Polyak coefficient τ in (0, 1]: target ← (1 − τ) target + τ online after every update.
  double tau = 0.005;
  /// Minibatch size (>= 1).
  int batch_size = 256;
  /// Adam step size of the actor, the critics and log α.
  double learning_rate = 3e-4;
  /// Hidden layer widths of the actor and of each critic (ReLU).
  std::vector<int> hidden = {256, 256};
  /// Target entropy H̄; unset means −A for Box actions and 0.98·log(n) for Discrete(n)
  /// (Christodoulou 2019 uses 0.98 × the maximum entropy).
  std::optional<double> target_entropy;
  /// Initial α; with `auto_entropy` it is tuned from there, else it stays fixed.
  double initial_alpha = 1.0;
  bool auto_entropy = true;
  /// gSDE exploration (header comment) instead of the independent per-step Gaussian: the actor
  /// outputs the mean only and log S replaces the log σ head. Box actions only (DiscreteSac
  /// rejects it). Default false, the plain SAC of the references.
  bool use_sde = false;
  /// gSDE: the initial value of every entry of log S (finite); S = e^{−3.67} ≈ 0.025 is
  /// rl-baselines3-zoo's tuned value for MountainCarContinuous-v0 (SB3's own default is −3).
  double log_std_init = -3.67;
  /// gSDE: the mean is clipped to [−c, c] before the squash (SB3's clip_mean, a Hardtanh; its
  /// gradient is 0 outside), c = sde_clip_mean >= 0, finite; 0 turns the clip off.
  double sde_clip_mean = 2.0;
  /// gSDE: whether the actor loss is differentiated through z(o) in the noise Eᵀz and in σ²
  /// (true, SB3's SAC: its actor builds the distribution with learn_features=True), or only
  /// through the mean, z treated as a constant there (false, SB3's learn_features=False, the
  /// default of its on-policy algorithms). The value of every quantity is the same either way.
  bool sde_learn_features = true;
  /// Throws std::invalid_argument naming the first field out of range.
  void Validate() const;
};

/// What one update did (for logs): the losses before the step, α after it, the policy entropy
/// estimate −mean log π.
struct UpdateStats {
  double critic_loss = 0.0;
  double actor_loss = 0.0;
  double alpha = 0.0;
  double entropy = 0.0;
};

/// What the driver needs of an off-policy agent.
class Agent {
 public:
  virtual ~Agent() = default;
  /// The length of the action stored in the replay buffer.
  virtual int stored_action_dim() const = 0;
  /// Chooses an action for `observation`: `stored` is what the replay buffer keeps (the squashed
  /// action, or the index for Discrete), `env_action` what Env::Step takes. Deterministic: the
  /// mean action (tanh μ) or the most probable index.
  virtual void Act(const Eigen::Ref<const Eigen::VectorXd>& observation, bool deterministic,
                   Eigen::Ref<Eigen::VectorXd> stored, Eigen::Ref<Eigen::VectorXd> env_action) = 0;
  /// The stochastic action of Act with the policy's randomness given: `noise` holds one standard
  /// normal value per action component (Sac: a = tanh(μ + σ·noise); DiscreteSac: the index whose
  /// cumulative probability first exceeds Φ(noise[0])). Lets the driver correlate the
  /// exploration noise over time (TrainOptions::policy_noise_correlation).
  virtual void ActWithNoise(const Eigen::Ref<const Eigen::VectorXd>& observation,
                            const Eigen::Ref<const Eigen::VectorXd>& noise,
                            Eigen::Ref<Eigen::VectorXd> stored,
                            Eigen::Ref<Eigen::VectorXd> env_action) = 0;
  /// A uniformly random action (the warm-up before learning starts), drawn from the agent's
  /// generator.
  virtual void RandomAction(Eigen::Ref<Eigen::VectorXd> stored,
                            Eigen::Ref<Eigen::VectorXd> env_action) = 0;
  /// What the replay buffer keeps for an env action chosen by someone else (an exploration
  /// policy): the inverse of the map Act applies. Box actions are clipped into the bounds first.
  virtual void StoredAction(const Eigen::Ref<const Eigen::VectorXd>& env_action,
                            Eigen::Ref<Eigen::VectorXd> stored) const = 0;
  /// One gradient step of every network on `batch`.
  virtual UpdateStats Update(const Batch& batch) = 0;
  /// The entropy temperature α now and the entropy H̄ that its tuning aims at [nats].
  virtual double alpha() const = 0;
  virtual double target_entropy() const = 0;
  virtual void Write(std::ostream& out) const = 0;
  virtual void Read(std::istream& in) = 0;
  /// gSDE: draws a new exploration matrix from the agent's generator; the trainer calls it at the
  /// start of every episode and every train_frequency steps. Agents without gSDE (the default,
  /// and DiscreteSac) do nothing and draw nothing. (SB3 keeps one matrix, which every gradient
  /// step redraws and every rollout collection, of train_freq steps, redraws first; the acting
  /// noise there is therefore a fresh matrix every train_freq steps, which this call reproduces.)
  virtual void ResetExplorationNoise() {}
};

/// The gradient of Sac::ActorLoss with respect to the actor's parameters (Mlp::parameters()
/// layout) and, with gSDE, the matrix log S (latent_dim × A; empty without gSDE).
struct ActorLossGradient {
  VectorF actor;
  MatrixF log_std;
};

/// Continuous SAC for Box actions.
class Sac final : public Agent {
 public:
  /// action_low/high: the env's Box bounds (finite, low < high). The networks are initialised from
  /// `seed`, which also seeds the generator of the policy noise. Throws std::invalid_argument on bad
  /// dimensions, bounds or options.
  Sac(int obs_dim, const Eigen::VectorXd& action_low, const Eigen::VectorXd& action_high,
      const SacOptions& options, std::uint64_t seed);

  int obs_dim() const { return actor_.input_dim(); }
  int action_dim() const { return static_cast<int>(action_low_.size()); }
  int stored_action_dim() const override { return action_dim(); }
  const SacOptions& options() const { return options_; }
  double alpha() const override;
  double target_entropy() const override { return target_entropy_; }

  /// With gSDE the stochastic action is tanh(μ + Eᵀz) with the current exploration matrix (no
  /// draw: a function of the observation until ResetExplorationNoise) and the deterministic one
  /// tanh μ with μ clipped.
  void Act(const Eigen::Ref<const Eigen::VectorXd>& observation, bool deterministic,
           Eigen::Ref<Eigen::VectorXd> stored, Eigen::Ref<Eigen::VectorXd> env_action) override;
  /// Throws std::logic_error with gSDE, whose noise is the exploration matrix, not one value per
  /// action component: a trainer must not combine use_sde with correlated policy noise
  /// (TrainOptions::policy_noise_correlation > 0), and its options' validation can refuse that.
  void ActWithNoise(const Eigen::Ref<const Eigen::VectorXd>& observation,
                    const Eigen::Ref<const Eigen::VectorXd>& noise,
                    Eigen::Ref<Eigen::VectorXd> stored,
                    Eigen::Ref<Eigen::VectorXd> env_action) override;
  void RandomAction(Eigen::Ref<Eigen::VectorXd> stored,
                    Eigen::Ref<Eigen::VectorXd> env_action) override;
  /// gSDE: E ← S ∘ ε with ε a fresh H × A standard normal draw (the acting matrix only; updates
  /// draw their own). Without gSDE nothing happens and the generator is not touched.
  void ResetExplorationNoise() override;
  /// a = 2 (clip(action) − low)/(high − low) − 1.
  void StoredAction(const Eigen::Ref<const Eigen::VectorXd>& env_action,
                    Eigen::Ref<Eigen::VectorXd> stored) const override;
  UpdateStats Update(const Batch& batch) override;
  /// a ∈ [−1, 1]^A → low + (a + 1)(high − low)/2.
  void ToEnvAction(const Eigen::Ref<const Eigen::VectorXd>& squashed,
                   Eigen::Ref<Eigen::VectorXd> env_action) const;

  /// The critic target y of the header comment for every column of `batch`, with the policy noise
  /// of a' given as SampleAction takes it. Exposed so that a test can recompute it by hand.
  VectorF CriticTarget(const Batch& batch, const MatrixF& noise);
  /// The squashed sample and its log-probability for observations O (obs_dim × B) and standard
  /// normal noise ε: writes a (A × B) and log π (B). Without gSDE ε is A × B, one value per
  /// component and sample (u = μ + σ ε); with gSDE it is latent_dim × A and gives the one
  /// exploration matrix E = S ∘ ε of the whole batch (u = μ + Eᵀz).
  void SampleAction(const MatrixF& observations, const MatrixF& noise, MatrixF& actions,
                    VectorF& log_prob);
  /// The actor loss of the header comment, mean_b [α log π(ã_b|o_b) − min_j Q_j(o_b, ã_b)], for
  /// observations O (obs_dim × B) with ã drawn by SampleAction from `noise`, through the current
  /// critics and α. With `gradient` non-null also writes its gradient (the one Update steps
  /// along); changes no parameter and draws nothing. With gSDE and ε fixed:
  ///   ∂L/∂log S_ij = Σ_b [ ∂L/∂n_jb z_ib E_ij + 2 ∂L/∂σ²_jb z_ib² S_ij² ],  n = Eᵀz = u − μ,
  /// and, with sde_learn_features, the same two paths into z(o) and the network below it.
  double ActorLoss(const MatrixF& observations, const MatrixF& noise,
                   ActorLossGradient* gradient = nullptr);

  /// The networks (tests, checkpoints). Actor output: μ (first A rows) and, without gSDE, log σ
  /// (next A rows, clamped to [−20, 2] when used).
  Mlp& actor() { return actor_; }
  Mlp& critic(int j) { return critics_[j]; }
  Mlp& target_critic(int j) { return target_critics_[j]; }
  /// gSDE: H, the width of the actor's last hidden layer (the size of z).
  int latent_dim() const { return options_.hidden.back(); }
  /// gSDE: the learned log S (latent_dim × A) and the exploration matrix E that Act uses now
  /// (latent_dim × A); both empty without gSDE.
  MatrixF& log_std() { return log_std_; }
  const MatrixF& log_std() const { return log_std_; }
  const MatrixF& exploration_matrix() const { return exploration_; }

  /// The learned state in binary: generator, actor, critics, targets, their Adams and log α, in
  /// the layout of the versions before gSDE (so their checkpoints still load); with gSDE log S,
  /// its Adam and the acting matrix E follow. Read needs an agent of the same dimensions and
  /// use_sde (throws std::runtime_error otherwise: the actor's sizes differ).
  void Write(std::ostream& out) const override;
  void Read(std::istream& in) override;

 private:
  void FillNoise(MatrixF& noise, int rows, int cols);
  // gSDE forward on O with exploration matrix E (H × A): fills sde_latent_ (z), sde_mean_
  // (clipped μ), sde_noise_ (n = Eᵀz), sde_variance_ (σ²) and pre_tanh_ (u = μ + n).
  void SdeForward(const MatrixF& observations, const MatrixF& exploration);
  // ActorLoss without the copy of the gradient: leaves dL/dθ in actor_.gradient() and, with
  // gSDE, dL/d log S in log_std_grad_.
  double ActorLossAndGradient(const MatrixF& observations, const MatrixF& noise);

  SacOptions options_;
  Eigen::VectorXd action_low_, action_high_;
  double target_entropy_ = 0.0;
  std::mt19937_64 rng_;
  Mlp actor_;
  Mlp critics_[2];
  Mlp target_critics_[2];
  Adam actor_adam_;
  Adam critic_adams_[2];
  float log_alpha_ = 0.0f;
  Adam alpha_adam_;
  // gSDE only (empty otherwise): log S, its Adam, the acting exploration matrix E.
  MatrixF log_std_;
  Adam log_std_adam_;
  MatrixF exploration_;
  // Scratch (kept to avoid allocation per update).
  MatrixF noise_, next_actions_, critic_input_, actions_pi_, critic_grad_, input_grad_[2],
      actor_grad_, q_pi_[2], pre_tanh_;
  VectorF next_log_prob_, log_prob_pi_, target_;
  MatrixF sde_exploration_, sde_latent_, sde_mean_, sde_noise_, sde_variance_, latent_grad_,
      log_std_grad_;
};

/// Discrete SAC (Christodoulou 2019) for Discrete(n) actions: the actor outputs n logits z,
/// π = softmax(z); each critic outputs Q(o, ·) for all n actions.
///   critic target  y = r + γ (1 − done) Σ_a' π(a'|o') [min_j Q̄_j(o', a') − α log π(a'|o')]
///   critic loss    ½ Σ_j mean (Q_j(o, a) − y)²
///   actor loss     mean_o Σ_a π(a|o) [α log π(a|o) − min_j Q_j(o, a)]
///                  (gradient with respect to z_k: π_k (c_k − Σ_a π_a c_a), c_a the bracket)
///   α loss         mean_o Σ_a π(a|o) [−log α (log π(a|o) + H̄)],  H̄ = 0.98 log n by default
/// The stored action is the index (a 1-vector), as Env::Step takes it.
class DiscreteSac final : public Agent {
 public:
  /// Throws std::invalid_argument for num_actions < 2, obs_dim < 1, bad options or use_sde
  /// (gSDE perturbs a continuous action).
  DiscreteSac(int obs_dim, int num_actions, const SacOptions& options, std::uint64_t seed);

  int stored_action_dim() const override { return 1; }
  int num_actions() const { return actor_.output_dim(); }
  double alpha() const override;
  double target_entropy() const override { return target_entropy_; }
  void Act(const Eigen::Ref<const Eigen::VectorXd>& observation, bool deterministic,
           Eigen::Ref<Eigen::VectorXd> stored, Eigen::Ref<Eigen::VectorXd> env_action) override;
  void ActWithNoise(const Eigen::Ref<const Eigen::VectorXd>& observation,
                    const Eigen::Ref<const Eigen::VectorXd>& noise,
                    Eigen::Ref<Eigen::VectorXd> stored,
                    Eigen::Ref<Eigen::VectorXd> env_action) override;
  void RandomAction(Eigen::Ref<Eigen::VectorXd> stored,
                    Eigen::Ref<Eigen::VectorXd> env_action) override;
  /// The index itself; throws std::invalid_argument for a value that is not one of 0..n−1.
  void StoredAction(const Eigen::Ref<const Eigen::VectorXd>& env_action,
                    Eigen::Ref<Eigen::VectorXd> stored) const override;
  UpdateStats Update(const Batch& batch) override;
  /// The critic target y for every column of `batch` (exposed for tests).
  VectorF CriticTarget(const Batch& batch);
  /// π (n × B) and log π for observations O, from the actor (stable log-softmax).
  void Policy(const MatrixF& observations, MatrixF& probabilities, MatrixF& log_probabilities);

  Mlp& actor() { return actor_; }
  Mlp& critic(int j) { return critics_[j]; }
  Mlp& target_critic(int j) { return target_critics_[j]; }
  void Write(std::ostream& out) const override;
  void Read(std::istream& in) override;

 private:
  SacOptions options_;
  double target_entropy_ = 0.0;
  std::mt19937_64 rng_;
  Mlp actor_;
  Mlp critics_[2];
  Mlp target_critics_[2];
  Adam actor_adam_;
  Adam critic_adams_[2];
  float log_alpha_ = 0.0f;
  Adam alpha_adam_;
  MatrixF probabilities_, log_probabilities_, q_grad_, actor_grad_;
};

/// The log-density of the tanh-squashed Gaussian at a = tanh(u), one action component:
/// log N(u; μ, σ) − log(1 − tanh² u), computed stably as
/// log N − 2 (log 2 − u − softplus(−2u)).
double SquashedGaussianLogDensity(double u, double mean, double log_std);

/// The entropy of a two-action policy that takes one action with probability p:
/// H(p) = −p ln p − (1 − p) ln(1 − p) nats (0 at p = 0 and 1). Throws std::invalid_argument for p
/// outside [0, 1].
double TwoActionEntropy(double p);
/// What a target entropy asks of a two-action policy (discrete SAC's α loss pushes the policy's
/// entropy toward it): the smaller action probability p ∈ [0, 1/2] with TwoActionEntropy(p) =
/// target_entropy nats, found by bisection on [0, 1/2], where H increases from 0 to ln 2, until
/// the interval stops shrinking (to the last bit of p). 0.98 ln 2, discrete SAC's default, asks
/// for the other action 41.7% of the time; 0.7 ln 2, CartPole-v1's (EnvTrainOptions), 18.9%.
/// Throws std::invalid_argument for a target outside [0, ln 2].
double TwoActionMinorityProbability(double target_entropy);

}  // namespace rl
