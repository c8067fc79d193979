#include "validation/compare.hpp"
#include "sysid/files.hpp"
#include "sysid/fit.hpp"

#include <unistd.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "sysid/csv.hpp"

namespace validation {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

nlohmann::json Number(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

nlohmann::json MetricsJson(const ErrorMetrics& metrics) {
  return {{"fit_percent", Number(metrics.fit_percent)},
          {"rmse", Number(metrics.rmse)},
          {"samples", metrics.samples}};
}

// A state name as a file name: letters, digits, '-' and '_' kept, anything else '_'.
std::string FileStem(const std::string& name) {
  std::string stem;
  for (char c : name) {
    const bool keep = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                      c == '-' || c == '_';
    stem += keep ? c : '_';
  }
  return stem.empty() ? "state" : stem;
}

std::string ShellQuote(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) {
    if (c == '\'') {
      quoted += "'\\''";
    } else {
      quoted += c;
    }
  }
  return quoted + "'";
}

// gnuplot's string literal: double quotes with '\' and '"' escaped.
std::string GnuplotString(const std::string& text) {
  std::string quoted = "\"";
  for (char c : text) {
    if (c == '\\' || c == '"') quoted += '\\';
    quoted += c;
  }
  return quoted + "\"";
}

bool OnPath(const std::string& program) {
  const char* path = std::getenv("PATH");
  if (path == nullptr) return false;
  std::istringstream dirs(path);
  for (std::string dir; std::getline(dirs, dir, ':');) {
    if (dir.empty()) continue;
    const std::filesystem::path candidate = std::filesystem::path(dir) / program;
    if (::access(candidate.c_str(), X_OK) == 0) return true;
  }
  return false;
}

void WriteText(const std::filesystem::path& path, const std::string& text) {
  sysid::WriteFileAtomically(path, text);
}

// Four significant digits, for plot titles.
std::string Rounded(double value) {
  std::ostringstream out;
  out.precision(4);
  out << value;
  return out.str();
}

std::string HorizonKey(int horizon) { return std::to_string(horizon); }

// {"one_step", "k_step": {"10": ...}, "simulation", "derivative_r_squared"} of one state.
nlohmann::json StateJson(const StateComparison& state, const std::vector<int>& horizons) {
  nlohmann::json k_step = nlohmann::json::object();
  for (std::size_t h = 0; h < horizons.size(); ++h) {
    k_step[HorizonKey(horizons[h])] = MetricsJson(state.k_step[h]);
  }
  return {{"one_step", MetricsJson(state.one_step)},
          {"k_step", k_step},
          {"simulation", MetricsJson(state.simulation)},
          {"derivative_r_squared", Number(state.derivative_r_squared)}};
}

}  // namespace

void CompareOptions::Validate() const {
  if (horizons.empty()) {
    throw std::invalid_argument("CompareOptions::horizons is empty; give at least one horizon");
  }
  for (int horizon : horizons) {
    if (horizon < 1) {
      throw std::invalid_argument("CompareOptions::horizons contains " + std::to_string(horizon) +
                                  "; every horizon must be >= 1");
    }
  }
  prediction.Validate();
  derivative.Validate();
  if (!std::isfinite(warn_derivative_r_squared)) {
    throw std::invalid_argument("CompareOptions::warn_derivative_r_squared is not finite");
  }
  if (!std::isfinite(warn_simulation_fit_percent)) {
    throw std::invalid_argument("CompareOptions::warn_simulation_fit_percent is not finite");
  }
}

bool Comparison::any_diverged() const {
  for (const FreeRun& run : free_runs) {
    if (run.diverged()) return true;
  }
  return false;
}

namespace {

// A comparison with the k-step predictions it scored (its one-step predictions and free runs are
// in the Comparison), so that CompareWithBaseline can rescore them on common samples.
struct ScoredComparison {
  Comparison comparison;
  std::vector<std::vector<Eigen::MatrixXd>> k_step;  // [horizon][episode], N_e × n each
};

ScoredComparison CompareKeepingPredictions(const sysid::SparseModel& model,
                                           const sysid::Trajectory& data,
                                           const CompareOptions& options) {
  options.Validate();
  sysid::CheckSamplingMatches(model, data);
  ScoredComparison scored;
  Comparison& result = scored.comparison;
  result.time = model.time();
  result.horizons = options.horizons;
  result.prediction = options.prediction;
  const int n = model.state_dim();
  const long skip = options.prediction.skip;

  // One pass of windows serves one-step and every k-step horizon.
  std::vector<int> horizons = options.horizons;
  horizons.push_back(1);
  KStepPredictions windows = PredictKStep(model, data, horizons, options.prediction);
  result.failed_windows = windows.failed_windows;
  result.rk4_substeps = windows.rk4_substeps;
  result.one_step = windows.predicted.back();
  const std::vector<ErrorMetrics> one_step = ScorePredictions(data, result.one_step, skip);
  std::vector<std::vector<ErrorMetrics>> k_step;
  for (std::size_t h = 0; h < options.horizons.size(); ++h) {
    k_step.push_back(ScorePredictions(data, windows.predicted[h], skip));
    scored.k_step.push_back(std::move(windows.predicted[h]));
  }

  result.free_runs = SimulateEpisodes(model, data, options.prediction);
  std::vector<Eigen::MatrixXd> simulated;
  for (const FreeRun& run : result.free_runs) simulated.push_back(run.states);
  const std::vector<ErrorMetrics> simulation = ScorePredictions(data, simulated, skip);

  Eigen::VectorXd r_squared = Eigen::VectorXd::Constant(n, kNaN);
  if (model.time() == sysid::TimeKind::kContinuous) {
    const std::optional<sysid::DerivativeOptions> recorded = RecordedDerivative(model);
    const sysid::DerivativeOptions method = recorded ? *recorded : options.derivative;
    result.derivative_method = sysid::ToString(method);
    result.derivative_method_recorded = recorded.has_value();
    r_squared = DerivativeRSquared(model, data, method, skip);
  }

  for (int s = 0; s < n; ++s) {
    StateComparison state;
    state.name = model.state_names()[s];
    state.one_step = one_step[s];
    for (const auto& per_horizon : k_step) state.k_step.push_back(per_horizon[s]);
    state.simulation = simulation[s];
    state.derivative_r_squared = r_squared[s];
    // A model that reproduces the differentiated data but not the system: the derivative
    // estimate (noise, smoothing) was learned rather than the dynamics.
    if (std::isfinite(state.derivative_r_squared) &&
        state.derivative_r_squared >= options.warn_derivative_r_squared &&
        !(state.simulation.fit_percent >= options.warn_simulation_fit_percent)) {
      std::ostringstream warning;
      warning << state.name << ": derivative R^2 " << state.derivative_r_squared
              << " but free-run fit " << state.simulation.fit_percent
              << " %: the model fits the differentiator (" << result.derivative_method
              << "), not the system";
      result.warnings.push_back(warning.str());
    }
    result.states.push_back(std::move(state));
  }
  for (const FreeRun& run : result.free_runs) {
    if (!run.diverged()) continue;
    std::ostringstream warning;
    warning << "the free run of episode " << sysid::FormatDouble(run.episode_id)
            << " diverged at t = " << sysid::FormatDouble(*run.divergence_time) << " (sample "
            << *run.divergence_sample << ": "
            << (run.status == integrators::SimulationStatus::kSuccess
                    ? "left the data's range widened by " +
                          sysid::FormatDouble(options.prediction.divergence_factor) + " x range"
                    : std::string(integrators::ToString(run.status)) +
                          (run.message.empty() ? "" : ", " + run.message))
            << ")";
    result.warnings.push_back(warning.str());
  }
  if (result.failed_windows > 0) {
    result.warnings.push_back(std::to_string(result.failed_windows) +
                              " k-step windows ended early (non-finite state or solver failure); "
                              "their samples are not scored");
  }
  return scored;
}

}  // namespace

Comparison Compare(const sysid::SparseModel& model, const sysid::Trajectory& data,
                   const CompareOptions& options) {
  return CompareKeepingPredictions(model, data, options).comparison;
}

std::string ComparisonJson(const Comparison& comparison) {
  nlohmann::json states = nlohmann::json::object();
  for (const StateComparison& state : comparison.states) {
    states[state.name] = StateJson(state, comparison.horizons);
  }
  nlohmann::json runs = nlohmann::json::array();
  for (const FreeRun& run : comparison.free_runs) {
    runs.push_back({{"episode", run.episode_id},
                    {"diverged", run.diverged()},
                    {"divergence_time", run.diverged() ? Number(*run.divergence_time)
                                                       : nlohmann::json(nullptr)},
                    {"status", integrators::ToString(run.status)},
                    {"method", run.method},
                    {"method_reason", run.method_reason}});
  }
  nlohmann::json doc = {
      {"states", states},
      {"time", sysid::ToString(comparison.time)},
      {"free_runs", runs},
      {"skip", comparison.prediction.skip},
      {"hold", integrators::ToString(comparison.prediction.control_hold)},
      {"divergence_factor", comparison.prediction.divergence_factor},
      {"window_integrator", ToString(comparison.prediction.window_integrator)},
      {"free_run_method", integrators::ToString(comparison.prediction.free_run_method)},
      {"failed_windows", comparison.failed_windows},
      {"rk4_substeps", comparison.rk4_substeps},
      {"derivative_method", comparison.derivative_method.empty()
                                ? nlohmann::json(nullptr)
                                : nlohmann::json(comparison.derivative_method)},
      {"warnings", comparison.warnings},
  };
  return doc.dump();
}

const char* ToString(ComparedModel which) {
  switch (which) {
    case ComparedModel::kModel:
      return "model";
    case ComparedModel::kBaseline:
      return "baseline";
  }
  return "?";
}

namespace {

// Throws unless the model's data and the baseline's hold the same samples (the same CSV rows read
// twice, each with its model's columns): same episodes, same sample times.
void CheckSameSamples(const sysid::Trajectory& data, const sysid::Trajectory& baseline_data) {
  const std::string where = "CompareWithBaseline: ";
  const std::string why = "; both models must be scored on the same samples";
  if (data.episodes.size() != baseline_data.episodes.size()) {
    throw std::invalid_argument(where + "the baseline's data has " +
                                std::to_string(baseline_data.episodes.size()) +
                                " episodes but the model's has " +
                                std::to_string(data.episodes.size()) + why);
  }
  for (std::size_t e = 0; e < data.episodes.size(); ++e) {
    const sysid::Episode& episode = data.episodes[e];
    const sysid::Episode& other = baseline_data.episodes[e];
    if (episode.num_samples() != other.num_samples()) {
      throw std::invalid_argument(where + "episode " + sysid::FormatDouble(episode.id) +
                                  " of the baseline's data has " +
                                  std::to_string(other.num_samples()) +
                                  " samples but the model's has " +
                                  std::to_string(episode.num_samples()) + why);
    }
    for (long k = 0; k < episode.num_samples(); ++k) {
      if (episode.t[k] != other.t[k]) {
        throw std::invalid_argument(where + "sample " + std::to_string(k) + " of episode " +
                                    sysid::FormatDouble(episode.id) + " is at t = " +
                                    sysid::FormatDouble(episode.t[k]) + " for the model but t = " +
                                    sysid::FormatDouble(other.t[k]) + " for the baseline" + why);
      }
    }
  }
}

// The column of each of `names` in `others`, -1 where absent.
std::vector<int> Partners(const std::vector<std::string>& names,
                          const std::vector<std::string>& others) {
  std::vector<int> partners;
  for (const std::string& name : names) {
    const auto it = std::find(others.begin(), others.end(), name);
    partners.push_back(it == others.end() ? -1 : static_cast<int>(it - others.begin()));
  }
  return partners;
}

// `predicted` (one N_e × n matrix per episode) with NaN wherever the partner column of `other`
// (partners[s] for column s; -1: none, the column is kept) is not finite: ScorePredictions then
// skips exactly the samples that the other model cannot be scored on.
std::vector<Eigen::MatrixXd> MaskedBy(const std::vector<Eigen::MatrixXd>& predicted,
                                      const std::vector<Eigen::MatrixXd>& other,
                                      const std::vector<int>& partners) {
  assert(predicted.size() == other.size());
  std::vector<Eigen::MatrixXd> masked = predicted;
  for (std::size_t e = 0; e < masked.size(); ++e) {
    assert(masked[e].rows() == other[e].rows());
    for (Eigen::Index s = 0; s < masked[e].cols(); ++s) {
      if (partners[s] < 0) continue;
      for (Eigen::Index k = 0; k < masked[e].rows(); ++k) {
        if (!std::isfinite(other[e](k, partners[s]))) masked[e](k, s) = kNaN;
      }
    }
  }
  return masked;
}

std::vector<Eigen::MatrixXd> FreeRunStates(const Comparison& comparison) {
  std::vector<Eigen::MatrixXd> states;
  for (const FreeRun& run : comparison.free_runs) states.push_back(run.states);
  return states;
}

// Every metric of both models with each prediction masked by the other's: entry s of the result
// for column s of `own` (the model whose metrics these are).
std::vector<StateComparison> ScoreOnCommonSamples(const ScoredComparison& own,
                                                  const ScoredComparison& other,
                                                  const std::vector<int>& partners,
                                                  const sysid::Trajectory& data, long skip) {
  const std::vector<ErrorMetrics> one_step = ScorePredictions(
      data, MaskedBy(own.comparison.one_step, other.comparison.one_step, partners), skip);
  std::vector<std::vector<ErrorMetrics>> k_step;
  for (std::size_t h = 0; h < own.k_step.size(); ++h) {
    k_step.push_back(
        ScorePredictions(data, MaskedBy(own.k_step[h], other.k_step[h], partners), skip));
  }
  const std::vector<ErrorMetrics> simulation = ScorePredictions(
      data, MaskedBy(FreeRunStates(own.comparison), FreeRunStates(other.comparison), partners),
      skip);
  std::vector<StateComparison> states = own.comparison.states;
  for (std::size_t s = 0; s < states.size(); ++s) {
    states[s].one_step = one_step[s];
    for (std::size_t h = 0; h < k_step.size(); ++h) states[s].k_step[h] = k_step[h][s];
    states[s].simulation = simulation[s];
  }
  return states;
}

// The first row of `run` with a non-finite state, if it ends before the episode.
std::optional<EarlyStop> FindEarlyStop(const FreeRun& run, const sysid::Episode& episode,
                                       ComparedModel which) {
  long reached = 0;
  while (reached < run.states.rows() && run.states.row(reached).allFinite()) ++reached;
  if (reached >= episode.num_samples()) return std::nullopt;
  EarlyStop stop;
  stop.which = which;
  stop.episode_id = run.episode_id;
  stop.samples_reached = reached;
  stop.episode_samples = episode.num_samples();
  if (reached > 0) stop.last_time = episode.t[reached - 1];
  stop.status = run.status;
  return stop;
}

std::string EarlyStopNote(const EarlyStop& stop) {
  std::ostringstream note;
  note << "the " << ToString(stop.which) << "'s free run of episode "
       << sysid::FormatDouble(stop.episode_id) << " stopped early";
  if (stop.samples_reached > 0) note << " after t = " << sysid::FormatDouble(stop.last_time);
  note << " (a finite state in " << stop.samples_reached << " of its " << stop.episode_samples
       << " samples";
  if (stop.status != integrators::SimulationStatus::kSuccess) {
    note << "; " << integrators::ToString(stop.status);
  }
  note << "): the free runs of both models are scored only up to there in this episode";
  return note.str();
}

// ComparisonJson(own) with the paired metrics in "states" and the own ones in "own_states".
nlohmann::json SideJson(const Comparison& own, const std::vector<PairedState>& paired,
                        ComparedModel which) {
  nlohmann::json doc = nlohmann::json::parse(ComparisonJson(own));
  doc["own_states"] = doc["states"];
  for (const PairedState& state : paired) {
    doc["states"][state.name] =
        StateJson(which == ComparedModel::kModel ? state.model : state.baseline, own.horizons);
  }
  return doc;
}

}  // namespace

BaselineComparison CompareWithBaseline(const sysid::SparseModel& model,
                                       const sysid::Trajectory& data,
                                       const sysid::SparseModel& baseline,
                                       const sysid::Trajectory& baseline_data,
                                       const CompareOptions& options) {
  options.Validate();
  CheckSameSamples(data, baseline_data);
  const ScoredComparison own = CompareKeepingPredictions(model, data, options);
  const ScoredComparison other = CompareKeepingPredictions(baseline, baseline_data, options);
  const std::vector<int> partners = Partners(model.state_names(), baseline.state_names());
  const std::vector<int> reverse = Partners(baseline.state_names(), model.state_names());
  const long skip = options.prediction.skip;
  const std::vector<StateComparison> paired_model =
      ScoreOnCommonSamples(own, other, partners, data, skip);
  const std::vector<StateComparison> paired_baseline =
      ScoreOnCommonSamples(other, own, reverse, baseline_data, skip);

  BaselineComparison result;
  result.model = own.comparison;
  result.baseline = other.comparison;
  for (std::size_t s = 0; s < partners.size(); ++s) {
    if (partners[s] < 0) continue;
    PairedState state;
    state.name = model.state_names()[s];
    state.model = paired_model[s];
    state.baseline = paired_baseline[partners[s]];
    // The masks are symmetric (both finite), so both sides count the same samples.
    assert(state.model.simulation.samples == state.baseline.simulation.samples);
    assert(state.model.one_step.samples == state.baseline.one_step.samples);
    result.states.push_back(std::move(state));
  }
  for (const auto& [comparison, which] :
       {std::pair{&result.model, ComparedModel::kModel},
        std::pair{&result.baseline, ComparedModel::kBaseline}}) {
    for (std::size_t e = 0; e < comparison->free_runs.size(); ++e) {
      const std::optional<EarlyStop> stop =
          FindEarlyStop(comparison->free_runs[e], data.episodes[e], which);
      if (!stop) continue;
      result.early_stops.push_back(*stop);
      result.notes.push_back(EarlyStopNote(*stop));
    }
  }
  return result;
}

std::string BaselineComparisonJson(const BaselineComparison& comparison) {
  nlohmann::json doc = SideJson(comparison.model, comparison.states, ComparedModel::kModel);
  doc["baseline"] = SideJson(comparison.baseline, comparison.states, ComparedModel::kBaseline);
  nlohmann::json stops = nlohmann::json::array();
  for (const EarlyStop& stop : comparison.early_stops) {
    stops.push_back({{"run", ToString(stop.which)},
                     {"episode", stop.episode_id},
                     {"samples_reached", stop.samples_reached},
                     {"episode_samples", stop.episode_samples},
                     {"last_time", Number(stop.last_time)},
                     {"status", integrators::ToString(stop.status)}});
  }
  doc["early_stops"] = stops;
  doc["notes"] = comparison.notes;
  return doc.dump();
}

ReportOutcome WriteReport(const Comparison& comparison, const sysid::Trajectory& data,
                          const std::filesystem::path& report_dir) {
  namespace fs = std::filesystem;
  // "out/" names the directory "out".
  const fs::path dir = report_dir.filename().empty() ? report_dir.parent_path() : report_dir;
  if (dir.empty()) throw std::invalid_argument("WriteReport: empty report directory name");
  const int n = static_cast<int>(comparison.states.size());
  if (comparison.free_runs.size() != data.episodes.size() ||
      comparison.one_step.size() != data.episodes.size() || data.state_dim() != n) {
    throw std::invalid_argument("WriteReport: the comparison was not made on this data (" +
                                std::to_string(comparison.free_runs.size()) + " runs for " +
                                std::to_string(data.episodes.size()) + " episodes)");
  }
  // Refuses a directory that holds files not of ours before anything is written.
  sysid::ReportDirectory report(dir, "compare");
  const fs::path& staging = report.staging();
  std::error_code error;

  ReportOutcome outcome;
  try {
    // metrics.csv: one row per state and kind of prediction.
    std::ostringstream metrics;
    metrics << "state,prediction,fit_percent,rmse,samples\n";
    auto row = [&](const std::string& state, const std::string& kind, const ErrorMetrics& m) {
      metrics << state << ',' << kind << ','
              << (std::isfinite(m.fit_percent) ? sysid::FormatDouble(m.fit_percent) : "") << ','
              << (std::isfinite(m.rmse) ? sysid::FormatDouble(m.rmse) : "") << ',' << m.samples
              << '\n';
    };
    for (const StateComparison& state : comparison.states) {
      row(state.name, "one_step", state.one_step);
      for (std::size_t h = 0; h < comparison.horizons.size(); ++h) {
        row(state.name, "k_step_" + HorizonKey(comparison.horizons[h]), state.k_step[h]);
      }
      row(state.name, "simulation", state.simulation);
    }
    WriteText(staging / "metrics.csv", metrics.str());
    outcome.files.push_back("metrics.csv");

    // series.csv and series.dat: the time series behind the plots.
    std::vector<std::string> names = {"episode", "t"};
    for (const StateComparison& state : comparison.states) {
      for (const char* suffix : {"_measured", "_simulated", "_one_step", "_residual"}) {
        names.push_back(state.name + suffix);
      }
    }
    const long total = data.num_samples();
    Eigen::MatrixXd series(total, static_cast<Eigen::Index>(names.size()));
    std::ostringstream dat;
    dat << "# episode t";
    for (std::size_t c = 2; c < names.size(); ++c) dat << ' ' << names[c];
    dat << '\n';
    long r = 0;
    for (std::size_t e = 0; e < data.episodes.size(); ++e) {
      const sysid::Episode& episode = data.episodes[e];
      if (e > 0) dat << "\n\n";
      for (long k = 0; k < episode.num_samples(); ++k, ++r) {
        series(r, 0) = episode.id;
        series(r, 1) = episode.t[k];
        for (int s = 0; s < n; ++s) {
          const double measured = episode.x(k, s);
          const double simulated = comparison.free_runs[e].states(k, s);
          series(r, 2 + 4 * s) = measured;
          series(r, 3 + 4 * s) = simulated;
          series(r, 4 + 4 * s) = comparison.one_step[e](k, s);
          series(r, 5 + 4 * s) = measured - simulated;
        }
        for (Eigen::Index c = 0; c < series.cols(); ++c) {
          dat << (c ? " " : "");
          const double v = series(r, c);
          dat << (std::isfinite(v) ? sysid::FormatDouble(v) : "NaN");
        }
        dat << '\n';
      }
    }
    WriteText(staging / "series.csv", sysid::FormatCsv(names, series));
    WriteText(staging / "series.dat", dat.str());
    outcome.files.push_back("series.csv");
    outcome.files.push_back("series.dat");

    // One gnuplot script per state: measured vs simulated, then the residual.
    std::vector<std::string> scripts;
    for (int s = 0; s < n; ++s) {
      const std::string& name = comparison.states[s].name;
      const std::string stem = FileStem(name);
      const int measured_column = 3 + 4 * s;  // gnuplot columns are 1-based
      std::ostringstream gp;
      gp << "# Measured vs free-run simulation of " << name << ", and the residual.\n"
         << "set terminal pngcairo noenhanced size 1200,800\n"
         << "set output " << GnuplotString(stem + ".png") << "\n"
         << "set datafile missing \"NaN\"\n"
         << "set multiplot layout 2,1\n"
         << "set grid\n"
         << "set xlabel \"t [s]\"\n"
         << "set ylabel " << GnuplotString(name) << "\n"
         << "set title " << GnuplotString(name + ": measured and free-run simulated (fit " +
                                          Rounded(comparison.states[s].simulation.fit_percent) +
                                          " %)") << "\n"
         << "plot \"series.dat\" using 2:" << measured_column
         << " with lines lw 1 title \"measured\", \\\n"
         << "     \"series.dat\" using 2:" << measured_column + 1
         << " with lines lw 1 title \"simulated\"\n"
         << "set title " << GnuplotString(name + ": residual measured - simulated") << "\n"
         << "set ylabel " << GnuplotString("residual " + name) << "\n"
         << "plot \"series.dat\" using 2:" << measured_column + 3
         << " with lines lw 1 title \"residual\"\n"
         << "unset multiplot\n";
      const std::string script = "plot_" + stem + ".gp";
      WriteText(staging / script, gp.str());
      outcome.files.push_back(script);
      scripts.push_back(script);
    }

    // The plots, when gnuplot is installed.
    if (!OnPath("gnuplot")) {
      outcome.note = "gnuplot is not on PATH: the scripts are written, the PNG plots were skipped";
    } else {
      outcome.plots_made = true;
      for (std::size_t s = 0; s < scripts.size(); ++s) {
        const std::string command = "cd " + ShellQuote(staging.string()) + " && gnuplot " +
                                    ShellQuote(scripts[s]) + " >/dev/null 2>gnuplot.log";
        const int status = std::system(command.c_str());
        const std::string png = FileStem(comparison.states[s].name) + ".png";
        if (status != 0 || !fs::exists(staging / png)) {
          outcome.plots_made = false;
          outcome.note = "gnuplot failed on " + scripts[s] + " (see gnuplot.log in the report)";
          break;
        }
        outcome.files.push_back(png);
      }
      if (outcome.plots_made) fs::remove(staging / "gnuplot.log", error);
    }

    // Only our own files are replaced; anything else in the directory stays.
    report.Commit();
  } catch (const fs::filesystem_error& e) {
    throw std::runtime_error(dir.string() + ": cannot write the report: " + e.what());
  }
  return outcome;
}

}  // namespace validation
