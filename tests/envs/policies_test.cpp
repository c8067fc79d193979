// Tests of envs/policies.hpp: the exploration policies shared by record, validation and RL.
#include "envs/policies.hpp"

#include <boost/test/unit_test.hpp>

#include <cmath>
#include <vector>

#include "test_util.hpp"

using test_util::MessageContains;

BOOST_AUTO_TEST_SUITE(policies)

BOOST_AUTO_TEST_CASE(same_seed_same_actions_and_streams_differ) {
  const envs::EnvSpec& spec = envs::GetTask("Pendulum-v1").spec();
  envs::ExplorationPolicy a(spec, {}, 7, 1), b(spec, {}, 7, 1), c(spec, {}, 7, 2);
  Eigen::VectorXd state = Eigen::VectorXd::Zero(2), ua(1), ub(1), uc(1);
  int differ = 0;
  for (int k = 0; k < 100; ++k) {
    a.Act(k, state, ua);
    b.Act(k, state, ub);
    c.Act(k, state, uc);
    BOOST_TEST(ua[0] == ub[0]);
    differ += ua[0] != uc[0];
    // Box sample: inside [-2, 2] and exactly a float32 value.
    BOOST_TEST(std::abs(ua[0]) <= 2.0);
    BOOST_TEST(static_cast<double>(static_cast<float>(ua[0])) == ua[0]);
  }
  BOOST_TEST(differ > 90);  // another stream is another sequence
}

BOOST_AUTO_TEST_CASE(alternating_pushes_both_ways_with_occasional_random_actions) {
  const envs::EnvSpec& spec = envs::GetTask("CartPole-v1").spec();
  envs::ExplorationOptions options;
  options.kind = "alternating";
  options.explore = 0.0;
  envs::ExplorationPolicy policy(spec, options, 1, 1);
  Eigen::VectorXd state = Eigen::VectorXd::Zero(4), action(1);
  for (int k = 0; k < 10; ++k) {
    policy.Act(k, state, action);
    BOOST_TEST(action[0] == (k % 2 == 0 ? 1.0 : 0.0));
  }
  // With explore = 1 every action is random: both choices appear, not in the alternating order.
  options.explore = 1.0;
  envs::ExplorationPolicy random(spec, options, 1, 1);
  int ones = 0, off_pattern = 0;
  for (int k = 0; k < 200; ++k) {
    random.Act(k, state, action);
    ones += action[0] == 1.0;
    off_pattern += action[0] != (k % 2 == 0 ? 1.0 : 0.0);
  }
  // Binomial(200, 1/2): 100 ± 10 (1 sd); 60..140 is a 5.6 sd band.
  BOOST_TEST(ones > 60);
  BOOST_TEST(ones < 140);
  BOOST_TEST(off_pattern > 60);
}

BOOST_AUTO_TEST_CASE(balance_pushes_toward_the_lean) {
  const envs::EnvSpec& spec = envs::GetTask("CartPole-v1").spec();
  envs::ExplorationOptions options;
  options.kind = "balance";
  envs::ExplorationPolicy policy(spec, options, 3, 1);
  Eigen::VectorXd state(4), action(1);
  state << 0.0, 0.0, 0.1, 0.0;  // leaning right by 0.1 rad: the 0.05·noise (|·| ≤ 0.025) cannot flip it
  for (int k = 0; k < 20; ++k) {
    policy.Act(k, state, action);
    BOOST_TEST(action[0] == 1.0);
  }
}

BOOST_AUTO_TEST_CASE(invalid_choices_are_refused_with_the_reason) {
  envs::ExplorationOptions zero;
  zero.kind = "zero";
  BOOST_CHECK_EXCEPTION(envs::ExplorationPolicy(envs::GetTask("CartPole-v1").spec(), zero, 0, 0),
                        std::invalid_argument, MessageContains("zero needs a continuous action"));
  envs::ExplorationOptions balance;
  balance.kind = "balance";
  BOOST_CHECK_EXCEPTION(envs::ExplorationPolicy(envs::GetTask("MountainCarContinuous-v0").spec(), balance, 0, 0),
                        std::invalid_argument, MessageContains("theta_dot"));
  envs::ExplorationOptions bogus;
  bogus.kind = "wiggle";
  BOOST_CHECK_EXCEPTION(bogus.Validate(), std::invalid_argument,
                        MessageContains("ExplorationOptions::kind = 'wiggle'"));
}

// Gaussian copula of an AR(1) process: uniform marginals (mean 1/2, variance 1/12) and lag-1
// correlation (6/π) asin(ρ/2) = 0.8915 for ρ = 0.9, which the test separates from ρ itself
// (0.0085 apart). 1000 episodes of 200 draws. The draws are correlated: the effective sample size
// for the mean is about n (1 − r)/(1 + r) ≈ 1.1e4, so its standard error is ~0.29/√1.1e4 ≈ 0.003
// and that of the variance ~0.075/√1.1e4 ≈ 0.0007; the lag-1 sample autocorrelation of an AR(1)-like
// sequence has a standard error of about √((1 − r²)/n) ≈ 0.001. Tolerances: 4 standard errors.
BOOST_AUTO_TEST_CASE(correlated_uniform_has_uniform_marginals_and_the_copula_correlation) {
  envs::CorrelatedUniform noise(1, 0.9);
  std::mt19937_64 rng(11);
  std::vector<double> u;
  std::vector<char> first;  // the first draw of an episode has no predecessor
  for (int episode = 0; episode < 1000; ++episode) {
    noise.Start(rng);
    for (int k = 0; k < 200; ++k) {
      u.push_back(noise.Next(rng)[0]);
      first.push_back(k == 0);
      BOOST_REQUIRE(u.back() > 0.0);
      BOOST_REQUIRE(u.back() < 1.0);
    }
  }
  const Eigen::Map<const Eigen::VectorXd> draws(u.data(), static_cast<long>(u.size()));
  const double mean = draws.mean();
  const double variance = (draws.array() - mean).square().mean();
  double products = 0.0;
  long pairs = 0;
  for (std::size_t k = 1; k < u.size(); ++k) {
    if (first[k]) continue;
    products += (u[k] - mean) * (u[k - 1] - mean);
    ++pairs;
  }
  const double correlation = products / pairs / variance;
  const double expected = 6.0 / M_PI * std::asin(0.45);
  BOOST_TEST_MESSAGE("mean " << mean << ", variance " << variance << ", lag-1 correlation "
                             << correlation << ", closed form " << expected);
  BOOST_TEST(std::abs(mean - 0.5) < 0.012);
  BOOST_TEST(std::abs(variance - 1.0 / 12.0) < 0.003);
  BOOST_TEST(std::abs(correlation - expected) < 0.004);
  BOOST_CHECK_EXCEPTION(envs::CorrelatedUniform(1, 1.0), std::invalid_argument,
                        test_util::MessageContains("rho"));
}

// The correlated exploration: uniform actions in the Box, long runs on one side of the middle.
BOOST_AUTO_TEST_CASE(correlated_exploration_pushes_one_way_for_many_steps) {
  const envs::EnvSpec& spec = envs::GetTask("mountaincar").spec();
  envs::ExplorationOptions options;
  options.kind = "correlated";
  envs::ExplorationPolicy policy(spec, options, 3, 1);
  Eigen::VectorXd action(1), state = Eigen::VectorXd::Zero(2);
  int sign_changes = 0;
  double previous = 0.0;
  for (int k = 0; k < 1000; ++k) {
    policy.Act(k, state, action);
    BOOST_REQUIRE(action[0] >= -1.0);
    BOOST_REQUIRE(action[0] <= 1.0);
    if (k > 0 && (action[0] > 0.0) != (previous > 0.0)) ++sign_changes;
    previous = action[0];
  }
  // ε changes sign with probability arccos(0.95)/π ≈ 0.10 per step: ~100 changes in 1000 steps
  // (binomial standard deviation ~10); independent draws would change sign ~500 times.
  BOOST_TEST_MESSAGE("sign changes " << sign_changes);
  BOOST_TEST(sign_changes > 60);
  BOOST_TEST(sign_changes < 150);
}

// The numbers behind MountainCar's correlated warm-up (README, rl::EnvTrainOptions): 999-step
// episodes of the real env from reset seed e, actions −1 + 2u with u from CorrelatedUniform(ρ)
// seeded 1000 + e. Independent draws (ρ = 0) never reach the goal; correlated ones mostly do. The
// counts are exact for this generator and seeding; printed with --log_level=message.
BOOST_AUTO_TEST_CASE(correlated_pushes_reach_the_mountain_car_goal) {
  const std::vector<std::pair<double, int>> expected = {
      {0.0, 0}, {0.9, 163}, {0.95, 165}, {0.98, 139}, {0.99, 90}, {0.995, 40}};
  for (const auto& [rho, count] : expected) {
    int reached = 0;
    for (int e = 0; e < 200; ++e) {
      auto env = envs::MakeEnv("MountainCarContinuous-v0");
      env->Reset(static_cast<std::uint64_t>(e));
      std::mt19937_64 rng(1000 + static_cast<std::uint64_t>(e));
      envs::CorrelatedUniform noise(1, rho);
      noise.Start(rng);
      Eigen::VectorXd action(1), observation(2);
      for (int k = 0; k < 999; ++k) {
        action[0] = -1.0 + 2.0 * noise.Next(rng)[0];
        const envs::StepResult step = env->Step(action, observation);
        if (step.terminated) {
          ++reached;
          break;
        }
        if (step.truncated) break;
      }
    }
    BOOST_TEST_MESSAGE("rho " << rho << ": " << reached << " of 200 episodes reach the goal");
    BOOST_TEST(reached == count, "rho " << rho);
  }
}

BOOST_AUTO_TEST_SUITE_END()
