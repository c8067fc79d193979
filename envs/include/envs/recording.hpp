#pragma once
// Rollouts of an env as a table of rows, the data of `sindy record` (docs/CLI.md), for C++ and
// Python users alike: Record(env, options) returns exactly the rows the command writes.
//
// Columns (RecordColumns): episode, step, t, the internal state (EnvSpec::state_names), action
// (action_0, action_1, ... for several components), reward, terminated, truncated, obs_0, obs_1,
// ..., and last the nominal control (EnvSpec::control_name, Task::ActionToControl), the input to
// fit against: a hidden effect changes the dynamics, never this column. Row k of an episode holds
// the state at step k (t = k·dt), the action applied in it, and the reward and flags (0/1) of that
// transition; the episode's last row holds the final state with action, reward, flags and control
// empty (NaN). `truncated` is 1 on the transition that reaches the episode's step count (a
// TimeLimit of RecordOptions::steps steps). So x[k+1] = f(x[k], u[k]) pairs consecutive rows of
// an episode.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "envs/effects.hpp"
#include "envs/env.hpp"
#include "envs/policies.hpp"

namespace envs {

/// The columns of a recording of the env `spec` (also printed by `sindy envs`).
std::vector<std::string> RecordColumns(const EnvSpec& spec);

/// What to record. Error messages name the fields by the `sindy record` options they come from.
struct RecordOptions {
  /// Steps per episode (the TimeLimit; an episode stops early when it terminates); >= 0, where 0
  /// means the env's max_episode_steps, or actions.size() when `actions` are given.
  int steps = 0;
  /// Number of episodes; >= 1.
  int episodes = 1;
  /// The first episode resets with Env::Reset(seed), later ones continue the env's generator (as
  /// Gymnasium's reset() does); the exploration policy has its own generator from the same seed.
  std::uint64_t seed = 0;
  /// The policy that picks the actions when `actions` is empty (also built, and so checked, when
  /// it is not).
  ExplorationOptions exploration;
  /// Every episode starts from this exact internal state (size state_dim, finite) instead of a
  /// reset draw.
  std::optional<Eigen::VectorXd> init_state;
  /// Actions to play instead of the policy (each of size action_dim, finite, a valid index for a
  /// Discrete space): every episode plays them from the first; steps <= actions.size().
  std::vector<Eigen::VectorXd> actions;
  /// Hidden effects of the env (validated against the env by MakeEnv).
  Effects effects;
  /// Throws std::invalid_argument for what is wrong whatever the env: steps < 0 ("--steps -1:
  /// must be >= 1, or 0 ..."), episodes < 1 ("--episodes 0: must be >= 1").
  void Validate() const;
};

/// One episode of a recording.
struct EpisodeSummary {
  /// Transitions taken (the episode has steps + 1 rows).
  int steps = 0;
  /// The sum of the rewards.
  double total_reward = 0.0;
  /// The flags of the last transition.
  bool terminated = false;
  bool truncated = false;
};

/// A recording: the table `sindy record` writes, and one summary per episode.
struct Recording {
  std::vector<std::string> columns;  // RecordColumns(spec)
  /// One row per sample (see the top of this header), NaN for an empty cell.
  Eigen::MatrixXd values;
  std::vector<EpisodeSummary> episodes;
};

/// Thrown by Record when the env's simulator diverges (StepStatus::kDiverged): "<id> diverged in
/// episode E at step K: <the simulator's message>".
struct DivergedError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Rolls out `env` (a Gymnasium id or alias) as `options` say. Before the first step it throws
/// std::invalid_argument, in this order, for invalid options (RecordOptions::Validate), an unknown
/// env ("unknown env 'foo'; the envs are ..."), bad effects (MakeEnv's message), an init_state of
/// the wrong size ("--init-state '0,0': 2 values; CartPole-v1's state has 4 (x, x_dot, theta,
/// theta_dot)") or not finite, a bad action ("--actions line 3: CartPole-v1: action 2 is not one
/// of 0..1 ..."), more steps than actions ("--steps 5: the actions hold 2 actions; ..."), and an
/// exploration policy that does not fit the env ("--policy zero needs a continuous action; ...");
/// std::runtime_error when InvertedPendulum's model file cannot be loaded. During the rollout it
/// throws DivergedError (a std::runtime_error) when the simulator diverges.
Recording Record(std::string_view env, const RecordOptions& options);

}  // namespace envs
