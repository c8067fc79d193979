// Tests of rl/replay_buffer.hpp: uniform sampling with replacement, the ring, and the
// termination/truncation distinction on the real envs.
#include "rl/replay_buffer.hpp"

#include <algorithm>
#include <boost/test/unit_test.hpp>
#include <random>
#include <vector>

#include "envs/env.hpp"
#include "test_util.hpp"

namespace {

void AddNumbered(rl::ReplayBuffer& buffer, int index, bool terminated = false,
                 bool truncated = false) {
  const Eigen::VectorXd obs = Eigen::VectorXd::Constant(buffer.obs_dim(), index);
  const Eigen::VectorXd action = Eigen::VectorXd::Constant(buffer.action_dim(), -index);
  buffer.Add(obs, action, index, obs.array() + 0.5, terminated, truncated);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(replay_buffer)

// 10 transitions, 200000 draws: each count is Binomial(200000, 0.1) with standard deviation
// √(200000·0.1·0.9) ≈ 134; 5 standard deviations is 670.
BOOST_AUTO_TEST_CASE(samples_uniformly_and_keeps_columns_together) {
  rl::ReplayBuffer buffer(100, 2, 1);
  for (int i = 0; i < 10; ++i) AddNumbered(buffer, i);
  std::mt19937_64 rng(1);
  rl::Batch batch;
  std::vector<int> counts(10, 0);
  for (int draw = 0; draw < 1000; ++draw) {
    buffer.Sample(200, rng, batch);
    for (int b = 0; b < batch.size(); ++b) {
      const int i = static_cast<int>(batch.rewards[b]);
      ++counts[i];
      BOOST_REQUIRE(batch.observations(1, b) == static_cast<float>(i));
      BOOST_REQUIRE(batch.actions(0, b) == static_cast<float>(-i));
      BOOST_REQUIRE(batch.next_observations(0, b) == static_cast<float>(i + 0.5));
    }
  }
  for (int i = 0; i < 10; ++i) BOOST_TEST(std::abs(counts[i] - 20000) < 670, "index " << i);
  // With replacement: a batch larger than the buffer is allowed.
  buffer.Sample(50, rng, batch);
  BOOST_TEST(batch.size() == 50);
}

BOOST_AUTO_TEST_CASE(overwrites_the_oldest_when_full) {
  rl::ReplayBuffer buffer(3, 1, 1);
  for (int i = 0; i < 5; ++i) AddNumbered(buffer, i);
  BOOST_TEST(buffer.size() == 3);
  std::mt19937_64 rng(2);
  rl::Batch batch;
  buffer.Sample(1000, rng, batch);
  BOOST_TEST(batch.rewards.minCoeff() == 2.0f);
  BOOST_TEST(batch.rewards.maxCoeff() == 4.0f);
}

BOOST_AUTO_TEST_CASE(empty_buffer_refuses_to_sample) {
  rl::ReplayBuffer buffer(3, 1, 1);
  std::mt19937_64 rng(2);
  rl::Batch batch;
  BOOST_CHECK_EXCEPTION(buffer.Sample(1, rng, batch), std::logic_error,
                        test_util::MessageContains("empty"));
}

// Pendulum never terminates: its last transition is truncated by the TimeLimit and must be stored
// as not done. CartPole under a constant push terminates: that transition is done.
BOOST_AUTO_TEST_CASE(truncation_bootstraps_and_termination_does_not) {
  for (const char* name : {"pendulum", "cartpole"}) {
    auto env = envs::MakeEnv(name);
    rl::ReplayBuffer buffer(1000, env->spec().observation_dim(), 1);
    env->Reset(std::uint64_t{4});
    Eigen::VectorXd obs = env->observation(), next(env->spec().observation_dim());
    Eigen::VectorXd action = Eigen::VectorXd::Constant(1, std::string(name) == "cartpole" ? 1 : 0.5);
    envs::StepResult step;
    do {
      step = env->Step(action, next);
      buffer.Add(obs, action, step.reward, next, step.terminated, step.truncated);
      obs = next;
    } while (!step.terminated && !step.truncated);
    const long last = buffer.size() - 1;
    if (std::string(name) == "pendulum") {
      BOOST_TEST(step.truncated);
      BOOST_TEST(buffer.size() == 200);
      BOOST_TEST(buffer.done(last) == 0.0f);
    } else {
      BOOST_TEST(step.terminated);
      BOOST_TEST(buffer.done(last) == 1.0f);
    }
    for (long i = 0; i < last; ++i) BOOST_REQUIRE(buffer.done(i) == 0.0f);
  }
}

BOOST_AUTO_TEST_CASE(write_then_read_restores_the_contents) {
  rl::ReplayBuffer buffer(4, 1, 1);
  for (int i = 0; i < 6; ++i) AddNumbered(buffer, i, i == 5);
  std::stringstream stream;
  buffer.Write(stream);
  rl::ReplayBuffer copy;
  copy.Read(stream);
  BOOST_TEST(copy.size() == 4);
  std::mt19937_64 a(3), b(3);
  rl::Batch x, y;
  buffer.Sample(64, a, x);
  copy.Sample(64, b, y);
  BOOST_TEST((x.rewards - y.rewards).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((x.dones - y.dones).cwiseAbs().maxCoeff() == 0.0f);
}

// MBPO's model buffer is resized when the rollout length changes: the newest transitions stay,
// oldest first, whether the ring had wrapped or not, and adding continues from there.
BOOST_AUTO_TEST_CASE(resize_keeps_the_newest_transitions_in_order) {
  for (const int added : {3, 7, 13}) {  // not full, full exactly... wrapped (capacity 5)
    BOOST_TEST_CONTEXT("added " << added) {
      rl::ReplayBuffer buffer(5, 2, 1);
      for (int i = 0; i < added; ++i) AddNumbered(buffer, i);
      for (const long capacity : {3L, 8L}) {
        rl::ReplayBuffer copy = buffer;
        copy.Resize(capacity);
        const long kept = std::min<long>({capacity, static_cast<long>(added), 5L});
        BOOST_TEST(copy.size() == kept);
        BOOST_TEST(copy.capacity() == capacity);
        // Slot j holds transition added − kept + j: the newest ones, oldest first.
        for (long j = 0; j < kept; ++j) {
          BOOST_TEST(copy.rewards()[j] == static_cast<float>(added - kept + j));
          BOOST_TEST(copy.observations()(0, j) == static_cast<float>(added - kept + j));
          BOOST_TEST(copy.actions()(0, j) == -static_cast<float>(added - kept + j));
          BOOST_TEST(copy.next_observations()(1, j) == static_cast<float>(added - kept + j) + 0.5f);
        }
        // Adding after the resize: the ring continues and drops the oldest once full.
        for (int i = 0; i < 10; ++i) AddNumbered(copy, 100 + i);
        BOOST_TEST(copy.size() == capacity);
        std::vector<float> rewards(copy.rewards().data(), copy.rewards().data() + copy.size());
        std::sort(rewards.begin(), rewards.end());
        for (long j = 0; j < capacity; ++j) {
          BOOST_TEST(rewards[j] == static_cast<float>(110 - capacity + j));
        }
      }
    }
  }
  rl::ReplayBuffer buffer(5, 2, 1);
  BOOST_CHECK_THROW(buffer.Resize(0), std::invalid_argument);
}

// AddColumns stores what Add stores column by column, through the ring's wrap (capacity 5, 7
// transitions), and refuses mismatched sizes.
BOOST_AUTO_TEST_CASE(add_columns_is_add_per_column) {
  rl::ReplayBuffer one(5, 2, 1), many(5, 2, 1);
  rl::MatrixF obs(2, 7), actions(1, 7), next(2, 7);
  rl::VectorF rewards(7), dones(7);
  for (int j = 0; j < 7; ++j) {
    obs.col(j) << j, -j;
    actions(0, j) = 0.5f * j;
    next.col(j) << j + 0.5f, 1.0f;
    rewards[j] = 10.0f * j;
    dones[j] = j % 3 == 0 ? 1.0f : 0.0f;
    one.Add(obs.col(j).cast<double>(), actions.col(j).cast<double>(), rewards[j],
            next.col(j).cast<double>(), dones[j] != 0.0f, false);
  }
  many.AddColumns(obs, actions, rewards, next, dones);
  BOOST_TEST(many.size() == one.size());
  BOOST_TEST((many.observations() - one.observations()).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((many.actions() - one.actions()).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((many.next_observations() - one.next_observations()).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((many.rewards() - one.rewards()).cwiseAbs().maxCoeff() == 0.0f);
  for (long j = 0; j < one.size(); ++j) BOOST_TEST(many.done(j) == one.done(j));
  BOOST_CHECK_THROW(many.AddColumns(obs, actions, rewards.head(3), next, dones),
                    std::invalid_argument);
}

BOOST_AUTO_TEST_SUITE_END()
