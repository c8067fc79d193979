#include "validation/effects.hpp"

#include <Eigen/QR>
#include <algorithm>
#include <cassert>
#include <cctype>
#include <cmath>
#include <map>
#include <sstream>
#include <stdexcept>

#include "sysid/csv.hpp"
#include "sysid/fit.hpp"

namespace validation {

const char* ToString(EffectFamily family) {
  switch (family) {
    case EffectFamily::kViscous:
      return "viscous";
    case EffectFamily::kCoulomb:
      return "coulomb";
    case EffectFamily::kSmoothCoulomb:
      return "coulomb";  // the same effect, smooth form
    case EffectFamily::kStribeck:
      return "stribeck";
    case EffectFamily::kDrag:
      return "drag";
    case EffectFamily::kBias:
      return "bias";
    case EffectFamily::kStiffness:
      return "stiffness";
    case EffectFamily::kGravity:
      return "gravity";
    case EffectFamily::kDeadzone:
      return "deadzone";
    case EffectFamily::kSaturation:
      return "saturation";
    case EffectFamily::kDelay:
      return "delay";
    case EffectFamily::kUser:
      return "user";
    case EffectFamily::kForm:
      return "form";
  }
  return "?";
}
std::ostream& operator<<(std::ostream& os, EffectFamily family) { return os << ToString(family); }

const char* ToString(InformationCriterion criterion) {
  return criterion == InformationCriterion::kBic ? "BIC" : "AICc";
}

InformationCriterion ParseInformationCriterion(std::string_view text) {
  std::string lower(text);
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (lower == "bic") return InformationCriterion::kBic;
  if (lower == "aicc") return InformationCriterion::kAicc;
  throw std::invalid_argument("'" + std::string(text) + "': expected bic or aicc");
}

void EffectOptions::Validate() const {
  auto fail = [](const std::string& field, const std::string& value, const std::string& rule) {
    throw std::invalid_argument("EffectOptions::" + field + " = " + value + "; " + rule);
  };
  if (block_length < 2) fail("block_length", std::to_string(block_length), "must be >= 2");
  if (max_delay < 0) fail("max_delay", std::to_string(max_delay), "must be >= 0");
  if (!(min_criterion_drop >= 0.0) || !std::isfinite(min_criterion_drop)) {
    fail("min_criterion_drop", sysid::FormatDouble(min_criterion_drop), "must be finite and >= 0");
  }
  if (!(min_improvement >= 0.0 && min_improvement < 1.0)) {
    fail("min_improvement", sysid::FormatDouble(min_improvement), "must be in [0, 1)");
  }
}

std::optional<std::size_t> EffectRanking::best_for(const std::string& state) const {
  for (std::size_t j = 0; j < candidates.size(); ++j) {
    if (candidates[j].state == state) return j;
  }
  return std::nullopt;
}

const char* ToString(VariableRole role) {
  switch (role) {
    case VariableRole::kAngle: return "angle";
    case VariableRole::kPosition: return "position";
    case VariableRole::kRate: return "rate";
  }
  return "unknown";
}

std::vector<std::pair<std::string, VariableRole>> RolesFromComments(
    const std::vector<std::pair<long, std::string>>& comments, const std::string& source) {
  std::vector<std::pair<std::string, VariableRole>> roles;
  auto trim = [](std::string_view v) {
    while (!v.empty() && (v.front() == ' ' || v.front() == '\t')) v.remove_prefix(1);
    while (!v.empty() && (v.back() == ' ' || v.back() == '\t')) v.remove_suffix(1);
    return v;
  };
  for (const auto& [line, text] : comments) {
    std::string_view rest = text;
    std::string_view key;
    for (std::string_view k : {"roles:", "role:"}) {
      if (rest.substr(0, k.size()) == k) key = k;
    }
    if (key.empty()) continue;
    rest.remove_prefix(key.size());
    const std::string where = source + ":" + std::to_string(line) + ": ";
    while (!rest.empty()) {
      const std::size_t comma = rest.find(',');
      const std::string_view item = trim(rest.substr(0, comma));
      rest = comma == std::string_view::npos ? std::string_view() : rest.substr(comma + 1);
      if (item.empty()) continue;
      const std::size_t eq = item.find('=');
      if (eq == std::string_view::npos || eq == 0) {
        throw std::invalid_argument(where + "role '" + std::string(item) +
                                    "': expected NAME=angle, NAME=position or NAME=rate");
      }
      try {
        roles.emplace_back(std::string(trim(item.substr(0, eq))),
                           ParseVariableRole(trim(item.substr(eq + 1))));
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(where + "role " + std::string(item) + ": " + e.what());
      }
    }
  }
  return roles;
}

VariableRole ParseVariableRole(std::string_view text) {
  for (const VariableRole role : {VariableRole::kAngle, VariableRole::kPosition, VariableRole::kRate}) {
    if (text == ToString(role)) return role;
  }
  throw std::invalid_argument("'" + std::string(text) + "': expected angle, position or rate");
}

std::optional<std::size_t> EffectRanking::winner() const {
  for (std::size_t j = 0; j < candidates.size(); ++j) {
    if (!candidates[j].significant) break;
    if (candidates[j].simulation_check >= 0) return j;
  }
  return std::nullopt;
}

std::vector<std::size_t> EffectRanking::ties(double margin) const {
  std::vector<std::size_t> out;
  const auto best = winner();
  if (!best) return out;
  const double reference = candidates[*best].criterion_change;
  for (std::size_t j = 0; j < candidates.size(); ++j) {
    if (j == *best || !candidates[j].significant || candidates[j].simulation_check < 0) continue;
    if (std::abs(candidates[j].criterion_change - reference) < margin) out.push_back(j);
  }
  return out;
}

namespace {

// A number for a term's text: 3 significant digits, so the suggested term reads well.
std::string Rounded(double value) {
  std::ostringstream out;
  out.precision(3);
  out << value;
  return sysid::FormatDouble(std::stod(out.str()));
}

double Rms(const Eigen::Ref<const Eigen::VectorXd>& v) {
  return v.size() > 0 ? std::sqrt(v.squaredNorm() / static_cast<double>(v.size())) : 0.0;
}

std::string Canonical(const std::string& text) { return sysid::Expression::Parse(text).ToString(); }

// The effective share of independent samples of a correlated series, 1/(1 + 2 Σ ρ_k) over the
// initial positive autocorrelations (k = 1..max_lag), in [1/(1 + 2·max_lag), 1].
double EffectiveFraction(const Eigen::VectorXd& r, const std::vector<long>& starts, int max_lag) {
  const Correlogram c = Correlate(r, r, starts, max_lag);
  double sum = 0.0;
  for (std::size_t j = 0; j < c.lags.size(); ++j) {
    if (c.lags[j] <= 0) continue;
    if (c.values[j] <= 0.0) break;
    sum += c.values[j];
  }
  return 1.0 / (1.0 + 2.0 * sum);
}

}  // namespace

std::vector<EffectCandidate> EffectCatalogue(const sysid::SparseModel& model,
                                             const ModelResiduals& residuals,
                                             const EffectOptions& options) {
  options.Validate();
  const int n = model.state_dim();
  const int m = model.control_dim();
  // (family, variable, label, term text) before they are assigned to equations.
  struct Proto {
    EffectFamily family;
    std::string variable;
    std::string label;
    std::string term;
    int lag = 0;
  };
  std::vector<Proto> protos;
  protos.push_back({EffectFamily::kBias, "1", "constant bias or offset", "1"});
  // The kinematic structure, when the model shows it: a continuous equation x' = c·v with the one
  // term v (another state) makes x a position and v a velocity. Friction and drag then act on
  // velocities only, stiffness and gravity on positions only; states of neither kind get all.
  std::vector<int> kind(n, 0);  // 1 position, 2 velocity
  if (model.time() == sysid::TimeKind::kContinuous) {
    for (int s = 0; s < n; ++s) {
      int count = 0, term = -1;
      for (int j = 0; j < model.library().size(); ++j) {
        if (model.coefficients()(j, s) != 0.0) {
          ++count;
          term = j;
        }
      }
      if (count != 1) continue;
      const sysid::Expression& e = model.library().terms()[term];
      if (e.kind() != sysid::ExprKind::kVariable) continue;
      const auto it = std::find(model.state_names().begin(), model.state_names().end(), e.name());
      if (it == model.state_names().end() || *it == model.state_names()[s]) continue;
      kind[s] = 1;
      kind[it - model.state_names().begin()] = 2;
    }
  }
  // Declared roles win: 3 angle, 1 position, 2 rate (a declared position is linear: no gravity).
  std::vector<bool> declared(n, false);
  for (const auto& [name, role] : options.roles) {
    const auto it = std::find(model.state_names().begin(), model.state_names().end(), name);
    if (it == model.state_names().end()) {
      throw std::invalid_argument("--role " + name + "=" + ToString(role) +
                                  ": not a state of the model");
    }
    const auto s = it - model.state_names().begin();
    kind[s] = role == VariableRole::kAngle ? 3 : role == VariableRole::kPosition ? 1 : 2;
    declared[s] = true;
  }
  for (int s = 0; s < n; ++s) {
    const std::string& v = model.state_names()[s];
    const double rms = Rms(residuals.inputs.col(s));
    const bool velocity = kind[s] == 0 || kind[s] == 2;
    const bool position = kind[s] != 2;
    const bool rotated = kind[s] == 3 || (position && !declared[s]);
    if (velocity) {
      protos.push_back({EffectFamily::kViscous, v, "viscous damping in " + v, v});
      protos.push_back({EffectFamily::kCoulomb, v, "Coulomb friction in " + v, "sign(" + v + ")"});
      if (rms > 0.0) {
        protos.push_back({EffectFamily::kSmoothCoulomb, v, "smooth Coulomb friction in " + v,
                          "tanh(" + v + "/" + Rounded(0.05 * rms) + ")"});
        protos.push_back({EffectFamily::kStribeck, v, "Stribeck friction in " + v,
                          "sign(" + v + ")*exp(-(" + v + "/" + Rounded(0.2 * rms) + ")^2)"});
      }
      protos.push_back({EffectFamily::kDrag, v, "quadratic drag in " + v, v + "*abs(" + v + ")"});
    }
    if (position) {
      protos.push_back({EffectFamily::kStiffness, v, "cubic stiffness in " + v, v + "^3"});
    }
    if (rotated) {
      protos.push_back({EffectFamily::kGravity, v, "gravity in a rotated frame (sin " + v + ")",
                        "sin(" + v + ")"});
      protos.push_back({EffectFamily::kGravity, v, "gravity in a rotated frame (cos " + v + ")",
                        "cos(" + v + ")"});
    }
  }
  for (int c = 0; c < m; ++c) {
    const std::string& u = model.control_names()[c];
    const double peak = residuals.inputs.col(n + c).cwiseAbs().maxCoeff();
    if (peak > 0.0) {
      for (double share : {0.05, 0.1, 0.2, 0.3}) {
        const std::string d = Rounded(share * peak);
        protos.push_back({EffectFamily::kDeadzone, u, "actuator dead band +-" + d + " on " + u,
                          "(abs(" + u + "+" + d + ")-abs(" + u + "-" + d + "))/2"});
      }
      for (double share : {0.5, 0.7, 0.8, 0.9}) {
        const std::string level = Rounded(share * peak);
        protos.push_back({EffectFamily::kSaturation, u,
                          "actuator saturation at +-" + level + " on " + u,
                          u + "-(abs(" + u + "+" + level + ")-abs(" + u + "-" + level + "))/2"});
      }
    }
    for (int lag = 1; lag <= options.max_delay; ++lag) {
      protos.push_back({EffectFamily::kDelay, u,
                        "input delay of " + std::to_string(lag) + " sample(s) on " + u,
                        u + "[k-" + std::to_string(lag) + "]", lag});
    }
  }
  for (const std::string& text : options.user_terms) {
    const sysid::Expression e = sysid::Expression::Parse(text);
    // Names outside the model's variables are an error now, not at evaluation.
    sysid::CompiledExpressions check({e}, residuals.variables);
    protos.push_back({EffectFamily::kUser, "", "user term " + e.ToString(), e.ToString()});
  }
  for (const std::string& text : options.form_terms) {
    const sysid::Expression e = sysid::Expression::Parse(text);
    sysid::CompiledExpressions check({e}, residuals.variables);
    // A form the catalogue (or a user term) already proposes is that candidate, not a second
    // one: listed twice it would tie with itself.
    const std::string term = Canonical(e.ToString());
    const bool proposed = std::any_of(protos.begin(), protos.end(), [&](const Proto& p) {
      return p.family != EffectFamily::kDelay && Canonical(p.term) == term;
    });
    if (proposed) continue;
    protos.push_back({EffectFamily::kForm, "",
                      "a term outside the catalogue, " + e.ToString(), e.ToString()});
  }

  std::vector<EffectCandidate> out;
  for (int i = 0; i < n; ++i) {
    if (std::find(options.skip_states.begin(), options.skip_states.end(),
                  model.state_names()[static_cast<std::size_t>(i)]) != options.skip_states.end()) {
      continue;
    }
    std::vector<std::string> active;
    for (int j = 0; j < model.library().size(); ++j) {
      if (model.coefficients()(j, i) != 0.0) {
        active.push_back(model.library().terms()[j].ToString());
      }
    }
    for (const Proto& p : protos) {
      const std::string term = p.family == EffectFamily::kDelay ? p.term : Canonical(p.term);
      if (std::find(active.begin(), active.end(), term) != active.end()) continue;
      EffectCandidate c;
      c.state = model.state_names()[i];
      c.state_index = i;
      c.family = p.family;
      c.label = p.label;
      c.term = term;
      c.variable = p.variable;
      c.lag = p.lag;
      out.push_back(c);
    }
  }
  return out;
}

namespace {

// A continuous model's targets are the differentiator's estimate of dx/dt, which smooths a term
// that jumps (sign(v) at v = 0) over the stencil. A candidate φ is put through the same
// operator: integrated along each episode (trapezoid rule) and differentiated with the targets'
// method, so it is compared like with like. Discrete models: φ unchanged.
Eigen::VectorXd ThroughDifferentiator(const Eigen::VectorXd& phi, const ModelResiduals& residuals) {
  if (!residuals.derivative || !phi.allFinite()) return phi;
  Eigen::VectorXd out(phi.size());
  std::vector<long> starts = residuals.episode_starts;
  starts.push_back(residuals.num_rows());
  for (std::size_t e = 0; e + 1 < starts.size(); ++e) {
    const long begin = starts[e], count = starts[e + 1] - starts[e];
    const Eigen::VectorXd t = residuals.time.segment(begin, count);
    Eigen::MatrixXd integral(count, 1);
    integral(0, 0) = 0.0;
    for (long k = 1; k < count; ++k) {
      integral(k, 0) =
          integral(k - 1, 0) + 0.5 * (t[k] - t[k - 1]) * (phi[begin + k] + phi[begin + k - 1]);
    }
    out.segment(begin, count) = sysid::Differentiate(t, integral, *residuals.derivative).col(0);
  }
  return out;
}

}  // namespace

namespace {

// A term's values at the rows (x_k, u_k) and, for one-step residuals, at (x_{k+1}, u_{k+1}).
struct RawColumn {
  Eigen::VectorXd at_k;
  Eigen::VectorXd at_next;  // empty unless residuals.one_step
};

RawColumn Raw(const EffectCandidate& candidate, const ModelResiduals& residuals) {
  RawColumn raw;
  if (candidate.family == EffectFamily::kDelay) {
    const auto it =
        std::find(residuals.variables.begin(), residuals.variables.end(), candidate.variable);
    if (it == residuals.variables.end()) {
      throw std::invalid_argument("CandidateColumn: '" + candidate.variable +
                                  "' is not a variable of the residuals");
    }
    const long column = it - residuals.variables.begin();
    const long rows = residuals.num_rows();
    raw.at_k.resize(rows);
    for (long k = 0; k < rows; ++k) {
      const long back = std::min<long>(candidate.lag, residuals.sample[k]);
      raw.at_k[k] = residuals.inputs(k - back, column);
    }
    if (residuals.one_step) {
      // u[k + 1 − L]: the row L − 1 back, or the next sample itself for L = 1.
      raw.at_next.resize(rows);
      for (long k = 0; k < rows; ++k) {
        const long back = std::min<long>(candidate.lag - 1, residuals.sample[k]);
        raw.at_next[k] =
            back == 0 ? residuals.next_inputs(k, column) : residuals.inputs(k - back + 1, column);
      }
    }
    return raw;
  }
  const sysid::CompiledExpressions compiled({sysid::Expression::Parse(candidate.term)},
                                            residuals.variables);
  Eigen::MatrixXd out;
  compiled.EvaluateColumns(residuals.inputs, out);
  raw.at_k = out.col(0);
  if (residuals.one_step) {
    compiled.EvaluateColumns(residuals.next_inputs, out);
    raw.at_next = out.col(0);
  }
  return raw;
}

// The regressor of a term in equation i as the residual sees it:
//  - one-step residuals: its effect on x̂_{k+1,i} per unit coefficient, divided by h, by the
//    trapezoid rule with the step's own decay:  ((1 + h ∂f_i/∂x_i) φ_k + φ_{k+1}) / 2;
//  - derivative residuals of a continuous model: a candidate through the differentiator (the
//    model's own terms, which the fit used raw, stay raw);
//  - discrete models: φ_k.
Eigen::VectorXd Regressor(const RawColumn& raw, const ModelResiduals& residuals, int i,
                          bool candidate) {
  if (residuals.one_step) {
    return 0.5 * ((1.0 + residuals.step_jacobian_diagonal.col(i).array()) * raw.at_k.array() +
                  raw.at_next.array())
                     .matrix();
  }
  return candidate ? ThroughDifferentiator(raw.at_k, residuals) : raw.at_k;
}

// The regressors of the model's active terms of equation i (N × S).
Eigen::MatrixXd ActiveRegressors(const std::vector<sysid::Expression>& active,
                                 const ModelResiduals& residuals, int i) {
  const long rows = residuals.num_rows();
  if (active.empty()) return Eigen::MatrixXd(rows, 0);
  const sysid::Library library(active);
  Eigen::MatrixXd theta = sysid::EvaluateLibrary(library, residuals.variables, residuals.inputs);
  if (residuals.one_step) {
    const Eigen::MatrixXd next =
        sysid::EvaluateLibrary(library, residuals.variables, residuals.next_inputs);
    for (long j = 0; j < theta.cols(); ++j) {
      theta.col(j) = Regressor({theta.col(j), next.col(j)}, residuals, i, false);
    }
  }
  return theta;
}

// The target the regressors are fitted to: the model's residual plus its active terms' share,
// r_i + Θ_S ξ_S. For derivative and discrete residuals this is the target itself; for one-step
// residuals it is the linearisation of the prediction in the coefficients around the model, so
// that the model's own dynamics are measured by its accurate integration, not the trapezoid rule.
Eigen::VectorXd LinearisedTarget(const sysid::SparseModel& model, const ModelResiduals& residuals,
                                 const Eigen::Ref<const Eigen::MatrixXd>& theta, int i) {
  Eigen::VectorXd xi(theta.cols());
  long a = 0;
  for (int j = 0; j < model.library().size(); ++j) {
    if (model.coefficients()(j, i) != 0.0) xi[a++] = model.coefficients()(j, i);
  }
  assert(a == theta.cols());
  Eigen::VectorXd y = residuals.residual.col(i);
  if (theta.cols() > 0) y += theta * xi;
  return y;
}

}  // namespace

Eigen::VectorXd CandidateColumn(const EffectCandidate& candidate, const ModelResiduals& residuals) {
  return Regressor(Raw(candidate, residuals), residuals, candidate.state_index, true);
}

EffectRanking RankEffects(const sysid::SparseModel& model, const ModelResiduals& residuals,
                          const EffectOptions& options) {
  options.Validate();
  if (residuals.state_names != model.state_names() ||
      residuals.control_names != model.control_names()) {
    throw std::invalid_argument("RankEffects: the residuals are not of this model's signals");
  }
  std::vector<EffectCandidate> candidates = EffectCatalogue(model, residuals, options);
  const long rows = residuals.num_rows();
  // Held-out blocks: every 4th block of `block` rows, with blocks short enough that short records
  // still have several held-out blocks.
  const std::vector<long> test = HeldOutRows(rows, options);
  const std::vector<long> train = TrainingRows(rows, test);
  EffectRanking ranking;
  ranking.criterion = options.criterion;
  ranking.training_rows = static_cast<long>(train.size());
  ranking.held_out_rows = static_cast<long>(test.size());
  if (test.size() < 8 || train.size() < 8) {
    throw std::invalid_argument("RankEffects: " + std::to_string(rows) +
                                " regression rows are too few to hold some out; need >= 32");
  }
  auto take = [](const Eigen::MatrixXd& a, const std::vector<long>& idx) {
    Eigen::MatrixXd out(static_cast<long>(idx.size()), a.cols());
    for (std::size_t k = 0; k < idx.size(); ++k) out.row(static_cast<long>(k)) = a.row(idx[k]);
    return out;
  };

  // Every candidate column, once (equations share terms).
  std::map<std::pair<std::string, int>, RawColumn> columns;
  for (const EffectCandidate& c : candidates) {
    const auto key = std::make_pair(c.family == EffectFamily::kDelay ? c.variable : c.term, c.lag);
    if (!columns.count(key)) columns[key] = Raw(c, residuals);
  }

  const int n = model.state_dim();
  for (int i = 0; i < n; ++i) {
    std::vector<sysid::Expression> active;
    for (int j = 0; j < model.library().size(); ++j) {
      if (model.coefficients()(j, i) != 0.0) active.push_back(model.library().terms()[j]);
    }
    const Eigen::MatrixXd theta = ActiveRegressors(active, residuals, i);
    const Eigen::VectorXd y = LinearisedTarget(model, residuals, theta, i);
    // Column scales, so that the QR sees columns of comparable norm.
    Eigen::VectorXd scale = Eigen::VectorXd::Ones(theta.cols());
    for (long j = 0; j < theta.cols(); ++j) {
      const double norm = theta.col(j).norm();
      if (norm > 0.0) scale[j] = 1.0 / norm;
    }
    const Eigen::MatrixXd a = theta * scale.asDiagonal();
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr_all(a);
    auto project_all = [&](const Eigen::VectorXd& z) -> Eigen::VectorXd {
      if (a.cols() == 0) return z;
      return z - a * qr_all.solve(z);
    };
    const Eigen::MatrixXd a_train = take(a, train), a_test = take(a, test);
    const Eigen::VectorXd y_train = take(y, train), y_test = take(y, test);
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr_train(a_train);
    auto solve_train = [&](const Eigen::VectorXd& z) -> Eigen::VectorXd {
      if (a_train.cols() == 0) return Eigen::VectorXd(0);
      return qr_train.solve(z);
    };
    const Eigen::VectorXd r = project_all(y);
    const double rr = r.squaredNorm();
    const Eigen::VectorXd beta0 = solve_train(y_train);
    const Eigen::VectorXd r_train =
        a_train.cols() ? Eigen::VectorXd(y_train - a_train * beta0) : y_train;
    const Eigen::VectorXd r0_test =
        a_test.cols() ? Eigen::VectorXd(y_test - a_test * beta0) : y_test;
    const double rss0 = r0_test.squaredNorm();
    const double n_test = static_cast<double>(test.size());
    const double floor = 1e-9 * Rms(y);

    for (EffectCandidate& c : candidates) {
      if (c.state_index != i) continue;
      const auto key =
          std::make_pair(c.family == EffectFamily::kDelay ? c.variable : c.term, c.lag);
      const Eigen::VectorXd phi = Regressor(columns.at(key), residuals, i, true);
      c.error_before = std::sqrt(rss0 / n_test);
      c.error_after = c.error_before;
      if (!phi.allFinite()) continue;
      const Eigen::VectorXd phi_perp = project_all(phi);
      const double d = phi_perp.squaredNorm();
      if (!(d > 1e-12 * phi.squaredNorm()) || !(rr > 0.0)) continue;  // already representable
      const double cross = phi_perp.dot(r);
      c.err = cross * cross / (d * rr);
      c.coefficient = cross / d;
      // Refit on the training rows (Frisch-Waugh-Lovell: the new coefficient from the projected
      // column, the old ones corrected), scored on the held-out rows.
      const Eigen::VectorXd phi_train = take(phi, train), phi_test = take(phi, test);
      const Eigen::VectorXd back = solve_train(phi_train);
      const Eigen::VectorXd phi_perp_train =
          a_train.cols() ? Eigen::VectorXd(phi_train - a_train * back) : phi_train;
      const double d_train = phi_perp_train.squaredNorm();
      if (!(d_train > 0.0)) continue;
      const double gamma = phi_perp_train.dot(r_train) / d_train;
      Eigen::VectorXd r1_test = r0_test - gamma * phi_test;
      if (a_test.cols()) r1_test += gamma * (a_test * back);
      const double rss1 = r1_test.squaredNorm();
      c.error_after = std::sqrt(rss1 / n_test);
      // The criterion on the held-out rows, with the log-likelihood counted over the effective
      // number of independent samples of the remaining (correlated) residual.
      const Eigen::VectorXd r_after = r - c.coefficient * phi_perp;
      const double n_eff =
          std::max(2.0, n_test * EffectiveFraction(r_after, residuals.episode_starts, 25));
      const double log_ratio = std::log(std::max(rss1, 1e-300) / std::max(rss0, 1e-300));
      double penalty = std::log(n_eff);
      if (options.criterion == InformationCriterion::kAicc) {
        const double p = static_cast<double>(active.size()) + 1.0;
        auto correction = [n_eff](double k) {
          return 2.0 * k * (k + 1.0) / std::max(n_eff - k - 1.0, 1.0);
        };
        penalty = 2.0 + correction(p) - correction(p - 1.0);
      }
      c.criterion_change = n_eff * log_ratio + penalty;
      c.significant = c.criterion_change < -options.min_criterion_drop &&
                      c.error_after <= (1.0 - options.min_improvement) * c.error_before &&
                      c.error_before > floor;
    }
  }

  // Best first; one candidate per (equation, family, variable): its best parameter or lag.
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const EffectCandidate& a, const EffectCandidate& b) {
                     if (a.significant != b.significant) return a.significant;
                     return a.err > b.err;
                   });
  std::vector<std::tuple<int, EffectFamily, std::string>> seen;
  for (const EffectCandidate& c : candidates) {
    const auto key = std::make_tuple(c.state_index, c.family,
                                     c.family == EffectFamily::kUser ||
                                             c.family == EffectFamily::kForm
                                         ? c.term
                                         : c.variable);
    if (c.family != EffectFamily::kGravity &&
        std::find(seen.begin(), seen.end(), key) != seen.end()) {
      continue;
    }
    seen.push_back(key);
    ranking.candidates.push_back(c);
  }
  return ranking;
}

namespace {

// The refit of the candidate's equation: the active terms' coefficients, then the new term's.
Eigen::VectorXd RefitCoefficients(const sysid::SparseModel& model, const ModelResiduals& residuals,
                                  const EffectCandidate& candidate, Eigen::VectorXd* residual,
                                  const std::vector<char>* left_out = nullptr) {
  const int i = candidate.state_index;
  std::vector<sysid::Expression> active;
  for (int j = 0; j < model.library().size(); ++j) {
    if (model.coefficients()(j, i) != 0.0) active.push_back(model.library().terms()[j]);
  }
  const long rows = residuals.num_rows();
  Eigen::MatrixXd a(rows, static_cast<long>(active.size()) + 1);
  if (!active.empty()) {
    a.leftCols(static_cast<long>(active.size())) = ActiveRegressors(active, residuals, i);
  }
  a.col(a.cols() - 1) = CandidateColumn(candidate, residuals);
  Eigen::VectorXd scale = Eigen::VectorXd::Ones(a.cols());
  for (long j = 0; j < a.cols(); ++j) {
    const double norm = a.col(j).norm();
    if (norm > 0.0) scale[j] = 1.0 / norm;
  }
  const Eigen::MatrixXd scaled = a * scale.asDiagonal();
  const Eigen::VectorXd y = LinearisedTarget(model, residuals, a.leftCols(a.cols() - 1), i);
  Eigen::VectorXd beta;
  if (left_out != nullptr && static_cast<long>(left_out->size()) == rows) {
    const long kept = rows - std::count(left_out->begin(), left_out->end(), 1);
    Eigen::MatrixXd sub(kept, scaled.cols());
    Eigen::VectorXd target(kept);
    for (long k = 0, o = 0; k < rows; ++k) {
      if ((*left_out)[static_cast<std::size_t>(k)]) continue;
      sub.row(o) = scaled.row(k);
      target[o++] = y[k];
    }
    beta = sub.colPivHouseholderQr().solve(target);
  } else {
    beta = scaled.colPivHouseholderQr().solve(y);
  }
  if (residual != nullptr) *residual = y - scaled * beta;
  return scale.cwiseProduct(beta);
}

}  // namespace

std::vector<long> TrainingRows(long rows, const std::vector<long>& test) {
  std::vector<long> train;
  for (long k = 0, t = 0; k < rows; ++k) {
    if (t < static_cast<long>(test.size()) && test[static_cast<std::size_t>(t)] == k) {
      ++t;
    } else {
      train.push_back(k);
    }
  }
  return train;
}

std::vector<long> HeldOutRows(long rows, const EffectOptions& options) {
  const long block = std::max<long>(2, std::min<long>(options.block_length, rows / 16));
  std::vector<long> test;
  for (long k = 0; k < rows; ++k) {
    if ((k / block) % 4 == 3) test.push_back(k);
  }
  return test;
}

sysid::SparseModel ModelWithCandidate(const sysid::SparseModel& model,
                                      const ModelResiduals& residuals,
                                      const EffectCandidate& candidate,
                                      const std::vector<char>* left_out) {
  if (candidate.family == EffectFamily::kDelay) {
    throw std::invalid_argument("ModelWithCandidate: a delay (" + candidate.term +
                                ") is not a library term");
  }
  const Eigen::VectorXd refit = RefitCoefficients(model, residuals, candidate, nullptr, left_out);
  const sysid::Library library =
      model.library().Concatenate(sysid::Library::FromStrings({candidate.term}));
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(library.size(), model.state_dim());
  xi.topRows(model.library().size()) = model.coefficients();
  const int i = candidate.state_index;
  long a = 0;
  for (int j = 0; j < model.library().size(); ++j) {
    if (model.coefficients()(j, i) != 0.0) xi(j, i) = refit[a++];
  }
  const int term = library.IndexOf(candidate.term);
  xi(term, i) = refit[a];
  sysid::SparseModel out(model.time(), model.dt(), model.state_names(), model.control_names(),
                         library, xi);
  out.SetMetadataJson(model.metadata_json());
  return out;
}

namespace {

// The active terms of equation i and their library rows.
void ActiveTerms(const sysid::SparseModel& model, int i, std::vector<sysid::Expression>& terms,
                 std::vector<int>& rows) {
  for (int j = 0; j < model.library().size(); ++j) {
    if (model.coefficients()(j, i) != 0.0) {
      terms.push_back(model.library().terms()[static_cast<std::size_t>(j)]);
      rows.push_back(j);
    }
  }
}

// Least squares of y on the columns of a (scaled to unit norm for the QR), over `rows` (all
// when empty): the coefficients in a's units.
Eigen::VectorXd Solve(const Eigen::MatrixXd& a, const Eigen::VectorXd& y,
                      const std::vector<long>& rows) {
  Eigen::VectorXd scale = Eigen::VectorXd::Ones(a.cols());
  for (long j = 0; j < a.cols(); ++j) {
    const double norm = a.col(j).norm();
    if (norm > 0.0) scale[j] = 1.0 / norm;
  }
  Eigen::MatrixXd sub(rows.empty() ? a.rows() : static_cast<long>(rows.size()), a.cols());
  Eigen::VectorXd target(sub.rows());
  for (long k = 0; k < sub.rows(); ++k) {
    const long r = rows.empty() ? k : rows[static_cast<std::size_t>(k)];
    sub.row(k) = a.row(r).cwiseProduct(scale.transpose());
    target[k] = y[r];
  }
  if (sub.cols() == 0) return Eigen::VectorXd(0);
  return scale.cwiseProduct(sub.colPivHouseholderQr().solve(target));
}

// Σ over `rows` of (y − a β)².
double HeldOutRss(const Eigen::MatrixXd& a, const Eigen::VectorXd& y, const Eigen::VectorXd& beta,
                  const std::vector<long>& rows) {
  double sum = 0.0;
  for (long r : rows) {
    const double e = y[r] - (a.cols() ? a.row(r).dot(beta) : 0.0);
    sum += e * e;
  }
  return sum;
}

// a without column j.
Eigen::MatrixXd Without(const Eigen::MatrixXd& a, long j) {
  Eigen::MatrixXd out(a.rows(), a.cols() - 1);
  for (long c = 0, o = 0; c < a.cols(); ++c) {
    if (c != j) out.col(o++) = a.col(c);
  }
  return out;
}

}  // namespace

std::vector<TermRemoval> RankTermRemovals(const sysid::SparseModel& model,
                                          const ModelResiduals& residuals,
                                          const EffectOptions& options) {
  options.Validate();
  const long rows = residuals.num_rows();
  const std::vector<long> test = HeldOutRows(rows, options);
  const std::vector<long> train = TrainingRows(rows, test);
  std::vector<TermRemoval> out;
  if (test.size() < 8 || train.size() < 8) return out;
  for (int i = 0; i < model.state_dim(); ++i) {
    const std::string& state = model.state_names()[static_cast<std::size_t>(i)];
    if (std::find(options.skip_states.begin(), options.skip_states.end(), state) !=
        options.skip_states.end()) {
      continue;
    }
    std::vector<sysid::Expression> active;
    std::vector<int> library_rows;
    ActiveTerms(model, i, active, library_rows);
    if (active.size() < 2) continue;
    const Eigen::MatrixXd a = ActiveRegressors(active, residuals, i);
    const Eigen::VectorXd y = LinearisedTarget(model, residuals, a, i);
    const Eigen::VectorXd beta = Solve(a, y, train);
    const double rss_with = HeldOutRss(a, y, beta, test);
    Eigen::VectorXd fitted_residual = y - a * Solve(a, y, {});
    const double n_test = static_cast<double>(test.size());
    const double n_eff =
        std::max(2.0, n_test * EffectiveFraction(fitted_residual, residuals.episode_starts, 25));
    for (std::size_t t = 0; t < active.size(); ++t) {
      const Eigen::MatrixXd reduced = Without(a, static_cast<long>(t));
      const double rss_without = HeldOutRss(reduced, y, Solve(reduced, y, train), test);
      TermRemoval r;
      r.state = state;
      r.state_index = i;
      r.term = active[t].ToString();
      r.coefficient = model.coefficients()(library_rows[t], i);
      r.error_with = std::sqrt(rss_with / n_test);
      r.error_without = std::sqrt(rss_without / n_test);
      // One parameter fewer: BIC saves log(n_eff), AICc about 2.
      const double penalty = options.criterion == InformationCriterion::kBic ? std::log(n_eff) : 2.0;
      r.criterion_change =
          n_eff * std::log(std::max(rss_without, 1e-300) / std::max(rss_with, 1e-300)) - penalty;
      r.spurious = r.criterion_change < options.min_criterion_drop;
      out.push_back(r);
    }
  }
  return out;
}

sysid::SparseModel ModelWithoutTerm(const sysid::SparseModel& model,
                                    const ModelResiduals& residuals, const TermRemoval& removal) {
  const int i = removal.state_index;
  std::vector<sysid::Expression> active;
  std::vector<int> library_rows;
  ActiveTerms(model, i, active, library_rows);
  const Eigen::MatrixXd a = ActiveRegressors(active, residuals, i);
  const Eigen::VectorXd y = LinearisedTarget(model, residuals, a, i);
  long drop = -1;
  for (std::size_t t = 0; t < active.size(); ++t) {
    if (active[t].ToString() == removal.term) drop = static_cast<long>(t);
  }
  if (drop < 0) {
    throw std::invalid_argument("ModelWithoutTerm: '" + removal.term + "' is not active in " +
                                removal.state + "'");
  }
  const Eigen::VectorXd beta = Solve(Without(a, drop), y, {});
  Eigen::MatrixXd xi = model.coefficients();
  xi.col(i).setZero();
  for (long t = 0, b = 0; t < static_cast<long>(active.size()); ++t) {
    if (t != drop) xi(library_rows[static_cast<std::size_t>(t)], i) = beta[b++];
  }
  sysid::SparseModel out(model.time(), model.dt(), model.state_names(), model.control_names(),
                         model.library(), xi);
  out.SetMetadataJson(model.metadata_json());
  return out;
}

Eigen::VectorXd ResidualAfter(const sysid::SparseModel& model, const ModelResiduals& residuals,
                              const EffectCandidate& candidate) {
  Eigen::VectorXd residual;
  RefitCoefficients(model, residuals, candidate, &residual);
  return residual;
}

}  // namespace validation
