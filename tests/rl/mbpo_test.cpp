// Tests of rl/mbpo.hpp: the rollout-length schedule at its ends and in between, and branched
// model rollouts (count, length, chaining, termination, the [Δstate, reward] layout,
// reproducibility).
#include "rl/mbpo.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <map>
#include <random>

#include "test_util.hpp"

namespace {

constexpr int kStateDim = 2;
constexpr int kActionDim = 1;

// An untrained ensemble over [s (2), a (1)] → [Δs (2), r]: its predictions are arbitrary but
// fixed by the seed, which is all the rollout logic needs. Untrained outputs are O(1): the
// normalisation is the identity and the raw log-variances land inside the default bounds.
rl::GaussianEnsemble SmallModel(int members = 3, int elites = 2) {
  rl::GaussianEnsembleOptions options;
  options.members = members;
  options.elites = elites;
  options.hidden = {8};
  options.weight_decay = {};
  options.seed = 12;
  return rl::GaussianEnsemble(kStateDim + kActionDim, kStateDim + 1, options);
}

rl::MatrixF StartStates(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> uniform(-0.5f, 0.5f);
  rl::MatrixF states(kStateDim, n);
  for (long i = 0; i < states.size(); ++i) states.data()[i] = uniform(rng);
  return states;
}

// A deterministic policy a = tanh(s₀ − s₁).
void Policy(const rl::MatrixF& states, rl::MatrixF& actions) {
  actions = (states.row(0) - states.row(1)).array().tanh().matrix();
}

bool Never(const Eigen::Ref<const rl::VectorF>&, const Eigen::Ref<const rl::VectorF>&,
           const Eigen::Ref<const rl::VectorF>&) {
  return false;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(mbpo)

BOOST_AUTO_TEST_CASE(rollout_length_is_clamped_at_the_ends_and_linear_floored_between) {
  const rl::RolloutSchedule hopper;  // [20, 150, 1, 15]
  BOOST_TEST(hopper.first_epoch == 20);
  BOOST_TEST(hopper.last_epoch == 150);
  BOOST_TEST(hopper.min_length == 1);
  BOOST_TEST(hopper.max_length == 15);
  // Before and at the start: min_length; at and after the end: max_length.
  BOOST_TEST(rl::RolloutLength(-3, hopper) == 1);
  BOOST_TEST(rl::RolloutLength(0, hopper) == 1);
  BOOST_TEST(rl::RolloutLength(20, hopper) == 1);
  BOOST_TEST(rl::RolloutLength(150, hopper) == 15);
  BOOST_TEST(rl::RolloutLength(1000, hopper) == 15);
  // Between: ⌊1 + (e − 20)·14/130⌋. e = 29: 1 + 126/130 → 1; e = 30: 1 + 140/130 → 2 (the first
  // increase); e = 85: 1 + 910/130 = 8 exactly; e = 149: 1 + 1806/130 = 14.89 → 14.
  BOOST_TEST(rl::RolloutLength(29, hopper) == 1);
  BOOST_TEST(rl::RolloutLength(30, hopper) == 2);
  BOOST_TEST(rl::RolloutLength(85, hopper) == 8);
  BOOST_TEST(rl::RolloutLength(149, hopper) == 14);
  // Non-decreasing, by at most one per epoch (the slope 14/130 is below 1), from 1 to 15.
  int previous = rl::RolloutLength(0, hopper);
  for (int e = 1; e <= 200; ++e) {
    const int k = rl::RolloutLength(e, hopper);
    BOOST_TEST((k == previous || k == previous + 1), "epoch " << e);
    previous = k;
  }
  BOOST_TEST(previous == 15);
  // A steep schedule: [0, 2, 1, 9] gives 1, 5, 9.
  const rl::RolloutSchedule steep{0, 2, 1, 9};
  BOOST_TEST(rl::RolloutLength(0, steep) == 1);
  BOOST_TEST(rl::RolloutLength(1, steep) == 5);
  BOOST_TEST(rl::RolloutLength(2, steep) == 9);
  // InvertedPendulum's [1, 15, 1, 1]: always 1.
  const rl::RolloutSchedule pendulum{1, 15, 1, 1};
  for (int e = 0; e <= 20; ++e) BOOST_TEST(rl::RolloutLength(e, pendulum) == 1);
}

BOOST_AUTO_TEST_CASE(rollout_schedule_validate_names_the_field) {
  auto expect = [](rl::RolloutSchedule schedule, const char* field) {
    BOOST_CHECK_EXCEPTION(rl::RolloutLength(10, schedule), std::invalid_argument,
                          test_util::MessageContains(field));
  };
  expect({-1, 10, 1, 2}, "first_epoch");
  expect({10, 10, 1, 2}, "last_epoch");
  expect({0, 10, 0, 2}, "min_length");
  expect({0, 10, 3, 2}, "max_length");
}

// Without termination: n branches of k steps, n·k transitions ordered by step then start, each
// branch a chain (the next state of step t is the state of step t + 1), the actions the policy's.
BOOST_AUTO_TEST_CASE(branched_rollouts_have_the_expected_count_length_and_chaining) {
  rl::GaussianEnsemble model = SmallModel();
  const int n = 10, k = 5;
  const rl::MatrixF starts = StartStates(n, 1);
  std::mt19937_64 rng(7);
  const rl::ModelTransitions out = rl::BranchedRollouts(model, starts, k, Policy, Never, rng);
  BOOST_TEST(out.size() == n * k);
  BOOST_TEST(out.states.rows() == kStateDim);
  BOOST_TEST(out.actions.rows() == kActionDim);
  BOOST_TEST(out.next_states.cols() == n * k);
  BOOST_TEST(out.dones.sum() == 0.0f);
  for (int t = 0; t < k; ++t) {
    for (int j = 0; j < n; ++j) {
      const long c = static_cast<long>(t) * n + j;
      BOOST_TEST(out.step[c] == t);
      BOOST_TEST(out.start[c] == j);
      if (t == 0) {
        BOOST_TEST((out.states.col(c) - starts.col(j)).cwiseAbs().maxCoeff() == 0.0f);
      } else {
        BOOST_TEST((out.states.col(c) - out.next_states.col(c - n)).cwiseAbs().maxCoeff() == 0.0f);
      }
      rl::MatrixF action;
      Policy(out.states.col(c), action);
      BOOST_TEST(action(0, 0) == out.actions(0, c));
    }
  }
  // The model moved the states (the rollouts are not trivially constant).
  BOOST_TEST((out.next_states - out.states).cwiseAbs().maxCoeff() > 1e-3f);
  // Into a replay buffer: every transition, none terminated.
  rl::ReplayBuffer buffer(1000, kStateDim, kActionDim);
  out.AddTo(buffer);
  BOOST_TEST(buffer.size() == n * k);
  // Length 0: nothing.
  BOOST_TEST(rl::BranchedRollouts(model, starts, 0, Policy, Never, rng).size() == 0);
}

// With a termination (s'₀ > 0.8): a branch stops at its first terminating transition, which is
// its last; branches that never terminate run the full length; the done flags are exactly the
// termination function's verdicts.
BOOST_AUTO_TEST_CASE(branched_rollouts_stop_at_termination) {
  rl::GaussianEnsemble model = SmallModel();
  const int n = 40, k = 6;
  const rl::MatrixF starts = StartStates(n, 2);
  auto terminated = [](const Eigen::Ref<const rl::VectorF>&, const Eigen::Ref<const rl::VectorF>&,
                       const Eigen::Ref<const rl::VectorF>& next) { return next[0] > 0.8f; };
  std::mt19937_64 rng(3);
  const rl::ModelTransitions out = rl::BranchedRollouts(model, starts, k, Policy, terminated, rng);
  std::map<int, std::vector<long>> branches;  // start → its transitions in order
  for (long c = 0; c < out.size(); ++c) branches[out.start[c]].push_back(c);
  BOOST_TEST(branches.size() == static_cast<std::size_t>(n));  // every start has step 0
  int ended = 0, full = 0;
  for (const auto& [start, columns] : branches) {
    for (std::size_t t = 0; t < columns.size(); ++t) {
      const long c = columns[t];
      BOOST_TEST(out.step[c] == static_cast<int>(t));
      const bool done = out.next_states(0, c) > 0.8f;
      BOOST_TEST(out.dones[c] == (done ? 1.0f : 0.0f));
      // Only the last transition of a branch may be terminal.
      if (t + 1 < columns.size()) BOOST_TEST(!done, "start " << start << " step " << t);
      if (t > 0) {
        BOOST_TEST((out.states.col(c) - out.next_states.col(columns[t - 1])).cwiseAbs().maxCoeff() ==
                   0.0f);
      }
    }
    const bool last_done = out.dones[columns.back()] == 1.0f;
    if (last_done) ++ended;
    // A branch shorter than k ended by termination.
    if (!last_done) BOOST_TEST(columns.size() == static_cast<std::size_t>(k), "start " << start);
    if (columns.size() == static_cast<std::size_t>(k) && !last_done) ++full;
  }
  BOOST_TEST_MESSAGE(ended << " of " << n << " branches terminated, " << full << " ran " << k
                           << " steps");
  // Both cases occur (the check is not vacuous).
  BOOST_TEST(ended > 0);
  BOOST_TEST(full > 0);
  // Terminal transitions enter a replay buffer as done.
  rl::ReplayBuffer buffer(1000, kStateDim, kActionDim);
  out.AddTo(buffer);
  float buffered_dones = 0.0f;
  for (long i = 0; i < buffer.size(); ++i) buffered_dones += buffer.done(i);
  BOOST_TEST(buffered_dones == static_cast<float>(ended));
}

BOOST_AUTO_TEST_CASE(branched_rollouts_are_reproducible_with_the_same_seed) {
  rl::GaussianEnsemble model = SmallModel();
  const rl::MatrixF starts = StartStates(16, 3);
  auto run = [&](std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    return rl::BranchedRollouts(model, starts, 4, Policy, Never, rng);
  };
  const rl::ModelTransitions a = run(5), b = run(5), c = run(6);
  BOOST_TEST(a.size() == b.size());
  BOOST_TEST((a.next_states - b.next_states).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((a.rewards - b.rewards).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((a.actions - b.actions).cwiseAbs().maxCoeff() == 0.0f);
  BOOST_TEST((a.next_states - c.next_states).cwiseAbs().maxCoeff() > 0.0f);
}

// The layout: with one member and a variance of at most e^{−40} (bounds moved to [−50, −40]) a
// sample is the mean to within e^{−20} ≈ 2e-9, so s' − s and r are the model's mean Δs and mean
// reward (rows 0-1 and 2 of the output), to float rounding of s + Δ (|s| < 2: ≤ 2.4e-7).
BOOST_AUTO_TEST_CASE(branched_rollouts_add_the_predicted_increment_and_take_the_reward_row) {
  rl::GaussianEnsemble model = SmallModel(1, 1);
  model.max_log_variance().setConstant(-40.0f);
  model.min_log_variance().setConstant(-50.0f);
  const rl::MatrixF starts = StartStates(8, 4);
  std::mt19937_64 rng(1);
  const rl::ModelTransitions out = rl::BranchedRollouts(model, starts, 1, Policy, Never, rng);
  rl::MatrixF inputs(kStateDim + kActionDim, 8);
  inputs.topRows(kStateDim) = starts;
  inputs.bottomRows(kActionDim) = out.actions;
  std::vector<rl::MatrixF> means, variances;
  model.Predict(inputs, means, variances);
  BOOST_TEST(variances[0].maxCoeff() < 1e-17f);
  BOOST_TEST(((out.next_states - starts) - means[0].topRows(kStateDim)).cwiseAbs().maxCoeff() <
             1e-6f);
  BOOST_TEST((out.rewards.transpose() - means[0].row(kStateDim)).cwiseAbs().maxCoeff() < 1e-6f);
}

BOOST_AUTO_TEST_CASE(branched_rollouts_reject_mismatched_dimensions) {
  rl::GaussianEnsemble model = SmallModel();
  std::mt19937_64 rng(1);
  const rl::MatrixF three_states = rl::MatrixF::Zero(3, 4);  // the model expects 2 + 1 inputs
  BOOST_CHECK_EXCEPTION(rl::BranchedRollouts(model, three_states, 2, Policy, Never, rng),
                        std::invalid_argument, test_util::MessageContains("Δstate, reward"));
  auto wide_policy = [](const rl::MatrixF& states, rl::MatrixF& actions) {
    actions = rl::MatrixF::Zero(2, states.cols());
  };
  BOOST_CHECK_EXCEPTION(rl::BranchedRollouts(model, StartStates(4, 1), 2, wide_policy, Never, rng),
                        std::invalid_argument, test_util::MessageContains("policy returned"));
  BOOST_CHECK_EXCEPTION(rl::BranchedRollouts(model, StartStates(4, 1), -1, Policy, Never, rng),
                        std::invalid_argument, test_util::MessageContains("length"));
}

// MBPO's rule: rollout_batch_size × rounds per epoch × k × retained epochs.
BOOST_AUTO_TEST_CASE(model_buffer_capacity_is_mbpos_rule) {
  rl::MbpoOptions options;
  BOOST_TEST(rl::ModelBufferCapacity(options, 1) == 100000L * 4);
  BOOST_TEST(rl::ModelBufferCapacity(options, 15) == 100000L * 4 * 15);
  options.epoch_length = 250;  // InvertedPendulum's: one round per epoch
  options.model_retain_epochs = 3;
  options.rollout_batch_size = 1000;
  BOOST_TEST(rl::ModelBufferCapacity(options, 2) == 1000L * 1 * 2 * 3);
  options.epoch_length = 100;  // fewer steps than the interval: still one round
  BOOST_TEST(rl::ModelBufferCapacity(options, 1) == 1000L * 3);
}

BOOST_AUTO_TEST_CASE(mbpo_options_validate_names_the_field) {
  rl::MbpoOptions options;
  options.Validate();
  options.real_ratio = 1.5;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("MbpoOptions::real_ratio = 1.5"));
  options = {};
  options.model_train_interval = 0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("model_train_interval"));
  options = {};
  options.ensemble.elites = 9;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("elites"));
}

// The minibatch holds ⌊B · ratio⌋ real transitions first, then model ones; all real while the
// model buffer is empty. Real rewards are 1, model rewards 2, so each entry says where it came
// from.
BOOST_AUTO_TEST_CASE(mixed_minibatches_take_the_real_share_first) {
  rl::ReplayBuffer real(100, 2, 1), model(100, 2, 1);
  const Eigen::VectorXd obs = Eigen::VectorXd::Zero(2), action = Eigen::VectorXd::Zero(1);
  for (int i = 0; i < 10; ++i) real.Add(obs, action, 1.0, obs, false, false);
  std::mt19937_64 rng(3);
  rl::Batch real_part, model_part, batch;
  rl::SampleMixed(real, model, 256, 0.05, rng, real_part, model_part, batch);
  BOOST_TEST(batch.size() == 256);
  BOOST_TEST((batch.rewards.array() == 1.0f).count() == 256);  // no model data yet
  for (int i = 0; i < 10; ++i) model.Add(obs, action, 2.0, obs, true, false);
  for (const double ratio : {0.05, 0.5, 0.0, 1.0}) {
    BOOST_TEST_CONTEXT("ratio " << ratio) {
      rl::SampleMixed(real, model, 256, ratio, rng, real_part, model_part, batch);
      const int n_real = static_cast<int>(std::floor(256 * ratio));  // 12 at MBPO's 0.05
      BOOST_TEST((batch.rewards.head(n_real).array() == 1.0f).count() == n_real);
      BOOST_TEST((batch.rewards.tail(256 - n_real).array() == 2.0f).count() == 256 - n_real);
      BOOST_TEST((batch.dones.tail(256 - n_real).array() == 1.0f).count() == 256 - n_real);
    }
  }
}

BOOST_AUTO_TEST_SUITE_END()
