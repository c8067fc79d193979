#pragma once
// Free-run simulation of a model over given time grids or over measured data, with the partial
// result of a run that fails and the free-run error against the data's states: the pipeline of
// `sindy simulate` (docs/CLI.md), for C++ and Python users alike.
//
//   SimulateOnData(model, data, options)   every episode from its first state with its times
//                                           and controls, scored against its states
//   SetSampleTimes + SimulateRuns          any initial states, time grids and controls (the
//                                           runs of SimulateOnData, or of `--x0`)
//
// Error messages name the fields by the `sindy simulate` options they come from (--steps,
// --t-end, --dt, --rtol/--atol).

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "integrators/adaptive.hpp"
#include "integrators/ode.hpp"
#include "sysid/model.hpp"
#include "sysid/trajectory.hpp"
#include "validation/prediction.hpp"

namespace validation {

/// The options of a free-run simulation: steps, t_end and dt set the sample times
/// (SetSampleTimes), skip and integrator the runs and their error (SimulateRuns).
struct SimulationOptions {
  /// How many samples to simulate, at most one of the two: steps + 1 (steps >= 1), or those up
  /// to t_0 + t_end [s] (t_0 = the run's first time). A run with sample times keeps at most all
  /// of them (all without either option); a run without needs one of them.
  std::optional<long> steps;
  std::optional<double> t_end;
  /// The grid interval of runs without sample times [s], finite and > 0; NaN: the model's dt().
  double dt = std::numeric_limits<double>::quiet_NaN();
  /// Free-run error against measured data: the first `skip` samples of each episode are left
  /// out (a start-up window); negative: no error is computed at all.
  long skip = 0;
  /// The integrator of continuous models (discrete models iterate): the method (auto by default:
  /// explicit ERK, or CVODE BDF for a stiff model, integrators/adaptive.hpp), tolerances, control
  /// hold. Each run's result says which method ran (SimulationResult::method, method_reason).
  integrators::AdaptiveOptions integrator;
  /// Throws std::invalid_argument naming the first field that is out of range: "give at most one
  /// of --steps and --t-end", "--steps 0: must be >= 1", "--dt 0: must be a finite number > 0",
  /// "--rtol/--atol: ..." (integrators::AdaptiveOptions::Validate).
  void Validate() const;
};

/// One free run: SparseModel::Simulate's arguments, labelled with the episode it belongs to.
struct SimulationRun {
  /// The episode id (the value of the data's episode column; 0 without one).
  double episode = 0.0;
  /// The initial state (model.state_dim() values).
  Eigen::VectorXd x0;
  /// The sample times, strictly increasing; empty: SetSampleTimes gives the run the grid
  /// t_k = k·dt of SimulationOptions.
  Eigen::VectorXd times;
  /// K × model.control_dim(): row k is applied from times[k] on (zero-order hold unless the
  /// integrator's control_hold says linear).
  Eigen::MatrixXd controls;
};

/// One run per episode of `data`: from its first state, with its times and controls.
std::vector<SimulationRun> RunsFromData(const sysid::Trajectory& data);

/// Sets the sample times of every run as `options` say. A run without times gets the grid
/// t_k = k·dt (dt: options.dt, else model.dt()), k = 0..steps or up to t_end, with zero
/// controls; a run with times is cut to its first steps + 1 samples, or to the samples up to
/// t_0 + t_end (its controls with them). Throws
/// std::invalid_argument: "the model has no sampling interval; give --dt", "give --steps N or
/// --t-end T", "--t-end must be > 0", "--t-end is shorter than one step of 0.05", "--steps 500: the
/// data has only 299 steps".
void SetSampleTimes(const sysid::SparseModel& model, const SimulationOptions& options,
                    std::vector<SimulationRun>& runs);

/// The simulated samples of every run, the first failure, and the free-run error.
struct SimulationOnData {
  /// "episode" (only when there are several runs), "t", then the model's state names.
  std::vector<std::string> columns;
  /// Every sample computed, run after run, one row each in the order of `columns`. A run that
  /// failed contributes the samples computed before the failure (a partial result).
  Eigen::MatrixXd values;
  /// The result of each run, in order: the times reached, the states, status and message.
  std::vector<integrators::SimulationResult> runs;
  /// kSuccess, or the status of the first run that failed.
  integrators::SimulationStatus status = integrators::SimulationStatus::kSuccess;
  /// Empty on success; else the sentence of the first failure: "the simulation[ of episode E]
  /// stopped at t = T (STATUS: what the integrator said); last state: x=1e+300 v=0.5; K samples
  /// were computed before".
  std::string message;
  /// With measured data (and skip >= 0): the free-run error per state (model order), from
  /// validation::ScorePredictions over the samples k >= max(skip, 1) of each episode that the run
  /// reached; ErrorMetrics::samples is 0 for a state with none. Empty otherwise.
  std::vector<ErrorMetrics> error;
  bool ok() const { return status == integrators::SimulationStatus::kSuccess; }
};

/// Simulates every run as it is (the sample times of `runs` are not changed: SetSampleTimes sets
/// them from the options; a run without times is an error) with options.integrator, and when
/// `measured` is given (one episode per run, the model's states, in run order) scores run i
/// against measured->episodes[i] with options.skip. A run that fails does not stop the others;
/// the result says which failed first. Throws std::invalid_argument for invalid options
/// (SimulationOptions::Validate), an initial state or a control matrix of the wrong size,
/// measured data that do not match the runs, and what SparseModel::Simulate throws (e.g. a run
/// without sample times).
SimulationOnData SimulateRuns(const sysid::SparseModel& model,
                              const std::vector<SimulationRun>& runs,
                              const SimulationOptions& options,
                              const sysid::Trajectory* measured = nullptr);

/// The free runs of every episode of `data` (the model's states and controls) from its first
/// state with its times and controls, scored against its states: RunsFromData, SetSampleTimes and
/// SimulateRuns(model, runs, options, &data). Throws as those do, std::invalid_argument when the
/// data's states and controls are not the model's, and std::runtime_error
/// (sysid::CheckSamplingMatches) for a discrete model on data sampled at another interval.
SimulationOnData SimulateOnData(const sysid::SparseModel& model, const sysid::Trajectory& data,
                                const SimulationOptions& options = {});

}  // namespace validation
