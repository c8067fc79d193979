// Tests of sysid/stlsq.hpp: sparse recovery, thresholding, ridge, normal equations, conditioning.
#include "sysid/stlsq.hpp"

#include <boost/test/unit_test.hpp>
#include <random>

#include "test_util.hpp"

using test_util::MessageContains;

namespace {

// Θ = [1 x y x² xy y²] at random points.
Eigen::MatrixXd QuadraticLibrary(int rows, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> dist(-2.0, 2.0);
  Eigen::MatrixXd theta(rows, 6);
  for (int i = 0; i < rows; ++i) {
    const double x = dist(rng), y = dist(rng);
    theta.row(i) << 1.0, x, y, x * x, x * y, y * y;
  }
  return theta;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(stlsq)

BOOST_AUTO_TEST_CASE(recovers_sparse_coefficients_from_exact_data) {
  const Eigen::MatrixXd theta = QuadraticLibrary(200, 7);
  Eigen::MatrixXd xi_true = Eigen::MatrixXd::Zero(6, 2);
  xi_true(2, 0) = 1.0;                          // x' = y
  xi_true(1, 1) = -1.0;
  xi_true(4, 1) = -0.5;                         // y' = -x - 0.5xy
  const sysid::StlsqResult fit = sysid::FitStlsq(theta, theta * xi_true);
  BOOST_TEST(fit.status == sysid::StlsqStatus::kConverged);
  // Exact data and a well-conditioned Θ: only rounding remains (κ ~ 10, ε ~ 1e-16).
  BOOST_TEST((fit.coefficients - xi_true).cwiseAbs().maxCoeff() < 1e-12);
  // Every coefficient off the support is exactly zero, not merely small.
  for (int j = 0; j < 6; ++j) {
    for (int k = 0; k < 2; ++k) {
      if (xi_true(j, k) == 0.0) BOOST_TEST(fit.coefficients(j, k) == 0.0);
    }
  }
  BOOST_TEST(fit.residual_sum_of_squares.maxCoeff() < 1e-20);
}

BOOST_AUTO_TEST_CASE(threshold_removes_small_true_terms_and_ridge_shrinks) {
  const Eigen::MatrixXd theta = QuadraticLibrary(300, 3);
  Eigen::VectorXd xi = Eigen::VectorXd::Zero(6);
  xi[1] = 2.0;
  xi[5] = 0.05;  // below a threshold of 0.1: must be cut
  sysid::StlsqOptions options;
  options.threshold = 0.1;
  const auto fit = sysid::FitStlsq(theta, theta * xi, options);
  BOOST_TEST(fit.coefficients(5, 0) == 0.0);
  BOOST_TEST(fit.coefficients(1, 0) != 0.0);
  // Without unbiasing, the ridge solution on the support {x} is b/(G + α) exactly.
  options.unbias = false;
  options.alpha = 10.0;
  const auto ridge = sysid::FitStlsq(theta, theta * xi, options);
  const Eigen::VectorXd y = theta * xi;
  const double expected = theta.col(1).dot(y) / (theta.col(1).squaredNorm() + 10.0);
  BOOST_TEST(std::abs(ridge.coefficients(1, 0) - expected) <= 1e-12 * std::abs(expected));
}

BOOST_AUTO_TEST_CASE(normalised_columns_make_the_threshold_scale_free) {
  // A term with a large column and a small true coefficient: raw thresholding cuts it,
  // normalised thresholding (on its share ξ·‖Θ_j‖/‖y‖ of the target) keeps it.
  Eigen::MatrixXd theta = QuadraticLibrary(300, 11);
  theta.col(3) *= 1000.0;
  Eigen::VectorXd xi = Eigen::VectorXd::Zero(6);
  xi[1] = 1.0;
  xi[3] = 0.01;
  sysid::StlsqOptions options;
  options.threshold = 0.1;
  BOOST_TEST(sysid::FitStlsq(theta, theta * xi, options).coefficients(3, 0) == 0.0);
  options.normalize_columns = true;
  options.threshold = 0.01;  // now a share of the target: x carries 6.5% of it, x² 99.5%
  const auto fit = sysid::FitStlsq(theta, theta * xi, options);
  BOOST_TEST(std::abs(fit.coefficients(3, 0) - 0.01) < 1e-12);
  BOOST_TEST(std::abs(fit.coefficients(1, 0) - 1.0) < 1e-12);
  // ... and the same share-of-target threshold cuts a term worth 5% of y when set to 10%, whatever
  // the scale of y.
  Eigen::VectorXd small = Eigen::VectorXd::Zero(6);
  small[1] = 1.0;
  small[2] = 0.05 * theta.col(1).norm() / theta.col(2).norm();
  options.threshold = 0.1;
  for (const double scale : {1e-6, 1.0, 1e6}) {
    const Eigen::VectorXd y = scale * (theta * small);
    const auto cut = sysid::FitStlsq(theta, y, options);
    BOOST_TEST(cut.coefficients(2, 0) == 0.0);
    BOOST_TEST(std::abs(cut.coefficients(1, 0) / scale - 1.0) < 0.1);
  }
}

BOOST_AUTO_TEST_CASE(streamed_normal_equations_equal_the_whole_matrix_ones) {
  const Eigen::MatrixXd theta = QuadraticLibrary(1000, 5);
  const Eigen::MatrixXd y = theta.col(1) - 0.3 * theta.col(4);
  sysid::NormalEquations streamed;
  streamed.Reset(6, 1);
  for (int begin = 0; begin < 1000; begin += 333) {
    const int rows = std::min(333, 1000 - begin);
    streamed.Accumulate(theta.middleRows(begin, rows), y.middleRows(begin, rows));
  }
  const sysid::NormalEquations whole = sysid::FormNormalEquations(theta, y);
  // Sums in a different order agree to rounding (1000 terms of O(10): ~1e-12 relative).
  BOOST_TEST((streamed.gram - theta.transpose() * theta).norm() <= 1e-11 * whole.gram.norm());
  BOOST_TEST((streamed.gram - streamed.gram.transpose()).norm() == 0.0);
  BOOST_TEST(streamed.num_samples == 1000);
}

BOOST_AUTO_TEST_CASE(collinear_terms_are_detected_and_named) {
  Eigen::MatrixXd theta = QuadraticLibrary(100, 9);
  theta.col(5) = 2.0 * theta.col(1) - theta.col(2);  // y² column replaced by 2x − y
  const auto fit = sysid::FitStlsq(theta, theta.col(1));
  BOOST_TEST(fit.status == sysid::StlsqStatus::kRankDeficient);
  BOOST_TEST(fit.conditioning.rank == 5);
  BOOST_REQUIRE(fit.conditioning.collinear.size() == 1u);
  BOOST_TEST(fit.conditioning.collinear[0].terms == (std::vector<int>{1, 2, 5}),
             boost::test_tools::per_element());
  const std::string text = sysid::DescribeCollinearity(
      fit.conditioning, {"1", "x", "y", "x^2", "x*y", "c"});
  BOOST_TEST(text.find("terms 'x', 'y' and 'c' are collinear") != std::string::npos, text);

  Eigen::MatrixXd zero = QuadraticLibrary(50, 1);
  zero.col(3).setZero();
  const auto z = sysid::FitStlsq(zero, zero.col(1));
  BOOST_TEST(z.status == sysid::StlsqStatus::kRankDeficient);
  BOOST_TEST(z.conditioning.zero_columns == (std::vector<int>{3}), boost::test_tools::per_element());
  BOOST_TEST(z.coefficients(3, 0) == 0.0);
}

BOOST_AUTO_TEST_CASE(options_are_validated_with_the_field_name) {
  sysid::StlsqOptions options;
  options.threshold = -0.1;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("StlsqOptions::threshold = -0.1; must be >= 0"));
  options = {};
  options.alpha = -1;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("StlsqOptions::alpha"));
  options = {};
  options.max_iterations = 0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("StlsqOptions::max_iterations"));
  BOOST_CHECK_EXCEPTION(sysid::FitStlsq(Eigen::MatrixXd(3, 2), Eigen::MatrixXd(4, 1)),
                        std::invalid_argument, MessageContains("theta has 3 rows"));
}

BOOST_AUTO_TEST_SUITE_END()
