#include "sysid/selection.hpp"

#include <string>

#include <Eigen/QR>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace sysid {
namespace {

[[noreturn]] void BadField(const char* field, double value, const char* expected) {
  std::ostringstream message;
  message << "SubsetSelectionOptions::" << field << " = " << value << "; must be " << expected;
  throw std::invalid_argument(message.str());
}

// Least squares of y on the columns `support` of the unit-norm library. Returns false when the
// columns are numerically dependent. `solution` gets the coefficients of the unit-norm columns.
bool SolveSupport(const Eigen::MatrixXd& unit_theta, const Eigen::VectorXd& y,
                  const std::vector<int>& support, double rank_tolerance, Eigen::VectorXd& solution,
                  double& rss) {
  const int k = static_cast<int>(support.size());
  if (k == 0) {
    solution.resize(0);
    rss = y.squaredNorm();
    return true;
  }
  Eigen::MatrixXd a(unit_theta.rows(), k);
  for (int i = 0; i < k; ++i) a.col(i) = unit_theta.col(support[i]);
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  qr.setThreshold(rank_tolerance);
  if (qr.rank() < k) return false;
  solution = qr.solve(y);
  rss = (y - a * solution).squaredNorm();
  return std::isfinite(rss);
}

}  // namespace

const char* ToString(SubsetCriterion criterion) {
  return criterion == SubsetCriterion::kBic ? "bic" : "aicc";
}

SubsetCriterion ParseSubsetCriterion(std::string_view text) {
  if (text == "bic") return SubsetCriterion::kBic;
  if (text == "aicc") return SubsetCriterion::kAicc;
  throw std::invalid_argument("--criterion '" + std::string(text) + "': expected bic or aicc");
}

void SubsetSelectionOptions::Validate() const {
  if (!(max_terms >= 1 && max_terms <= 8)) BadField("max_terms", max_terms, "in 1..8");
  if (!(threshold >= 0.0) || !std::isfinite(threshold)) BadField("threshold", threshold, ">= 0");
  if (!(rank_tolerance > 0.0 && rank_tolerance < 1.0)) {
    BadField("rank_tolerance", rank_tolerance, "in (0, 1)");
  }
  if (!(relative_floor > 0.0 && relative_floor < 1.0)) {
    BadField("relative_floor", relative_floor, "in (0, 1)");
  }
}

SubsetSelectionResult SelectBestSubsets(const Eigen::MatrixXd& theta, const Eigen::MatrixXd& y,
                                        const SubsetSelectionOptions& options) {
  options.Validate();
  if (theta.rows() != y.rows()) {
    std::ostringstream message;
    message << "SelectBestSubsets: theta has " << theta.rows() << " rows but y has " << y.rows()
            << "; both need one row per sample";
    throw std::invalid_argument(message.str());
  }
  const bool aicc = options.criterion == SubsetCriterion::kAicc;
  if (theta.rows() <= options.max_terms + (aicc ? 1 : 0)) {
    std::ostringstream message;
    message << "SelectBestSubsets: " << theta.rows() << " samples for supports of up to "
            << options.max_terms << " terms; the criterion needs more samples than terms";
    throw std::invalid_argument(message.str());
  }
  if (!theta.allFinite() || !y.allFinite()) {
    throw std::invalid_argument("SelectBestSubsets: theta or y has a non-finite entry");
  }
  const int num_terms = static_cast<int>(theta.cols());
  const double num_samples = static_cast<double>(theta.rows());

  // Unit-norm columns; identically zero columns never enter a support.
  Eigen::VectorXd norms = theta.colwise().norm().transpose();
  Eigen::MatrixXd unit_theta = theta;
  std::vector<int> usable;
  for (int j = 0; j < num_terms; ++j) {
    if (norms[j] > 0.0) {
      unit_theta.col(j) /= norms[j];
      usable.push_back(j);
    }
  }
  const int num_usable = static_cast<int>(usable.size());
  const int max_terms = std::min(options.max_terms, num_usable);

  SubsetSelectionResult result;
  result.coefficients = Eigen::MatrixXd::Zero(num_terms, y.cols());
  result.criterion.resize(y.cols());
  result.residual_sum_of_squares.resize(y.cols());
  Eigen::VectorXd solution;
  for (int target = 0; target < y.cols(); ++target) {
    const Eigen::VectorXd column = y.col(target);
    const double floor = std::pow(options.relative_floor * column.norm(), 2);
    auto criterion = [&](double rss, int size) {
      const double fit = num_samples * std::log(std::max(rss, floor) / num_samples);
      if (aicc) {
        return fit + 2.0 * size + 2.0 * size * (size + 1) / (num_samples - size - 1);
      }
      return fit + size * std::log(num_samples);
    };
    // The empty support is the baseline.
    std::vector<int> best_support;
    double best_rss = column.squaredNorm();
    double best_criterion = criterion(best_rss, 0);
    // Every combination of k usable columns, in lexicographic order.
    for (int k = 1; k <= max_terms; ++k) {
      std::vector<int> pick(k);
      for (int i = 0; i < k; ++i) pick[i] = i;
      std::vector<int> support(k);
      while (true) {
        for (int i = 0; i < k; ++i) support[i] = usable[pick[i]];
        double rss = 0.0;
        ++result.supports_evaluated;
        if (SolveSupport(unit_theta, column, support, options.rank_tolerance, solution, rss)) {
          const double value = criterion(rss, k);
          // Strictly better criterion, or an equal one with a smaller RSS at this (larger or
          // equal) size is not preferred: ties keep the earlier, smaller support.
          if (value < best_criterion) {
            best_criterion = value;
            best_rss = rss;
            best_support = support;
          }
        } else {
          ++result.supports_skipped;
        }
        int i = k - 1;
        while (i >= 0 && pick[i] == num_usable - k + i) --i;
        if (i < 0) break;
        ++pick[i];
        for (int j = i + 1; j < k; ++j) pick[j] = pick[j - 1] + 1;
      }
    }
    // The paper's threshold on the chosen support, refitted until it settles.
    std::vector<int> support = best_support;
    Eigen::VectorXd coefficients = Eigen::VectorXd::Zero(num_terms);
    double rss = column.squaredNorm();
    for (int pass = 0; pass <= static_cast<int>(best_support.size()); ++pass) {
      coefficients.setZero();
      if (!SolveSupport(unit_theta, column, support, options.rank_tolerance, solution, rss)) {
        assert(false && "a subset of a full-rank support is full rank");
      }
      std::vector<int> kept;
      for (std::size_t i = 0; i < support.size(); ++i) {
        coefficients[support[i]] = solution[i] / norms[support[i]];
        if (std::abs(coefficients[support[i]]) >= options.threshold) kept.push_back(support[i]);
      }
      if (kept.size() == support.size()) break;
      support = kept;
    }
    result.coefficients.col(target) = coefficients;
    result.criterion[target] = criterion(rss, static_cast<int>(support.size()));
    result.residual_sum_of_squares[target] = rss;
  }
  return result;
}

}  // namespace sysid
