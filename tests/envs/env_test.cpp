// The env interface across the four envs: names, seeding, reset distributions, errors.

#include "envs/env.hpp"

#include <boost/test/unit_test.hpp>
#include <cfloat>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "test_util.hpp"

namespace {

using test_util::MessageContains;

Eigen::VectorXd V(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double value : values) v[i++] = value;
  return v;
}

// A seeded random action in the action space.
Eigen::VectorXd RandomAction(const envs::ActionSpace& space, std::mt19937_64& rng) {
  if (space.type == envs::ActionType::kDiscrete) {
    return V({static_cast<double>(rng() % static_cast<unsigned>(space.num_choices))});
  }
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Eigen::VectorXd action(space.dim());
  for (int i = 0; i < space.dim(); ++i) {
    action[i] = space.low[i] + (space.high[i] - space.low[i]) * unit(rng);
  }
  return action;
}

// States of an episode from Reset(seed) under seeded random actions.
std::vector<Eigen::VectorXd> Rollout(envs::Env& env, std::uint64_t seed, int steps) {
  std::mt19937_64 policy(seed + 1000);
  std::vector<Eigen::VectorXd> states;
  env.Reset(seed);
  states.push_back(env.state());
  for (int k = 0; k < steps && !env.terminated(); ++k) {
    env.Step(RandomAction(env.spec().action_space, policy));
    states.push_back(env.state());
  }
  return states;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(env)

BOOST_AUTO_TEST_CASE(ids_and_aliases_resolve) {
  BOOST_TEST(envs::EnvIds().size() == 4u);
  BOOST_TEST(envs::ResolveEnvId("cartpole") == "CartPole-v1");
  BOOST_TEST(envs::ResolveEnvId("Pendulum-v1") == "Pendulum-v1");
  BOOST_TEST(envs::ResolveEnvId("mountaincar") == "MountainCarContinuous-v0");
  BOOST_TEST(envs::ResolveEnvId("invertedpendulum") == "InvertedPendulum-v4");
  BOOST_TEST(envs::ResolveEnvId("invertedpendulum-V4") == "InvertedPendulum-v4");
  for (const std::string& id : envs::EnvIds()) {
    BOOST_TEST(envs::MakeEnv(id)->spec().id == id);
    BOOST_TEST(envs::GetTask(id).spec().id == id);
  }
}

BOOST_AUTO_TEST_CASE(unknown_env_lists_the_valid_names) {
  BOOST_CHECK_EXCEPTION(envs::MakeEnv("acrobot"), std::invalid_argument,
                        MessageContains("unknown env 'acrobot'; the envs are CartPole-v1 "
                                        "(cartpole), Pendulum-v1 (pendulum)"));
}

BOOST_AUTO_TEST_CASE(state_names_follow_gymnasium) {
  using Names = std::vector<std::string>;
  BOOST_TEST(
      envs::GetTask("cartpole").spec().state_names == (Names{"x", "x_dot", "theta", "theta_dot"}),
      boost::test_tools::per_element());
  BOOST_TEST(envs::GetTask("pendulum").spec().state_names == (Names{"theta", "theta_dot"}),
             boost::test_tools::per_element());
  BOOST_TEST(envs::GetTask("mountaincar").spec().state_names == (Names{"position", "velocity"}),
             boost::test_tools::per_element());
  BOOST_TEST(envs::GetTask("invertedpendulum").spec().state_names ==
                 (Names{"x", "theta", "x_dot", "theta_dot"}),
             boost::test_tools::per_element());
}

BOOST_AUTO_TEST_CASE(same_seed_gives_the_same_trajectory) {
  for (const std::string& id : envs::EnvIds()) {
    BOOST_TEST_CONTEXT(id) {
      auto first = envs::MakeEnv(id);
      auto second = envs::MakeEnv(id);
      const auto a = Rollout(*first, 42, 50);
      const auto b = Rollout(*second, 42, 50);
      BOOST_TEST_REQUIRE(a.size() == b.size());
      for (std::size_t k = 0; k < a.size(); ++k) BOOST_TEST((a[k] - b[k]).norm() == 0.0);
      const auto c = Rollout(*second, 43, 50);
      BOOST_TEST((a[0] - c[0]).norm() > 0.0);
    }
  }
}

// Gymnasium's reset(seed) then reset(): the second episode continues the generator.
BOOST_AUTO_TEST_CASE(unseeded_reset_continues_the_generator) {
  auto env = envs::MakeEnv("cartpole");
  env->Reset(7);
  const Eigen::VectorXd first = env->state();
  env->Reset();
  const Eigen::VectorXd second = env->state();
  BOOST_TEST((first - second).norm() > 0.0);
  env->Reset(7);
  BOOST_TEST((env->state() - first).norm() == 0.0);
  env->Reset();
  BOOST_TEST((env->state() - second).norm() == 0.0);
}

// Pearson's chi-square test of each reset component against its uniform distribution: 20000
// draws in 10 equal bins (2000 expected per bin). With 9 degrees of freedom the critical value at
// significance 0.001 is 27.877; the draws are seeded, so the test is deterministic.
BOOST_AUTO_TEST_CASE(reset_histograms_match_the_reset_distributions) {
  struct Component {
    std::string env;
    int index;
    double low;
    double high;
  };
  const double pi = 3.141592653589793;
  const std::vector<Component> components = {
      {"cartpole", 0, -0.05, 0.05},
      {"cartpole", 1, -0.05, 0.05},
      {"cartpole", 2, -0.05, 0.05},
      {"cartpole", 3, -0.05, 0.05},
      {"pendulum", 0, -pi, pi},
      {"pendulum", 1, -1.0, 1.0},
      {"mountaincar", 0, -0.6, -0.4},
      {"invertedpendulum", 0, -0.01, 0.01},
      {"invertedpendulum", 1, -0.01, 0.01},
      {"invertedpendulum", 2, -0.01, 0.01},
      {"invertedpendulum", 3, -0.01, 0.01},
  };
  constexpr int kDraws = 20000;
  constexpr int kBins = 10;
  constexpr double kCritical = 27.877;  // chi-square, 9 dof, upper 0.1%
  for (const Component& component : components) {
    BOOST_TEST_CONTEXT(component.env << " state[" << component.index << "]") {
      const envs::Task& task = envs::GetTask(component.env);
      std::mt19937_64 rng(2024);
      Eigen::VectorXd state(task.spec().state_dim());
      std::vector<int> counts(kBins, 0);
      for (int n = 0; n < kDraws; ++n) {
        task.SampleInitialState(rng, state);
        const double value = state[component.index];
        BOOST_TEST_REQUIRE(value >= component.low);
        BOOST_TEST_REQUIRE(value < component.high);
        const int bin = std::min(
            kBins - 1,
            static_cast<int>((value - component.low) / (component.high - component.low) * kBins));
        ++counts[bin];
      }
      const double expected = static_cast<double>(kDraws) / kBins;
      double chi_square = 0.0;
      for (const int count : counts)
        chi_square += (count - expected) * (count - expected) / expected;
      BOOST_TEST(chi_square < kCritical);
    }
  }
  // MountainCar starts at rest.
  std::mt19937_64 rng(1);
  Eigen::VectorXd state(2);
  envs::GetTask("mountaincar").SampleInitialState(rng, state);
  BOOST_TEST(state[1] == 0.0);
}

BOOST_AUTO_TEST_CASE(env_reset_uses_the_task_distribution) {
  // Reset(seed) draws the task's SampleInitialState from a generator seeded with `seed`.
  for (const std::string& id : envs::EnvIds()) {
    auto env = envs::MakeEnv(id);
    env->Reset(99);
    std::mt19937_64 rng(99);
    Eigen::VectorXd state(env->spec().state_dim());
    env->task().SampleInitialState(rng, state);
    BOOST_TEST((env->state() - state).norm() == 0.0);
  }
}

BOOST_AUTO_TEST_CASE(step_before_reset_is_an_error) {
  auto env = envs::MakeEnv("pendulum");
  BOOST_CHECK_EXCEPTION(env->Step(V({0.0})), std::logic_error,
                        MessageContains("Step before the first Reset"));
}

BOOST_AUTO_TEST_CASE(reset_to_state_checks_the_state) {
  auto env = envs::MakeEnv("pendulum");
  BOOST_CHECK_EXCEPTION(env->ResetToState(V({0.0, 0.0, 0.0})), std::invalid_argument,
                        MessageContains("has 3 values; expected 2 (theta, theta_dot)"));
  BOOST_CHECK_EXCEPTION(env->ResetToState(V({0.0, std::nan("")})), std::invalid_argument,
                        MessageContains("theta_dot = nan; must be finite"));
  BOOST_CHECK_EXCEPTION(env->Step(V({std::numeric_limits<double>::infinity()})), std::logic_error,
                        MessageContains("before the first Reset"));
  env->Reset(0);
  BOOST_CHECK_EXCEPTION(env->Step(V({std::numeric_limits<double>::infinity()})),
                        std::invalid_argument, MessageContains("action[0] = inf; must be finite"));
  BOOST_CHECK_EXCEPTION(env->set_max_episode_steps(0), std::invalid_argument,
                        MessageContains("must be >= 1"));
}

BOOST_AUTO_TEST_CASE(round_to_float32_matches_the_float_cast) {
  BOOST_TEST(envs::RoundToFloat32(0.1) == static_cast<double>(0.1f));
  BOOST_TEST(envs::RoundToFloat32(-2.0) == -2.0);
  BOOST_TEST(envs::RoundToFloat32(1e300) == std::numeric_limits<double>::infinity());
  BOOST_TEST(envs::RoundToFloat32(-1e39) == -std::numeric_limits<double>::infinity());
  BOOST_TEST(envs::RoundToFloat32(static_cast<double>(FLT_MAX)) == static_cast<double>(FLT_MAX));
  // Just below the rounding boundary to infinity (FLT_MAX + half an ulp) stays FLT_MAX.
  BOOST_TEST(envs::RoundToFloat32(std::nextafter(0x1.ffffffp127, 0.0)) ==
             static_cast<double>(FLT_MAX));
  BOOST_TEST(std::isnan(envs::RoundToFloat32(std::nan(""))));
}

BOOST_AUTO_TEST_CASE(model_functions_work_on_any_state_without_an_env) {
  // The RL layer applies these to states a learned model predicts.
  const envs::Task& task = envs::GetTask("Pendulum-v1");
  const Eigen::VectorXd obs = task.Observation(V({0.0, 1.0}));
  BOOST_TEST(obs[0] == 1.0);
  BOOST_TEST(obs[2] == 1.0);
  BOOST_TEST(task.Reward(V({0.0, 0.0}), V({0.0}), V({0.0, 0.0})) == 0.0);
  BOOST_TEST(!task.Terminated(V({100.0, 0.0})));
  BOOST_TEST(envs::GetTask("cartpole").Terminated(V({0.0, 0.0, 0.3, 0.0})));
}

// MBPO's termination functions read observations: ObservationTerminated on the observation after
// each step must say what the env said. Random episodes end by termination on CartPole and
// InvertedPendulum; MountainCar's goal is reached from a start just below it, pushing right.
BOOST_AUTO_TEST_CASE(termination_on_observations_agrees_with_the_env) {
  for (const std::string& id : envs::EnvIds()) {
    BOOST_TEST_CONTEXT(id) {
      auto env = envs::MakeEnv(id);
      const envs::Task& task = env->task();
      std::mt19937_64 policy(7);
      Eigen::VectorXd observation(env->spec().observation_dim());
      int terminations = 0, steps = 0;
      for (int episode = 0; episode < 20; ++episode) {
        env->Reset(static_cast<std::uint64_t>(episode));
        if (id == "MountainCarContinuous-v0" && episode % 2 == 1) {
          env->ResetToState(V({0.40, 0.04}));
        }
        for (int k = 0; k < 300; ++k) {
          Eigen::VectorXd action = RandomAction(env->spec().action_space, policy);
          if (id == "MountainCarContinuous-v0" && episode % 2 == 1) action[0] = 1.0;
          const envs::StepResult step = env->Step(action, observation);
          ++steps;
          BOOST_TEST(task.ObservationTerminated(observation) == step.terminated);
          if (step.terminated) ++terminations;
          if (step.terminated || step.truncated) break;
        }
      }
      BOOST_TEST(steps > 100);
      if (id != "Pendulum-v1") BOOST_TEST(terminations >= 10);
      BOOST_CHECK_THROW((void)task.ObservationTerminated(Eigen::VectorXd::Zero(7)),
                        std::invalid_argument);
    }
  }
}

BOOST_AUTO_TEST_SUITE_END()
