// Tests of sysid/ensemble.hpp: bagged STLSQ on a noisy forced, damped Duffing oscillator whose
// coefficients are known exactly.
#include "sysid/ensemble.hpp"

#include <boost/test/unit_test.hpp>
#include <algorithm>
#include <cmath>
#include <random>

#include "test_util.hpp"

using test_util::MessageContains;

namespace {

// x' = v,  v' = −x − 0.2 v − 0.5 x³ + u,  u = sin(1.1 t) held over each sample; RK4 with 50 steps
// per interval (local error ~(1e-3)⁵, far below the noise), then Gaussian noise of `noise` times
// each state's standard deviation (seeded).
sysid::Trajectory NoisyDuffing(int rows, double noise, unsigned seed) {
  auto f = [](double x, double v, double u, double& dx, double& dv) {
    dx = v;
    dv = -x - 0.2 * v - 0.5 * x * x * x + u;
  };
  const double dt = 0.05;
  sysid::Episode e;
  e.t.resize(rows);
  e.x.resize(rows, 2);
  e.u.resize(rows, 1);
  double p = 1.5, v = 0.0;
  for (int k = 0; k < rows; ++k) {
    e.t[k] = k * dt;
    e.u(k, 0) = std::sin(1.1 * e.t[k]);
    e.x(k, 0) = p;
    e.x(k, 1) = v;
    const int substeps = 50;
    const double h = dt / substeps;
    for (int s = 0; s < substeps; ++s) {
      double k1x, k1v, k2x, k2v, k3x, k3v, k4x, k4v;
      f(p, v, e.u(k, 0), k1x, k1v);
      f(p + 0.5 * h * k1x, v + 0.5 * h * k1v, e.u(k, 0), k2x, k2v);
      f(p + 0.5 * h * k2x, v + 0.5 * h * k2v, e.u(k, 0), k3x, k3v);
      f(p + h * k3x, v + h * k3v, e.u(k, 0), k4x, k4v);
      p += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
      v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
  }
  std::mt19937 engine(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int j = 0; j < 2; ++j) {
    const double mean = e.x.col(j).mean();
    const double sd = std::sqrt((e.x.col(j).array() - mean).square().sum() / (rows - 1));
    for (int k = 0; k < rows; ++k) e.x(k, j) += noise * sd * gauss(engine);
  }
  sysid::Trajectory trajectory;
  trajectory.source = "duffing";
  trajectory.state_names = {"x", "v"};
  trajectory.control_names = {"u"};
  trajectory.episodes.push_back(std::move(e));
  return trajectory;
}

sysid::Library DuffingLibrary() {
  return sysid::LibraryFromSpec("poly:3:x,v", {"x", "v"}, {"u"})
      .Concatenate(sysid::Library::FromStrings({"u"}));
}

Eigen::MatrixXd TrueCoefficients(const sysid::Library& library) {
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(library.size(), 2);
  xi(library.IndexOf("v"), 0) = 1.0;
  xi(library.IndexOf("x"), 1) = -1.0;
  xi(library.IndexOf("v"), 1) = -0.2;
  xi(library.IndexOf("x^3"), 1) = -0.5;
  xi(library.IndexOf("u"), 1) = 1.0;
  return xi;
}

sysid::FitOptions NoisyFit() {
  sysid::FitOptions options;
  options.derivative = sysid::ParseDerivativeSpec("savgol:15:3");
  options.stlsq.threshold = 0.1;
  return options;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(ensemble)

// With 5% noise the bootstrap fits disagree on marginal terms; the true ones must survive in
// (nearly) every member and the spurious ones in fewer than half.
BOOST_AUTO_TEST_CASE(true_terms_are_included_and_spurious_terms_are_not) {
  const sysid::Trajectory data = NoisyDuffing(1500, 0.05, 5);
  const sysid::Library library = DuffingLibrary();
  sysid::EnsembleOptions options;
  options.num_models = 40;
  options.seed = 3;
  // A threshold low enough (0.05) that some bootstrap fits keep a spurious term.
  sysid::FitOptions fit = NoisyFit();
  fit.stlsq.threshold = 0.05;
  const sysid::EnsembleResult ensemble = sysid::FitEnsemble(data, library, fit, options);
  BOOST_TEST_REQUIRE(ensemble.members.size() == 40u);
  const Eigen::MatrixXd truth = TrueCoefficients(library);
  double max_spurious = 0.0;
  for (int i = 0; i < library.size(); ++i) {
    for (int j = 0; j < 2; ++j) {
      BOOST_TEST_INFO("term " << library.names()[i] << " in equation " << j << ": inclusion "
                              << ensemble.inclusion(i, j) << ", mean " << ensemble.mean(i, j)
                              << " +- " << ensemble.std(i, j));
      if (truth(i, j) != 0.0) {
        BOOST_TEST(ensemble.inclusion(i, j) >= 0.9);
        // The bootstrap spread is the statistical uncertainty: the true value lies within a few
        // of it, plus the bias of the savgol derivative on noisy data (≤ 0.05 absolute here, the
        // STLSQ error measured in refine_test).
        BOOST_TEST(std::abs(ensemble.mean(i, j) - truth(i, j)) <= 4.0 * ensemble.std(i, j) + 0.05);
      } else {
        BOOST_TEST(ensemble.inclusion(i, j) < 0.5);
        max_spurious = std::max(max_spurious, ensemble.inclusion(i, j));
      }
    }
  }
  // The members do disagree (some keep a spurious term), so the check above discriminates.
  BOOST_TEST_MESSAGE("largest inclusion probability of a spurious term: " << max_spurious);
  BOOST_TEST(max_spurious > 0.0);
  // The ensemble model keeps exactly the true support.
  const Eigen::MatrixXd& xi = ensemble.model.coefficients();
  for (int i = 0; i < library.size(); ++i) {
    for (int j = 0; j < 2; ++j) BOOST_TEST((xi(i, j) != 0.0) == (truth(i, j) != 0.0));
  }
}

BOOST_AUTO_TEST_CASE(same_seed_same_result_and_another_seed_differs) {
  const sysid::Trajectory data = NoisyDuffing(400, 0.05, 6);
  sysid::EnsembleOptions options;
  options.num_models = 10;
  options.seed = 42;
  const sysid::EnsembleResult a = sysid::FitEnsemble(data, DuffingLibrary(), NoisyFit(), options);
  const sysid::EnsembleResult b = sysid::FitEnsemble(data, DuffingLibrary(), NoisyFit(), options);
  options.seed = 43;
  const sysid::EnsembleResult c = sysid::FitEnsemble(data, DuffingLibrary(), NoisyFit(), options);
  BOOST_TEST((a.mean - b.mean).cwiseAbs().maxCoeff() == 0.0);
  BOOST_TEST((a.std - b.std).cwiseAbs().maxCoeff() == 0.0);
  BOOST_TEST((a.inclusion - b.inclusion).cwiseAbs().maxCoeff() == 0.0);
  BOOST_TEST((a.mean - c.mean).cwiseAbs().maxCoeff() > 0.0);
}

// The per-term statistics and the prediction against a second computation from the members.
BOOST_AUTO_TEST_CASE(statistics_and_prediction_agree_with_the_members) {
  const sysid::Trajectory data = NoisyDuffing(400, 0.02, 7);
  sysid::EnsembleOptions options;
  options.num_models = 7;
  options.seed = 1;
  const sysid::EnsembleResult ensemble =
      sysid::FitEnsemble(data, DuffingLibrary(), NoisyFit(), options);
  const int terms = ensemble.mean.rows();
  for (int i = 0; i < terms; ++i) {
    for (int j = 0; j < 2; ++j) {
      std::vector<double> values;
      double sum = 0.0;
      int nonzero = 0;
      for (const sysid::SparseModel& m : ensemble.members) {
        values.push_back(m.coefficients()(i, j));
        sum += values.back();
        nonzero += values.back() != 0.0;
      }
      const double mean = sum / 7.0;
      double squares = 0.0;
      for (double v : values) squares += (v - mean) * (v - mean);
      std::sort(values.begin(), values.end());
      // 1e-15 relative: sums of 7 numbers in a different order.
      BOOST_TEST(std::abs(ensemble.mean(i, j) - mean) <= 1e-15 * (1.0 + std::abs(mean)));
      BOOST_TEST(std::abs(ensemble.std(i, j) - std::sqrt(squares / 6.0)) <= 1e-14);
      BOOST_TEST(ensemble.median(i, j) == values[3]);
      BOOST_TEST(ensemble.inclusion(i, j) == nonzero / 7.0);
    }
  }
  // PredictEnsemble: mean and spread of the members' f(x, u) at a few points.
  Eigen::MatrixXd x(3, 2), u(3, 1);
  x << 0.5, -0.25, -1.0, 0.75, 1.2, 0.1;
  u << 0.3, -0.6, 0.0;
  const sysid::EnsemblePrediction prediction = sysid::PredictEnsemble(ensemble, x, u);
  Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(3, 2), squares = Eigen::MatrixXd::Zero(3, 2);
  for (const sysid::SparseModel& m : ensemble.members) sum += m.EvaluateRows(x, u);
  const Eigen::MatrixXd mean = sum / 7.0;
  for (const sysid::SparseModel& m : ensemble.members) {
    squares += (m.EvaluateRows(x, u) - mean).cwiseAbs2();
  }
  // Welford's update against the two-pass formula: agreement to rounding (~1e-15 of |f| ≤ 3).
  BOOST_TEST((prediction.mean - mean).cwiseAbs().maxCoeff() < 1e-13);
  const Eigen::MatrixXd sd = (squares / 6.0).unaryExpr([](double v) { return std::sqrt(v); });
  BOOST_TEST((prediction.std - sd).cwiseAbs().maxCoeff() < 1e-13);
  BOOST_TEST(prediction.std.maxCoeff() > 0.0);  // the bootstrap members do differ
  BOOST_CHECK_EXCEPTION(sysid::PredictEnsemble(ensemble, x, Eigen::MatrixXd(3, 2)),
                        std::invalid_argument, MessageContains("expected N x 2 and N x 1"));
}

// Library bagging: each member is offered round(0.8·11) = 9 terms; the inclusion probability is
// conditional on being offered, so the ever-present x' = v stays at 1.
BOOST_AUTO_TEST_CASE(term_bagging_offers_subsets_and_keeps_the_dominant_term) {
  const sysid::Trajectory data = NoisyDuffing(600, 0.02, 8);
  const sysid::Library library = DuffingLibrary();
  sysid::EnsembleOptions options;
  options.num_models = 30;
  options.term_fraction = 0.8;
  options.seed = 9;
  const sysid::EnsembleResult ensemble = sysid::FitEnsemble(data, library, NoisyFit(), options);
  for (const sysid::SparseModel& m : ensemble.members) {
    int zero_rows = 0;
    for (int i = 0; i < library.size(); ++i) zero_rows += m.coefficients().row(i).isZero(0.0);
    BOOST_TEST(zero_rows >= 2);  // at least the 2 terms not offered
  }
  BOOST_TEST(ensemble.inclusion(library.IndexOf("v"), 0) >= 0.9);
}

BOOST_AUTO_TEST_CASE(rejects_bad_options_naming_the_field) {
  sysid::EnsembleOptions options;
  options.num_models = 1;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("EnsembleOptions::num_models = 1"));
  options = {};
  options.sample_fraction = 0.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("EnsembleOptions::sample_fraction"));
  options = {};
  options.term_fraction = 1.5;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("EnsembleOptions::term_fraction"));
}

BOOST_AUTO_TEST_SUITE_END()
