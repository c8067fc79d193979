#pragma once
// The validation gate (`sindy validate`): the paper's identification protocol (Arora, da Silva &
// Moss 2022, Section 4 and Table 1) reproduced per env, and the checks a learned model must pass
// before an RL driver may train on it:
//  - exactly representable envs (Pendulum, MountainCar): every coefficient within
//    coefficient_tolerance of the true discrete model (envs::Task::TrueModel) and the exact
//    support (no spurious, no missed term);
//  - every env: prediction of fresh real rollouts (other seeds and policies); for the approximate
//    envs (CartPole, InvertedPendulum) the multi-step horizon at which the error passes
//    horizon_error of the state's range must reach the env's survival horizon (see
//    ValidationOptions::min_horizon).

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sysid/model.hpp"

namespace validation {

struct ValidationOptions {
  /// Seed of the fitting rollout (reset and exploration policy). The test rollouts use the seeds
  /// seed + 1000 + i, so they never share a reset with the fitting data.
  std::uint64_t seed = 0;
  /// Fresh real rollouts per test policy (random, alternating, sine); ≥ 1.
  int test_rollouts_per_policy = 2;
  /// The longest test rollout [steps]; 0 means the env's max_episode_steps. ≥ 0.
  int max_test_steps = 0;
  /// Gate on coefficients: |recovered − true| ≤ this for every term. The paper's claim is
  /// "to 4 decimal places", i.e. rounding error below 5e-5. > 0.
  double coefficient_tolerance = 5e-5;
  /// The prediction error, as a fraction of each state's range in the test rollouts, that defines
  /// the valid horizon (the first horizon at which some state's RMS error exceeds it). (0, 1).
  double horizon_error = 0.05;
  /// Gate on prediction for the approximate envs: the valid horizon must be ≥ this [steps]. 0
  /// (default) uses the env's survival horizon: the median number of steps a uniformly random
  /// policy survives on the real env from its reset distribution (computed from 20 seeded
  /// episodes). A policy learns which actions lead to failure from model episodes of that length,
  /// so the model must stay accurate at least that long. ≥ 0.
  int min_horizon = 0;
  /// Throws std::invalid_argument naming the first field that is out of range.
  void Validate() const;
};

/// A pass/fail decision with the reasons for a failure (empty when passed).
struct GateResult {
  bool passed = false;
  std::vector<std::string> reasons;
};

/// One coefficient of the comparison table: true and recovered coefficient of `term` in the
/// equation of `state` (x[k+1]). truth is empty when the env has no exact model.
struct CoefficientRow {
  std::string state;
  std::string term;
  std::optional<double> truth;
  double recovered = 0.0;
};

/// How the prediction of fresh real rollouts goes. Errors are RMS over every test rollout and
/// start sample, divided by the state's range (max − min over the test rollouts).
struct PredictionSummary {
  std::vector<std::string> state_names;
  Eigen::VectorXd state_range;             // n, units of the states
  Eigen::VectorXd one_step_error;          // n, fraction of range
  /// multi_step_error(h − 1, i): state i, h steps ahead from a measured state, with the measured
  /// controls and the env's state limits applied to every predicted state. H × n.
  Eigen::MatrixXd multi_step_error;
  /// The first horizon whose worst state error exceeds horizon_error, or nullopt when it never
  /// does up to the longest horizon evaluated (multi_step_error.rows()).
  std::optional<int> valid_horizon;
  int test_rollouts = 0;
  long test_transitions = 0;
};

/// The part of state space a fit saw.
struct Coverage {
  Eigen::VectorXd low, high;       // n: the range of each state in the fitting samples
  double control_low = 0.0, control_high = 0.0;
  long samples = 0;                // transitions used by the fit
  long excluded = 0;               // transitions dropped because they reached a clip or wall
};

/// A model checked against the truth and against fresh rollouts.
struct ModelCheck {
  int num_parameters = 0;          // P: library size × number of states
  int num_nonzero = 0;             // P'
  std::vector<CoefficientRow> coefficients;  // true or recovered non-zero terms
  std::optional<double> max_coefficient_error;
  int terms_found = 0, terms_spurious = 0, terms_missed = 0;  // support against the truth
  PredictionSummary prediction;
  GateResult gate;
};

/// One way of fitting the rollout.
struct RecipeResult {
  std::string name;         // "paper" (the literal recipe) or "best-subset"
  std::string description;  // what it does, in words
  bool rank_deficient = false;  // the library is rank-deficient on the data
  int rank = 0;                 // numerical rank of the library on the data
  std::vector<std::string> warnings;
  std::optional<sysid::SparseModel> model;
  ModelCheck check;
};

struct EnvValidation {
  std::string env_id;
  std::string library_spec;       // "paper:pendulum", ...
  std::string policy;             // the exploration policy of the fitting rollout
  int rollout_steps = 0;          // R
  int paper_parameters = 0;       // Table 1's P and P'
  int paper_nonzero = 0;
  int min_horizon = 0;            // the prediction gate used (approximate envs)
  Coverage coverage;
  /// The literal recipe (STLSQ, threshold 0.0009, ridge 0.05, the paper's library and R) and the
  /// recipe the gate judges (best-subset selection for the exactly representable envs, the
  /// literal recipe for the approximate ones).
  RecipeResult paper;
  RecipeResult gated;
  bool passed() const { return gated.check.gate.passed; }
};

/// The Gymnasium ids that ValidateEnv accepts (the four envs), in the paper's order.
const std::vector<std::string>& ValidatedEnvIds();

/// Runs the protocol for one env (id or alias): one real rollout of R steps with the paper's
/// exploration, both recipes, and the checks. Throws std::invalid_argument for an unknown env or
/// invalid options. Runs in well under a second per env.
EnvValidation ValidateEnv(std::string_view env, const ValidationOptions& options = {});

/// Checks a given discrete model of `env` against fresh real rollouts and, where the env has an
/// exact model, the true coefficients (tolerance and support). The model's states must be the
/// env's internal states and its single control the env's nominal control. Throws
/// std::invalid_argument for a model whose names do not match the env, or a continuous model.
ModelCheck CheckModel(const sysid::SparseModel& model, std::string_view env,
                      const ValidationOptions& options = {});

}  // namespace validation
