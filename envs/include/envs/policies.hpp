#pragma once
// Exploration policies for collecting identification data (the paper's "random or pseudo-random
// policy", Section 3), shared by `sindy record`, the validation protocol and the RL driver.

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>

#include "envs/env.hpp"

namespace envs {

struct ExplorationOptions {
  /// random: uniform over the action space (Gymnasium's Box/Discrete sample, float32 actions);
  /// alternating: the paper's CartPole exploration, the two extreme actions on alternate steps
  ///   with a random action with probability `explore`;
  /// zero: no action (continuous actions only);
  /// sine: amplitude·sin(2πk/period) (the sign picks the action for a discrete space);
  /// balance: noisy proportional-derivative pushes toward the pole's lean, lean = θ + 0.2 θ̇, with
  ///   noise of half the action range (cart-pole envs: keeps the pole up for longer than open-loop
  ///   pushes while every action level stays excited).
  std::string kind = "random";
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
};

}  // namespace envs
