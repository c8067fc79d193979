#include "envs/env.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "envs/cartpole.hpp"
#include "envs/inverted_pendulum.hpp"
#include "envs/mountain_car.hpp"
#include "envs/pendulum.hpp"
#include "internal.hpp"

namespace envs {

double RoundToFloat32(double value) {
  // Halfway between FLT_MAX and 2^128: from here on the cast rounds to infinity. Converting such
  // a value with static_cast would be undefined behaviour, so it is handled here.
  constexpr double kOverflow = 0x1.ffffffp127;
  if (std::abs(value) >= kOverflow)
    return std::copysign(std::numeric_limits<double>::infinity(), value);
  return static_cast<double>(static_cast<float>(value));
}

const char* ToString(ActionType type) {
  switch (type) {
    case ActionType::kDiscrete:
      return "discrete";
    case ActionType::kBox:
      return "box";
  }
  return "?";
}

std::ostream& operator<<(std::ostream& os, ActionType type) { return os << ToString(type); }

const char* ToString(StepStatus status) {
  switch (status) {
    case StepStatus::kOk:
      return "ok";
    case StepStatus::kDiverged:
      return "diverged";
  }
  return "?";
}

std::ostream& operator<<(std::ostream& os, StepStatus status) { return os << ToString(status); }

bool EnvSpec::Supports(Effect effect) const {
  return std::find(effects.begin(), effects.end(), effect) != effects.end();
}

// ---------------------------------------------------------------------------------------------
// Task

void Task::CheckAction(const Eigen::Ref<const Eigen::VectorXd>& action) const {
  const EnvSpec& s = spec();
  const ActionSpace& space = s.action_space;
  if (action.size() != space.dim()) {
    std::ostringstream message;
    message << s.id << ": the action has " << action.size() << " components; expected "
            << space.dim();
    throw std::invalid_argument(message.str());
  }
  for (Eigen::Index i = 0; i < action.size(); ++i) {
    if (!std::isfinite(action[i])) {
      std::ostringstream message;
      message << s.id << ": action[" << i << "] = " << action[i] << "; must be finite";
      throw std::invalid_argument(message.str());
    }
  }
  if (space.type == ActionType::kDiscrete) {
    const double a = action[0];
    if (a != std::floor(a) || a < 0.0 || a >= space.num_choices) {
      std::ostringstream message;
      message << s.id << ": action " << a << " is not one of 0.." << space.num_choices - 1
              << " (Discrete(" << space.num_choices << "))";
      throw std::invalid_argument(message.str());
    }
  }
}

void Task::CheckState(const Eigen::Ref<const Eigen::VectorXd>& state, std::string_view what) const {
  const EnvSpec& s = spec();
  if (state.size() != s.state_dim()) {
    std::ostringstream message;
    message << s.id << ": " << what << " has " << state.size() << " values; expected "
            << s.state_dim() << " (";
    for (std::size_t i = 0; i < s.state_names.size(); ++i) {
      message << (i ? ", " : "") << s.state_names[i];
    }
    message << ")";
    throw std::invalid_argument(message.str());
  }
  for (Eigen::Index i = 0; i < state.size(); ++i) {
    if (!std::isfinite(state[i])) {
      std::ostringstream message;
      message << s.id << ": " << what << " " << s.state_names[i] << " = " << state[i]
              << "; must be finite";
      throw std::invalid_argument(message.str());
    }
  }
}

bool EnvSpec::AtStateLimit(const Eigen::Ref<const Eigen::VectorXd>& state) const {
  for (int i = 0; i < state_dim(); ++i) {
    for (const double bound : {state_low[i], state_high[i]}) {
      if (!std::isfinite(bound)) continue;
      if (std::abs(state[i] - bound) <= 1e-6 * std::max(1.0, std::abs(bound))) return true;
    }
    if ((std::isfinite(state_low[i]) && state[i] < state_low[i]) ||
        (std::isfinite(state_high[i]) && state[i] > state_high[i])) {
      return true;
    }
  }
  return false;
}

std::vector<TrueTerm> Task::TrueModel(const Effects& /*effects*/) const { return {}; }

Eigen::VectorXd Task::Control(const Eigen::Ref<const Eigen::VectorXd>& action) const {
  Eigen::VectorXd control(1);
  ActionToControl(action, control);
  return control;
}

bool Task::ObservationTerminated(const Eigen::Ref<const Eigen::VectorXd>& observation) const {
  const EnvSpec& env = spec();
  if (observation.size() != env.observation_dim()) {
    throw std::invalid_argument(env.id + ": observation has " + std::to_string(observation.size()) +
                                " entries; expected " + std::to_string(env.observation_dim()));
  }
  if (env.observation_dim() != env.state_dim()) return TerminatedObservation(observation);
  return Terminated(observation);
}

bool Task::TerminatedObservation(const Eigen::Ref<const Eigen::VectorXd>& /*observation*/) const {
  throw std::logic_error(spec().id + ": the observation is not the state; the env must override "
                         "Task::TerminatedObservation");
}

Eigen::VectorXd Task::Observation(const Eigen::Ref<const Eigen::VectorXd>& state) const {
  Eigen::VectorXd observation(spec().observation_dim());
  Observe(state, observation);
  return observation;
}

// ---------------------------------------------------------------------------------------------
// Env

namespace {

std::string EffectNames(const std::vector<Effect>& effects) {
  std::string list;
  for (const Effect effect : effects) {
    if (!list.empty()) list += ", ";
    list += ToString(effect);
  }
  return list;
}

}  // namespace

Env::Env(const Task& task, const Effects& effects)
    : task_(&task), effects_(effects), max_episode_steps_(task.spec().max_episode_steps) {
  const EnvSpec& s = task.spec();
  for (const Effect effect : effects.active()) {
    if (!s.Supports(effect)) {
      std::ostringstream message;
      message << s.id << " does not support the effect '" << ToString(effect)
              << "'; its effects are " << EffectNames(s.effects) << " (acting on "
              << s.effects_act_on << ")";
      throw std::invalid_argument(message.str());
    }
  }
  effects.Validate();
  if (effects.saturation >= s.control_limit) {
    std::ostringstream message;
    message << "Effects::saturation = " << effects.saturation << "; must be < " << s.control_limit
            << " " << s.control_unit << ", the actuator limit of " << s.id;
    throw std::invalid_argument(message.str());
  }
}

Env::~Env() = default;

void Env::Reset(std::uint64_t seed) {
  rng_.seed(seed);
  Reset();
}

void Env::Reset() {
  Eigen::VectorXd initial(spec().state_dim());
  task_->SampleInitialState(rng_, initial);
  state_ = initial;
  StartEpisode(state_);
  elapsed_steps_ = 0;
  started_ = true;
  terminated_ = false;
  last_message_.clear();
}

void Env::ResetToState(const Eigen::Ref<const Eigen::VectorXd>& state) {
  task_->CheckState(state, "the initial state");
  state_ = state;
  StartEpisode(state_);
  elapsed_steps_ = 0;
  started_ = true;
  terminated_ = false;
  last_message_.clear();
}

StepResult Env::Step(const Eigen::Ref<const Eigen::VectorXd>& action) {
  if (!started_) {
    throw std::logic_error(spec().id + ": Step before the first Reset");
  }
  if (terminated_) {
    std::ostringstream message;
    message << spec().id << ": Step after the episode terminated (at step " << elapsed_steps_
            << "); call Reset first";
    throw std::logic_error(message.str());
  }
  task_->CheckAction(action);
  last_message_.clear();
  StepResult result = Advance(action, state_);
  ++elapsed_steps_;
  result.truncated = elapsed_steps_ >= max_episode_steps_;
  terminated_ = result.terminated;
  return result;
}

StepResult Env::Step(const Eigen::Ref<const Eigen::VectorXd>& action,
                     Eigen::Ref<Eigen::VectorXd> observation) {
  if (observation.size() != spec().observation_dim()) {
    std::ostringstream message;
    message << spec().id << ": the observation output has " << observation.size()
            << " entries; expected " << spec().observation_dim();
    throw std::invalid_argument(message.str());
  }
  const StepResult result = Step(action);
  task_->Observe(state_, observation);
  return result;
}

StepResult Env::TrueStep(const Eigen::Ref<const Eigen::VectorXd>& state,
                         const Eigen::Ref<const Eigen::VectorXd>& action,
                         Eigen::Ref<Eigen::VectorXd> next_state) {
  task_->CheckState(state, "the state");
  task_->CheckAction(action);
  if (next_state.size() != spec().state_dim()) {
    std::ostringstream message;
    message << spec().id << ": the next-state output has " << next_state.size()
            << " entries; expected " << spec().state_dim();
    throw std::invalid_argument(message.str());
  }
  StepResult result = Simulate(state, action, next_state);
  result.truncated = false;
  return result;
}

Eigen::VectorXd Env::observation() const { return task_->Observation(state_); }

void Env::Observe(Eigen::Ref<Eigen::VectorXd> observation) const {
  task_->Observe(state_, observation);
}

void Env::set_max_episode_steps(int steps) {
  if (steps < 1) {
    std::ostringstream message;
    message << spec().id << ": max_episode_steps = " << steps << "; must be >= 1";
    throw std::invalid_argument(message.str());
  }
  max_episode_steps_ = steps;
}

// ---------------------------------------------------------------------------------------------
// Registry

namespace {

const std::vector<const Task*>& AllTasks() {
  static const std::vector<const Task*> tasks = {
      &internal::CartPoleTaskInstance(), &internal::PendulumTaskInstance(),
      &internal::MountainCarTaskInstance(), &internal::InvertedPendulumTaskInstance()};
  return tasks;
}

std::string Lower(std::string_view text) {
  std::string lower(text);
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return lower;
}

const Task& FindTask(std::string_view name) {
  const std::string lower = Lower(name);
  for (const Task* task : AllTasks()) {
    if (lower == Lower(task->spec().id) || lower == task->spec().alias) return *task;
  }
  std::ostringstream message;
  message << "unknown env '" << name << "'; the envs are ";
  bool first = true;
  for (const Task* task : AllTasks()) {
    message << (first ? "" : ", ") << task->spec().id << " (" << task->spec().alias << ")";
    first = false;
  }
  throw std::invalid_argument(message.str());
}

}  // namespace

const std::vector<std::string>& EnvIds() {
  static const std::vector<std::string> ids = [] {
    std::vector<std::string> result;
    for (const Task* task : AllTasks()) result.push_back(task->spec().id);
    return result;
  }();
  return ids;
}

std::string ResolveEnvId(std::string_view name) { return FindTask(name).spec().id; }

const Task& GetTask(std::string_view name) { return FindTask(name); }

std::unique_ptr<Env> MakeEnv(std::string_view name, const Effects& effects) {
  const std::string id = ResolveEnvId(name);
  if (id == "CartPole-v1") return std::make_unique<CartPole>(effects);
  if (id == "Pendulum-v1") return std::make_unique<Pendulum>(effects);
  if (id == "MountainCarContinuous-v0") return std::make_unique<MountainCar>(effects);
  return std::make_unique<InvertedPendulum>(effects);
}

}  // namespace envs
