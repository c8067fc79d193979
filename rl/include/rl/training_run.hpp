#pragma once
// A training run on disk, as `sindy train` and Python's `sindy.train` drive it: the run's
// configuration (what the user set, and what the unset options resolved to for the env), the
// training with checkpoints, and the results directory:
//   config.json          the configuration, with "resolved" per-env defaults; --resume reads it
//   checkpoint.bin       the whole trainer state (rl::Trainer::WriteCheckpoint), at most
//                        checkpoint_seconds of work old
//   learning_curve.csv   real_steps, model_steps, return_mean, return_std, wall_seconds
//   learning_curve.gp    its gnuplot script (+ learning_curve.png when gnuplot is installed)
//   summary.json         the keys of docs/CLI.md ("real_steps_to_threshold",
//                        "real_steps_to_stay_solved", "final_return_mean", ...)
//   model.json, model_validation.txt   dyna-sindy: the SINDy model and its gate's report
// A run resumed from its checkpoint ends with the same result as an uninterrupted one.

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "envs/env.hpp"
#include "rl/dyna.hpp"

namespace rl {

/// A RunConfig setting that a hyperparameter preset (RunConfig::hyperparameters) sets itself,
/// named as the command line and the Python module name it.
struct PresetSetting {
  const char* option;   // "--lr"
  const char* keyword;  // "learning_rate"
};
/// The settings `--hyperparameters rl-zoo` replaces, which the front ends refuse next to it
/// (giving one is a contradiction, not an override).
const std::vector<PresetSetting>& RlZooPresetSettings();
/// The error for setting `name` given together with the rl-zoo preset.
std::string RlZooPresetConflict(const std::string& name);

/// What a user sets for a run. Unset optionals take the per-env defaults (EnvTrainOptions); the
/// others' defaults are those of `sindy train` (docs/CLI.md).
struct RunConfig {
  std::string env;                 // Gymnasium id or alias
  std::string agent = "dyna-sindy";  // "dyna-sindy", "sac" or "mbpo"
  std::uint64_t seed = 0;
  /// "default" (this table's and `sindy train`'s defaults) or "rl-zoo": sac with the
  /// rl-baselines3-zoo's tuned settings for the env (rl::RlZooSacOptions; Pendulum-v1 and
  /// MountainCarContinuous-v0), which then replace the network, batch, learning-rate, τ, γ,
  /// buffer, entropy, update and warm-up options (the caller refuses those next to it).
  std::string hyperparameters = "default";
  /// Training steps: real (sac, mbpo) or real + model (dyna-sindy). Unset: the protocol's run
  /// length for the env and agent (EnvTrainOptions; the zoo's n_timesteps with rl-zoo).
  std::optional<long> steps;
  long eval_interval = 1000;
  int eval_episodes = 10;
  std::optional<long> learning_starts;
  /// Unset: the agent's per-env default (1; MBPO's G, 20, and 10 on InvertedPendulum-v4).
  std::optional<int> updates_per_step;
  long buffer_size = 1000000;
  std::vector<int> hidden = {256, 256};
  int batch_size = 256;
  double learning_rate = 3e-4;
  std::optional<double> gamma;
  double tau = 0.005;
  std::optional<double> target_entropy;
  /// Set for runs from before CartPole's target-entropy default: unset then meant the agent's
  /// own default (SacOptions), which such a run keeps.
  bool agent_target_entropy = false;
  /// Unset: the env's protocol's (envs::EnvProtocol::comparison_threshold; Pendulum-v1 −200).
  std::optional<double> return_threshold;
  // Dyna-SINDy.
  int exploration_rollouts = 1;
  std::optional<int> exploration_steps;
  int model_episodes = 0;
  int max_real_episodes = -1;
  bool real_when_solved = false;
  bool refit = false;
  std::optional<double> region_margin;
  std::optional<std::string> exploration;
  std::optional<double> warmup_correlation;
  std::optional<double> policy_noise_correlation;
  std::optional<std::string> library;
  double threshold = 0.0009;
  /// The gate on the SINDy model: "validation" (the checks of `sindy validate`, supplied by the
  /// caller as TrainingRun's validation_gate), "free-run" (FreeRunGate with gate_min_fit) or
  /// "none".
  std::string gate = "validation";
  /// The SINDy fit: "best-subset" or "stlsq" (the paper's literal recipe).
  std::string fit = "best-subset";
  double gate_min_fit = 90.0;
  bool force_unvalidated = false;
  /// MBPO: start observations per rollout round (unset: MbpoOptions' 100,000).
  std::optional<long> model_rollouts;
  /// Wall seconds between checkpoints (> 0).
  double checkpoint_seconds = 60.0;
};

/// "dyna-sindy", "sac" or "mbpo"; throws std::invalid_argument "--agent 'x': expected
/// dyna-sindy, sac or mbpo".
AgentKind ParseAgentKind(std::string_view text);

/// The JSON object of config.json (without "resolved" and "command").
std::string RunConfigJson(const RunConfig& config);
/// Reads config.json's text. Unset options take what they resolved to when the run started (its
/// "resolved" block), so a newer binary with other per-env defaults continues a run unchanged;
/// keys added after a run was written take the values that run used. Throws std::runtime_error
/// naming `source` and the key for a missing or mistyped key.
RunConfig ParseRunConfig(std::string_view json_text, const std::string& source);

/// The trainer's options: the per-env defaults (EnvTrainOptions) overridden by what `config`
/// sets. Throws std::invalid_argument naming the option at fault (an unknown agent, gate or fit,
/// out-of-range values, an exploration policy the env cannot use, a library that does not parse
/// over the env's variables).
TrainOptions ResolveOptions(const RunConfig& config, const envs::EnvSpec& spec);

/// The summary of a finished (or stopped) run: summary.json's content.
struct RunSummary {
  std::string env;
  std::string agent;
  std::uint64_t seed = 0;
  /// RunConfig::hyperparameters ("default" or "rl-zoo").
  std::string hyperparameters = "default";
  std::optional<double> threshold;
  std::optional<long> real_steps_to_threshold;
  /// The real steps of the evaluation from which the mean return stays at or above the threshold
  /// to the end of the run (rl/metrics.hpp); none when the last evaluation is below it.
  std::optional<long> real_steps_to_stay_solved;
  std::optional<double> final_return_mean;
  std::optional<double> final_return_std;
  /// Every real step, the gate's included (Trainer::real_steps).
  long real_steps = 0;
  /// dyna-sindy: the gate's name (RunConfig::gate: "validation", "free-run", "none") and the real
  /// steps it took (included in real_steps and in the curve's); none and 0 for sac.
  std::optional<std::string> gate;
  long gate_real_steps = 0;
  long model_steps = 0;
  /// The compute: gradient updates of the agent (Trainer::updates), and for mbpo the ensemble's
  /// trainings, their epochs, its parameters and the elites' last holdout MSE (0 otherwise).
  long updates = 0;
  long model_trainings = 0;
  long model_epochs = 0;
  long model_parameters = 0;
  double model_holdout_mse = 0.0;
  double wall_seconds = 0.0;
  TrainStatus status = TrainStatus::kFinished;
  int evaluation_episodes = 0;
  long model_episodes = 0;
  long cut_model_episodes = 0;
  bool model_forced = false;
  double final_alpha = 0.0;
  double target_entropy = 0.0;
  std::vector<CurvePoint> curve;
  /// Dyna-SINDy: the gate's verdict on the model (empty for sac).
  std::string gate_reason;
};
std::string RunSummaryJson(const RunSummary& summary);

/// Makes the gate of config.gate "validation" for an env and a run seed: the validation library's
/// (validation::TrainingGate), which rl cannot depend on, supplied by the caller.
using ValidationGateFactory =
    std::function<ModelGate(const envs::EnvSpec& spec, std::uint64_t seed)>;

class TrainingRun {
 public:
  /// A new run in `dir` (created when missing; refused when it holds a run already: "DIR: holds
  /// a training run already; continue it with resume"). config.json is written at once. `command`
  /// is recorded in config.json and in the model's provenance. `validation_gate` makes the gate
  /// used when config.gate is "validation"; empty then is an error (std::invalid_argument).
  static TrainingRun Start(const std::filesystem::path& dir, const RunConfig& config,
                           ValidationGateFactory validation_gate = {}, std::string command = {});
  /// Continues the run in `dir` from its config.json and checkpoint (a run killed before its first
  /// checkpoint starts again from the beginning: `resumed_from_checkpoint()` is false). A
  /// corrupted checkpoint is refused (std::runtime_error).
  static TrainingRun Resume(const std::filesystem::path& dir,
                            ValidationGateFactory validation_gate = {}, std::string command = {});

  TrainingRun(TrainingRun&&) noexcept;
  TrainingRun& operator=(TrainingRun&&) noexcept;
  ~TrainingRun();

  /// Trains until the budget is spent, the gate refuses the model, or `should_stop` is set
  /// (checked between episodes; a stopped run returns kStopped). Writes a checkpoint every
  /// config.checkpoint_seconds and at the end, then the results. `progress` is called after every
  /// episode.
  TrainStatus Run(const std::atomic<bool>* should_stop = nullptr,
                  const std::function<void(const Progress&)>& progress = {});

  const RunConfig& config() const;
  const TrainOptions& options() const;
  const envs::EnvSpec& spec() const;
  const std::filesystem::path& dir() const;
  const Trainer& trainer() const;
  /// The trainer, e.g. for its agent to act as the trained policy.
  Trainer& trainer();
  bool resumed_from_checkpoint() const;
  /// The latest verdict of the gate (empty before the fit).
  const std::string& gate_reason() const;
  RunSummary Summary(TrainStatus status) const;

  /// The run's state (opaque: env, options, trainer, gate).
  struct State;

 private:
  explicit TrainingRun(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace rl
