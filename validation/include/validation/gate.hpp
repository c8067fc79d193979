#pragma once
// The validation gate of Dyna-SINDy training (`sindy train --gate validation`): the checks of
// `sindy validate` (validation::CheckModel) on a model learned during training, as a verdict with
// a readable reason. rl cannot depend on validation; callers wrap this in an rl::ModelGate.

#include <cstdint>
#include <string>
#include <string_view>

#include "sysid/model.hpp"

namespace validation {

struct GateVerdict {
  bool accepted = false;
  /// "accepted by the validation gate ...: largest coefficient error ..." or "rejected ...: "
  /// followed by every reason.
  std::string reason;
};

/// Checks `model` for the env `env_id`: coefficients and support against the env's true model
/// where it has one, and the multi-step prediction of fresh real rollouts seeded by `seed` (real
/// steps that validate and train nothing). A model the checks cannot evaluate is rejected with
/// the reason, never thrown.
GateVerdict TrainingGate(const sysid::SparseModel& model, std::string_view env_id,
                         std::uint64_t seed);

}  // namespace validation
