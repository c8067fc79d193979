// `sindy envs`: the environments, their state, action, control and observation variables, the
// columns `sindy record` writes, and their hidden effects.

#include <CLI/CLI.hpp>
#include <cmath>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "envs/env.hpp"
#include "envs/recording.hpp"

namespace app {

namespace {

struct EnvsOptions {
  std::string env;  // empty: all
  bool json = false;
};

// A bound for JSON: null when infinite.
nlohmann::json Bound(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

std::string Number(double value) {
  std::ostringstream text;
  text << value;
  return text.str();
}

std::string Interval(double low, double high) {
  if (!std::isfinite(low) && !std::isfinite(high)) return "unbounded";
  return "[" + Number(low) + ", " + Number(high) + "]";
}

// How an action becomes the control, worked out from the task itself.
std::string ControlMapping(const envs::Task& task) {
  const envs::EnvSpec& spec = task.spec();
  const envs::ActionSpace& space = spec.action_space;
  std::ostringstream text;
  if (space.type == envs::ActionType::kDiscrete) {
    for (int a = 0; a < space.num_choices; ++a) {
      Eigen::VectorXd action = Eigen::VectorXd::Constant(1, a);
      text << (a ? ", " : "") << "action " << a << " -> " << spec.control_name << " "
           << Number(task.Control(action)[0]);
    }
    return text.str();
  }
  const double scale = task.Control(space.high)[0] / space.high[0];
  text << spec.control_name << " = ";
  if (scale != 1.0) text << Number(scale) << "*";
  text << "clip(float32(action), " << Number(space.low[0]) << ", " << Number(space.high[0]) << ")";
  return text.str();
}

nlohmann::json Describe(const envs::Task& task) {
  const envs::EnvSpec& spec = task.spec();
  nlohmann::json env;
  env["id"] = spec.id;
  env["alias"] = spec.alias;
  env["dt"] = spec.dt;
  env["max_episode_steps"] = spec.max_episode_steps;
  env["reward_threshold"] =
      spec.reward_threshold ? nlohmann::json(*spec.reward_threshold) : nlohmann::json(nullptr);
  nlohmann::json state = nlohmann::json::array();
  for (int i = 0; i < spec.state_dim(); ++i) {
    state.push_back({{"name", spec.state_names[i]},
                     {"low", Bound(spec.state_low[i])},
                     {"high", Bound(spec.state_high[i])}});
  }
  env["state"] = state;
  nlohmann::json action;
  action["type"] = envs::ToString(spec.action_space.type);
  if (spec.action_space.type == envs::ActionType::kDiscrete) {
    action["n"] = spec.action_space.num_choices;
  } else {
    action["low"] = std::vector<double>(spec.action_space.low.data(),
                                        spec.action_space.low.data() + spec.action_dim());
    action["high"] = std::vector<double>(spec.action_space.high.data(),
                                         spec.action_space.high.data() + spec.action_dim());
  }
  action["columns"] =
      spec.action_dim() == 1 ? std::vector<std::string>{"action"} : std::vector<std::string>{};
  for (int i = 0; spec.action_dim() > 1 && i < spec.action_dim(); ++i) {
    action["columns"].push_back("action_" + std::to_string(i));
  }
  env["action"] = action;
  env["control"] = {{"name", spec.control_name},
                    {"column", spec.control_name},
                    {"unit", spec.control_unit},
                    {"limit", spec.control_limit},
                    {"mapping", ControlMapping(task)}};
  nlohmann::json observation = nlohmann::json::array();
  for (int i = 0; i < spec.observation_dim(); ++i) {
    observation.push_back({{"column", "obs_" + std::to_string(i)},
                           {"name", spec.observation_names[i]},
                           {"low", Bound(spec.observation_low[i])},
                           {"high", Bound(spec.observation_high[i])}});
  }
  env["observation"] = observation;
  env["observation_dtype"] = spec.float32_observation ? "float32" : "float64";
  nlohmann::json effects = nlohmann::json::array();
  for (const envs::Effect effect : spec.effects) {
    effects.push_back({{"name", envs::ToString(effect)}, {"description", envs::Describe(effect)}});
  }
  env["effects"] = effects;
  env["effects_act_on"] = spec.effects_act_on;
  env["record_columns"] = envs::RecordColumns(spec);
  return env;
}

void PrintHuman(const envs::Task& task, std::ostream& out) {
  const envs::EnvSpec& spec = task.spec();
  out << spec.id << " (alias " << spec.alias << ")\n";
  out << "  dt " << spec.dt << (spec.alias == "mountaincar" ? " (time counted in steps)" : " s")
      << ", step limit " << spec.max_episode_steps << ", reward threshold "
      << (spec.reward_threshold ? Number(*spec.reward_threshold) : std::string("none")) << '\n';
  out << "  state:";
  for (int i = 0; i < spec.state_dim(); ++i) {
    out << (i ? ", " : " ") << spec.state_names[i] << ' '
        << Interval(spec.state_low[i], spec.state_high[i]);
  }
  out << '\n';
  if (spec.action_space.type == envs::ActionType::kDiscrete) {
    out << "  action: Discrete(" << spec.action_space.num_choices << ")\n";
  } else {
    out << "  action: Box(" << Number(spec.action_space.low[0]) << ", "
        << Number(spec.action_space.high[0]) << ", (" << spec.action_dim() << ",)) float32\n";
  }
  out << "  control (column '" << spec.control_name << "', unit " << spec.control_unit
      << "): " << ControlMapping(task) << '\n';
  out << "  observation (" << (spec.float32_observation ? "float32" : "float64") << "):";
  for (int i = 0; i < spec.observation_dim(); ++i) {
    out << (i ? ", " : " ") << "obs_" << i << " = " << spec.observation_names[i];
  }
  out << '\n';
  out << "  effects (on " << spec.effects_act_on << "):\n";
  for (const envs::Effect effect : spec.effects) {
    out << "    " << envs::ToString(effect) << ": " << envs::Describe(effect) << '\n';
  }
  out << "  record columns:";
  const std::vector<std::string> columns = envs::RecordColumns(spec);
  for (std::size_t i = 0; i < columns.size(); ++i) out << (i ? "," : " ") << columns[i];
  out << '\n';
}

void RunEnvs(const EnvsOptions& options) {
  std::vector<const envs::Task*> tasks;
  if (options.env.empty()) {
    for (const std::string& id : envs::EnvIds()) tasks.push_back(&envs::GetTask(id));
  } else {
    tasks.push_back(&envs::GetTask(options.env));
  }
  if (options.json) {
    nlohmann::json list = nlohmann::json::array();
    for (const envs::Task* task : tasks) list.push_back(Describe(*task));
    std::cout << nlohmann::json{{"envs", list}}.dump(2) << '\n';
    return;
  }
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    if (i) std::cout << '\n';
    PrintHuman(*tasks[i], std::cout);
  }
  std::cout << "\nEffects are generalised forces in the control's unit, added where the control "
               "acts (v is the velocity named above): sindy record --effect NAME=VALUE.\n";
}

}  // namespace

void AddEnvsCommand(CLI::App& app);
namespace {
const CommandRegistration kRegistration{50, &AddEnvsCommand};
}  // namespace

void AddEnvsCommand(CLI::App& app) {
  auto options = std::make_shared<EnvsOptions>();
  CLI::App* command = app.add_subcommand(
      "envs",
      "List the environments: state, action, control and observation variables, the columns of "
      "`sindy record`, and the hidden effects each supports");
  command->add_option("ENV", options->env, "Only this env (a Gymnasium id or alias)");
  command->add_flag("--json", options->json, "Print one JSON object instead of the report");
  command->callback([options] { RunEnvs(*options); });
}

}  // namespace app
