#include "validation/simulation.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "sysid/csv.hpp"
#include "sysid/fit.hpp"

namespace validation {

void SimulationOptions::Validate() const {
  // (A negative steps with t_end is reported as a bad steps, below.)
  if (steps && *steps >= 0 && t_end) {
    throw std::invalid_argument("give at most one of --steps and --t-end");
  }
  if (steps && *steps < 1) {
    throw std::invalid_argument("--steps " + std::to_string(*steps) + ": must be >= 1");
  }
  if (!std::isnan(dt) && !(dt > 0.0 && std::isfinite(dt))) {
    throw std::invalid_argument("--dt " + sysid::FormatDouble(dt) +
                                ": must be a finite number > 0");
  }
  try {
    integrator.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("--rtol/--atol: ") + e.what());
  }
}

std::vector<SimulationRun> RunsFromData(const sysid::Trajectory& data) {
  std::vector<SimulationRun> runs;
  for (const sysid::Episode& e : data.episodes) {
    if (e.num_samples() == 0) {
      throw std::invalid_argument(data.source + ": episode " + sysid::FormatDouble(e.id) +
                                  " has no samples");
    }
    runs.push_back({e.id, e.x.row(0).transpose(), e.t, e.u});
  }
  return runs;
}

namespace {

// t_k = k·dt, k = 0..steps (steps from options.steps or t_end), with zero controls.
void SetGrid(const sysid::SparseModel& model, const SimulationOptions& options,
             SimulationRun& run) {
  const double dt = !std::isnan(options.dt) ? options.dt : model.dt();
  if (!(dt > 0.0)) throw std::invalid_argument("the model has no sampling interval; give --dt");
  long steps = 0;
  if (options.steps) {
    steps = *options.steps;
  } else {
    if (!options.t_end) throw std::invalid_argument("give --steps N or --t-end T");
    if (!(*options.t_end > 0.0)) throw std::invalid_argument("--t-end must be > 0");
    steps = static_cast<long>(std::floor(*options.t_end / dt + 1e-9));
    if (steps < 1) {
      throw std::invalid_argument("--t-end is shorter than one step of " +
                                  sysid::FormatDouble(dt));
    }
  }
  run.times.resize(steps + 1);
  for (long k = 0; k <= steps; ++k) run.times[k] = static_cast<double>(k) * dt;
  run.controls = Eigen::MatrixXd::Zero(steps + 1, model.control_dim());
}

// The first steps + 1 samples, or those up to t_0 + t_end.
void CutToSpan(const SimulationOptions& options, SimulationRun& run) {
  long keep = run.times.size();
  if (options.steps) {
    if (*options.steps + 1 > keep) {
      throw std::invalid_argument("--steps " + std::to_string(*options.steps) +
                                  ": the data has only " + std::to_string(keep - 1) + " steps");
    }
    keep = *options.steps + 1;
  } else if (options.t_end) {
    keep = 0;
    while (keep < run.times.size() && run.times[keep] <= run.times[0] + *options.t_end + 1e-12) {
      ++keep;
    }
  }
  run.times.conservativeResize(keep);
  run.controls.conservativeResize(std::min<long>(run.controls.rows(), keep), run.controls.cols());
}

// The sentence of a failed run (SimulationOnData::message).
std::string FailureMessage(const sysid::SparseModel& model, const SimulationRun& run,
                           const integrators::SimulationResult& r, bool several) {
  std::ostringstream message;
  message << "the simulation" << (several ? " of episode " + sysid::FormatDouble(run.episode) : "")
          << " stopped at t = " << sysid::FormatDouble(r.time_reached) << " ("
          << integrators::ToString(r.status) << (r.message.empty() ? "" : ": " + r.message) << ")";
  if (r.states.rows() > 0) {
    message << "; last state:";
    for (int k = 0; k < model.state_dim(); ++k) {
      message << ' ' << model.state_names()[k] << '=' << r.states(r.states.rows() - 1, k);
    }
  }
  message << "; " << r.times.size() << " samples were computed before";
  return message.str();
}

void CheckRuns(const sysid::SparseModel& model, const std::vector<SimulationRun>& runs,
               const sysid::Trajectory* measured) {
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const SimulationRun& run = runs[i];
    if (run.x0.size() != model.state_dim() || run.controls.cols() != model.control_dim()) {
      std::ostringstream message;
      message << "run " << i << ": the initial state has " << run.x0.size()
              << " values and the controls " << run.controls.cols()
              << " columns; the model has " << model.state_dim() << " states and "
              << model.control_dim() << " controls";
      throw std::invalid_argument(message.str());
    }
  }
  if (measured && (measured->episodes.size() != runs.size() ||
                   measured->state_names != model.state_names())) {
    const auto names = [](const std::vector<std::string>& list) {
      std::string text;
      for (const std::string& name : list) text += (text.empty() ? "" : ", ") + name;
      return text;
    };
    std::ostringstream message;
    message << measured->source << ": " << measured->episodes.size() << " episodes of ("
            << names(measured->state_names) << ") to score " << runs.size()
            << " runs against; expected one episode per run, of the model's states ("
            << names(model.state_names()) << ")";
    throw std::invalid_argument(message.str());
  }
}

// The free-run error of each state: ScorePredictions over the samples each run reached.
std::vector<ErrorMetrics> Score(const sysid::Trajectory& measured,
                                const std::vector<integrators::SimulationResult>& results,
                                long skip) {
  std::vector<Eigen::MatrixXd> predicted;
  for (std::size_t i = 0; i < results.size(); ++i) {
    const sysid::Episode& e = measured.episodes[i];
    const Eigen::MatrixXd& states = results[i].states;
    predicted.push_back(
        Eigen::MatrixXd::Constant(e.num_samples(), measured.state_dim(), std::nan("")));
    const long rows = std::min<long>(states.rows(), e.num_samples());
    predicted.back().topRows(rows) = states.topRows(rows);
  }
  return ScorePredictions(measured, predicted, skip);
}

}  // namespace

void SetSampleTimes(const sysid::SparseModel& model, const SimulationOptions& options,
                    std::vector<SimulationRun>& runs) {
  for (SimulationRun& run : runs) {
    if (run.times.size() == 0) {
      SetGrid(model, options, run);
    } else {
      CutToSpan(options, run);
    }
  }
}

SimulationOnData SimulateRuns(const sysid::SparseModel& model,
                              const std::vector<SimulationRun>& runs,
                              const SimulationOptions& options,
                              const sysid::Trajectory* measured) {
  options.Validate();
  CheckRuns(model, runs, measured);
  const int n = model.state_dim();
  const bool several = runs.size() > 1;
  SimulationOnData out;
  if (several) out.columns.push_back("episode");
  out.columns.push_back("t");
  for (const std::string& name : model.state_names()) out.columns.push_back(name);

  long total = 0;
  for (const SimulationRun& run : runs) {
    out.runs.push_back(model.Simulate(run.x0, run.times, run.controls, options.integrator));
    const integrators::SimulationResult& r = out.runs.back();
    total += r.times.size();
    if (!r.ok() && out.message.empty()) {
      out.status = r.status;
      out.message = FailureMessage(model, run, r, several);
    }
  }
  out.values.resize(total, static_cast<Eigen::Index>(out.columns.size()));
  long row = 0;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const integrators::SimulationResult& r = out.runs[i];
    for (Eigen::Index k = 0; k < r.times.size(); ++k, ++row) {
      int c = 0;
      if (several) out.values(row, c++) = runs[i].episode;
      out.values(row, c++) = r.times[k];
      for (int s = 0; s < n; ++s) out.values(row, c++) = r.states(k, s);
    }
  }
  if (measured && options.skip >= 0) out.error = Score(*measured, out.runs, options.skip);
  return out;
}

SimulationOnData SimulateOnData(const sysid::SparseModel& model, const sysid::Trajectory& data,
                                const SimulationOptions& options) {
  if (data.state_names != model.state_names() || data.control_names != model.control_names()) {
    throw std::invalid_argument(data.source +
                                ": the data's states and controls are not the model's");
  }
  sysid::CheckSamplingMatches(model, data);
  options.Validate();
  std::vector<SimulationRun> runs = RunsFromData(data);
  SetSampleTimes(model, options, runs);
  return SimulateRuns(model, runs, options, &data);
}

}  // namespace validation
