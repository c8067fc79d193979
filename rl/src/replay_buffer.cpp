#include "rl/replay_buffer.hpp"

#include <algorithm>
#include <cassert>
#include <stdexcept>
#include <string>

namespace rl {

ReplayBuffer::ReplayBuffer(long capacity, int obs_dim, int action_dim) : capacity_(capacity) {
  if (capacity < 1 || obs_dim < 1 || action_dim < 1) {
    throw std::invalid_argument("ReplayBuffer: capacity " + std::to_string(capacity) +
                                ", obs_dim " + std::to_string(obs_dim) + ", action_dim " +
                                std::to_string(action_dim) + "; each must be >= 1");
  }
  // Storage grows with the data (a 10⁶ capacity need not be allocated for a 10⁴-step run).
  observations_.resize(obs_dim, 0);
  actions_.resize(action_dim, 0);
  next_observations_.resize(obs_dim, 0);
}

void ReplayBuffer::Add(const Eigen::Ref<const Eigen::VectorXd>& observation,
                       const Eigen::Ref<const Eigen::VectorXd>& action, double reward,
                       const Eigen::Ref<const Eigen::VectorXd>& next_observation, bool terminated,
                       bool truncated) {
  assert(observation.size() == obs_dim() && next_observation.size() == obs_dim());
  assert(action.size() == action_dim());
  (void)truncated;  // truncation is not termination: the target bootstraps (see the header)
  const long slot = TakeSlot();
  observations_.col(slot) = observation.cast<float>();
  actions_.col(slot) = action.cast<float>();
  next_observations_.col(slot) = next_observation.cast<float>();
  rewards_[slot] = static_cast<float>(reward);
  dones_[slot] = terminated ? 1.0f : 0.0f;
}

void ReplayBuffer::AddColumns(const MatrixF& observations, const MatrixF& actions,
                              const VectorF& rewards, const MatrixF& next_observations,
                              const VectorF& dones) {
  const long count = rewards.size();
  if (observations.rows() != obs_dim() || next_observations.rows() != obs_dim() ||
      actions.rows() != action_dim() || observations.cols() != count ||
      actions.cols() != count || next_observations.cols() != count || dones.size() != count) {
    throw std::invalid_argument("ReplayBuffer::AddColumns: mismatched sizes");
  }
  for (long j = 0; j < count; ++j) {
    const long slot = TakeSlot();
    observations_.col(slot) = observations.col(j);
    actions_.col(slot) = actions.col(j);
    next_observations_.col(slot) = next_observations.col(j);
    rewards_[slot] = rewards[j];
    dones_[slot] = dones[j] != 0.0f ? 1.0f : 0.0f;
  }
}

long ReplayBuffer::TakeSlot() {
  if (next_ >= observations_.cols()) {
    // Grow geometrically up to the capacity.
    const long grown = std::min(capacity_, std::max<long>(1024, 2 * observations_.cols()));
    observations_.conservativeResize(Eigen::NoChange, grown);
    actions_.conservativeResize(Eigen::NoChange, grown);
    next_observations_.conservativeResize(Eigen::NoChange, grown);
    rewards_.conservativeResize(grown);
    dones_.conservativeResize(grown);
  }
  const long slot = next_;
  next_ = (next_ + 1) % capacity_;
  size_ = std::min(size_ + 1, capacity_);
  return slot;
}

void ReplayBuffer::Sample(int batch_size, std::mt19937_64& rng, Batch& batch) const {
  if (size_ == 0) throw std::logic_error("ReplayBuffer::Sample: the buffer is empty");
  batch.observations.resize(obs_dim(), batch_size);
  batch.actions.resize(action_dim(), batch_size);
  batch.next_observations.resize(obs_dim(), batch_size);
  batch.rewards.resize(batch_size);
  batch.dones.resize(batch_size);
  std::uniform_int_distribution<long> pick(0, size_ - 1);
  for (int b = 0; b < batch_size; ++b) {
    const long i = pick(rng);
    batch.observations.col(b) = observations_.col(i);
    batch.actions.col(b) = actions_.col(i);
    batch.next_observations.col(b) = next_observations_.col(i);
    batch.rewards[b] = rewards_[i];
    batch.dones[b] = dones_[i];
  }
}

void ReplayBuffer::Resize(long capacity) {
  if (capacity < 1) {
    throw std::invalid_argument("ReplayBuffer::Resize: capacity " + std::to_string(capacity) +
                                "; must be >= 1");
  }
  const long kept = std::min(size_, capacity);
  // The oldest stored transition sits at next_ once the ring is full, at 0 before.
  const long oldest = size_ == capacity_ ? next_ : 0;
  const long first = oldest + (size_ - kept);  // skip the oldest size_ − kept
  MatrixF observations(obs_dim(), kept), actions(action_dim(), kept), next(obs_dim(), kept);
  VectorF rewards(kept), dones(kept);
  for (long j = 0; j < kept; ++j) {
    const long i = (first + j) % capacity_;
    observations.col(j) = observations_.col(i);
    actions.col(j) = actions_.col(i);
    next.col(j) = next_observations_.col(i);
    rewards[j] = rewards_[i];
    dones[j] = dones_[i];
  }
  observations_ = std::move(observations);
  actions_ = std::move(actions);
  next_observations_ = std::move(next);
  rewards_ = std::move(rewards);
  dones_ = std::move(dones);
  capacity_ = capacity;
  size_ = kept;
  next_ = kept % capacity_;
}

void ReplayBuffer::Write(std::ostream& out) const {
  WritePod(out, capacity_);
  WritePod(out, size_);
  WritePod(out, next_);
  const long stored = std::min<long>(observations_.cols(), std::max(size_, next_));
  WriteMatrix(out, observations_.leftCols(stored));
  WriteMatrix(out, actions_.leftCols(stored));
  WriteMatrix(out, next_observations_.leftCols(stored));
  WriteVector(out, rewards_.head(stored));
  WriteVector(out, dones_.head(stored));
}

void ReplayBuffer::Read(std::istream& in) {
  ReadPod(in, capacity_);
  ReadPod(in, size_);
  ReadPod(in, next_);
  ReadMatrix(in, observations_);
  ReadMatrix(in, actions_);
  ReadMatrix(in, next_observations_);
  ReadVector(in, rewards_);
  ReadVector(in, dones_);
  if (capacity_ < 1 || size_ < 0 || size_ > capacity_ || next_ < 0 || next_ >= capacity_ ||
      observations_.cols() < size_ || rewards_.size() != observations_.cols()) {
    throw std::runtime_error("checkpoint: inconsistent replay buffer");
  }
}

}  // namespace rl
