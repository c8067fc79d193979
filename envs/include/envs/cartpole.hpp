#pragma once
// CartPole-v1 (Gymnasium 1.0.0, classic_control/cartpole.py; Barto, Sutton & Anderson 1983, in the
// form of Florian 2005). A pole hinged on a cart that is pushed left or right with 10 N.
//
// State s = (x [m], x_dot [m/s], theta [rad], theta_dot [rad/s]); theta = 0 is upright.
// With F the force on the cart, M = m_cart + m_pole, l the half pole length:
//   temp      = (F + m_pole*l * theta_dot^2 * sin(theta)) / M
//   theta_acc = (g sin(theta) - cos(theta) temp) / (l (4/3 - m_pole cos(theta)^2 / M))
//   x_acc     = temp - m_pole*l * theta_acc * cos(theta) / M
// then explicit Euler with tau = 0.02 s (positions move with the old velocities).
// Reward +1 on every step, including the one that terminates; terminates when |x| > 2.4 or
// |theta| > 12 deg on the new state; truncated at 500 steps. Reset: each state ~ U(-0.05, 0.05).
//
// Hidden effects act on the cart track (force units, N): viscous, coulomb, drag, saturation of the
// 10 N push, bias. A dead zone does not apply: the push is bang-bang (use saturation).

#include <Eigen/Core>

#include "envs/env.hpp"

namespace envs {

/// CartPole-v1's constants, evaluated as Gymnasium evaluates them.
struct CartPoleParams {
  static constexpr double kGravity = 9.8;   // [m/s^2]
  static constexpr double kMassCart = 1.0;  // [kg]
  static constexpr double kMassPole = 0.1;  // [kg]
  static constexpr double kTotalMass = kMassPole + kMassCart;
  static constexpr double kLength = 0.5;  // half the pole length [m]
  static constexpr double kPoleMassLength = kMassPole * kLength;
  static constexpr double kForceMag = 10.0;                                    // [N]
  static constexpr double kTau = 0.02;                                         // [s]
  static constexpr double kThetaThreshold = 12 * 2 * 3.141592653589793 / 360;  // [rad]
  static constexpr double kXThreshold = 2.4;                                   // [m]
  static constexpr double kResetBound = 0.05;
};

/// CartPole-v1's model-based functions (see env.hpp).
class CartPoleTask final : public Task {
 public:
  const EnvSpec& spec() const override;
  void ActionToControl(const Eigen::Ref<const Eigen::VectorXd>& action,
                       Eigen::Ref<Eigen::VectorXd> control) const override;
  /// +1 for every transition.
  double Reward(const Eigen::Ref<const Eigen::VectorXd>& state,
                const Eigen::Ref<const Eigen::VectorXd>& action,
                const Eigen::Ref<const Eigen::VectorXd>& next_state) const override;
  bool Terminated(const Eigen::Ref<const Eigen::VectorXd>& state) const override;
  /// float32(state).
  void Observe(const Eigen::Ref<const Eigen::VectorXd>& state,
               Eigen::Ref<Eigen::VectorXd> observation) const override;
  void SampleInitialState(std::mt19937_64& rng, Eigen::Ref<Eigen::VectorXd> state) const override;
  /// No clip: does nothing.
  void ApplyStateLimits(Eigen::Ref<Eigen::VectorXd> state) const override;
};

/// The CartPole-v1 env.
class CartPole final : public Env {
 public:
  /// Throws std::invalid_argument for unsupported or out-of-range effects.
  explicit CartPole(const Effects& effects = {});

  /// One step of the true dynamics as a pure function: `next` from `state` under the nominal
  /// cart force `force` [N] (±10), with `effects`. `next` may alias `state`. Returns reward 1 and
  /// the termination of `next`.
  static StepResult Dynamics(const Effects& effects, const Eigen::Ref<const Eigen::VectorXd>& state,
                             double force, Eigen::Ref<Eigen::VectorXd> next);

 private:
  void StartEpisode(const Eigen::Ref<const Eigen::VectorXd>& state) override;
  StepResult Advance(const Eigen::Ref<const Eigen::VectorXd>& action,
                     Eigen::VectorXd& state) override;
  StepResult Simulate(const Eigen::Ref<const Eigen::VectorXd>& state,
                      const Eigen::Ref<const Eigen::VectorXd>& action,
                      Eigen::Ref<Eigen::VectorXd> next_state) override;
};

}  // namespace envs
