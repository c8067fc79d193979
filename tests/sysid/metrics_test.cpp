// Tests of sysid/metrics.hpp: the normalised-RMSE fit against values computed by hand.

#include "sysid/metrics.hpp"

#include <Eigen/Core>
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <initializer_list>
#include <stdexcept>

#include "test_util.hpp"

namespace {
using Vector = Eigen::VectorXd;
Vector Values(std::initializer_list<double> values) {
  Vector v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (const double value : values) v[i++] = value;
  return v;
}
}  // namespace

BOOST_AUTO_TEST_SUITE(metrics)

// y = (1, 2, 3, 4, 5), ŷ = (1, 2, 3, 4, 6): ȳ = 3, ‖y − ȳ‖ = √(4 + 1 + 0 + 1 + 4) = √10,
// ‖y − ŷ‖ = 1, so fit = 100 (1 − 1/√10) = 68.377223398316206...
BOOST_AUTO_TEST_CASE(fit_percent_matches_the_hand_computed_value) {
  const double fit = sysid::FitPercent(Values({1, 2, 3, 4, 5}), Values({1, 2, 3, 4, 6}));
  BOOST_TEST(std::abs(fit - 68.377223398316206) < 1e-12);
  // The same numbers in another unit (millivolts for volts) give the same fit.
  const double scaled =
      sysid::FitPercent(1000.0 * Values({1, 2, 3, 4, 5}), 1000.0 * Values({1, 2, 3, 4, 6}));
  BOOST_TEST(std::abs(scaled - fit) < 1e-12);
}

// 100 for a perfect prediction, 0 for the mean of the measurements, and below 0 for a prediction
// further from y than ȳ: y = (0, 2), ŷ = (2, 0) gives ‖y − ŷ‖ = √8 = 2‖y − ȳ‖, fit = −100.
BOOST_AUTO_TEST_CASE(fit_percent_is_100_for_a_perfect_prediction_and_0_for_the_mean) {
  const Vector y = Values({0.5, -1.0, 2.0, 4.0});
  BOOST_TEST(sysid::FitPercent(y, y) == 100.0);
  BOOST_TEST(std::abs(sysid::FitPercent(y, Vector::Constant(4, y.mean()))) < 1e-12);
  BOOST_TEST(std::abs(sysid::FitPercent(Values({0, 2}), Values({2, 0})) + 100.0) < 1e-12);
}

// A constant or empty y has nothing to normalise by: NaN. Different sizes are an error.
BOOST_AUTO_TEST_CASE(fit_percent_of_a_constant_signal_is_nan_and_sizes_must_match) {
  BOOST_TEST(std::isnan(sysid::FitPercent(Vector::Ones(3), Vector::Zero(3))));
  BOOST_TEST(std::isnan(sysid::FitPercent(Vector(0), Vector(0))));
  BOOST_CHECK_EXCEPTION(sysid::FitPercent(Vector::Ones(3), Vector::Ones(2)),
                        std::invalid_argument,
                        test_util::MessageContains("FitPercent: 3 measured values but 2 predicted"));
}

BOOST_AUTO_TEST_SUITE_END()
