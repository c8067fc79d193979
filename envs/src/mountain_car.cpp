#include "envs/mountain_car.hpp"

#include <cassert>
#include <cmath>
#include <string>
#include <utility>

#include "internal.hpp"

namespace envs {

namespace {

using P = MountainCarParams;

EnvSpec MakeSpec() {
  using internal::Vec;
  return EnvSpec{
      .id = "MountainCarContinuous-v0",
      .alias = "mountaincar",
      .dt = 1.0,  // no physical time step: t counts steps
      .max_episode_steps = 999,
      .reward_threshold = 90.0,
      .state_names = {"position", "velocity"},
      .state_low = Vec({P::kMinPosition, -P::kMaxSpeed}),
      .state_high = Vec({P::kMaxPosition, P::kMaxSpeed}),
      .action_space = {.type = ActionType::kBox,
                       .num_choices = 0,
                       .low = Vec({P::kMinAction}),
                       .high = Vec({P::kMaxAction})},
      .control_name = "force",
      .control_unit = "1",  // dimensionless: velocity' gains 0.0015 * force
      .control_limit = P::kMaxAction,
      .observation_names = {"position", "velocity"},
      .observation_low = Vec({RoundToFloat32(P::kMinPosition), RoundToFloat32(-P::kMaxSpeed)}),
      .observation_high = Vec({RoundToFloat32(P::kMaxPosition), RoundToFloat32(P::kMaxSpeed)}),
      .float32_observation = true,
      .effects = {Effect::kViscous, Effect::kCoulomb, Effect::kDrag, Effect::kDeadzone,
                  Effect::kSaturation, Effect::kBias},
      .effects_act_on = "the car, in force units (v = velocity)",
  };
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// MountainCarTask

const EnvSpec& MountainCarTask::spec() const {
  static const EnvSpec spec = MakeSpec();
  return spec;
}

void MountainCarTask::ActionToControl(const Eigen::Ref<const Eigen::VectorXd>& action,
                                      Eigen::Ref<Eigen::VectorXd> control) const {
  assert(action.size() == 1 && control.size() == 1);
  control[0] = internal::Clip(RoundToFloat32(action[0]), P::kMinAction, P::kMaxAction);
}

double MountainCarTask::Reward(const Eigen::Ref<const Eigen::VectorXd>& /*state*/,
                               const Eigen::Ref<const Eigen::VectorXd>& action,
                               const Eigen::Ref<const Eigen::VectorXd>& next_state) const {
  assert(action.size() == 1);
  const double a = RoundToFloat32(action[0]);
  return (Terminated(next_state) ? 100.0 : 0.0) - a * a * 0.1;
}

bool MountainCarTask::Terminated(const Eigen::Ref<const Eigen::VectorXd>& state) const {
  assert(state.size() == 2);
  return state[0] >= P::kGoalPosition && state[1] >= P::kGoalVelocity;
}

void MountainCarTask::Observe(const Eigen::Ref<const Eigen::VectorXd>& state,
                              Eigen::Ref<Eigen::VectorXd> observation) const {
  assert(state.size() == 2 && observation.size() == 2);
  observation[0] = RoundToFloat32(state[0]);
  observation[1] = RoundToFloat32(state[1]);
}

void MountainCarTask::SampleInitialState(std::mt19937_64& rng,
                                         Eigen::Ref<Eigen::VectorXd> state) const {
  assert(state.size() == 2);
  state[0] = internal::Uniform(rng, P::kResetLow, P::kResetHigh);
  state[1] = 0.0;
}

void MountainCarTask::ApplyStateLimits(Eigen::Ref<Eigen::VectorXd> state) const {
  assert(state.size() == 2);
  state[1] = internal::Clip(state[1], -P::kMaxSpeed, P::kMaxSpeed);
  state[0] = internal::Clip(state[0], P::kMinPosition, P::kMaxPosition);
  if (state[0] == P::kMinPosition && state[1] < 0.0) state[1] = 0.0;
}

std::vector<TrueTerm> MountainCarTask::TrueModel(const Effects& effects) const {
  if (effects.deadzone != 0.0 || effects.saturation != 0.0) return {};
  // velocity' = velocity + power (force + effect force) - hill cos(3 position), and
  // position' = position + velocity'.
  const double power = P::kPower;
  std::vector<std::pair<std::string, double>> increment = {{"force", power},
                                                           {"cos(3*position)", -P::kHill}};
  if (effects.coulomb != 0.0) increment.push_back({"sign(velocity)", -power * effects.coulomb});
  if (effects.drag != 0.0) {
    increment.push_back({"velocity*abs(velocity)", -power * effects.drag});
  }
  if (effects.bias != 0.0) increment.push_back({"1", power * effects.bias});
  const double velocity_coefficient = 1.0 - power * effects.viscous;

  std::vector<TrueTerm> terms = {{"position", "position", 1.0},
                                 {"position", "velocity", velocity_coefficient}};
  for (const auto& [term, coefficient] : increment)
    terms.push_back({"position", term, coefficient});
  terms.push_back({"velocity", "velocity", velocity_coefficient});
  for (const auto& [term, coefficient] : increment)
    terms.push_back({"velocity", term, coefficient});
  return terms;
}

const Task& internal::MountainCarTaskInstance() {
  static const MountainCarTask task;
  return task;
}

// ---------------------------------------------------------------------------------------------
// MountainCar

MountainCar::MountainCar(const Effects& effects)
    : Env(internal::MountainCarTaskInstance(), effects) {}

StepResult MountainCar::Dynamics(const Effects& effects,
                                 const Eigen::Ref<const Eigen::VectorXd>& state, double action,
                                 Eigen::Ref<Eigen::VectorXd> next) {
  assert(state.size() == 2 && next.size() == 2);
  double position = state[0];
  double velocity = state[1];
  const double force = internal::Clip(action, P::kMinAction, P::kMaxAction);
  // Hidden effects change the force the car feels.
  const double f =
      effects.any() ? internal::EffectiveControl(effects, force, P::kMaxAction, velocity) : force;

  // Gymnasium's update in double precision; the right-hand side is grouped first.
  velocity += f * P::kPower - P::kHill * std::cos(3 * position);
  if (velocity > P::kMaxSpeed) velocity = P::kMaxSpeed;
  if (velocity < -P::kMaxSpeed) velocity = -P::kMaxSpeed;
  position += velocity;
  if (position > P::kMaxPosition) position = P::kMaxPosition;
  if (position < P::kMinPosition) position = P::kMinPosition;
  if (position == P::kMinPosition && velocity < 0) velocity = 0.0;  // the left wall

  // The goal test and the reward use the double values (reward: the unclipped action).
  StepResult result;
  result.terminated = position >= P::kGoalPosition && velocity >= P::kGoalVelocity;
  result.reward = (result.terminated ? 100.0 : 0.0) - action * action * 0.1;
  // The stored state is float32.
  next[0] = RoundToFloat32(position);
  next[1] = RoundToFloat32(velocity);
  return result;
}

void MountainCar::StartEpisode(const Eigen::Ref<const Eigen::VectorXd>& /*state*/) {}

StepResult MountainCar::Advance(const Eigen::Ref<const Eigen::VectorXd>& action,
                                Eigen::VectorXd& state) {
  return Dynamics(effects(), state, RoundToFloat32(action[0]), state);
}

StepResult MountainCar::Simulate(const Eigen::Ref<const Eigen::VectorXd>& state,
                                 const Eigen::Ref<const Eigen::VectorXd>& action,
                                 Eigen::Ref<Eigen::VectorXd> next_state) {
  return Dynamics(effects(), state, RoundToFloat32(action[0]), next_state);
}

}  // namespace envs
