// Tests of rl/gaussian_ensemble.hpp: the loss and its hand-written gradient against an independent
// double-precision implementation and its central differences, elite selection, and the fit of
// a known linear-Gaussian system (mean and noise variance recovered).
#include "rl/gaussian_ensemble.hpp"

#include <algorithm>
#include <boost/test/unit_test.hpp>
#include <sstream>
#include <cmath>
#include <numeric>
#include <random>

#include "test_util.hpp"

namespace {

Eigen::MatrixXd RandomMatrix(int rows, int cols, std::mt19937_64& rng, double scale = 1.0) {
  std::normal_distribution<double> normal(0.0, scale);
  Eigen::MatrixXd m(rows, cols);
  for (long i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
  return m;
}

double SoftplusD(double z) { return std::max(z, 0.0) + std::log1p(std::exp(-std::abs(z))); }

// The ensemble's loss for one member, written again in double from the header's equations: the
// network from its flat parameters (swish hidden layers), the normalisation, the soft bounds, the
// NLL mean, the bound penalty and the weight decay. theta = [network parameters; ℓ_max; ℓ_min].
double ReferenceLoss(const rl::Mlp& net, const Eigen::VectorXd& theta, const Eigen::VectorXd& mean,
                     const Eigen::VectorXd& std, const Eigen::MatrixXd& inputs,
                     const Eigen::MatrixXd& targets, const std::vector<double>& decay,
                     double penalty) {
  const long p = net.num_parameters();
  const int d = static_cast<int>(targets.rows());
  const Eigen::VectorXd max_lv = theta.segment(p, d);
  const Eigen::VectorXd min_lv = theta.segment(p + d, d);
  Eigen::MatrixXd x = (inputs.colwise() - mean).array().colwise() / std.array();
  long offset = 0;
  double weight_decay = 0.0;
  for (int l = 0; l < net.num_layers(); ++l) {
    const int in = net.sizes()[l];
    const int out = net.sizes()[l + 1];
    const Eigen::Map<const Eigen::MatrixXd> w(theta.data() + offset, out, in);
    const Eigen::Map<const Eigen::VectorXd> b(theta.data() + offset + out * in, out);
    offset += static_cast<long>(out) * (in + 1);
    weight_decay += 0.5 * decay[l] * w.squaredNorm();
    Eigen::MatrixXd z = w * x;
    z.colwise() += b;
    if (l + 1 < net.num_layers()) z = (z.array() / (1.0 + (-z.array()).exp())).matrix();
    x = z;
  }
  double sum = 0.0;
  for (long j = 0; j < targets.cols(); ++j) {
    for (int i = 0; i < d; ++i) {
      const double upper = max_lv[i] - SoftplusD(max_lv[i] - x(d + i, j));
      const double lv = min_lv[i] + SoftplusD(upper - min_lv[i]);
      const double e = x(i, j) - targets(i, j);
      sum += e * e * std::exp(-lv) + lv;
    }
  }
  return sum / (static_cast<double>(targets.cols()) * d) + penalty * (max_lv.sum() - min_lv.sum()) +
         weight_decay;
}

// A linear-Gaussian system: x' = A x + B u + w, w ~ N(0, σ_x² I); r = c·x + e u + v, v ~ N(0, σ_r²).
// Inputs [x; u] uniform on [−1, 1]³; targets [x' − x; r].
struct LinearSystem {
  Eigen::Matrix2d a{{0.9, 0.2}, {-0.3, 0.8}};
  Eigen::Vector2d b{0.1, 0.5};
  Eigen::Vector2d c{1.0, -0.5};
  double e = 0.3;
  double sigma_x = 0.05;
  double sigma_r = 0.1;
  // The noise-free target (3 × N).
  Eigen::MatrixXd Mean(const Eigen::MatrixXd& inputs) const {
    Eigen::MatrixXd y(3, inputs.cols());
    for (long j = 0; j < inputs.cols(); ++j) {
      const Eigen::Vector2d x = inputs.col(j).head(2);
      const double u = inputs(2, j);
      y.col(j).head(2) = a * x + b * u - x;
      y(2, j) = c.dot(x) + e * u;
    }
    return y;
  }
  void Draw(long n, std::mt19937_64& rng, Eigen::MatrixXd& inputs, Eigen::MatrixXd& targets) const {
    std::uniform_real_distribution<double> uniform(-1.0, 1.0);
    std::normal_distribution<double> normal(0.0, 1.0);
    inputs.resize(3, n);
    for (long i = 0; i < inputs.size(); ++i) inputs.data()[i] = uniform(rng);
    targets = Mean(inputs);
    for (long j = 0; j < n; ++j) {
      targets(0, j) += sigma_x * normal(rng);
      targets(1, j) += sigma_x * normal(rng);
      targets(2, j) += sigma_r * normal(rng);
    }
  }
};

rl::GaussianEnsembleOptions SmallOptions() {
  rl::GaussianEnsembleOptions options;
  options.members = 4;
  options.elites = 2;
  options.hidden = {32, 32};
  options.weight_decay = {};
  options.batch_size = 128;
  options.learning_rate = 3e-3;
  options.early_stopping = false;  // fixed epoch counts (early stopping has its own test)
  options.seed = 5;
  return options;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(gaussian_ensemble)

BOOST_AUTO_TEST_CASE(defaults_are_mbpos_and_validate) {
  const rl::GaussianEnsembleOptions options;
  BOOST_TEST(options.members == 7);
  BOOST_TEST(options.elites == 5);
  BOOST_TEST((options.hidden == std::vector<int>{200, 200, 200, 200}));
  BOOST_TEST((options.activation == rl::Activation::kSwish));
  BOOST_TEST(options.weight_decay.size() == 5u);
  BOOST_TEST(options.early_stopping);
  BOOST_TEST(options.max_epochs_since_update == 5);
  BOOST_TEST(options.holdout_fraction == 0.2);
  options.Validate();
  // 7 members of {I, 200, 200, 200, 200, 2D} plus the 2D bounds, for I = 5 and D = 5
  // (InvertedPendulum: 4 observations, 1 action; 4 Δobservations and the reward).
  const rl::GaussianEnsemble ensemble(5, 5, options);
  const long per_member = (5 * 200 + 200) + 3 * (200 * 200 + 200) + (200 * 10 + 10);
  BOOST_TEST(ensemble.num_parameters() == 7 * per_member + 10);
}

BOOST_AUTO_TEST_CASE(validate_names_the_field) {
  auto expect = [](rl::GaussianEnsembleOptions options, const char* field) {
    BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                          test_util::MessageContains(field));
  };
  rl::GaussianEnsembleOptions o;
  o.elites = 8;
  expect(o, "elites");
  o = {};
  o.members = 0;
  expect(o, "members");
  o = {};
  o.hidden = {200, 0};
  expect(o, "hidden");
  o = {};
  o.weight_decay = {1e-4};
  expect(o, "weight_decay");
  o = {};
  o.holdout_fraction = 0.0;
  expect(o, "holdout_fraction");
  o = {};
  o.initial_min_log_variance = 1.0;
  expect(o, "initial_min_log_variance");
  o = {};
  o.batch_size = 0;
  expect(o, "batch_size");
  o = {};
  o.learning_rate = -1.0;
  expect(o, "learning_rate");
  o = {};
  o.bound_penalty = -0.1;
  expect(o, "bound_penalty");
  o = {};
  o.max_epochs_since_update = -1;
  expect(o, "max_epochs_since_update");
  o = {};
  o.min_relative_improvement = 0.0;
  expect(o, "min_relative_improvement");
}

// The float loss and its hand-written gradient (Mlp::Backward for the network) against the
// double reference and its central differences, with respect to every network parameter and
// both bound vectors. The bounds are placed where the raw log-variances r (O(1) at
// initialisation) fall on the curved parts of both softplus terms, so that every factor of the
// chain rule matters; weight decay and penalty are large enough to change the gradient visibly.
BOOST_AUTO_TEST_CASE(loss_gradient_matches_central_differences_of_a_double_reference) {
  rl::GaussianEnsembleOptions options;
  options.members = 2;
  options.elites = 1;
  options.hidden = {6, 5};
  options.weight_decay = {0.01, 0.02, 0.03};
  options.bound_penalty = 0.05;
  options.seed = 3;
  rl::GaussianEnsemble ensemble(3, 2, options);
  std::mt19937_64 rng(17);
  const Eigen::MatrixXd inputs = RandomMatrix(3, 9, rng, 2.0) .colwise() + Eigen::Vector3d(1, -2, 0.5);
  const Eigen::MatrixXd targets = RandomMatrix(2, 9, rng, 0.7);
  ensemble.FitNormalization(inputs.cast<float>());
  ensemble.max_log_variance() << 0.3f, 0.6f;
  ensemble.min_log_variance() << -0.4f, -1.0f;
  const int member = 1;
  rl::GaussianEnsemble::LossGradient gradient;
  const double loss = ensemble.Loss(member, inputs.cast<float>(), targets.cast<float>(), &gradient);

  const rl::Mlp& net = ensemble.member(member);
  const long p = net.num_parameters();
  Eigen::VectorXd theta(p + 4);
  theta << net.parameters().cast<double>(), ensemble.max_log_variance().cast<double>(),
      ensemble.min_log_variance().cast<double>();
  Eigen::VectorXd analytic(p + 4);
  analytic << gradient.parameters.cast<double>(), gradient.max_log_variance.cast<double>(),
      gradient.min_log_variance.cast<double>();
  const Eigen::VectorXd mean = ensemble.input_mean().cast<double>();
  const Eigen::VectorXd std = ensemble.input_std().cast<double>();
  auto reference = [&](const Eigen::VectorXd& t) {
    return ReferenceLoss(net, t, mean, std, inputs, targets, options.weight_decay,
                         options.bound_penalty);
  };
  // The value: float evaluation of O(100) terms of O(1), ~1e-6 relative.
  BOOST_TEST(std::abs(loss - reference(theta)) < 1e-5 * std::abs(reference(theta)));

  // Central differences in double with h = 1e-6: truncation O(h² L''') ~ 1e-12, rounding
  // O(ε_double |L| / h) ~ 1e-10; both far below the float rounding of the analytic gradient
  // (~1e-6 of the largest component: sums of ~50 float products), which 2e-5 × the largest
  // component tolerates with a margin of 20. A wrong chain-rule factor (a sigmoid, a 2, the
  // 1/(BD)) changes a component by 10% or more of its size.
  const double h = 1e-6;
  const double scale = analytic.cwiseAbs().maxCoeff();
  BOOST_TEST(scale > 0.1);  // not vacuous
  Eigen::VectorXd numeric(theta.size());
  for (long i = 0; i < theta.size(); ++i) {
    Eigen::VectorXd plus = theta, minus = theta;
    plus[i] += h;
    minus[i] -= h;
    numeric[i] = (reference(plus) - reference(minus)) / (2 * h);
    BOOST_TEST(std::abs(numeric[i] - analytic[i]) < 2e-5 * scale,
               "component " << i << " of " << theta.size() << ": numeric " << numeric[i]
                            << ", analytic " << analytic[i]);
  }
  // Each bound's derivative includes the data term, not only the penalty ±c: the soft bounds are
  // active (a gradient of exactly ±0.05 would mean the chain through the bounds is missing).
  for (int i = 0; i < 4; ++i) {
    BOOST_TEST(std::abs(std::abs(numeric[p + i]) - options.bound_penalty) > 1e-3, "bound " << i);
  }
}

// Elites are the members with the lowest held-out error: after training, two members are
// corrupted (noise on their parameters, of different sizes), the errors are recomputed on fresh
// data and the selection follows them; Train's own selection is the ordering of its holdout
// errors.
BOOST_AUTO_TEST_CASE(elites_are_the_members_with_the_lowest_holdout_error) {
  const LinearSystem system;
  std::mt19937_64 rng(21);
  Eigen::MatrixXd inputs, targets;
  system.Draw(1500, rng, inputs, targets);
  rl::GaussianEnsembleOptions options = SmallOptions();
  rl::GaussianEnsemble ensemble(3, 3, options);
  const rl::EnsembleTrainStats stats = ensemble.Train(inputs.cast<float>(), targets.cast<float>(), 15);
  BOOST_TEST(stats.holdout_samples == 300);  // ⌊0.2 × 1500⌋
  BOOST_TEST(stats.train_samples == 1200);
  BOOST_TEST(stats.gradient_steps == 15 * 10);  // ⌈1200 / 128⌉ = 10 per epoch
  std::vector<int> order(4);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return stats.holdout_mse[a] < stats.holdout_mse[b]; });
  BOOST_TEST(ensemble.elites() == std::vector<int>(order.begin(), order.begin() + 2),
             boost::test_tools::per_element());

  // Corrupt the two best: the selection moves to the other two, best first.
  const int best = order[0], second = order[1];
  std::mt19937_64 noise_rng(4);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  for (float& w : ensemble.member(best).parameters()) w += 0.5f * normal(noise_rng);
  for (float& w : ensemble.member(second).parameters()) w += 0.2f * normal(noise_rng);
  Eigen::MatrixXd test_inputs, test_targets;
  system.Draw(500, rng, test_inputs, test_targets);
  const std::vector<double> mse =
      ensemble.MeanSquaredErrors(test_inputs.cast<float>(), test_targets.cast<float>());
  ensemble.SelectElites(mse);
  const int expected_first = mse[order[2]] <= mse[order[3]] ? order[2] : order[3];
  const int expected_second = expected_first == order[2] ? order[3] : order[2];
  BOOST_TEST(ensemble.elites()[0] == expected_first);
  BOOST_TEST(ensemble.elites()[1] == expected_second);
  // The corruption was real: both corrupted members are worse than either untouched one.
  BOOST_TEST(std::min(mse[best], mse[second]) > std::max(mse[order[2]], mse[order[3]]));
  // MeanSquaredErrors is the mean of (μ − y)² over samples and outputs of Predict's means.
  std::vector<rl::MatrixF> means, variances;
  ensemble.Predict(test_inputs.cast<float>(), means, variances);
  for (int m = 0; m < 4; ++m) {
    const double direct = (means[m].cast<double>() - test_targets).squaredNorm() / test_targets.size();
    BOOST_TEST(std::abs(direct - mse[m]) < 1e-5 * mse[m]);  // float outputs, double sums
  }
  // Sampling uses only the elites.
  std::vector<int> chosen;
  rl::MatrixF samples;
  std::mt19937_64 sample_rng(8);
  ensemble.Sample(test_inputs.cast<float>(), sample_rng, samples, &chosen);
  for (int m : chosen) BOOST_TEST((m == expected_first || m == expected_second));
  // A NaN error (a diverged member) is never an elite.
  std::vector<double> with_nan = {std::nan(""), 3.0, 1.0, 2.0};
  ensemble.SelectElites(with_nan);
  BOOST_TEST(ensemble.elites() == (std::vector<int>{2, 3}), boost::test_tools::per_element());
}

// How well an ensemble trained on n samples of the linear-Gaussian system recovers it, over its
// elites and the three outputs, on 400 fresh inputs: the RMS error of the mean over σ, and the
// mean predicted variance over σ².
struct Recovery {
  double mean_rms = 0.0;  // averaged over elites and outputs
  double max_rms = 0.0;
  double min_variance_ratio = 1e9, max_variance_ratio = 0.0;
  double sample_variance = 0.0;  // of the standardised residuals (y − truth)/σ of Sample's draws
};
Recovery TrainAndScore(long n, int epochs) {
  const LinearSystem system;
  std::mt19937_64 rng(33);
  Eigen::MatrixXd inputs, targets;
  system.Draw(n, rng, inputs, targets);
  rl::GaussianEnsembleOptions options = SmallOptions();
  options.members = 3;
  options.learning_rate = 1e-3;
  rl::GaussianEnsemble ensemble(3, 3, options);
  ensemble.Train(inputs.cast<float>(), targets.cast<float>(), epochs);
  Eigen::MatrixXd test_inputs, unused;
  system.Draw(400, rng, test_inputs, unused);
  const Eigen::MatrixXd truth = system.Mean(test_inputs);
  std::vector<rl::MatrixF> means, variances;
  ensemble.Predict(test_inputs.cast<float>(), means, variances);
  const double sigma[3] = {system.sigma_x, system.sigma_x, system.sigma_r};
  Recovery result;
  for (int m : ensemble.elites()) {
    for (int i = 0; i < 3; ++i) {
      const double rms =
          std::sqrt((means[m].row(i).cast<double>() - truth.row(i)).squaredNorm() / truth.cols()) /
          sigma[i];
      const double ratio = variances[m].row(i).cast<double>().mean() / (sigma[i] * sigma[i]);
      BOOST_TEST_MESSAGE("n " << n << " member " << m << " output " << i << ": rms/σ " << rms
                              << ", variance/σ² " << ratio);
      result.mean_rms += rms / (3.0 * ensemble.elites().size());
      result.max_rms = std::max(result.max_rms, rms);
      result.min_variance_ratio = std::min(result.min_variance_ratio, ratio);
      result.max_variance_ratio = std::max(result.max_variance_ratio, ratio);
    }
  }
  rl::MatrixF samples;
  std::mt19937_64 sample_rng(2);
  ensemble.Sample(test_inputs.cast<float>(), sample_rng, samples);
  for (int i = 0; i < 3; ++i) {
    result.sample_variance +=
        ((samples.row(i).cast<double>() - truth.row(i)) / sigma[i]).squaredNorm() / samples.size();
  }
  return result;
}

// On the linear-Gaussian system the elites' means approach the noise-free target as the data
// grow and their variances approach the noise variance. The error of the mean is dominated by
// the networks' estimation variance, ~σ √(p_eff / N) with p_eff the effective parameter count
// (~10² for these 32-unit layers), plus the noise of Adam's minibatch steps at a fixed step
// size, which more data does not remove. Measured (seed 33): 0.12-0.26 σ, average 0.17 σ, at
// N = 2500; 0.08-0.18 σ, average 0.11 σ, at N = 20000. Checked: (i) at N = 20000 every elite's
// RMS error below 0.25 σ per output, and its average over elites and outputs below 0.8 × that at
// N = 2500 (measured ratio 0.65; pure estimation variance would give √(2500/20000) = 0.35, the
// optimiser's noise remains); (ii) at N = 20000 the mean predicted variance within [0.8, 1.25] σ² for every elite
// and output (measured 0.97-1.09): the sample variance of 16000 training residuals has a relative
// spread √(2/16000) ≈ 1%, the fitted variance is inflated by the squared mean error (≤ 0.18² ≈ 0.03),
// and the network's ℓ(x) has its own estimation error of a few per cent; (iii) Sample's draws have
// standardised residuals of variance within [0.8, 1.25] (sampling spread √(2/1200) ≈ 4%).
BOOST_AUTO_TEST_CASE(linear_gaussian_system_mean_and_noise_variance_are_recovered) {
  const Recovery small = TrainAndScore(2500, 160);   // 2000 training samples: 16 steps per epoch
  const Recovery large = TrainAndScore(20000, 20);  // 16000: 125 steps per epoch, 2500 in all
  BOOST_TEST(large.max_rms < 0.25);
  BOOST_TEST(large.mean_rms < 0.8 * small.mean_rms);
  BOOST_TEST(large.min_variance_ratio > 0.8);
  BOOST_TEST(large.max_variance_ratio < 1.25);
  BOOST_TEST(large.sample_variance > 0.8);
  BOOST_TEST(large.sample_variance < 1.25);
}

// Early stopping as MBPO's code does it: training stops once more than 5 epochs in a row improved
// no member's best holdout MSE by more than 1%, and each member is restored to its last snapshot,
// whose holdout MSE Train then reports (exactly: same network, same data, same arithmetic).
BOOST_AUTO_TEST_CASE(early_stopping_stops_after_five_epochs_without_improvement_and_restores) {
  const LinearSystem system;
  std::mt19937_64 rng(9);
  Eigen::MatrixXd inputs, targets;
  system.Draw(1000, rng, inputs, targets);
  rl::GaussianEnsembleOptions options = SmallOptions();
  options.members = 3;
  options.early_stopping = true;
  rl::GaussianEnsemble ensemble(3, 3, options);
  const int max_epochs = 400;
  const rl::EnsembleTrainStats stats =
      ensemble.Train(inputs.cast<float>(), targets.cast<float>(), max_epochs);
  BOOST_TEST_MESSAGE("stopped after " << stats.epochs << " epochs");
  BOOST_TEST(stats.epochs < max_epochs);  // it did stop early
  BOOST_TEST(stats.holdout_history.size() == static_cast<std::size_t>(stats.epochs));
  BOOST_TEST(stats.gradient_steps == stats.epochs * 7L);  // ⌈800 / 128⌉ = 7 per epoch
  const int last_update = *std::max_element(stats.snapshot_epoch.begin(), stats.snapshot_epoch.end());
  // Epochs last_update + 1 .. epochs − 1 improved nobody: 6 of them, one more than 5.
  BOOST_TEST(stats.epochs - 1 - last_update == options.max_epochs_since_update + 1);
  for (int m = 0; m < 3; ++m) {
    const int e = stats.snapshot_epoch[m];
    BOOST_TEST(e >= 0);
    BOOST_TEST(stats.holdout_mse[m] == stats.holdout_history[e][m], "member " << m);
    for (int later = e + 1; later < stats.epochs; ++later) {
      BOOST_TEST(stats.holdout_history[later][m] >= 0.99 * stats.holdout_mse[m],
                 "member " << m << " epoch " << later);
    }
  }
  // Without early stopping every epoch runs.
  options.early_stopping = false;
  rl::GaussianEnsemble fixed(3, 3, options);
  BOOST_TEST(fixed.Train(inputs.cast<float>(), targets.cast<float>(), 12).epochs == 12);
}

BOOST_AUTO_TEST_CASE(training_is_reproducible_with_the_same_seed) {
  const LinearSystem system;
  std::mt19937_64 rng(1);
  Eigen::MatrixXd inputs, targets;
  system.Draw(400, rng, inputs, targets);
  rl::GaussianEnsembleOptions options = SmallOptions();
  rl::GaussianEnsemble first(3, 3, options), second(3, 3, options);
  first.Train(inputs.cast<float>(), targets.cast<float>(), 3);
  second.Train(inputs.cast<float>(), targets.cast<float>(), 3);
  for (int m = 0; m < 4; ++m) {
    BOOST_TEST((first.member(m).parameters() - second.member(m).parameters()).cwiseAbs().maxCoeff() ==
               0.0f);
  }
  options.seed = 6;
  rl::GaussianEnsemble third(3, 3, options);
  third.Train(inputs.cast<float>(), targets.cast<float>(), 3);
  BOOST_TEST((first.member(0).parameters() - third.member(0).parameters()).cwiseAbs().maxCoeff() >
             0.0f);
  // Too little data for a holdout is refused.
  BOOST_CHECK_EXCEPTION(first.Train(inputs.leftCols(4).cast<float>(),
                                    targets.leftCols(4).cast<float>(), 1),
                        std::invalid_argument, test_util::MessageContains("holdout"));
}

// A checkpoint restores everything that decides later results: after Read, a fresh ensemble
// samples what the written one samples and trains on to the same weights. Sample draws each
// column from the member Predict gives for it (each elite evaluates only its own columns).
BOOST_AUTO_TEST_CASE(write_then_read_restores_the_ensemble_and_sample_matches_predict) {
  const LinearSystem system;
  std::mt19937_64 rng(4);
  Eigen::MatrixXd inputs, targets;
  system.Draw(600, rng, inputs, targets);
  const rl::GaussianEnsembleOptions options = SmallOptions();
  rl::GaussianEnsemble written(3, 3, options);
  written.Train(inputs.cast<float>(), targets.cast<float>(), 3);
  std::stringstream stream;
  written.Write(stream);
  rl::GaussianEnsemble read(3, 3, options);
  read.Read(stream);
  BOOST_TEST(read.elites() == written.elites(), boost::test_tools::per_element());

  const rl::MatrixF test = inputs.leftCols(200).cast<float>();
  rl::MatrixF a, b;
  std::vector<int> chosen;
  std::mt19937_64 r1(9), r2(9);
  written.Sample(test, r1, a, &chosen);
  read.Sample(test, r2, b);
  BOOST_TEST((a - b).cwiseAbs().maxCoeff() == 0.0f);
  // Sample = μ_m + exp(ℓ_m/2) ε of the chosen member m: with the same generator state, the
  // draws are the member indices then ε column by column (see Sample), so ε is recovered here.
  std::vector<rl::MatrixF> means, variances;
  written.Predict(test, means, variances);
  std::mt19937_64 r3(9);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(written.elites().size()) - 1);
  for (int j = 0; j < test.cols(); ++j) (void)pick(r3);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  double worst = 0.0;
  for (int j = 0; j < test.cols(); ++j) {
    for (int d = 0; d < 3; ++d) {
      const float epsilon = normal(r3);
      const int m = chosen[j];
      const double expected = means[m](d, j) + std::sqrt(variances[m](d, j)) * epsilon;
      worst = std::max(worst, std::abs(expected - a(d, j)));
    }
  }
  // Float networks evaluated on a gathered subset: rounding of the matrix products only.
  BOOST_TEST(worst < 1e-4);

  // Training on from the restored state reaches the same weights.
  written.Train(inputs.cast<float>(), targets.cast<float>(), 2);
  read.Train(inputs.cast<float>(), targets.cast<float>(), 2);
  BOOST_TEST((written.member(0).parameters() - read.member(0).parameters()).cwiseAbs().maxCoeff() ==
             0.0f);

  rl::GaussianEnsembleOptions other = options;
  other.members = 3;
  rl::GaussianEnsemble wrong(3, 3, other);
  std::stringstream again;
  written.Write(again);
  BOOST_CHECK_THROW(wrong.Read(again), std::runtime_error);
}

BOOST_AUTO_TEST_SUITE_END()
