#pragma once
// The environment interface: the four tasks of the paper (Section 4) with the dynamics, rewards,
// terminations, resets and observations of Gymnasium 1.0.0 (docs/ENVS.md is the source of
// truth), plus the hidden-effect variants of effects.hpp.
//
// Two layers:
//  - Task: what a model-based agent knows without touching the real env: the reward
//    r(s, a, s'), the termination rule, the observation of a state, the state bounds, the reset
//    distribution and the action -> control mapping. A Task is stateless: its functions apply to
//    any state, for instance one predicted by a learned model.
//  - Env: an episode of the real env: reset (seeded or from an exact state), step, the internal
//    state. It also evaluates the true next state from any state (TrueStep) for validation.
//
// States, actions, controls and observations are Eigen vectors of doubles. A Discrete action is a
// 1-vector holding the index (CartPole: 0 pushes left, 1 pushes right). Continuous actions are
// rounded to float32 before they enter the dynamics, as in Gymnasium.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <ostream>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "envs/effects.hpp"

namespace envs {

/// `value` rounded to the nearest float32 (ties to even), returned as a double: numpy's float64 ->
/// float32 cast. Magnitudes that round beyond FLT_MAX give ±inf; NaN stays NaN.
double RoundToFloat32(double value);

/// Discrete(n) or Box(low, high).
enum class ActionType { kDiscrete, kBox };
const char* ToString(ActionType type);  // "discrete", "box"
std::ostream& operator<<(std::ostream& os, ActionType type);

/// The action space, as Gymnasium defines it.
struct ActionSpace {
  ActionType type = ActionType::kBox;
  /// Discrete only: the number of actions n; an action is a 1-vector holding 0, 1, ..., n-1.
  int num_choices = 0;
  /// Box: the bounds of each component (float32 values). Discrete: 0 and n-1.
  Eigen::VectorXd low;
  Eigen::VectorXd high;
  /// Length of an action vector (1 for Discrete).
  int dim() const { return static_cast<int>(low.size()); }
};

/// One term of a true discrete-time model x_i[k+1] = sum_j c_j * term_j(x[k], u[k]).
struct TrueTerm {
  /// The state variable on the left-hand side (a name from EnvSpec::state_names).
  std::string state;
  /// The term as an expression of the command-line grammar over the state names and
  /// EnvSpec::control_name, e.g. "sin(theta)", "cos(3*position)", "torque", "1".
  std::string term;
  /// Its coefficient.
  double coefficient = 0.0;
};

/// The static description of an env: what `sindy envs` prints.
struct EnvSpec {
  /// The Gymnasium id, e.g. "CartPole-v1", and the short alias, e.g. "cartpole".
  std::string id;
  std::string alias;
  /// Time between steps [s]. MountainCar has no physical time step: its dt is 1 (time in steps).
  double dt = 0.0;
  /// TimeLimit: truncated becomes true on the step that reaches this count.
  int max_episode_steps = 0;
  /// The registration's "solved" return, if any (Pendulum has none).
  std::optional<double> reward_threshold;
  /// Internal state variables in Gymnasium's order.
  std::vector<std::string> state_names;
  /// The box the internal state lives in: the clips and limits of the dynamics (±inf where there
  /// is none); CartPole, which has no clip, uses the bounds of its observation space.
  Eigen::VectorXd state_low;
  Eigen::VectorXd state_high;
  ActionSpace action_space;
  /// The control the dynamics sees (Task::ActionToControl): its name, unit and nominal limit
  /// u_max (|control| <= u_max without effects).
  std::string control_name;
  std::string control_unit;
  double control_limit = 0.0;
  /// A readable name for each observation component, e.g. "cos(theta)", and the observation
  /// space's bounds (±inf where unbounded).
  std::vector<std::string> observation_names;
  Eigen::VectorXd observation_low;
  Eigen::VectorXd observation_high;
  /// True when Gymnasium casts the observation to float32 (the classic envs), false for float64
  /// (InvertedPendulum).
  bool float32_observation = true;
  /// The hidden effects that make physical sense for this env, and what each acts on.
  std::vector<Effect> effects;
  std::string effects_act_on;

  int state_dim() const { return static_cast<int>(state_names.size()); }
  int observation_dim() const { return static_cast<int>(observation_names.size()); }
  int action_dim() const { return action_space.dim(); }
  bool Supports(Effect effect) const;
  /// True when `state` sits on (within 1e-6 relative, float32-stored states included) or beyond
  /// one of the finite bounds state_low / state_high: the transition into it met a clip or wall
  /// and left the smooth dynamics, so a fit should not use it.
  bool AtStateLimit(const Eigen::Ref<const Eigen::VectorXd>& state) const;
};

/// What a model-based agent knows about an env (see the top of this file). Stateless and
/// thread-safe. All vectors are checked by size in debug builds only (assert) except in
/// CheckAction / CheckState, which throw.
class Task {
 public:
  virtual ~Task() = default;
  virtual const EnvSpec& spec() const = 0;

  /// Throws std::invalid_argument "<id>: action ..." when `action` has the wrong size, a
  /// non-finite entry, or (Discrete) is not one of 0..n-1.
  void CheckAction(const Eigen::Ref<const Eigen::VectorXd>& action) const;
  /// Throws std::invalid_argument "<id>: <what> ..." when `state` has the wrong size or a
  /// non-finite entry.
  void CheckState(const Eigen::Ref<const Eigen::VectorXd>& state, std::string_view what) const;

  /// The nominal control the dynamics sees for `action` (no hidden effects): CartPole
  /// 0/1 -> -10/+10 N; Pendulum clip(float32(a), -2, 2) N·m; MountainCar clip(float32(a), -1, 1);
  /// InvertedPendulum 100 * clip(float32(a), -3, 3) N. `control` has size 1.
  virtual void ActionToControl(const Eigen::Ref<const Eigen::VectorXd>& action,
                               Eigen::Ref<Eigen::VectorXd> control) const = 0;
  /// The reward of the transition state --action--> next_state (Gymnasium's formula).
  virtual double Reward(const Eigen::Ref<const Eigen::VectorXd>& state,
                        const Eigen::Ref<const Eigen::VectorXd>& action,
                        const Eigen::Ref<const Eigen::VectorXd>& next_state) const = 0;
  /// The termination rule applied to a (new) state.
  virtual bool Terminated(const Eigen::Ref<const Eigen::VectorXd>& state) const = 0;
  /// The same rule on an observation, for agents that model observations (MBPO's termination
  /// functions). Where the observation is the state itself (CartPole, MountainCar,
  /// InvertedPendulum: observation_dim() == state_dim()), Terminated(observation); otherwise
  /// TerminatedObservation. Throws std::invalid_argument for an observation of the wrong size.
  bool ObservationTerminated(const Eigen::Ref<const Eigen::VectorXd>& observation) const;
  /// The observation of `state`, as Gymnasium returns it (float32 values where Gymnasium casts).
  virtual void Observe(const Eigen::Ref<const Eigen::VectorXd>& state,
                       Eigen::Ref<Eigen::VectorXd> observation) const = 0;
  /// Draws an initial state from Gymnasium's reset distribution.
  virtual void SampleInitialState(std::mt19937_64& rng,
                                  Eigen::Ref<Eigen::VectorXd> state) const = 0;
  /// Applies the env's clips and walls to a state predicted by a model (the dynamics' own clips:
  /// Pendulum's speed clip, MountainCar's speed and position clips and left wall,
  /// InvertedPendulum's joint ranges with the outward velocity zeroed, which approximates MuJoCo's
  /// soft limits; CartPole has none).
  virtual void ApplyStateLimits(Eigen::Ref<Eigen::VectorXd> state) const = 0;
  /// Whether ApplyStateLimits is what the env does (the classic envs' clips and walls) rather
  /// than an approximation (InvertedPendulum: MuJoCo's soft joint limits push back with an impulse
  /// that a clamp does not reproduce, so a predicted state at a limit is not to be trusted).
  virtual bool StateLimitsExact() const { return true; }
  /// The exact discrete-time model x[k+1] = sum c * term in the terms of the paper's libraries,
  /// valid away from the clips and walls, including the terms of the linear-in-magnitude hidden
  /// effects (viscous, coulomb, drag, bias). Empty when the env is not exactly representable
  /// (CartPole, InvertedPendulum) or when a dead zone or saturation is switched on.
  virtual std::vector<TrueTerm> TrueModel(const Effects& effects = {}) const;

  /// Allocating conveniences around ActionToControl and Observe.
  Eigen::VectorXd Control(const Eigen::Ref<const Eigen::VectorXd>& action) const;
  Eigen::VectorXd Observation(const Eigen::Ref<const Eigen::VectorXd>& state) const;

 protected:
  /// ObservationTerminated for an env whose observation is not its state, given an observation
  /// of the right size. The default throws std::logic_error (such an env must override it;
  /// Pendulum does: it never terminates).
  virtual bool TerminatedObservation(const Eigen::Ref<const Eigen::VectorXd>& observation) const;
};

/// Why a step ended the way it did.
enum class StepStatus {
  kOk,
  /// The simulator met a bad state (MuJoCo's bad qpos/qvel/qacc warning: it reset the state).
  /// The step reports terminated = true; Env::last_message() holds the simulator's text.
  kDiverged,
};
const char* ToString(StepStatus status);  // "ok", "diverged"
std::ostream& operator<<(std::ostream& os, StepStatus status);

/// The outcome of one step.
struct StepResult {
  double reward = 0.0;
  bool terminated = false;
  /// The TimeLimit: the episode reached max_episode_steps (may be true with terminated).
  bool truncated = false;
  StepStatus status = StepStatus::kOk;
};

/// An episode of a real env. Not thread-safe; one instance per thread.
class Env {
 public:
  virtual ~Env();
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  const Task& task() const { return *task_; }
  const EnvSpec& spec() const { return task_->spec(); }
  const Effects& effects() const { return effects_; }

  /// Seeds the env's generator with `seed` and starts an episode from a draw of the reset
  /// distribution (Gymnasium's reset(seed=seed)).
  void Reset(std::uint64_t seed);
  /// Starts an episode from the next draw of the generator (Gymnasium's reset() after a seeded
  /// one). Before any seeded reset the generator has std::mt19937_64's default seed.
  void Reset();
  /// Starts an episode from exactly `state`. Throws std::invalid_argument on a wrong size or a
  /// non-finite entry.
  void ResetToState(const Eigen::Ref<const Eigen::VectorXd>& state);

  /// Applies `action` for one step. Throws std::invalid_argument for a bad action (see
  /// Task::CheckAction) and std::logic_error when no episode has started or the episode has
  /// terminated (call Reset). Stepping on after truncation is allowed, as in Gymnasium; truncated
  /// stays true.
  StepResult Step(const Eigen::Ref<const Eigen::VectorXd>& action);
  /// The same, and writes the new observation into `observation` (size observation_dim): no
  /// allocation on the way.
  StepResult Step(const Eigen::Ref<const Eigen::VectorXd>& action,
                  Eigen::Ref<Eigen::VectorXd> observation);

  /// The true dynamics for validation: the next state from any `state` under `action`, with this
  /// env's effects, leaving the episode untouched. The result's truncated is always false.
  /// Throws std::invalid_argument on a bad state or action.
  StepResult TrueStep(const Eigen::Ref<const Eigen::VectorXd>& state,
                      const Eigen::Ref<const Eigen::VectorXd>& action,
                      Eigen::Ref<Eigen::VectorXd> next_state);

  /// The internal state (empty before the first reset).
  const Eigen::VectorXd& state() const { return state_; }
  Eigen::VectorXd observation() const;
  void Observe(Eigen::Ref<Eigen::VectorXd> observation) const;
  /// Steps taken in the current episode.
  int elapsed_steps() const { return elapsed_steps_; }
  /// True once a step of the current episode terminated.
  bool terminated() const { return terminated_; }
  /// The TimeLimit of this instance (default spec().max_episode_steps).
  int max_episode_steps() const { return max_episode_steps_; }
  /// Throws std::invalid_argument unless steps >= 1.
  void set_max_episode_steps(int steps);
  /// Text from the simulator about the last step (MuJoCo's warning on divergence), else empty.
  const std::string& last_message() const { return last_message_; }

 protected:
  /// Validates `effects` against task.spec(): a non-zero effect the env does not support, or an
  /// out-of-range magnitude, throws std::invalid_argument naming it and listing the valid ones.
  Env(const Task& task, const Effects& effects);
  void set_last_message(std::string message) { last_message_ = std::move(message); }

 private:
  /// Sets the simulator to `state` at the start of an episode (MuJoCo: reset, qpos/qvel, forward).
  virtual void StartEpisode(const Eigen::Ref<const Eigen::VectorXd>& state) = 0;
  /// Advances the episode's state by one step under a checked action; updates `state` in place
  /// and returns reward, terminated and status.
  virtual StepResult Advance(const Eigen::Ref<const Eigen::VectorXd>& action,
                             Eigen::VectorXd& state) = 0;
  /// TrueStep without the checks.
  virtual StepResult Simulate(const Eigen::Ref<const Eigen::VectorXd>& state,
                              const Eigen::Ref<const Eigen::VectorXd>& action,
                              Eigen::Ref<Eigen::VectorXd> next_state) = 0;

  const Task* task_;
  Effects effects_;
  Eigen::VectorXd state_;
  std::mt19937_64 rng_;
  int elapsed_steps_ = 0;
  int max_episode_steps_ = 0;
  bool started_ = false;
  bool terminated_ = false;
  std::string last_message_;
};

/// The Gymnasium ids of the four envs, in the paper's order of difficulty.
const std::vector<std::string>& EnvIds();
/// The Gymnasium id for an id or alias ("cartpole" -> "CartPole-v1"). Throws
/// std::invalid_argument "unknown env 'foo'; the envs are CartPole-v1 (cartpole), ...".
std::string ResolveEnvId(std::string_view name);
/// The Task of an env by id or alias (a process-wide stateless instance; no simulator is loaded).
/// Throws like ResolveEnvId.
const Task& GetTask(std::string_view name);
/// A new env by id or alias, with hidden effects. Throws std::invalid_argument for an unknown
/// name or bad effects; std::runtime_error when InvertedPendulum's model file cannot be loaded.
std::unique_ptr<Env> MakeEnv(std::string_view name, const Effects& effects = {});

}  // namespace envs
