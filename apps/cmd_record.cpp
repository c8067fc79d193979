// `sindy record`: rollouts of an environment, written in the layout `sindy fit` reads. The
// rollouts and the table are envs::Record (envs/recording.hpp, where the columns and rows are
// documented); this file parses the options, reads --actions, writes the CSV and the report.

#include <CLI/CLI.hpp>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "cli_common.hpp"
#include "envs/env.hpp"
#include "envs/policies.hpp"
#include "envs/recording.hpp"
#include "sysid/csv.hpp"
#include "sysid/files.hpp"

namespace app {

namespace {

struct RecordArgs {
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

// One line of --actions: `dim` components separated by commas (blanks around each). Errors name
// path:line:column.
Eigen::VectorXd ParseActionLine(const std::string& line, const std::string& path, long line_number,
                                const envs::EnvSpec& spec) {
  const int dim = spec.action_dim();
  auto fail = [&](long column, const std::string& what) {
    std::ostringstream message;
    message << path << ':' << line_number << ':' << column << ": " << what;
    throw std::runtime_error(message.str());
  };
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
  return action;
}

// --actions FILE: one action per line; blank lines, '#' comment lines and CRLF accepted.
std::vector<Eigen::VectorXd> ReadActions(const std::string& path, const envs::EnvSpec& spec) {
  std::istringstream in;
  try {
    in.str(sysid::ReadFileBounded(path));  // bounded: never an endless device
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(std::string("--actions: ") + e.what());
  }
  std::vector<Eigen::VectorXd> actions;
  std::string line;
  long line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    actions.push_back(ParseActionLine(line, path, line_number, spec));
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

// --init-state VALUES, checked against the env's state here so that the message quotes the text
// as typed (envs::Record checks the values again).
Eigen::VectorXd ParseInitState(const std::string& text, const envs::EnvSpec& spec) {
  const std::vector<double> values = ParseNumbers(text, "--init-state");
  if (static_cast<int>(values.size()) != spec.state_dim()) {
    std::ostringstream message;
    message << "--init-state '" << text << "': " << values.size() << " value"
            << (values.size() == 1 ? "" : "s") << "; " << spec.id << "'s state has "
            << spec.state_dim() << " (";
    for (int i = 0; i < spec.state_dim(); ++i) message << (i ? ", " : "") << spec.state_names[i];
    message << ")";
    throw UsageError(message.str());
  }
  return Eigen::Map<const Eigen::VectorXd>(values.data(), spec.state_dim());
}

// The library's options from the command line, with the files read. The checks run in the order
// the command has always reported them: the effects, --init-state, --actions, --steps against
// the actions file, then (in envs::Record) the policy.
envs::RecordOptions ToRecordOptions(const RecordArgs& args, const envs::EnvSpec& spec) {
  envs::RecordOptions options;
  options.steps = args.steps;
  options.episodes = args.episodes;
  options.seed = args.seed;
  options.exploration.kind = args.policy;
  options.exploration.explore = args.explore;
  options.exploration.period = args.period;
  options.exploration.amplitude = args.amplitude;
  options.effects = ParseEffects(args.effects, spec);
  envs::MakeEnv(spec.id, options.effects);  // their magnitudes, before any file is read
  if (!args.init_state.empty()) options.init_state = ParseInitState(args.init_state, spec);
  if (!args.actions_file.empty()) options.actions = ReadActions(args.actions_file, spec);
  const int num_actions = static_cast<int>(options.actions.size());
  if (num_actions > 0 && args.steps > num_actions) {
    std::ostringstream message;
    message << "--steps " << args.steps << ": the actions file " << args.actions_file
            << " holds " << num_actions << " actions; each episode plays the file from its first line";
    throw UsageError(message.str());
  }
  return options;
}

void PrintReport(const RecordArgs& args, const envs::EnvSpec& spec,
                 const envs::Recording& recording) {
  const std::vector<envs::EpisodeSummary>& summaries = recording.episodes;
  const Eigen::Index num_rows = recording.values.rows();
  if (args.json) {
    nlohmann::json report;
    report["env"] = spec.id;
    report["output"] = args.output;
    report["rows"] = num_rows;
    report["columns"] = recording.columns;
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
    return;
  }
  std::cout << "recorded " << summaries.size() << " episode" << (summaries.size() == 1 ? "" : "s")
            << " of " << spec.id << " (" << num_rows << " rows) to " << args.output << '\n';
  for (std::size_t e = 0; e < summaries.size(); ++e) {
    std::cout << "  episode " << e << ": " << summaries[e].steps << " steps, return "
              << summaries[e].total_reward << (summaries[e].terminated ? ", terminated" : "")
              << (summaries[e].truncated ? ", truncated" : "") << '\n';
  }
}

void RunRecord(const RecordArgs& args) {
  RefuseOutputOverInputs(args.output, {args.actions_file}, "-o");
  const envs::EnvSpec& spec = envs::GetTask(args.env).spec();
  const envs::RecordOptions options = ToRecordOptions(args, spec);
  envs::Recording recording;
  try {
    recording = envs::Record(spec.id, options);
  } catch (const envs::DivergedError& e) {
    throw MethodFailure(e.what());
  }
  sysid::WriteFileAtomically(args.output, sysid::FormatCsv(recording.columns, recording.values));
  PrintReport(args, spec, recording);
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
  auto options = std::make_shared<RecordArgs>();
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
