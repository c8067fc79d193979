#include "envs/pendulum.hpp"

#include <cassert>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "internal.hpp"

namespace envs {

namespace {

using P = PendulumParams;
constexpr double kPi = 3.141592653589793;  // numpy's np.pi
constexpr double kInf = std::numeric_limits<double>::infinity();

EnvSpec MakeSpec() {
  using internal::Vec;
  return EnvSpec{
      .id = "Pendulum-v1",
      .alias = "pendulum",
      .dt = P::kDt,
      .max_episode_steps = 200,
      .reward_threshold = std::nullopt,
      .state_names = {"theta", "theta_dot"},
      .state_low = Vec({-kInf, -P::kMaxSpeed}),
      .state_high = Vec({kInf, P::kMaxSpeed}),
      .action_space = {.type = ActionType::kBox,
                       .num_choices = 0,
                       .low = Vec({-P::kMaxTorque}),
                       .high = Vec({P::kMaxTorque})},
      .control_name = "torque",
      .control_unit = "N*m",
      .control_limit = P::kMaxTorque,
      .observation_names = {"cos(theta)", "sin(theta)", "theta_dot"},
      .observation_low = Vec({-1.0, -1.0, -P::kMaxSpeed}),
      .observation_high = Vec({1.0, 1.0, P::kMaxSpeed}),
      .float32_observation = true,
      .effects = {Effect::kViscous, Effect::kCoulomb, Effect::kDrag, Effect::kDeadzone,
                  Effect::kSaturation, Effect::kBias},
      .effects_act_on = "the pendulum joint, in N*m (v = theta_dot)",
  };
}

}  // namespace

double AngleNormalize(double x) {
  // numpy's remainder: fmod, then shifted into the divisor's sign.
  double r = std::fmod(x + kPi, 2 * kPi);
  if (r != 0.0 && r < 0.0) r += 2 * kPi;
  return r - kPi;
}

// ---------------------------------------------------------------------------------------------
// PendulumTask

const EnvSpec& PendulumTask::spec() const {
  static const EnvSpec spec = MakeSpec();
  return spec;
}

void PendulumTask::ActionToControl(const Eigen::Ref<const Eigen::VectorXd>& action,
                                   Eigen::Ref<Eigen::VectorXd> control) const {
  assert(action.size() == 1 && control.size() == 1);
  control[0] = internal::Clip(RoundToFloat32(action[0]), -P::kMaxTorque, P::kMaxTorque);
}

double PendulumTask::Reward(const Eigen::Ref<const Eigen::VectorXd>& state,
                            const Eigen::Ref<const Eigen::VectorXd>& action,
                            const Eigen::Ref<const Eigen::VectorXd>& /*next_state*/) const {
  assert(state.size() == 2 && action.size() == 1);
  const double u = internal::Clip(RoundToFloat32(action[0]), -P::kMaxTorque, P::kMaxTorque);
  const double angle = AngleNormalize(state[0]);
  const double theta_dot = state[1];
  return -(angle * angle + 0.1 * (theta_dot * theta_dot) + 0.001 * (u * u));
}

bool PendulumTask::Terminated(const Eigen::Ref<const Eigen::VectorXd>& /*state*/) const {
  return false;
}

bool PendulumTask::TerminatedObservation(
    const Eigen::Ref<const Eigen::VectorXd>& /*observation*/) const {
  return false;
}

void PendulumTask::Observe(const Eigen::Ref<const Eigen::VectorXd>& state,
                           Eigen::Ref<Eigen::VectorXd> observation) const {
  assert(state.size() == 2 && observation.size() == 3);
  observation[0] = RoundToFloat32(std::cos(state[0]));
  observation[1] = RoundToFloat32(std::sin(state[0]));
  observation[2] = RoundToFloat32(state[1]);
}

void PendulumTask::SampleInitialState(std::mt19937_64& rng,
                                      Eigen::Ref<Eigen::VectorXd> state) const {
  assert(state.size() == 2);
  state[0] = internal::Uniform(rng, -kPi, kPi);
  state[1] = internal::Uniform(rng, -1.0, 1.0);
}

void PendulumTask::ApplyStateLimits(Eigen::Ref<Eigen::VectorXd> state) const {
  assert(state.size() == 2);
  state[1] = internal::Clip(state[1], -P::kMaxSpeed, P::kMaxSpeed);
}

std::vector<TrueTerm> PendulumTask::TrueModel(const Effects& effects) const {
  if (effects.deadzone != 0.0 || effects.saturation != 0.0) return {};
  // theta_dot' = theta_dot + dt (kg sin(theta) + kt tau) with the joint torque
  // tau = torque - viscous theta_dot - coulomb sign(theta_dot) - drag theta_dot |theta_dot| + bias,
  // and theta' = theta + dt theta_dot'.
  const double dt = P::kDt;
  const double kt = P::kTorqueGain;
  std::vector<std::pair<std::string, double>> velocity = {
      {"theta_dot", 1.0 - dt * kt * effects.viscous},
      {"sin(theta)", dt * P::kGravityGain},
      {"torque", dt * kt}};
  if (effects.coulomb != 0.0) velocity.push_back({"sign(theta_dot)", -dt * kt * effects.coulomb});
  if (effects.drag != 0.0) {
    velocity.push_back({"theta_dot*abs(theta_dot)", -dt * kt * effects.drag});
  }
  if (effects.bias != 0.0) velocity.push_back({"1", dt * kt * effects.bias});

  std::vector<TrueTerm> terms = {{"theta", "theta", 1.0}};
  for (const auto& [term, coefficient] : velocity)
    terms.push_back({"theta", term, dt * coefficient});
  for (const auto& [term, coefficient] : velocity)
    terms.push_back({"theta_dot", term, coefficient});
  return terms;
}

const Task& internal::PendulumTaskInstance() {
  static const PendulumTask task;
  return task;
}

// ---------------------------------------------------------------------------------------------
// Pendulum

Pendulum::Pendulum(const Effects& effects) : Env(internal::PendulumTaskInstance(), effects) {}

StepResult Pendulum::Dynamics(const Effects& effects,
                              const Eigen::Ref<const Eigen::VectorXd>& state, double torque,
                              Eigen::Ref<Eigen::VectorXd> next) {
  assert(state.size() == 2 && next.size() == 2);
  const double th = state[0];
  const double thdot = state[1];
  // The reward is on the pre-step state and the clipped nominal torque.
  const double angle = AngleNormalize(th);
  StepResult result;
  result.reward = -(angle * angle + 0.1 * (thdot * thdot) + 0.001 * (torque * torque));

  // Hidden effects change the torque the joint feels.
  const double u =
      effects.any() ? internal::EffectiveControl(effects, torque, P::kMaxTorque, thdot) : torque;
  // Semi-implicit Euler: velocity first (then clipped), the angle with the new velocity.
  double newthdot = thdot + (P::kGravityGain * std::sin(th) + P::kTorqueGain * u) * P::kDt;
  newthdot = internal::Clip(newthdot, -P::kMaxSpeed, P::kMaxSpeed);
  next[0] = th + newthdot * P::kDt;
  next[1] = newthdot;
  result.terminated = false;
  return result;
}

void Pendulum::StartEpisode(const Eigen::Ref<const Eigen::VectorXd>& /*state*/) {}

StepResult Pendulum::Advance(const Eigen::Ref<const Eigen::VectorXd>& action,
                             Eigen::VectorXd& state) {
  const double torque = internal::Clip(RoundToFloat32(action[0]), -P::kMaxTorque, P::kMaxTorque);
  return Dynamics(effects(), state, torque, state);
}

StepResult Pendulum::Simulate(const Eigen::Ref<const Eigen::VectorXd>& state,
                              const Eigen::Ref<const Eigen::VectorXd>& action,
                              Eigen::Ref<Eigen::VectorXd> next_state) {
  const double torque = internal::Clip(RoundToFloat32(action[0]), -P::kMaxTorque, P::kMaxTorque);
  return Dynamics(effects(), state, torque, next_state);
}

}  // namespace envs
