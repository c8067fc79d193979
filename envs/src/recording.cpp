#include "envs/recording.hpp"

#include <charconv>
#include <cmath>
#include <memory>
#include <sstream>
#include <utility>

namespace envs {

std::vector<std::string> RecordColumns(const EnvSpec& spec) {
  std::vector<std::string> columns = {"episode", "step", "t"};
  for (const std::string& name : spec.state_names) columns.push_back(name);
  if (spec.action_dim() == 1) {
    columns.push_back("action");
  } else {
    for (int i = 0; i < spec.action_dim(); ++i) columns.push_back("action_" + std::to_string(i));
  }
  for (const char* name : {"reward", "terminated", "truncated"}) columns.push_back(name);
  for (int i = 0; i < spec.observation_dim(); ++i) columns.push_back("obs_" + std::to_string(i));
  columns.push_back(spec.control_name);
  return columns;
}

void RecordOptions::Validate() const {
  if (steps < 0) {
    throw std::invalid_argument("--steps " + std::to_string(steps) +
                                ": must be >= 1, or 0 for the env's step limit (the number of "
                                "actions when they are given)");
  }
  if (episodes < 1) {
    throw std::invalid_argument("--episodes " + std::to_string(episodes) + ": must be >= 1");
  }
}

namespace {

// "0.3,-1.5": the values, each the shortest text that reads back to it.
std::string JoinValues(const Eigen::VectorXd& values) {
  std::string text;
  for (Eigen::Index i = 0; i < values.size(); ++i) {
    char buffer[32];
    const std::to_chars_result result = std::to_chars(buffer, buffer + sizeof buffer, values[i]);
    if (i > 0) text += ',';
    text.append(buffer, result.ptr);
  }
  return text;
}

// Everything Record needs before its first step, checked in the order Record documents.
struct Prepared {
  const Task* task = nullptr;
  std::unique_ptr<Env> env;
  int steps = 0;
  std::optional<ExplorationPolicy> policy;
};

Prepared Prepare(std::string_view name, const RecordOptions& options) {
  options.Validate();
  Prepared prepared;
  prepared.task = &GetTask(name);
  const Task& task = *prepared.task;
  const EnvSpec& spec = task.spec();
  prepared.env = MakeEnv(spec.id, options.effects);

  if (options.init_state) {
    const Eigen::VectorXd& state = *options.init_state;
    if (state.size() != spec.state_dim()) {
      std::ostringstream message;
      message << "--init-state '" << JoinValues(state) << "': " << state.size() << " value"
              << (state.size() == 1 ? "" : "s") << "; " << spec.id << "'s state has "
              << spec.state_dim() << " (";
      for (int i = 0; i < spec.state_dim(); ++i) message << (i ? ", " : "") << spec.state_names[i];
      message << ")";
      throw std::invalid_argument(message.str());
    }
    try {
      task.CheckState(state, "the state");
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("--init-state '" + JoinValues(state) + "': " + e.what());
    }
  }

  for (std::size_t k = 0; k < options.actions.size(); ++k) {
    try {
      task.CheckAction(options.actions[k]);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("--actions line " + std::to_string(k + 1) + ": " + e.what());
    }
  }
  const int num_actions = static_cast<int>(options.actions.size());
  prepared.steps = options.steps;
  if (prepared.steps == 0) prepared.steps = num_actions == 0 ? spec.max_episode_steps : num_actions;
  if (num_actions > 0 && prepared.steps > num_actions) {
    std::ostringstream message;
    message << "--steps " << prepared.steps << ": the actions hold " << num_actions
            << " actions; each episode plays them from the first";
    throw std::invalid_argument(message.str());
  }
  prepared.env->set_max_episode_steps(prepared.steps);

  // The policy's generator is separate from the env's reset generator, both from the seed.
  try {
    prepared.policy.emplace(spec, options.exploration, options.seed, 0x706f6cu);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("--policy ") + e.what());
  }
  return prepared;
}

}  // namespace

Recording Record(std::string_view name, const RecordOptions& options) {
  Prepared prepared = Prepare(name, options);
  const Task& task = *prepared.task;
  const EnvSpec& spec = task.spec();
  Env& env = *prepared.env;
  ExplorationPolicy& policy = *prepared.policy;
  const int steps = prepared.steps;

  Recording recording;
  recording.columns = RecordColumns(spec);
  const int num_columns = static_cast<int>(recording.columns.size());
  const int state_dim = spec.state_dim();
  const int action_dim = spec.action_dim();
  const int obs_dim = spec.observation_dim();
  const double empty = std::nan("");
  std::vector<double> table;  // row-major
  table.reserve(static_cast<std::size_t>(options.episodes) * (steps + 1) * num_columns);
  Eigen::VectorXd action(action_dim);
  Eigen::VectorXd control(1);
  Eigen::VectorXd observation(obs_dim);

  // One row: the state at step k and the action applied in it (NaN = empty field); the reward
  // and flags are filled in after the step.
  auto add_row = [&](int episode, int k, const Eigen::VectorXd* applied) {
    table.push_back(episode);
    table.push_back(k);
    table.push_back(k * spec.dt);
    for (int i = 0; i < state_dim; ++i) table.push_back(env.state()[i]);
    for (int i = 0; i < action_dim; ++i) table.push_back(applied ? (*applied)[i] : empty);
    for (int i = 0; i < 3; ++i) table.push_back(empty);  // reward, terminated, truncated
    env.Observe(observation);
    for (int i = 0; i < obs_dim; ++i) table.push_back(observation[i]);
    if (applied) {
      task.ActionToControl(*applied, control);
      table.push_back(control[0]);
    } else {
      table.push_back(empty);
    }
  };

  const std::size_t reward_column = 3 + state_dim + action_dim;
  for (int episode = 0; episode < options.episodes; ++episode) {
    if (options.init_state) {
      env.ResetToState(*options.init_state);
    } else if (episode == 0) {
      env.Reset(options.seed);
    } else {
      env.Reset();  // continues the seeded generator, as Gymnasium's reset() does
    }
    EpisodeSummary summary;
    for (int k = 0; k < steps; ++k) {
      if (!options.actions.empty()) {
        action = options.actions[k];
      } else {
        policy.Act(k, env.state(), action);
      }
      const std::size_t row_start = table.size();
      // The row's state is the state before the step: record it first, then fill in the step.
      add_row(episode, k, &action);
      const StepResult result = env.Step(action);
      if (result.status == StepStatus::kDiverged) {
        std::ostringstream message;
        message << spec.id << " diverged in episode " << episode << " at step " << k << ": "
                << env.last_message();
        throw DivergedError(message.str());
      }
      table[row_start + reward_column] = result.reward;
      table[row_start + reward_column + 1] = result.terminated ? 1.0 : 0.0;
      table[row_start + reward_column + 2] = result.truncated ? 1.0 : 0.0;
      summary.steps = k + 1;
      summary.total_reward += result.reward;
      summary.terminated = result.terminated;
      summary.truncated = result.truncated;
      if (result.terminated) break;
    }
    add_row(episode, summary.steps, nullptr);
    recording.episodes.push_back(summary);
  }

  const Eigen::Index num_rows = static_cast<Eigen::Index>(table.size()) / num_columns;
  recording.values =
      Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          table.data(), num_rows, num_columns);
  return recording;
}

}  // namespace envs
