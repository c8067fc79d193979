#pragma once
// Exploration policies for collecting identification data (the paper's "random or pseudo-random
// policy", Section 3), shared by `sindy record`, the validation protocol and the RL driver.

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>

#include "envs/env.hpp"

namespace envs {

/// Temporally correlated uniform draws (a Gaussian copula of an AR(1) process): per component,
/// ε_0 ~ N(0, 1) at Start, ε_k = ρ ε_{k−1} + √(1 − ρ²) ξ_k with ξ_k ~ N(0, 1), and the draw is
/// u_k = Φ(ε_k) ∈ (0, 1). Every u_k is uniform on (0, 1); the lag-1 correlation of u is
/// (6/π) asin(ρ/2), ε changes sign with probability arccos(ρ)/π per step, so u stays on one side
/// of 1/2 for π/arccos(ρ) steps on average (16 for ρ = 0.98, 7 for 0.9), and the correlation time
/// of ε is (1 + ρ)/(1 − ρ) steps (99 for 0.98). ρ = 0 gives independent draws.
class CorrelatedUniform {
 public:
  CorrelatedUniform() = default;  // no components
  /// Throws std::invalid_argument for dim < 1 or ρ outside [0, 1).
  CorrelatedUniform(int dim, double rho);
  void Start(std::mt19937_64& rng);
  /// The next draw: Φ(ε_0) right after Start, else the process advanced one step (before any
  /// Start, ε starts at 0).
  const Eigen::VectorXd& Next(std::mt19937_64& rng);
  /// ε of the last draw (standard normal at every step).
  const Eigen::VectorXd& epsilon() const { return epsilon_; }

 private:
  double rho_ = 0.0;
  bool fresh_ = false;
  Eigen::VectorXd epsilon_, unit_;
};

struct ExplorationOptions {
  /// random: uniform over the action space (Gymnasium's Box/Discrete sample, float32 actions);
  /// alternating: the paper's CartPole exploration, the two extreme actions on alternate steps
  ///   with a random action with probability `explore`;
  /// zero: no action (continuous actions only);
  /// sine: amplitude·sin(2πk/period) (the sign picks the action for a discrete space);
  /// balance: noisy proportional-derivative pushes toward the pole's lean, lean = θ + 0.2 θ̇, with
  ///   noise of half the action range (cart-pole envs: keeps the pole up for longer than open-loop
  ///   pushes while every action level stays excited);
  /// correlated: uniform actions correlated in time, low + (high − low)·u with u from
  ///   CorrelatedUniform(`correlation`) (MountainCar: pushes long enough to swing the car, so
  ///   that its data excite the hill term; for Discrete actions the index ⌊n u⌋).
  std::string kind = "random";
  /// correlated: ρ ∈ [0, 1).
  double correlation = 0.95;
  /// alternating: probability of a random action at each step; [0, 1].
  double explore = 0.1;
  /// sine: period [steps]; ≥ 1.
  int period = 50;
  /// sine: amplitude (action units); NaN means min(|low|, |high|) of each action component.
  double amplitude = std::numeric_limits<double>::quiet_NaN();
  /// Throws std::invalid_argument naming the field and the valid values.
  void Validate() const;
};

/// A seeded exploration policy. Its generator is its own, seeded from (seed, stream), so that the
/// env's reset draws and the policy's draws never share a sequence.
class ExplorationPolicy {
 public:
  /// Throws std::invalid_argument for an invalid option, `zero` on a discrete action space, or
  /// `balance` on an env without theta and theta_dot state variables.
  ExplorationPolicy(const EnvSpec& spec, const ExplorationOptions& options, std::uint64_t seed,
                    std::uint32_t stream);
  /// The action at step k of an episode, in `state` (used by `balance` only).
  void Act(int k, const Eigen::VectorXd& state, Eigen::Ref<Eigen::VectorXd> action);

 private:
  void Random(Eigen::Ref<Eigen::VectorXd> action);

  ExplorationOptions options_;
  ActionSpace space_;
  Eigen::VectorXd amplitude_;
  int theta_ = -1;
  int theta_dot_ = -1;
  std::mt19937_64 rng_;
  CorrelatedUniform correlated_;
};

}  // namespace envs
