// sindy train --env ENV --agent dyna-sindy|sac|mbpo [--seed S] [--out DIR] [options]
// sindy train --resume DIR
//
// RL training with a learning curve against real-environment steps (docs/CLI.md).
// DIR receives config.json, learning_curve.csv, summary.json, learning_curve.gp (+ .png when
// gnuplot is installed), for dyna-sindy model.json and model_validation.txt, and checkpoint.bin.
// SIGINT/SIGTERM stop the run at the next episode boundary and write a checkpoint; --resume
// continues it to the same result as an uninterrupted run with the same seed.
// Dyna-SINDy trains only on a model its gate accepts (--gate validation by default: the checks of
// sindy validate, validation::CheckModel); a refusal exits 1 with the reason unless --force.
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <utility>
#include <vector>

#include "cli_common.hpp"
#include "sysid/library.hpp"
#include "envs/env.hpp"
#include "envs/policies.hpp"
#include "envs/protocol.hpp"
#include "rl/dyna.hpp"
#include "rl/mlp.hpp"
#include "sysid/csv.hpp"
#include "rl/training_run.hpp"
#include "validation/gate.hpp"

namespace app {

namespace {

// The run's configuration (rl::RunConfig, the options bound below) and what only the command
// line has.
struct TrainArgs {
  rl::RunConfig config;
  std::string out;
  std::string resume;
  long stop_after_episodes = 0;  // testing: behave as if interrupted after this many episodes
  bool json = false;
};

// The validation library's gate (the checks of `sindy validate`), seeded by the run's seed.
rl::ModelGate ValidationGate(const envs::EnvSpec& spec, std::uint64_t seed) {
  return [id = spec.id, seed](const sysid::SparseModel& model, const sysid::Trajectory&) {
    const validation::GateVerdict verdict = validation::TrainingGate(model, id, seed);
    return rl::GateDecision{verdict.accepted, verdict.reason, verdict.real_steps};
  };
}

std::atomic<bool> g_stop{false};
extern "C" void OnSignal(int) { g_stop.store(true); }

// Installs SIGINT/SIGTERM handlers for the lifetime of the object, then unblocks the two signals:
// `sindy sweep` starts its jobs with them blocked, so that one sent before the handlers exist
// waits (pending) instead of killing the job without a checkpoint.
class SignalGuard {
 public:
  SignalGuard() {
    struct sigaction action {};
    action.sa_handler = &OnSignal;
    sigemptyset(&action.sa_mask);
    sigaction(SIGINT, &action, &old_int_);
    sigaction(SIGTERM, &action, &old_term_);
    sigset_t signals;
    sigemptyset(&signals);
    sigaddset(&signals, SIGINT);
    sigaddset(&signals, SIGTERM);
    sigprocmask(SIG_UNBLOCK, &signals, nullptr);
  }
  ~SignalGuard() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }

 private:
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

std::string FormatSeconds(double seconds) {
  const long s = static_cast<long>(seconds + 0.5);
  std::ostringstream out;
  out << s / 3600 << ':' << (s / 60 % 60 < 10 ? "0" : "") << s / 60 % 60 << ':'
      << (s % 60 < 10 ? "0" : "") << s % 60;
  return out.str();
}

// The per-env defaults of an option in its help, from rl::EnvTrainOptions (which reads the
// protocol table, envs/protocol.hpp), so that the help cannot drift from the table:
// "default GENERIC; ENV VALUE, ..." naming the envs (and, where the agents differ, the agent)
// whose default differs from `generic`; with an empty `generic`, every env's.
std::string PerEnvDefaults(const std::string& generic,
                           const std::function<std::string(const rl::TrainOptions&)>& value,
                           bool dyna_only = false) {
  std::string list;
  for (const envs::EnvProtocol& protocol : envs::Protocols()) {
    const envs::EnvSpec& spec = envs::GetTask(protocol.env_id).spec();
    // The agents that can run on the env (mbpo needs Box actions), with their defaults.
    std::vector<std::pair<std::string, std::string>> agents = {
        {"dyna-sindy", value(rl::EnvTrainOptions(spec, rl::AgentKind::kDynaSindy))}};
    if (!dyna_only) {
      agents.emplace_back("sac", value(rl::EnvTrainOptions(spec, rl::AgentKind::kSac)));
      if (spec.action_space.type == envs::ActionType::kBox) {
        agents.emplace_back("mbpo", value(rl::EnvTrainOptions(spec, rl::AgentKind::kMbpo)));
      }
    }
    bool same = true;
    for (const auto& [agent, text] : agents) same = same && text == agents.front().second;
    std::string entry;
    if (same) {
      if (generic.empty() || agents.front().second != generic) {
        entry = protocol.env_id + " " + agents.front().second;
      }
    } else {
      for (const auto& [agent, text] : agents) {
        if (text == generic) continue;
        entry += (entry.empty() ? "" : ", ") + agent + " on " + protocol.env_id + " " + text;
      }
    }
    if (!entry.empty()) list += (list.empty() ? "" : ", ") + entry;
  }
  if (generic.empty()) return "default per env: " + list;
  return "default " + generic + (list.empty() ? "" : "; " + list);
}

std::string Shortest(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

// Opens the run (new, or resumed from --resume DIR), every bad option a usage error.
rl::TrainingRun OpenRun(const TrainArgs& args) {
  const std::string sindy_train = "sindy train: ";
  try {
    if (!args.resume.empty()) {
      return rl::TrainingRun::Resume(args.resume, &ValidationGate, CommandLine());
    }
    if (args.config.env.empty()) throw UsageError("--env is required (or --resume DIR)");
    const rl::RunConfig& c = args.config;
    const std::filesystem::path dir =
        args.out.empty()
            ? std::filesystem::path("train-" + c.env + "-" + c.agent + "-seed" +
                                    std::to_string(c.seed))
            : std::filesystem::path(args.out);
    return rl::TrainingRun::Start(dir, c, &ValidationGate, CommandLine());
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    if (what.rfind("--", 0) == 0 || what.find(": holds a training run") != std::string::npos) {
      throw UsageError(what);
    }
    throw UsageError(sindy_train + what +
                     " (--steps, --eval-*, --hidden, --batch-size, --lr, --gamma, --tau, "
                     "--exploration*, --warmup-correlation, --model-episodes, --region-margin, "
                     "--threshold)");
  }
}

// The progress line: live on a terminal, every 10 s otherwise.
class ProgressLine {
 public:
  ProgressLine(long total_steps, double start) : total_(total_steps), last_log_(start),
                                                 last_time_(start) {}
  void operator()(const rl::Progress& p) {
    // The rate of the steps --steps counts (real for sac and mbpo, whose model steps come in
    // bursts; real and model for dyna-sindy), so that the time left is of the same steps.
    const long steps = p.training_steps;
    if (p.wall_seconds > last_time_ + 1.0) {
      rate_ = static_cast<double>(steps - last_steps_) / (p.wall_seconds - last_time_);
      last_steps_ = steps;
      last_time_ = p.wall_seconds;
    }
    const double left =
        rate_ > 0.0 ? static_cast<double>(total_ - p.training_steps) / rate_ : 0.0;
    std::ostringstream line;
    line.precision(4);
    line << "real " << p.real_steps << "  model " << p.model_steps << "  return "
         << p.last_episode_return << (p.last_episode_real ? " (real)" : " (model)") << "  "
         << static_cast<long>(rate_) << " steps/s  " << FormatSeconds(left) << " left";
    if (terminal_) {
      std::cerr << "\r\033[K" << line.str() << std::flush;
    } else if (p.wall_seconds > last_log_ + 10.0) {
      std::cerr << line.str() << '\n';
      last_log_ = p.wall_seconds;
    }
  }
  ~ProgressLine() {
    if (terminal_) std::cerr << '\n';
  }

 private:
  const bool terminal_ = isatty(STDERR_FILENO) != 0;
  long total_;
  double last_log_, last_time_;
  long last_steps_ = 0;
  double rate_ = 0.0;
};

std::string TrainReport(const rl::TrainingRun& run, const rl::RunSummary& s) {
  std::ostringstream report;
  report << s.env << ", " << s.agent << ", seed " << s.seed << ": " << s.real_steps
         << " real steps";
  if (s.gate_real_steps > 0) {
    report << " (" << s.gate_real_steps << " of them the " << *s.gate << " gate's)";
  }
  report << ", " << s.model_steps << " model steps, " << FormatSeconds(s.wall_seconds)
         << " wall\n";
  if (s.final_return_mean) {
    report << "final evaluation return " << *s.final_return_mean << " +- " << *s.final_return_std
           << " (" << s.evaluation_episodes << " episodes, deterministic policy)\n";
  }
  if (s.threshold) {
    report << "threshold " << *s.threshold << ": ";
    if (!s.real_steps_to_threshold) {
      report << "not reached";
    } else {
      report << "reached at " << *s.real_steps_to_threshold << " real steps; ";
      if (s.real_steps_to_stay_solved) {
        report << "solved from " << *s.real_steps_to_stay_solved
               << " real steps on (every later evaluation at or above it)";
      } else {
        report << "below it again at the last evaluation";
      }
    }
    report << '\n';
  }
  if (s.model_trainings > 0) {
    report << "mbpo: " << s.model_trainings << " ensemble trainings (" << s.model_epochs
           << " epochs, " << s.model_parameters << " parameters, elite holdout MSE "
           << s.model_holdout_mse << "), " << s.updates << " SAC updates\n";
  }
  if (s.model_forced) report << "warning: trained on an UNVALIDATED model (forced)\n";
  if (s.model_episodes > 0) {
    report << s.cut_model_episodes << " of " << s.model_episodes
           << " model episodes were cut at the edge of the data region\n";
  }
  report << "results in " << run.dir().string() << '\n';
  return report.str();
}

void RunTrain(const TrainArgs& args) {
  // Before anything is written: from here on SIGINT/SIGTERM only set the flag, which the training
  // loop reads at its first episode boundary (checkpoint, exit 1).
  g_stop.store(false);
  SignalGuard guard;
  rl::TrainingRun run = OpenRun(args);
  const std::filesystem::path& dir = run.dir();
  if (!args.resume.empty() && !run.resumed_from_checkpoint()) {
    // Killed before the first checkpoint: nothing was done that a fresh start would not redo.
    std::cerr << "sindy train: " << dir.string()
              << " has no checkpoint yet; starting the run from the beginning\n";
  } else if (run.resumed_from_checkpoint()) {
    std::cerr << "sindy train: resuming " << dir.string() << " from its checkpoint\n";
  }
  long episodes = 0;
  std::atomic<bool> stop_requested{false};
  ProgressLine line(run.options().total_steps, run.trainer().wall_seconds());
  const rl::TrainStatus status = run.Run(&stop_requested, [&](const rl::Progress& p) {
    ++episodes;
    line(p);
    if (g_stop.load() || (args.stop_after_episodes > 0 && episodes >= args.stop_after_episodes)) {
      stop_requested.store(true);
    }
  });
  if (status == rl::TrainStatus::kModelRejected) {
    throw MethodFailure("the validation gate refused the SINDy model, so nothing was trained on "
                        "it: " + run.gate_reason() + "; see " +
                        (dir / "model_validation.txt").string() +
                        " (--force trains on it anyway; more data: --exploration-rollouts, "
                        "--exploration-steps)");
  }
  if (status == rl::TrainStatus::kStopped) {
    throw MethodFailure("interrupted after " + std::to_string(run.trainer().real_steps()) +
                        " real and " + std::to_string(run.trainer().model_steps()) +
                        " model steps; checkpoint written to " +
                        (dir / "checkpoint.bin").string() + "; continue with " + ProgramName() +
                        " train --resume " + ShellWord(dir.string()));
  }
  const rl::RunSummary summary = run.Summary(status);
  if (args.json) {
    std::cout << nlohmann::json::parse(rl::RunSummaryJson(summary)).dump() << '\n';
    return;
  }
  std::cout << TrainReport(run, summary);
}

}  // namespace

void AddTrainCommand(CLI::App& app);
namespace {
const CommandRegistration kRegistration{80, &AddTrainCommand};
}  // namespace

namespace {

// The options of the Dyna-SINDy agent: its SINDy data, model, gate and model rollouts.
void AddDynaOptions(CLI::App* cmd, rl::RunConfig& config) {
  cmd->add_option("--exploration-rollouts", config.exploration_rollouts,
                  "N_e: exploration rollouts for the SINDy data (policy: --exploration)")
      ->capture_default_str();
  cmd->add_option("--exploration-steps", config.exploration_steps,
                  "R: steps per exploration rollout, sindy validate's R too (" +
                      PerEnvDefaults("", [](const rl::TrainOptions& o) {
                        return std::to_string(o.dyna.exploration_steps);
                      }, true) +
                      ")");
  cmd->add_option("--model-episodes", config.model_episodes,
                  "N: model episodes between real rollouts (0: never, the paper's setting)")
      ->capture_default_str();
  cmd->add_option("--max-real-episodes", config.max_real_episodes,
                  "The most real fine-tuning episodes (after the SINDy data); -1: no limit")
      ->capture_default_str();
  cmd->add_flag("--real-when-solved", config.real_when_solved,
                "Run a real fine-tuning episode as soon as a model episode reaches the return "
                "threshold (with --max-real-episodes, --refit)");
  cmd->add_flag("--refit", config.refit, "Refit SINDy after each real rollout");
  cmd->add_option("--region-margin", config.region_margin,
                  "Model rollouts stop outside the data box widened by this many widths per side "
                  "(" +
                      PerEnvDefaults("", [](const rl::TrainOptions& o) {
                        return Shortest(o.dyna.region_margin);
                      }, true) +
                      ")");
  cmd->add_option("--exploration", config.exploration,
                  "Policy of the SINDy data rollouts: random, alternating, sine, balance or "
                  "correlated (" +
                      PerEnvDefaults("", [](const rl::TrainOptions& o) {
                        return o.dyna.exploration.kind;
                      }, true) +
                      ")");
  cmd->add_option("--policy-noise-correlation", config.policy_noise_correlation,
                  "Temporal correlation in [0, 1) of the policy's sampling noise in training "
                  "episodes (" +
                      PerEnvDefaults(Shortest(rl::TrainOptions{}.policy_noise_correlation),
                                     [](const rl::TrainOptions& o) {
                                       return Shortest(o.policy_noise_correlation);
                                     }) +
                      ")");
  cmd->add_option("--warmup-correlation", config.warmup_correlation,
                  "Temporal correlation in [0, 1) of the random warm-up actions before "
                  "--learning-starts (" +
                      PerEnvDefaults(Shortest(rl::TrainOptions{}.warmup_correlation),
                                     [](const rl::TrainOptions& o) {
                                       return Shortest(o.warmup_correlation);
                                     }) +
                      ")");
  cmd->add_option("--library", config.library,
                  "SINDy library SPEC (the paper's; " +
                      PerEnvDefaults("", [](const rl::TrainOptions& o) { return o.dyna.library; },
                                     true) +
                      ")");
  cmd->add_option("--fit", config.fit,
                  "SINDy fit: best-subset (BIC over small supports, the recipe sindy validate "
                  "gates; robust on 20 rank-deficient samples) or stlsq (the paper's literal "
                  "recipe, --threshold)")
      ->capture_default_str();
  cmd->add_option("--threshold", config.threshold, "STLSQ threshold (the paper: 0.0009)")
      ->capture_default_str();
  cmd->add_option("--gate", config.gate,
                  "Gate on the SINDy model: validation (coefficients against the true model and "
                  "prediction of fresh real rollouts, as sindy validate), free-run (the model's "
                  "free run on its own data, --gate-min-fit) or none")
      ->capture_default_str();
  cmd->add_option("--gate-min-fit", config.gate_min_fit,
                  "Free-run gate: the model's free run on its data must fit every state to at "
                  "least this many percent")
      ->capture_default_str();
  cmd->add_flag("--force,--force-unvalidated", config.force_unvalidated,
                "Train on the model even if the gate refuses it (the report says so)");
}

}  // namespace

void AddTrainCommand(CLI::App& app) {
  auto args = std::make_shared<TrainArgs>();
  CLI::App* cmd = app.add_subcommand(
      "train", "Train a policy (SAC, or Dyna-style SAC on a learned SINDy model) and record its "
               "learning curve against real-environment steps");
  cmd->add_option("--env", args->config.env, "Environment id or alias (see sindy envs)");
  cmd->add_option("--agent", args->config.agent,
                  "dyna-sindy, sac or mbpo (model-based policy optimisation with a Gaussian "
                  "ensemble; Box actions only)")
      ->capture_default_str();
  cmd->add_option("--seed", args->config.seed, "Seed of every random choice")->capture_default_str();
  cmd->add_option("--hyperparameters", args->config.hyperparameters,
                  "default, or rl-zoo: sac with the rl-baselines3-zoo's tuned settings for the "
                  "env (Pendulum-v1: lr 1e-3, 100 random steps; MountainCarContinuous-v0: gSDE "
                  "exploration, 64x64 networks, batch 512, fixed alpha 0.1, gamma 0.9999, 32 "
                  "updates every 32 steps); it replaces --hidden, --batch-size, --lr, --gamma, "
                  "--tau, --buffer-size, --target-entropy, --updates-per-step and "
                  "--learning-starts, which are refused next to it")
      ->capture_default_str();
  cmd->add_option("--out", args->out, "Output directory (default train-ENV-AGENT-seedS)");
  cmd->add_option("--resume", args->resume, "Continue the run in this directory from its "
                                            "checkpoint (its config.json gives the options)");
  cmd->add_option("--steps", args->config.steps,
                  "Training steps: real + model for dyna-sindy, real for sac and mbpo (" +
                      PerEnvDefaults("", [](const rl::TrainOptions& o) {
                        return std::to_string(o.total_steps);
                      }) +
                      "; with --hyperparameters rl-zoo the zoo's 20000 and 50000)");
  cmd->add_option("--eval-interval", args->config.eval_interval, "Evaluate every this many training steps")
      ->capture_default_str();
  cmd->add_option("--eval-episodes", args->config.eval_episodes,
                  "Episodes of the deterministic policy per evaluation")
      ->capture_default_str();
  cmd->add_option("--learning-starts", args->config.learning_starts,
                  "Random-action steps (model steps for dyna-sindy) before the policy acts and "
                  "updates start (" +
                      PerEnvDefaults(std::to_string(rl::TrainOptions{}.learning_starts),
                                     [](const rl::TrainOptions& o) {
                                       return std::to_string(o.learning_starts);
                                     }) +
                      ")");
  cmd->add_option("--updates-per-step", args->config.updates_per_step,
                  "Gradient updates per step (" +
                      PerEnvDefaults(std::to_string(rl::TrainOptions{}.updates_per_step),
                                     [](const rl::TrainOptions& o) {
                                       return std::to_string(o.updates_per_step);
                                     }) +
                      ")");
  cmd->add_option("--model-rollouts", args->config.model_rollouts,
                  "mbpo: start observations per rollout round, every 250 real steps (default " +
                      std::to_string(rl::MbpoOptions{}.rollout_batch_size) + ", MBPO's)");
  cmd->add_option("--buffer-size", args->config.buffer_size, "Replay capacity")->capture_default_str();
  cmd->add_option("--hidden", args->config.hidden, "Hidden layer widths (comma-separated)")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--batch-size", args->config.batch_size, "Minibatch size")->capture_default_str();
  cmd->add_option("--lr", args->config.learning_rate, "Adam step size")->capture_default_str();
  cmd->add_option("--gamma", args->config.gamma,
                  "Discount (" +
                      PerEnvDefaults(Shortest(rl::SacOptions{}.gamma),
                                     [](const rl::TrainOptions& o) { return Shortest(o.sac.gamma); }) +
                      ")");
  cmd->add_option("--tau", args->config.tau, "Polyak coefficient of the target critics")
      ->capture_default_str();
  cmd->add_option("--target-entropy", args->config.target_entropy,
                  "Target entropy in nats (" +
                      PerEnvDefaults("-|A| for Box actions, 0.98 ln n for Discrete(n)",
                                     [](const rl::TrainOptions& o) {
                                       return o.sac.target_entropy
                                                  ? Shortest(*o.sac.target_entropy)
                                                  : "-|A| for Box actions, 0.98 ln n for "
                                                    "Discrete(n)";
                                     }) +
                      " nats)");
  cmd->add_option("--return-threshold", args->config.return_threshold,
                  "Return that counts as solved (the protocol table's, Gymnasium's "
                  "reward_threshold where it defines one; " +
                      PerEnvDefaults("", [](const rl::TrainOptions& o) {
                        return o.return_threshold ? Shortest(*o.return_threshold) : "none";
                      }) +
                      ")");
  AddDynaOptions(cmd, args->config);
  cmd->add_option("--checkpoint-seconds", args->config.checkpoint_seconds,
                  "Write a checkpoint this often (wall seconds)")
      ->capture_default_str();
  cmd->add_option("--stop-after-episodes", args->stop_after_episodes,
                  "Stop as if interrupted after this many episodes (for testing --resume)")
      ->group("");
  cmd->add_flag("--json", args->json, "Print summary.json on stdout instead of the report");
  cmd->callback([args, cmd] {
    if (!args->resume.empty()) {
      // A resumed run keeps the options it started with (its config.json): changing one would
      // silently break the promise of the uninterrupted result.
      for (const CLI::Option* option : cmd->get_options()) {
        if (option->count() == 0 || option->get_lnames().empty()) continue;
        const std::string name = "--" + option->get_lnames().front();
        if (name == "--resume" || name == "--stop-after-episodes" || name == "--json") continue;
        throw UsageError(name + " cannot be given with --resume: the run continues with the " +
                         "options in " +
                         (std::filesystem::path(args->resume) / "config.json").string());
      }
    }
    if (args->config.hyperparameters == "rl-zoo") {
      for (const rl::PresetSetting& setting : rl::RlZooPresetSettings()) {
        if (cmd->count(setting.option) > 0) {
          throw UsageError(rl::RlZooPresetConflict(setting.option));
        }
      }
    }
    RunTrain(*args);
  });
}

}  // namespace app
