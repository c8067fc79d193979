// Residual binning, correlograms and the rebuilt regression rows (validation/residuals.hpp).
#include "validation/residuals.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <random>

#include "test_util.hpp"

using test_util::MessageContains;

namespace {

// x[k+1] = 0.9 x[k] + 0.5 u[k], two episodes of 60 samples with seeded uniform controls.
sysid::Trajectory LinearMapData(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  sysid::Trajectory data;
  data.source = "inline";
  data.state_names = {"x"};
  data.control_names = {"u"};
  for (int e = 0; e < 2; ++e) {
    sysid::Episode episode;
    episode.id = e;
    const int n = 60;
    episode.t.resize(n);
    episode.x.resize(n, 1);
    episode.u.resize(n, 1);
    double x = 0.3 * e;
    for (int k = 0; k < n; ++k) {
      episode.t[k] = 0.1 * k;
      episode.x(k, 0) = x;
      episode.u(k, 0) = uniform(rng);
      x = 0.9 * x + 0.5 * episode.u(k, 0);
    }
    data.episodes.push_back(episode);
  }
  return data;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(residuals)

// A residual of +0.5 for x < 0 and −0.5 for x >= 0: two bins with opposite biases, equal counts.
BOOST_AUTO_TEST_CASE(bins_show_a_bias_that_changes_sign) {
  const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(1000, -1.0, 1.0);
  const Eigen::VectorXd r = x.unaryExpr([](double v) { return v < 0 ? 0.5 : -0.5; });
  const validation::BinnedResidual binned = validation::BinResidual("x", x, r, 2);
  BOOST_TEST_REQUIRE(binned.bins.size() == 2u);
  BOOST_TEST(binned.bins[0].count == 500);
  BOOST_TEST(binned.bins[0].bias == 0.5, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(binned.bins[1].bias == -0.5, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(binned.bins[0].upper < 0.0);
  BOOST_TEST(binned.bias_changes_sign);
  BOOST_TEST(binned.rms_ratio == 1.0, boost::test_tools::tolerance(1e-12));
}

// Ties never straddle bins: a variable with two values gets two bins, whatever was asked.
BOOST_AUTO_TEST_CASE(tied_values_share_a_bin) {
  Eigen::VectorXd v(10);
  v << 0, 1, 0, 1, 0, 1, 0, 1, 1, 1;
  const Eigen::VectorXd r = v * 2.0;
  const validation::BinnedResidual binned = validation::BinResidual("v", v, r, 5);
  BOOST_TEST_REQUIRE(binned.bins.size() == 2u);
  BOOST_TEST(binned.bins[0].count == 4);
  BOOST_TEST(binned.bins[1].count == 6);
  BOOST_TEST(binned.bins[1].rms == 2.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(std::isinf(binned.rms_ratio));  // zero error in one bin
}

// r_k = u_{k−3}: the cross-correlation peaks at lag +3 (≈ 1) and white noise stays near 0
// elsewhere (|ρ| < 5 bounds: the bound is 1.96/√N, so 5 bounds is far in the tail).
BOOST_AUTO_TEST_CASE(cross_correlation_finds_the_lag_of_a_late_input) {
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  const long n = 2000;
  Eigen::VectorXd u(n), r(n);
  for (long k = 0; k < n; ++k) u[k] = normal(rng);
  for (long k = 0; k < n; ++k) r[k] = k >= 3 ? u[k - 3] : 0.0;
  const validation::Correlogram c = validation::Correlate(r, u, {0}, 10);
  BOOST_TEST_REQUIRE(c.lags.size() == 21u);
  for (std::size_t j = 0; j < c.lags.size(); ++j) {
    if (c.lags[j] == 3) {
      BOOST_TEST(c.values[j] > 0.99);
    } else {
      BOOST_TEST(std::abs(c.values[j]) < 5 * c.bound);
    }
  }
  BOOST_TEST(c.bound == 1.96 / std::sqrt(2000.0), boost::test_tools::tolerance(1e-12));
}

// The rows of a discrete model are the sample pairs of each episode; the exact model leaves a
// residual at rounding level, and a wrong gain leaves exactly the missing share.
BOOST_AUTO_TEST_CASE(rebuilds_the_rows_of_a_discrete_model) {
  const sysid::Trajectory data = LinearMapData(1);
  Eigen::MatrixXd xi(2, 1);
  xi << 0.9, 0.4;  // the u gain is 0.1 short
  const sysid::SparseModel model(sysid::TimeKind::kDiscrete, 0.1, {"x"}, {"u"},
                                 sysid::Library::FromStrings({"x", "u"}), xi);
  const validation::ModelResiduals r = validation::ComputeModelResiduals(model, data, {});
  BOOST_TEST(r.num_rows() == 118);
  BOOST_TEST((r.episode_starts == std::vector<long>{0, 59}));
  BOOST_TEST(r.sample[59] == 0);
  BOOST_TEST(r.episode[59] == 1);
  BOOST_TEST((r.residual - 0.1 * r.inputs.col(1)).cwiseAbs().maxCoeff() < 1e-12);
  const auto analysis = validation::AnalyseResiduals(r);
  BOOST_TEST_REQUIRE(analysis.size() == 1u);
  // The residual is 0.1·u: its bias changes sign with u, and the finding says so.
  bool named = false;
  for (const std::string& f : analysis[0].findings) {
    named = named || f.find("bias changes sign with u") != std::string::npos;
  }
  BOOST_TEST(named);
  // The exact model: a residual at rounding level is skipped with its reason, and no finding (a
  // bias or a non-white residual of 1e-17 would be noise) is reported.
  xi << 0.9, 0.5;
  const sysid::SparseModel exact(sysid::TimeKind::kDiscrete, 0.1, {"x"}, {"u"},
                                 sysid::Library::FromStrings({"x", "u"}), xi);
  const validation::ModelResiduals rounding = validation::ComputeModelResiduals(exact, data, {});
  BOOST_TEST(rounding.residual.cwiseAbs().maxCoeff() < 1e-14);
  const auto quiet = validation::AnalyseResiduals(rounding);
  BOOST_TEST_REQUIRE(quiet.size() == 1u);
  BOOST_TEST(quiet[0].skipped);
  BOOST_TEST(quiet[0].skip_reason.find("rounding level") != std::string::npos, quiet[0].skip_reason);
  BOOST_TEST(quiet[0].findings.empty());
}

BOOST_AUTO_TEST_CASE(rejects_bad_options_and_mismatched_signals) {
  validation::ResidualOptions options;
  options.num_bins = 0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("ResidualOptions::num_bins = 0"));
  options = {};
  options.worst_ratio = 1.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        MessageContains("ResidualOptions::worst_ratio"));
  const sysid::SparseModel model(sysid::TimeKind::kDiscrete, 0.1, {"y"}, {"u"},
                                 sysid::Library::FromStrings({"y"}), Eigen::MatrixXd::Ones(1, 1));
  BOOST_CHECK_EXCEPTION(validation::ComputeModelResiduals(model, LinearMapData(1), {}),
                        std::invalid_argument, MessageContains("the model needs states [y]"));
  BOOST_CHECK_EXCEPTION(
      validation::BinResidual("x", Eigen::VectorXd::Zero(3), Eigen::VectorXd::Zero(4), 2),
      std::invalid_argument, MessageContains("has 3 samples"));
}

BOOST_AUTO_TEST_SUITE_END()
