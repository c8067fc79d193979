// Tests of envs/policies.hpp: the exploration policies shared by record, validation and RL.
#include "envs/policies.hpp"

#include <boost/test/unit_test.hpp>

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

BOOST_AUTO_TEST_SUITE_END()
