// Tests of rl/sac.hpp: the squashed-Gaussian density, the critic target by hand, Polyak averaging
// of the targets, entropy tuning, determinism, and learning a one-step task; for gSDE
// (SacOptions::use_sde) the log-probability in closed form, the actor loss gradient against
// central differences, the state-dependent noise and its variance, checkpoints and learning.
#include "rl/sac.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <cstring>
#include <random>
#include <sstream>

#include "test_util.hpp"

namespace {

constexpr double kHalfLogTwoPi = 0.91893853320467274178;  // ½ log 2π

// Forward pass in double of a ReLU network with the flat parameters θ given (Mlp layout);
// with `last_hidden`, also the last hidden activations z (the input of the output layer).
Eigen::MatrixXd ReferenceForward(const rl::Mlp& net, const Eigen::VectorXd& theta,
                                 const Eigen::MatrixXd& input,
                                 Eigen::MatrixXd* last_hidden = nullptr) {
  Eigen::MatrixXd x = input;
  long offset = 0;
  for (int l = 0; l < net.num_layers(); ++l) {
    const int in = net.sizes()[l];
    const int out = net.sizes()[l + 1];
    const Eigen::Map<const Eigen::MatrixXd> w(theta.data() + offset, out, in);
    const Eigen::Map<const Eigen::VectorXd> b(theta.data() + offset + out * in, out);
    offset += static_cast<long>(out) * (in + 1);
    if (last_hidden != nullptr && l + 1 == net.num_layers()) *last_hidden = x;
    Eigen::MatrixXd z = w * x;
    z.colwise() += b;
    if (l + 1 < net.num_layers()) z = z.cwiseMax(0.0);
    x = z;
  }
  return x;
}

// Forward pass in double at the network's own parameters (the hand computation of the critic
// target uses it).
Eigen::MatrixXd Forward(const rl::Mlp& net, const Eigen::MatrixXd& input,
                        Eigen::MatrixXd* last_hidden = nullptr) {
  return ReferenceForward(net, net.parameters().cast<double>(), input, last_hidden);
}

Eigen::MatrixXd RandomMatrix(int rows, int cols, std::mt19937_64& rng, double scale = 1.0) {
  std::normal_distribution<double> normal(0.0, scale);
  Eigen::MatrixXd m(rows, cols);
  for (long i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
  return m;
}

// The gSDE sample in double, written from the definition (rl/sac.hpp): z the actor's last hidden
// activations, μ = clip(W z + b, ±c) (no clip for c = 0), E = e^{log S} ∘ ε, n = Eᵀz,
// σ² = Σ_i z_i² S_ij² + 10⁻⁶, u = μ + n, a = tanh u and
// log π = Σ_j [log N(u_j; μ_j, σ_j) − log(1 − tanh² u_j + 10⁻⁶)]. With `frozen_latent` the
// noise and σ² use that z instead of the one at θ (how sde_learn_features = false
// differentiates: z is a constant there).
struct SdeSample {
  Eigen::MatrixXd raw_mean, pre_tanh, actions;
  Eigen::VectorXd log_prob;
};
SdeSample ReferenceSdeSample(const rl::Mlp& actor, const Eigen::VectorXd& theta,
                             const Eigen::MatrixXd& log_std, const Eigen::MatrixXd& epsilon,
                             const Eigen::MatrixXd& observations, double clip,
                             const Eigen::MatrixXd* frozen_latent = nullptr) {
  Eigen::MatrixXd latent;
  SdeSample sample;
  sample.raw_mean = ReferenceForward(actor, theta, observations, &latent);
  const Eigen::MatrixXd& z = frozen_latent != nullptr ? *frozen_latent : latent;
  const Eigen::ArrayXXd std_matrix = log_std.array().exp();
  const Eigen::MatrixXd exploration = (std_matrix * epsilon.array()).matrix();
  const long batch = observations.cols();
  const long a = log_std.cols();
  sample.pre_tanh.resize(a, batch);
  sample.actions.resize(a, batch);
  sample.log_prob.setZero(batch);
  for (long b = 0; b < batch; ++b) {
    for (long j = 0; j < a; ++j) {
      const double raw = sample.raw_mean(j, b);
      const double mean = clip > 0.0 ? std::clamp(raw, -clip, clip) : raw;
      double noise = 0.0, variance = 1e-6;
      for (long i = 0; i < z.rows(); ++i) {
        noise += z(i, b) * exploration(i, j);
        variance += z(i, b) * z(i, b) * std_matrix(i, j) * std_matrix(i, j);
      }
      const double u = mean + noise;
      const double tanh_u = std::tanh(u);
      sample.pre_tanh(j, b) = u;
      sample.actions(j, b) = tanh_u;
      sample.log_prob[b] += -0.5 * noise * noise / variance - 0.5 * std::log(variance) -
                            kHalfLogTwoPi - std::log(1.0 - tanh_u * tanh_u + 1e-6);
    }
  }
  return sample;
}

// min_k Q_k(o, a) of the agent's online critics, in double, one value per column.
Eigen::VectorXd ReferenceMinQ(rl::Sac& agent, const Eigen::MatrixXd& observations,
                              const Eigen::MatrixXd& actions) {
  Eigen::MatrixXd input(observations.rows() + actions.rows(), observations.cols());
  input << observations, actions;
  const Eigen::MatrixXd q1 = Forward(agent.critic(0), input);
  const Eigen::MatrixXd q2 = Forward(agent.critic(1), input);
  return q1.cwiseMin(q2).row(0).transpose();
}

rl::Batch SmallBatch(int obs_dim, int action_dim, int size, std::mt19937_64& rng) {
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  rl::Batch batch;
  batch.observations.resize(obs_dim, size);
  batch.next_observations.resize(obs_dim, size);
  batch.actions.resize(action_dim, size);
  batch.rewards.resize(size);
  batch.dones.resize(size);
  for (int b = 0; b < size; ++b) {
    for (int i = 0; i < obs_dim; ++i) {
      batch.observations(i, b) = normal(rng);
      batch.next_observations(i, b) = normal(rng);
    }
    for (int i = 0; i < action_dim; ++i) batch.actions(i, b) = uniform(rng);
    batch.rewards[b] = normal(rng);
    batch.dones[b] = (b % 3 == 1) ? 1.0f : 0.0f;
  }
  return batch;
}

rl::SacOptions SmallOptions() {
  rl::SacOptions options;
  options.hidden = {16, 16};
  options.batch_size = 8;
  return options;
}

rl::SacOptions SdeOptions() {
  rl::SacOptions options = SmallOptions();
  options.use_sde = true;
  return options;
}

// Central differences of the double reference actor loss against Sac::ActorLoss's float gradient,
// with respect to every actor parameter and every entry of log S. Returns the analytic gradient.
rl::ActorLossGradient CheckSdeActorGradient(bool learn_features) {
  rl::SacOptions options = SdeOptions();
  options.hidden = {8, 6};
  options.initial_alpha = 0.5;   // the log π terms weigh as much as Q
  options.sde_clip_mean = 0.25;  // some means clipped, some not (checked below)
  options.sde_learn_features = learn_features;
  rl::Sac agent(3, Eigen::Vector2d(-1, -2), Eigen::Vector2d(1, 2), options, 21);
  std::mt19937_64 rng(22);
  // log S around −1 with spread: σ of the order of the mean, so that the tanh correction and both
  // paths through σ² matter, and every entry has its own gradient.
  agent.log_std() = (RandomMatrix(6, 2, rng, 0.5).array() - 1.0).cast<float>().matrix();
  agent.critic(1).bias(2)[0] += 0.3f;  // the two critics differ: the minimum picks
  const Eigen::MatrixXd observations = RandomMatrix(3, 7, rng);
  const Eigen::MatrixXd epsilon = RandomMatrix(6, 2, rng);
  rl::ActorLossGradient gradient;
  const double loss =
      agent.ActorLoss(observations.cast<float>(), epsilon.cast<float>(), &gradient);

  const Eigen::VectorXd theta = agent.actor().parameters().cast<double>();
  const Eigen::MatrixXd log_std = agent.log_std().cast<double>();
  Eigen::MatrixXd latent;
  Forward(agent.actor(), observations, &latent);
  const double alpha = agent.alpha();
  auto reference = [&](const Eigen::VectorXd& t, const Eigen::MatrixXd& l) {
    const SdeSample sample = ReferenceSdeSample(agent.actor(), t, l, epsilon, observations,
                                                options.sde_clip_mean,
                                                learn_features ? nullptr : &latent);
    return (alpha * sample.log_prob - ReferenceMinQ(agent, observations, sample.actions)).mean();
  };
  // The value: float evaluation of O(10) terms of O(1).
  BOOST_TEST(std::abs(loss - reference(theta, log_std)) < 1e-5 * (1.0 + std::abs(loss)));

  // Not vacuous: the clip is active for some means and not for others, none within 10⁻³ of the
  // kink (a step of h = 10⁻⁶ in a parameter moves a mean by ~10⁻⁶); the two critics are never
  // within 10⁻⁴ of each other (the minimum does not switch inside a difference).
  const SdeSample sample = ReferenceSdeSample(agent.actor(), theta, log_std, epsilon, observations,
                                              options.sde_clip_mean);
  const Eigen::ArrayXXd margin = sample.raw_mean.array().abs() - options.sde_clip_mean;
  BOOST_TEST((margin > 0.0).count() > 0);
  BOOST_TEST((margin < 0.0).count() > 0);
  BOOST_TEST(margin.abs().minCoeff() > 1e-3);
  {
    Eigen::MatrixXd input(5, 7);
    input << observations, sample.actions;
    const Eigen::MatrixXd q1 = Forward(agent.critic(0), input);
    const Eigen::MatrixXd q2 = Forward(agent.critic(1), input);
    BOOST_TEST((q1 - q2).cwiseAbs().minCoeff() > 1e-4);
  }

  // Central differences in double with h = 10⁻⁶: truncation O(h²·L‴) ~ 10⁻¹², rounding
  // O(ε_double·|L|/h) ~ 10⁻¹⁰. The analytic gradient is float arithmetic through two critics'
  // back-propagation, the latent and the actor's (sums of at most 16 products per entry), so
  // ~10⁻⁶ of the largest component: 2·10⁻⁵ × the largest component of each block, as in the
  // ensemble's gradient test, leaves a margin of 20. A dropped path (through σ², through E, the
  // clip's mask, a factor 2) changes some component by far more (the test case shows that the
  // latent path alone is a sizeable fraction of the largest component).
  const double h = 1e-6;
  const double actor_scale = gradient.actor.cwiseAbs().maxCoeff();
  const double log_std_scale = gradient.log_std.cwiseAbs().maxCoeff();
  BOOST_TEST(actor_scale > 1e-3);  // far above the differences' 10⁻¹⁰
  BOOST_TEST(log_std_scale > 1e-3);
  BOOST_TEST(gradient.actor.size() == theta.size());
  for (long i = 0; i < theta.size(); ++i) {
    Eigen::VectorXd plus = theta, minus = theta;
    plus[i] += h;
    minus[i] -= h;
    const double numeric = (reference(plus, log_std) - reference(minus, log_std)) / (2 * h);
    BOOST_TEST(std::abs(numeric - gradient.actor[i]) < 2e-5 * actor_scale,
               "actor parameter " << i << ": numeric " << numeric << ", analytic "
                                  << gradient.actor[i]);
  }
  BOOST_TEST(gradient.log_std.rows() == 6);
  BOOST_TEST(gradient.log_std.cols() == 2);
  for (long i = 0; i < log_std.size(); ++i) {
    Eigen::MatrixXd plus = log_std, minus = log_std;
    plus.data()[i] += h;
    minus.data()[i] -= h;
    const double numeric = (reference(theta, plus) - reference(theta, minus)) / (2 * h);
    BOOST_TEST(std::abs(numeric - gradient.log_std.data()[i]) < 2e-5 * log_std_scale,
               "log S entry " << i << ": numeric " << numeric << ", analytic "
                              << gradient.log_std.data()[i]);
  }
  return gradient;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(sac)

// ∫₋₁¹ p(a) da = 1 and P(a ≤ a₀) = Φ((atanh a₀ − μ)/σ), by the midpoint rule in a (so the
// Jacobian 1/(1 − a²) is what is tested). 2·10⁶ cells on a density with bounded second derivative:
// error ~1e-12; the tolerance 1e-7 leaves room for rounding in the sum.
BOOST_AUTO_TEST_CASE(squashed_gaussian_log_density_integrates_to_one) {
  for (const auto& [mean, log_std] : {std::pair{0.3, std::log(0.5)}, std::pair{-0.8, std::log(0.3)},
                                      std::pair{0.0, std::log(1.0)}}) {
    const int cells = 2'000'000;
    const double width = 2.0 / cells;
    const double a0 = 0.5;
    double total = 0.0, below = 0.0;
    for (int k = 0; k < cells; ++k) {
      const double a = -1.0 + (k + 0.5) * width;
      const double density = std::exp(rl::SquashedGaussianLogDensity(std::atanh(a), mean, log_std));
      total += density * width;
      if (a < a0) below += density * width;
    }
    const double sigma = std::exp(log_std);
    const double cdf = 0.5 * std::erfc(-(std::atanh(a0) - mean) / (sigma * std::sqrt(2.0)));
    BOOST_TEST(std::abs(total - 1.0) < 1e-7, "mean " << mean);
    // a0 = 0.5 is a cell edge; the midpoint sum below it has the same accuracy.
    BOOST_TEST(std::abs(below - cdf) < 1e-7, "mean " << mean);
  }
}

// The batched float log π of SampleAction equals the double formula at the actor's own outputs.
BOOST_AUTO_TEST_CASE(sampled_log_prob_matches_the_density) {
  rl::Sac agent(3, Eigen::Vector2d(-1, -2), Eigen::Vector2d(1, 2), SmallOptions(), 7);
  std::mt19937_64 rng(1);
  const rl::Batch batch = SmallBatch(3, 2, 5, rng);
  rl::MatrixF noise(2, 5);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  for (long i = 0; i < noise.size(); ++i) noise.data()[i] = normal(rng);
  rl::MatrixF actions;
  rl::VectorF log_prob;
  agent.SampleAction(batch.observations, noise, actions, log_prob);
  const Eigen::MatrixXd out = Forward(agent.actor(), batch.observations.cast<double>());
  for (int b = 0; b < 5; ++b) {
    double expected = 0.0;
    for (int i = 0; i < 2; ++i) {
      const double log_std = std::clamp(out(2 + i, b), -20.0, 2.0);
      const double u = out(i, b) + std::exp(log_std) * noise(i, b);
      BOOST_TEST(std::abs(actions(i, b) - std::tanh(u)) < 1e-5);  // float rounding
      expected += rl::SquashedGaussianLogDensity(u, out(i, b), log_std);
    }
    BOOST_TEST(std::abs(log_prob[b] - expected) < 1e-4);  // float rounding of O(1) terms
  }
}

// y = r + γ(1 − done)(min_j Q̄_j(o', a') − α log π(a'|o')), every piece recomputed in double.
BOOST_AUTO_TEST_CASE(critic_target_matches_a_hand_computed_bellman_backup) {
  rl::SacOptions options = SmallOptions();
  options.initial_alpha = 0.2;
  rl::Sac agent(3, Eigen::VectorXd::Constant(1, -2), Eigen::VectorXd::Constant(1, 2), options, 3);
  std::mt19937_64 rng(2);
  const rl::Batch batch = SmallBatch(3, 1, 6, rng);
  rl::MatrixF noise(1, 6);
  noise << 0.3f, -1.2f, 0.0f, 2.0f, -0.5f, 0.9f;
  // Make the two target critics differ so that the minimum matters.
  agent.target_critic(1).bias(2)[0] += 0.7f;
  const rl::VectorF target = agent.CriticTarget(batch, noise);
  const Eigen::MatrixXd out = Forward(agent.actor(), batch.next_observations.cast<double>());
  int used_second = 0;
  for (int b = 0; b < 6; ++b) {
    const double log_std = std::clamp(out(1, b), -20.0, 2.0);
    const double u = out(0, b) + std::exp(log_std) * noise(0, b);
    const double log_pi = rl::SquashedGaussianLogDensity(u, out(0, b), log_std);
    Eigen::MatrixXd input(4, 1);
    input << batch.next_observations.col(b).cast<double>(), std::tanh(u);
    const double q1 = Forward(agent.target_critic(0), input)(0, 0);
    const double q2 = Forward(agent.target_critic(1), input)(0, 0);
    used_second += q2 < q1;
    const double expected =
        batch.rewards[b] + 0.99 * (1.0 - batch.dones[b]) * (std::min(q1, q2) - 0.2 * log_pi);
    BOOST_TEST(std::abs(target[b] - expected) < 1e-4, "sample " << b);  // float rounding
  }
  BOOST_TEST(used_second < 6);  // the +0.7 bias makes the first critic the minimum somewhere
}

// After one update: target = (1 − τ) target_before + τ online_after.
BOOST_AUTO_TEST_CASE(update_averages_the_targets_by_polyak) {
  rl::Sac agent(3, Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1),
                SmallOptions(), 5);
  std::mt19937_64 rng(3);
  const rl::Batch batch = SmallBatch(3, 1, 8, rng);
  const rl::VectorF before = agent.target_critic(0).parameters();
  const rl::VectorF online_before = agent.critic(0).parameters();
  agent.Update(batch);
  const rl::VectorF& online = agent.critic(0).parameters();
  BOOST_TEST((online - online_before).cwiseAbs().maxCoeff() > 0.0f);  // the critic moved
  const rl::VectorF expected = 0.995f * before + 0.005f * online;
  BOOST_TEST((agent.target_critic(0).parameters() - expected).cwiseAbs().maxCoeff() < 1e-7);
}

// The α gradient is −(log π + H̄): an entropy above the target lowers α, below raises it.
BOOST_AUTO_TEST_CASE(entropy_tuning_moves_alpha_toward_the_target) {
  for (const double target_entropy : {-50.0, 50.0}) {
    rl::SacOptions options = SmallOptions();
    options.target_entropy = target_entropy;
    rl::Sac agent(3, Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1), options, 5);
    std::mt19937_64 rng(3);
    const rl::UpdateStats stats = agent.Update(SmallBatch(3, 1, 8, rng));
    // A 1-D squashed Gaussian has entropy below log 2 < 50 and far above −50.
    if (target_entropy < 0) {
      BOOST_TEST(stats.alpha < 1.0);
    } else {
      BOOST_TEST(stats.alpha > 1.0);
    }
  }
}

BOOST_AUTO_TEST_CASE(same_seed_gives_the_same_networks) {
  std::mt19937_64 rng(3);
  const rl::Batch batch = SmallBatch(3, 1, 8, rng);
  rl::Sac a(3, Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1), SmallOptions(), 9);
  rl::Sac b(3, Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1), SmallOptions(), 9);
  for (int k = 0; k < 5; ++k) {
    a.Update(batch);
    b.Update(batch);
  }
  BOOST_TEST((a.actor().parameters() - b.actor().parameters()).cwiseAbs().maxCoeff() == 0.0f);
  std::stringstream stream;
  a.Write(stream);
  rl::Sac c(3, Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1), SmallOptions(), 1);
  c.Read(stream);
  a.Update(batch);
  c.Update(batch);
  BOOST_TEST((a.actor().parameters() - c.actor().parameters()).cwiseAbs().maxCoeff() == 0.0f);
}

// A one-step task (done = 1) with reward −(a − 0.5)²: the actor gradient must drive tanh μ to the
// maximiser 0.5. With α tuned to H̄ = −1 the policy's spread is small (σ ≈ e⁻¹·⁴ ≈ 0.25 in u),
// which biases the mean by O(σ²) ≈ 0.05; 0.1 is the tolerance.
BOOST_AUTO_TEST_CASE(learns_the_maximiser_of_a_one_step_reward) {
  rl::SacOptions options = SmallOptions();
  options.hidden = {32, 32};
  options.learning_rate = 3e-3;
  rl::Sac agent(1, Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1), options, 2);
  rl::ReplayBuffer buffer(10000, 1, 1);
  const Eigen::VectorXd obs = Eigen::VectorXd::Zero(1);
  Eigen::VectorXd stored(1), action(1);
  rl::Batch batch;
  std::mt19937_64 rng(4);
  for (int step = 0; step < 3000; ++step) {
    agent.Act(obs, false, stored, action);
    const double reward = -(action[0] - 0.5) * (action[0] - 0.5);
    buffer.Add(obs, stored, reward, obs, true, false);
    buffer.Sample(64, rng, batch);
    agent.Update(batch);
  }
  agent.Act(obs, true, stored, action);
  BOOST_TEST(std::abs(action[0] - 0.5) < 0.1, "deterministic action " << action[0]);
}

// StoredAction inverts ToEnvAction (to rounding) and clips actions outside the Box first.
BOOST_AUTO_TEST_CASE(stored_action_inverts_the_env_action_map) {
  rl::Sac agent(3, Eigen::Vector2d(-1, -2), Eigen::Vector2d(1, 3), SmallOptions(), 7);
  Eigen::VectorXd stored(2), env_action(2), back(2);
  for (const double a : {-1.0, -0.3, 0.0, 0.8, 1.0}) {
    stored << a, -a;
    agent.ToEnvAction(stored, env_action);
    agent.StoredAction(env_action, back);
    BOOST_TEST((back - stored).cwiseAbs().maxCoeff() < 1e-15);
  }
  agent.StoredAction(Eigen::Vector2d(5.0, -9.0), back);  // beyond high and low
  BOOST_TEST(back[0] == 1.0);
  BOOST_TEST(back[1] == -1.0);
  agent.StoredAction(Eigen::Vector2d(0.0, 0.5), back);  // the middles
  BOOST_TEST(back[0] == 0.0);
  BOOST_TEST(back[1] == 0.0);
}

BOOST_AUTO_TEST_CASE(rejects_bad_options_and_names_the_field) {
  rl::SacOptions options;
  options.tau = 0.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("SacOptions::tau"));
  options = {};
  options.hidden = {256, 0};
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("SacOptions::hidden"));
  BOOST_CHECK_EXCEPTION(rl::Sac(2, Eigen::VectorXd::Constant(1, 1), Eigen::VectorXd::Constant(1, -1),
                                {}, 1),
                        std::invalid_argument, test_util::MessageContains("action bound 0"));
}

// ---- gSDE (SacOptions::use_sde) ----

// log π of SampleAction against a closed form written out for a 1-2-1 network with hand-set
// weights: z = relu(w o + b), μ = clip(v·z + c, ±2), n = Σ_i z_i S_i ε_i, σ² = Σ_i z_i² S_i² + 10⁻⁶,
// log π = log[exp(−n²/2σ²)/√(2πσ²)] − log(1 − tanh²(μ + n) + 10⁻⁶). The three observations have
// one live unit (o = 0.4), the mean clipped at −2 with the other unit live (o = −3), and both
// units live (o = −0.1).
BOOST_AUTO_TEST_CASE(sde_log_prob_matches_a_closed_form) {
  rl::SacOptions options = SdeOptions();
  options.hidden = {2};
  rl::Sac agent(1, Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1), options, 3);
  BOOST_TEST(agent.actor().num_parameters() == 7);  // W₁ (2), b₁ (2), W₂ (2), b₂ (1)
  agent.actor().parameters() << 1.0f, -2.0f, 0.5f, 0.25f, 0.8f, -0.6f, 0.1f;
  agent.log_std() << -1.0f, -0.5f;
  rl::MatrixF epsilon(2, 1);
  epsilon << 0.7f, -1.3f;
  rl::MatrixF observations(1, 3);
  observations << 0.4f, -3.0f, -0.1f;
  rl::MatrixF actions;
  rl::VectorF log_prob;
  agent.SampleAction(observations, epsilon, actions, log_prob);
  const double pi = std::acos(-1.0);
  for (int b = 0; b < 3; ++b) {
    const double o = observations(0, b);
    const double z0 = std::max(0.0, o + 0.5), z1 = std::max(0.0, -2.0 * o + 0.25);
    const double mean = std::clamp(0.8 * z0 - 0.6 * z1 + 0.1, -2.0, 2.0);
    const double s0 = std::exp(-1.0), s1 = std::exp(-0.5);
    const double noise = z0 * s0 * 0.7 + z1 * s1 * -1.3;
    const double variance = z0 * z0 * s0 * s0 + z1 * z1 * s1 * s1 + 1e-6;
    const double u = mean + noise;
    const double density = std::exp(-noise * noise / (2 * variance)) / std::sqrt(2 * pi * variance);
    const double expected = std::log(density) - std::log(1.0 - std::pow(std::tanh(u), 2) + 1e-6);
    // Float rounding of O(1) terms (|log π| < 3 here).
    BOOST_TEST(std::abs(actions(0, b) - std::tanh(u)) < 1e-6, "observation " << o);
    BOOST_TEST(std::abs(log_prob[b] - expected) < 1e-5, "observation " << o);
  }
}

// The actor loss gradient (both the network's parameters and log S) against central differences
// of a double reference, with the latent differentiated (SB3's SAC) and held constant in the
// noise and σ² (learn_features = false); the two gradients must differ, by far more than the
// tolerance, else the latent path would be untested.
BOOST_AUTO_TEST_CASE(sde_actor_loss_gradient_matches_central_differences) {
  const rl::ActorLossGradient learned = CheckSdeActorGradient(true);
  const rl::ActorLossGradient detached = CheckSdeActorGradient(false);
  const double scale = learned.actor.cwiseAbs().maxCoeff();
  BOOST_TEST((learned.actor - detached.actor).cwiseAbs().maxCoeff() > 0.05 * scale);
  // log S enters the loss only through E and σ², not z: the same gradient both ways (the same
  // float operations: identical).
  BOOST_TEST((learned.log_std - detached.log_std).cwiseAbs().maxCoeff() == 0.0f);
}

// The critic target with gSDE: the next actions come from the batch's one exploration matrix
// E = S ∘ ε, and log π is the gSDE density; recomputed in double.
BOOST_AUTO_TEST_CASE(sde_critic_target_matches_a_hand_computed_bellman_backup) {
  rl::SacOptions options = SdeOptions();
  options.initial_alpha = 0.2;
  rl::Sac agent(3, Eigen::Vector2d(-1, -2), Eigen::Vector2d(1, 2), options, 4);
  std::mt19937_64 rng(6);
  const rl::Batch batch = SmallBatch(3, 2, 6, rng);
  agent.log_std().array() += 2.0f;  // σ large enough to move the actions visibly
  const Eigen::MatrixXd epsilon = RandomMatrix(16, 2, rng);
  const rl::VectorF target = agent.CriticTarget(batch, epsilon.cast<float>());
  const Eigen::MatrixXd next = batch.next_observations.cast<double>();
  const SdeSample sample =
      ReferenceSdeSample(agent.actor(), agent.actor().parameters().cast<double>(),
                         agent.log_std().cast<double>(), epsilon, next, 2.0);
  Eigen::MatrixXd input(5, 6);
  input << next, sample.actions;
  const Eigen::MatrixXd q1 = Forward(agent.target_critic(0), input);
  const Eigen::MatrixXd q2 = Forward(agent.target_critic(1), input);
  for (int b = 0; b < 6; ++b) {
    const double expected =
        batch.rewards[b] +
        0.99 * (1.0 - batch.dones[b]) * (std::min(q1(0, b), q2(0, b)) - 0.2 * sample.log_prob[b]);
    BOOST_TEST(std::abs(target[b] - expected) < 1e-4, "sample " << b);  // float rounding
  }
}

// Between draws the action is a function of the observation; the noise u − μ = Eᵀz scales with
// the latent; over many draws its variance is Σ_i z_i² S_ij². The hidden biases are zeroed so
// that the ReLU network is positively homogeneous: z(3o) = 3 z(o) exactly in real arithmetic,
// and z(0) = 0 (no noise at all).
BOOST_AUTO_TEST_CASE(sde_noise_is_a_function_of_the_state_with_the_gsde_variance) {
  rl::Sac agent(3, Eigen::Vector2d(-1, -2), Eigen::Vector2d(1, 3), SdeOptions(), 8);
  std::mt19937_64 rng(9);
  agent.actor().bias(0).setZero();
  agent.actor().bias(1).setZero();
  agent.log_std() = (RandomMatrix(16, 2, rng, 0.5).array() - 2.0).cast<float>().matrix();
  agent.ResetExplorationNoise();
  const Eigen::Vector3d o1(0.8, -0.5, 1.1);
  const Eigen::Vector3d o2 = 3.0 * o1;
  const Eigen::Vector3d o3 = Eigen::Vector3d::Zero();
  const Eigen::Vector3d o4(-1.2, 0.3, 0.4);
  Eigen::VectorXd stored(2), env(2), again(2), mean(2);

  // Same observation, same action, also with other observations in between; bitwise.
  agent.Act(o1, false, stored, env);
  agent.Act(o4, false, again, env);
  agent.Act(o1, false, again, env);
  BOOST_TEST((again - stored).cwiseAbs().maxCoeff() == 0.0);
  agent.Act(o3, false, again, env);
  agent.Act(o3, true, mean, env);
  BOOST_TEST((again - mean).cwiseAbs().maxCoeff() == 0.0);  // z = 0: u = μ exactly
  agent.ResetExplorationNoise();
  agent.Act(o1, false, again, env);
  BOOST_TEST((again - stored).cwiseAbs().maxCoeff() > 1e-6);  // a new matrix, a new action

  // u − μ is Eᵀz for the exploration matrix that Act uses (float rounding of 16-term sums).
  Eigen::MatrixXd latent;
  const auto noise_of = [&](const Eigen::Vector3d& o) {
    Eigen::VectorXd a(2), m(2), e(2);
    agent.Act(o, false, a, e);
    agent.Act(o, true, m, e);
    return Eigen::VectorXd(a.array().atanh() - m.array().atanh());
  };
  Forward(agent.actor(), o1, &latent);
  Eigen::Vector2d direct = Eigen::Vector2d::Zero();  // Σ_i z_i E_ij
  for (int j = 0; j < 2; ++j) {
    for (int i = 0; i < 16; ++i) direct[j] += latent(i, 0) * agent.exploration_matrix()(i, j);
  }
  BOOST_TEST((noise_of(o1) - direct).cwiseAbs().maxCoeff() < 1e-5);

  // Over K = 20000 draws the mean square of u_j − μ_j estimates σ_j² = Σ_i z_i² S_ij² (the noise
  // is exactly N(0, σ_j²) given o) with relative standard error √(2/K) = 1%; 5% is 5 standard
  // errors (for each of six such checks). The noise at 3o is 3 times the noise at o in every
  // draw, up to float rounding (~10⁻⁶ relative), so the ratio of mean squares is 9 to that
  // rounding.
  const int draws = 20000;
  const Eigen::ArrayXXd std_squared = agent.log_std().cast<double>().array().exp().square();
  Eigen::Array2d square1 = Eigen::Array2d::Zero(), square2 = square1, square4 = square1;
  for (int k = 0; k < draws; ++k) {
    agent.ResetExplorationNoise();
    square1 += noise_of(o1).array().square();
    square2 += noise_of(o2).array().square();
    square4 += noise_of(o4).array().square();
  }
  for (const auto& [o, square] :
       {std::pair{o1, square1}, std::pair{o2, square2}, std::pair{o4, square4}}) {
    Forward(agent.actor(), o, &latent);
    Eigen::Array2d expected = Eigen::Array2d::Zero();  // Σ_i z_i² S_ij²
    for (int j = 0; j < 2; ++j) {
      for (int i = 0; i < 16; ++i) expected[j] += latent(i, 0) * latent(i, 0) * std_squared(i, j);
    }
    BOOST_TEST(expected.minCoeff() > 1e-4);  // the latent is live
    const Eigen::Array2d ratio = square / draws / expected;
    BOOST_TEST((ratio - 1.0).abs().maxCoeff() < 0.05,
               "observation " << o.transpose() << ": ratios " << ratio.transpose());
  }
  BOOST_TEST((square2 / square1 - 9.0).abs().maxCoeff() < 1e-3);
}

// Same seed, same updates, same draws and actions; a checkpoint restores log S, its Adam and the
// acting matrix, so that the reader acts and updates exactly as the writer. An update leaves the
// acting matrix alone (it draws its own) and moves log S.
BOOST_AUTO_TEST_CASE(sde_same_seed_and_checkpoint_round_trip_give_the_same_agent) {
  std::mt19937_64 rng(3);
  const rl::Batch batch = SmallBatch(3, 1, 8, rng);
  const Eigen::VectorXd low = Eigen::VectorXd::Constant(1, -1);
  const Eigen::VectorXd high = Eigen::VectorXd::Constant(1, 1);
  rl::Sac a(3, low, high, SdeOptions(), 9);
  rl::Sac b(3, low, high, SdeOptions(), 9);
  const Eigen::Vector3d obs(0.3, -0.2, 0.9);
  Eigen::VectorXd stored_a(1), stored_b(1), env(1);
  for (int k = 0; k < 5; ++k) {
    const rl::MatrixF exploration = a.exploration_matrix();
    const rl::MatrixF log_std = a.log_std();
    a.Update(batch);
    b.Update(batch);
    BOOST_TEST((a.exploration_matrix() - exploration).cwiseAbs().maxCoeff() == 0.0f);
    BOOST_TEST((a.log_std() - log_std).cwiseAbs().maxCoeff() > 0.0f);
    a.ResetExplorationNoise();
    b.ResetExplorationNoise();
    a.Act(obs, false, stored_a, env);
    b.Act(obs, false, stored_b, env);
    BOOST_TEST(stored_a[0] == stored_b[0]);
  }
  BOOST_TEST((a.actor().parameters() - b.actor().parameters()).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((a.log_std() - b.log_std()).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((a.exploration_matrix() - b.exploration_matrix()).cwiseAbs().maxCoeff() == 0.0f);

  std::stringstream stream;
  a.Write(stream);
  rl::Sac c(3, low, high, SdeOptions(), 1);
  BOOST_TEST((c.exploration_matrix() - a.exploration_matrix()).cwiseAbs().maxCoeff() > 0.0f);
  c.Read(stream);
  BOOST_TEST((c.exploration_matrix() - a.exploration_matrix()).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((c.log_std() - a.log_std()).cwiseAbs().maxCoeff() == 0.0f);
  for (const bool deterministic : {false, true}) {
    a.Act(obs, deterministic, stored_a, env);
    c.Act(obs, deterministic, stored_b, env);
    BOOST_TEST(stored_a[0] == stored_b[0]);
  }
  for (int k = 0; k < 2; ++k) {  // the second update also uses log S's restored Adam moments
    a.Update(batch);
    c.Update(batch);
  }
  BOOST_TEST((a.actor().parameters() - c.actor().parameters()).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((a.log_std() - c.log_std()).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((a.critic(0).parameters() - c.critic(0).parameters()).cwiseAbs().maxCoeff() == 0.0f);
  a.ResetExplorationNoise();
  c.ResetExplorationNoise();
  BOOST_TEST((a.exploration_matrix() - c.exploration_matrix()).cwiseAbs().maxCoeff() == 0.0f);
}

// Without gSDE the checkpoint is the layout of the versions before it, byte for byte: the
// generator (length, text), the actor and its Adam (steps, m, v), for each critic the network,
// its target and its Adam, log α and its Adam, and nothing after. ResetExplorationNoise draws
// nothing there. With gSDE, log S, its Adam and E follow; an agent of the other kind refuses
// the checkpoint.
BOOST_AUTO_TEST_CASE(checkpoint_without_sde_keeps_the_old_layout) {
  std::mt19937_64 rng(3);
  const rl::Batch batch = SmallBatch(3, 2, 8, rng);
  const Eigen::VectorXd low = Eigen::VectorXd::Constant(2, -1);
  const Eigen::VectorXd high = Eigen::VectorXd::Constant(2, 1);
  rl::Sac plain(3, low, high, SmallOptions(), 9);
  plain.Update(batch);
  std::stringstream before;
  plain.Write(before);
  plain.ResetExplorationNoise();
  std::stringstream after;
  plain.Write(after);
  const std::string bytes = before.str();
  BOOST_TEST(after.str() == bytes);  // no draw, nothing else changed

  const auto network_bytes = [](const rl::Mlp& net) {
    std::ostringstream out;
    net.Write(out);
    return out.str();
  };
  const auto adam_size = [](long parameters) {  // steps, then m and v (length, floats)
    return static_cast<std::size_t>(sizeof(long) + 2 * (sizeof(long) + 4 * parameters));
  };
  long rng_length = 0;
  std::memcpy(&rng_length, bytes.data(), sizeof(long));
  std::size_t at = sizeof(long) + rng_length;
  const std::string actor = network_bytes(plain.actor());
  BOOST_TEST(bytes.compare(at, actor.size(), actor) == 0);
  at += actor.size() + adam_size(plain.actor().num_parameters());
  for (int j = 0; j < 2; ++j) {
    const std::string critic = network_bytes(plain.critic(j));
    BOOST_TEST(bytes.compare(at, critic.size(), critic) == 0);
    at += critic.size();
    const std::string target = network_bytes(plain.target_critic(j));
    BOOST_TEST(bytes.compare(at, target.size(), target) == 0);
    at += target.size() + adam_size(plain.critic(j).num_parameters());
  }
  float log_alpha = 0.0f;
  std::memcpy(&log_alpha, bytes.data() + at, sizeof(float));
  BOOST_TEST(std::exp(static_cast<double>(log_alpha)) == plain.alpha());
  at += sizeof(float) + adam_size(1);
  BOOST_TEST(bytes.size() == at);  // nothing appended

  rl::Sac sde(3, low, high, SdeOptions(), 9);
  std::stringstream sde_stream;
  sde.Write(sde_stream);
  const std::string sde_bytes = sde_stream.str();
  std::memcpy(&rng_length, sde_bytes.data(), sizeof(long));
  std::size_t sde_at = sizeof(long) + rng_length + network_bytes(sde.actor()).size() +
                       adam_size(sde.actor().num_parameters());
  for (int j = 0; j < 2; ++j) {
    sde_at += 2 * network_bytes(sde.critic(j)).size() + adam_size(sde.critic(j).num_parameters());
  }
  sde_at += sizeof(float) + adam_size(1);
  const std::size_t matrix_size = 2 * sizeof(long) + 4 * 16 * 2;  // rows, cols, 16 × 2 floats
  BOOST_TEST(sde_bytes.size() == sde_at + matrix_size + adam_size(32) + matrix_size);

  rl::Sac plain_reader(3, low, high, SmallOptions(), 1);
  BOOST_CHECK_THROW(plain_reader.Read(sde_stream), std::runtime_error);
  rl::Sac sde_reader(3, low, high, SdeOptions(), 1);
  before.seekg(0);
  BOOST_CHECK_THROW(sde_reader.Read(before), std::runtime_error);
}

// The one-step task of learns_the_maximiser_of_a_one_step_reward with gSDE and the zoo's fixed
// α = 0.1 (initial_alpha with auto_entropy off: α stays 0.1 to the float rounding of log 0.1),
// and a new exploration matrix every 8 steps (a train frequency). Every observation is the same
// here, so the one exploration matrix of a minibatch makes the actor's gradient a single draw's
// worth of noise (64 independent draws in the plain case), and tanh μ jitters by up to ~0.15
// from update to update at this step size (seen over 8 seeds); the mean of tanh μ over the last
// 500 updates is where the policy sits, 0.50 to 0.53 over 16 runs of both reset intervals 1 and
// 8 (the plain agent with the same α: 0.51). 0.05 is the tolerance.
BOOST_AUTO_TEST_CASE(sde_learns_the_maximiser_of_a_one_step_reward) {
  rl::SacOptions options = SdeOptions();
  options.hidden = {32, 32};
  options.learning_rate = 3e-3;
  options.initial_alpha = 0.1;
  options.auto_entropy = false;
  rl::Sac agent(1, Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1), options, 2);
  rl::ReplayBuffer buffer(10000, 1, 1);
  const Eigen::VectorXd obs = Eigen::VectorXd::Zero(1);
  Eigen::VectorXd stored(1), action(1);
  rl::Batch batch;
  std::mt19937_64 rng(4);
  double largest_alpha_error = 0.0, mean_action = 0.0;
  const int steps = 3000, averaged = 500;
  for (int step = 0; step < steps; ++step) {
    if (step % 8 == 0) agent.ResetExplorationNoise();
    agent.Act(obs, false, stored, action);
    const double reward = -(action[0] - 0.5) * (action[0] - 0.5);
    buffer.Add(obs, stored, reward, obs, true, false);
    buffer.Sample(64, rng, batch);
    const rl::UpdateStats stats = agent.Update(batch);
    largest_alpha_error = std::max(largest_alpha_error, std::abs(stats.alpha - 0.1));
    if (step >= steps - averaged) {
      agent.Act(obs, true, stored, action);
      mean_action += action[0] / averaged;
    }
  }
  BOOST_TEST(largest_alpha_error < 1e-8);
  BOOST_TEST(std::abs(mean_action - 0.5) < 0.05, "mean deterministic action " << mean_action);
}

BOOST_AUTO_TEST_CASE(sde_rejects_bad_options_and_correlated_policy_noise) {
  rl::SacOptions options = SdeOptions();
  options.log_std_init = std::nan("");
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("SacOptions::log_std_init"));
  options = SdeOptions();
  options.sde_clip_mean = -1.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("SacOptions::sde_clip_mean"));
  options.sde_clip_mean = INFINITY;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("SacOptions::sde_clip_mean"));
  BOOST_CHECK_EXCEPTION(rl::DiscreteSac(2, 3, SdeOptions(), 1), std::invalid_argument,
                        test_util::MessageContains("use_sde"));
  rl::Sac agent(2, Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1),
                SdeOptions(), 1);
  Eigen::VectorXd stored(1), env(1);
  BOOST_CHECK_EXCEPTION(
      agent.ActWithNoise(Eigen::Vector2d(0, 0), Eigen::VectorXd::Zero(1), stored, env),
      std::logic_error, test_util::MessageContains("policy_noise_correlation"));
  BOOST_TEST(agent.actor().output_dim() == 1);  // the mean only
  BOOST_TEST(agent.log_std().rows() == 16);
  BOOST_TEST((agent.log_std().array() == -3.67f).all());  // log_std_init
  // Without gSDE there is no log S and no matrix, and the actor keeps its log σ head.
  rl::Sac plain(2, Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1),
                SmallOptions(), 1);
  BOOST_TEST(plain.log_std().size() == 0);
  BOOST_TEST(plain.exploration_matrix().size() == 0);
  BOOST_TEST(plain.actor().output_dim() == 2);
}

BOOST_AUTO_TEST_SUITE_END()
