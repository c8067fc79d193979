#pragma once
// The comparison of a model with measurements (`sindy compare`): per state the NRMSE fit and RMSE
// of one-step, k-step and free-run prediction, divergence times, the derivative-fit R² of a
// continuous model, and a report directory with CSV files and gnuplot plots.

#include <Eigen/Core>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "sysid/derivative.hpp"
#include "sysid/model.hpp"
#include "sysid/trajectory.hpp"
#include "validation/prediction.hpp"

namespace validation {

/// Options of Compare().
struct CompareOptions {
  /// k-step horizons [samples], each >= 1 (CLI `--horizon`, default 1, 10, 50). One-step
  /// prediction is always computed as well.
  std::vector<int> horizons = {1, 10, 50};
  /// Control hold, start-up skip, divergence band, window integrator.
  PredictionOptions prediction;
  /// The derivative method for the derivative R² when the model file records none (CLI
  /// `--derivative`); the recorded one wins otherwise.
  sysid::DerivativeOptions derivative;
  /// The "fitting the differentiator" warning fires for a state whose derivative R² is at least
  /// this (dimensionless) while its free-run fit is below `warn_simulation_fit_percent` [%].
  double warn_derivative_r_squared = 0.9;
  double warn_simulation_fit_percent = 50.0;
  /// Throws std::invalid_argument naming the first field that is out of range.
  void Validate() const;
};

/// The metrics of one state.
struct StateComparison {
  std::string name;
  ErrorMetrics one_step;
  std::vector<ErrorMetrics> k_step;  // one per CompareOptions::horizons, in that order
  ErrorMetrics simulation;           // free run from each episode's first state
  /// Continuous models: R² of f(x,u) against the differentiated data; NaN for discrete models.
  double derivative_r_squared = std::numeric_limits<double>::quiet_NaN();
};

/// Everything Compare() found.
struct Comparison {
  sysid::TimeKind time = sysid::TimeKind::kContinuous;
  std::vector<int> horizons;
  std::vector<StateComparison> states;
  /// One per episode, in episode order.
  std::vector<FreeRun> free_runs;
  /// One-step predictions, one N_e × n matrix per episode (for the report files).
  std::vector<Eigen::MatrixXd> one_step;
  /// k-step windows that ended early (non-finite state or CVODE failure).
  long failed_windows = 0;
  /// RK4 sub-steps per sample interval of the k-step windows (continuous models; see
  /// ChooseRk4Substeps), 0 for discrete models and CVODE windows.
  int rk4_substeps = 0;
  /// The derivative method of the R² ("fd4") and whether the model file recorded it.
  std::string derivative_method;
  bool derivative_method_recorded = false;
  PredictionOptions prediction;
  std::vector<std::string> warnings;
  bool any_diverged() const;
};

/// Compares `model` with `data` (whose states and controls must be the model's, in order).
/// Throws std::invalid_argument for invalid options or mismatched signals, and what
/// sysid::StateDerivatives throws for data too short for the derivative method. Divergence is a
/// result (FreeRun::divergence_time, and a warning), not an exception.
Comparison Compare(const sysid::SparseModel& model, const sysid::Trajectory& data,
                   const CompareOptions& options = {});

/// The JSON object text of CLI.md: {"states": {NAME: {"one_step": {"fit_percent", "rmse",
/// "samples"}, "k_step": {"10": {...}, ...}, "simulation": {...}, "derivative_r_squared": R or
/// null}}, "free_runs": [{"episode", "diverged", "divergence_time", "status", "method",
/// "method_reason"}], "free_run_method", "warnings": [...], ...}. Non-finite numbers are written as
/// null.
std::string ComparisonJson(const Comparison& comparison);

/// Which of the two models of CompareWithBaseline().
enum class ComparedModel { kModel, kBaseline };
const char* ToString(ComparedModel which);  // "model", "baseline"

/// A free run that ended before its episode: rows samples_reached .. episode_samples − 1 of
/// FreeRun::states hold a non-finite state, so neither model's free run is scored there.
struct EarlyStop {
  ComparedModel which = ComparedModel::kModel;
  double episode_id = 0.0;
  long samples_reached = 0;  // rows 0 .. samples_reached − 1 hold a finite state (row 0 = x_0)
  long episode_samples = 0;  // the episode's N
  /// The time of row samples_reached − 1, the last sample with a finite state [s].
  double last_time = std::numeric_limits<double>::quiet_NaN();
  integrators::SimulationStatus status = integrators::SimulationStatus::kSuccess;
};

/// One state of the side-by-side table: both models' metrics on their common samples (each
/// ErrorMetrics::samples is the same for the model and the baseline). derivative_r_squared is
/// each model's own (it is computed on the measured states, which every sample has).
struct PairedState {
  std::string name;
  StateComparison model;
  StateComparison baseline;
};

/// Everything CompareWithBaseline() found.
struct BaselineComparison {
  /// Each model scored alone, exactly as Compare() scores it: every metric over that model's own
  /// finite predictions (its "own" score, which differs from the paired one where the other
  /// model's prediction is missing).
  Comparison model;
  Comparison baseline;
  /// The model's states that the baseline has too (by name), in the model's order.
  std::vector<PairedState> states;
  /// The free runs that stopped before their episode ended, the model's first.
  std::vector<EarlyStop> early_stops;
  /// One sentence per early stop: which model, episode, last time, and that both are scored up
  /// to there.
  std::vector<std::string> notes;
};

/// A model beside a baseline (`sindy compare --baseline`), both scored on the same samples.
/// Compares `model` with `data` and `baseline` with `baseline_data` (the same measurements read for
/// the baseline: its own states and controls, in its order), then rescores both: each metric of
/// the side-by-side table (per state present in both models, per prediction kind: one-step, each
/// k-step horizon, free run) sums over the samples k >= max(skip, 1) where the model's prediction
/// AND the baseline's are finite. So when one free run stops early (its state turned non-finite:
/// an integrator failure, an overflow), the other is scored only up to the same sample, and the
/// fit and RMSE of the two columns come from the same measurements. (A run that merely left the
/// divergence band keeps finite states and is scored on, as Compare() scores it.)
/// The two trajectories must have the same episodes with the same sample times; throws
/// std::invalid_argument naming the first difference otherwise, and what Compare() throws.
BaselineComparison CompareWithBaseline(const sysid::SparseModel& model,
                                       const sysid::Trajectory& data,
                                       const sysid::SparseModel& baseline,
                                       const sysid::Trajectory& baseline_data,
                                       const CompareOptions& options = {});

/// The JSON object text of `sindy compare --baseline --json` (CLI.md): ComparisonJson(model) whose
/// "states" hold the paired metrics (the common samples; a state the baseline lacks keeps its own)
/// plus "own_states" (each state's own metrics, as ComparisonJson writes them), "baseline": the
/// same for the baseline, "early_stops": [{"run": "model"|"baseline", "episode", "samples_reached",
/// "episode_samples", "last_time", "status"}] and "notes": [...].
std::string BaselineComparisonJson(const BaselineComparison& comparison);

/// What WriteReport produced.
struct ReportOutcome {
  std::vector<std::string> files;  // names inside the directory
  bool plots_made = false;         // false when gnuplot is missing or failed
  std::string note;                // why plots were skipped, if they were
};

/// Writes the report directory `dir`: metrics.csv (state, prediction, fit_percent, rmse,
/// samples), series.csv (per sample: episode, time, and per state the measured, free-run,
/// one-step values and the free-run residual measured − simulated), series.dat (the same for
/// gnuplot, episodes separated by blank lines), one gnuplot script plot_<state>.gp per state and,
/// when the `gnuplot` binary is on PATH, its PNG (measured vs simulated above, residual below).
/// Everything is written into a sibling directory DIR.tmp-XXXXXX that is then renamed to `dir`
/// (an existing `dir` is replaced only after the new one is complete). Throws std::runtime_error
/// naming the path when a file cannot be written or `dir` exists and is not a directory.
ReportOutcome WriteReport(const Comparison& comparison, const sysid::Trajectory& data,
                          const std::filesystem::path& dir);

}  // namespace validation
