// sindy compare MODEL.json DATA.csv [--horizon K]... [--report DIR] [--json] [--time NAME]
//   [--episode NAME] [--hold zoh|linear] [--skip N] [--baseline OLD_MODEL.json]
//   [--method auto|erk|bdf|adams]: a model against measurements (one-step, k-step and free-run fit
//   per state; divergence; derivative R²; the integrator of each free run).
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "cli_common.hpp"
#include "sysid/files.hpp"
#include "sysid/model.hpp"
#include "validation/compare.hpp"

namespace app {

namespace {

struct CompareArgs {
  std::string model;
  std::string data;
  std::vector<int> horizons;
  std::string report;
  bool json = false;
  std::string time;
  std::string episode;
  std::string hold = "zoh";
  long skip = 0;
  std::string baseline;
  double divergence_factor = 1.0;
  std::string derivative = "auto";
  std::string window_integrator = "rk4";
  std::string method = "auto";
};

// The model's signals from DATA, with its derived columns recomputed; the time column defaults to
// the one the model was fitted with.
sysid::Trajectory ReadData(const std::string& path, const sysid::SparseModel& model,
                           const CompareArgs& args) {
  sysid::TrajectoryColumns layout;
  layout.state = model.state_names();
  layout.control = model.control_names();
  layout.time = TimeColumnFor(args.time, model);
  if (!args.episode.empty()) layout.episode = args.episode;
  layout.Validate();
  sysid::Table table = sysid::ReadCsv(path);
  ApplyModelDerivations(table, model, layout);
  return sysid::MakeTrajectory(table, layout);
}

std::string Cell(double value, int width, int precision) {
  std::ostringstream out;
  out << std::setw(width);
  if (std::isfinite(value)) {
    out << std::setprecision(precision) << value;
  } else {
    out << "-";
  }
  return out.str();
}

// The free runs: where each diverged, and (continuous models; discrete ones iterate) the
// integrator that ran it and why.
std::string FreeRunLines(const sysid::SparseModel& model, const validation::Comparison& result) {
  std::ostringstream out;
  out << "\nfree runs (diverged = left [min - f*range, max + f*range] of the data, f = "
      << sysid::FormatDouble(result.prediction.divergence_factor)
      << ", or the integrator failed):\n";
  for (const validation::FreeRun& run : result.free_runs) {
    out << "  episode " << sysid::FormatDouble(run.episode_id) << ": "
        << (run.diverged() ? "diverged at t = " + sysid::FormatDouble(*run.divergence_time)
                           : std::string("no divergence"));
    if (model.time() == sysid::TimeKind::kContinuous) {
      out << "; integrator " << run.method
          << (run.method_reason.empty() ? "" : " (" + run.method_reason + ")");
    }
    out << "\n";
  }
  return out.str();
}

// One table per state; with a baseline, its numbers beside the model's, both scored on the samples
// where both predictions exist (validation::CompareWithBaseline). A '*' after a count marks a row
// where that is fewer samples than a model has alone; the own scores follow the table.
std::string HumanReport(const CompareArgs& args, const sysid::SparseModel& model,
                        const sysid::Trajectory& data, const validation::Comparison& result,
                        const validation::BaselineComparison* paired) {
  std::ostringstream out;
  out << (model.time() == sysid::TimeKind::kContinuous ? "Continuous" : "Discrete") << " model "
      << args.model << " against " << args.data << ": " << data.num_samples() << " samples in "
      << data.episodes.size() << " episode(s); the first " << std::max<long>(result.prediction.skip, 1)
      << " sample(s) of each episode are not scored (sample 0 is every prediction's initial "
         "condition); control hold "
      << integrators::ToString(result.prediction.control_hold);
  if (model.time() == sysid::TimeKind::kContinuous) {
    out << "; k-step windows by " << validation::ToString(result.prediction.window_integrator);
    if (result.prediction.window_integrator == validation::WindowIntegrator::kRk4) {
      out << " (" << result.rk4_substeps << " sub-step" << (result.rk4_substeps == 1 ? "" : "s")
          << " per sample"
          << (result.prediction.rk4_substeps == 0 ? ", automatic: agrees with twice as many to "
                                                    "1e-9 of each state's range"
                                                  : "")
          << ")";
    }
  }
  out << "\n";
  if (paired) {
    out << "baseline: " << args.baseline
        << "; both models are scored on the same samples, those where both predictions exist\n";
  }
  for (std::size_t s = 0; s < result.states.size(); ++s) {
    const validation::StateComparison& own = result.states[s];
    const validation::PairedState* pair = nullptr;
    const validation::StateComparison* own_old = nullptr;
    if (paired) {
      for (const auto& p : paired->states) {
        if (p.name == own.name) pair = &p;
      }
      for (const auto& b : paired->baseline.states) {
        if (b.name == own.name) own_old = &b;
      }
    }
    // The model's metrics of the table: on the common samples beside a baseline, else its own.
    const validation::StateComparison& state = pair ? pair->model : own;
    out << "\n" << state.name << "\n  " << std::left << std::setw(12) << "prediction" << std::right
        << std::setw(12) << "fit [%]" << std::setw(14) << "RMSE";
    if (pair) out << std::setw(14) << "base fit [%]" << std::setw(14) << "base RMSE";
    out << std::setw(10) << "samples" << "\n";
    std::ostringstream footnotes;
    // m and b: the paired metrics; own_m and own_b: each model's alone.
    auto line = [&](const std::string& label, const validation::ErrorMetrics& m,
                    const validation::ErrorMetrics* b, const validation::ErrorMetrics& own_m,
                    const validation::ErrorMetrics* own_b) {
      out << "  " << std::left << std::setw(12) << label << std::right
          << Cell(m.fit_percent, 12, 5) << Cell(m.rmse, 14, 5);
      bool fewer = false;
      if (b) {
        out << Cell(b->fit_percent, 14, 5) + Cell(b->rmse, 14, 5);
        fewer = own_b && (own_m.samples != m.samples || own_b->samples != b->samples);
      }
      out << std::setw(10) << m.samples << (fewer ? "*" : "") << "\n";
      if (fewer) {
        footnotes << "  * " << label << ", each alone: model fit " << Cell(own_m.fit_percent, 0, 5)
                  << " %, RMSE " << Cell(own_m.rmse, 0, 5) << " (" << own_m.samples
                  << " samples); baseline fit " << Cell(own_b->fit_percent, 0, 5) << " %, RMSE "
                  << Cell(own_b->rmse, 0, 5) << " (" << own_b->samples << " samples)\n";
      }
    };
    line("one-step", state.one_step, pair ? &pair->baseline.one_step : nullptr, own.one_step,
         own_old ? &own_old->one_step : nullptr);
    for (std::size_t h = 0; h < result.horizons.size(); ++h) {
      if (result.horizons[h] == 1) continue;  // the one-step row, by construction (same windows)
      line(std::to_string(result.horizons[h]) + "-step", state.k_step[h],
           pair ? &pair->baseline.k_step[h] : nullptr, own.k_step[h],
           own_old ? &own_old->k_step[h] : nullptr);
    }
    line("free run", state.simulation, pair ? &pair->baseline.simulation : nullptr,
         own.simulation, own_old ? &own_old->simulation : nullptr);
    out << footnotes.str();
    if (std::isfinite(state.derivative_r_squared)) {
      out << "  derivative R^2 " << std::setprecision(6) << state.derivative_r_squared << " ("
          << result.derivative_method
          << (result.derivative_method_recorded ? ", from the model file" : ", --derivative") << ")";
      if (pair && std::isfinite(pair->baseline.derivative_r_squared)) {
        out << "; baseline " << pair->baseline.derivative_r_squared;
      }
      out << "\n";
    }
  }
  out << FreeRunLines(model, result);
  for (const std::string& w : result.warnings) out << "warning: " << w << "\n";
  if (paired) {
    for (const std::string& w : paired->baseline.warnings) {
      out << "warning (baseline): " << w << "\n";
    }
    for (const std::string& note : paired->notes) out << "note: " << note << "\n";
  }
  return out.str();
}

validation::CompareOptions ParseOptions(const CompareArgs& args) {
  validation::CompareOptions options;
  if (!args.horizons.empty()) options.horizons = args.horizons;
  for (int horizon : options.horizons) {
    if (horizon < 1) {
      throw UsageError("--horizon " + std::to_string(horizon) + ": must be >= 1 (samples)");
    }
  }
  options.prediction.control_hold = ParseHoldOption(args.hold, "--hold");
  if (args.skip < 0) throw UsageError("--skip " + std::to_string(args.skip) + ": must be >= 0");
  options.prediction.skip = args.skip;
  if (!(args.divergence_factor >= 0.0) || !std::isfinite(args.divergence_factor)) {
    throw UsageError("--divergence-factor " + sysid::FormatDouble(args.divergence_factor) +
                     ": must be finite and >= 0");
  }
  options.prediction.divergence_factor = args.divergence_factor;
  try {
    options.prediction.window_integrator = validation::ParseWindowIntegrator(args.window_integrator);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--window-integrator ") + e.what());
  }
  try {
    options.prediction.free_run_method = integrators::ParseAdaptiveMethod(args.method);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--method ") + e.what());
  }
  try {
    options.derivative = sysid::ParseDerivativeSpec(args.derivative);
    options.Validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--derivative: ") + e.what());
  }
  return options;
}

void RunCompare(const CompareArgs& args) {
  const validation::CompareOptions options = ParseOptions(args);
  const sysid::SparseModel model = sysid::SparseModel::Load(args.model);
  const sysid::Trajectory data = ReadData(args.data, model, args);
  for (const sysid::Episode& episode : data.episodes) {
    // Sample 0 is the initial condition of every prediction and never scored.
    if (episode.num_samples() <= std::max<long>(args.skip, 1)) {
      const long line = episode.lines.empty() ? 0 : episode.lines.front();
      throw UsageError(args.data + ":" + std::to_string(line) + ": episode " +
                       sysid::FormatDouble(episode.id) + " has " +
                       std::to_string(episode.num_samples()) + " samples; --skip " +
                       std::to_string(args.skip) + " leaves none to score");
    }
  }
  // The report directory is refused (if it is not ours) before the work, nothing written.
  if (!args.report.empty()) sysid::ReportDirectory::Check(args.report);
  // With a baseline, both models are scored on the samples where both predictions exist.
  std::optional<validation::BaselineComparison> paired;
  if (!args.baseline.empty()) {
    const sysid::SparseModel old = sysid::SparseModel::Load(args.baseline);
    paired = validation::CompareWithBaseline(model, data, old, ReadData(args.data, old, args),
                                             options);
  }
  const validation::Comparison result =
      paired ? paired->model : validation::Compare(model, data, options);

  std::string report_note;
  if (!args.report.empty()) {
    const validation::ReportOutcome outcome = validation::WriteReport(result, data, args.report);
    report_note = "report written to " + args.report + " (" + std::to_string(outcome.files.size()) +
                  " files" + (outcome.plots_made ? ", plots included" : "") + ")";
    if (!outcome.note.empty()) report_note += "; " + outcome.note;
  }

  if (args.json) {
    nlohmann::json doc = nlohmann::json::parse(paired ? validation::BaselineComparisonJson(*paired)
                                                      : validation::ComparisonJson(result));
    doc["model"] = args.model;
    doc["data"] = args.data;
    if (paired) doc["baseline"]["model"] = args.baseline;
    if (!args.report.empty()) doc["report"] = args.report;
    std::cout << doc.dump(2) << '\n';
    if (!report_note.empty()) std::cerr << report_note << '\n';
  } else {
    std::cout << HumanReport(args, model, data, result, paired ? &*paired : nullptr);
    if (!report_note.empty()) std::cout << report_note << '\n';
  }
  std::cout.flush();
  // A diverging model is a failure of the method (CLI.md, exit 1), reported after the metrics.
  for (const validation::FreeRun& run : result.free_runs) {
    if (run.diverged()) {
      throw MethodFailure("the free run of episode " + sysid::FormatDouble(run.episode_id) +
                          " diverged at t = " + sysid::FormatDouble(*run.divergence_time));
    }
  }
}

}  // namespace

void AddCompareCommand(CLI::App& app);
namespace {
const CommandRegistration kRegistration{60, &AddCompareCommand};
}  // namespace

void AddCompareCommand(CLI::App& app) {
  auto args = std::make_shared<CompareArgs>();
  CLI::App* cmd = app.add_subcommand(
      "compare", "A model against measurements: one-step, k-step and free-run fit per state");
  cmd->add_option("MODEL", args->model, "Model file (JSON)")->required()->check(CLI::ExistingFile);
  cmd->add_option("DATA", args->data, "CSV with the model's state and control columns")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--horizon", args->horizons,
                  "k-step prediction horizon in samples, repeatable (default 1, 10, 50)");
  cmd->add_option("--report", args->report,
                  "Write CSV files, gnuplot scripts and PNG plots into this directory");
  cmd->add_flag("--json", args->json, "Print one JSON object instead of the tables");
  cmd->add_option("--time", args->time,
                  "Time column (default: the model's provenance.time_column, else t)");
  cmd->add_option("--episode", args->episode, "Episode column");
  cmd->add_option("--hold", args->hold,
                  "Control between samples (continuous models): zoh, or linear for measured "
                  "band-limited inputs")
      ->capture_default_str();
  cmd->add_option("--skip", args->skip,
                  "Samples left out of every metric at the start of each episode")
      ->capture_default_str();
  cmd->add_option("--baseline", args->baseline,
                  "A second model file whose metrics are shown beside the model's, both scored "
                  "on the samples where both predictions exist")
      ->check(CLI::ExistingFile);
  cmd->add_option("--divergence-factor", args->divergence_factor,
                  "A free run diverged once a state leaves [min - f*range, max + f*range] of the data")
      ->capture_default_str();
  cmd->add_option("--derivative", args->derivative,
                  "Derivative method of the derivative R^2 when the model file records none: auto, "
                  "fd (= fd2), fd2, fd4, savgol:WINDOW:ORDER")
      ->capture_default_str();
  cmd->add_option("--window-integrator", args->window_integrator,
                  "Stepper of the k-step windows of continuous models: rk4 (1, 2, 4 or 8 steps per "
                  "sample, the fewest that agree with twice as many to 1e-9 of each state's "
                  "range; event location for sign/abs terms) or cvode")
      ->capture_default_str();
  cmd->add_option("--method", args->method,
                  "Integrator of the free runs of continuous models: auto (ERK, or CVODE BDF for a "
                  "stiff model), erk, bdf or adams")
      ->capture_default_str();
  cmd->callback([args] { RunCompare(*args); });
}

}  // namespace app
