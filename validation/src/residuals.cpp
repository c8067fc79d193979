#include "validation/residuals.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "sysid/fit.hpp"

namespace validation {

namespace {

std::string Short(double value) {
  std::ostringstream out;
  out.precision(3);
  out << value;
  return out.str();
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& name : names) out += (out.empty() ? "" : ",") + name;
  return out;
}

}  // namespace

ModelResiduals ComputeModelResiduals(const sysid::SparseModel& model, const sysid::Trajectory& data,
                                     const sysid::DerivativeOptions& derivative) {
  if (data.state_names != model.state_names() || data.control_names != model.control_names()) {
    throw std::invalid_argument("ComputeModelResiduals: the data " + data.source + " has states [" +
                                JoinNames(data.state_names) + "] and controls [" +
                                JoinNames(data.control_names) + "]; the model needs states [" +
                                JoinNames(model.state_names()) + "] and controls [" +
                                JoinNames(model.control_names()) + "]");
  }
  sysid::FitOptions options;
  options.time = model.time();
  options.derivative = derivative;
  const sysid::RegressionData regression = sysid::BuildRegression(data, options);

  ModelResiduals out;
  out.state_names = model.state_names();
  out.control_names = model.control_names();
  out.variables = out.state_names;
  out.variables.insert(out.variables.end(), out.control_names.begin(), out.control_names.end());
  if (model.time() == sysid::TimeKind::kContinuous) out.derivative = derivative;
  out.inputs = regression.inputs;
  out.targets = regression.targets;
  const int n = model.state_dim();
  out.predicted =
      model.EvaluateRows(out.inputs.leftCols(n), out.inputs.rightCols(model.control_dim()));
  out.residual = out.targets - out.predicted;
  // The row layout of BuildRegression: every sample of each episode (continuous), or its first
  // N_e − 1 samples (discrete: the pairs (x_k, x_{k+1})), in episode order.
  const long rows = regression.inputs.rows();
  out.time.resize(rows);
  out.episode.reserve(rows);
  out.sample.reserve(rows);
  long row = 0;
  for (std::size_t e = 0; e < data.episodes.size(); ++e) {
    const sysid::Episode& episode = data.episodes[e];
    const long count = model.time() == sysid::TimeKind::kDiscrete
                           ? std::max<long>(episode.num_samples() - 1, 0)
                           : episode.num_samples();
    out.episode_ids.push_back(episode.id);
    if (count == 0) continue;
    out.episode_starts.push_back(row);
    for (long k = 0; k < count; ++k, ++row) {
      out.time[row] = episode.t[k];
      out.episode.push_back(static_cast<int>(e));
      out.sample.push_back(k);
    }
  }
  assert(row == rows);
  return out;
}

ModelResiduals ComputeOneStepResiduals(const sysid::SparseModel& model,
                                       const sysid::Trajectory& data,
                                       const PredictionOptions& options) {
  if (model.time() != sysid::TimeKind::kContinuous) {
    throw std::invalid_argument(
        "ComputeOneStepResiduals: the model is discrete; its regression "
        "residual is already a one-step residual");
  }
  ModelResiduals out;
  out.state_names = model.state_names();
  out.control_names = model.control_names();
  out.variables = out.state_names;
  out.variables.insert(out.variables.end(), out.control_names.begin(), out.control_names.end());
  if (data.state_names != model.state_names() || data.control_names != model.control_names()) {
    throw std::invalid_argument("ComputeOneStepResiduals: the data " + data.source +
                                " has states [" + JoinNames(data.state_names) + "] and controls [" +
                                JoinNames(data.control_names) + "]; the model needs states [" +
                                JoinNames(model.state_names()) + "] and controls [" +
                                JoinNames(model.control_names()) + "]");
  }
  const KStepPredictions predictions = PredictKStep(model, data, {1}, options);
  const int n = model.state_dim(), m = model.control_dim();
  long rows = 0;
  for (const sysid::Episode& e : data.episodes) rows += std::max<long>(e.num_samples() - 1, 0);
  out.inputs.resize(rows, n + m);
  out.next_inputs.resize(rows, n + m);
  out.targets.resize(rows, n);
  out.predicted.resize(rows, n);
  out.time.resize(rows);
  out.step.resize(rows);
  out.step_jacobian_diagonal.resize(rows, n);
  out.one_step = true;
  Eigen::MatrixXd jacobian(n, n);
  long row = 0;
  for (std::size_t e = 0; e < data.episodes.size(); ++e) {
    const sysid::Episode& episode = data.episodes[e];
    out.episode_ids.push_back(episode.id);
    const long count = std::max<long>(episode.num_samples() - 1, 0);
    if (count == 0) continue;
    out.episode_starts.push_back(row);
    const Eigen::MatrixXd& predicted = predictions.predicted[0][e];
    for (long k = 0; k < count; ++k, ++row) {
      const double h = episode.t[k + 1] - episode.t[k];
      out.inputs.row(row).head(n) = episode.x.row(k);
      out.next_inputs.row(row).head(n) = episode.x.row(k + 1);
      if (m > 0) {
        out.inputs.row(row).tail(m) = episode.u.row(k);
        // The control at the end of the step: held (zero-order hold) or the next sample (linear).
        out.next_inputs.row(row).tail(m) =
            options.control_hold == integrators::ControlHold::kZeroOrder ? episode.u.row(k)
                                                                         : episode.u.row(k + 1);
      }
      out.targets.row(row) = (episode.x.row(k + 1) - episode.x.row(k)) / h;
      out.predicted.row(row) = (predicted.row(k + 1) - episode.x.row(k)) / h;
      const Eigen::VectorXd x = episode.x.row(k).transpose();
      const Eigen::VectorXd u =
          m > 0 ? Eigen::VectorXd(episode.u.row(k).transpose()) : Eigen::VectorXd(0);
      model.Jacobian(x.data(), u.data(), jacobian);
      out.step_jacobian_diagonal.row(row) = h * jacobian.diagonal().transpose();
      out.step[row] = h;
      out.time[row] = episode.t[k];
      out.episode.push_back(static_cast<int>(e));
      out.sample.push_back(k);
    }
  }
  out.residual = out.targets - out.predicted;
  return out;
}

BinnedResidual BinResidual(const std::string& variable_name,
                           const Eigen::Ref<const Eigen::VectorXd>& variable,
                           const Eigen::Ref<const Eigen::VectorXd>& residual, int num_bins) {
  if (variable.size() != residual.size()) {
    throw std::invalid_argument("BinResidual: the variable '" + variable_name + "' has " +
                                std::to_string(variable.size()) + " samples but the residual " +
                                std::to_string(residual.size()));
  }
  if (num_bins < 1) {
    throw std::invalid_argument("BinResidual: num_bins = " + std::to_string(num_bins) +
                                "; must be >= 1");
  }
  BinnedResidual out;
  out.variable = variable_name;
  const long n = variable.size();
  if (n == 0) return out;
  std::vector<long> order(n);
  std::iota(order.begin(), order.end(), 0L);
  std::stable_sort(order.begin(), order.end(),
                   [&variable](long a, long b) { return variable[a] < variable[b]; });
  // Bin edges at the quantiles i·n/num_bins, moved forward past ties.
  long begin = 0;
  for (int b = 0; b < num_bins && begin < n; ++b) {
    long end = (b + 1 == num_bins) ? n : (n * (b + 1)) / num_bins;
    end = std::max(end, begin + 1);
    while (end < n && variable[order[end]] == variable[order[end - 1]]) ++end;
    ResidualBin bin;
    bin.lower = variable[order[begin]];
    bin.upper = variable[order[end - 1]];
    bin.count = end - begin;
    double sum = 0.0, sum_squares = 0.0;
    for (long i = begin; i < end; ++i) {
      sum += residual[order[i]];
      sum_squares += residual[order[i]] * residual[order[i]];
    }
    bin.bias = sum / static_cast<double>(bin.count);
    bin.rms = std::sqrt(sum_squares / static_cast<double>(bin.count));
    out.bins.push_back(bin);
    begin = end;
  }
  double low = INFINITY, high = 0.0;
  bool positive = false, negative = false;
  for (const ResidualBin& bin : out.bins) {
    low = std::min(low, bin.rms);
    high = std::max(high, bin.rms);
    const double standard_error = bin.rms / std::sqrt(static_cast<double>(bin.count));
    if (bin.count >= 2 && bin.bias > 3.0 * standard_error) positive = true;
    if (bin.count >= 2 && bin.bias < -3.0 * standard_error) negative = true;
  }
  out.rms_ratio = low > 0.0 ? high / low : (high > 0.0 ? INFINITY : 1.0);
  out.bias_changes_sign = positive && negative;
  return out;
}

Correlogram Correlate(const Eigen::Ref<const Eigen::VectorXd>& a,
                      const Eigen::Ref<const Eigen::VectorXd>& b,
                      const std::vector<long>& episode_starts, int max_lag) {
  if (a.size() != b.size()) {
    throw std::invalid_argument("Correlate: the series have " + std::to_string(a.size()) + " and " +
                                std::to_string(b.size()) + " samples; expected equal lengths");
  }
  if (max_lag < 0) {
    throw std::invalid_argument("Correlate: max_lag = " + std::to_string(max_lag) +
                                "; must be >= 0");
  }
  const long n = a.size();
  Correlogram out;
  out.bound = n > 0 ? 1.96 / std::sqrt(static_cast<double>(n)) : 0.0;
  const Eigen::VectorXd a0 = a.array() - (n > 0 ? a.mean() : 0.0);
  const Eigen::VectorXd b0 = b.array() - (n > 0 ? b.mean() : 0.0);
  const double norm = std::sqrt(a0.squaredNorm() * b0.squaredNorm());
  std::vector<long> starts = episode_starts;
  if (starts.empty() || starts.front() != 0) starts.insert(starts.begin(), 0);
  starts.push_back(n);
  for (int lag = -max_lag; lag <= max_lag; ++lag) {
    double sum = 0.0;
    for (std::size_t e = 0; e + 1 < starts.size(); ++e) {
      // Pairs (k, k − lag) with both inside [starts[e], starts[e+1]).
      const long first = std::max(starts[e], starts[e] + lag);
      const long last = std::min(starts[e + 1], starts[e + 1] + lag);
      for (long k = first; k < last; ++k) sum += a0[k] * b0[k - lag];
    }
    out.lags.push_back(lag);
    out.values.push_back(norm > 0.0 ? sum / norm : 0.0);
  }
  const bool auto_correlation = (&a == &b) || (a.size() == b.size() && a.data() == b.data());
  for (std::size_t j = 0; j < out.lags.size(); ++j) {
    if (auto_correlation && out.lags[j] == 0) continue;
    if (std::abs(out.values[j]) > out.bound) out.significant_lags.push_back(out.lags[j]);
  }
  return out;
}

void ResidualOptions::Validate() const {
  if (num_bins < 1) {
    throw std::invalid_argument("ResidualOptions::num_bins = " + std::to_string(num_bins) +
                                "; must be >= 1");
  }
  if (max_lag < 1) {
    throw std::invalid_argument("ResidualOptions::max_lag = " + std::to_string(max_lag) +
                                "; must be >= 1");
  }
  if (!(worst_ratio > 1.0) || !std::isfinite(worst_ratio)) {
    throw std::invalid_argument("ResidualOptions::worst_ratio = " + Short(worst_ratio) +
                                "; must be finite and > 1");
  }
}

namespace {

// "error 6.1x larger when theta_dot in [-0.2, 0.19] than in the best bin ([1.2, 3.4])".
std::string DescribeWorstBin(const std::string& state, const BinnedResidual& binned) {
  std::size_t worst = 0, best = 0;
  for (std::size_t j = 0; j < binned.bins.size(); ++j) {
    if (binned.bins[j].rms > binned.bins[worst].rms) worst = j;
    if (binned.bins[j].rms < binned.bins[best].rms) best = j;
  }
  const ResidualBin& w = binned.bins[worst];
  const ResidualBin& b = binned.bins[best];
  std::ostringstream out;
  out << state << " equation: error " << Short(binned.rms_ratio) << "x larger when "
      << binned.variable;
  if (worst == 0) {
    out << " <= " << Short(w.upper);
  } else if (worst + 1 == binned.bins.size()) {
    out << " >= " << Short(w.lower);
  } else {
    out << " in [" << Short(w.lower) << ", " << Short(w.upper) << "]";
  }
  out << " (RMS " << Short(w.rms) << ") than in [" << Short(b.lower) << ", " << Short(b.upper)
      << "] (RMS " << Short(b.rms) << ")";
  return out.str();
}

}  // namespace

std::vector<EquationResiduals> AnalyseResiduals(const ModelResiduals& residuals,
                                                const ResidualOptions& options) {
  options.Validate();
  std::vector<EquationResiduals> out;
  const long rows = residuals.num_rows();
  Eigen::VectorXd episode_index(rows);
  for (long k = 0; k < rows; ++k) episode_index[k] = residuals.episode_ids[residuals.episode[k]];
  const int n = static_cast<int>(residuals.state_names.size());
  for (int i = 0; i < n; ++i) {
    EquationResiduals eq;
    eq.state = residuals.state_names[i];
    const Eigen::VectorXd r = residuals.residual.col(i);
    eq.rms = rows > 0 ? std::sqrt(r.squaredNorm() / static_cast<double>(rows)) : 0.0;
    eq.target_rms =
        rows > 0 ? std::sqrt(residuals.targets.col(i).squaredNorm() / static_cast<double>(rows))
                 : 0.0;
    if (std::find(options.identities.begin(), options.identities.end(), eq.state) !=
        options.identities.end()) {
      eq.skipped = true;
      eq.skip_reason = "an identity by construction (a derived column)";
      out.push_back(std::move(eq));
      continue;
    }
    if (eq.rms <= kRoundingLevel * eq.target_rms) {
      std::ostringstream reason;
      reason << "the residual is at rounding level (" << Short(eq.rms / eq.target_rms)
             << " of the target); nothing to diagnose";
      eq.skipped = true;
      eq.skip_reason = reason.str();
      out.push_back(std::move(eq));
      continue;
    }
    for (std::size_t v = 0; v < residuals.variables.size(); ++v) {
      eq.by_variable.push_back(BinResidual(
          residuals.variables[v], residuals.inputs.col(static_cast<long>(v)), r, options.num_bins));
    }
    eq.by_time = BinResidual("time", residuals.time, r, options.num_bins);
    eq.by_episode =
        BinResidual("episode", episode_index, r, static_cast<int>(residuals.episode_ids.size()));
    eq.autocorrelation = Correlate(r, r, residuals.episode_starts, options.max_lag);
    for (std::size_t c = 0; c < residuals.control_names.size(); ++c) {
      const Eigen::VectorXd u = residuals.inputs.col(static_cast<long>(n + c));
      Correlogram cross = Correlate(r, u, residuals.episode_starts, options.max_lag);
      cross.with = residuals.control_names[c];
      eq.cross_correlation.push_back(cross);
    }

    // Findings: the variables along which the error varies most, worst first.
    std::vector<const BinnedResidual*> ranked;
    for (const BinnedResidual& b : eq.by_variable) ranked.push_back(&b);
    ranked.push_back(&eq.by_time);
    if (residuals.episode_ids.size() > 1) ranked.push_back(&eq.by_episode);
    std::stable_sort(ranked.begin(), ranked.end(),
                     [](const BinnedResidual* a, const BinnedResidual* b) {
                       return a->rms_ratio > b->rms_ratio;
                     });
    for (const BinnedResidual* b : ranked) {
      if (b->bins.size() < 2 || !(b->rms_ratio >= options.worst_ratio)) continue;
      eq.findings.push_back(DescribeWorstBin(eq.state, *b));
    }
    for (const BinnedResidual& b : eq.by_variable) {
      if (b.bias_changes_sign) {
        eq.findings.push_back(eq.state + " equation: bias changes sign with " + b.variable +
                              " (a missing term odd in " + b.variable + ")");
      }
    }
    // Whiteness.
    std::vector<int> positive_lags;
    for (int lag : eq.autocorrelation.significant_lags) {
      if (lag > 0) positive_lags.push_back(lag);
    }
    if (!positive_lags.empty()) {
      std::ostringstream text;
      text << eq.state << " equation: the residual is not white (autocorrelation beyond the 95% "
           << "bound at " << positive_lags.size() << " of " << options.max_lag
           << " positive lags, first at " << positive_lags.front()
           << "): missing dynamics, or noise coloured by the derivative filter";
      eq.findings.push_back(text.str());
    }
    for (const Correlogram& cross : eq.cross_correlation) {
      int peak = 0;
      double peak_value = 0.0;
      for (std::size_t j = 0; j < cross.lags.size(); ++j) {
        if (cross.lags[j] > 0 && std::abs(cross.values[j]) > std::abs(peak_value)) {
          peak = cross.lags[j];
          peak_value = cross.values[j];
        }
      }
      if (peak > 0 && std::abs(peak_value) > cross.bound) {
        std::ostringstream text;
        text << eq.state << " equation: the residual correlates with " << cross.with << " " << peak
             << " sample(s) earlier (rho = " << Short(peak_value) << ", bound "
             << Short(cross.bound) << "): the input acts late (a missing delay) or through "
             << "missing input dynamics";
        eq.findings.push_back(text.str());
      }
    }
    out.push_back(std::move(eq));
  }
  return out;
}

}  // namespace validation
