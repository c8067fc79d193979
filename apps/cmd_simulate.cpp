// sindy simulate MODEL.json (--x0 VALUES | --from DATA.csv) [--controls DATA.csv]
//   [--steps N | --t-end T] [--dt DT] [--method auto|erk|bdf|adams] [-o OUT.csv]: free-run
//   simulation of a model. The runs, their partial results and the free-run error are
//   validation::SimulateRuns (validation/simulation.hpp); this file parses the options, reads the
//   CSVs, writes the samples and the report (with the integrator each run used, and why).
#include <cmath>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "integrators/ode.hpp"
#include "sysid/fit.hpp"
#include "sysid/model.hpp"
#include "validation/simulation.hpp"

namespace app {

namespace {

struct SimulateArgs {
  std::string model;
  std::string x0;
  std::string from;
  std::string controls;
  long steps = -1;
  long skip = 0;
  double t_end = NAN;
  double dt = NAN;  // NaN: not given (CheckArguments refuses a NaN typed by the user)
  std::string time;
  std::string episode;
  std::string method = "auto";
  std::string hold = "zoh";
  double rtol = 1e-8;
  double atol = 1e-10;
  std::string output;
  bool json = false;
};

sysid::Trajectory ReadColumns(const std::string& path, const std::vector<std::string>& state,
                              const std::vector<std::string>& control, const SimulateArgs& args,
                              const sysid::SparseModel& model) {
  sysid::TrajectoryColumns layout;
  layout.state = state;
  layout.control = control;
  layout.time = TimeColumnFor(args.time, model);
  if (!args.episode.empty()) layout.episode = args.episode;
  sysid::Table table = sysid::ReadCsv(path);
  // Columns the model was fitted with that were derived (--derive) are recomputed the same way.
  ApplyModelDerivations(table, model, layout);
  return sysid::MakeTrajectory(table, layout);
}

// --steps, --t-end, --dt and --skip (the integrator's options come later: see RunSimulate).
validation::SimulationOptions ToOptions(const SimulateArgs& args) {
  validation::SimulationOptions options;
  if (args.steps != -1) options.steps = args.steps;  // -1: not given
  if (!std::isnan(args.t_end)) options.t_end = args.t_end;
  options.dt = args.dt;
  options.skip = args.skip;
  return options;
}

// --x0 VALUES: the model's state_dim numbers.
Eigen::VectorXd ParseX0(const std::string& text, const sysid::SparseModel& model) {
  const std::vector<double> values = ParseNumbers(text, "--x0");
  const int n = model.state_dim();
  if (static_cast<int>(values.size()) != n) {
    std::string names;
    for (const auto& s : model.state_names()) names += (names.empty() ? "" : ",") + s;
    throw UsageError("--x0 '" + text + "': " + std::to_string(values.size()) +
                     " values; the model has " + std::to_string(n) + " states (" + names + ")");
  }
  return Eigen::Map<const Eigen::VectorXd>(values.data(), n);
}

// What to simulate: the runs of --from (each episode from its first state) or the one of --x0,
// with the times and controls of --controls; and the measurements of --from to score against.
struct Inputs {
  std::vector<validation::SimulationRun> runs;
  std::optional<sysid::Trajectory> measured;
};

Inputs ReadInputs(const SimulateArgs& args, const sysid::SparseModel& model) {
  const int m = model.control_dim();
  Inputs inputs;
  if (!args.from.empty()) {
    const sysid::Trajectory data = ReadColumns(
        args.from, model.state_names(), args.controls.empty() ? model.control_names()
                                                              : std::vector<std::string>{},
        args, model);
    sysid::CheckSamplingMatches(model, data);  // a discrete model at another interval
    inputs.runs = validation::RunsFromData(data);
    inputs.measured = data;
  } else {
    inputs.runs.push_back({0.0, ParseX0(args.x0, model), Eigen::VectorXd(), Eigen::MatrixXd(0, m)});
  }
  if (!args.controls.empty()) {
    if (m == 0) throw UsageError("--controls: the model has no control inputs");
    const sysid::Trajectory controls =
        ReadColumns(args.controls, model.control_names(), {}, args, model);
    const sysid::Episode& e = controls.episodes.front();
    for (validation::SimulationRun& run : inputs.runs) {
      run.times = e.t;
      run.controls = e.x;
    }
  } else if (m > 0 && args.from.empty()) {
    throw UsageError("the model has control inputs; give --controls DATA.csv or --from DATA.csv");
  }
  return inputs;
}

// --method, --hold, --rtol, --atol (the tolerances are checked by SimulationOptions::Validate).
integrators::AdaptiveOptions IntegratorOptions(const SimulateArgs& args) {
  integrators::AdaptiveOptions integrator;
  try {
    integrator.method = integrators::ParseAdaptiveMethod(args.method);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--method ") + e.what());
  }
  try {
    integrator.control_hold = integrators::ParseControlHold(args.hold);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--hold ") + e.what());
  }
  integrator.relative_tolerance = args.rtol;
  integrator.absolute_tolerance = args.atol;
  return integrator;
}

// The integrator of each run and why: the summary line ("integrator: erk (auto: not stiff ...)",
// one per episode when there are several) and the JSON objects of "runs".
void RenderMethods(const std::vector<validation::SimulationRun>& runs,
                   const validation::SimulationOnData& sim, std::ostream& summary,
                   nlohmann::json& json_runs) {
  for (std::size_t i = 0; i < sim.runs.size(); ++i) {
    const integrators::SimulationResult& r = sim.runs[i];
    json_runs.push_back({{"episode", runs[i].episode},
                         {"method", r.method},
                         {"method_reason", r.method_reason},
                         {"status", integrators::ToString(r.status)},
                         {"time_reached", r.time_reached},
                         {"steps", r.steps},
                         {"rhs_evaluations", r.rhs_evaluations}});
    if (sim.runs.size() > 1) summary << "episode " << sysid::FormatDouble(runs[i].episode) << ": ";
    summary << "integrator: " << r.method
            << (r.method_reason.empty() ? "" : " (" + r.method_reason + ")") << "\n";
  }
}

// The method every run used, or "mixed".
std::string CommonMethod(const validation::SimulationOnData& sim) {
  std::string method;
  for (const integrators::SimulationResult& r : sim.runs) {
    if (method.empty()) method = r.method;
    if (r.method != method) return "mixed";
  }
  return method;
}

// The free-run error against --from: the summary lines and the JSON object (states scored on at
// least one sample).
void RenderErrors(const SimulateArgs& args, const sysid::SparseModel& model,
                  const validation::SimulationOnData& sim, std::ostream& summary,
                  nlohmann::json& errors) {
  if (args.from.empty() || args.skip < 0) return;
  summary << "free run against " << args.from << " (samples after the first " << args.skip
          << " of each episode):\n";
  for (int s = 0; s < model.state_dim(); ++s) {
    const validation::ErrorMetrics& m = sim.error[s];
    if (m.samples == 0) continue;
    errors[model.state_names()[s]] = {
        {"rmse", m.rmse}, {"fit_percent", m.fit_percent}, {"samples", m.samples}};
    summary << "  " << model.state_names()[s] << ": RMSE " << m.rmse << ", fit " << m.fit_percent
            << " %\n";
  }
}

void PrintJson(const validation::SimulationOnData& sim, const nlohmann::json& errors,
               const nlohmann::json& json_runs) {
  nlohmann::json doc = {{"columns", sim.columns}, {"status", sim.ok() ? "success" : "failure"}};
  if (!errors.empty()) doc["free_run_error"] = errors;
  doc["method"] = CommonMethod(sim);
  doc["runs"] = json_runs;
  if (!sim.ok()) doc["message"] = sim.message;
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index r = 0; r < sim.values.rows(); ++r) {
    nlohmann::json line = nlohmann::json::array();
    for (Eigen::Index c = 0; c < sim.values.cols(); ++c) line.push_back(sim.values(r, c));
    rows.push_back(line);
  }
  doc["rows"] = rows;
  std::cout << doc.dump() << '\n';
}

void RunSimulate(const SimulateArgs& args) {
  RefuseOutputOverInputs(args.output, {args.model, args.from, args.controls}, "-o");
  const sysid::SparseModel model = sysid::SparseModel::Load(args.model);
  if (args.x0.empty() == args.from.empty()) {
    throw UsageError("give exactly one of --x0 VALUES and --from DATA.csv");
  }
  // The checks run in the order the command has always reported them: the options, the inputs,
  // the sample times, then the integrator's options.
  validation::SimulationOptions options = ToOptions(args);
  options.Validate();
  Inputs inputs = ReadInputs(args, model);
  validation::SetSampleTimes(model, options, inputs.runs);
  options.integrator = IntegratorOptions(args);
  const validation::SimulationOnData sim =
      validation::SimulateRuns(model, inputs.runs, options,
                               inputs.measured ? &*inputs.measured : nullptr);

  nlohmann::json errors = nlohmann::json::object();
  nlohmann::json json_runs = nlohmann::json::array();
  std::ostringstream summary;
  RenderMethods(inputs.runs, sim, summary, json_runs);
  RenderErrors(args, model, sim, summary, errors);
  if (args.json) PrintJson(sim, errors, json_runs);
  // A failed run never replaces an earlier result with its partial one.
  std::string partial_note;
  if (!args.json || !args.output.empty()) {
    const std::string csv = sysid::FormatCsv(sim.columns, sim.values);
    if (sim.ok()) {
      WriteOutput(args.output, csv);
    } else {
      partial_note = WritePartialOutput(args.output, csv);
    }
  }
  if (!args.json) {
    (args.output.empty() || args.output == "-" ? std::cerr : std::cout) << summary.str();
  }
  if (!sim.ok()) {
    throw MethodFailure(sim.message + (partial_note.empty() ? "" : "; " + partial_note));
  }
}

}  // namespace

void AddSimulateCommand(CLI::App& app);
namespace {
const CommandRegistration kRegistration{30, &AddSimulateCommand};
}  // namespace

void AddSimulateCommand(CLI::App& app) {
  auto args = std::make_shared<SimulateArgs>();
  CLI::App* cmd = app.add_subcommand(
      "simulate",
      "Free-run simulation of a model (adaptive ERK or CVODE for continuous, iteration for "
      "discrete)");
  cmd->add_option("MODEL", args->model, "Model file (JSON)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--x0", args->x0, "Initial state, comma-separated in the model's state order");
  cmd->add_option("--from", args->from,
                  "Simulate each episode of this CSV from its first state with its controls")
      ->check(CLI::ExistingFile);
  cmd->add_option("--controls", args->controls,
                  "CSV with the control columns (and the time column): one row per sample")
      ->check(CLI::ExistingFile);
  cmd->add_option("--steps", args->steps, "Number of steps to simulate");
  cmd->add_option("--t-end", args->t_end, "Simulate up to this time [s]");
  cmd->add_option("--dt", args->dt, "Output interval [s] without a controls file (default: the model's dt)");
  cmd->add_option("--skip", args->skip,
                  "With --from: leave the first SKIP samples of each episode out of the error summary")
      ->capture_default_str();
  cmd->add_option("--time", args->time,
                  "Time column of the input CSVs (default: the one the model was fitted with, or t)");
  cmd->add_option("--episode", args->episode, "Episode column of --from");
  cmd->add_option("--method", args->method,
                  "Integrator of continuous models: auto (explicit ERK, or CVODE BDF when the model "
                  "is stiff), erk (ARKODE Dormand-Prince 5(4)), bdf or adams (CVODE)")
      ->capture_default_str();
  cmd->add_option("--hold", args->hold,
                  "Control between samples (continuous models): zoh (held, as a sampled system "
                  "applies it) or linear (interpolated, for measured band-limited inputs)")
      ->capture_default_str();
  cmd->add_option("--rtol", args->rtol, "Relative tolerance of the integrator")
      ->capture_default_str();
  cmd->add_option("--atol", args->atol, "Absolute tolerance of the integrator")
      ->capture_default_str();
  cmd->add_option("-o,--output", args->output, "Write the CSV here (default: stdout)");
  cmd->add_flag("--json", args->json, "Print one JSON object with the simulated samples");
  cmd->callback([args] { RunSimulate(*args); });
}

}  // namespace app
