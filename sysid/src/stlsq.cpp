#include "sysid/stlsq.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <ostream>
#include <sstream>
#include <stdexcept>

namespace sysid {

namespace {

// Column scales: √G_jj, or 1 for an all-zero column (its coefficient is always 0).
Eigen::VectorXd ColumnScales(const Eigen::MatrixXd& gram) {
  Eigen::VectorXd scale = gram.diagonal().cwiseMax(0.0).cwiseSqrt();
  for (Eigen::Index j = 0; j < scale.size(); ++j) {
    if (!(scale[j] > 0.0)) scale[j] = 1.0;
  }
  return scale;
}

// Solves (A + αI) x = b for symmetric positive semi-definite A; Cholesky first, and when that
// fails (singular A with α = 0) the minimum-norm solution from the eigendecomposition.
Eigen::VectorXd SolveSymmetric(const Eigen::MatrixXd& a, const Eigen::VectorXd& b, double alpha) {
  Eigen::MatrixXd m = a;
  m.diagonal().array() += alpha;
  Eigen::LLT<Eigen::MatrixXd> llt(m);
  if (llt.info() == Eigen::Success) {
    Eigen::VectorXd x = llt.solve(b);
    if (x.allFinite()) return x;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(m);
  const Eigen::VectorXd& lambda = eigen.eigenvalues();
  const double cutoff = std::max(lambda.cwiseAbs().maxCoeff(), 1e-300) * 1e-14;
  Eigen::VectorXd projected = eigen.eigenvectors().transpose() * b;
  for (Eigen::Index i = 0; i < lambda.size(); ++i) {
    projected[i] = std::abs(lambda[i]) > cutoff ? projected[i] / lambda[i] : 0.0;
  }
  return eigen.eigenvectors() * projected;
}

std::vector<int> Indices(const std::vector<char>& support) {
  std::vector<int> idx;
  for (std::size_t j = 0; j < support.size(); ++j) {
    if (support[j]) idx.push_back(static_cast<int>(j));
  }
  return idx;
}

// Solves (g_SS + diag(ridge_S)) x_S = b_S on the support, zero elsewhere. g is the normalised
// Gram matrix (unit diagonal), which keeps the Cholesky factorisation well scaled.
Eigen::VectorXd SolveScaled(const Eigen::MatrixXd& g, const Eigen::VectorXd& b,
                            const std::vector<char>& support, const Eigen::VectorXd& ridge) {
  const std::vector<int> idx = Indices(support);
  Eigen::VectorXd xi = Eigen::VectorXd::Zero(g.rows());
  if (idx.empty()) return xi;
  Eigen::MatrixXd g_sub = g(idx, idx);
  g_sub.diagonal() += ridge(idx);
  const Eigen::VectorXd b_sub = b(idx);
  const Eigen::VectorXd solution = SolveSymmetric(g_sub, b_sub, 0.0);
  for (std::size_t k = 0; k < idx.size(); ++k) xi[idx[k]] = solution[static_cast<Eigen::Index>(k)];
  return xi;
}

}  // namespace

void NormalEquations::Reset(int num_terms, int num_targets) {
  gram = Eigen::MatrixXd::Zero(num_terms, num_terms);
  moment = Eigen::MatrixXd::Zero(num_terms, num_targets);
  target_power = Eigen::VectorXd::Zero(num_targets);
  num_samples = 0;
}

void NormalEquations::Accumulate(const Eigen::Ref<const Eigen::MatrixXd>& theta_block,
                                 const Eigen::Ref<const Eigen::MatrixXd>& y_block) {
  if (theta_block.rows() != y_block.rows() || theta_block.cols() != gram.cols() ||
      y_block.cols() != moment.cols()) {
    throw std::invalid_argument("NormalEquations::Accumulate: block sizes " +
                                std::to_string(theta_block.rows()) + "x" +
                                std::to_string(theta_block.cols()) + " and " +
                                std::to_string(y_block.rows()) + "x" +
                                std::to_string(y_block.cols()) + " do not match the sums");
  }
  // A symmetric rank-k update of the lower triangle, mirrored to keep G whole (O(F²) per block).
  gram.selfadjointView<Eigen::Lower>().rankUpdate(theta_block.transpose());
  gram.triangularView<Eigen::StrictlyUpper>() = gram.transpose();
  moment.noalias() += theta_block.transpose() * y_block;
  target_power += y_block.colwise().squaredNorm().transpose();
  num_samples += theta_block.rows();
}

double NormalEquations::ResidualSumOfSquares(const Eigen::VectorXd& xi, int j) const {
  const double rss = target_power[j] - 2.0 * xi.dot(moment.col(j)) + xi.dot(gram * xi);
  return std::max(rss, 0.0);
}

NormalEquations FormNormalEquations(const Eigen::Ref<const Eigen::MatrixXd>& theta,
                                    const Eigen::Ref<const Eigen::MatrixXd>& y) {
  if (theta.rows() != y.rows()) {
    throw std::invalid_argument("FitStlsq: theta has " + std::to_string(theta.rows()) +
                                " rows but the targets have " + std::to_string(y.rows()) +
                                "; both need one row per sample");
  }
  NormalEquations normal;
  normal.Reset(static_cast<int>(theta.cols()), static_cast<int>(y.cols()));
  normal.Accumulate(theta, y);
  return normal;
}

void StlsqOptions::Validate() const {
  auto fail = [](const std::string& field, double value, const char* rule) {
    std::ostringstream message;
    message << "StlsqOptions::" << field << " = " << value << "; must be " << rule;
    throw std::invalid_argument(message.str());
  };
  if (!(threshold >= 0.0) || !std::isfinite(threshold)) fail("threshold", threshold, ">= 0");
  if (!(alpha >= 0.0) || !std::isfinite(alpha)) fail("alpha", alpha, ">= 0");
  if (max_iterations < 1) fail("max_iterations", max_iterations, ">= 1");
  if (!(noise_threshold >= 0.0) || !std::isfinite(noise_threshold)) {
    fail("noise_threshold", noise_threshold, ">= 0");
  }
  if (!(rank_tolerance > 0.0 && rank_tolerance < 1.0)) {
    fail("rank_tolerance", rank_tolerance, "in (0, 1)");
  }
}

const char* ToString(StlsqStatus status) {
  switch (status) {
    case StlsqStatus::kConverged: return "converged";
    case StlsqStatus::kMaxIterations: return "max iterations";
    case StlsqStatus::kRankDeficient: return "rank-deficient library";
  }
  return "?";
}
std::ostream& operator<<(std::ostream& os, StlsqStatus status) { return os << ToString(status); }

Conditioning AnalyseConditioning(const Eigen::MatrixXd& gram, double rank_tolerance) {
  Conditioning result;
  const Eigen::Index f = gram.rows();
  std::vector<int> live;
  for (Eigen::Index j = 0; j < f; ++j) {
    if (gram(j, j) > 0.0) {
      live.push_back(static_cast<int>(j));
    } else {
      result.zero_columns.push_back(static_cast<int>(j));
    }
  }
  if (live.empty()) return result;
  const Eigen::VectorXd scale = gram.diagonal()(live).cwiseSqrt();
  const Eigen::MatrixXd normalised =
      scale.cwiseInverse().asDiagonal() * gram(live, live) * scale.cwiseInverse().asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(normalised);
  const Eigen::VectorXd& lambda = eigen.eigenvalues();  // ascending
  const double lambda_max = lambda[lambda.size() - 1];
  const double lambda_min = std::max(lambda[0], 0.0);
  result.condition_number =
      lambda_min > 0.0 ? std::sqrt(lambda_max / lambda_min) : std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < lambda.size(); ++i) {
    if (lambda[i] > rank_tolerance * lambda_max) {
      ++result.rank;
      continue;
    }
    const Eigen::VectorXd v = eigen.eigenvectors().col(i);
    const double largest = v.cwiseAbs().maxCoeff();
    Collinearity c;
    c.relative_eigenvalue = std::max(lambda[i], 0.0) / lambda_max;
    for (Eigen::Index k = 0; k < v.size(); ++k) {
      if (std::abs(v[k]) >= 0.05 * largest) {
        c.terms.push_back(live[static_cast<std::size_t>(k)]);
        c.weights.push_back(v[k] / largest);
      }
    }
    result.collinear.push_back(std::move(c));
  }
  return result;
}

std::string DescribeCollinearity(const Conditioning& conditioning,
                                 const std::vector<std::string>& term_names) {
  std::ostringstream out;
  out.precision(3);
  bool first = true;
  for (int j : conditioning.zero_columns) {
    out << (first ? "" : "; ") << "term '" << term_names.at(j) << "' is zero on every sample";
    first = false;
  }
  for (const Collinearity& c : conditioning.collinear) {
    out << (first ? "" : "; ") << "terms ";
    for (std::size_t k = 0; k < c.terms.size(); ++k) {
      out << (k == 0 ? "" : (k + 1 == c.terms.size() ? " and " : ", ")) << "'"
          << term_names.at(c.terms[k]) << "'";
    }
    out << " are collinear on this data (";
    // The null combination, with the weights of the unit-norm columns; long groups abbreviated.
    for (std::size_t k = 0; k < c.terms.size() && k < 4; ++k) {
      const double w = c.weights[k];
      out << (k == 0 ? (w < 0 ? "-" : "") : (w < 0 ? " - " : " + ")) << std::abs(w) << " ["
          << term_names.at(c.terms[k]) << "]";
    }
    if (c.terms.size() > 4) out << " + ...";
    out << " ~ 0, to " << std::sqrt(c.relative_eigenvalue) << " of the largest combination)";
    first = false;
  }
  return out.str();
}

Eigen::VectorXd SolveOnSupport(const NormalEquations& normal, int target,
                               const std::vector<char>& support, double alpha) {
  const Eigen::VectorXd scale = ColumnScales(normal.gram);
  const Eigen::MatrixXd g =
      scale.cwiseInverse().asDiagonal() * normal.gram * scale.cwiseInverse().asDiagonal();
  const Eigen::VectorXd b = normal.moment.col(target).cwiseQuotient(scale);
  const Eigen::VectorXd ridge = alpha * scale.cwiseAbs2().cwiseInverse();
  return SolveScaled(g, b, support, ridge).cwiseQuotient(scale);
}

StlsqResult FitStlsq(const NormalEquations& normal, const StlsqOptions& options) {
  options.Validate();
  const Eigen::Index f = normal.gram.rows();
  const Eigen::Index n = normal.moment.cols();
  if (normal.gram.cols() != f || normal.moment.rows() != f || normal.target_power.size() != n) {
    throw std::invalid_argument("FitStlsq: the normal equations have inconsistent sizes");
  }
  const bool by_noise = options.noise_threshold > 0.0;
  if (by_noise && (normal.noise_gram.rows() != f || normal.noise_gram.cols() != f ||
                   normal.noise_sigma.size() != n)) {
    throw std::invalid_argument(
        "FitStlsq: a noise-relative threshold needs the noise Gram matrix and the noise level of "
        "every target");
  }
  StlsqResult result;
  result.coefficients = Eigen::MatrixXd::Zero(f, n);
  result.residual_sum_of_squares = Eigen::VectorXd::Zero(n);
  result.conditioning = AnalyseConditioning(normal.gram, options.rank_tolerance);

  // Solve in normalised coordinates, G' = D⁻¹GD⁻¹, b' = D⁻¹b, ξ = D⁻¹ξ' (D = diag ‖Θ_j‖), for
  // conditioning. The ridge α‖ξ‖² is α‖D⁻¹ξ'‖² on raw columns, α‖ξ'‖² on normalised ones, and the
  // threshold applies to ξ or to ξ' accordingly.
  const Eigen::VectorXd scale = ColumnScales(normal.gram);
  const Eigen::MatrixXd g =
      scale.cwiseInverse().asDiagonal() * normal.gram * scale.cwiseInverse().asDiagonal();
  const Eigen::MatrixXd b = scale.cwiseInverse().asDiagonal() * normal.moment;
  const Eigen::VectorXd ridge = options.normalize_columns
                                    ? Eigen::VectorXd::Constant(f, options.alpha)
                                    : Eigen::VectorXd(options.alpha * scale.cwiseAbs2().cwiseInverse());
  // Raw: |ξ_k| = |ξ'_k|/‖Θ_k‖. Normalised: the term's share of the target, |ξ_k|‖Θ_k‖/‖y‖.
  Eigen::VectorXd threshold_scale =
      options.normalize_columns ? Eigen::VectorXd::Ones(f) : Eigen::VectorXd(scale.cwiseInverse());
  const Eigen::VectorXd no_ridge = Eigen::VectorXd::Zero(f);
  const Eigen::MatrixXd noise_g =
      by_noise ? Eigen::MatrixXd(scale.cwiseInverse().asDiagonal() * normal.noise_gram *
                                 scale.cwiseInverse().asDiagonal())
               : Eigen::MatrixXd();
  // The next support: the terms of `support` whose scaled coefficient passes the threshold and,
  // with noise_threshold, lies at least Z standard errors from zero, the standard errors of the
  // least-squares fit on `support` (matrix g_S + ridge): σ²·diag(A⁻¹ C_S A⁻¹).
  const auto next_support = [&](const std::vector<char>& support, const Eigen::VectorXd& xi,
                                const Eigen::VectorXd& threshold_scale, double sigma,
                                const Eigen::VectorXd& ridge_used) {
    std::vector<char> next(static_cast<std::size_t>(f), 0);
    for (Eigen::Index k = 0; k < f; ++k) {
      next[static_cast<std::size_t>(k)] = support[static_cast<std::size_t>(k)] &&
                                          std::abs(xi[k] * threshold_scale[k]) >= options.threshold;
    }
    if (!by_noise) return next;
    const std::vector<int> idx = Indices(support);
    if (idx.empty()) return next;
    Eigen::MatrixXd a = g(idx, idx);
    a.diagonal() += ridge_used(idx);
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(a);
    if (ldlt.info() != Eigen::Success) return next;
    const Eigen::MatrixXd a_inv_c = ldlt.solve(noise_g(idx, idx));
    const Eigen::MatrixXd covariance = ldlt.solve(a_inv_c.transpose());
    for (std::size_t k = 0; k < idx.size(); ++k) {
      const double se = sigma * std::sqrt(std::max(covariance(static_cast<Eigen::Index>(k),
                                                              static_cast<Eigen::Index>(k)), 0.0));
      if (std::abs(xi[idx[k]]) < options.noise_threshold * se) {
        next[static_cast<std::size_t>(idx[k])] = 0;
      }
    }
    return next;
  };

  bool all_converged = true;
  for (Eigen::Index j = 0; j < n; ++j) {
    if (options.normalize_columns) {
      const double target_norm = std::sqrt(std::max(normal.target_power[j], 0.0));
      threshold_scale.setConstant(target_norm > 0.0 ? 1.0 / target_norm : 1.0);
    }
    const double sigma = by_noise ? normal.noise_sigma[j] : 0.0;
    std::vector<char> support(static_cast<std::size_t>(f), 1);
    for (int z : result.conditioning.zero_columns) support[static_cast<std::size_t>(z)] = 0;
    Eigen::VectorXd xi = SolveScaled(g, b.col(j), support, ridge);
    bool converged = false;
    int iteration = 0;
    while (iteration < options.max_iterations) {
      ++iteration;
      std::vector<char> next = next_support(support, xi, threshold_scale, sigma, ridge);
      if (next == support) {
        converged = true;
        break;
      }
      support = std::move(next);
      xi = SolveScaled(g, b.col(j), support, ridge);
    }
    if (options.unbias && options.alpha > 0.0) {
      // Refit the support by plain least squares so the ridge does not bias the survivors, and
      // keep thresholding the unbiased coefficients until no coefficient below the threshold
      // remains (the ridge can hold a spurious term above the threshold that least squares
      // puts near zero). A singular sub-problem keeps the ridge answer.
      for (int pass = 0; pass < options.max_iterations; ++pass) {
        const std::vector<int> idx = Indices(support);
        if (idx.empty()) break;
        Eigen::LLT<Eigen::MatrixXd> llt(g(idx, idx));
        if (llt.info() != Eigen::Success) break;
        const Eigen::VectorXd unbiased = llt.solve(Eigen::VectorXd(b.col(j)(idx)));
        if (!unbiased.allFinite()) break;
        xi.setZero();
        for (std::size_t k = 0; k < idx.size(); ++k) xi[idx[k]] = unbiased[static_cast<Eigen::Index>(k)];
        std::vector<char> next = next_support(support, xi, threshold_scale, sigma, no_ridge);
        if (next == support) break;
        support = std::move(next);
        xi = SolveScaled(g, b.col(j), support, no_ridge);
      }
    }
    result.coefficients.col(j) = xi.cwiseQuotient(scale);
    result.residual_sum_of_squares[j] =
        normal.ResidualSumOfSquares(result.coefficients.col(j), static_cast<int>(j));
    result.iterations = std::max(result.iterations, iteration);
    all_converged = all_converged && converged;
  }
  const bool deficient = result.conditioning.rank + static_cast<int>(
                             result.conditioning.zero_columns.size()) < f ||
                         !result.conditioning.zero_columns.empty();
  result.status = deficient        ? StlsqStatus::kRankDeficient
                  : all_converged ? StlsqStatus::kConverged
                                  : StlsqStatus::kMaxIterations;
  return result;
}

StlsqResult FitStlsq(const Eigen::MatrixXd& theta, const Eigen::MatrixXd& y,
                     const StlsqOptions& options) {
  return FitStlsq(FormNormalEquations(theta, y), options);
}

}  // namespace sysid
