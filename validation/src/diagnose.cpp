#include "validation/diagnose.hpp"

#include <algorithm>
#include <limits>
#include <optional>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "sysid/csv.hpp"
#include "sysid/fit.hpp"
#include "sysid/noise.hpp"

namespace validation {

namespace {

using nlohmann::json;

json Number(double value) { return std::isfinite(value) ? json(value) : json(); }

json BinsJson(const BinnedResidual& binned) {
  json bins = json::array();
  for (const ResidualBin& b : binned.bins) {
    bins.push_back({{"lower", Number(b.lower)},
                    {"upper", Number(b.upper)},
                    {"count", b.count},
                    {"bias", Number(b.bias)},
                    {"rms", Number(b.rms)}});
  }
  return {{"bins", bins},
          {"rms_ratio", Number(binned.rms_ratio)},
          {"bias_changes_sign", binned.bias_changes_sign}};
}

json CorrelogramJson(const Correlogram& c) {
  json values = json::array();
  for (double v : c.values) values.push_back(Number(v));
  return {{"lags", c.lags},
          {"values", values},
          {"bound", c.bound},
          {"significant_lags", c.significant_lags}};
}

// Each user term must be finite on every row, as a fit's --term must be: a term that cannot be
// evaluated (log of a negative value) is refused, not scored as "not significant".
void CheckUserTerms(const sysid::SparseModel& model, const sysid::Trajectory& data,
                    const std::vector<std::string>& terms) {
  if (terms.empty()) return;
  std::vector<std::string> variables = model.state_names();
  variables.insert(variables.end(), model.control_names().begin(), model.control_names().end());
  Eigen::MatrixXd inputs(data.num_samples(), static_cast<Eigen::Index>(variables.size()));
  inputs << data.StackedStates(), data.StackedControls();
  for (const std::string& term : terms) {
    Eigen::MatrixXd values;
    try {
      values = sysid::EvaluateLibrary(sysid::Library::FromStrings({term}), variables, inputs);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("--term '" + term + "': " + e.what());
    }
    for (Eigen::Index i = 0; i < values.rows(); ++i) {
      if (std::isfinite(values(i, 0))) continue;
      long row = i;
      std::string where = data.source;
      for (const sysid::Episode& e : data.episodes) {
        if (row < e.num_samples()) {
          where += row < static_cast<long>(e.lines.size())
                       ? ":" + std::to_string(e.lines[row])
                       : " (episode " + sysid::FormatDouble(e.id) + ", sample " +
                             std::to_string(row + 1) + ")";
          break;
        }
        row -= e.num_samples();
      }
      throw std::invalid_argument(where + ": --term '" + term + "' is " +
                                  sysid::FormatDouble(values(i, 0)) +
                                  " on this row; every term must be finite on the data");
    }
  }
}

// Σ_i RMS(r_i) / RMS(target_i), the targets' scale taken from `scale` (the derivative residuals).
double RelativeError(const ModelResiduals& r, const ModelResiduals& scale) {
  double sum = 0.0;
  for (long i = 0; i < r.residual.cols(); ++i) {
    const double target =
        scale.targets.col(i).norm() / std::sqrt(static_cast<double>(scale.num_rows()));
    const double rms = r.residual.col(i).norm() / std::sqrt(static_cast<double>(r.num_rows()));
    sum += target > 0.0 ? rms / target : 0.0;
  }
  return sum;
}

}  // namespace

const char* ToString(ResidualKind kind) {
  switch (kind) {
    case ResidualKind::kAuto: return "auto";
    case ResidualKind::kDerivative: return "derivative";
    case ResidualKind::kOneStep: return "one-step";
  }
  return "?";
}

ResidualKind ParseResidualKind(std::string_view text) {
  if (text == "auto") return ResidualKind::kAuto;
  if (text == "derivative") return ResidualKind::kDerivative;
  if (text == "one-step") return ResidualKind::kOneStep;
  throw std::invalid_argument("--residual '" + std::string(text) +
                              "': expected auto, derivative or one-step");
}

void DiagnoseOptions::Validate() const {
  if (confirm_top < 0) {
    throw std::invalid_argument("DiagnoseOptions::confirm_top = " + std::to_string(confirm_top) +
                                "; must be >= 0");
  }
  if (confirm_horizon < 1) {
    throw std::invalid_argument("--confirm-horizon " + std::to_string(confirm_horizon) +
                                ": must be >= 1 sample");
  }
  residuals.Validate();
  effects.Validate();
  derivative.Validate();
  for (const std::string& term : effects.user_terms) {
    try {
      sysid::Expression::Parse(term);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("--term: " + std::string(e.what()));
    }
  }
}

namespace {

// The held-out rows' error of predictions (one N_e × n matrix per episode): per state the RMSE
// over those rows' samples divided by the state's standard deviation in the data, combined as the
// RMS over states; +inf when a prediction there is not finite (a diverged run).
double HeldOutError(const sysid::Trajectory& data, const ModelResiduals& residuals,
                    const std::vector<long>& rows, const std::vector<Eigen::MatrixXd>& predicted) {
  const Eigen::MatrixXd stacked = data.StackedStates();
  const int n = data.state_dim();
  double total = 0.0;
  for (int s = 0; s < n; ++s) {
    const double mean = stacked.col(s).mean();
    const double sd =
        std::sqrt((stacked.col(s).array() - mean).square().sum() / std::max<double>(1.0, stacked.rows()));
    double sum = 0.0;
    for (long k : rows) {
      const auto e = static_cast<std::size_t>(residuals.episode[static_cast<std::size_t>(k)]);
      const long sample = residuals.sample[static_cast<std::size_t>(k)];
      const double diff = predicted[e](sample, s) - data.episodes[e].x(sample, s);
      if (!std::isfinite(diff)) return std::numeric_limits<double>::infinity();
      sum += diff * diff;
    }
    const double rmse = std::sqrt(sum / std::max<double>(1.0, static_cast<double>(rows.size())));
    total += sd > 0.0 ? (rmse / sd) * (rmse / sd) : 0.0;
  }
  return std::sqrt(total / std::max(n, 1));
}

struct SimulationErrors {
  double k_step = 0.0;
  double free_run = 0.0;
};

SimulationErrors HeldOutSimulation(const sysid::SparseModel& model, const sysid::Trajectory& data,
                                   const ModelResiduals& residuals, const std::vector<long>& rows,
                                   const DiagnoseOptions& options) {
  SimulationErrors errors;
  const KStepPredictions windows =
      PredictKStep(model, data, {options.confirm_horizon}, options.prediction);
  errors.k_step = HeldOutError(data, residuals, rows, windows.predicted.front());
  std::vector<Eigen::MatrixXd> runs;
  for (const FreeRun& run : SimulateEpisodes(model, data, options.prediction)) {
    runs.push_back(run.states);
  }
  errors.free_run = HeldOutError(data, residuals, rows, runs);
  return errors;
}

// Leaves out the residual rows on a switching surface of the model's sign() terms of the states
// (sysid::SwitchingRowMask, as the fit left them out): there the derivative target is that of the
// stuck state, which sign(g) cannot express, and every later analysis would chase it.
long DropSwitchingRows(const sysid::SparseModel& model, const sysid::NoiseEstimate& noise,
                       ModelResiduals& r) {
  std::vector<std::string> active;
  for (int j = 0; j < model.library().size(); ++j) {
    if ((model.coefficients().row(j).array() != 0.0).any()) active.push_back(model.library().names()[j]);
  }
  if (active.empty()) return 0;
  const std::vector<char> drop =
      sysid::SwitchingRowMask(sysid::Library::FromStrings(active), model.state_names(),
                              model.control_names(), noise.sigma, r.inputs, r.episode_starts);
  const long rows = r.num_rows();
  const long kept = rows - std::count(drop.begin(), drop.end(), 1);
  if (kept == rows || kept < 32) return 0;
  const auto filter = [&](Eigen::MatrixXd& m) {
    if (m.rows() != rows) return;
    Eigen::MatrixXd out(kept, m.cols());
    for (long k = 0, o = 0; k < rows; ++k) {
      if (!drop[static_cast<std::size_t>(k)]) out.row(o++) = m.row(k);
    }
    m = std::move(out);
  };
  filter(r.inputs);
  filter(r.targets);
  filter(r.predicted);
  filter(r.residual);
  filter(r.next_inputs);
  filter(r.step_jacobian_diagonal);
  Eigen::VectorXd time(kept), step(r.step.size() == rows ? kept : 0);
  std::vector<int> episode;
  std::vector<long> sample, starts;
  for (long k = 0, o = 0; k < rows; ++k) {
    if (drop[static_cast<std::size_t>(k)]) continue;
    time[o] = r.time[k];
    if (step.size() > 0) step[o] = r.step[k];
    if (episode.empty() || episode.back() != r.episode[static_cast<std::size_t>(k)]) starts.push_back(o);
    episode.push_back(r.episode[static_cast<std::size_t>(k)]);
    sample.push_back(r.sample[static_cast<std::size_t>(k)]);
    ++o;
  }
  r.time = std::move(time);
  if (step.size() > 0) r.step = std::move(step);
  r.episode = std::move(episode);
  r.sample = std::move(sample);
  r.episode_starts = std::move(starts);
  return rows - kept;
}

// The variables the residual of a structured equation depends on: the two whose binned RMS varies
// most (by at least the findings' ratio, or with a bias that changes sign), in model order.
std::vector<std::string> StructureVariables(const EquationResiduals& eq,
                                            const ResidualOptions& options) {
  std::vector<const BinnedResidual*> ranked;
  for (const BinnedResidual& b : eq.by_variable) {
    if (b.bins.size() >= 2 && (b.rms_ratio >= options.worst_ratio || b.bias_changes_sign)) {
      ranked.push_back(&b);
    }
  }
  std::stable_sort(ranked.begin(), ranked.end(), [](const BinnedResidual* a, const BinnedResidual* b) {
    return a->rms_ratio > b->rms_ratio;
  });
  std::vector<std::string> out;
  for (const BinnedResidual* b : ranked) {
    if (out.size() < 2 && b->variable != "time" && b->variable != "episode") out.push_back(b->variable);
  }
  // In the model's variable order (states, then controls), so that forms print as the library's
  // products do (x*v, not v*x).
  const auto position = [&](const std::string& name) {
    for (std::size_t j = 0; j < eq.by_variable.size(); ++j) {
      if (eq.by_variable[j].variable == name) return j;
    }
    return eq.by_variable.size();
  };
  std::sort(out.begin(), out.end(),
            [&](const std::string& a, const std::string& b) { return position(a) < position(b); });
  return out;
}

// `texts` as the expression grammar prints them, each once, without the model's active terms in
// equation `state` and without those in `exclude`.
std::vector<std::string> NewTerms(const std::vector<std::string>& texts,
                                  const sysid::SparseModel& model, int state,
                                  const std::vector<std::string>& exclude = {}) {
  std::vector<std::string> out;
  for (const std::string& t : texts) {
    const std::string canonical = sysid::Expression::Parse(t).ToString();
    const int row = model.library().IndexOf(canonical);
    if (row >= 0 && model.coefficients()(row, state) != 0.0) continue;
    if (std::find(exclude.begin(), exclude.end(), canonical) != exclude.end()) continue;
    if (std::find(out.begin(), out.end(), canonical) == out.end()) out.push_back(canonical);
  }
  return out;
}

// Powers and products of those variables: a², a³, and with a second variable b: a·b, a²·b, a·b²,
// b², b³ (as the expression grammar prints them), without the model's active terms.
std::vector<std::string> StructureForms(const std::vector<std::string>& variables,
                                        const sysid::SparseModel& model, int state) {
  if (variables.empty()) return {};
  const std::string& a = variables[0];
  std::vector<std::string> texts = {a + "^2", a + "^3"};
  if (variables.size() > 1) {
    const std::string& b = variables[1];
    for (const std::string& t : {a + "*" + b, a + "^2*" + b, a + "*" + b + "^2", b + "^2", b + "^3"}) {
      texts.push_back(t);
    }
  }
  return NewTerms(texts, model, state);
}

// The forms to try next after StructureForms' (`tried`) explained nothing: per variable a⁴, |a|
// and a·|a|, and with a second variable b: a²b² and a·|b|; without the tried and active ones.
std::vector<std::string> NextForms(const std::vector<std::string>& variables,
                                   const sysid::SparseModel& model, int state,
                                   const std::vector<std::string>& tried) {
  std::vector<std::string> texts;
  for (const std::string& v : variables) {
    for (const std::string& t : {v + "^4", "abs(" + v + ")", v + "*abs(" + v + ")"}) {
      texts.push_back(t);
    }
  }
  if (variables.size() > 1) {
    const std::string& a = variables[0];
    const std::string& b = variables[1];
    texts.push_back(a + "^2*" + b + "^2");
    texts.push_back(a + "*abs(" + b + ")");
  }
  return NewTerms(texts, model, state, tried);
}

// Held-out k-step and free-run errors both below this fraction of the first candidate's put a
// candidate first.
constexpr double kClearlyBetter = 0.9;

// The check by simulation of the first significant candidates (DiagnoseOptions::confirm_top),
// and the ranking reordered so that refuted ones follow the confirmed significant ones.
void ConfirmBySimulation(const sysid::SparseModel& model, const sysid::Trajectory& data,
                         const sysid::NoiseEstimate& noise, const ModelResiduals& residuals,
                         const DiagnoseOptions& options, EffectRanking& ranking) {
  if (options.confirm_top == 0) return;
  const std::vector<long> rows = HeldOutRows(residuals.num_rows(), options.effects);
  std::optional<SimulationErrors> before;
  // The first confirm_top; when none of them is confirmed, on down the ranking (up to three times
  // as many), so that the winner is a confirmed candidate whenever one of those is.
  int checked = 0, confirmed = 0;
  for (EffectCandidate& c : ranking.candidates) {
    if (!c.significant) break;
    if (checked >= options.confirm_top && (confirmed > 0 || checked >= 3 * options.confirm_top)) {
      break;
    }
    if (c.family == EffectFamily::kDelay) continue;
    if (!before) before = HeldOutSimulation(model, data, residuals, rows, options);
    // A sign() candidate is refitted as a fit with it would be: off its switching surfaces.
    const std::vector<char> left_out = sysid::SwitchingRowMask(
        sysid::Library::FromStrings({c.term}), model.state_names(), model.control_names(),
        noise.sigma, residuals.inputs, residuals.episode_starts);
    const SimulationErrors after = HeldOutSimulation(
        ModelWithCandidate(model, residuals, c, &left_out), data, residuals, rows, options);
    c.check_horizon = options.confirm_horizon;
    c.k_step_before = before->k_step;
    c.free_run_before = before->free_run;
    c.k_step_after = after.k_step;
    c.free_run_after = after.free_run;
    c.simulation_check =
        SimulationVerdict(before->k_step, after.k_step, before->free_run, after.free_run);
    confirmed += c.simulation_check > 0;
    ++checked;
  }
  // Significant and not refuted, then significant refuted, then the rest (each in its order).
  const auto middle = std::stable_partition(
      ranking.candidates.begin(), ranking.candidates.end(),
      [](const EffectCandidate& c) { return c.significant && c.simulation_check >= 0; });
  const auto confirmed_end = std::stable_partition(
      ranking.candidates.begin(), middle,
      [](const EffectCandidate& c) { return c.simulation_check > 0; });
  // The simulation has the last word where it is clear: a confirmed candidate whose held-out
  // k-step and free-run errors are both below 0.9x those of the first goes first (on the
  // stick-slip drive the smooth tanh(v/ε) explains more of the derivative residual; sign(v)
  // predicts with 0.64x its k-step and 0.1x its free-run error); near-equivalents (sin x and x³ on
  // a small x) keep the order of the regression.
  auto best = ranking.candidates.begin();
  for (auto it = ranking.candidates.begin(); it != confirmed_end; ++it) {
    if (it->k_step_after < kClearlyBetter * best->k_step_after &&
        it->free_run_after < kClearlyBetter * best->free_run_after) {
      best = it;
    }
  }
  if (best != ranking.candidates.begin() && best != confirmed_end) {
    std::rotate(ranking.candidates.begin(), best, best + 1);
  }
}

}  // namespace

int SimulationVerdict(double k_step_before, double k_step_after, double free_run_before,
                      double free_run_after) {
  const auto worse = [](double before, double after) {
    return !(after <= before * (1.0 + kSimulationTolerance)) &&
           !(std::isinf(after) && std::isinf(before));
  };
  return worse(k_step_before, k_step_after) || worse(free_run_before, free_run_after) ? -1 : 1;
}

Diagnosis Diagnose(const sysid::SparseModel& model, const sysid::Trajectory& data,
                   const DiagnoseOptions& options) {
  options.Validate();
  Diagnosis d;
  const bool continuous = model.time() == sysid::TimeKind::kContinuous;
  d.derivative = options.derivative;
  if (const auto recorded = RecordedDerivative(model)) {
    d.derivative = *recorded;
    d.derivative_recorded = true;
  }
  sysid::CheckSamplingMatches(model, data);  // a discrete model at another interval
  CheckUserTerms(model, data, options.effects.user_terms);
  d.num_episodes = static_cast<long>(data.episodes.size());
  d.residuals = ComputeModelResiduals(model, data, d.derivative);
  d.residual_kind = continuous ? "derivative" : "discrete";
  if (continuous && options.residual != ResidualKind::kDerivative) {
    ModelResiduals step = ComputeOneStepResiduals(model, data, options.prediction);
    d.derivative_error = RelativeError(d.residuals, d.residuals);
    d.one_step_error = RelativeError(step, d.residuals);
    if (options.residual == ResidualKind::kOneStep || d.one_step_error < d.derivative_error) {
      d.residuals = std::move(step);
      d.residual_kind = "one-step";
    }
  }
  // Identities by construction (x' = v from `--derive v=d(x)`) are not diagnosed, nor are
  // residuals at rounding level.
  ResidualOptions residual_options = options.residuals;
  if (continuous) {
    for (const sysid::Identity& identity :
         sysid::IdentitiesFrom(model.provenance().derived_columns, model.state_names())) {
      residual_options.identities.push_back(identity.state);
    }
  }
  // One noise estimate of the data serves the switching rows here and the candidates' refits.
  const sysid::NoiseEstimate noise = sysid::EstimateNoise(data, /*spectra=*/false);
  if (continuous) d.switching_rows = DropSwitchingRows(model, noise, d.residuals);
  d.analysis = AnalyseResiduals(d.residuals, residual_options);
  EffectOptions effect_options = options.effects;
  std::vector<std::pair<std::size_t, std::vector<std::string>>> structured;  // equation, forms
  for (std::size_t i = 0; i < d.analysis.size(); ++i) {
    const EquationResiduals& eq = d.analysis[i];
    if (eq.skipped) {
      effect_options.skip_states.push_back(eq.state);
      continue;
    }
    // A structured residual: the forms of the variables it depends on join the candidates.
    const std::vector<std::string> variables = StructureVariables(eq, residual_options);
    // A residual under 1% of its target is left alone: below what a refit can tell from the
    // differentiator's own truncation error on fast signals (fd4 on clean data: ~0.5%).
    if (eq.findings.empty() || variables.empty() || !(eq.rms > 0.01 * eq.target_rms)) continue;
    const std::vector<std::string> forms = StructureForms(variables, model, static_cast<int>(i));
    for (const std::string& f : forms) {
      if (std::find(effect_options.form_terms.begin(), effect_options.form_terms.end(), f) ==
          effect_options.form_terms.end()) {
        effect_options.form_terms.push_back(f);
      }
    }
    structured.push_back({i, forms});
  }
  d.ranking = RankEffects(model, d.residuals, effect_options);
  ConfirmBySimulation(model, data, noise, d.residuals, options, d.ranking);
  // Structured but unexplained: no significant candidate that simulation confirms.
  for (const auto& [i, forms] : structured) {
    const EquationResiduals& eq = d.analysis[i];
    const bool explained = std::any_of(
        d.ranking.candidates.begin(), d.ranking.candidates.end(), [&](const EffectCandidate& c) {
          return c.state == eq.state && c.significant && c.simulation_check >= 0;
        });
    if (explained) continue;
    Diagnosis::Unexplained u{eq.state, StructureVariables(eq, residual_options), forms,
                             eq.findings.front(), {}};
    u.suggested = NextForms(u.variables, model, static_cast<int>(i), forms);
    d.unexplained.push_back(std::move(u));
  }
  d.removals = RankTermRemovals(model, d.residuals, effect_options);
  // The terms the criterion flags: spurious only if dropping them (and refitting) does not make
  // the held-out k-step error worse either. The free-run error is reported but does not decide:
  // on a drifting, marginally stable state (a position under a random force) a spurious spring
  // term lowers it by pulling the run back to the data's mean.
  if (options.confirm_top > 0) {
    const std::vector<long> rows = HeldOutRows(d.residuals.num_rows(), options.effects);
    std::optional<SimulationErrors> with;
    int checked = 0;
    for (TermRemoval& r : d.removals) {
      if (!r.spurious || checked >= options.confirm_top) continue;
      if (!with) with = HeldOutSimulation(model, data, d.residuals, rows, options);
      const SimulationErrors without = HeldOutSimulation(
          ModelWithoutTerm(model, d.residuals, r), data, d.residuals, rows, options);
      r.check_horizon = options.confirm_horizon;
      r.k_step_with = with->k_step;
      r.free_run_with = with->free_run;
      r.k_step_without = without.k_step;
      r.free_run_without = without.free_run;
      r.simulation_check = SimulationVerdict(with->k_step, without.k_step, 1.0, 1.0);
      r.spurious = r.simulation_check > 0;
      ++checked;
    }
  }
  // In an equation whose residual is structured and unexplained the missing effect dominates both
  // fits: removing a real term (a damping) can cost less than the criterion's margin and than the
  // simulation check's 1% (a bump in x left unexplained: the damping's removal raised the 10-step
  // error 0.3% and the free run 60%). There a term is flagged only when its removal does not raise
  // the held-out k-step error at all (a spurious spring on the stick-slip drive: 0.0172 -> 0.0097).
  for (TermRemoval& r : d.removals) {
    const bool unexplained =
        std::any_of(d.unexplained.begin(), d.unexplained.end(),
                    [&](const Diagnosis::Unexplained& u) { return u.state == r.state; });
    if (unexplained && r.spurious) {
      r.spurious = r.simulation_check > 0 && r.k_step_without <= r.k_step_with;
    }
  }
  for (std::size_t j = 0; j < d.ranking.candidates.size(); ++j) {
    const EffectCandidate& c = d.ranking.candidates[j];
    if (!c.significant || c.simulation_check < 0) break;
    if (c.family != EffectFamily::kDelay) {
      d.refit_candidate = j;
      break;
    }
  }
  return d;
}

std::string DiagnosisJson(const Diagnosis& d) {
  json effects = json::array();
  for (const EffectCandidate& c : d.ranking.candidates) {
    json e = {{"state", c.state},
              {"effect", ToString(c.family)},
              {"label", c.label},
              {"term", c.term},
              {"variable", c.variable},
              {"coefficient", Number(c.coefficient)},
              {"significant", c.significant},
              {"err", Number(c.err)},
              {"error_before", Number(c.error_before)},
              {"error_after", Number(c.error_after)},
              {"criterion_change", Number(c.criterion_change)},
              {"simulation_check", c.simulation_check == 0    ? "not checked"
                                   : c.simulation_check > 0 ? "confirmed"
                                                            : "refuted"}};
    if (c.simulation_check != 0) {
      e["check_horizon"] = c.check_horizon;
      e["k_step_error"] = {{"before", Number(c.k_step_before)}, {"after", Number(c.k_step_after)}};
      e["free_run_error"] = {{"before", Number(c.free_run_before)},
                             {"after", Number(c.free_run_after)}};
    }
    if (c.family == EffectFamily::kDelay) e["lag"] = c.lag;
    effects.push_back(e);
  }
  json equations = json::object();
  for (const EquationResiduals& eq : d.analysis) {
    json by_variable = json::object();
    for (const BinnedResidual& b : eq.by_variable) by_variable[b.variable] = BinsJson(b);
    json cross = json::object();
    for (const Correlogram& c : eq.cross_correlation) cross[c.with] = CorrelogramJson(c);
    equations[eq.state] = {{"rms", Number(eq.rms)},
                           {"target_rms", Number(eq.target_rms)},
                           {"by_variable", by_variable},
                           {"by_time", BinsJson(eq.by_time)},
                           {"by_episode", BinsJson(eq.by_episode)},
                           {"autocorrelation", CorrelogramJson(eq.autocorrelation)},
                           {"cross_correlation", cross},
                           {"findings", eq.findings},
                           {"skipped", eq.skipped}};
    if (eq.skipped) equations[eq.state]["skip_reason"] = eq.skip_reason;
  }
  json doc = {{"criterion", ToString(d.ranking.criterion)},
              {"training_rows", d.ranking.training_rows},
              {"held_out_rows", d.ranking.held_out_rows},
              {"effects", effects},
              {"residuals", equations},
              {"significant", d.ranking.winner().has_value()},
              {"residual", d.residual_kind},
              {"rows", d.residuals.num_rows()},
              {"relative_error",
               {{"derivative", Number(d.derivative_error)}, {"one_step", Number(d.one_step_error)}}},
              {"derivative", d.residual_kind == "discrete" ? std::string("none")
                                                           : sysid::ToString(d.derivative)}};
  if (d.refit_candidate) doc["refit_term"] = d.ranking.candidates[*d.refit_candidate].term;
  json removals = json::array();
  for (const TermRemoval& r : d.removals) {
    json e = {{"state", r.state},
              {"term", r.term},
              {"coefficient", Number(r.coefficient)},
              {"error_with", Number(r.error_with)},
              {"error_without", Number(r.error_without)},
              {"criterion_change", Number(r.criterion_change)},
              {"spurious", r.spurious}};
    if (r.simulation_check != 0) {
      e["check_horizon"] = r.check_horizon;
      e["k_step_error"] = {{"with", Number(r.k_step_with)}, {"without", Number(r.k_step_without)}};
      e["free_run_error"] = {{"with", Number(r.free_run_with)},
                             {"without", Number(r.free_run_without)}};
    }
    removals.push_back(e);
  }
  doc["term_removals"] = removals;
  doc["switching_rows_left_out"] = d.switching_rows;
  json unexplained = json::array();
  for (const Diagnosis::Unexplained& u : d.unexplained) {
    unexplained.push_back(
        {{"state", u.state},     {"variables", u.variables}, {"tried", u.tried},
         {"finding", u.finding}, {"suggested", u.suggested}});
  }
  doc["unexplained"] = unexplained;
  json ties = json::array();
  for (std::size_t j : d.ranking.ties()) ties.push_back(d.ranking.candidates[j].term);
  doc["ties"] = ties;
  return doc.dump();
}

}  // namespace validation
