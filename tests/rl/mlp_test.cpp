// Tests of rl/mlp.hpp: back-propagation against finite differences of an independent double
// precision forward pass, the PyTorch initialisation, Adam and Polyak averaging.
#include "rl/mlp.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <random>

#include "test_util.hpp"

namespace {

// An independent forward pass in double from the flat parameters (the second method).
// With `last_hidden`, also writes the input of the output layer (the last hidden activations).
Eigen::MatrixXd ReferenceForward(const rl::Mlp& net, const Eigen::VectorXd& parameters,
                                 const Eigen::MatrixXd& input,
                                 Eigen::MatrixXd* last_hidden = nullptr) {
  Eigen::MatrixXd x = input;
  long offset = 0;
  for (int l = 0; l < net.num_layers(); ++l) {
    if (last_hidden != nullptr && l + 1 == net.num_layers()) *last_hidden = x;
    const int in = net.sizes()[l];
    const int out = net.sizes()[l + 1];
    const Eigen::Map<const Eigen::MatrixXd> w(parameters.data() + offset, out, in);
    const Eigen::Map<const Eigen::VectorXd> b(parameters.data() + offset + out * in, out);
    offset += static_cast<long>(out) * (in + 1);
    Eigen::MatrixXd z = w * x;
    z.colwise() += b;
    if (l + 1 < net.num_layers()) {
      if (net.activation() == rl::Activation::kRelu) {
        z = z.cwiseMax(0.0);
      } else if (net.activation() == rl::Activation::kTanh) {
        z = z.array().tanh().matrix();
      } else {
        z = (z.array() / (1.0 + (-z.array()).exp())).matrix();  // swish z·sigmoid(z)
      }
    }
    x = z;
  }
  return x;
}

Eigen::MatrixXd RandomMatrix(int rows, int cols, std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd m(rows, cols);
  for (long i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
  return m;
}

// The analytic gradients against central differences of `loss(θ, X)` with step h, in every
// parameter and every input: within 1e-5 × `scale` (the largest gradient component), float
// accumulation of a few dozen products.
template <typename Loss>
void CompareWithCentralDifferences(const Loss& loss, const Eigen::VectorXd& theta,
                                   const Eigen::MatrixXd& input, const rl::VectorF& gradient,
                                   const rl::MatrixF& input_gradient, double h, double scale) {
  for (long i = 0; i < theta.size(); ++i) {
    Eigen::VectorXd plus = theta, minus = theta;
    plus[i] += h;
    minus[i] -= h;
    const double numeric = (loss(plus, input) - loss(minus, input)) / (2 * h);
    BOOST_TEST(std::abs(numeric - gradient[i]) < 1e-5 * scale, "parameter " << i);
  }
  for (long i = 0; i < input.size(); ++i) {
    Eigen::MatrixXd plus = input, minus = input;
    plus.data()[i] += h;
    minus.data()[i] -= h;
    const double numeric = (loss(theta, plus) - loss(theta, minus)) / (2 * h);
    BOOST_TEST(std::abs(numeric - input_gradient.data()[i]) < 1e-5 * scale, "input " << i);
  }
}

// Central differences in double of L(θ) = Σ G∘f(X; θ) with h = 1e-6: truncation error
// O(h²·f''') ~ 1e-12 and rounding O(ε_double/h) ~ 1e-10, far below float rounding of the
// analytic gradient (~1e-6 relative), which is what the test tolerates.
void CheckGradients(rl::Activation activation) {
  std::mt19937_64 rng(11);
  rl::Mlp net({3, 7, 5, 2}, rng, activation);
  const Eigen::MatrixXd input = RandomMatrix(3, 6, rng);
  const Eigen::MatrixXd weights = RandomMatrix(2, 6, rng);  // G = dL/dY
  net.Forward(input.cast<float>());
  rl::MatrixF input_gradient;
  net.Backward(weights.cast<float>(), true, &input_gradient);

  const Eigen::VectorXd theta = net.parameters().cast<double>();
  auto loss = [&](const Eigen::VectorXd& p, const Eigen::MatrixXd& x) {
    return (weights.array() * ReferenceForward(net, p, x).array()).sum();
  };
  const double h = 1e-6;
  const double scale = net.gradient().cwiseAbs().maxCoeff();
  BOOST_TEST(scale > 0.1);  // the check is not vacuous
  CompareWithCentralDifferences(loss, theta, input, net.gradient(), input_gradient, h, scale);
}

// Backward with a direct gradient K on the last hidden activations H, for
// L(θ) = Σ G∘f(X; θ) + Σ K∘H(X; θ), against central differences as in CheckGradients (same h,
// same reasoning for the tolerance). K is as large as G, so a missing or misplaced direct part
// changes the gradient of every layer below the output by O(1) of the largest component.
void CheckHiddenGradients(rl::Activation activation) {
  std::mt19937_64 rng(12);
  rl::Mlp net({3, 7, 5, 2}, rng, activation);
  const Eigen::MatrixXd input = RandomMatrix(3, 6, rng);
  const Eigen::MatrixXd weights = RandomMatrix(2, 6, rng);  // G = dL/dY
  const Eigen::MatrixXd hidden_weights = RandomMatrix(5, 6, rng);  // K = ∂L/∂H
  net.Forward(input.cast<float>());
  Eigen::MatrixXd hidden;
  ReferenceForward(net, net.parameters().cast<double>(), input, &hidden);
  // layer_input is the activations the reference computes (float rounding of 7-term sums).
  BOOST_TEST((net.layer_input(2).cast<double>() - hidden).cwiseAbs().maxCoeff() < 1e-5);
  BOOST_TEST((net.layer_input(0).cast<double>() - input).cwiseAbs().maxCoeff() < 1e-6);
  rl::MatrixF input_gradient;
  net.Backward(weights.cast<float>(), hidden_weights.cast<float>(), true, &input_gradient);
  const rl::VectorF with_hidden = net.gradient();
  net.Backward(weights.cast<float>(), true, nullptr);
  // The direct part reaches the lower layers (the check below is not passed by ignoring it).
  BOOST_TEST((with_hidden - net.gradient()).cwiseAbs().maxCoeff() > 0.1);

  const Eigen::VectorXd theta = net.parameters().cast<double>();
  auto loss = [&](const Eigen::VectorXd& p, const Eigen::MatrixXd& x) {
    Eigen::MatrixXd h;
    const Eigen::MatrixXd y = ReferenceForward(net, p, x, &h);
    return (weights.array() * y.array()).sum() + (hidden_weights.array() * h.array()).sum();
  };
  const double h = 1e-6;
  const double scale = with_hidden.cwiseAbs().maxCoeff();
  BOOST_TEST(scale > 0.1);
  CompareWithCentralDifferences(loss, theta, input, with_hidden, input_gradient, h, scale);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(mlp)

BOOST_AUTO_TEST_CASE(hidden_gradients_match_finite_differences) {
  CheckHiddenGradients(rl::Activation::kTanh);
  CheckHiddenGradients(rl::Activation::kRelu);  // no kink within h, as for the plain check
}

BOOST_AUTO_TEST_CASE(tanh_gradients_match_finite_differences) { CheckGradients(rl::Activation::kTanh); }

// ReLU is piecewise linear; with h = 1e-6 no pre-activation of O(0.1) crosses its kink.
BOOST_AUTO_TEST_CASE(relu_gradients_match_finite_differences) { CheckGradients(rl::Activation::kRelu); }

// Swish is smooth (C∞), so central differences apply as for tanh.
BOOST_AUTO_TEST_CASE(swish_gradients_match_finite_differences) {
  CheckGradients(rl::Activation::kSwish);
}

BOOST_AUTO_TEST_CASE(swish_forward_matches_the_double_reference_and_its_limits) {
  std::mt19937_64 rng(4);
  rl::Mlp net({4, 16, 16, 3}, rng, rl::Activation::kSwish);
  BOOST_TEST(std::string(rl::ToString(net.activation())) == "swish");
  const Eigen::MatrixXd input = RandomMatrix(4, 10, rng);
  const Eigen::MatrixXd expected = ReferenceForward(net, net.parameters().cast<double>(), input);
  const Eigen::MatrixXd actual = net.Forward(input.cast<float>()).cast<double>();
  // As for ReLU: float rounding of sums of 16 products of O(1) terms, ~1e-6.
  BOOST_TEST((actual - expected).cwiseAbs().maxCoeff() < 1e-5);
  // A pre-activation of ±200 (e^{200} overflows float): swish(−200) = −0 and swish(200) = 200,
  // exactly, with no NaN. One hidden unit with weight 1 and zero bias, output weight 1.
  rl::Mlp unit({1, 1, 1}, rng, rl::Activation::kSwish);
  unit.parameters() << 1.0f, 0.0f, 1.0f, 0.0f;
  rl::MatrixF x(1, 2);
  x << -200.0f, 200.0f;
  const rl::MatrixF y = unit.Forward(x);
  BOOST_TEST(y(0, 0) == 0.0f);
  BOOST_TEST(y(0, 1) == 200.0f);
}

BOOST_AUTO_TEST_CASE(forward_matches_the_double_reference) {
  std::mt19937_64 rng(3);
  rl::Mlp net({4, 16, 16, 3}, rng);
  const Eigen::MatrixXd input = RandomMatrix(4, 10, rng);
  const Eigen::MatrixXd expected = ReferenceForward(net, net.parameters().cast<double>(), input);
  const Eigen::MatrixXd actual = net.Forward(input.cast<float>()).cast<double>();
  // Float rounding of sums of 16 products of O(1) terms: ~1e-6.
  BOOST_TEST((actual - expected).cwiseAbs().maxCoeff() < 1e-5);
}

// nn.Linear's bound is 1/√fan_in; a uniform on (−c, c) has variance c²/3.
BOOST_AUTO_TEST_CASE(initialisation_is_pytorch_uniform_with_bound_one_over_sqrt_fan_in) {
  std::mt19937_64 rng(5);
  rl::Mlp net({3, 256, 256, 1}, rng);
  for (int l = 0; l < net.num_layers(); ++l) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(net.sizes()[l]));
    const auto w = net.weight(l);
    BOOST_TEST(w.cwiseAbs().maxCoeff() <= bound);
    BOOST_TEST(net.bias(l).cwiseAbs().maxCoeff() <= bound);
    if (w.size() >= 65536) {
      // 65536 draws: the sample variance has relative standard error √(0.8/65536) ≈ 0.35%;
      // 2% is ~6 standard errors.
      const double variance = w.cast<double>().array().square().mean();
      BOOST_TEST(std::abs(variance / (bound * bound / 3.0) - 1.0) < 0.02);
    }
  }
  // Same seed, same network.
  std::mt19937_64 again(5);
  rl::Mlp twin({3, 256, 256, 1}, again);
  BOOST_TEST((twin.parameters() - net.parameters()).cwiseAbs().maxCoeff() == 0.0f);
}

BOOST_AUTO_TEST_CASE(rejects_a_zero_width_and_names_it) {
  std::mt19937_64 rng(1);
  BOOST_CHECK_EXCEPTION(rl::Mlp({3, 0, 1}, rng), std::invalid_argument,
                        test_util::MessageContains("sizes[1] = 0"));
}

// Two Adam steps recomputed by hand in double from the update rule.
BOOST_AUTO_TEST_CASE(adam_steps_follow_the_bias_corrected_rule) {
  rl::AdamOptions options;
  options.learning_rate = 0.1;
  rl::Adam adam(2, options);
  rl::VectorF theta(2);
  theta << 1.0f, -2.0f;
  const double g1[2] = {0.5, -3.0}, g2[2] = {-1.0, 2.0};
  double expected[2] = {1.0, -2.0};
  double m[2] = {0, 0}, v[2] = {0, 0};
  for (int t = 1; t <= 2; ++t) {
    const double* g = t == 1 ? g1 : g2;
    rl::VectorF gradient(2);
    gradient << static_cast<float>(g[0]), static_cast<float>(g[1]);
    adam.Step(theta, gradient);
    for (int i = 0; i < 2; ++i) {
      m[i] = 0.9 * m[i] + 0.1 * g[i];
      v[i] = 0.999 * v[i] + 0.001 * g[i] * g[i];
      const double m_hat = m[i] / (1 - std::pow(0.9, t));
      const double v_hat = v[i] / (1 - std::pow(0.999, t));
      expected[i] -= 0.1 * m_hat / (std::sqrt(v_hat) + 1e-8);
    }
  }
  // Float arithmetic on O(1) values: 1e-6.
  BOOST_TEST(std::abs(theta[0] - expected[0]) < 1e-6);
  BOOST_TEST(std::abs(theta[1] - expected[1]) < 1e-6);
  BOOST_TEST(adam.steps() == 2);
}

BOOST_AUTO_TEST_CASE(adam_rejects_beta_one) {
  rl::AdamOptions options;
  options.beta2 = 1.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("AdamOptions::beta2"));
}

// k updates toward a fixed online vector: target_k = online + (1 − τ)ᵏ (target_0 − online).
BOOST_AUTO_TEST_CASE(polyak_update_converges_geometrically) {
  rl::VectorF online(3), target(3);
  online << 1.0f, 2.0f, 3.0f;
  target << -1.0f, 0.0f, 5.0f;
  const rl::VectorF start = target;
  const double tau = 0.005;
  for (int k = 0; k < 100; ++k) rl::PolyakUpdate(online, target, tau);
  const double factor = std::pow(1.0 - tau, 100);
  for (int i = 0; i < 3; ++i) {
    const double expected = online[i] + factor * (start[i] - online[i]);
    BOOST_TEST(std::abs(target[i] - expected) < 1e-5);  // 100 float roundings of O(1) values
  }
}

BOOST_AUTO_TEST_CASE(write_then_read_restores_the_network) {
  std::mt19937_64 rng(9);
  rl::Mlp net({2, 4, 1}, rng);
  std::stringstream buffer;
  net.Write(buffer);
  rl::Mlp copy;
  copy.Read(buffer);
  BOOST_TEST((copy.parameters() - net.parameters()).cwiseAbs().maxCoeff() == 0.0f);
  // The activation travels with the network.
  rl::Mlp swish({2, 4, 1}, rng, rl::Activation::kSwish);
  std::stringstream swish_buffer;
  swish.Write(swish_buffer);
  rl::Mlp swish_copy;
  swish_copy.Read(swish_buffer);
  BOOST_TEST((swish_copy.activation() == rl::Activation::kSwish));
  std::stringstream truncated(buffer.str().substr(0, 10));
  BOOST_CHECK_EXCEPTION(copy.Read(truncated), std::runtime_error,
                        test_util::MessageContains("truncated"));
}

BOOST_AUTO_TEST_SUITE_END()
