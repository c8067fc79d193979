// Tests of envs/protocol.hpp: one protocol per env, in EnvIds() order, found by id or alias; the
// values its sources give (the paper's Table 1, Gymnasium's registration, the issue's goals); one R
// per env. That validation, rl and `sindy sweep` read this table is tested next to each of them
// (accuracy_test.cpp, dyna_test.cpp, sweep_test.cpp), and that validate and train run the same R
// in tests/apps/train_test.cpp.

#include "envs/protocol.hpp"

#include <boost/test/unit_test.hpp>
#include <stdexcept>
#include <string>

#include "envs/env.hpp"
#include "envs/policies.hpp"
#include "test_util.hpp"

BOOST_AUTO_TEST_SUITE(protocol)

BOOST_AUTO_TEST_CASE(one_protocol_per_env_in_the_papers_order) {
  const std::vector<envs::EnvProtocol>& table = envs::Protocols();
  BOOST_TEST_REQUIRE(table.size() == envs::EnvIds().size());
  for (std::size_t i = 0; i < table.size(); ++i) {
    BOOST_TEST(table[i].env_id == envs::EnvIds()[i]);
    const envs::EnvSpec& spec = envs::GetTask(table[i].env_id).spec();
    BOOST_TEST(&envs::Protocol(spec.alias) == &table[i]);
    BOOST_TEST(&envs::Protocol(spec.id) == &table[i]);
    BOOST_TEST(envs::FindProtocol(spec.id) == &table[i]);
  }
  BOOST_TEST(envs::FindProtocol("pendulum") == nullptr);  // exact ids only
  BOOST_CHECK_EXCEPTION(envs::Protocol("Acrobot-v1"), std::invalid_argument,
                        test_util::MessageContains("unknown env 'Acrobot-v1'"));
}

// return_threshold is Gymnasium's registration, read from the env's spec; the threshold that train
// and the sweep use equals it where it exists, and only Pendulum's −200 is the issue's own.
BOOST_AUTO_TEST_CASE(return_thresholds_are_gymnasiums_and_the_issues) {
  for (const envs::EnvProtocol& p : envs::Protocols()) {
    const envs::EnvSpec& spec = envs::GetTask(p.env_id).spec();
    BOOST_TEST((p.return_threshold == spec.reward_threshold), p.env_id);
    if (p.return_threshold) BOOST_TEST(p.comparison_threshold == *p.return_threshold, p.env_id);
  }
  BOOST_TEST(*envs::Protocol("cartpole").return_threshold == 475.0);
  BOOST_TEST(*envs::Protocol("mountaincar").return_threshold == 90.0);
  BOOST_TEST(*envs::Protocol("invertedpendulum").return_threshold == 950.0);
  BOOST_TEST(!envs::Protocol("pendulum").return_threshold.has_value());
  BOOST_TEST(envs::Protocol("pendulum").comparison_threshold == -200.0);
}

// The paper's libraries, Table 1's P and P', its threshold, and its R per env (MountainCar: Table
// 1's 50, where the paper's text says 100; protocol.hpp has the measurement that chose it).
BOOST_AUTO_TEST_CASE(identification_settings_are_the_papers) {
  const envs::EnvProtocol& pendulum = envs::Protocol("Pendulum-v1");
  BOOST_TEST(pendulum.library_spec == "paper:pendulum");
  BOOST_TEST(pendulum.paper_parameters == 64);
  BOOST_TEST(pendulum.paper_nonzero == 10);
  BOOST_TEST(pendulum.rollout_steps == 20);
  const envs::EnvProtocol& car = envs::Protocol("MountainCarContinuous-v0");
  BOOST_TEST(car.library_spec == "paper:mountaincar");
  BOOST_TEST(car.rollout_steps == 50);
  BOOST_TEST(car.validation_exploration == "random");
  BOOST_TEST(car.training_exploration == "correlated");
  for (const char* id : {"CartPole-v1", "InvertedPendulum-v4"}) {
    const envs::EnvProtocol& p = envs::Protocol(id);
    BOOST_TEST(p.library_spec == "paper:cartpole");
    BOOST_TEST(p.rollout_steps == 30);
    BOOST_TEST(p.validation_exploration == "alternating");
    BOOST_TEST(p.validation_fallback_exploration == "balance");
    BOOST_TEST(p.subset_max_terms == 4);
    BOOST_TEST(p.subset_threshold == 0.0);
  }
  for (const envs::EnvProtocol& p : envs::Protocols()) {
    BOOST_TEST(p.fit_threshold == 0.0009);
    BOOST_TEST(p.fit_ridge == 0.05);
    BOOST_TEST(p.subset_rank_tolerance == 1e-4);
    // Every exploration named is one the envs know, on this env.
    for (const std::string& kind :
         {p.validation_exploration, p.validation_fallback_exploration, p.training_exploration}) {
      if (kind.empty()) continue;
      envs::ExplorationOptions options;
      options.kind = kind;
      BOOST_CHECK_NO_THROW(envs::ExplorationPolicy(envs::GetTask(p.env_id).spec(), options, 0, 0));
    }
  }
}

// The issue's goals in the words the sweep prints.
BOOST_AUTO_TEST_CASE(goals_read_as_the_issue_states_them) {
  BOOST_TEST(envs::Protocol("CartPole-v1").Goal() == "30 real steps + 2 episodes");
  BOOST_TEST(envs::Protocol("Pendulum-v1").Goal() == "20 real steps, no fine-tuning");
  BOOST_TEST(envs::Protocol("MountainCarContinuous-v0").Goal() == "100 real steps");
  BOOST_TEST(envs::Protocol("InvertedPendulum-v4").Goal() == "30 real steps + 1 episode");
  BOOST_TEST(envs::Protocol("Pendulum-v1").paper_speedup == "60×");
}

// The paper's speedups of Dyna-SINDy over SAC and over MBPO, in the sweep's words ("×", en dash
// for a range); the paper ran no MBPO on CartPole (discrete actions): "-".
BOOST_AUTO_TEST_CASE(paper_speedups_over_sac_and_mbpo_are_the_papers) {
  BOOST_TEST(envs::Protocol("CartPole-v1").paper_speedup == "5×");
  BOOST_TEST(envs::Protocol("Pendulum-v1").paper_speedup == "60×");
  BOOST_TEST(envs::Protocol("MountainCarContinuous-v0").paper_speedup == "500×");
  BOOST_TEST(envs::Protocol("InvertedPendulum-v4").paper_speedup == "15–375×");
  BOOST_TEST(envs::Protocol("CartPole-v1").paper_mbpo_speedup == "-");
  BOOST_TEST(envs::Protocol("Pendulum-v1").paper_mbpo_speedup == "40×");
  BOOST_TEST(envs::Protocol("MountainCarContinuous-v0").paper_mbpo_speedup == "200×");
  BOOST_TEST(envs::Protocol("InvertedPendulum-v4").paper_mbpo_speedup == "4–100×");
  for (const envs::EnvProtocol& p : envs::Protocols()) BOOST_TEST(!p.paper_mbpo_speedup.empty());
}

BOOST_AUTO_TEST_SUITE_END()
