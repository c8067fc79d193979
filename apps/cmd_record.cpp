// `sindy record`: rollouts of an environment, written in the layout `sindy fit` reads.
//
// Columns: episode, step, t, the internal state (named as in `sindy envs`), action (action_0, ...
// for several), reward, terminated, truncated, obs_0, obs_1, ..., and last the nominal control for
// the action (`force` or `torque`: Task::ActionToControl, e.g. CartPole's ±10 N for actions 1/0,
// Pendulum's clip(float32(a), -2, 2)), the input to fit against. It is what the agent knows: a
// hidden effect (--effect) changes the dynamics, never this column. Row k of an episode holds the
// state at step k (t = k*dt), the action applied in it, and the reward and flags of that
// transition; the episode's last row holds the final state with action, reward, flags and control
// left empty. Flags are 0/1; `truncated` is 1 on the transition that reaches the episode's step
// count (a TimeLimit of --steps steps).

#include <CLI/CLI.hpp>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "cli_common.hpp"
#include "sysid/files.hpp"
#include "envs/env.hpp"
#include "envs/policies.hpp"
#include "sysid/csv.hpp"

namespace app {

/// The columns `sindy record` writes for an env (also printed by `sindy envs`).
std::vector<std::string> RecordColumns(const envs::EnvSpec& spec) {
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

namespace {

constexpr double kPi = 3.141592653589793;

struct RecordOptions {
  std::string env;
  int steps = 0;  // 0: the env's step limit, or the number of lines of --actions
  int episodes = 1;
  std::uint64_t seed = 0;
  std::string policy = "random";
  double explore = 0.1;
  int period = 50;
  double amplitude = std::nan("");  // NaN: the action bound
  std::string actions_file;
  std::string init_state;
  std::vector<std::string> effects;
  std::string output;
  bool json = false;
};

// --actions FILE: one action per line, components separated by commas; blank lines, '#' comment
// lines and CRLF accepted. Errors name file:line:column.
std::vector<Eigen::VectorXd> ReadActions(const std::string& path, const envs::Task& task) {
  std::istringstream in;
  try {
    in.str(sysid::ReadFileBounded(path));  // bounded: never an endless device
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(std::string("--actions: ") + e.what());
  }
  const envs::EnvSpec& spec = task.spec();
  const int dim = spec.action_dim();
  std::vector<Eigen::VectorXd> actions;
  std::string line;
  long line_number = 0;
  auto fail = [&](long column, const std::string& what) {
    std::ostringstream message;
    message << path << ':' << line_number << ':' << column << ": " << what;
    throw std::runtime_error(message.str());
  };
  while (std::getline(in, line)) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    Eigen::VectorXd action(dim);
    int count = 0;
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = line.find(',', start);
      const std::size_t end = comma == std::string::npos ? line.size() : comma;
      std::size_t begin = start;
      std::size_t stop = end;
      while (begin < stop && (line[begin] == ' ' || line[begin] == '\t')) ++begin;
      while (stop > begin && (line[stop - 1] == ' ' || line[stop - 1] == '\t')) --stop;
      const long column = static_cast<long>(begin) + 1;
      const std::string field = line.substr(begin, stop - begin);
      if (count == dim) {
        std::ostringstream what;
        what << "more than " << dim << " value" << (dim == 1 ? "" : "s") << "; " << spec.id
             << " takes " << dim << " action value" << (dim == 1 ? "" : "s") << " per line";
        fail(column, what.str());
      }
      double value = 0.0;
      const char* text_begin = field.data();
      const char* text_end = field.data() + field.size();
      if (!field.empty() && field.front() == '+') ++text_begin;
      const auto [ptr, error] = std::from_chars(text_begin, text_end, value);
      if (field.empty() || error != std::errc() || ptr != text_end || !std::isfinite(value)) {
        fail(column, "cannot parse '" + field + "' as a finite number (an action value)");
      }
      if (spec.action_space.type == envs::ActionType::kDiscrete &&
          (value != std::floor(value) || value < 0 || value >= spec.action_space.num_choices)) {
        std::ostringstream what;
        what << spec.id << " takes the actions 0.." << spec.action_space.num_choices - 1
             << " (Discrete(" << spec.action_space.num_choices << ")), not '" << field << "'";
        fail(column, what.str());
      }
      action[count++] = value;
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    if (count < dim) {
      std::ostringstream what;
      what << count << " value" << (count == 1 ? "" : "s") << "; " << spec.id << " takes " << dim
           << " action values per line";
      fail(1, what.str());
    }
    actions.push_back(action);
  }
  if (actions.empty()) throw std::runtime_error(path + ":1:1: no actions in the file");
  return actions;
}

envs::Effects ParseEffects(const std::vector<std::string>& assignments, const envs::EnvSpec& spec) {
  envs::Effects effects;
  std::vector<envs::Effect> seen;
  for (const std::string& text : assignments) {
    try {
      envs::Effects one;
      envs::ParseEffectAssignment(text, one);
      const envs::Effect effect = envs::ParseEffectName(text.substr(0, text.find('=')));
      if (!spec.Supports(effect)) {
        std::ostringstream message;
        message << spec.id << " does not support the effect '" << envs::ToString(effect)
                << "'; its effects are ";
        for (std::size_t i = 0; i < spec.effects.size(); ++i) {
          message << (i ? ", " : "") << envs::ToString(spec.effects[i]);
        }
        throw std::invalid_argument(message.str());
      }
      if (std::find(seen.begin(), seen.end(), effect) != seen.end()) {
        throw std::invalid_argument("the effect is given twice");
      }
      seen.push_back(effect);
      effects.Set(effect, one.Get(effect));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("--effect " + text + ": " + e.what());
    }
  }
  return effects;
}

struct EpisodeSummary {
  int steps = 0;
  double total_reward = 0.0;
  bool terminated = false;
  bool truncated = false;
};

void RunRecord(const RecordOptions& options) {
  RefuseOutputOverInputs(options.output, {options.actions_file}, "-o");
  const envs::Task& task = envs::GetTask(options.env);
  const envs::EnvSpec& spec = task.spec();
  const envs::Effects effects = ParseEffects(options.effects, spec);
  std::unique_ptr<envs::Env> env = envs::MakeEnv(spec.id, effects);

  // Where each episode starts.
  Eigen::VectorXd init_state;
  if (!options.init_state.empty()) {
    const std::vector<double> values = ParseNumbers(options.init_state, "--init-state");
    if (static_cast<int>(values.size()) != spec.state_dim()) {
      std::ostringstream message;
      message << "--init-state '" << options.init_state << "': " << values.size() << " value"
              << (values.size() == 1 ? "" : "s") << "; " << spec.id << "'s state has "
              << spec.state_dim() << " (";
      for (int i = 0; i < spec.state_dim(); ++i) message << (i ? ", " : "") << spec.state_names[i];
      message << ")";
      throw UsageError(message.str());
    }
    init_state = Eigen::Map<const Eigen::VectorXd>(values.data(), spec.state_dim());
  }

  // What to play.
  std::vector<Eigen::VectorXd> file_actions;
  if (!options.actions_file.empty()) file_actions = ReadActions(options.actions_file, task);
  int steps = options.steps;
  if (steps == 0) {
    steps = file_actions.empty() ? spec.max_episode_steps : static_cast<int>(file_actions.size());
  }
  if (!file_actions.empty() && steps > static_cast<int>(file_actions.size())) {
    std::ostringstream message;
    message << "--steps " << steps << ": the actions file " << options.actions_file << " holds "
            << file_actions.size() << " actions; each episode plays the file from its first line";
    throw UsageError(message.str());
  }
  env->set_max_episode_steps(steps);
  envs::ExplorationOptions exploration;
  exploration.kind = options.policy;
  exploration.explore = options.explore;
  exploration.period = options.period;
  exploration.amplitude = options.amplitude;
  // The policy's generator is separate from the env's reset generator, both from --seed.
  const auto make_policy = [&] {
    try {
      return envs::ExplorationPolicy(spec, exploration, options.seed, 0x706f6cu);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--policy ") + e.what());
    }
  };
  envs::ExplorationPolicy policy = make_policy();

  const std::vector<std::string> columns = RecordColumns(spec);
  const int num_columns = static_cast<int>(columns.size());
  const int state_dim = spec.state_dim();
  const int action_dim = spec.action_dim();
  const int obs_dim = spec.observation_dim();
  const double empty = std::nan("");
  std::vector<double> table;  // row-major
  table.reserve(static_cast<std::size_t>(options.episodes) * (steps + 1) * num_columns);
  std::vector<EpisodeSummary> summaries;
  Eigen::VectorXd action(action_dim);
  Eigen::VectorXd control(1);
  Eigen::VectorXd observation(obs_dim);

  // One row: the state at step k and what was done in it (NaN = empty field).
  auto add_row = [&](int episode, int k, const Eigen::VectorXd* applied,
                     const envs::StepResult* result) {
    table.push_back(episode);
    table.push_back(k);
    table.push_back(k * spec.dt);
    for (int i = 0; i < state_dim; ++i) table.push_back(env->state()[i]);
    for (int i = 0; i < action_dim; ++i) table.push_back(applied ? (*applied)[i] : empty);
    table.push_back(result ? result->reward : empty);
    table.push_back(result ? (result->terminated ? 1.0 : 0.0) : empty);
    table.push_back(result ? (result->truncated ? 1.0 : 0.0) : empty);
    env->Observe(observation);
    for (int i = 0; i < obs_dim; ++i) table.push_back(observation[i]);
    if (applied) {
      task.ActionToControl(*applied, control);
      table.push_back(control[0]);
    } else {
      table.push_back(empty);
    }
  };

  for (int episode = 0; episode < options.episodes; ++episode) {
    if (init_state.size() > 0) {
      env->ResetToState(init_state);
    } else if (episode == 0) {
      env->Reset(options.seed);
    } else {
      env->Reset();  // continues the seeded generator, as Gymnasium's reset() does
    }
    EpisodeSummary summary;
    for (int k = 0; k < steps; ++k) {
      if (!file_actions.empty()) {
        action = file_actions[k];
      } else {
        policy.Act(k, env->state(), action);
      }
      const std::size_t row_start = table.size();
      // The row's state is the state before the step: record it first, then fill in the step.
      add_row(episode, k, &action, nullptr);
      const envs::StepResult result = env->Step(action);
      if (result.status == envs::StepStatus::kDiverged) {
        std::ostringstream message;
        message << spec.id << " diverged in episode " << episode << " at step " << k << ": "
                << env->last_message();
        throw MethodFailure(message.str());
      }
      const std::size_t reward_column = 3 + state_dim + action_dim;
      table[row_start + reward_column] = result.reward;
      table[row_start + reward_column + 1] = result.terminated ? 1.0 : 0.0;
      table[row_start + reward_column + 2] = result.truncated ? 1.0 : 0.0;
      summary.steps = k + 1;
      summary.total_reward += result.reward;
      summary.terminated = result.terminated;
      summary.truncated = result.truncated;
      if (result.terminated) break;
    }
    add_row(episode, summary.steps, nullptr, nullptr);
    summaries.push_back(summary);
  }

  const Eigen::Index num_rows = static_cast<Eigen::Index>(table.size()) / num_columns;
  const Eigen::MatrixXd values =
      Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          table.data(), num_rows, num_columns);
  sysid::WriteFileAtomically(options.output, sysid::FormatCsv(columns, values));

  if (options.json) {
    nlohmann::json report;
    report["env"] = spec.id;
    report["output"] = options.output;
    report["rows"] = num_rows;
    report["columns"] = columns;
    report["control"] = spec.control_name;
    nlohmann::json episodes = nlohmann::json::array();
    for (std::size_t e = 0; e < summaries.size(); ++e) {
      episodes.push_back({{"episode", e},
                          {"steps", summaries[e].steps},
                          {"return", summaries[e].total_reward},
                          {"terminated", summaries[e].terminated},
                          {"truncated", summaries[e].truncated}});
    }
    report["episodes"] = episodes;
    std::cout << report.dump() << '\n';
  } else {
    std::cout << "recorded " << summaries.size() << " episode" << (summaries.size() == 1 ? "" : "s")
              << " of " << spec.id << " (" << num_rows << " rows) to " << options.output << '\n';
    for (std::size_t e = 0; e < summaries.size(); ++e) {
      std::cout << "  episode " << e << ": " << summaries[e].steps << " steps, return "
                << summaries[e].total_reward << (summaries[e].terminated ? ", terminated" : "")
                << (summaries[e].truncated ? ", truncated" : "") << '\n';
    }
  }
}

}  // namespace

void AddRecordCommand(CLI::App& app);
namespace {
const CommandRegistration kRegistration{40, &AddRecordCommand};
}  // namespace

void AddRecordCommand(CLI::App& app) {
  const CLI::Range kAtLeastOne(1, std::numeric_limits<int>::max());
  const CLI::Validator kNonNegative(
      [](std::string& text) {
        return !text.empty() && text[0] == '-' ? std::string("must be a non-negative integer")
                                               : std::string();
      },
      "NONNEGATIVE");
  auto options = std::make_shared<RecordOptions>();
  CLI::App* command = app.add_subcommand(
      "record",
      "Roll out an environment and write the trajectories as CSV (the layout `sindy fit` reads). "
      "Columns: episode, step, t, the state, action, reward, terminated, truncated, obs_0.., and "
      "the nominal control for the action (force or torque; see `sindy envs`). Each episode's "
      "last row holds the final state with empty action, reward, flags and control.");
  command->add_option("--env", options->env, "Environment: a Gymnasium id or alias (sindy envs)")
      ->required();
  command
      ->add_option("--steps", options->steps,
                   "Steps per episode (default: the env's step limit, or the number of "
                   "actions in --actions); an episode stops early when it terminates")
      ->check(kAtLeastOne);
  command->add_option("--episodes", options->episodes, "Number of episodes")
      ->check(kAtLeastOne)
      ->capture_default_str();
  command
      ->add_option("--seed", options->seed,
                   "Seed of the resets (the first episode resets with it, later ones continue "
                   "the generator) and of the policy")
      ->check(kNonNegative)
      ->capture_default_str();
  CLI::Option* policy =
      command
          ->add_option("--policy", options->policy,
                       "random: uniform over the action space; alternating: the paper's CartPole "
                       "exploration, opposite pushes on alternate steps with a random action with "
                       "probability --explore; zero: no action (continuous envs); sine: "
                       "amplitude*sin(2*pi*step/period)")
          ->check(CLI::IsMember({"random", "alternating", "zero", "sine"}))
          ->capture_default_str();
  command
      ->add_option("--explore", options->explore,
                   "alternating: probability of a random action at a step")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  command->add_option("--period", options->period, "sine: period in steps")
      ->check(kAtLeastOne)
      ->capture_default_str();
  command->add_option("--amplitude", options->amplitude,
                      "sine: amplitude in action units (default: the action bound)");
  command
      ->add_option("--actions", options->actions_file,
                   "Play the actions of FILE, one per line (comma-separated components); every "
                   "episode plays it from the first line")
      ->excludes(policy);
  command->add_option("--init-state", options->init_state,
                      "Start every episode from this exact internal state: comma-separated values "
                      "in the order of `sindy envs`");
  command
      ->add_option("--effect", options->effects,
                   "Switch on a hidden effect, NAME=VALUE (repeatable); see `sindy envs`")
      ->allow_extra_args(false);
  command->add_option("-o,--output", options->output, "The CSV file to write")->required();
  command->add_flag("--json", options->json, "Print a JSON summary instead of the report");
  command->callback([options] { RunRecord(*options); });
}

}  // namespace app
