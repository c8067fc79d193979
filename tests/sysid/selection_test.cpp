#include "sysid/selection.hpp"

#include <Eigen/QR>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <random>
#include <string>

#include "test_util.hpp"

using test_util::MessageContains;

namespace {

// Columns [1, x, x², sin(x), y, x·y] of 60 samples, x, y ~ U(-1, 1).
Eigen::MatrixXd Library(int rows, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::MatrixXd theta(rows, 6);
  for (int i = 0; i < rows; ++i) {
    const double x = uniform(rng), y = uniform(rng);
    theta.row(i) << 1.0, x, x * x, std::sin(x), y, x * y;
  }
  return theta;
}

// ξ with 2 x − y: two of the six terms.
Eigen::VectorXd TwoTerms() {
  Eigen::VectorXd xi = Eigen::VectorXd::Zero(6);
  xi(1) = 2.0;
  xi(4) = -1.0;
  return xi;
}

// Θξ with Gaussian noise of σ = 0.01 (seeded).
Eigen::MatrixXd NoisyTargets(const Eigen::MatrixXd& theta, const Eigen::VectorXd& xi) {
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.01);
  Eigen::MatrixXd y = theta * xi;
  for (int i = 0; i < y.rows(); ++i) y(i, 0) += noise(rng);
  return y;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(selection)

// Exact data from a sparse Ξ must give that Ξ back, although sin(x) and x are nearly collinear on
// [-1, 1] (correlation 0.99).
BOOST_AUTO_TEST_CASE(recovers_the_sparse_support_from_exact_data) {
  const Eigen::MatrixXd theta = Library(60, 3);
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(6, 2);
  xi(3, 0) = 0.75;  // y0 = 0.75 sin(x) + 0.15 y
  xi(4, 0) = 0.15;
  xi(0, 1) = 1.0;  // y1 = 1 − 0.5 x·y
  xi(5, 1) = -0.5;
  sysid::SubsetSelectionOptions options;
  options.max_terms = 3;
  const sysid::SubsetSelectionResult result = sysid::SelectBestSubsets(theta, theta * xi, options);
  // 1e-12: least squares on exact data, conditioned well enough that only round-off remains.
  BOOST_TEST((result.coefficients - xi).cwiseAbs().maxCoeff() < 1e-12);
  // Σ_{k=0..3} C(6, k) − 1 = 41 supports per target.
  BOOST_TEST(result.supports_evaluated == 2 * 41);
}

// With noise the criterion still prefers the true support over one more term that fits noise.
BOOST_AUTO_TEST_CASE(criterion_rejects_terms_that_only_fit_noise) {
  const Eigen::MatrixXd theta = Library(200, 11);
  const Eigen::VectorXd xi = TwoTerms();
  const Eigen::MatrixXd y = NoisyTargets(theta, xi);
  sysid::SubsetSelectionOptions options;
  options.threshold = 0.0;
  const sysid::SubsetSelectionResult result = sysid::SelectBestSubsets(theta, y, options);
  for (int j = 0; j < 6; ++j) BOOST_TEST(((result.coefficients(j, 0) != 0.0) == (xi(j) != 0.0)));
  // 0.01 noise on 200 samples: the coefficients' standard errors are ~1e-3; 5e-3 is 5 sigma.
  BOOST_TEST((result.coefficients.col(0) - xi).cwiseAbs().maxCoeff() < 5e-3);
}

// AICc ranks the supports by its own formula: the reported criterion is the formula at the chosen
// support, and no smaller than the formula at the true support, fitted here by hand (AICc
// penalises a term by about 2 where BIC takes ln 200 = 5.3, so it may keep one more term). AICc
// needs two samples more than terms.
BOOST_AUTO_TEST_CASE(aicc_ranks_supports_by_its_formula) {
  const Eigen::MatrixXd theta = Library(200, 11);
  const Eigen::VectorXd xi = TwoTerms();
  const Eigen::MatrixXd y = NoisyTargets(theta, xi);
  sysid::SubsetSelectionOptions options;
  options.threshold = 0.0;
  options.criterion = sysid::SubsetCriterion::kAicc;
  const sysid::SubsetSelectionResult result = sysid::SelectBestSubsets(theta, y, options);
  const auto aicc = [](double rss, double n, double k) {
    return n * std::log(rss / n) + 2.0 * k + 2.0 * k * (k + 1.0) / (n - k - 1.0);
  };
  const double k = static_cast<double>((result.coefficients.col(0).array() != 0.0).count());
  BOOST_TEST(result.criterion[0] == aicc(result.residual_sum_of_squares[0], 200.0, k),
             boost::test_tools::tolerance(1e-12));
  Eigen::MatrixXd true_columns(200, 2);
  true_columns << theta.col(1), theta.col(4);
  const Eigen::VectorXd fitted = true_columns.colPivHouseholderQr().solve(y.col(0));
  const double true_rss = (y.col(0) - true_columns * fitted).squaredNorm();
  BOOST_TEST(result.criterion[0] <= aicc(true_rss, 200.0, 2.0) + 1e-9);
  // Every true term is kept.
  BOOST_TEST(result.coefficients(1, 0) != 0.0);
  BOOST_TEST(result.coefficients(4, 0) != 0.0);
  BOOST_TEST(std::string(sysid::ToString(sysid::SubsetCriterion::kAicc)) == "aicc");
  // max_terms 5: BIC needs 6 samples, AICc 7.
  options.max_terms = 5;
  BOOST_CHECK_NO_THROW(sysid::SelectBestSubsets(theta.topRows(6), y.topRows(6), [&] {
    sysid::SubsetSelectionOptions bic = options;
    bic.criterion = sysid::SubsetCriterion::kBic;
    return bic;
  }()));
  BOOST_CHECK_EXCEPTION(sysid::SelectBestSubsets(theta.topRows(6), y.topRows(6), options),
                        std::invalid_argument, MessageContains("more samples than terms"));
}

// Duplicated columns never enter a support together.
BOOST_AUTO_TEST_CASE(skips_rank_deficient_supports) {
  Eigen::MatrixXd theta = Library(30, 2);
  theta.col(2) = theta.col(1);  // x² replaced by a copy of x
  const Eigen::MatrixXd y = theta.col(1) * 3.0 + theta.col(4);
  const sysid::SubsetSelectionResult result = sysid::SelectBestSubsets(theta, y);
  BOOST_TEST(result.supports_skipped > 0);
  BOOST_TEST(((result.coefficients(1, 0) == 0.0) != (result.coefficients(2, 0) == 0.0)));
  BOOST_TEST(std::abs(result.coefficients(1, 0) + result.coefficients(2, 0) - 3.0) < 1e-12);
}

BOOST_AUTO_TEST_CASE(threshold_removes_small_coefficients_and_refits) {
  const Eigen::MatrixXd theta = Library(40, 9);
  const Eigen::MatrixXd y = theta.col(1) * 1.0 + theta.col(4) * 1e-4;
  sysid::SubsetSelectionOptions options;
  options.threshold = 1e-3;
  const sysid::SubsetSelectionResult result = sysid::SelectBestSubsets(theta, y, options);
  BOOST_TEST(result.coefficients(4, 0) == 0.0);
  // The support left is {1}, refitted by least squares on it alone: ξ₁ = θ₁ᵀy / θ₁ᵀθ₁ =
  // 1 + 1e-4·θ₁ᵀθ₄/θ₁ᵀθ₁, not the 1 of the fit before the cut. 1e-12 relative: one division
  // and two dot products of 40 terms, against a shift of 1e-4 times a correlation of order 0.1.
  for (int j = 0; j < theta.cols(); ++j) {
    if (j != 1) BOOST_TEST(result.coefficients(j, 0) == 0.0, "term " << j);
  }
  const double refit = theta.col(1).dot(y.col(0)) / theta.col(1).squaredNorm();
  BOOST_TEST(std::abs(refit - 1.0) > 1e-7);  // so the check below tells refit from no refit
  BOOST_TEST(std::abs(result.coefficients(1, 0) - refit) <= 1e-12 * std::abs(refit));
}

BOOST_AUTO_TEST_CASE(rejects_bad_input_and_names_it) {
  sysid::SubsetSelectionOptions options;
  options.max_terms = 0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("SubsetSelectionOptions::max_terms"));
  const Eigen::MatrixXd theta = Library(10, 1);
  BOOST_CHECK_EXCEPTION(sysid::SelectBestSubsets(theta, Eigen::MatrixXd::Zero(9, 1)),
                        std::invalid_argument, MessageContains("theta has 10 rows but y has 9"));
  BOOST_CHECK_EXCEPTION(sysid::SelectBestSubsets(Library(5, 1), Eigen::MatrixXd::Zero(5, 1)),
                        std::invalid_argument, MessageContains("more samples than terms"));
  Eigen::MatrixXd y = Eigen::MatrixXd::Zero(10, 1);
  y(3, 0) = std::nan("");
  BOOST_CHECK_EXCEPTION(sysid::SelectBestSubsets(theta, y), std::invalid_argument,
                        MessageContains("non-finite"));
}

BOOST_AUTO_TEST_SUITE_END()
