// sindy train --env ENV --agent dyna-sindy|sac [--seed S] [--out DIR] [options]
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
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli_common.hpp"
#include "sysid/library.hpp"
#include "envs/env.hpp"
#include "envs/policies.hpp"
#include "rl/dyna.hpp"
#include "rl/mlp.hpp"
#include "sysid/csv.hpp"
#include "validation/accuracy.hpp"

namespace app {

namespace {

struct TrainArgs {
  std::string env;
  std::string agent = "dyna-sindy";
  std::uint64_t seed = 0;
  std::string out;
  std::string resume;
  long steps = 20000;
  long eval_interval = 1000;
  int eval_episodes = 10;
  std::optional<long> learning_starts;  // default 1000 (rl::EnvTrainOptions: MountainCar 5000)
  int updates_per_step = 1;
  long buffer_size = 1000000;
  std::vector<int> hidden = {256, 256};
  int batch_size = 256;
  double learning_rate = 3e-4;
  std::optional<double> gamma;  // default 0.99 (rl::EnvTrainOptions: CartPole 0.995)
  double tau = 0.005;
  std::optional<double> target_entropy;  // default the agent's (rl::EnvTrainOptions: CartPole)
  // Set when resuming a run from before CartPole's target-entropy default: unset then meant the
  // agent's own default (rl::SacOptions), which the run keeps.
  bool agent_target_entropy = false;
  std::optional<double> return_threshold;
  // Dyna-SINDy; unset values take the per-env defaults (rl::EnvTrainOptions).
  int exploration_rollouts = 1;
  std::optional<int> exploration_steps;
  int model_episodes = 0;
  int max_real_episodes = -1;
  bool real_when_solved = false;
  bool refit = false;
  std::optional<double> region_margin;
  std::optional<std::string> exploration;  // exploration policy kind; default per env
  std::optional<double> warmup_correlation;
  std::optional<double> policy_noise_correlation;
  std::optional<std::string> library;
  double threshold = 0.0009;
  // The gate on the SINDy model: "validation" (validation::CheckModel), "free-run"
  // (rl::FreeRunGate with gate_min_fit) or "none".
  std::string gate = "validation";
  // The SINDy fit: "best-subset" (validation's gated recipe) or "stlsq" (the paper's literal one).
  std::string fit = "best-subset";
  double gate_min_fit = 90.0;
  bool force_unvalidated = false;
  double checkpoint_seconds = 60.0;
  long stop_after_episodes = 0;  // testing: behave as if interrupted after this many episodes
  bool json = false;
};

nlohmann::json ToJson(const TrainArgs& a) {
  nlohmann::json j = {{"env", a.env},
                      {"agent", a.agent},
                      {"seed", a.seed},
                      {"steps", a.steps},
                      {"eval_interval", a.eval_interval},
                      {"eval_episodes", a.eval_episodes},
                      {"learning_starts", nullptr},
                      {"updates_per_step", a.updates_per_step},
                      {"buffer_size", a.buffer_size},
                      {"hidden", a.hidden},
                      {"batch_size", a.batch_size},
                      {"learning_rate", a.learning_rate},
                      {"gamma", nullptr},
                      {"tau", a.tau},
                      {"target_entropy", nullptr},
                      {"return_threshold", nullptr},
                      {"exploration_rollouts", a.exploration_rollouts},
                      {"exploration_steps", nullptr},
                      {"model_episodes", a.model_episodes},
                      {"max_real_episodes", a.max_real_episodes},
                      {"real_when_solved", a.real_when_solved},
                      {"refit", a.refit},
                      {"region_margin", nullptr},
                      {"exploration", nullptr},
                      {"warmup_correlation", nullptr},
                      {"policy_noise_correlation", nullptr},
                      {"library", nullptr},
                      {"threshold", a.threshold},
                      {"gate", a.gate},
                      {"fit", a.fit},
                      {"gate_min_fit", a.gate_min_fit},
                      {"force_unvalidated", a.force_unvalidated}};
  if (a.target_entropy) j["target_entropy"] = *a.target_entropy;
  if (a.return_threshold) j["return_threshold"] = *a.return_threshold;
  if (a.exploration_steps) j["exploration_steps"] = *a.exploration_steps;
  if (a.library) j["library"] = *a.library;
  if (a.region_margin) j["region_margin"] = *a.region_margin;
  if (a.gamma) j["gamma"] = *a.gamma;
  if (a.learning_starts) j["learning_starts"] = *a.learning_starts;
  if (a.exploration) j["exploration"] = *a.exploration;
  if (a.warmup_correlation) j["warmup_correlation"] = *a.warmup_correlation;
  if (a.policy_noise_correlation) j["policy_noise_correlation"] = *a.policy_noise_correlation;
  j["checkpoint_seconds"] = a.checkpoint_seconds;
  return j;
}

TrainArgs FromJson(const nlohmann::json& j) {
  TrainArgs a;
  a.env = j.at("env").get<std::string>();
  a.agent = j.at("agent").get<std::string>();
  a.seed = j.at("seed").get<std::uint64_t>();
  a.steps = j.at("steps").get<long>();
  a.eval_interval = j.at("eval_interval").get<long>();
  a.eval_episodes = j.at("eval_episodes").get<int>();
  if (!j.at("learning_starts").is_null()) a.learning_starts = j["learning_starts"].get<long>();
  a.updates_per_step = j.at("updates_per_step").get<int>();
  a.buffer_size = j.at("buffer_size").get<long>();
  a.hidden = j.at("hidden").get<std::vector<int>>();
  a.batch_size = j.at("batch_size").get<int>();
  a.learning_rate = j.at("learning_rate").get<double>();
  if (!j.at("gamma").is_null()) a.gamma = j["gamma"].get<double>();
  a.tau = j.at("tau").get<double>();
  if (!j.at("target_entropy").is_null()) a.target_entropy = j["target_entropy"].get<double>();
  if (!j.at("return_threshold").is_null()) a.return_threshold = j["return_threshold"].get<double>();
  a.exploration_rollouts = j.at("exploration_rollouts").get<int>();
  if (!j.at("exploration_steps").is_null()) a.exploration_steps = j["exploration_steps"].get<int>();
  a.model_episodes = j.at("model_episodes").get<int>();
  a.max_real_episodes = j.value("max_real_episodes", -1);
  a.real_when_solved = j.value("real_when_solved", false);
  a.refit = j.at("refit").get<bool>();
  if (!j.at("region_margin").is_null()) a.region_margin = j["region_margin"].get<double>();
  // Runs written before these options existed explored with uniformly random actions and warmed
  // up with independent draws.
  if (!j.contains("exploration")) a.exploration = "random";
  if (!j.contains("warmup_correlation")) a.warmup_correlation = 0.0;
  if (!j.contains("policy_noise_correlation")) a.policy_noise_correlation = 0.0;
  if (j.contains("policy_noise_correlation") && !j["policy_noise_correlation"].is_null()) {
    a.policy_noise_correlation = j["policy_noise_correlation"].get<double>();
  }
  if (j.contains("exploration") && !j["exploration"].is_null()) {
    a.exploration = j["exploration"].get<std::string>();
  }
  if (j.contains("warmup_correlation") && !j["warmup_correlation"].is_null()) {
    a.warmup_correlation = j["warmup_correlation"].get<double>();
  }
  // Unset options take what they resolved to when the run started, so that a binary with other
  // per-env defaults continues the run unchanged.
  if (j.contains("resolved") && j["resolved"].is_object()) {
    const nlohmann::json& r = j["resolved"];
    if (!a.gamma && r.contains("gamma")) a.gamma = r["gamma"].get<double>();
    if (!a.target_entropy) {
      if (r.contains("target_entropy") && !r["target_entropy"].is_null()) {
        a.target_entropy = r["target_entropy"].get<double>();
      } else {
        a.agent_target_entropy = true;  // null, or a block from before the key existed
      }
    }
    if (!a.learning_starts && r.contains("learning_starts")) {
      a.learning_starts = r["learning_starts"].get<long>();
    }
    if (!a.warmup_correlation && r.contains("warmup_correlation")) {
      a.warmup_correlation = r["warmup_correlation"].get<double>();
    }
    if (!a.policy_noise_correlation && r.contains("policy_noise_correlation")) {
      a.policy_noise_correlation = r["policy_noise_correlation"].get<double>();
    }
    if (!a.exploration && r.contains("exploration")) {
      a.exploration = r["exploration"].get<std::string>();
    }
    if (!a.region_margin && r.contains("region_margin")) {
      a.region_margin = r["region_margin"].get<double>();
    }
    if (!a.library && r.contains("library")) a.library = r["library"].get<std::string>();
    if (!a.exploration_steps && r.contains("exploration_steps")) {
      a.exploration_steps = r["exploration_steps"].get<int>();
    }
  } else if (!a.target_entropy) {
    a.agent_target_entropy = true;
  }
  if (!j.at("library").is_null()) a.library = j["library"].get<std::string>();
  a.threshold = j.at("threshold").get<double>();
  // Runs written before --gate existed used the free-run gate.
  a.gate = j.value("gate", std::string("free-run"));
  a.fit = j.value("fit", std::string("stlsq"));
  a.gate_min_fit = j.at("gate_min_fit").get<double>();
  a.force_unvalidated = j.at("force_unvalidated").get<bool>();
  // A resumed run keeps its checkpoint cadence (runs written before this key: the default).
  a.checkpoint_seconds = j.value("checkpoint_seconds", a.checkpoint_seconds);
  return a;
}

rl::TrainOptions MakeOptions(const TrainArgs& a, const envs::EnvSpec& spec) {
  rl::AgentKind agent = rl::AgentKind::kDynaSindy;
  if (a.agent == "sac") {
    agent = rl::AgentKind::kSac;
  } else if (a.agent != "dyna-sindy") {
    throw UsageError("--agent '" + a.agent + "': expected dyna-sindy or sac");
  }
  // The per-env defaults; what the user gave overrides them.
  rl::TrainOptions options = rl::EnvTrainOptions(spec, agent);
  if (a.gate != "validation" && a.gate != "free-run" && a.gate != "none") {
    throw UsageError("--gate '" + a.gate + "': expected validation, free-run or none");
  }
  if (a.fit != "best-subset" && a.fit != "stlsq") {
    throw UsageError("--fit '" + a.fit + "': expected best-subset or stlsq");
  }
  options.sac.hidden = a.hidden;
  options.sac.batch_size = a.batch_size;
  options.sac.learning_rate = a.learning_rate;
  if (a.gamma) options.sac.gamma = *a.gamma;
  options.sac.tau = a.tau;
  if (a.target_entropy) {
    options.sac.target_entropy = a.target_entropy;
  } else if (a.agent_target_entropy) {
    options.sac.target_entropy.reset();
  }
  options.dyna.exploration_rollouts = a.exploration_rollouts;
  if (a.exploration_steps) options.dyna.exploration_steps = *a.exploration_steps;
  options.dyna.model_episodes_per_real = a.model_episodes;
  options.dyna.max_real_rollouts = a.max_real_episodes;
  options.dyna.real_when_model_solved = a.real_when_solved;
  options.dyna.refit = a.refit;
  if (a.region_margin) options.dyna.region_margin = *a.region_margin;
  if (a.exploration) options.dyna.exploration.kind = *a.exploration;
  if (a.warmup_correlation) options.warmup_correlation = *a.warmup_correlation;
  if (a.policy_noise_correlation) options.policy_noise_correlation = *a.policy_noise_correlation;
  if (a.library) options.dyna.library = *a.library;
  options.dyna.fit.stlsq.threshold = a.threshold;
  options.dyna.fit_method =
      a.fit == "stlsq" ? rl::DynaFitMethod::kStlsq : rl::DynaFitMethod::kBestSubset;
  options.dyna.force_unvalidated = a.force_unvalidated;
  options.total_steps = a.steps;
  if (a.learning_starts) options.learning_starts = *a.learning_starts;
  options.updates_per_step = a.updates_per_step;
  options.replay_capacity = a.buffer_size;
  options.eval_interval = a.eval_interval;
  options.eval_episodes = a.eval_episodes;
  options.return_threshold = a.return_threshold;
  try {
    options.Validate();
    if (agent == rl::AgentKind::kDynaSindy) {
      // The env-specific checks of the exploration policy (balance needs theta and theta_dot,
      // zero needs continuous actions), before anything is written.
      try {
        envs::ExplorationPolicy probe(spec, options.dyna.exploration, 0, 0);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(std::string("--exploration: ") + e.what());
      }
    } else if (a.exploration) {
      throw std::invalid_argument("--exploration applies to dyna-sindy only (sac collects no "
                                  "SINDy data)");
    }
    if (!std::isfinite(a.gate_min_fit)) {
      throw std::invalid_argument("--gate-min-fit must be finite");
    }
    if (!(a.checkpoint_seconds > 0.0)) {
      throw std::invalid_argument("--checkpoint-seconds must be > 0");
    }
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("sindy train: ") + e.what() +
                     " (--steps, --eval-*, --hidden, --batch-size, --lr, --gamma, --tau, "
                     "--exploration*, --warmup-correlation, --model-episodes, --region-margin, "
                     "--threshold)");
  }
  return options;
}

// The validation library's gate (validation::CheckModel): coefficients and support against the
// env's true model where it has one, and the multi-step prediction of fresh real rollouts. Its
// test rollouts are seeded by the run's seed. `last_reason` receives the latest verdict.
rl::ModelGate ValidationGate(const std::string& env_id, std::uint64_t seed,
                             std::shared_ptr<std::string> last_reason) {
  return [env_id, seed, last_reason](const sysid::SparseModel& model, const sysid::Trajectory&) {
    rl::GateDecision decision;
    std::ostringstream reason;
    reason.precision(3);
    try {
      validation::ValidationOptions options;
      options.seed = seed;
      const validation::ModelCheck check = validation::CheckModel(model, env_id, options);
      decision.accepted = check.gate.passed;
      reason << (decision.accepted ? "accepted" : "rejected")
             << " by the validation gate (validation::CheckModel, the checks of sindy validate)";
      if (!decision.accepted) {
        const char* separator = ": ";
        for (const std::string& why : check.gate.reasons) {
          reason << separator << why;
          separator = "; ";
        }
      } else {
        if (check.max_coefficient_error) {
          reason << ": largest coefficient error " << *check.max_coefficient_error
                 << " (tolerance " << options.coefficient_tolerance << "), "
                 << check.terms_found << " true terms found, none spurious or missed;";
        } else {
          reason << ":";
        }
        const auto& prediction = check.prediction;
        reason << " the prediction error of " << prediction.test_rollouts
               << " fresh real rollouts ("
               << prediction.test_transitions + prediction.transitions_at_limits
               << " real steps that validate and train nothing; not counted as real steps)"
               << " stays within " << options.horizon_error * 100
               << "% of each state's range for ";
        if (prediction.valid_horizon) {
          reason << *prediction.valid_horizon - 1 << " steps";
        } else {
          reason << "all " << prediction.multi_step_error.rows() << " steps evaluated";
        }
      }
    } catch (const std::invalid_argument& e) {
      decision.accepted = false;
      reason << "rejected: the validation gate cannot check this model: " << e.what()
             << " (--gate free-run checks any model against its own data)";
    }
    decision.reason = reason.str();
    *last_reason = decision.reason;
    return decision;
  };
}

// The gate chosen by --gate; "none" accepts every model.
rl::ModelGate MakeGate(const TrainArgs& args, const envs::EnvSpec& spec,
                       std::shared_ptr<std::string> last_reason) {
  if (args.gate == "validation") return ValidationGate(spec.id, args.seed, last_reason);
  if (args.gate == "free-run") {
    rl::ModelGate inner = rl::FreeRunGate(envs::GetTask(spec.id), args.gate_min_fit);
    return [inner, last_reason](const sysid::SparseModel& model, const sysid::Trajectory& data) {
      rl::GateDecision decision = inner(model, data);
      *last_reason = decision.reason;
      return decision;
    };
  }
  return [last_reason](const sysid::SparseModel&, const sysid::Trajectory&) {
    rl::GateDecision decision{true, "accepted without checks (--gate none)"};
    *last_reason = decision.reason;
    return decision;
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

void WriteResults(const std::filesystem::path& dir, const TrainArgs& args,
                  const envs::EnvSpec& spec, const rl::Trainer& trainer, rl::TrainStatus status) {
  // learning_curve.csv
  const auto& curve = trainer.curve();
  Eigen::MatrixXd values(static_cast<long>(curve.size()), 5);
  for (std::size_t i = 0; i < curve.size(); ++i) {
    values.row(static_cast<long>(i)) << static_cast<double>(curve[i].real_steps),
        static_cast<double>(curve[i].model_steps), curve[i].return_mean, curve[i].return_std,
        curve[i].wall_seconds;
  }
  sysid::WriteCsv(dir / "learning_curve.csv",
                  {"real_steps", "model_steps", "return_mean", "return_std", "wall_seconds"},
                  values);
  // summary.json
  nlohmann::json summary = {{"env", spec.id},
                            {"agent", args.agent},
                            {"seed", args.seed},
                            {"threshold", nullptr},
                            {"real_steps_to_threshold", nullptr},
                            {"final_return_mean", nullptr},
                            {"final_return_std", nullptr},
                            {"real_steps", trainer.real_steps()},
                            {"model_steps", trainer.model_steps()},
                            {"wall_seconds", trainer.wall_seconds()},
                            {"status", rl::ToString(status)},
                            {"evaluation_episodes", args.eval_episodes},
                            {"model_episodes", trainer.model_episodes()},
                            {"cut_model_episodes", trainer.cut_episodes()},
                            {"model_forced", trainer.model_forced()},
                            {"final_alpha", trainer.agent().alpha()},
                            {"target_entropy", trainer.agent().target_entropy()}};
  if (trainer.threshold()) summary["threshold"] = *trainer.threshold();
  if (const auto steps = trainer.RealStepsToThreshold()) summary["real_steps_to_threshold"] = *steps;
  if (!curve.empty()) {
    summary["final_return_mean"] = curve.back().return_mean;
    summary["final_return_std"] = curve.back().return_std;
  }
  sysid::WriteFileAtomically(dir / "summary.json", summary.dump(2) + "\n");
  // The SINDy model and its validation report.
  if (args.agent == "dyna-sindy") {
    if (!trainer.gate_report().empty()) {
      sysid::WriteFileAtomically(dir / "model_validation.txt", trainer.gate_report());
    }
    if (trainer.model() != nullptr) {
      const nlohmann::json extra = {
          {"provenance", {{"command", CommandLine()}, {"env", spec.id}, {"seed", args.seed}}},
          {"validated", !trainer.model_forced()}};
      trainer.model()->Save(dir / "model.json", extra.dump());
    }
  }
  // The plot: a gnuplot script, and its PNG when gnuplot is installed.
  // Dyna-SINDy spends few real steps (none after the SINDy data with the paper's N = ∞), so its
  // curve is also drawn against model steps.
  const bool dyna = args.agent == "dyna-sindy";
  std::ostringstream plot;
  std::ostringstream threshold_line;
  if (trainer.threshold()) threshold_line << ", " << *trainer.threshold() << " title 'threshold' dt 2";
  plot << "# gnuplot learning_curve.gp  (run in this directory)\n"
       << "set terminal pngcairo size " << (dyna ? 1400 : 900) << ",600\n"
       << "set output 'learning_curve.png'\n"
       << "set datafile separator ','\nset key bottom right\nset grid\n"
       << "set ylabel 'evaluation return (mean +- std, " << args.eval_episodes << " episodes)'\n";
  if (dyna) plot << "set multiplot layout 1,2 title '" << spec.id << ", " << args.agent << ", seed "
                 << args.seed << "'\n";
  else plot << "set title '" << spec.id << ", " << args.agent << ", seed " << args.seed << "'\n";
  plot << "set xlabel 'real-environment steps'\n"
       << "plot 'learning_curve.csv' every ::1 using 1:3:4 with yerrorlines title '" << args.agent
       << "'" << threshold_line.str() << "\n";
  if (dyna) {
    plot << "set xlabel 'model steps'\n"
         << "plot 'learning_curve.csv' every ::1 using 2:3:4 with yerrorlines title '"
         << args.agent << "'" << threshold_line.str() << "\nunset multiplot\n";
  }
  sysid::WriteFileAtomically(dir / "learning_curve.gp", plot.str());
  if (!curve.empty()) RunGnuplotAtomically(dir, "learning_curve.gp", "learning_curve.png");
}

void WriteCheckpoint(const std::filesystem::path& dir, const rl::Trainer& trainer) {
  trainer.WriteCheckpoint(dir / "checkpoint.bin");  // with its crc32
}

void RunTrain(TrainArgs args) {
  // Before anything is written: from here on SIGINT/SIGTERM only set the flag, which the training
  // loop reads at its first episode boundary (checkpoint, exit 1).
  g_stop.store(false);
  SignalGuard guard;
  rl::KeepFreedMemoryForTraining();  // see rl/mlp.hpp: 3-4x faster network updates
  std::filesystem::path dir;
  const bool resuming = !args.resume.empty();
  if (resuming) {
    dir = args.resume;
    const auto config_path = dir / "config.json";
    if (!std::filesystem::exists(config_path)) {
      throw UsageError("--resume " + dir.string() + ": no config.json there (not a training "
                       "directory written by sindy train)");
    }
    std::ifstream in(config_path);
    nlohmann::json config;
    try {
      config = nlohmann::json::parse(in);
      const long stop_after = args.stop_after_episodes;
      const bool json = args.json;
      args = FromJson(config);
      args.stop_after_episodes = stop_after;
      args.json = json;
    } catch (const nlohmann::json::exception& e) {
      throw UsageError(config_path.string() + ": " + e.what());
    }
  } else {
    if (args.env.empty()) throw UsageError("--env is required (or --resume DIR)");
    dir = args.out.empty() ? std::filesystem::path("train-" + args.env + "-" + args.agent +
                                                   "-seed" + std::to_string(args.seed))
                           : std::filesystem::path(args.out);
  }
  std::unique_ptr<envs::Env> env;
  try {
    env = envs::MakeEnv(args.env);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--env: ") + e.what());
  }
  const envs::EnvSpec spec = env->spec();
  const rl::TrainOptions options = MakeOptions(args, spec);
  // Bad options are found before anything is written: the library must parse over the env's
  // variables.
  if (args.agent == "dyna-sindy") {
    try {
      sysid::LibraryFromSpec(options.dyna.library, spec.state_names, {spec.control_name});
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
  // A run that fails before it writes anything leaves no empty directory behind (only one this
  // run created, and only while empty: never a file of the user's).
  struct RemoveIfCreatedAndEmpty {
    std::filesystem::path dir;
    bool created = false;
    ~RemoveIfCreatedAndEmpty() {
      std::error_code error;
      if (created && std::filesystem::is_empty(dir, error) && !error) {
        std::filesystem::remove(dir, error);
      }
    }
  } cleanup{dir, !std::filesystem::exists(dir)};
  std::filesystem::create_directories(dir);
  if (!resuming) {
    if (std::filesystem::exists(dir / "checkpoint.bin")) {
      throw UsageError("--out " + dir.string() +
                       ": holds a training run already; continue it with --resume or choose "
                       "another directory");
    }
  }
  auto gate_reason = std::make_shared<std::string>();
  rl::Trainer trainer(std::move(env), options, args.seed, MakeGate(args, spec, gate_reason));
  if (!resuming) {
    nlohmann::json config = ToJson(args);
    config["command"] = CommandLine();
    // What the unset options resolved to (the per-env defaults, rl::EnvTrainOptions, and the
    // agent's own target entropy); a resumed run takes them from here.
    nlohmann::json resolved = {{"gamma", options.sac.gamma},
                               {"target_entropy", trainer.agent().target_entropy()},
                               {"learning_starts", options.learning_starts},
                               {"policy_noise_correlation", options.policy_noise_correlation},
                               {"warmup_correlation", options.warmup_correlation}};
    if (args.agent == "dyna-sindy") {
      resolved["library"] = options.dyna.library;
      resolved["exploration"] = options.dyna.exploration.kind;
      resolved["exploration_steps"] = options.dyna.exploration_steps;
      resolved["region_margin"] = options.dyna.region_margin;
    }
    config["resolved"] = resolved;
    sysid::WriteFileAtomically(dir / "config.json", config.dump(2) + "\n");
  }
  const auto checkpoint_path = dir / "checkpoint.bin";
  if (resuming && !std::filesystem::exists(checkpoint_path)) {
    // Killed before the first checkpoint: nothing was done that a fresh start would not redo.
    std::cerr << "sindy train: " << dir.string()
              << " has no checkpoint yet; starting the run from the beginning\n";
  } else if (resuming) {
    try {
      trainer.ReadCheckpoint(checkpoint_path);  // refuses a corrupted one (crc32)
    } catch (const std::runtime_error& e) {
      throw UsageError(std::string("--resume: ") + e.what());
    }
  }

  // Progress: a live line on a terminal, a log line every 10 s otherwise.
  const bool terminal = isatty(STDERR_FILENO) != 0;
  long episodes = 0;
  double last_log = trainer.wall_seconds(), last_checkpoint = last_log;
  long last_steps = trainer.real_steps() + trainer.model_steps();
  double last_time = last_log;
  double rate = 0.0;
  std::atomic<bool> stop_requested{false};
  const auto on_progress = [&](const rl::Progress& p) {
    ++episodes;
    const long steps = p.real_steps + p.model_steps;
    if (p.wall_seconds > last_time + 1.0) {
      rate = static_cast<double>(steps - last_steps) / (p.wall_seconds - last_time);
      last_steps = steps;
      last_time = p.wall_seconds;
    }
    const double left =
        rate > 0.0 ? static_cast<double>(args.steps - p.training_steps) / rate : 0.0;
    std::ostringstream line;
    line.precision(4);
    line << "real " << p.real_steps << "  model " << p.model_steps << "  return "
         << p.last_episode_return << (p.last_episode_real ? " (real)" : " (model)") << "  "
         << static_cast<long>(rate) << " steps/s  " << FormatSeconds(left) << " left";
    if (terminal) {
      std::cerr << "\r\033[K" << line.str() << std::flush;
    } else if (p.wall_seconds > last_log + 10.0) {
      std::cerr << line.str() << '\n';
      last_log = p.wall_seconds;
    }
    if (p.wall_seconds > last_checkpoint + args.checkpoint_seconds) {
      WriteCheckpoint(dir, trainer);
      last_checkpoint = p.wall_seconds;
    }
    if (g_stop.load() || (args.stop_after_episodes > 0 && episodes >= args.stop_after_episodes)) {
      stop_requested.store(true);
    }
  };
  const rl::TrainStatus status = trainer.Run(&stop_requested, on_progress);
  if (terminal) std::cerr << '\n';
  WriteCheckpoint(dir, trainer);
  WriteResults(dir, args, spec, trainer, status);

  if (status == rl::TrainStatus::kModelRejected) {
    throw MethodFailure("the validation gate refused the SINDy model, so nothing was trained on "
                        "it: " + *gate_reason + "; see " +
                        (dir / "model_validation.txt").string() +
                        " (--force trains on it anyway; more data: --exploration-rollouts, "
                        "--exploration-steps)");
  }
  if (status == rl::TrainStatus::kStopped) {
    throw MethodFailure("interrupted after " + std::to_string(trainer.real_steps()) +
                        " real and " + std::to_string(trainer.model_steps()) +
                        " model steps; checkpoint written to " +
                        (dir / "checkpoint.bin").string() + "; continue with " + ProgramName() + " train --resume " +
                        ShellWord(dir.string()));
  }
  if (args.json) {
    std::ifstream in(dir / "summary.json");
    std::cout << nlohmann::json::parse(in).dump() << '\n';
    return;
  }
  std::ostringstream report;
  report << spec.id << ", " << args.agent << ", seed " << args.seed << ": " << trainer.real_steps()
         << " real steps, " << trainer.model_steps() << " model steps, "
         << FormatSeconds(trainer.wall_seconds()) << " wall\n";
  if (!trainer.curve().empty()) {
    report << "final evaluation return " << trainer.curve().back().return_mean << " +- "
           << trainer.curve().back().return_std << " (" << args.eval_episodes
           << " episodes, deterministic policy)\n";
  }
  if (trainer.threshold()) {
    const auto steps = trainer.RealStepsToThreshold();
    report << "threshold " << *trainer.threshold() << ": "
           << (steps ? "reached at " + std::to_string(*steps) + " real steps" : "not reached")
           << '\n';
  }
  if (trainer.model_forced()) report << "warning: trained on an UNVALIDATED model (forced)\n";
  if (trainer.model_episodes() > 0) {
    report << trainer.cut_episodes() << " of " << trainer.model_episodes()
           << " model episodes were cut at the edge of the data region\n";
  }
  report << "results in " << dir.string() << '\n';
  std::cout << report.str();
}

}  // namespace

void AddTrainCommand(CLI::App& app);
namespace {
const CommandRegistration kRegistration{80, &AddTrainCommand};
}  // namespace

void AddTrainCommand(CLI::App& app) {
  auto args = std::make_shared<TrainArgs>();
  CLI::App* cmd = app.add_subcommand(
      "train", "Train a policy (SAC, or Dyna-style SAC on a learned SINDy model) and record its "
               "learning curve against real-environment steps");
  cmd->add_option("--env", args->env, "Environment id or alias (see sindy envs)");
  cmd->add_option("--agent", args->agent, "dyna-sindy or sac")->capture_default_str();
  cmd->add_option("--seed", args->seed, "Seed of every random choice")->capture_default_str();
  cmd->add_option("--out", args->out, "Output directory (default train-ENV-AGENT-seedS)");
  cmd->add_option("--resume", args->resume, "Continue the run in this directory from its "
                                            "checkpoint (its config.json gives the options)");
  cmd->add_option("--steps", args->steps, "Training steps (real + model)")->capture_default_str();
  cmd->add_option("--eval-interval", args->eval_interval, "Evaluate every this many training steps")
      ->capture_default_str();
  cmd->add_option("--eval-episodes", args->eval_episodes,
                  "Episodes of the deterministic policy per evaluation")
      ->capture_default_str();
  cmd->add_option("--learning-starts", args->learning_starts,
                  "Random-action steps before the policy acts and updates start (default 1000; "
                  "dyna-sindy on MountainCar 5000 model steps)");
  cmd->add_option("--updates-per-step", args->updates_per_step, "Gradient updates per step")
      ->capture_default_str();
  cmd->add_option("--buffer-size", args->buffer_size, "Replay capacity")->capture_default_str();
  cmd->add_option("--hidden", args->hidden, "Hidden layer widths (comma-separated)")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--batch-size", args->batch_size, "Minibatch size")->capture_default_str();
  cmd->add_option("--lr", args->learning_rate, "Adam step size")->capture_default_str();
  cmd->add_option("--gamma", args->gamma, "Discount (default 0.99; CartPole-v1 0.995)");
  cmd->add_option("--tau", args->tau, "Polyak coefficient of the target critics")
      ->capture_default_str();
  cmd->add_option("--target-entropy", args->target_entropy,
                  "Target entropy in nats (default -|A| for Box actions, 0.98 ln n for "
                  "Discrete(n); CartPole-v1 0.7 ln 2)");
  cmd->add_option("--return-threshold", args->return_threshold,
                  "Return that counts as solved (default the env's reward_threshold)");
  cmd->add_option("--exploration-rollouts", args->exploration_rollouts,
                  "N_e: exploration rollouts for the SINDy data (policy: --exploration)")
      ->capture_default_str();
  cmd->add_option("--exploration-steps", args->exploration_steps,
                  "R: steps per exploration rollout (default the paper's: Pendulum 20, "
                  "MountainCar 50, others 30)");
  cmd->add_option("--model-episodes", args->model_episodes,
                  "N: model episodes between real rollouts (0: never, the paper's setting)")
      ->capture_default_str();
  cmd->add_option("--max-real-episodes", args->max_real_episodes,
                  "The most real fine-tuning episodes (after the SINDy data); -1: no limit")
      ->capture_default_str();
  cmd->add_flag("--real-when-solved", args->real_when_solved,
                "Run a real fine-tuning episode as soon as a model episode reaches the return "
                "threshold (with --max-real-episodes, --refit)");
  cmd->add_flag("--refit", args->refit, "Refit SINDy after each real rollout");
  cmd->add_option("--region-margin", args->region_margin,
                  "Model rollouts stop outside the data box widened by this many widths per side "
                  "(default 5; Pendulum 2)");
  cmd->add_option("--exploration", args->exploration,
                  "Policy of the SINDy data rollouts: random, alternating, sine, balance or "
                  "correlated (default random; MountainCar correlated; the cart-pole envs "
                  "balance)");
  cmd->add_option("--policy-noise-correlation", args->policy_noise_correlation,
                  "Temporal correlation in [0, 1) of the policy's sampling noise in training "
                  "episodes (default 0; dyna-sindy on MountainCar 0.9)");
  cmd->add_option("--warmup-correlation", args->warmup_correlation,
                  "Temporal correlation in [0, 1) of the random warm-up actions before "
                  "--learning-starts (default 0; dyna-sindy on MountainCar 0.95)");
  cmd->add_option("--library", args->library,
                  "SINDy library SPEC (default the paper's: paper:pendulum, paper:mountaincar, "
                  "paper:cartpole)");
  cmd->add_option("--fit", args->fit,
                  "SINDy fit: best-subset (BIC over small supports, the recipe sindy validate "
                  "gates; robust on 20 rank-deficient samples) or stlsq (the paper's literal "
                  "recipe, --threshold)")
      ->capture_default_str();
  cmd->add_option("--threshold", args->threshold, "STLSQ threshold (the paper: 0.0009)")
      ->capture_default_str();
  cmd->add_option("--gate", args->gate,
                  "Gate on the SINDy model: validation (coefficients against the true model and "
                  "prediction of fresh real rollouts, as sindy validate), free-run (the model's "
                  "free run on its own data, --gate-min-fit) or none")
      ->capture_default_str();
  cmd->add_option("--gate-min-fit", args->gate_min_fit,
                  "Free-run gate: the model's free run on its data must fit every state to at "
                  "least this many percent")
      ->capture_default_str();
  cmd->add_flag("--force,--force-unvalidated", args->force_unvalidated,
                "Train on the model even if the gate refuses it (the report says so)");
  cmd->add_option("--checkpoint-seconds", args->checkpoint_seconds,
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
    RunTrain(*args);
  });
}

}  // namespace app
