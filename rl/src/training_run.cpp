#include "rl/training_run.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "envs/policies.hpp"
#include "envs/protocol.hpp"
#include "rl/mlp.hpp"
#include "sysid/csv.hpp"
#include "sysid/files.hpp"
#include "sysid/library.hpp"
#include "sysid/memory.hpp"
#include "sysid/provenance.hpp"

namespace rl {

const std::vector<PresetSetting>& RlZooPresetSettings() {
  static const std::vector<PresetSetting> settings = {
      {"--hidden", "hidden"},           {"--batch-size", "batch_size"},
      {"--lr", "learning_rate"},        {"--gamma", "gamma"},
      {"--tau", "tau"},                 {"--buffer-size", "buffer_size"},
      {"--target-entropy", "target_entropy"}, {"--updates-per-step", "updates_per_step"},
      {"--learning-starts", "learning_starts"}};
  return settings;
}

std::string RlZooPresetConflict(const std::string& name) {
  return name + " cannot be given with the rl-zoo hyperparameters: the preset sets it (choose it "
                "with the default hyperparameters instead)";
}

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

template <typename T>
json Optional(const std::optional<T>& value) {
  return value ? json(*value) : json();
}

template <typename T>
void ReadOptional(const json& j, const char* key, std::optional<T>& out) {
  if (j.contains(key) && !j[key].is_null()) out = j[key].get<T>();
}

// Unset options of `a` take what they resolved to when the run started.
void ApplyResolved(const json& r, RunConfig& a) {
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
  if (!a.steps && r.contains("steps")) a.steps = r["steps"].get<long>();
  if (!a.updates_per_step && r.contains("updates_per_step")) {
    a.updates_per_step = r["updates_per_step"].get<int>();
  }
  if (!a.model_rollouts && r.contains("model_rollouts")) {
    a.model_rollouts = r["model_rollouts"].get<long>();
  }
  if (!a.return_threshold && r.contains("return_threshold") && !r["return_threshold"].is_null()) {
    a.return_threshold = r["return_threshold"].get<double>();
  }
}

// A run from before config.json recorded the resolved return threshold: unset then meant
// Gymnasium's reward_threshold, which such a run keeps. Pendulum-v1 had none, so its
// --real-when-solved never fired: it stays off, and the run trains as it did (its summary
// reports the protocol's threshold, −200).
void ApplyLegacyThreshold(RunConfig& a) {
  if (a.return_threshold) return;
  const envs::EnvProtocol* protocol = nullptr;
  try {
    protocol = &envs::Protocol(a.env);
  } catch (const std::invalid_argument&) {
    return;  // MakeState reports the unknown env
  }
  if (protocol->return_threshold) {
    a.return_threshold = protocol->return_threshold;
  } else {
    a.real_when_solved = false;
  }
}


std::string FormatCurve(const std::vector<CurvePoint>& curve) {
  std::ostringstream out;
  Eigen::MatrixXd values(static_cast<long>(curve.size()), 5);
  for (std::size_t i = 0; i < curve.size(); ++i) {
    values.row(static_cast<long>(i)) << static_cast<double>(curve[i].real_steps),
        static_cast<double>(curve[i].model_steps), curve[i].return_mean, curve[i].return_std,
        curve[i].wall_seconds;
  }
  return sysid::FormatCsv(
      {"real_steps", "model_steps", "return_mean", "return_std", "wall_seconds"}, values);
}

// The gnuplot script of the learning curve. Dyna-SINDy spends few real steps (none after the
// SINDy data with the paper's N = ∞), so its curve is also drawn against model steps.
std::string CurvePlot(const RunConfig& config, const envs::EnvSpec& spec,
                      const std::optional<double>& threshold) {
  const bool dyna = config.agent == "dyna-sindy";
  std::ostringstream plot;
  std::ostringstream threshold_line;
  if (threshold) threshold_line << ", " << *threshold << " title 'threshold' dt 2";
  plot << "# gnuplot learning_curve.gp  (run in this directory)\n"
       << "set terminal pngcairo size " << (dyna ? 1400 : 900) << ",600\n"
       << "set output 'learning_curve.png'\n"
       << "set datafile separator ','\nset key bottom right\nset grid\n"
       << "set ylabel 'evaluation return (mean +- std, " << config.eval_episodes
       << " episodes)'\n";
  if (dyna) {
    plot << "set multiplot layout 1,2 title '" << spec.id << ", " << config.agent << ", seed "
         << config.seed << "'\n";
  } else {
    plot << "set title '" << spec.id << ", " << config.agent << ", seed " << config.seed << "'\n";
  }
  plot << "set xlabel 'real-environment steps'\n"
       << "plot 'learning_curve.csv' every ::1 using 1:3:4 with yerrorlines title '"
       << config.agent << "'" << threshold_line.str() << "\n";
  if (dyna) {
    plot << "set xlabel 'model steps'\n"
         << "plot 'learning_curve.csv' every ::1 using 2:3:4 with yerrorlines title '"
         << config.agent << "'" << threshold_line.str() << "\nunset multiplot\n";
  }
  return plot.str();
}

}  // namespace

AgentKind ParseAgentKind(std::string_view text) {
  if (text == "sac") return AgentKind::kSac;
  if (text == "dyna-sindy") return AgentKind::kDynaSindy;
  if (text == "mbpo") return AgentKind::kMbpo;
  throw std::invalid_argument("--agent '" + std::string(text) +
                              "': expected dyna-sindy, sac or mbpo");
}

std::string RunConfigJson(const RunConfig& a) {
  json j = {{"env", a.env},
            {"agent", a.agent},
            {"seed", a.seed},
            {"hyperparameters", a.hyperparameters},
            {"steps", Optional(a.steps)},
            {"eval_interval", a.eval_interval},
            {"eval_episodes", a.eval_episodes},
            {"learning_starts", Optional(a.learning_starts)},
            {"updates_per_step", Optional(a.updates_per_step)},
            {"model_rollouts", Optional(a.model_rollouts)},
            {"buffer_size", a.buffer_size},
            {"hidden", a.hidden},
            {"batch_size", a.batch_size},
            {"learning_rate", a.learning_rate},
            {"gamma", Optional(a.gamma)},
            {"tau", a.tau},
            {"target_entropy", Optional(a.target_entropy)},
            {"return_threshold", Optional(a.return_threshold)},
            {"exploration_rollouts", a.exploration_rollouts},
            {"exploration_steps", Optional(a.exploration_steps)},
            {"model_episodes", a.model_episodes},
            {"max_real_episodes", a.max_real_episodes},
            {"real_when_solved", a.real_when_solved},
            {"refit", a.refit},
            {"region_margin", Optional(a.region_margin)},
            {"exploration", Optional(a.exploration)},
            {"warmup_correlation", Optional(a.warmup_correlation)},
            {"policy_noise_correlation", Optional(a.policy_noise_correlation)},
            {"library", Optional(a.library)},
            {"threshold", a.threshold},
            {"gate", a.gate},
            {"fit", a.fit},
            {"gate_min_fit", a.gate_min_fit},
            {"force_unvalidated", a.force_unvalidated},
            {"checkpoint_seconds", a.checkpoint_seconds}};
  return j.dump();
}

RunConfig ParseRunConfig(std::string_view text, const std::string& source) {
  try {
    const json j = json::parse(text.begin(), text.end());
    RunConfig a;
    a.env = j.at("env").get<std::string>();
    a.agent = j.at("agent").get<std::string>();
    a.seed = j.at("seed").get<std::uint64_t>();
    a.hyperparameters = j.value("hyperparameters", std::string("default"));
    if (!j.at("steps").is_null()) a.steps = j["steps"].get<long>();
    a.eval_interval = j.at("eval_interval").get<long>();
    a.eval_episodes = j.at("eval_episodes").get<int>();
    if (!j.at("learning_starts").is_null()) a.learning_starts = j["learning_starts"].get<long>();
    if (!j.at("updates_per_step").is_null()) a.updates_per_step = j["updates_per_step"].get<int>();
    ReadOptional(j, "model_rollouts", a.model_rollouts);
    a.buffer_size = j.at("buffer_size").get<long>();
    a.hidden = j.at("hidden").get<std::vector<int>>();
    a.batch_size = j.at("batch_size").get<int>();
    a.learning_rate = j.at("learning_rate").get<double>();
    if (!j.at("gamma").is_null()) a.gamma = j["gamma"].get<double>();
    a.tau = j.at("tau").get<double>();
    if (!j.at("target_entropy").is_null()) a.target_entropy = j["target_entropy"].get<double>();
    if (!j.at("return_threshold").is_null()) {
      a.return_threshold = j["return_threshold"].get<double>();
    }
    a.exploration_rollouts = j.at("exploration_rollouts").get<int>();
    if (!j.at("exploration_steps").is_null()) {
      a.exploration_steps = j["exploration_steps"].get<int>();
    }
    a.model_episodes = j.at("model_episodes").get<int>();
    a.max_real_episodes = j.value("max_real_episodes", -1);
    a.real_when_solved = j.value("real_when_solved", false);
    a.refit = j.at("refit").get<bool>();
    if (!j.at("region_margin").is_null()) a.region_margin = j["region_margin"].get<double>();
    // Runs written before these options existed explored with uniformly random actions and
    // warmed up with independent draws.
    if (!j.contains("exploration")) a.exploration = "random";
    if (!j.contains("warmup_correlation")) a.warmup_correlation = 0.0;
    if (!j.contains("policy_noise_correlation")) a.policy_noise_correlation = 0.0;
    ReadOptional(j, "policy_noise_correlation", a.policy_noise_correlation);
    ReadOptional(j, "exploration", a.exploration);
    ReadOptional(j, "warmup_correlation", a.warmup_correlation);
    if (j.contains("resolved") && j["resolved"].is_object()) {
      ApplyResolved(j["resolved"], a);
    } else if (!a.target_entropy) {
      a.agent_target_entropy = true;
    }
    if (!j.contains("resolved") || !j["resolved"].is_object() ||
        !j["resolved"].contains("return_threshold")) {
      ApplyLegacyThreshold(a);
    }
    if (!j.at("library").is_null()) a.library = j["library"].get<std::string>();
    a.threshold = j.at("threshold").get<double>();
    // Runs written before the gate and fit options existed used the free-run gate and STLSQ.
    a.gate = j.value("gate", std::string("free-run"));
    a.fit = j.value("fit", std::string("stlsq"));
    a.gate_min_fit = j.at("gate_min_fit").get<double>();
    a.force_unvalidated = j.at("force_unvalidated").get<bool>();
    // A resumed run keeps its checkpoint cadence (runs written before this key: the default).
    a.checkpoint_seconds = j.value("checkpoint_seconds", a.checkpoint_seconds);
    return a;
  } catch (const json::exception& e) {
    throw std::runtime_error(source + ": " + e.what());
  }
}

TrainOptions ResolveOptions(const RunConfig& a, const envs::EnvSpec& spec) {
  const AgentKind agent = ParseAgentKind(a.agent);
  if (a.gate != "validation" && a.gate != "free-run" && a.gate != "none") {
    throw std::invalid_argument("--gate '" + a.gate + "': expected validation, free-run or none");
  }
  if (a.fit != "best-subset" && a.fit != "stlsq") {
    throw std::invalid_argument("--fit '" + a.fit + "': expected best-subset or stlsq");
  }
  if (a.hyperparameters != "default" && a.hyperparameters != "rl-zoo") {
    throw std::invalid_argument("--hyperparameters '" + a.hyperparameters +
                                "': expected default or rl-zoo");
  }
  // The per-env defaults; what the user gave overrides them.
  TrainOptions options = EnvTrainOptions(spec, agent);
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
  options.dyna.fit_method = a.fit == "stlsq" ? DynaFitMethod::kStlsq : DynaFitMethod::kBestSubset;
  options.dyna.force_unvalidated = a.force_unvalidated;
  if (a.steps) options.total_steps = *a.steps;
  if (a.learning_starts) options.learning_starts = *a.learning_starts;
  if (a.updates_per_step) options.updates_per_step = *a.updates_per_step;
  if (a.model_rollouts) {
    if (agent != AgentKind::kMbpo) {
      throw std::invalid_argument("--model-rollouts applies to mbpo only");
    }
    options.mbpo.rollout_batch_size = *a.model_rollouts;
  }
  options.replay_capacity = a.buffer_size;
  options.eval_interval = a.eval_interval;
  options.eval_episodes = a.eval_episodes;
  if (a.return_threshold) options.return_threshold = *a.return_threshold;
  if (a.hyperparameters == "rl-zoo") {
    if (agent != AgentKind::kSac) {
      throw std::invalid_argument("--hyperparameters rl-zoo: the rl-baselines3-zoo settings are "
                                  "for --agent sac");
    }
    const std::optional<TrainOptions> zoo = RlZooSacOptions(spec);
    if (!zoo) {
      throw std::invalid_argument("--hyperparameters rl-zoo: no rl-baselines3-zoo SAC settings "
                                  "for " + spec.id +
                                  " here (Pendulum-v1 and MountainCarContinuous-v0 have them)");
    }
    // The zoo's agent and training loop; the run's budget, evaluation and threshold stay.
    options.sac = zoo->sac;
    options.learning_starts = zoo->learning_starts;
    options.updates_per_step = zoo->updates_per_step;
    options.train_frequency = zoo->train_frequency;
    options.replay_capacity = zoo->replay_capacity;
    if (!a.steps) options.total_steps = zoo->total_steps;
  }
  options.Validate();
  if (agent == AgentKind::kDynaSindy) {
    // The env-specific checks of the exploration policy (balance needs theta and theta_dot,
    // zero needs continuous actions) and of the library, before anything is written.
    try {
      envs::ExplorationPolicy probe(spec, options.dyna.exploration, 0, 0);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("--exploration: ") + e.what());
    }
    sysid::LibraryFromSpec(options.dyna.library, spec.state_names, {spec.control_name});
  } else if (a.exploration) {
    throw std::invalid_argument("--exploration applies to dyna-sindy only (" + a.agent +
                                " collects no SINDy data)");
  }
  if (!std::isfinite(a.gate_min_fit)) throw std::invalid_argument("--gate-min-fit must be finite");
  if (!(a.checkpoint_seconds > 0.0)) {
    throw std::invalid_argument("--checkpoint-seconds must be > 0");
  }
  return options;
}

std::string RunSummaryJson(const RunSummary& s) {
  json summary = {{"env", s.env},
                  {"agent", s.agent},
                  {"seed", s.seed},
                  {"hyperparameters", s.hyperparameters},
                  {"threshold", Optional(s.threshold)},
                  {"real_steps_to_threshold", Optional(s.real_steps_to_threshold)},
                  {"real_steps_to_stay_solved", Optional(s.real_steps_to_stay_solved)},
                  {"final_return_mean", Optional(s.final_return_mean)},
                  {"final_return_std", Optional(s.final_return_std)},
                  {"real_steps", s.real_steps},
                  {"gate", Optional(s.gate)},
                  {"gate_real_steps", s.gate_real_steps},
                  {"model_steps", s.model_steps},
                  {"updates", s.updates},
                  {"model_trainings", s.model_trainings},
                  {"model_epochs", s.model_epochs},
                  {"model_parameters", s.model_parameters},
                  {"model_holdout_mse", s.model_holdout_mse},
                  {"wall_seconds", s.wall_seconds},
                  {"status", ToString(s.status)},
                  {"evaluation_episodes", s.evaluation_episodes},
                  {"model_episodes", s.model_episodes},
                  {"cut_model_episodes", s.cut_model_episodes},
                  {"model_forced", s.model_forced},
                  {"final_alpha", s.final_alpha},
                  {"target_entropy", s.target_entropy}};
  return summary.dump(2) + "\n";
}

struct TrainingRun::State {
  fs::path dir;
  RunConfig config;
  envs::EnvSpec spec;
  TrainOptions options;
  std::string command;
  std::shared_ptr<std::string> gate_reason = std::make_shared<std::string>();
  std::unique_ptr<Trainer> trainer;
  bool resumed = false;
};

namespace {

// The gate config.gate names; the verdict is also kept in `reason`.
ModelGate MakeGate(const RunConfig& config, const envs::EnvSpec& spec,
                   const ValidationGateFactory& validation, std::shared_ptr<std::string> reason) {
  ModelGate inner;
  if (config.gate == "validation") {
    if (!validation) {
      throw std::invalid_argument("--gate validation: no validation gate was supplied (C++: "
                                  "validation::TrainingGate; or use free-run or none)");
    }
    inner = validation(spec, config.seed);
  } else if (config.gate == "free-run") {
    inner = FreeRunGate(envs::GetTask(spec.id), config.gate_min_fit);
  } else {
    inner = [](const sysid::SparseModel&, const sysid::Trajectory&) {
      return GateDecision{true, "accepted without checks (--gate none)"};
    };
  }
  return [inner, reason](const sysid::SparseModel& model, const sysid::Trajectory& data) {
    GateDecision decision = inner(model, data);
    *reason = decision.reason;
    return decision;
  };
}

// Builds the state: env, options, gate and trainer, before anything is written.
std::unique_ptr<TrainingRun::State> MakeState(const fs::path& dir, const RunConfig& config,
                                              const ValidationGateFactory& validation_gate,
                                              std::string command) {
  auto state = std::make_unique<TrainingRun::State>();
  state->dir = dir;
  state->config = config;
  state->command = std::move(command);
  std::unique_ptr<envs::Env> env;
  try {
    env = envs::MakeEnv(config.env);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("--env: ") + e.what());
  }
  state->spec = env->spec();
  state->config.env = state->spec.id;
  state->options = ResolveOptions(config, state->spec);
  ModelGate gate = MakeGate(config, state->spec, validation_gate, state->gate_reason);
  state->trainer = std::make_unique<Trainer>(std::move(env), state->options, config.seed, gate);
  return state;
}

}  // namespace

TrainingRun::TrainingRun(std::unique_ptr<State> state) : state_(std::move(state)) {}
TrainingRun::TrainingRun(TrainingRun&&) noexcept = default;
TrainingRun& TrainingRun::operator=(TrainingRun&&) noexcept = default;
TrainingRun::~TrainingRun() = default;

TrainingRun TrainingRun::Start(const fs::path& dir, const RunConfig& config,
                               ValidationGateFactory validation_gate, std::string command) {
  if (fs::exists(dir / "checkpoint.bin")) {
    throw std::invalid_argument(dir.string() +
                                ": holds a training run already; continue it with --resume or "
                                "choose another directory");
  }
  auto state = MakeState(dir, config, validation_gate, std::move(command));
  fs::create_directories(dir);
  json out = json::parse(RunConfigJson(config));
  out["env"] = config.env;  // as the user named it
  if (!state->command.empty()) out["command"] = state->command;
  // What the unset options resolved to (the per-env defaults, EnvTrainOptions, and the agent's
  // own target entropy); a resumed run takes them from here.
  const TrainOptions& o = state->options;
  json resolved = {{"gamma", o.sac.gamma},
                   {"target_entropy", state->trainer->agent().target_entropy()},
                   {"learning_starts", o.learning_starts},
                   {"policy_noise_correlation", o.policy_noise_correlation},
                   {"warmup_correlation", o.warmup_correlation},
                   {"return_threshold", Optional(state->trainer->threshold())},
                   {"updates_per_step", o.updates_per_step},
                   {"train_frequency", o.train_frequency},
                   {"steps", o.total_steps}};
  if (config.agent == "mbpo") resolved["model_rollouts"] = o.mbpo.rollout_batch_size;
  if (config.agent == "dyna-sindy") {
    resolved["library"] = o.dyna.library;
    resolved["exploration"] = o.dyna.exploration.kind;
    resolved["exploration_steps"] = o.dyna.exploration_steps;
    resolved["region_margin"] = o.dyna.region_margin;
  }
  out["resolved"] = resolved;
  sysid::WriteFileAtomically(dir / "config.json", out.dump(2) + "\n");
  return TrainingRun(std::move(state));
}

TrainingRun TrainingRun::Resume(const fs::path& dir, ValidationGateFactory validation_gate,
                                std::string command) {
  const fs::path config_path = dir / "config.json";
  if (!fs::exists(config_path)) {
    throw std::invalid_argument("--resume " + dir.string() +
                                ": no config.json there (not a training directory written by "
                                "sindy train)");
  }
  const RunConfig config =
      ParseRunConfig(sysid::ReadFileBounded(config_path), config_path.string());
  auto state = MakeState(dir, config, validation_gate, std::move(command));
  if (fs::exists(dir / "checkpoint.bin")) {
    state->trainer->ReadCheckpoint(dir / "checkpoint.bin");  // refuses a corrupted one (crc32)
    state->resumed = true;
  }
  return TrainingRun(std::move(state));
}

TrainStatus TrainingRun::Run(const std::atomic<bool>* should_stop,
                             const std::function<void(const Progress&)>& progress) {
  sysid::TuneHeapForLargeArrays();  // sysid/memory.hpp: 3-4x faster network updates
  Trainer& trainer = *state_->trainer;
  double last_checkpoint = trainer.wall_seconds();
  const fs::path checkpoint = state_->dir / "checkpoint.bin";
  const auto on_episode = [&](const Progress& p) {
    if (p.wall_seconds > last_checkpoint + state_->config.checkpoint_seconds) {
      trainer.WriteCheckpoint(checkpoint);  // with its crc32
      last_checkpoint = p.wall_seconds;
    }
    if (progress) progress(p);
  };
  const TrainStatus status = trainer.Run(should_stop, on_episode);
  trainer.WriteCheckpoint(checkpoint);
  const fs::path& dir = state_->dir;
  const RunSummary summary = Summary(status);
  sysid::WriteFileAtomically(dir / "learning_curve.csv", FormatCurve(trainer.curve()));
  sysid::WriteFileAtomically(dir / "summary.json", RunSummaryJson(summary));
  if (state_->config.agent == "dyna-sindy") {
    if (!trainer.gate_report().empty()) {
      sysid::WriteFileAtomically(dir / "model_validation.txt", trainer.gate_report());
    }
    if (trainer.model() != nullptr) {
      sysid::Provenance provenance;
      provenance.command = state_->command;
      provenance.env = state_->spec.id;
      provenance.seed = state_->config.seed;
      const json extra = {{"provenance", json::parse(sysid::ProvenanceJson(provenance))},
                          {"validated", !trainer.model_forced()}};
      trainer.model()->Save(dir / "model.json", extra.dump());
    }
  }
  sysid::WriteFileAtomically(dir / "learning_curve.gp",
                             CurvePlot(state_->config, state_->spec, trainer.threshold()));
  if (!trainer.curve().empty()) sysid::RunGnuplot(dir, "learning_curve.gp", "learning_curve.png");
  return status;
}

RunSummary TrainingRun::Summary(TrainStatus status) const {
  const Trainer& trainer = *state_->trainer;
  RunSummary s;
  s.env = state_->spec.id;
  s.agent = state_->config.agent;
  s.seed = state_->config.seed;
  s.hyperparameters = state_->config.hyperparameters;
  s.threshold = trainer.threshold();
  s.real_steps_to_threshold = trainer.RealStepsToThreshold();
  s.real_steps_to_stay_solved = trainer.RealStepsToStaySolved();
  if (!trainer.curve().empty()) {
    s.final_return_mean = trainer.curve().back().return_mean;
    s.final_return_std = trainer.curve().back().return_std;
  }
  s.real_steps = trainer.real_steps();
  if (state_->config.agent == "dyna-sindy") s.gate = state_->config.gate;
  s.gate_real_steps = trainer.gate_real_steps();
  s.model_steps = trainer.model_steps();
  s.updates = trainer.updates();
  s.model_trainings = trainer.model_trainings();
  s.model_epochs = trainer.model_epochs();
  s.model_parameters = trainer.ensemble() ? trainer.ensemble()->num_parameters() : 0;
  s.model_holdout_mse = trainer.model_holdout_mse();
  s.wall_seconds = trainer.wall_seconds();
  s.status = status;
  s.evaluation_episodes = state_->config.eval_episodes;
  s.model_episodes = trainer.model_episodes();
  s.cut_model_episodes = trainer.cut_episodes();
  s.model_forced = trainer.model_forced();
  s.final_alpha = trainer.agent().alpha();
  s.target_entropy = trainer.agent().target_entropy();
  s.curve = trainer.curve();
  s.gate_reason = *state_->gate_reason;
  return s;
}

const RunConfig& TrainingRun::config() const { return state_->config; }
const TrainOptions& TrainingRun::options() const { return state_->options; }
const envs::EnvSpec& TrainingRun::spec() const { return state_->spec; }
const fs::path& TrainingRun::dir() const { return state_->dir; }
const Trainer& TrainingRun::trainer() const { return *state_->trainer; }
Trainer& TrainingRun::trainer() { return *state_->trainer; }
bool TrainingRun::resumed_from_checkpoint() const { return state_->resumed; }
const std::string& TrainingRun::gate_reason() const { return *state_->gate_reason; }

}  // namespace rl
