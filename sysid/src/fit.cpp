#include "sysid/fit.hpp"

#include <Eigen/QR>

#include <cmath>

#include <algorithm>
#include <sstream>
#include <stdexcept>

#include "sysid/expression.hpp"

namespace sysid {

namespace {

constexpr long kBlockRows = 512;

std::vector<std::string> Variables(const Trajectory& trajectory) {
  std::vector<std::string> v = trajectory.state_names;
  v.insert(v.end(), trajectory.control_names.begin(), trajectory.control_names.end());
  return v;
}

double MedianStep(const Trajectory& trajectory) {
  std::vector<double> steps;
  for (const Episode& e : trajectory.episodes) {
    for (Eigen::Index k = 1; k < e.t.size(); ++k) steps.push_back(e.t[k] - e.t[k - 1]);
  }
  if (steps.empty()) return 0.0;
  std::nth_element(steps.begin(), steps.begin() + static_cast<long>(steps.size() / 2), steps.end());
  return steps[steps.size() / 2];
}

}  // namespace

const char* ToString(FitMethod method) {
  return method == FitMethod::kStlsq ? "stlsq" : "best-subset";
}

FitMethod ParseFitMethod(std::string_view text) {
  if (text == "stlsq") return FitMethod::kStlsq;
  if (text == "best-subset") return FitMethod::kBestSubset;
  throw std::invalid_argument("--method '" + std::string(text) + "': expected stlsq or best-subset");
}

void FitOptions::Validate() const {
  stlsq.Validate();
  if (method == FitMethod::kBestSubset) subset.Validate();
  if (time == TimeKind::kContinuous) derivative.Validate();
  if (weak) {
    if (time == TimeKind::kDiscrete) {
      throw std::invalid_argument(
          "--weak: the weak form fits a continuous model (dx/dt); it cannot be combined with "
          "--discrete");
    }
    weak_form.Validate();
  }
  if (stlsq.noise_threshold > 0.0 && method == FitMethod::kBestSubset) {
    throw std::invalid_argument(
        "--threshold-noise thresholds STLSQ's coefficients; best-subset selection chooses its "
        "supports by --criterion (use --method stlsq)");
  }
}

RegressionData BuildRegression(const Trajectory& trajectory, const FitOptions& options,
                               const std::vector<Eigen::MatrixXd>* derivatives) {
  options.Validate();
  const int n = trajectory.state_dim();
  const int m = trajectory.control_dim();
  RegressionData data;
  long rows = 0;
  for (const Episode& e : trajectory.episodes) {
    rows += options.time == TimeKind::kDiscrete ? std::max<long>(e.num_samples() - 1, 0)
                                                : e.num_samples();
  }
  data.inputs.resize(rows, n + m);
  data.targets.resize(rows, n);
  std::vector<Eigen::MatrixXd> computed;
  if (options.time == TimeKind::kContinuous) {
    data.dt = MedianStep(trajectory);
    if (derivatives == nullptr) {
      data.derivative = options.derivative.method == DerivativeOptions::Method::kAuto
                            ? ChooseDerivative(trajectory)
                            : DerivativeChoice{options.derivative, "requested"};
      computed = StateDerivatives(trajectory, data.derivative.options);
      derivatives = &computed;
    } else if (derivatives->size() != trajectory.episodes.size()) {
      throw std::invalid_argument("BuildRegression: " + std::to_string(derivatives->size()) +
                                  " derivative matrices for " +
                                  std::to_string(trajectory.episodes.size()) + " episodes");
    }
    if (computed.empty()) data.derivative.reason = "given derivative columns";
  } else {
    data.dt = UniformTimeStep(trajectory);
  }
  long row = 0;
  for (std::size_t e = 0; e < trajectory.episodes.size(); ++e) {
    const Episode& episode = trajectory.episodes[e];
    const long count = options.time == TimeKind::kDiscrete
                           ? std::max<long>(episode.num_samples() - 1, 0)
                           : episode.num_samples();
    if (count == 0) continue;
    data.inputs.block(row, 0, count, n) = episode.x.topRows(count);
    if (m > 0) data.inputs.block(row, n, count, m) = episode.u.topRows(count);
    if (options.time == TimeKind::kDiscrete) {
      data.targets.middleRows(row, count) = episode.x.bottomRows(count);
    } else {
      const Eigen::MatrixXd& d = (*derivatives)[e];
      if (d.rows() != count || d.cols() != n) {
        throw std::invalid_argument("BuildRegression: the derivatives of episode " +
                                    std::to_string(e) + " are " + std::to_string(d.rows()) + "x" +
                                    std::to_string(d.cols()) + "; expected " +
                                    std::to_string(count) + "x" + std::to_string(n));
      }
      data.targets.middleRows(row, count) = d;
    }
    row += count;
  }
  if (rows == 0) {
    throw std::runtime_error(trajectory.source + ": no samples to fit (" +
                             std::string(options.time == TimeKind::kDiscrete
                                             ? "a discrete fit needs two consecutive rows in an episode"
                                             : "the data is empty") +
                             ")");
  }
  return data;
}

Eigen::MatrixXd EvaluateLibrary(const Library& library, const std::vector<std::string>& variables,
                                const Eigen::MatrixXd& inputs) {
  const CompiledExpressions compiled(library.terms(), variables);
  Eigen::MatrixXd theta;
  compiled.EvaluateColumns(inputs, theta);
  return theta;
}

NormalEquations AssembleNormalEquations(const Library& library,
                                        const std::vector<std::string>& variables,
                                        const Eigen::MatrixXd& inputs,
                                        const Eigen::MatrixXd& targets) {
  const CompiledExpressions compiled(library.terms(), variables);
  NormalEquations normal;
  normal.Reset(library.size(), static_cast<int>(targets.cols()));
  Eigen::MatrixXd block(kBlockRows, library.size());
  for (long begin = 0; begin < inputs.rows(); begin += kBlockRows) {
    const long rows = std::min<long>(kBlockRows, inputs.rows() - begin);
    compiled.EvaluateBlock(inputs, begin, rows, block.topRows(rows));
    normal.Accumulate(block.topRows(rows), targets.middleRows(begin, rows));
  }
  return normal;
}

void CheckSamplingMatches(const SparseModel& model, const Trajectory& data) {
  if (model.time() != TimeKind::kDiscrete) return;
  const bool has_step = std::any_of(data.episodes.begin(), data.episodes.end(),
                                    [](const Episode& e) { return e.num_samples() >= 2; });
  if (!has_step) return;
  const double step = UniformTimeStep(data, 1e-6);
  if (std::abs(step - model.dt()) > 1e-6 * model.dt()) {
    std::ostringstream message;
    message << data.source << ": sampled every " << FormatDouble(step)
            << " s, but the discrete model steps " << FormatDouble(model.dt())
            << " s; its one-step map cannot be scored on transitions of another length "
               "(resample the data, or fit a model at this interval)";
    throw std::runtime_error(message.str());
  }
}

namespace {

// The regression a fit solves: the normal equations, and the rows themselves when the weak form
// or best-subset selection needs them.
struct Regression {
  NormalEquations normal;
  Eigen::MatrixXd design;   // weak form: the K × F weak rows; else empty
  Eigen::MatrixXd targets;  // the targets of the rows
  Eigen::MatrixXd inputs;   // strong form: the samples Θ is evaluated on
  double dt = 0.0;
  DerivativeChoice derivative;
  NoiseEstimate noise;
  std::optional<WeakSystem> weak;
  SwitchingRows switching;
};

// The distinct state-dependent arguments of sign() in a tree.
void CollectSignArguments(const Expression& e, const std::vector<std::string>& states,
                          std::vector<Expression>& out) {
  if (e.kind() == ExprKind::kFunction && e.function() == ExprFunction::kSign) {
    const Expression argument = e.operand(0);
    const std::vector<std::string> used = argument.Variables();
    const bool of_states = std::any_of(used.begin(), used.end(), [&](const std::string& v) {
      return std::find(states.begin(), states.end(), v) != states.end();
    });
    if (of_states && std::find(out.begin(), out.end(), argument) == out.end()) {
      out.push_back(argument);
    }
  }
  for (int i = 0; i < e.num_operands(); ++i) CollectSignArguments(e.operand(i), states, out);
}

// NormalEquations::noise_gram of a strong fit: per episode, C += (MᵀΘ)ᵀ(MᵀΘ) with M the
// differentiation matrix (continuous), or C = ΘᵀΘ (discrete: the targets are samples, M selects).
Eigen::MatrixXd NoiseGram(const Trajectory& trajectory, const Library& library,
                          const FitOptions& options, const RegressionData& data) {
  const std::vector<std::string> variables = Variables(trajectory);
  const CompiledExpressions compiled(library.terms(), variables);
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(library.size(), library.size());
  long row = 0;
  for (const Episode& e : trajectory.episodes) {
    const long count = options.time == TimeKind::kDiscrete ? std::max<long>(e.num_samples() - 1, 0)
                                                           : e.num_samples();
    if (count == 0) continue;
    Eigen::MatrixXd theta;
    compiled.EvaluateColumns(data.inputs.middleRows(row, count), theta);
    if (options.time == TimeKind::kDiscrete) {
      gram.noalias() += theta.transpose() * theta;
    } else {
      const Eigen::SparseMatrix<double> m = DifferentiationMatrix(e.t, data.derivative.options);
      const Eigen::MatrixXd h = Eigen::SparseMatrix<double>(m.transpose()) * theta;
      gram.noalias() += h.transpose() * h;
    }
    row += count;
  }
  return gram;
}

Regression BuildFitRegression(const Trajectory& trajectory, const Library& library,
                              const FitOptions& options,
                              const std::vector<Eigen::MatrixXd>* derivatives) {
  options.Validate();
  Regression r;
  if (options.weak) {
    if (derivatives != nullptr) {
      throw std::invalid_argument(
          "--weak integrates the measured states; it cannot use given derivative columns");
    }
    r.weak = BuildWeakSystem(trajectory, library, options.weak_form,
                             options.stlsq.noise_threshold > 0.0);
    r.normal = FormNormalEquations(r.weak->design, r.weak->targets);
    if (options.stlsq.noise_threshold > 0.0) {
      r.normal.noise_gram = r.weak->noise_gram;
      r.normal.noise_sigma = r.weak->noise.sigma;
    }
    r.design = r.weak->design;
    r.targets = r.weak->targets;
    r.dt = MedianStep(trajectory);
    r.noise = r.weak->noise;
    return r;
  }
  // One noise estimate serves the automatic differentiator and the report; a fit's targets need
  // only the levels (ChooseDerivative, kRegressionTarget), not the spectra.
  r.noise = EstimateNoise(trajectory, /*spectra=*/false);
  FitOptions resolved = options;
  DerivativeChoice choice;
  if (options.time == TimeKind::kContinuous && derivatives == nullptr &&
      options.derivative.method == DerivativeOptions::Method::kAuto) {
    choice = ChooseDerivative(trajectory, DerivativeUse::kRegressionTarget, r.noise);
    resolved.derivative = choice.options;
  }
  RegressionData data = BuildRegression(trajectory, resolved, derivatives);
  if (!choice.reason.empty()) data.derivative = std::move(choice);
  if (options.time == TimeKind::kContinuous && options.exclude_switching_rows &&
      options.stlsq.noise_threshold == 0.0) {
    r.switching = DropSwitchingRows(trajectory, library, r.noise, data);
  }
  r.normal = AssembleNormalEquations(library, Variables(trajectory), data.inputs, data.targets);
  if (options.stlsq.noise_threshold > 0.0) {
    if (derivatives != nullptr) {
      throw std::invalid_argument(
          "--threshold-noise: the noise of given derivative columns is unknown; let the fit "
          "differentiate the states (--derivative) or use --weak");
    }
    r.normal.noise_sigma = r.noise.sigma;
    r.normal.noise_gram = NoiseGram(trajectory, library, options, data);
  }
  r.inputs = std::move(data.inputs);
  r.targets = std::move(data.targets);
  r.dt = data.dt;
  r.derivative = std::move(data.derivative);
  return r;
}

// Names the first term that is not finite on the data (log of a negative value, 1/0, overflow),
// or the overflow, for a Gram matrix that is not finite.
[[noreturn]] void ThrowNotFinite(const Trajectory& trajectory, const Library& library,
                                 const Eigen::MatrixXd& inputs) {
  const Eigen::MatrixXd theta = EvaluateLibrary(library, Variables(trajectory), inputs);
  for (int j = 0; j < library.size(); ++j) {
    for (Eigen::Index i = 0; i < theta.rows(); ++i) {
      if (!std::isfinite(theta(i, j))) {
        std::ostringstream message;
        message << trajectory.source << ": the term '" << library.terms()[j].ToString()
                << "' is " << theta(i, j) << " at regression sample " << i
                << "; every term must be finite on the data";
        throw std::runtime_error(message.str());
      }
    }
  }
  throw std::runtime_error(trajectory.source +
                           ": the library's Gram matrix overflowed; rescale the data");
}

Eigen::MatrixXd StackedInputs(const Trajectory& trajectory) {
  const Eigen::MatrixXd x = trajectory.StackedStates();
  const Eigen::MatrixXd u = trajectory.StackedControls();
  Eigen::MatrixXd inputs(x.rows(), x.cols() + u.cols());
  inputs << x, u;
  return inputs;
}

}  // namespace

FitResult FitModel(const Trajectory& trajectory, const Library& library, const FitOptions& options,
                   const std::vector<Eigen::MatrixXd>* derivatives) {
  for (const std::string& name : trajectory.state_names) RequireValidVariableName(name, "state");
  for (const std::string& name : trajectory.control_names) {
    RequireValidVariableName(name, "control");
  }
  Regression data = BuildFitRegression(trajectory, library, options, derivatives);
  const std::vector<std::string> variables = Variables(trajectory);
  const NormalEquations& normal = data.normal;
  if (!normal.gram.allFinite()) {
    ThrowNotFinite(trajectory, library, options.weak ? StackedInputs(trajectory) : data.inputs);
  }
  StlsqResult stlsq = FitStlsq(normal, options.stlsq);
  const std::vector<std::string> names = library.names();
  std::vector<std::string> warnings;
  const bool subset = options.method == FitMethod::kBestSubset;
  if (subset) {
    // The conditioning report stays STLSQ's (of the whole library); the coefficients and the
    // residuals are the selection's.
    const SubsetSelectionResult selection = SelectBestSubsets(
        options.weak ? data.design : EvaluateLibrary(library, variables, data.inputs),
        data.targets, options.subset);
    stlsq.coefficients = selection.coefficients;
    stlsq.residual_sum_of_squares = selection.residual_sum_of_squares;
    stlsq.iterations = 0;
    if (stlsq.status == StlsqStatus::kRankDeficient) {
      warnings.push_back("the library (" + std::to_string(library.size()) +
                         " terms) is rank-deficient on " + trajectory.source + " (rank " +
                         std::to_string(stlsq.conditioning.rank) + "): " +
                         DescribeCollinearity(stlsq.conditioning, names) +
                         "; best-subset selection fitted only full-rank supports");
    }
    stlsq.status = StlsqStatus::kConverged;
  }
  if (!subset && stlsq.status == StlsqStatus::kRankDeficient) {
    const std::string description = DescribeCollinearity(stlsq.conditioning, names);
    std::ostringstream message;
    message << "the library (" << library.size() << " terms) is rank-deficient on "
            << trajectory.source << " (" << normal.num_samples
            << (options.weak ? " weak rows" : " samples") << ", numerical rank "
            << stlsq.conditioning.rank << "): " << description;
    if (!options.allow_rank_deficient) {
      throw std::runtime_error(message.str() +
                               "; remove a term of each group, add more exciting data, or pass "
                               "--allow-rank-deficient to fit anyway");
    }
    warnings.push_back(message.str());
  } else if (!subset && stlsq.conditioning.condition_number > 1e5) {
    std::ostringstream message;
    message.precision(3);
    message << "the library is badly conditioned on this data (condition number "
            << stlsq.conditioning.condition_number
            << " of the normalised columns): coefficients of nearly collinear terms are uncertain";
    warnings.push_back(message.str());
  }
  if (stlsq.status == StlsqStatus::kMaxIterations) {
    warnings.push_back("STLSQ stopped at max_iterations without a stable support");
  }
  if (data.weak && data.weak->skipped_episodes > 0) {
    warnings.push_back(std::to_string(data.weak->skipped_episodes) +
                       " episode(s) shorter than the weak form's support 2r = " +
                       FormatDouble(2.0 * data.weak->radius) + " s were not used");
  }
  // Identities: exactly state' = rate, with the residual of that equation on the rows.
  if (options.time == TimeKind::kContinuous) {
    for (const Identity& identity : options.identities) {
      const auto state = std::find(trajectory.state_names.begin(), trajectory.state_names.end(),
                                   identity.state);
      const auto rate = std::find(variables.begin(), variables.end(), identity.rate);
      if (state == trajectory.state_names.end() || rate == variables.end()) {
        throw std::invalid_argument("identity " + identity.state + "' = " + identity.rate +
                                    ": both must be states of the data");
      }
      const int term = library.IndexOf(identity.rate);
      if (term < 0) {
        throw std::invalid_argument("identity " + identity.state + "' = " + identity.rate +
                                    ": the library has no term '" + identity.rate + "'");
      }
      const auto k = static_cast<Eigen::Index>(state - trajectory.state_names.begin());
      stlsq.coefficients.col(k).setZero();
      stlsq.coefficients(term, k) = 1.0;
      const Eigen::VectorXd column =
          options.weak ? Eigen::VectorXd(data.design.col(term))
                       : Eigen::VectorXd(data.inputs.col(rate - variables.begin()));
      stlsq.residual_sum_of_squares[k] = (data.targets.col(k) - column).squaredNorm();
    }
  }
  // A fit that drops every term of a control input, or explains less than half of an equation's
  // variance, says so: with an absolute threshold a small coefficient (a force in newtons on a
  // velocity in m/s, 0.0105 against 0.1) is cut however well it explains the data.
  const bool relative_threshold = options.stlsq.normalize_columns;
  // (Not on a rank-deficient library: its warning names the collinear terms, and a control
  // collinear with others, e.g. constant, cannot be told apart from them.)
  if (stlsq.status != StlsqStatus::kRankDeficient) {
    Eigen::MatrixXd least_squares;  // the unthresholded fit, computed once if needed
    for (std::size_t c = 0; c < trajectory.control_names.size(); ++c) {
      const std::string& control = trajectory.control_names[c];
      std::vector<int> rows;
      for (int j = 0; j < library.size(); ++j) {
        const std::vector<std::string> used = library.terms()[static_cast<std::size_t>(j)].Variables();
        if (std::find(used.begin(), used.end(), control) != used.end()) rows.push_back(j);
      }
      if (rows.empty()) continue;
      bool any = false;
      for (int j : rows) any = any || (stlsq.coefficients.row(j).array() != 0.0).any();
      if (any) continue;
      if (subset) {
        // Best-subset selection chose supports without it by the information criterion: no
        // threshold to blame, but the model still ignores its input.
        warnings.push_back("every term of the control '" + control +
                           "' was left out by best-subset selection: the model ignores its input "
                           "(the information criterion preferred supports without it; if the "
                           "input acts on the system, the library may lack the term it acts "
                           "through, or the data do not excite it)");
        continue;
      }
      if (least_squares.size() == 0) {
        least_squares = normal.gram.completeOrthogonalDecomposition().solve(normal.moment);
      }
      double largest = 0.0;
      std::string where;
      for (int j : rows) {
        for (int k = 0; k < trajectory.state_dim(); ++k) {
          if (std::abs(least_squares(j, k)) > largest) {
            largest = std::abs(least_squares(j, k));
            where = trajectory.state_names[static_cast<std::size_t>(k)] + "' on " +
                    names[static_cast<std::size_t>(j)];
          }
        }
      }
      std::ostringstream message;
      message.precision(3);
      message << "every term of the control '" << control << "' was removed: the model ignores "
              << "its input (the largest least-squares coefficient of its terms, " << largest
              << " in " << where << ", is below the threshold " << options.stlsq.threshold
              << (relative_threshold ? " of the normalised columns" : "") << ")";
      if (!relative_threshold) {
        message << "; the threshold is absolute, so a small coefficient of a large input is cut: "
                << "try --normalize (a threshold relative to each term's share) or a smaller "
                << "--threshold";
      }
      warnings.push_back(message.str());
    }
  }
  FitResult result{SparseModel(options.time, data.dt, trajectory.state_names,
                               trajectory.control_names, library, stlsq.coefficients),
                   std::move(stlsq),
                   normal.num_samples,
                   Eigen::VectorXd(),
                   std::move(warnings),
                   {},
                   {},
                   std::nullopt,
                   normal.noise_gram,
                   {}};
  result.noise = std::move(data.noise);
  result.switching = std::move(data.switching);
  result.derivative = std::move(data.derivative);
  result.weak = std::move(data.weak);
  result.r_squared.resize(trajectory.state_dim());
  for (int k = 0; k < trajectory.state_dim(); ++k) {
    const double mean = data.targets.col(k).mean();
    const double total = (data.targets.col(k).array() - mean).square().sum();
    result.r_squared[k] =
        total > 0.0 ? 1.0 - result.stlsq.residual_sum_of_squares[k] / total : 1.0;
  }
  for (int k = 0; k < trajectory.state_dim(); ++k) {
    if (!(result.r_squared[k] < 0.5)) continue;
    std::ostringstream message;
    message.precision(3);
    message << "the equation of " << trajectory.state_names[static_cast<std::size_t>(k)]
            << " explains only " << 100.0 * std::max(result.r_squared[k], 0.0)
            << "% of the variance of its target (R² " << result.r_squared[k] << ")";
    if (!relative_threshold && !subset) {
      message << "; with the absolute threshold " << options.stlsq.threshold
              << " terms with small coefficients may have been cut: try --normalize";
    } else {
      message << "; the library may lack the terms this state needs";
    }
    result.warnings.push_back(message.str());
  }
  return result;
}

SwitchingRows DropSwitchingRows(const Trajectory& trajectory, const Library& library,
                                const NoiseEstimate& noise, RegressionData& data) {
  SwitchingRows result;
  std::vector<long> starts;
  long start = 0;
  for (const Episode& e : trajectory.episodes) {
    starts.push_back(start);
    start += e.num_samples();
  }
  const std::vector<char> drop = SwitchingRowMask(library, trajectory.state_names,
                                                  trajectory.control_names, noise.sigma,
                                                  data.inputs, starts, &result.functions);
  result.surfaces = result.functions.size();
  const long rows = data.inputs.rows();
  const long kept = rows - std::count(drop.begin(), drop.end(), 1);
  result.dropped = rows - kept;
  if (result.dropped == 0) return result;
  if (kept < static_cast<long>(library.size()) + 1) {
    result.note = "too few rows off the switching surfaces; all rows kept";
    result.dropped = 0;
    return result;
  }
  Eigen::MatrixXd inputs(kept, data.inputs.cols()), targets(kept, data.targets.cols());
  for (long k = 0, o = 0; k < rows; ++k) {
    if (drop[static_cast<std::size_t>(k)]) continue;
    inputs.row(o) = data.inputs.row(k);
    targets.row(o) = data.targets.row(k);
    ++o;
  }
  data.inputs = std::move(inputs);
  data.targets = std::move(targets);
  return result;
}

std::vector<char> SwitchingRowMask(const Library& library,
                                   const std::vector<std::string>& state_names,
                                   const std::vector<std::string>& control_names,
                                   const Eigen::VectorXd& sigma, const Eigen::MatrixXd& inputs,
                                   const std::vector<long>& segment_starts,
                                   std::vector<std::string>* functions) {
  const long rows = inputs.rows();
  std::vector<char> drop(static_cast<std::size_t>(rows), 0);
  std::vector<Expression> arguments;
  for (const Expression& term : library.terms()) CollectSignArguments(term, state_names, arguments);
  if (functions != nullptr) {
    functions->clear();
    for (const Expression& a : arguments) functions->push_back(a.ToString());
  }
  if (arguments.empty() || rows == 0) return drop;
  std::vector<std::string> variables = state_names;
  variables.insert(variables.end(), control_names.begin(), control_names.end());
  const int n = static_cast<int>(state_names.size());
  std::vector<Expression> gradients;
  for (const Expression& g : arguments) {
    for (const std::string& state : state_names) gradients.push_back(g.Derivative(state));
  }
  Eigen::MatrixXd g, dg;
  CompiledExpressions(arguments, variables).EvaluateColumns(inputs, g);
  CompiledExpressions(gradients, variables).EvaluateColumns(inputs, dg);
  for (std::size_t e = 0; e < segment_starts.size(); ++e) {
    const long start = segment_starts[e];
    const long end = e + 1 < segment_starts.size() ? segment_starts[e + 1] : rows;
    for (long k = start; k < end; ++k) {
      for (Eigen::Index a = 0; a < g.cols(); ++a) {
        double variance = 0.0;
        for (int s = 0; s < n; ++s) {
          const double sd = s < sigma.size() ? sigma[s] : 0.0;
          variance += std::pow(dg(k, a * n + s) * sd, 2);
        }
        if (std::abs(g(k, a)) <= 3.0 * std::sqrt(variance) || g(k, a) == 0.0) {
          drop[static_cast<std::size_t>(k)] = 1;
        }
        // A sign change between k and k + 1: two rows on either side (the stencils' reach).
        if (k + 1 < end && (g(k, a) > 0.0) != (g(k + 1, a) > 0.0)) {
          for (long j = std::max(start, k - 1); j <= std::min(end - 1, k + 2); ++j) {
            drop[static_cast<std::size_t>(j)] = 1;
          }
        }
      }
    }
  }
  return drop;
}

std::vector<Identity> IdentitiesFrom(const std::vector<DerivedColumn>& derived,
                                     const std::vector<std::string>& states) {
  std::vector<Identity> identities;
  const auto is_state = [&](const std::string& name) {
    return std::find(states.begin(), states.end(), name) != states.end();
  };
  for (const DerivedColumn& column : derived) {
    if (is_state(column.name) && is_state(column.source)) {
      identities.push_back({column.source, column.name});
    }
  }
  return identities;
}

void AddDerivedColumn(Table& table, const std::string& name, const std::string& source_column,
                      const TrajectoryColumns& layout, const DerivativeOptions& derivative) {
  if (table.ColumnIndex(name) >= 0) {
    throw std::runtime_error(table.source + ":1:1: --derive " + name + "=d(" + source_column +
                             "): the table already has a column '" + name + "'");
  }
  const int source_index = table.RequireColumn(source_column, "the source of --derive " + name);
  TrajectoryColumns columns;
  columns.state = {source_column};
  columns.time = layout.time;
  columns.episode = layout.episode;
  const Trajectory trajectory = MakeTrajectory(table, columns);
  const std::vector<Eigen::MatrixXd> d =
      StateDerivatives(trajectory, derivative, DerivativeUse::kSignal);
  Eigen::MatrixXd values(table.values.rows(), table.values.cols() + 1);
  values.leftCols(table.values.cols()) = table.values;
  long row = 0;
  for (const Eigen::MatrixXd& episode : d) {
    values.col(values.cols() - 1).segment(row, episode.rows()) = episode.col(0);
    row += episode.rows();
  }
  (void)source_index;
  table.values = std::move(values);
  table.names.push_back(name);
}

}  // namespace sysid
