#pragma once
// Pendulum-v1 (Gymnasium 1.0.0, classic_control/pendulum.py): swing a uniform rod up and hold it.
//
// State s = (theta [rad], theta_dot [rad/s]); theta = 0 is upright and is not wrapped (it grows
// without bound). With the torque u = clip(float32(a), -2, 2) [N·m], g = 10, m = l = 1, dt = 0.05:
//   theta_dot' = clip(theta_dot + (3g/(2l) sin(theta) + 3/(m l^2) u) dt, -8, 8)
//   theta'     = theta + theta_dot' dt                   (semi-implicit Euler)
// Reward -(angle_normalize(theta)^2 + 0.1 theta_dot^2 + 0.001 u^2) on the pre-step state;
// never terminates; truncated at 200 steps. Observation float32 (cos theta, sin theta, theta_dot).
// Reset: theta ~ U(-pi, pi), theta_dot ~ U(-1, 1).
//
// Hidden effects act on the joint in torque units (N·m), i.e. they enter the velocity equation as
// 3/(m l^2) * tau * dt: viscous, coulomb, drag, deadzone, saturation, bias.

#include <Eigen/Core>

#include "envs/env.hpp"

namespace envs {

/// Pendulum-v1's constants, evaluated as Gymnasium evaluates them.
struct PendulumParams {
  static constexpr double kMaxSpeed = 8.0;   // [rad/s]
  static constexpr double kMaxTorque = 2.0;  // [N·m]
  static constexpr double kDt = 0.05;        // [s]
  static constexpr double kGravity = 10.0;   // [m/s^2]
  static constexpr double kMass = 1.0;       // [kg]
  static constexpr double kLength = 1.0;     // [m]
  /// 3g/(2l): the gravity coefficient of the uniform rod (I = m l^2 / 3 about the pivot).
  static constexpr double kGravityGain = 3 * kGravity / (2 * kLength);
  /// 3/(m l^2): the torque coefficient.
  static constexpr double kTorqueGain = 3.0 / (kMass * (kLength * kLength));
};

/// Gymnasium's angle_normalize: ((x + pi) mod 2pi) - pi with numpy's remainder (the result
/// takes the divisor's sign), in [-pi, pi).
double AngleNormalize(double x);

/// Pendulum-v1's model-based functions (see env.hpp).
class PendulumTask final : public Task {
 public:
  const EnvSpec& spec() const override;
  void ActionToControl(const Eigen::Ref<const Eigen::VectorXd>& action,
                       Eigen::Ref<Eigen::VectorXd> control) const override;
  /// -(angle_normalize(theta)^2 + 0.1 theta_dot^2 + 0.001 u^2) of the pre-step `state` and the
  /// clipped torque u; `next_state` is not used.
  double Reward(const Eigen::Ref<const Eigen::VectorXd>& state,
                const Eigen::Ref<const Eigen::VectorXd>& action,
                const Eigen::Ref<const Eigen::VectorXd>& next_state) const override;
  /// Always false.
  bool Terminated(const Eigen::Ref<const Eigen::VectorXd>& state) const override;
  void Observe(const Eigen::Ref<const Eigen::VectorXd>& state,
               Eigen::Ref<Eigen::VectorXd> observation) const override;
  void SampleInitialState(std::mt19937_64& rng, Eigen::Ref<Eigen::VectorXd> state) const override;
  /// Clips theta_dot to [-8, 8].
  void ApplyStateLimits(Eigen::Ref<Eigen::VectorXd> state) const override;
  /// theta_dot' = theta_dot + 0.75 sin(theta) + 0.15 torque, theta' = theta + 0.05 theta_dot +
  /// 0.0375 sin(theta) + 0.0075 torque, plus the effect terms (e.g. viscous b adds
  /// -0.15 b theta_dot and -0.0075 b theta_dot).
  std::vector<TrueTerm> TrueModel(const Effects& effects = {}) const override;

 protected:
  /// Never: the pendulum does not terminate.
  bool TerminatedObservation(const Eigen::Ref<const Eigen::VectorXd>& observation) const override;
};

/// The Pendulum-v1 env.
class Pendulum final : public Env {
 public:
  /// Throws std::invalid_argument for out-of-range effects.
  explicit Pendulum(const Effects& effects = {});

  /// One step as a pure function: `next` from `state` under the clipped torque `torque`
  /// (already float32-rounded and clipped: Task::ActionToControl), with `effects`. `next` may
  /// alias `state`. Returns the reward (on the pre-step state and `torque`) and terminated = false.
  static StepResult Dynamics(const Effects& effects, const Eigen::Ref<const Eigen::VectorXd>& state,
                             double torque, Eigen::Ref<Eigen::VectorXd> next);

 private:
  void StartEpisode(const Eigen::Ref<const Eigen::VectorXd>& state) override;
  StepResult Advance(const Eigen::Ref<const Eigen::VectorXd>& action,
                     Eigen::VectorXd& state) override;
  StepResult Simulate(const Eigen::Ref<const Eigen::VectorXd>& state,
                      const Eigen::Ref<const Eigen::VectorXd>& action,
                      Eigen::Ref<Eigen::VectorXd> next_state) override;
};

}  // namespace envs
