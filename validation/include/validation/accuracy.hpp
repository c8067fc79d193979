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
  Eigen::VectorXd state_range;     // n, units of the states
  Eigen::VectorXd one_step_error;  // n, fraction of range
  /// multi_step_error(h − 1, i): state i, h steps ahead from a measured state, with the measured
  /// controls and the env's state limits applied to every predicted state. H × n.
  Eigen::MatrixXd multi_step_error;
  /// The first horizon whose worst state error exceeds horizon_error, or nullopt when it never
  /// does up to the longest horizon evaluated (multi_step_error.rows()).
  std::optional<int> valid_horizon;
  int test_rollouts = 0;
  long test_transitions = 0;  // scored transitions
  /// Transitions not scored: each test rollout is cut at its first state on a clip or wall,
  /// where the model is not valid (and MuJoCo's soft joint limits are only approximated).
  long transitions_at_limits = 0;
};

/// The part of state space a fit saw.
struct Coverage {
  Eigen::VectorXd low, high;  // n: the range of each state in the fitting samples
  double control_low = 0.0, control_high = 0.0;
  long samples = 0;   // transitions used by the fit
  long excluded = 0;  // transitions dropped because they reached a clip or wall
  /// Steps of the fitting rollout after the env terminated, stepped with the true dynamics
  /// (Gymnasium lets a loop step on after `terminated`; the paper's R = 30 CartPole rollout
  /// outlives the pole's fall under alternating pushes).
  int after_termination = 0;
};

/// A model checked against the truth and against fresh rollouts.
struct ModelCheck {
  int num_parameters = 0;                    // P: library size × number of states
  int num_nonzero = 0;                       // P'
  std::vector<CoefficientRow> coefficients;  // true or recovered non-zero terms
  std::optional<double> max_coefficient_error;
  int terms_found = 0, terms_spurious = 0, terms_missed = 0;  // support against the truth
  PredictionSummary prediction;
  GateResult gate;
  /// CheckModel: the steps it took on the real env, every one of them: the test rollouts' (the
  /// scored prediction.test_transitions and the transitions_at_limits after a clip or wall) and,
  /// when the prediction gate needs the survival horizon (envs without an exact model and
  /// ValidationOptions::min_horizon 0), the 20 random episodes that measure it. 0 elsewhere.
  long real_steps = 0;
  long survival_steps = 0;  // of which the survival horizon's episodes
};

/// One way of fitting the rollout.
struct RecipeResult {
  std::string name;             // "paper" (the literal recipe) or "best-subset"
  std::string description;      // what it does, in words
  bool rank_deficient = false;  // the library is rank-deficient on the data
  int rank = 0;                 // numerical rank of the library on the data
  std::vector<std::string> warnings;
  std::string exploration;  // the policy of its fitting rollout
  Coverage coverage;        // what its fitting rollout covered
  std::optional<sysid::SparseModel> model;
  ModelCheck check;
};

/// The protocol's settings below come from envs::Protocol(env_id) (envs/protocol.hpp), the table
/// that `sindy train` and `sindy sweep` read too.
struct EnvValidation {
  std::string env_id;
  std::string library_spec;  // "paper:pendulum", ...: EnvProtocol::library_spec
  std::string policy;        // the fitting rollout's exploration: validation_exploration
  int rollout_steps = 0;     // R: EnvProtocol::rollout_steps (train reads the same)
  int paper_parameters = 0;  // Table 1's P and P'
  int paper_nonzero = 0;
  double fit_threshold = 0.0;  // the literal recipe's STLSQ threshold: EnvProtocol::fit_threshold
  int min_horizon = 0;  // the prediction gate used (approximate envs)
  /// The literal recipe (STLSQ, threshold 0.0009, ridge 0.05, the paper's library, exploration
  /// and R, on every smooth transition, stepping on after a termination as a Gymnasium loop can)
  /// and the recipe the gate judges: best-subset selection (sysid/selection.hpp) on the same
  /// rollout; for the cart-pole envs, whose open-loop pushes end the episode before R steps, on an
  /// R-step rollout of the "balance" exploration (noisy PD pushes toward the pole's lean) instead.
  RecipeResult paper;
  RecipeResult gated;
  bool passed() const { return gated.check.gate.passed; }
};

/// The Gymnasium ids that ValidateEnv accepts (the four envs), in the paper's order.
const std::vector<std::string>& ValidatedEnvIds();

/// Runs the protocol for one env (id or alias; envs::Protocol): one real rollout of R steps with
/// the paper's exploration, both recipes, and the checks. Throws std::invalid_argument for an unknown env or
/// invalid options. Runs in well under a second per env.
EnvValidation ValidateEnv(std::string_view env, const ValidationOptions& options = {});

/// The recipe ablation (`sindy validate --ablation`). ValidateEnv's two recipes differ for the
/// cart-poles in two things at once, the exploration of the fitting rollout and the fitter; the
/// ablation crosses them, so that each one's effect is seen alone:
///   exploration ∈ {paper's, project's[, training's]} × fitter ∈ {STLSQ, best-subset},
/// every cell on the same seeds, the same fresh test rollouts and the same gate.
///  - The paper's exploration: EnvProtocol::validation_exploration, R steps, stepped on after a
///    termination (ValidateEnv's literal recipe's rollout).
///  - The project's exploration: the gated recipe's rollout of ValidateEnv. For the cart-poles it
///    is the fallback "balance" (noisy pushes toward the pole's lean) on each seed whose paper's
///    rollout terminates before R steps, and the paper's rollout on the others; for Pendulum and
///    MountainCar it is always the paper's rollout, so the two exploration rows are the same data
///    and only the fitter varies.
///  - The training's exploration (only for envs whose EnvProtocol::training_exploration differs
///    from validation_exploration: MountainCar's correlated pushes, the cart-poles' balance): a
///    rollout of the RL trainer's exploration kind on every seed, R steps, as the data `sindy
///    train` fits (its own random stream; the same kind of data, not the same rollout).
///  - STLSQ: the literal recipe's fit (EnvProtocol::fit_threshold, fit_ridge, the whole library);
///    best-subset: the gated recipe's (EnvProtocol::subset_max_terms, subset_threshold,
///    subset_rank_tolerance).
///  - The gate: CheckModel's, as ValidateEnv applies it to the gated recipe (coefficients within
///    ValidationOptions::coefficient_tolerance and the exact support where the truth exists,
///    the valid horizon ≥ the survival horizon elsewhere, and a one-step error ≤ horizon_error).
enum class AblationExploration { kPaper, kProject, kTraining };
const char* ToString(AblationExploration exploration);  // "paper", "project", "training"
enum class AblationFitter { kStlsq, kBestSubset };
const char* ToString(AblationFitter fitter);  // "STLSQ", "best-subset"

/// One seed of one cell of the ablation.
struct AblationSeed {
  std::uint64_t seed = 0;
  std::string policy;  // the exploration policy of this seed's fitting rollout
  bool passed = false;  // the gate
  int num_nonzero = 0;  // P'
  std::optional<double> max_coefficient_error;  // where the env has an exact model
  /// The valid horizon (PredictionSummary::valid_horizon) [steps], or nullopt when the error
  /// never passed horizon_error up to horizons_evaluated (the longest test rollout).
  std::optional<int> valid_horizon;
  int horizons_evaluated = 0;
};

/// One cell of the ablation over seeds s_0 … s_{N−1}. The medians are lower medians: the
/// ⌈N/2⌉-th smallest of the N per-seed values, so that each is one seed's value (for odd N, the
/// median). Horizons are ordered by h_s = valid_horizon, or horizons_evaluated + 1 for a seed whose
/// error never passed (its horizon is at least that), as the gate orders them.
struct AblationRow {
  std::string env_id;
  AblationExploration exploration = AblationExploration::kPaper;
  AblationFitter fitter = AblationFitter::kStlsq;
  /// The exploration policy of the seeds' rollouts: one name ("balance") when every seed ran
  /// the same, else each with its count, in order of first use ("balance on 1 seed, alternating
  /// on 4 seeds": CartPole's paper's rollout outlives R steps on some seeds, and then the gated
  /// recipe keeps it). AblationSeed::policy says which seed ran which.
  std::string policy;
  /// The project's exploration ran the paper's rollout on every seed (Pendulum, MountainCar);
  /// always false on a training row.
  bool same_as_paper = false;
  std::vector<AblationSeed> seeds;
  int passed = 0;  // seeds that pass the gate
  int median_nonzero = 0;  // of P'
  std::optional<double> median_max_coefficient_error;  // where the env has an exact model
  /// The median valid horizon [steps]; when median_never_passed, the median seed's error never
  /// passed and the number is its horizons_evaluated (the horizon is longer).
  int median_horizon = 0;
  bool median_never_passed = false;
  /// The shortest valid horizon over the seeds (min of h_s) [steps], with the same convention.
  int min_horizon = 0;
  bool min_never_passed = false;
};

/// The cells of the ablation for one env (id or alias), in the order (paper's, STLSQ),
/// (paper's, best-subset), (project's, STLSQ), (project's, best-subset), then (training's, STLSQ),
/// (training's, best-subset) where the env's training exploration differs, over the seeds
/// options.seed … options.seed + seeds − 1 (each with its own fitting and test rollouts, as
/// ValidateEnv with that seed). The cells (paper's, STLSQ) and (project's, best-subset) of a seed
/// are ValidateEnv's literal and gated recipes. Throws std::invalid_argument for an unknown env,
/// seeds < 1 or invalid options. Takes about twice ValidateEnv's time per seed: measured, 5
/// seeds of the cart-poles ≈ 4 s each, of Pendulum and MountainCar < 1 s.
std::vector<AblationRow> RecipeAblation(std::string_view env, int seeds = 5,
                                        const ValidationOptions& options = {});

/// The JSON object of `sindy validate --ablation --json` (docs/CLI.md): "seeds" (those of the
/// first row) and "rows", one per AblationRow with its per-seed outcomes; undefined numbers are
/// null.
std::string RecipeAblationJson(const std::vector<AblationRow>& rows);

/// The JSON object of `sindy validate --json` (docs/CLI.md) for these envs' results: "passed"
/// (every gate), "seed", and "envs": {id: the gated recipe's check, coverage, Table 1's P and P',
/// and "literal_recipe"}. Undefined numbers are null.
std::string ValidationReportJson(const std::vector<EnvValidation>& results, std::uint64_t seed);

/// Checks a given discrete model of `env` against fresh real rollouts and, where the env has an
/// exact model, the true coefficients (tolerance and support); the result counts the real steps
/// taken (ModelCheck::real_steps). The survival horizon is measured only where the gate uses it. The model's states must be the
/// env's internal states and its single control the env's nominal control. Throws
/// std::invalid_argument for a model whose names do not match the env, or a continuous model.
ModelCheck CheckModel(const sysid::SparseModel& model, std::string_view env,
                      const ValidationOptions& options = {});

}  // namespace validation

namespace validation {

/// One row of the noise-robustness table: a system, a fitting recipe and derivative method (or the
/// weak form), and a measurement-noise level, with the coefficient errors and the support
/// recovered.
struct NoiseRow {
  std::string system;      // "Pendulum-v1 (discrete, R = 20)", "Lorenz (continuous)", ...
  std::string recipe;      // "paper" (STLSQ) or "best-subset"
  /// "none" for discrete fits; else sysid::ToString(DerivativeOptions) ("auto" with what it chose
  /// in parentheses), or "weak form".
  std::string derivative;
  double noise = 0.0;      // σ as a fraction of each state's standard deviation
  /// max |Ξ − Ξ*| over every entry, and the relative Frobenius norm ‖Ξ − Ξ*‖_F / ‖Ξ*‖_F.
  double max_error = 0.0;
  double relative_error = 0.0;
  /// max over the true terms of |ξ − ξ*|/|ξ*| (1 for a term that was dropped).
  double worst_relative = 0.0;
  int found = 0, spurious = 0, missed = 0;  // against the true support
  bool failed = false;  // the fit threw (e.g. too few samples); the message is in `note`
  std::string note;
};

/// The noise-robustness study for the README: Gaussian measurement noise of σ = level · std(x_i)
/// (levels 0, 0.001, 0.01, 0.05, 0.1, 0.2) added to every measured state, then
///  - Pendulum-v1, discrete, the paper's library: the R = 20 rollout of ValidateEnv and a
///    200-step one; recipes paper and best-subset (threshold 0.0009). The transitions that reach
///    the velocity clip are dropped as a user would find them, on the measured states: those
///    whose measured state lies within 3σ̂ of a bound (σ̂ from sysid::EstimateNoiseLevel on the
///    measured rollout).
///  - Lorenz (σ = 10, ρ = 28, β = 8/3), continuous, poly:2, two trajectories from (−8, 7, 27) and
///    (2, −3, 15), 0 ≤ t ≤ 10 sampled every 0.002 (RK4, step 2.5e-4); derivative methods fd2,
///    fd4, savgol:9:3, savgol:25:3, auto, and the weak form (sysid/weak.hpp, its defaults);
///    recipes paper (STLSQ threshold 0.1, ridge 0.05) and best-subset (threshold 0.1).
/// Every noise draw comes from `seed`. Takes about a minute.
std::vector<NoiseRow> NoiseRobustness(std::uint64_t seed = 0);

/// The spread over noise draws: per system, method, recipe and level, the rows of NoiseRobustness
/// for `seeds` draws summarised.
struct NoiseSummaryRow {
  std::string system, method, recipe;
  double noise = 0.0;
  int draws = 0;
  int support_right = 0;  // draws with every true term and no other
  double worst_relative_median = 0.0, worst_relative_max = 0.0;
  double relative_error_median = 0.0, relative_error_max = 0.0;
};

/// Lorenz (as in NoiseRobustness) and the forced oscillator x' = v, v' = −4x − 0.5v + 2u (u held
/// for 0.25 s at seeded uniform levels in [−1, 1], two 20 s episodes sampled every 0.01 s),
/// noise levels 0.01, 0.05, 0.1, 0.2, draws 0..seeds−1; the strong form with the automatic
/// differentiator and the weak form; recipes "STLSQ 0.1" (threshold 0.1), "STLSQ 0.5 + 3 SE"
/// (threshold 0.5 and the noise-relative threshold of 3 standard errors, Lorenz) or "STLSQ 0.1 +
/// 3 SE" (oscillator), and best-subset (threshold 0.1).
std::vector<NoiseSummaryRow> NoiseSeedStudy(int seeds = 5);

}  // namespace validation
