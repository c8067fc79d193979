// sindy simulate MODEL.json (--x0 VALUES | --from DATA.csv) [--controls DATA.csv]
//   [--steps N | --t-end T] [--dt DT] [-o OUT.csv]: free-run simulation of a model.
#include <algorithm>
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
#include "validation/prediction.hpp"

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
  std::string method = "bdf";
  std::string hold = "zoh";
  double rtol = 1e-8;
  double atol = 1e-10;
  std::string output;
  bool json = false;
};

struct Run {
  double id = 0.0;
  Eigen::VectorXd x0;
  Eigen::VectorXd times;
  Eigen::MatrixXd controls;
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

void RunSimulate(const SimulateArgs& args) {
  RefuseOutputOverInputs(args.output, {args.model, args.from, args.controls}, "-o");
  const sysid::SparseModel model = sysid::SparseModel::Load(args.model);
  const int n = model.state_dim();
  const int m = model.control_dim();
  const bool discrete = model.time() == sysid::TimeKind::kDiscrete;
  if (args.x0.empty() == args.from.empty()) {
    throw UsageError("give exactly one of --x0 VALUES and --from DATA.csv");
  }
  if (args.steps >= 0 && !std::isnan(args.t_end)) {
    throw UsageError("give at most one of --steps and --t-end");
  }
  if (args.steps == 0 || args.steps < -1) {
    throw UsageError("--steps " + std::to_string(args.steps) + ": must be >= 1");
  }
  if (!std::isnan(args.dt) && !(args.dt > 0.0 && std::isfinite(args.dt))) {
    throw UsageError("--dt " + sysid::FormatDouble(args.dt) + ": must be a finite number > 0");
  }

  std::vector<Run> runs;
  std::optional<sysid::Trajectory> measured;
  if (!args.from.empty()) {
    // The first state of each episode, with its measured controls and times.
    const sysid::Trajectory data = ReadColumns(
        args.from, model.state_names(), args.controls.empty() ? model.control_names()
                                                              : std::vector<std::string>{},
        args, model);
    sysid::CheckSamplingMatches(model, data);  // a discrete model at another interval
    measured = data;
    for (const sysid::Episode& e : data.episodes) {
      runs.push_back({e.id, e.x.row(0).transpose(), e.t, e.u});
    }
  } else {
    const std::vector<double> values = ParseNumbers(args.x0, "--x0");
    if (static_cast<int>(values.size()) != n) {
      std::string names;
      for (const auto& s : model.state_names()) names += (names.empty() ? "" : ",") + s;
      throw UsageError("--x0 '" + args.x0 + "': " + std::to_string(values.size()) +
                       " values; the model has " + std::to_string(n) + " states (" + names + ")");
    }
    runs.push_back({0.0, Eigen::Map<const Eigen::VectorXd>(values.data(), n), Eigen::VectorXd(),
                    Eigen::MatrixXd(0, m)});
  }
  if (!args.controls.empty()) {
    if (m == 0) throw UsageError("--controls: the model has no control inputs");
    const sysid::Trajectory controls =
        ReadColumns(args.controls, model.control_names(), {}, args, model);
    const sysid::Episode& e = controls.episodes.front();
    for (Run& run : runs) {
      run.times = e.t;
      run.controls = e.x;
    }
  } else if (m > 0 && args.from.empty()) {
    throw UsageError("the model has control inputs; give --controls DATA.csv or --from DATA.csv");
  }

  const double dt = !std::isnan(args.dt) ? args.dt : model.dt();
  for (Run& run : runs) {
    if (run.times.size() == 0) {
      // No time grid from a file: t_k = k·dt up to --steps or --t-end.
      if (!(dt > 0.0)) {
        throw UsageError("the model has no sampling interval; give --dt");
      }
      long steps = args.steps;
      if (steps < 0) {
        if (std::isnan(args.t_end)) throw UsageError("give --steps N or --t-end T");
        if (!(args.t_end > 0.0)) throw UsageError("--t-end must be > 0");
        steps = static_cast<long>(std::floor(args.t_end / dt + 1e-9));
        if (steps < 1) throw UsageError("--t-end is shorter than one step of " + sysid::FormatDouble(dt));
      }
      run.times = Eigen::VectorXd::LinSpaced(steps + 1, 0.0, static_cast<double>(steps) * dt);
      for (long k = 0; k <= steps; ++k) run.times[k] = static_cast<double>(k) * dt;
      run.controls = Eigen::MatrixXd::Zero(steps + 1, m);
    } else {
      long keep = run.times.size();
      if (args.steps >= 0) {
        if (args.steps + 1 > keep) {
          throw UsageError("--steps " + std::to_string(args.steps) + ": the data has only " +
                           std::to_string(keep - 1) + " steps");
        }
        keep = args.steps + 1;
      } else if (!std::isnan(args.t_end)) {
        keep = 0;
        while (keep < run.times.size() && run.times[keep] <= run.times[0] + args.t_end + 1e-12) ++keep;
      }
      run.times.conservativeResize(keep);
      run.controls.conservativeResize(std::min<long>(run.controls.rows(), keep), m);
    }
  }

  integrators::CvodeOptions cvode;
  if (args.method == "bdf") {
    cvode.method = integrators::CvodeOptions::Method::kBdf;
  } else if (args.method == "adams") {
    cvode.method = integrators::CvodeOptions::Method::kAdams;
  } else {
    throw UsageError("--method '" + args.method + "': expected bdf or adams");
  }
  try {
    cvode.control_hold = integrators::ParseControlHold(args.hold);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--hold ") + e.what());
  }
  cvode.relative_tolerance = args.rtol;
  cvode.absolute_tolerance = args.atol;
  try {
    cvode.Validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--rtol/--atol: ") + e.what());
  }

  const bool several = runs.size() > 1;
  std::vector<std::string> columns;
  if (several) columns.push_back("episode");
  columns.push_back(discrete ? "t" : "t");
  for (const auto& s : model.state_names()) columns.push_back(s);
  long total = 0;
  std::vector<integrators::SimulationResult> results;
  std::string failure;
  for (const Run& run : runs) {
    results.push_back(model.Simulate(run.x0, run.times, run.controls, cvode));
    const integrators::SimulationResult& r = results.back();
    total += r.times.size();
    if (!r.ok() && failure.empty()) {
      std::ostringstream message;
      message << "the simulation" << (several ? " of episode " + sysid::FormatDouble(run.id) : "")
              << " stopped at t = " << sysid::FormatDouble(r.time_reached) << " ("
              << integrators::ToString(r.status) << (r.message.empty() ? "" : ": " + r.message)
              << ")";
      if (r.states.rows() > 0) {
        message << "; last state:";
        for (int k = 0; k < n; ++k) {
          message << ' ' << model.state_names()[k] << '=' << r.states(r.states.rows() - 1, k);
        }
      }
      message << "; " << r.times.size() << " samples were computed before";
      failure = message.str();
    }
  }
  Eigen::MatrixXd table(total, static_cast<Eigen::Index>(columns.size()));
  long row = 0;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const integrators::SimulationResult& r = results[i];
    for (Eigen::Index k = 0; k < r.times.size(); ++k, ++row) {
      int c = 0;
      if (several) table(row, c++) = runs[i].id;
      table(row, c++) = r.times[k];
      for (int s = 0; s < n; ++s) table(row, c++) = r.states(k, s);
    }
  }
  // Against the measurements of --from: the free-run RMSE and NRMSE fit per state
  // (validation::ScorePredictions: sysid::FitPercent and validation::Rmse over the scored
  // samples), after the first --skip samples of each episode (a start-up window, as benchmark
  // practice requires). Sample 0, the initial state, is never scored; samples the run did not
  // reach are not either.
  nlohmann::json errors = nlohmann::json::object();
  std::ostringstream summary;
  if (measured && args.skip >= 0) {
    summary << "free run against " << args.from << " (samples after the first " << args.skip
            << " of each episode):\n";
    std::vector<Eigen::MatrixXd> predicted;
    for (std::size_t i = 0; i < runs.size(); ++i) {
      const sysid::Episode& e = measured->episodes[i];
      const Eigen::MatrixXd& states = results[i].states;
      predicted.push_back(Eigen::MatrixXd::Constant(e.num_samples(), n, NAN));
      const long rows = std::min<long>(states.rows(), e.num_samples());
      predicted.back().topRows(rows) = states.topRows(rows);
    }
    const std::vector<validation::ErrorMetrics> metrics =
        validation::ScorePredictions(*measured, predicted, args.skip);
    for (int s = 0; s < n; ++s) {
      const validation::ErrorMetrics& m = metrics[s];
      if (m.samples == 0) continue;
      errors[model.state_names()[s]] = {
          {"rmse", m.rmse}, {"fit_percent", m.fit_percent}, {"samples", m.samples}};
      summary << "  " << model.state_names()[s] << ": RMSE " << m.rmse << ", fit "
              << m.fit_percent << " %\n";
    }
  }
  if (args.json) {
    nlohmann::json doc = {{"columns", columns}, {"status", failure.empty() ? "success" : "failure"}};
    if (!errors.empty()) doc["free_run_error"] = errors;
    if (!failure.empty()) doc["message"] = failure;
    nlohmann::json rows = nlohmann::json::array();
    for (long r = 0; r < total; ++r) {
      nlohmann::json line = nlohmann::json::array();
      for (Eigen::Index c = 0; c < table.cols(); ++c) line.push_back(table(r, c));
      rows.push_back(line);
    }
    doc["rows"] = rows;
    std::cout << doc.dump() << '\n';
  }
  // A failed run never replaces an earlier result with its partial one.
  std::string partial_note;
  if (!failure.empty()) {
    if (!args.json || !args.output.empty()) {
      partial_note = WritePartialOutput(args.output, sysid::FormatCsv(columns, table));
    }
  } else if (!args.json || !args.output.empty()) {
    WriteOutput(args.output, sysid::FormatCsv(columns, table));
  }
  if (!args.json) {
    (args.output.empty() || args.output == "-" ? std::cerr : std::cout) << summary.str();
  }
  if (!failure.empty()) {
    throw MethodFailure(failure + (partial_note.empty() ? "" : "; " + partial_note));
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
      "simulate", "Free-run simulation of a model (CVODE for continuous, iteration for discrete)");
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
  cmd->add_option("--method", args->method, "CVODE method: bdf or adams")->capture_default_str();
  cmd->add_option("--hold", args->hold,
                  "Control between samples (continuous models): zoh (held, as a sampled system "
                  "applies it) or linear (interpolated, for measured band-limited inputs)")
      ->capture_default_str();
  cmd->add_option("--rtol", args->rtol, "CVODE relative tolerance")->capture_default_str();
  cmd->add_option("--atol", args->atol, "CVODE absolute tolerance")->capture_default_str();
  cmd->add_option("-o,--output", args->output, "Write the CSV here (default: stdout)");
  cmd->add_flag("--json", args->json, "Print one JSON object with the simulated samples");
  cmd->callback([args] { RunSimulate(*args); });
}

}  // namespace app
