// Tests of rl/sac.hpp: the squashed-Gaussian density, the critic target by hand, Polyak averaging
// of the targets, entropy tuning, determinism, and learning a one-step task.
#include "rl/sac.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <random>

#include "test_util.hpp"

namespace {

// Forward pass in double (the hand computation of the critic target uses it).
Eigen::MatrixXd Forward(const rl::Mlp& net, const Eigen::MatrixXd& input) {
  Eigen::MatrixXd x = input;
  for (int l = 0; l < net.num_layers(); ++l) {
    Eigen::MatrixXd z = net.weight(l).cast<double>() * x;
    z.colwise() += net.bias(l).cast<double>();
    if (l + 1 < net.num_layers()) z = z.cwiseMax(0.0);
    x = z;
  }
  return x;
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

BOOST_AUTO_TEST_SUITE_END()
