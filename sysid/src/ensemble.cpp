// Ensemble SINDy by bagging (see sysid/ensemble.hpp).
#include "sysid/ensemble.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>

namespace sysid {

namespace {

std::vector<std::string> Variables(const Trajectory& trajectory) {
  std::vector<std::string> v = trajectory.state_names;
  v.insert(v.end(), trajectory.control_names.begin(), trajectory.control_names.end());
  return v;
}

// A uniform index in [0, size) from the engine's raw output: the same on every standard library
// (std::uniform_int_distribution is implementation-defined). The modulo bias is < size / 2⁶⁴.
long UniformIndex(std::mt19937_64& engine, long size) {
  return static_cast<long>(engine() % static_cast<std::uint64_t>(size));
}

double Median(std::vector<double>& values) {
  if (values.empty()) return 0.0;
  const std::size_t half = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<long>(half), values.end());
  const double upper = values[half];
  if (values.size() % 2 == 1) return upper;
  const double lower = *std::max_element(values.begin(), values.begin() + static_cast<long>(half));
  return 0.5 * (lower + upper);
}

}  // namespace

void EnsembleOptions::Validate() const {
  auto fail = [](const char* field, double value, const char* expected) {
    std::ostringstream message;
    message << "EnsembleOptions::" << field << " = " << value << "; must be " << expected;
    throw std::invalid_argument(message.str());
  };
  if (num_models < 2) fail("num_models", num_models, ">= 2");
  if (!(sample_fraction > 0.0 && sample_fraction <= 1.0)) {
    fail("sample_fraction", sample_fraction, "in (0, 1]");
  }
  if (!(term_fraction > 0.0 && term_fraction <= 1.0)) {
    fail("term_fraction", term_fraction, "in (0, 1]");
  }
  if (!(inclusion_threshold >= 0.0 && inclusion_threshold <= 1.0)) {
    fail("inclusion_threshold", inclusion_threshold, "in [0, 1]");
  }
}

EnsembleResult FitEnsemble(const Trajectory& trajectory, const Library& library,
                           const FitOptions& fit_options, const EnsembleOptions& options,
                           const std::vector<Eigen::MatrixXd>* derivatives) {
  options.Validate();
  // The fit on all the data: its checks (finite terms, rank) apply to the ensemble as well.
  FitResult full = FitModel(trajectory, library, fit_options, derivatives);

  // The rows the full fit solved: samples of Θ and dx/dt (or x[k+1]), or the weak form's rows,
  // which are resampled like samples.
  Eigen::MatrixXd theta, targets;
  if (full.weak) {
    theta = full.weak->design;
    targets = full.weak->targets;
  } else {
    RegressionData data = BuildRegression(trajectory, fit_options, derivatives);
    // The rows the full fit left out on switching surfaces are not drawn either.
    if (full.switching.dropped > 0) DropSwitchingRows(trajectory, library, full.noise, data);
    theta = EvaluateLibrary(library, Variables(trajectory), data.inputs);
    targets = std::move(data.targets);
  }
  const long num_rows = theta.rows();
  const int num_terms = library.size();
  const int n = trajectory.state_dim();
  const long sample_size =
      std::max<long>(1, std::lround(options.sample_fraction * static_cast<double>(num_rows)));
  const int terms_offered =
      std::max(1, static_cast<int>(std::lround(options.term_fraction * num_terms)));

  std::mt19937_64 engine(options.seed);
  Eigen::VectorXd counts(num_rows);
  Eigen::MatrixXd scaled_theta(num_rows, num_terms);
  Eigen::MatrixXd scaled_targets(num_rows, n);
  std::vector<int> order(num_terms);
  std::vector<std::vector<char>> offered(options.num_models,
                                         std::vector<char>(num_terms, 0));
  std::vector<Eigen::MatrixXd> coefficients;
  coefficients.reserve(options.num_models);
  for (int member = 0; member < options.num_models; ++member) {
    // Bootstrap counts, then G = (√c ⊙ Θ)ᵀ(√c ⊙ Θ) and B = (√c ⊙ Θ)ᵀ(√c ⊙ Y).
    counts.setZero();
    for (long draw = 0; draw < sample_size; ++draw) counts[UniformIndex(engine, num_rows)] += 1.0;
    const Eigen::ArrayXd root = counts.array().sqrt();
    scaled_theta = (theta.array().colwise() * root).matrix();
    scaled_targets = (targets.array().colwise() * root).matrix();
    NormalEquations all;
    all.gram.setZero(num_terms, num_terms);
    all.gram.selfadjointView<Eigen::Lower>().rankUpdate(scaled_theta.transpose());
    all.gram = all.gram.selfadjointView<Eigen::Lower>();
    all.moment = scaled_theta.transpose() * scaled_targets;
    all.target_power = scaled_targets.colwise().squaredNorm().transpose();
    all.num_samples = sample_size;
    // Noise-relative thresholds: the full data's noise Gram matrix stands for each bootstrap
    // sample's (the draws keep the number of rows, so the sums keep their scale).
    all.noise_gram = full.noise_gram;
    all.noise_sigma = full.noise.sigma;

    // Library bagging: a partial Fisher-Yates shuffle picks the offered terms.
    for (int i = 0; i < num_terms; ++i) order[i] = i;
    if (terms_offered < num_terms) {
      for (int i = 0; i < terms_offered; ++i) {
        const int j = i + static_cast<int>(UniformIndex(engine, num_terms - i));
        std::swap(order[i], order[j]);
      }
      std::sort(order.begin(), order.begin() + terms_offered);
    }
    const std::vector<int> subset(order.begin(), order.begin() + terms_offered);
    for (int i : subset) offered[member][i] = 1;

    Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(num_terms, n);
    if (terms_offered == num_terms) {
      xi = FitStlsq(all, fit_options.stlsq).coefficients;
    } else {
      NormalEquations sub;
      sub.gram = all.gram(subset, subset);
      sub.moment = all.moment(subset, Eigen::all);
      sub.target_power = all.target_power;
      sub.num_samples = all.num_samples;
      if (all.noise_gram.size() > 0) {
        sub.noise_gram = all.noise_gram(subset, subset);
        sub.noise_sigma = all.noise_sigma;
      }
      const Eigen::MatrixXd sub_xi = FitStlsq(sub, fit_options.stlsq).coefficients;
      for (int k = 0; k < terms_offered; ++k) xi.row(subset[k]) = sub_xi.row(k);
    }
    // Identities by construction hold in every member, exactly (FitOptions::identities).
    if (fit_options.time == TimeKind::kContinuous) {
      for (const Identity& identity : fit_options.identities) {
        const auto state = std::find(trajectory.state_names.begin(), trajectory.state_names.end(),
                                     identity.state);
        const int term = library.IndexOf(identity.rate);
        if (state == trajectory.state_names.end() || term < 0) continue;  // FitModel refused it
        const auto k = static_cast<Eigen::Index>(state - trajectory.state_names.begin());
        xi.col(k).setZero();
        xi(term, k) = 1.0;
      }
    }
    coefficients.push_back(std::move(xi));
  }

  // Per-term statistics.
  const int num_models = options.num_models;
  Eigen::MatrixXd inclusion = Eigen::MatrixXd::Zero(num_terms, n);
  Eigen::MatrixXd mean = Eigen::MatrixXd::Zero(num_terms, n);
  Eigen::MatrixXd sd = Eigen::MatrixXd::Zero(num_terms, n);
  Eigen::MatrixXd median = Eigen::MatrixXd::Zero(num_terms, n);
  Eigen::MatrixXd model_xi = Eigen::MatrixXd::Zero(num_terms, n);
  std::vector<double> values;
  for (int i = 0; i < num_terms; ++i) {
    for (int j = 0; j < n; ++j) {
      values.clear();
      int nonzero = 0;
      double sum = 0.0;
      for (int member = 0; member < num_models; ++member) {
        const double c = coefficients[member](i, j);
        sum += c;
        if (!offered[member][i]) continue;
        values.push_back(c);
        if (c != 0.0) ++nonzero;
      }
      mean(i, j) = sum / num_models;
      double squares = 0.0;
      for (int member = 0; member < num_models; ++member) {
        squares += std::pow(coefficients[member](i, j) - mean(i, j), 2);
      }
      sd(i, j) = std::sqrt(squares / (num_models - 1));
      inclusion(i, j) = values.empty() ? 0.0 : static_cast<double>(nonzero) / values.size();
      median(i, j) = Median(values);
      if (inclusion(i, j) >= options.inclusion_threshold) model_xi(i, j) = median(i, j);
    }
  }

  const SparseModel& base = full.model;
  auto make_model = [&](const Eigen::MatrixXd& xi) {
    return SparseModel(base.time(), base.dt(), base.state_names(), base.control_names(), library,
                       xi);
  };
  std::vector<SparseModel> members;
  members.reserve(num_models);
  for (const Eigen::MatrixXd& xi : coefficients) members.push_back(make_model(xi));
  SparseModel model = make_model(model_xi);
  return EnsembleResult{std::move(members), std::move(inclusion), std::move(mean), std::move(sd),
                        std::move(median),  std::move(model),     std::move(full), num_rows};
}

EnsemblePrediction PredictEnsemble(const EnsembleResult& ensemble, const Eigen::MatrixXd& x,
                                   const Eigen::MatrixXd& u) {
  if (ensemble.members.empty()) {
    throw std::invalid_argument("PredictEnsemble: the ensemble has no members");
  }
  const SparseModel& first = ensemble.members.front();
  if (x.cols() != first.state_dim() || u.cols() != first.control_dim() || u.rows() != x.rows()) {
    std::ostringstream message;
    message << "PredictEnsemble: x is " << x.rows() << "x" << x.cols() << " and u is " << u.rows()
            << "x" << u.cols() << "; expected N x " << first.state_dim() << " and N x "
            << first.control_dim();
    throw std::invalid_argument(message.str());
  }
  // Welford's running mean and sum of squared deviations over the members.
  EnsemblePrediction out;
  out.mean = Eigen::MatrixXd::Zero(x.rows(), x.cols());
  Eigen::MatrixXd squares = Eigen::MatrixXd::Zero(x.rows(), x.cols());
  int count = 0;
  for (const SparseModel& member : ensemble.members) {
    const Eigen::MatrixXd f = member.EvaluateRows(x, u);
    ++count;
    const Eigen::MatrixXd delta = f - out.mean;
    out.mean += delta / count;
    squares += (delta.array() * (f - out.mean).array()).matrix();
  }
  out.std = count > 1 ? (squares / (count - 1)).cwiseSqrt().eval()
                      : Eigen::MatrixXd::Zero(x.rows(), x.cols()).eval();
  return out;
}

}  // namespace sysid
