#pragma once
// The replay buffer of off-policy agents: a ring of transitions (o, a, r, o', done) sampled
// uniformly with replacement.
//
// Termination versus truncation: `done` is the env's termination only. A transition cut by the
// TimeLimit (or by the Dyna driver leaving the model's data region) is stored with done = 0, so
// that the critic target bootstraps from o' (Pardo et al. 2018, "Time Limits in Reinforcement
// Learning"): the episode ended for a reason outside the MDP, the value of o' is not zero.

#include <Eigen/Core>
#include <iosfwd>
#include <random>

#include "rl/mlp.hpp"

namespace rl {

/// A sampled minibatch: one transition per column.
struct Batch {
  MatrixF observations;       // obs_dim × B
  MatrixF actions;            // action_dim × B
  VectorF rewards;            // B
  MatrixF next_observations;  // obs_dim × B
  VectorF dones;              // B: 1 if the transition terminated the episode, else 0
  int size() const { return static_cast<int>(rewards.size()); }
};

class ReplayBuffer {
 public:
  ReplayBuffer() = default;
  /// Throws std::invalid_argument unless capacity, obs_dim and action_dim are >= 1.
  ReplayBuffer(long capacity, int obs_dim, int action_dim);

  /// Stores one transition (overwriting the oldest when full). `terminated` becomes done = 1;
  /// `truncated` alone leaves done = 0 (bootstrap). Observations and actions are given in double
  /// and stored as float.
  void Add(const Eigen::Ref<const Eigen::VectorXd>& observation,
           const Eigen::Ref<const Eigen::VectorXd>& action, double reward,
           const Eigen::Ref<const Eigen::VectorXd>& next_observation, bool terminated,
           bool truncated);

  /// Stores transitions given one per column, already in float (MBPO's model rollouts): the same
  /// as Add for each column in order, with dones[j] != 0 as terminated, without converting
  /// through double. Throws std::invalid_argument on mismatched sizes.
  void AddColumns(const MatrixF& observations, const MatrixF& actions, const VectorF& rewards,
                  const MatrixF& next_observations, const VectorF& dones);

  /// Draws `batch_size` indices uniformly from the stored transitions, with replacement, and
  /// fills `batch`. Throws std::logic_error when the buffer is empty.
  void Sample(int batch_size, std::mt19937_64& rng, Batch& batch) const;

  /// Changes the capacity, keeping the newest min(size(), capacity) transitions (oldest first
  /// afterwards): MBPO's model buffer grows and shrinks with the rollout length. Throws
  /// std::invalid_argument for capacity < 1.
  void Resize(long capacity);

  /// The stored transitions: columns (entries) 0..size()−1 of each, in slot order (not time
  /// order once the ring has wrapped).
  Eigen::Ref<const MatrixF> observations() const { return observations_.leftCols(size_); }
  Eigen::Ref<const MatrixF> actions() const { return actions_.leftCols(size_); }
  Eigen::Ref<const MatrixF> next_observations() const {
    return next_observations_.leftCols(size_);
  }
  Eigen::Ref<const VectorF> rewards() const { return rewards_.head(size_); }

  long size() const { return size_; }
  long capacity() const { return capacity_; }
  int obs_dim() const { return static_cast<int>(observations_.rows()); }
  int action_dim() const { return static_cast<int>(actions_.rows()); }
  /// The stored done flag of transition `index` (0 = oldest still stored is not guaranteed once
  /// the ring wraps: `index` is the slot).
  float done(long index) const { return dones_[index]; }
  float reward(long index) const { return rewards_[index]; }

  void Write(std::ostream& out) const;
  void Read(std::istream& in);

 private:
  // The slot the next transition goes to (storage grown if needed); advances the ring.
  long TakeSlot();
  long capacity_ = 0;
  long size_ = 0;
  long next_ = 0;
  MatrixF observations_, actions_, next_observations_;
  VectorF rewards_, dones_;
};

}  // namespace rl
