#pragma once
// MountainCarContinuous-v0 (Gymnasium 1.0.0, classic_control/continuous_mountain_car.py; Moore
// 1990): drive an under-powered car up the right hill.
//
// State s = (position, velocity), dimensionless, time counted in steps. With the force
// F = clip(float32(a), -1, 1):
//   velocity' = clip(velocity + (F * 0.0015 - 0.0025 cos(3 position)), -0.07, 0.07)
//   position' = clip(position + velocity', -1.2, 0.6);  at the left wall (position' == -1.2) a
//   negative velocity' becomes 0 (an inelastic collision)
//   terminated = position' >= 0.45 and velocity' >= 0, tested on these double values
//   state = float32(position', velocity')                     (the stored state)
// Reward (100 if terminated else 0) - 0.1 a^2 with the unclipped float32 action a; truncated at
// 999 steps. Observation = the float32 state. Reset: position ~ U(-0.6, -0.4), velocity = 0,
// kept in double until the first step.
//
// Hidden effects act on the car in the units of F (so they enter the velocity equation times
// 0.0015): viscous, coulomb (rolling resistance), drag, deadzone, saturation, bias.

#include <Eigen/Core>

#include "envs/env.hpp"

namespace envs {

/// MountainCarContinuous-v0's constants.
struct MountainCarParams {
  static constexpr double kMinAction = -1.0;
  static constexpr double kMaxAction = 1.0;
  static constexpr double kMinPosition = -1.2;
  static constexpr double kMaxPosition = 0.6;
  static constexpr double kMaxSpeed = 0.07;
  static constexpr double kGoalPosition = 0.45;
  static constexpr double kGoalVelocity = 0.0;
  static constexpr double kPower = 0.0015;
  /// The hill's slope coefficient: velocity' gets -0.0025 cos(3 position).
  static constexpr double kHill = 0.0025;
  static constexpr double kResetLow = -0.6;
  static constexpr double kResetHigh = -0.4;
};

/// MountainCarContinuous-v0's model-based functions (see env.hpp).
class MountainCarTask final : public Task {
 public:
  const EnvSpec& spec() const override;
  void ActionToControl(const Eigen::Ref<const Eigen::VectorXd>& action,
                       Eigen::Ref<Eigen::VectorXd> control) const override;
  /// (100 if Terminated(next_state) else 0) - 0.1 float32(a)^2. On a stored (float32) next
  /// state the goal test can differ from the env's, which tests the double values, within one
  /// float32 rounding of the goal.
  double Reward(const Eigen::Ref<const Eigen::VectorXd>& state,
                const Eigen::Ref<const Eigen::VectorXd>& action,
                const Eigen::Ref<const Eigen::VectorXd>& next_state) const override;
  /// position >= 0.45 and velocity >= 0.
  bool Terminated(const Eigen::Ref<const Eigen::VectorXd>& state) const override;
  /// float32(state).
  void Observe(const Eigen::Ref<const Eigen::VectorXd>& state,
               Eigen::Ref<Eigen::VectorXd> observation) const override;
  void SampleInitialState(std::mt19937_64& rng, Eigen::Ref<Eigen::VectorXd> state) const override;
  /// Clips velocity to ±0.07 and position to [-1.2, 0.6]; zeroes a negative velocity at the
  /// left wall. (No float32 rounding: a model's state stays in double.)
  void ApplyStateLimits(Eigen::Ref<Eigen::VectorXd> state) const override;
  /// velocity' = velocity + 0.0015 force - 0.0025 cos(3*position), position' = position +
  /// velocity + 0.0015 force - 0.0025 cos(3*position), plus 0.0015 times each effect term.
  std::vector<TrueTerm> TrueModel(const Effects& effects = {}) const override;
};

/// The MountainCarContinuous-v0 env.
class MountainCar final : public Env {
 public:
  /// Throws std::invalid_argument for out-of-range effects.
  explicit MountainCar(const Effects& effects = {});

  /// One step as a pure function: `next` (float32-stored) from `state` under the float32 action
  /// `action` (unclipped: the reward uses it), with `effects`. `next` may alias `state`.
  static StepResult Dynamics(const Effects& effects, const Eigen::Ref<const Eigen::VectorXd>& state,
                             double action, Eigen::Ref<Eigen::VectorXd> next);

 private:
  void StartEpisode(const Eigen::Ref<const Eigen::VectorXd>& state) override;
  StepResult Advance(const Eigen::Ref<const Eigen::VectorXd>& action,
                     Eigen::VectorXd& state) override;
  StepResult Simulate(const Eigen::Ref<const Eigen::VectorXd>& state,
                      const Eigen::Ref<const Eigen::VectorXd>& action,
                      Eigen::Ref<Eigen::VectorXd> next_state) override;
};

}  // namespace envs
