#include "envs/cartpole.hpp"

#include <cassert>
#include <cmath>
#include <limits>

#include "internal.hpp"

namespace envs {

namespace {

using P = CartPoleParams;
constexpr double kInf = std::numeric_limits<double>::infinity();

EnvSpec MakeSpec() {
  using internal::Vec;
  // Gymnasium's observation box (float32): twice the termination thresholds.
  const double x_bound = RoundToFloat32(P::kXThreshold * 2);
  const double theta_bound = RoundToFloat32(P::kThetaThreshold * 2);
  const Eigen::VectorXd high = Vec({x_bound, kInf, theta_bound, kInf});
  return EnvSpec{
      .id = "CartPole-v1",
      .alias = "cartpole",
      .dt = P::kTau,
      .max_episode_steps = 500,
      .reward_threshold = 475.0,
      .state_names = {"x", "x_dot", "theta", "theta_dot"},
      .state_low = -high,
      .state_high = high,
      .action_space = {.type = ActionType::kDiscrete,
                       .num_choices = 2,
                       .low = Vec({0.0}),
                       .high = Vec({1.0})},
      .control_name = "force",
      .control_unit = "N",
      .control_limit = P::kForceMag,
      .observation_names = {"x", "x_dot", "theta", "theta_dot"},
      .observation_low = -high,
      .observation_high = high,
      .float32_observation = true,
      .effects = {Effect::kViscous, Effect::kCoulomb, Effect::kDrag, Effect::kSaturation,
                  Effect::kBias},
      .effects_act_on = "the cart track, in N (v = x_dot)",
  };
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// CartPoleTask

const EnvSpec& CartPoleTask::spec() const {
  static const EnvSpec spec = MakeSpec();
  return spec;
}

void CartPoleTask::ActionToControl(const Eigen::Ref<const Eigen::VectorXd>& action,
                                   Eigen::Ref<Eigen::VectorXd> control) const {
  assert(action.size() == 1 && control.size() == 1);
  control[0] = action[0] == 1.0 ? P::kForceMag : -P::kForceMag;
}

double CartPoleTask::Reward(const Eigen::Ref<const Eigen::VectorXd>& /*state*/,
                            const Eigen::Ref<const Eigen::VectorXd>& /*action*/,
                            const Eigen::Ref<const Eigen::VectorXd>& /*next_state*/) const {
  return 1.0;
}

bool CartPoleTask::Terminated(const Eigen::Ref<const Eigen::VectorXd>& state) const {
  assert(state.size() == 4);
  const double x = state[0];
  const double theta = state[2];
  return x < -P::kXThreshold || x > P::kXThreshold || theta < -P::kThetaThreshold ||
         theta > P::kThetaThreshold;
}

void CartPoleTask::Observe(const Eigen::Ref<const Eigen::VectorXd>& state,
                           Eigen::Ref<Eigen::VectorXd> observation) const {
  assert(state.size() == 4 && observation.size() == 4);
  for (int i = 0; i < 4; ++i) observation[i] = RoundToFloat32(state[i]);
}

void CartPoleTask::SampleInitialState(std::mt19937_64& rng,
                                      Eigen::Ref<Eigen::VectorXd> state) const {
  assert(state.size() == 4);
  for (int i = 0; i < 4; ++i) state[i] = internal::Uniform(rng, -P::kResetBound, P::kResetBound);
}

void CartPoleTask::ApplyStateLimits(Eigen::Ref<Eigen::VectorXd> /*state*/) const {}

const Task& internal::CartPoleTaskInstance() {
  static const CartPoleTask task;
  return task;
}

// ---------------------------------------------------------------------------------------------
// CartPole

CartPole::CartPole(const Effects& effects) : Env(internal::CartPoleTaskInstance(), effects) {}

StepResult CartPole::Dynamics(const Effects& effects,
                              const Eigen::Ref<const Eigen::VectorXd>& state, double force,
                              Eigen::Ref<Eigen::VectorXd> next) {
  assert(state.size() == 4 && next.size() == 4);
  const double x = state[0];
  const double x_dot = state[1];
  const double theta = state[2];
  const double theta_dot = state[3];
  // Hidden effects replace the nominal push by the force the cart actually feels.
  const double f =
      effects.any() ? internal::EffectiveControl(effects, force, P::kForceMag, x_dot) : force;

  // Gymnasium's expressions in its evaluation order (left to right, no fused multiply-add).
  const double costheta = std::cos(theta);
  const double sintheta = std::sin(theta);
  const double temp = (f + P::kPoleMassLength * (theta_dot * theta_dot) * sintheta) / P::kTotalMass;
  const double thetaacc =
      (P::kGravity * sintheta - costheta * temp) /
      (P::kLength * (4.0 / 3.0 - P::kMassPole * (costheta * costheta) / P::kTotalMass));
  const double xacc = temp - P::kPoleMassLength * thetaacc * costheta / P::kTotalMass;

  // Explicit Euler: the positions move with the old velocities.
  next[0] = x + P::kTau * x_dot;
  next[1] = x_dot + P::kTau * xacc;
  next[2] = theta + P::kTau * theta_dot;
  next[3] = theta_dot + P::kTau * thetaacc;

  StepResult result;
  result.reward = 1.0;
  result.terminated = internal::CartPoleTaskInstance().Terminated(next);
  return result;
}

void CartPole::StartEpisode(const Eigen::Ref<const Eigen::VectorXd>& /*state*/) {}

StepResult CartPole::Advance(const Eigen::Ref<const Eigen::VectorXd>& action,
                             Eigen::VectorXd& state) {
  const double force = action[0] == 1.0 ? P::kForceMag : -P::kForceMag;
  return Dynamics(effects(), state, force, state);
}

StepResult CartPole::Simulate(const Eigen::Ref<const Eigen::VectorXd>& state,
                              const Eigen::Ref<const Eigen::VectorXd>& action,
                              Eigen::Ref<Eigen::VectorXd> next_state) {
  const double force = action[0] == 1.0 ? P::kForceMag : -P::kForceMag;
  return Dynamics(effects(), state, force, next_state);
}

}  // namespace envs
