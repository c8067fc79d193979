#include "rl/mbpo.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace rl {
namespace {

[[noreturn]] void Fail(const char* field, int value, const char* expected) {
  std::ostringstream message;
  message << "RolloutSchedule::" << field << " = " << value << "; must be " << expected;
  throw std::invalid_argument(message.str());
}

}  // namespace

void RolloutSchedule::Validate() const {
  if (first_epoch < 0) Fail("first_epoch", first_epoch, ">= 0");
  if (last_epoch <= first_epoch) Fail("last_epoch", last_epoch, "> first_epoch");
  if (min_length < 1) Fail("min_length", min_length, ">= 1");
  if (max_length < min_length) Fail("max_length", max_length, ">= min_length");
}

void MbpoOptions::Validate() const {
  ensemble.Validate();
  schedule.Validate();
  const auto fail = [](const char* field, double value, const char* expected) {
    std::ostringstream message;
    message << "MbpoOptions::" << field << " = " << value << "; must be " << expected;
    throw std::invalid_argument(message.str());
  };
  if (epoch_length < 1) fail("epoch_length", epoch_length, ">= 1");
  if (model_train_interval < 1) fail("model_train_interval", model_train_interval, ">= 1");
  if (rollout_batch_size < 1) fail("rollout_batch_size", static_cast<double>(rollout_batch_size), ">= 1");
  if (model_retain_epochs < 1) fail("model_retain_epochs", model_retain_epochs, ">= 1");
  if (!(real_ratio >= 0.0 && real_ratio <= 1.0)) fail("real_ratio", real_ratio, "in [0, 1]");
  if (max_model_epochs < 1) fail("max_model_epochs", max_model_epochs, ">= 1");
}

long ModelBufferCapacity(const MbpoOptions& options, int rollout_length) {
  const long rounds = std::max(1, options.epoch_length / options.model_train_interval);
  return options.rollout_batch_size * rounds * std::max(1, rollout_length) *
         options.model_retain_epochs;
}

void SampleMixed(const ReplayBuffer& real, const ReplayBuffer& model, int batch_size,
                 double real_ratio, std::mt19937_64& rng, Batch& real_part, Batch& model_part,
                 Batch& batch) {
  const int n_real = model.size() == 0
                         ? batch_size
                         : static_cast<int>(std::floor(batch_size * real_ratio));
  const int n_model = batch_size - n_real;
  if (n_model == 0) {
    real.Sample(batch_size, rng, batch);
    return;
  }
  if (n_real > 0) real.Sample(n_real, rng, real_part);
  model.Sample(n_model, rng, model_part);
  const int obs = real.obs_dim(), act = real.action_dim();
  batch.observations.resize(obs, batch_size);
  batch.actions.resize(act, batch_size);
  batch.next_observations.resize(obs, batch_size);
  batch.rewards.resize(batch_size);
  batch.dones.resize(batch_size);
  if (n_real > 0) {
    batch.observations.leftCols(n_real) = real_part.observations;
    batch.actions.leftCols(n_real) = real_part.actions;
    batch.next_observations.leftCols(n_real) = real_part.next_observations;
    batch.rewards.head(n_real) = real_part.rewards;
    batch.dones.head(n_real) = real_part.dones;
  }
  batch.observations.rightCols(n_model) = model_part.observations;
  batch.actions.rightCols(n_model) = model_part.actions;
  batch.next_observations.rightCols(n_model) = model_part.next_observations;
  batch.rewards.tail(n_model) = model_part.rewards;
  batch.dones.tail(n_model) = model_part.dones;
}

int RolloutLength(int epoch, const RolloutSchedule& schedule) {
  schedule.Validate();
  if (epoch <= schedule.first_epoch) return schedule.min_length;
  if (epoch >= schedule.last_epoch) return schedule.max_length;
  // ⌊min + (e − e1)(max − min)/(e2 − e1)⌋: all terms non-negative, so integer division floors.
  const long numerator =
      static_cast<long>(epoch - schedule.first_epoch) * (schedule.max_length - schedule.min_length);
  return schedule.min_length +
         static_cast<int>(numerator / (schedule.last_epoch - schedule.first_epoch));
}

void ModelTransitions::AddTo(ReplayBuffer& buffer) const {
  buffer.AddColumns(states, actions, rewards, next_states, dones);
}

ModelTransitions BranchedRollouts(GaussianEnsemble& model, const MatrixF& start_states, int length,
                                  const RolloutPolicy& policy,
                                  const TerminationFunction& terminated, std::mt19937_64& rng) {
  const int s_dim = static_cast<int>(start_states.rows());
  const int a_dim = model.input_dim() - s_dim;
  if (model.output_dim() != s_dim + 1 || a_dim < 1) {
    throw std::invalid_argument("BranchedRollouts: states have " + std::to_string(s_dim) +
                                " rows; the model maps " + std::to_string(model.input_dim()) +
                                " inputs to " + std::to_string(model.output_dim()) +
                                " outputs, expected [state, action] to [Δstate, reward]");
  }
  if (length < 0) throw std::invalid_argument("BranchedRollouts: length must be >= 0");
  ModelTransitions out;
  std::vector<MatrixF> states_per_step, actions_per_step, next_per_step;
  std::vector<VectorF> rewards_per_step, dones_per_step;
  MatrixF states = start_states;
  std::vector<int> origin(start_states.cols());
  for (int j = 0; j < static_cast<int>(origin.size()); ++j) origin[j] = j;
  MatrixF actions, inputs, samples;
  long total = 0;
  for (int t = 0; t < length && states.cols() > 0; ++t) {
    const long n = states.cols();
    policy(states, actions);
    if (actions.rows() != a_dim || actions.cols() != n) {
      throw std::invalid_argument("BranchedRollouts: the policy returned " +
                                  std::to_string(actions.rows()) + " x " +
                                  std::to_string(actions.cols()) + " actions; expected " +
                                  std::to_string(a_dim) + " x " + std::to_string(n));
    }
    inputs.resize(s_dim + a_dim, n);
    inputs.topRows(s_dim) = states;
    inputs.bottomRows(a_dim) = actions;
    model.Sample(inputs, rng, samples);
    MatrixF next = states + samples.topRows(s_dim);
    VectorF dones(n);
    std::vector<long> alive;
    for (long j = 0; j < n; ++j) {
      const bool done = terminated(states.col(j), actions.col(j), next.col(j));
      dones[j] = done ? 1.0f : 0.0f;
      if (!done) alive.push_back(j);
      out.start.push_back(origin[j]);
      out.step.push_back(t);
    }
    states_per_step.push_back(states);
    actions_per_step.push_back(actions);
    rewards_per_step.push_back(samples.row(s_dim).transpose());
    next_per_step.push_back(next);
    dones_per_step.push_back(dones);
    total += n;
    // The branches that go on.
    MatrixF kept(s_dim, static_cast<long>(alive.size()));
    std::vector<int> kept_origin(alive.size());
    for (std::size_t i = 0; i < alive.size(); ++i) {
      kept.col(static_cast<long>(i)) = next.col(alive[i]);
      kept_origin[i] = origin[alive[i]];
    }
    states = std::move(kept);
    origin = std::move(kept_origin);
  }
  out.states.resize(s_dim, total);
  out.actions.resize(a_dim, total);
  out.rewards.resize(total);
  out.next_states.resize(s_dim, total);
  out.dones.resize(total);
  long column = 0;
  for (std::size_t t = 0; t < states_per_step.size(); ++t) {
    const long n = states_per_step[t].cols();
    out.states.middleCols(column, n) = states_per_step[t];
    out.actions.middleCols(column, n) = actions_per_step[t];
    out.rewards.segment(column, n) = rewards_per_step[t];
    out.next_states.middleCols(column, n) = next_per_step[t];
    out.dones.segment(column, n) = dones_per_step[t];
    column += n;
  }
  return out;
}

}  // namespace rl
