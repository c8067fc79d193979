// Tests for sysid/derivative.hpp: finite differences and Savitzky-Golay against closed forms,
// their orders of convergence, exactness on polynomials (ends included), and episode boundaries.

#include "sysid/derivative.hpp"

#include <boost/test/unit_test.hpp>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>

#include "sysid/fit.hpp"
#include "sysid/noisy_systems.hpp"
#include "test_util.hpp"

namespace {

using sysid::DerivativeOptions;
using Method = sysid::DerivativeOptions::Method;
using test_util::MessageContains;

DerivativeOptions Fd2() {
  DerivativeOptions options;
  options.method = Method::kFiniteDifference2;
  return options;
}

DerivativeOptions Fd4() {
  DerivativeOptions options;
  options.method = Method::kFiniteDifference4;
  return options;
}

DerivativeOptions SavGol(int window, int order) {
  DerivativeOptions options;
  options.method = Method::kSavitzkyGolay;
  options.window = window;
  options.order = order;
  return options;
}

Eigen::VectorXd UniformTimes(long n, double h, double t0 = 0.0) {
  Eigen::VectorXd t(n);
  for (long k = 0; k < n; ++k) t(k) = t0 + static_cast<double>(k) * h;
  return t;
}

// Steps drawn from [0.5 h, 1.5 h] with a fixed seed.
Eigen::VectorXd NonUniformTimes(long n, double h, unsigned seed) {
  std::mt19937 generator(seed);
  std::uniform_real_distribution<double> factor(0.5, 1.5);
  Eigen::VectorXd t(n);
  t(0) = 0.3;
  for (long k = 1; k < n; ++k) t(k) = t(k - 1) + h * factor(generator);
  return t;
}

// Steps h·(1 + level·r_k), r_k uniform in [−1/2, 1/2] with a fixed seed: a clock with timestamp
// jitter. Its jitter as derivative.hpp measures it (RelativeJitter) is level·max|r_k − r_med| /
// (1 + level·r_med): at most level (|r_med| < 1/2), and above 0.4·level for 20 or more draws.
Eigen::VectorXd JitteredTimes(long n, double h, double level, unsigned seed) {
  std::mt19937 generator(seed);
  std::uniform_real_distribution<double> r(-0.5, 0.5);
  Eigen::VectorXd t(n);
  t(0) = 0.0;
  for (long k = 1; k < n; ++k) t(k) = t(k - 1) + h * (1.0 + level * r(generator));
  return t;
}

// max_k |Δt_k − median Δt| / median Δt: the jitter sysid::kFd4MaxJitter bounds.
double RelativeJitter(const Eigen::VectorXd& t) {
  std::vector<double> steps;
  for (long k = 1; k < t.size(); ++k) steps.push_back(t(k) - t(k - 1));
  std::vector<double> sorted = steps;
  std::sort(sorted.begin(), sorted.end());
  const std::size_t m = sorted.size() / 2;
  const double median = sorted.size() % 2 ? sorted[m] : 0.5 * (sorted[m - 1] + sorted[m]);
  double largest = 0.0;
  for (double step : steps) largest = std::max(largest, std::abs(step - median));
  return largest / median;
}

// Max |d/dt sin(t) estimate − cos(t)| on the times t.
double MaxSinDerivativeErrorOn(const DerivativeOptions& options, const Eigen::VectorXd& t) {
  const Eigen::MatrixXd derivative = sysid::Differentiate(t, t.array().sin().matrix(), options);
  return (derivative.col(0) - t.array().cos().matrix()).cwiseAbs().maxCoeff();
}

double MaxStep(const Eigen::VectorXd& t) {
  return (t.tail(t.size() - 1) - t.head(t.size() - 1)).maxCoeff();
}

// Max |d/dt sin(t) estimate − cos(t)| on n uniform samples of step h from 0.
double MaxSinDerivativeError(const DerivativeOptions& options, long n, double h) {
  const Eigen::VectorXd t = UniformTimes(n, h);
  const Eigen::MatrixXd derivative = sysid::Differentiate(t, t.array().sin().matrix(), options);
  return (derivative.col(0) - t.array().cos().matrix()).cwiseAbs().maxCoeff();
}

// y = p(t) and dy/dt = p'(t) for p(t) = Σ c_k (t − 0.7)^k (shifted so no term vanishes at 0).
struct Polynomial {
  std::vector<double> coefficients;
  double Value(double t) const {
    double value = 0.0;
    for (std::size_t k = coefficients.size(); k-- > 0;) value = value * (t - 0.7) + coefficients[k];
    return value;
  }
  double Derivative(double t) const {
    double value = 0.0;
    for (std::size_t k = coefficients.size(); k-- > 1;) {
      value = value * (t - 0.7) + static_cast<double>(k) * coefficients[k];
    }
    return value;
  }
};

// Max |estimate − exact| of the derivative (derivative = true) or the smoothed value of p at t.
double MaxPolynomialError(const Polynomial& p, const Eigen::VectorXd& t,
                          const DerivativeOptions& options, bool derivative = true) {
  Eigen::MatrixXd y(t.size(), 1);
  for (long k = 0; k < t.size(); ++k) y(k, 0) = p.Value(t(k));
  const Eigen::MatrixXd estimate =
      derivative ? sysid::Differentiate(t, y, options) : sysid::Smooth(t, y, options);
  double error = 0.0;
  for (long k = 0; k < t.size(); ++k) {
    const double exact = derivative ? p.Derivative(t(k)) : p.Value(t(k));
    error = std::max(error, std::abs(estimate(k, 0) - exact));
  }
  return error;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(derivative)

BOOST_AUTO_TEST_CASE(validate_names_the_field_and_the_rule) {
  BOOST_CHECK_NO_THROW(SavGol(9, 3).Validate());
  BOOST_CHECK_EXCEPTION(SavGol(8, 3).Validate(), std::invalid_argument,
                        MessageContains("DerivativeOptions::window = 8; must be odd"));
  BOOST_CHECK_EXCEPTION(SavGol(1, 3).Validate(), std::invalid_argument,
                        MessageContains("DerivativeOptions::window = 1; must be >= 3"));
  BOOST_CHECK_EXCEPTION(SavGol(9, 0).Validate(), std::invalid_argument,
                        MessageContains("DerivativeOptions::order = 0; must be >= 1"));
  BOOST_CHECK_EXCEPTION(SavGol(31, 11).Validate(), std::invalid_argument,
                        MessageContains("DerivativeOptions::order = 11; must be <= 10"));
  BOOST_CHECK_EXCEPTION(SavGol(3, 3).Validate(), std::invalid_argument,
                        MessageContains("DerivativeOptions::window = 3; must be > order = 3"));
  // Window and order belong to Savitzky-Golay; the finite differences ignore them.
  DerivativeOptions fd = Fd2();
  fd.window = 8;
  BOOST_CHECK_NO_THROW(fd.Validate());
  BOOST_TEST(Fd2().MinimumSamples() == 3);
  BOOST_TEST(Fd4().MinimumSamples() == 5);
  BOOST_TEST(SavGol(11, 3).MinimumSamples() == 11);
}

BOOST_AUTO_TEST_CASE(parses_and_prints_the_cli_spec) {
  BOOST_TEST((sysid::ParseDerivativeSpec("fd").method == Method::kFiniteDifference2));
  BOOST_TEST((sysid::ParseDerivativeSpec("fd2").method == Method::kFiniteDifference2));
  BOOST_TEST((sysid::ParseDerivativeSpec("fd4").method == Method::kFiniteDifference4));
  const DerivativeOptions savgol = sysid::ParseDerivativeSpec("savgol:11:4");
  BOOST_TEST((savgol.method == Method::kSavitzkyGolay));
  BOOST_TEST(savgol.window == 11);
  BOOST_TEST(savgol.order == 4);
  BOOST_TEST((sysid::ParseDerivativeSpec("auto").method == Method::kAuto));
  BOOST_TEST((DerivativeOptions().method == Method::kAuto));  // the default
  for (const std::string spec : {"auto", "fd2", "fd4", "savgol:11:4"}) {
    BOOST_TEST(sysid::ToString(sysid::ParseDerivativeSpec(spec)) == spec);
  }
  for (const std::string spec :
       {"", "fd3", "savgol", "savgol:9", "savgol:a:3", "savgol:9:3x", "savgol:9:3:1", "spline"}) {
    BOOST_TEST_CONTEXT("spec '" << spec << "'") {
      BOOST_CHECK_EXCEPTION(sysid::ParseDerivativeSpec(spec), std::invalid_argument,
                            MessageContains("--derivative '" + spec +
                                            "': expected auto, fd, fd2, fd4 or savgol:WINDOW:ORDER"));
    }
  }
  BOOST_CHECK_EXCEPTION(
      sysid::ParseDerivativeSpec("savgol:8:3"), std::invalid_argument,
      MessageContains("--derivative 'savgol:8:3': DerivativeOptions::window = 8; must be odd"));
}

BOOST_AUTO_TEST_CASE(fd2_matches_cos_for_sin_on_uniform_and_non_uniform_times) {
  // Taylor: the central formula errs by h₊h₋/6·|y'''| and the one-sided end formula by
  // h₁(h₁+h₂)/6·|y'''|, both ≤ h_max²/3 for |y'''| ≤ 1.
  const Eigen::VectorXd uniform = UniformTimes(201, 2.0 * std::numbers::pi / 200);
  const Eigen::VectorXd non_uniform = NonUniformTimes(201, 2.0 * std::numbers::pi / 200, 11);
  for (const Eigen::VectorXd& t : {uniform, non_uniform}) {
    const Eigen::MatrixXd derivative = sysid::Differentiate(t, t.array().sin().matrix(), Fd2());
    const double error = (derivative.col(0) - t.array().cos().matrix()).cwiseAbs().maxCoeff();
    const double h = MaxStep(t);
    BOOST_TEST(error <= h * h / 3.0);
    BOOST_TEST(error > 0.0);
  }
}

BOOST_AUTO_TEST_CASE(fd2_converges_at_second_order_and_fd4_at_fourth) {
  // Halving h divides an O(h^p) error by 2^p; ends included, since the maximum is taken over
  // every sample. The ranges allow for the O(h^(p+1)) terms at these step sizes.
  const double fd2_ratio =
      MaxSinDerivativeError(Fd2(), 101, 0.02) / MaxSinDerivativeError(Fd2(), 201, 0.01);
  BOOST_TEST(fd2_ratio > 3.8);
  BOOST_TEST(fd2_ratio < 4.2);
  const double fd4_ratio =
      MaxSinDerivativeError(Fd4(), 51, 0.04) / MaxSinDerivativeError(Fd4(), 101, 0.02);
  BOOST_TEST(fd4_ratio > 15.0);
  BOOST_TEST(fd4_ratio < 17.0);
  // And fd4 beats fd2 at the same step by orders of magnitude.
  BOOST_TEST(MaxSinDerivativeError(Fd4(), 101, 0.02) <
             1e-3 * MaxSinDerivativeError(Fd2(), 101, 0.02));
}

BOOST_AUTO_TEST_CASE(fd2_converges_at_second_order_on_non_uniform_times) {
  // The same random step pattern at half the size: every step halves, so the error quarters.
  std::mt19937 generator(5);
  std::uniform_real_distribution<double> factor(0.5, 1.5);
  std::vector<double> steps(100);
  for (double& step : steps) step = factor(generator);
  double errors[2];
  for (int level = 0; level < 2; ++level) {
    const double h = 0.02 / (1 << level);
    Eigen::VectorXd t(101);
    t(0) = 0.0;
    for (long k = 1; k <= 100; ++k) t(k) = t(k - 1) + h * steps[k - 1];
    const Eigen::MatrixXd derivative = sysid::Differentiate(t, t.array().sin().matrix(), Fd2());
    errors[level] = (derivative.col(0) - t.array().cos().matrix()).cwiseAbs().maxCoeff();
  }
  BOOST_TEST(errors[0] / errors[1] > 3.6);
  BOOST_TEST(errors[0] / errors[1] < 4.4);
}

// A 1 kHz clock jitters: fd4 takes its weights from the actual times, so it stays fourth order
// and as accurate as on exactly uniform times. Ignoring the jitter (the uniform formulas with the
// mean step) would add an error of order 3·J·|x'| that does not shrink with h: 1.5e-3 at J = 5e-4,
// four orders of magnitude above fd4's error at h = 0.02 (about h⁴/5 = 3e-8, at the ends).
BOOST_AUTO_TEST_CASE(fd4_stays_fourth_order_with_timestamp_jitter) {
  for (const double level : {2e-5, 5e-4}) {
    BOOST_TEST_CONTEXT("jitter " << level) {
      const Eigen::VectorXd coarse = JitteredTimes(51, 0.04, level, 21);
      const Eigen::VectorXd fine = JitteredTimes(101, 0.02, level, 22);
      for (const Eigen::VectorXd* t : {&coarse, &fine}) {
        // The jitter is what it says (JitteredTimes: between 0.4 and 1 times `level`).
        BOOST_TEST_REQUIRE(RelativeJitter(*t) <= level);
        BOOST_TEST_REQUIRE(RelativeJitter(*t) >= 0.4 * level);
      }
      const double coarse_error = MaxSinDerivativeErrorOn(Fd4(), coarse);
      const double fine_error = MaxSinDerivativeErrorOn(Fd4(), fine);
      BOOST_TEST_MESSAGE("fd4 with jitter " << level << ": max error " << coarse_error
                                            << " at h = 0.04, " << fine_error << " at h = 0.02");
      // Halving h divides the O(h⁴) error by 16. The bounds are those of the uniform test
      // (fd2_converges_at_second_order_and_fd4_at_fourth, the O(h⁵) terms at these steps); the
      // jitter moves each stencil's error constant Π|t_i − t_j| by a factor within
      // (1 ± level/2)⁴, at most 0.1 %.
      BOOST_TEST(coarse_error / fine_error > 15.0);
      BOOST_TEST(coarse_error / fine_error < 17.0);
      // The same error as on exactly uniform times, within 1 %: the largest error is the one-sided
      // formula's at t = 0 (f⁽⁵⁾ = cos ≈ 1 there, against |cos 2| = 0.42 at the other end), whose
      // constant the jitter moves by at most 0.1 % (above); the rest is the O(h⁵) term, equal on
      // both grids to O(level).
      const double uniform_error = MaxSinDerivativeError(Fd4(), 101, 0.02);
      BOOST_TEST(std::abs(fine_error / uniform_error - 1.0) < 0.01);
    }
  }
}

// Above sysid::kFd4MaxJitter fd4 refuses, naming the measured jitter, the level and what to use
// instead; just below it, it accepts.
BOOST_AUTO_TEST_CASE(fd4_refuses_jitter_above_the_level_and_names_it) {
  BOOST_TEST(sysid::kFd4MaxJitter == 1e-3);  // the documented level (derivative.hpp, CLI.md)
  // 1 kHz steps, one of them 1 + 2e-3 times as long: jitter 2e-3 (to ~1e-12, the rounding of
  // k·h relative to h).
  Eigen::VectorXd t = UniformTimes(40, 1e-3);
  t.tail(20).array() += 2e-3 * 1e-3;
  const Eigen::MatrixXd y = t.array().sin().matrix();
  BOOST_CHECK_EXCEPTION(sysid::Differentiate(t, y, Fd4()), std::invalid_argument,
                        MessageContains("fd4 accepts timestamp jitter up to 0.001 (max |step - "
                                        "median step| / median step), but these times have "
                                        "0.002: the step from t(19) = 0.019 to t(20) = "));
  BOOST_CHECK_EXCEPTION(sysid::Differentiate(t, y, Fd4()), std::invalid_argument,
                        MessageContains("; use fd2 (any spacing) or savgol:WINDOW:ORDER"));
  sysid::Trajectory data;
  data.source = "clock.csv";
  data.state_names = {"x"};
  sysid::Episode episode;
  episode.t = t;
  episode.x = y;
  episode.u.resize(t.size(), 0);
  data.episodes.push_back(episode);
  BOOST_CHECK_EXCEPTION(sysid::StateDerivatives(data, Fd4()), std::runtime_error,
                        MessageContains("clock.csv: episode 0 is not uniformly sampled: timestamp "
                                        "jitter 0.002"));
  BOOST_CHECK_EXCEPTION(sysid::StateDerivatives(data, Fd4()), std::runtime_error,
                        MessageContains("fd4 accepts at most 0.001 (max |step - median step| / "
                                        "median step): use fd2 (any spacing) or "
                                        "savgol:WINDOW:ORDER"));
  // 0.9e-3: inside the level (the ~1e-12 of rounding cannot push it over), accepted.
  Eigen::VectorXd inside = UniformTimes(40, 1e-3);
  inside.tail(20).array() += 0.9e-3 * 1e-3;
  BOOST_CHECK_NO_THROW(sysid::Differentiate(inside, y, Fd4()));
  episode.t = inside;
  data.episodes = {episode};
  BOOST_CHECK_NO_THROW(sysid::StateDerivatives(data, Fd4()));
}

BOOST_AUTO_TEST_CASE(stencils_are_exact_for_polynomials_of_their_order_up_to_the_ends) {
  // Tolerance: rounding only; the values are O(10) and the steps 0.1, so ~1e-14/0.1 per term.
  const Polynomial quadratic{{1.5, -2.0, 3.0}};
  const Polynomial quartic{{1.0, 2.0, -1.0, 0.5, 0.25}};
  const Eigen::VectorXd uniform = UniformTimes(20, 0.1);
  const Eigen::VectorXd non_uniform = NonUniformTimes(20, 0.1, 3);
  // fd2: second order, so exact for quadratics, on any spacing, one-sided ends included.
  BOOST_TEST(MaxPolynomialError(quadratic, uniform, Fd2()) < 1e-11);
  BOOST_TEST(MaxPolynomialError(quadratic, non_uniform, Fd2()) < 1e-11);
  BOOST_TEST(MaxPolynomialError(Polynomial{{0.0, 0.0, 0.0, 1.0}}, uniform, Fd2()) > 1e-3);
  // fd4: fourth order, exact for quartics, including the 5-point one-sided ends; with timestamp
  // jitter (5e-4, within kFd4MaxJitter) too, its weights coming from the actual times.
  BOOST_TEST(MaxPolynomialError(quartic, uniform, Fd4()) < 1e-11);
  BOOST_TEST(MaxPolynomialError(quartic, JitteredTimes(20, 0.1, 5e-4, 3), Fd4()) < 1e-11);
  BOOST_TEST(MaxPolynomialError(Polynomial{{0.0, 0.0, 0.0, 0.0, 0.0, 1.0}}, uniform, Fd4()) > 1e-6);
}

BOOST_AUTO_TEST_CASE(savitzky_golay_is_exact_for_polynomials_up_to_its_order) {
  // A least-squares fit of degree `order` reproduces any polynomial of that degree, so both the
  // derivative and the smoothed value are exact, in the shifted windows at the ends too.
  // Tolerance: rounding in the local QR fits of O(10) values.
  const Eigen::VectorXd uniform = UniformTimes(40, 0.05);
  const Eigen::VectorXd non_uniform = NonUniformTimes(40, 0.05, 17);
  const Polynomial cubic{{2.0, -1.0, 3.0, -4.0}};
  const Polynomial quartic{{2.0, -1.0, 3.0, -4.0, 5.0}};
  const Polynomial sextic{{1.0, 0.5, -2.0, 1.0, 3.0, -1.0, 2.0}};
  for (const Eigen::VectorXd& t : {uniform, non_uniform}) {
    BOOST_TEST(MaxPolynomialError(cubic, t, SavGol(9, 3)) < 1e-9);
    BOOST_TEST(MaxPolynomialError(cubic, t, SavGol(9, 3), /*derivative=*/false) < 1e-10);
    BOOST_TEST(MaxPolynomialError(quartic, t, SavGol(11, 4)) < 1e-9);
    BOOST_TEST(MaxPolynomialError(sextic, t, SavGol(15, 6)) < 1e-8);
    BOOST_TEST(MaxPolynomialError(Polynomial{{0.0, 1.0, 1.0}}, t, SavGol(3, 2)) < 1e-10);
    // One degree more is not reproduced (the fit really is of degree `order`).
    BOOST_TEST(MaxPolynomialError(quartic, t, SavGol(9, 3)) > 1e-4);
  }
}

BOOST_AUTO_TEST_CASE(savitzky_golay_uniform_weights_agree_with_per_window_fits) {
  // Times jittered by 1e-10 (1e-8 of a step) take the per-window path; on the same samples the
  // result must agree with the precomputed-weights path to within what the jitter itself moves:
  // about |y'|·1e-10 in value and that over a step (0.01) in slope, i.e. relative to the signal
  // (|y'| ≤ 2|y| here) ~2e-10 and ~2e-8, allowed up to 5e-10 and 2e-8; rounding is far below.
  const Eigen::VectorXd uniform = UniformTimes(300, 0.01);
  Eigen::VectorXd jittered = uniform;
  for (long k = 1; k < jittered.size(); k += 2) jittered(k) += 1e-10;
  Eigen::MatrixXd y(300, 2);
  y.col(0) = uniform.array().sin();
  y.col(1) = (2.0 * uniform.array()).exp();
  for (const DerivativeOptions& options : {SavGol(11, 3), SavGol(21, 5)}) {
    const Eigen::MatrixXd a = sysid::Differentiate(uniform, y, options);
    const Eigen::MatrixXd b = sysid::Differentiate(jittered, y, options);
    BOOST_TEST(((a - b).array() / (1.0 + a.array().abs())).abs().maxCoeff() < 2e-8);
    const Eigen::MatrixXd smooth_a = sysid::Smooth(uniform, y, options);
    const Eigen::MatrixXd smooth_b = sysid::Smooth(jittered, y, options);
    BOOST_TEST(((smooth_a - smooth_b).array() / (1.0 + smooth_a.array().abs())).abs().maxCoeff() <
               5e-10);
  }
}

BOOST_AUTO_TEST_CASE(savitzky_golay_reduces_the_error_of_fd2_on_noisy_data) {
  // sin(t) + white noise (σ = 1e-3) at h = 0.01: fd2 amplifies the noise by ~1/(√2 h) ≈ 70,
  // a 31-sample cubic fit averages it away. Require a fivefold smaller RMS error.
  const Eigen::VectorXd t = UniformTimes(629, 0.01);
  std::mt19937 generator(42);
  std::normal_distribution<double> noise(0.0, 1e-3);
  Eigen::MatrixXd y(t.size(), 1);
  for (long k = 0; k < t.size(); ++k) y(k, 0) = std::sin(t(k)) + noise(generator);
  const Eigen::VectorXd exact = t.array().cos();
  const auto rms = [&exact](const Eigen::MatrixXd& estimate) {
    return std::sqrt((estimate.col(0) - exact).squaredNorm() / static_cast<double>(exact.size()));
  };
  const double fd2_error = rms(sysid::Differentiate(t, y, Fd2()));
  const double savgol_error = rms(sysid::Differentiate(t, y, SavGol(31, 3)));
  BOOST_TEST(fd2_error > 0.03);  // the noise dominates fd2
  BOOST_TEST(savgol_error < 0.2 * fd2_error);
  // The smoothed values are closer to sin(t) than the noisy samples.
  const Eigen::MatrixXd smooth = sysid::Smooth(t, y, SavGol(31, 3));
  const Eigen::VectorXd truth = t.array().sin();
  BOOST_TEST((smooth.col(0) - truth).norm() < 0.5 * (y.col(0) - truth).norm());
}

BOOST_AUTO_TEST_CASE(smooth_returns_the_data_unchanged_for_finite_differences) {
  const Eigen::VectorXd t = UniformTimes(5, 0.1);
  Eigen::MatrixXd y(5, 2);
  y << 0.3, -1.0, 2.0, 0.5, -0.7, 4.0, 1.1, 1.2, 9.0, -3.0;
  BOOST_TEST((sysid::Smooth(t, y, Fd2()) - y).norm() == 0.0);
}

BOOST_AUTO_TEST_CASE(differentiate_rejects_bad_samples) {
  const Eigen::VectorXd t = UniformTimes(4, 0.1);
  BOOST_CHECK_EXCEPTION(sysid::Differentiate(t, Eigen::MatrixXd::Zero(3, 1), Fd2()),
                        std::invalid_argument,
                        MessageContains("Differentiate: t has 4 samples but y has 3 rows"));
  BOOST_CHECK_EXCEPTION(sysid::Differentiate(t, Eigen::MatrixXd::Zero(4, 1), Fd4()),
                        std::invalid_argument,
                        MessageContains("Differentiate: 4 samples; fd4 needs at least 5"));
  BOOST_CHECK_EXCEPTION(sysid::Differentiate(t, Eigen::MatrixXd::Zero(4, 1), SavGol(5, 2)),
                        std::invalid_argument,
                        MessageContains("Differentiate: 4 samples; savgol:5:2 needs at least 5"));
  Eigen::VectorXd repeated = t;
  repeated(2) = repeated(1);
  BOOST_CHECK_EXCEPTION(sysid::Differentiate(repeated, Eigen::MatrixXd::Zero(4, 1), Fd2()),
                        std::invalid_argument,
                        MessageContains("Differentiate: t(2) = 0.1 is not after t(1) = 0.1"));
  // Steps 0.1 but the last, 0.12: jitter 0.02 / 0.1 = 0.2, far above fd4's 1e-3.
  Eigen::VectorXd irregular = UniformTimes(6, 0.1);
  irregular(5) = 0.52;
  BOOST_CHECK_EXCEPTION(sysid::Differentiate(irregular, Eigen::MatrixXd::Zero(6, 1), Fd4()),
                        std::invalid_argument,
                        MessageContains("Differentiate: fd4 accepts timestamp jitter up to 0.001 "
                                        "(max |step - median step| / median step), but these "
                                        "times have 0.2: the step from t(4) = 0.4 to t(5) = 0.52"));
  BOOST_CHECK_EXCEPTION(sysid::Differentiate(t, Eigen::MatrixXd::Zero(4, 1), SavGol(4, 2)),
                        std::invalid_argument,
                        MessageContains("DerivativeOptions::window = 4; must be odd"));
}

BOOST_AUTO_TEST_CASE(episodes_never_share_a_stencil) {
  // Episode 0: x = t², y = t³ on t = 0..0.9; episode 1 continues in time but jumps to x = 7 − 3t,
  // y = 2t (values far from episode 0's). Each method is exact on each episode's own polynomial, so
  // any leak across the boundary would show as an error at the boundary samples.
  std::string csv = "episode,t,x,y\n";
  for (int k = 0; k < 20; ++k) {
    const int episode = k < 10 ? 0 : 1;
    const double t = 0.1 * k;
    const double x = episode == 0 ? t * t : 7.0 - 3.0 * t;
    const double y = episode == 0 ? t * t * t : 2.0 * t;
    csv += std::to_string(episode) + "," + sysid::FormatDouble(t) + "," + sysid::FormatDouble(x) +
           "," + sysid::FormatDouble(y) + "\n";
  }
  sysid::TrajectoryColumns columns;
  columns.state = {"x", "y"};
  const sysid::Trajectory trajectory =
      sysid::MakeTrajectory(sysid::ParseCsv(csv, "data.csv"), columns);
  BOOST_REQUIRE(trajectory.episodes.size() == 2u);
  const auto exact = [](int episode, double t) {
    return episode == 0 ? Eigen::RowVector2d(2.0 * t, 3.0 * t * t) : Eigen::RowVector2d(-3.0, 2.0);
  };
  // fd2 is exact for x (quadratic) only, so compare x alone for it; fd4 and savgol:5:3 for both.
  for (const DerivativeOptions& options : {Fd2(), Fd4(), SavGol(5, 3)}) {
    BOOST_TEST_CONTEXT("method " << sysid::ToString(options)) {
      const std::vector<Eigen::MatrixXd> derivatives = sysid::StateDerivatives(trajectory, options);
      BOOST_REQUIRE(derivatives.size() == 2u);
      for (int e = 0; e < 2; ++e) {
        const sysid::Episode& episode = trajectory.episodes[e];
        BOOST_REQUIRE(derivatives[e].rows() == 10);
        for (long k = 0; k < 10; ++k) {
          const Eigen::RowVector2d expected = exact(e, episode.t(k));
          BOOST_TEST(std::abs(derivatives[e](k, 0) - expected(0)) < 1e-10);
          if (options.method != Method::kFiniteDifference2) {
            BOOST_TEST(std::abs(derivatives[e](k, 1) - expected(1)) < 1e-9);
          }
        }
      }
    }
  }
  // The check is sharp: differentiating across the boundary gives a large error there.
  const Eigen::MatrixXd stacked =
      sysid::Differentiate(UniformTimes(20, 0.1), trajectory.StackedStates(), Fd2());
  BOOST_TEST(std::abs(stacked(9, 0) - 2.0 * 0.9) > 1.0);
}

BOOST_AUTO_TEST_CASE(state_derivatives_name_the_short_episode_and_its_line) {
  const std::string csv =
      "episode,t,x\n"
      "0,0,0\n0,1,1\n0,2,4\n0,3,9\n0,4,16\n"
      "# second episode\n"
      "1,0,0\n1,1,1\n1,2,2\n";
  sysid::TrajectoryColumns columns;
  columns.state = {"x"};
  const sysid::Trajectory trajectory =
      sysid::MakeTrajectory(sysid::ParseCsv(csv, "data.csv"), columns);
  BOOST_CHECK_NO_THROW(sysid::StateDerivatives(trajectory, Fd2()));
  BOOST_CHECK_EXCEPTION(sysid::StateDerivatives(trajectory, SavGol(5, 2)), std::runtime_error,
                        MessageContains("data.csv:8: episode 1 has 3 samples; savgol:5:2 needs at "
                                        "least 5"));
  BOOST_CHECK_EXCEPTION(sysid::StateDerivatives(trajectory, Fd4()), std::runtime_error,
                        MessageContains("data.csv:8: episode 1 has 3 samples; fd4 needs at least "
                                        "5"));
  const std::string irregular = "t,x\n0,0\n1,1\n2,2\n3.5,3\n4,4\n";
  const sysid::Trajectory uneven =
      sysid::MakeTrajectory(sysid::ParseCsv(irregular, "data.csv"), columns);
  // Steps 1, 1, 1.5, 0.5: median 1, jitter 0.5 (first at the step that ends on line 5).
  BOOST_CHECK_EXCEPTION(sysid::StateDerivatives(uneven, Fd4()), std::runtime_error,
                        MessageContains("data.csv:5: episode 0 is not uniformly sampled: timestamp "
                                        "jitter 0.5 (the step from t = 2 to 3.5 is 1.5, the "
                                        "median step 1); fd4 accepts at most 0.001"));
  BOOST_CHECK_NO_THROW(sysid::StateDerivatives(uneven, SavGol(5, 2)));
}

BOOST_AUTO_TEST_CASE(the_differentiation_matrix_is_the_method) {
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3), value(-1.0, 1.0);
  Eigen::VectorXd uniform = UniformTimes(60, 0.1);
  Eigen::VectorXd irregular = uniform;
  for (Eigen::Index k = 1; k < irregular.size(); ++k) irregular[k] += 0.1 * jitter(rng);
  // Jitter 5e-4 (within kFd4MaxJitter): fd4 on its per-sample weights.
  const Eigen::VectorXd jittered = JitteredTimes(60, 0.1, 5e-4, 4);
  Eigen::MatrixXd y(60, 3);
  for (Eigen::Index i = 0; i < y.size(); ++i) y.data()[i] = value(rng);
  const std::vector<std::pair<DerivativeOptions, const Eigen::VectorXd*>> cases = {
      {Fd2(), &uniform}, {Fd2(), &irregular}, {Fd4(), &uniform}, {Fd4(), &jittered},
      {SavGol(9, 3), &uniform}, {SavGol(11, 5), &irregular}};
  for (const auto& [options, t] : cases) {
    BOOST_TEST_INFO(sysid::ToString(options)
                    << (t == &uniform ? " uniform" : t == &jittered ? " jittered" : " irregular"));
    const Eigen::SparseMatrix<double> d = sysid::DifferentiationMatrix(*t, options);
    const Eigen::MatrixXd direct = sysid::Differentiate(*t, y, options);
    // The same arithmetic up to the order of the sums.
    BOOST_TEST((Eigen::MatrixXd(d * y) - direct).cwiseAbs().maxCoeff() <
               1e-12 * (1.0 + direct.cwiseAbs().maxCoeff()));
  }
  DerivativeOptions automatic;
  BOOST_CHECK_EXCEPTION(sysid::DifferentiationMatrix(uniform, automatic), std::invalid_argument,
                        MessageContains("not auto"));
}

BOOST_AUTO_TEST_CASE(auto_reads_the_sampling_and_the_noise) {
  using sysid::DerivativeUse;
  // Clean and uniform: fd4. Clean and non-uniform: fd2.
  const sysid::Trajectory lorenz = noisy_systems::Lorenz();
  BOOST_TEST((sysid::ChooseDerivative(lorenz).options.method == Method::kFiniteDifference4));
  sysid::Trajectory jittered = lorenz;
  jittered.episodes[0].t[10] += 1e-4;  // 5e-2 of the step 0.002: irregular, not jitter
  const sysid::DerivativeChoice non_uniform = sysid::ChooseDerivative(jittered);
  BOOST_TEST((non_uniform.options.method == Method::kFiniteDifference2));
  BOOST_TEST(non_uniform.reason.find("non-uniform") != std::string::npos, non_uniform.reason);
  // Noisy: a fit's targets keep the least-biased stencil; a derived signal gets a Savitzky-Golay
  // window that widens with the noise.
  int previous = 0;
  for (double level : {0.01, 0.05, 0.2}) {
    const sysid::Trajectory noisy = noisy_systems::WithNoise(lorenz, level, 1);
    const sysid::DerivativeChoice target = sysid::ChooseDerivative(noisy);
    const sysid::DerivativeChoice signal = sysid::ChooseDerivative(noisy, DerivativeUse::kSignal);
    BOOST_TEST_INFO(level << ": " << target.reason << " / " << signal.reason);
    BOOST_TEST((target.options.method == Method::kFiniteDifference4));
    BOOST_TEST((signal.options.method == Method::kSavitzkyGolay));
    BOOST_TEST(signal.options.window >= previous);
    previous = signal.options.window;
  }
  // Too short for anything but fd2.
  sysid::Trajectory tiny = lorenz;
  for (sysid::Episode& e : tiny.episodes) {
    e.t.conservativeResize(4);
    e.x.conservativeResize(4, 3);
    e.u.conservativeResize(4, 0);
  }
  BOOST_TEST((sysid::ChooseDerivative(tiny).options.method == Method::kFiniteDifference2));
}

// Timestamp jitter that fd4 accepts (sysid::kFd4MaxJitter) leaves the automatic choice at fd4,
// with the jitter named in the reason, and the derivatives it then computes are accepted; jitter
// above the level gives fd2. The same rule as fd4's own check, so auto never picks an fd4 that
// would refuse the data.
BOOST_AUTO_TEST_CASE(auto_chooses_fd4_on_times_with_accepted_jitter) {
  const sysid::Trajectory lorenz = noisy_systems::Lorenz();  // h = 0.002, clean
  struct Case {
    double level;        // JitteredTimes' level
    double longer_step;  // one step (the 100th of episode 0) this much longer, relative
  };
  // 2e-5 and 5e-4 are within 1e-3; the last case has one step 2.5e-3 longer, so its jitter is at
  // least 2.5e-3 − 5e-4 = 2e-3 (JitteredTimes' own deviation is at most its level).
  for (const Case c : {Case{2e-5, 0.0}, Case{5e-4, 0.0}, Case{5e-4, 2.5e-3}}) {
    BOOST_TEST_CONTEXT("jitter " << c.level << ", one step longer by " << c.longer_step) {
      sysid::Trajectory jittered = lorenz;
      unsigned seed = 31;
      for (sysid::Episode& e : jittered.episodes) {
        e.t = JitteredTimes(e.num_samples(), 0.002, c.level, seed++);
      }
      sysid::Episode& first = jittered.episodes[0];
      first.t.tail(first.num_samples() - 100).array() += 0.002 * c.longer_step;
      const bool accepted = c.longer_step == 0.0;
      BOOST_TEST_REQUIRE((RelativeJitter(first.t) <= sysid::kFd4MaxJitter) == accepted);
      const sysid::DerivativeChoice target = sysid::ChooseDerivative(jittered);
      BOOST_TEST_INFO(target.reason);
      if (accepted) {
        BOOST_TEST((target.options.method == Method::kFiniteDifference4));
        BOOST_TEST(target.reason.find(", uniform sampling (timestamp jitter ") != std::string::npos,
                   target.reason);
        BOOST_TEST(target.reason.find(" <= 0.001, the most fd4 accepts)") != std::string::npos,
                   target.reason);
        // What auto picks, fd4 computes on the same times.
        BOOST_CHECK_NO_THROW(sysid::StateDerivatives(jittered, DerivativeOptions()));
      } else {
        BOOST_TEST((target.options.method == Method::kFiniteDifference2));
        BOOST_TEST(target.reason.find("non-uniform sampling (timestamp jitter ") !=
                       std::string::npos,
                   target.reason);
        BOOST_TEST(target.reason.find(" > 0.001, the most fd4 accepts)") != std::string::npos,
                   target.reason);
      }
    }
  }
}

// The automatic choice against every fixed one, by the coefficients a fit gets with it: never
// much worse than the best, on clean and on noisy data of two systems.
BOOST_AUTO_TEST_CASE(auto_is_never_much_worse_than_the_best_fixed_choice) {
  struct System {
    const char* name;
    sysid::Trajectory data;
    std::vector<noisy_systems::TrueTerm> truth;
    double threshold;
  };
  const std::vector<System> systems = {
      {"lorenz", noisy_systems::Lorenz(), noisy_systems::LorenzTruth(), 0.5},
      {"oscillator", noisy_systems::ForcedOscillator(), noisy_systems::OscillatorTruth(), 0.1}};
  const std::vector<std::string> fixed = {"fd2", "fd4", "savgol:9:3", "savgol:21:3", "savgol:41:3",
                                          "savgol:81:3", "savgol:21:5", "savgol:61:5"};
  for (const System& system : systems) {
    const sysid::Library library =
        sysid::LibraryFromSpec("poly:2", system.data.state_names, system.data.control_names);
    for (double level : {0.0, 0.01, 0.05}) {
      // The Frobenius error averaged over 3 noise draws, for each method.
      const auto error = [&](const DerivativeOptions& derivative) {
        double sum = 0.0;
        for (std::uint64_t seed : {11, 12, 13}) {
          sysid::FitOptions options;
          options.derivative = derivative;
          options.stlsq.threshold = system.threshold;
          const sysid::Trajectory data = noisy_systems::WithNoise(system.data, level, seed);
          sum += noisy_systems::ScoreModel(sysid::FitModel(data, library, options).model,
                                           system.truth)
                     .frobenius_relative;
          if (level == 0.0) return sum;
        }
        return sum / 3.0;
      };
      double best = std::numeric_limits<double>::infinity();
      std::string best_name;
      for (const std::string& spec : fixed) {
        const double e = error(sysid::ParseDerivativeSpec(spec));
        BOOST_TEST_MESSAGE("  " << system.name << " " << level * 100 << "%, " << spec << ": " << e);
        if (e < best) {
          best = e;
          best_name = spec;
        }
      }
      const double automatic = error(DerivativeOptions());
      BOOST_TEST_MESSAGE(system.name << " " << level * 100 << "%: auto " << automatic << ", best "
                                     << best_name << " " << best);
      BOOST_TEST_INFO(system.name << " at " << level);
      // "Much worse": over 3x the best fixed method's error plus 0.2%, the spread between the
      // fixed methods' errors at 1% noise where every one keeps the right support (0.1-0.3% on
      // Lorenz); clean data get no allowance but 1e-6 relative.
      BOOST_TEST(automatic <= (level == 0.0 ? std::max(best, 1e-6) : 3.0 * best + 2e-3));
    }
  }
}

// As a signal (a --derive column), the automatic choice against the measured error of every
// candidate on Lorenz: the derivative itself, sample by sample, against the true dx/dt.
BOOST_AUTO_TEST_CASE(auto_as_a_signal_is_near_the_best_window) {
  const sysid::Trajectory clean = noisy_systems::Lorenz();
  const sysid::Episode& e0 = clean.episodes[0];
  Eigen::MatrixXd truth(e0.x.rows(), 3);
  for (Eigen::Index i = 0; i < truth.rows(); ++i) {
    const double x = e0.x(i, 0), y = e0.x(i, 1), z = e0.x(i, 2);
    truth.row(i) << 10.0 * (y - x), x * (28.0 - z) - y, x * y - 8.0 / 3.0 * z;
  }
  const auto error = [&](const Eigen::MatrixXd& d) {
    return std::sqrt((d - truth).squaredNorm() / truth.squaredNorm());
  };
  for (double level : {0.01, 0.05}) {
    sysid::Trajectory noisy = noisy_systems::WithNoise(clean, level, 6);
    noisy.episodes.resize(1);
    const Eigen::VectorXd& t = noisy.episodes[0].t;
    const Eigen::MatrixXd& x = noisy.episodes[0].x;
    double best = std::numeric_limits<double>::infinity();
    for (int window = 5; window <= 301; window += 8) {
      for (int order : {3, 5}) {
        if (order < window - 1) best = std::min(best, error(sysid::Differentiate(t, x, SavGol(window, order))));
      }
    }
    best = std::min({best, error(sysid::Differentiate(t, x, Fd2())), error(sysid::Differentiate(t, x, Fd4()))});
    const sysid::DerivativeChoice choice = sysid::ChooseDerivative(noisy, sysid::DerivativeUse::kSignal);
    const double automatic = error(sysid::Differentiate(t, x, DerivativeOptions()));
    BOOST_TEST_MESSAGE(level * 100 << "%: auto " << automatic << " (" << choice.reason << "), best "
                                   << best);
    // The same rule on the same data: Differentiate's auto is this choice.
    BOOST_TEST(automatic == error(sysid::Differentiate(t, x, choice.options)));
    // Within 30% of the best of 78 candidates (the predicted error ignores the ends' one-sided
    // stencils and the spread of the periodogram).
    BOOST_TEST(automatic <= 1.3 * best);
  }
}

BOOST_AUTO_TEST_SUITE_END()
