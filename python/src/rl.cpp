// sindy._core.ModelEnv, train and TrainedRun: a learned model dressed as an env
// (rl::LearnedModelEnv: the model's step, then the env's own limits, reward and termination), and
// the training of `sindy train` (rl::TrainingRun with the validation library's gate) returning
// the summary, the learning curve and the trained policy.

#include <atomic>
#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "common.hpp"
#include "envs/env.hpp"
#include "envs/policies.hpp"
#include "rl/dyna.hpp"
#include "rl/mlp.hpp"
#include "rl/training_run.hpp"
#include "rl/sweep.hpp"
#include "sysid/library.hpp"
#include "validation/accuracy.hpp"
#include "validation/gate.hpp"

namespace sindy_python {

namespace {

using nlohmann::json;

// The model env owns its model: LearnedModelEnv keeps a pointer to it, so the handle is created
// once on the heap and never moved.
class ModelEnvHandle {
 public:
  ModelEnvHandle(const ModelHandle& model, const std::string& env, py::handle data,
                 std::optional<double> margin, py::handle low, py::handle high, std::uint64_t seed)
      : model_(model.model), task_(&envs::GetTask(env)) {
    const envs::EnvSpec& spec = task_->spec();
    const long n = spec.state_dim();
    rl::ModelRegion region;
    if (!data.is_none()) {
      // The box of the states the model was fitted on (and of the env's resets), widened by
      // `margin` widths per side, free in the variables the model's step does not read.
      const Eigen::MatrixXd states = ToMatrix(data, "data", OneD::kColumn, n);
      region = rl::DataRegion(states, *task_, margin.value_or(2.0), seed, &model_);
    } else {
      if (margin) throw std::invalid_argument("margin: applies to the box of `data`; pass data");
      // ±inf allowed: an unbounded side.
      const auto bound = [n](py::handle value, const char* what, double fallback) {
        if (value.is_none()) return Eigen::VectorXd::Constant(n, fallback).eval();
        return Eigen::VectorXd(ToMatrix(value, what, OneD::kColumn, 1, true).col(0));
      };
      const double inf = std::numeric_limits<double>::infinity();
      region.low = bound(low, "low", -inf);
      region.high = bound(high, "high", inf);
      if (region.low.size() != n || region.high.size() != n) {
        throw std::invalid_argument("low/high: need " + std::to_string(n) + " entries (one per " +
                                    spec.id + " state variable)");
      }
    }
    env_ = std::make_unique<rl::LearnedModelEnv>(*task_, model_, std::move(region));
  }
  ModelEnvHandle(const ModelEnvHandle&) = delete;
  ModelEnvHandle& operator=(const ModelEnvHandle&) = delete;

  const envs::EnvSpec& spec() const { return task_->spec(); }

  py::array_t<double> ResetToState(py::handle state) {
    env_->ResetToState(ToVector(state, "state", spec().state_dim()));
    started_ = true;
    return Observation();
  }

  // (observation, reward, terminated, status): status "ok", or why the model step was refused
  // ("left_region", "non_finite", "at_limit"), in which case the state is unchanged and the
  // reward 0.
  py::tuple Step(py::handle action) {
    if (!started_) throw std::runtime_error(spec().id + " (learned model): step before reset");
    const Eigen::VectorXd a = ToVector(action, "action", spec().action_dim());
    task_->CheckAction(a);
    double reward = 0.0;
    bool terminated = false;
    const rl::ModelStepStatus status = env_->Step(a, reward, terminated);
    return py::make_tuple(Observation(), reward, terminated, std::string(rl::ToString(status)));
  }

  py::array_t<double> Observation() const {
    Eigen::VectorXd observation(spec().observation_dim());
    env_->Observe(observation);
    return ToNumpy(observation);
  }
  py::array_t<double> State() const { return ToNumpy(env_->state()); }
  py::tuple Region() const {
    return py::make_tuple(ToNumpy(env_->region().low), ToNumpy(env_->region().high));
  }

 private:
  sysid::SparseModel model_;
  const envs::Task* task_;
  std::unique_ptr<rl::LearnedModelEnv> env_;
  bool started_ = false;
};

// A finished run (rl::TrainingRun): its trainer's agent acts as the trained policy.
class TrainedRun {
 public:
  explicit TrainedRun(rl::TrainingRun run) : run_(std::move(run)), spec_(run_.spec()) {}

  // The policy's action for an observation: the mean action (tanh μ) or the most probable index
  // when deterministic, else a sample.
  py::array_t<double> Act(py::handle observation, bool deterministic) {
    const Eigen::VectorXd o = ToVector(observation, "observation", spec_.observation_dim());
    rl::Agent& agent = run_.trainer().agent();
    Eigen::VectorXd stored(agent.stored_action_dim()), action(spec_.action_dim());
    agent.Act(o, deterministic, stored, action);
    return ToNumpy(action);
  }
  py::object Model() const {
    const sysid::SparseModel* model = run_.trainer().model();
    if (model == nullptr) return py::none();
    return py::cast(ModelHandle(*model));
  }
  std::string GateReport() const { return run_.trainer().gate_report(); }
  std::string Dir() const { return run_.dir().string(); }

 private:
  rl::TrainingRun run_;
  envs::EnvSpec spec_;
};

// The validation library's gate (the checks of `sindy validate`), seeded by the run's seed: the
// gate of `sindy train --gate validation`.
rl::ModelGate ValidationGate(const envs::EnvSpec& spec, std::uint64_t seed) {
  return [id = spec.id, seed](const sysid::SparseModel& model, const sysid::Trajectory&) {
    const validation::GateVerdict verdict = validation::TrainingGate(model, id, seed);
    return rl::GateDecision{verdict.accepted, verdict.reason, verdict.real_steps};
  };
}

// The run's configuration from sindy.train's keywords: every key is one of `sindy train`'s
// options (Python's spelling); absent keys keep rl::RunConfig's defaults, which resolve to the
// per-env ones (rl::ResolveOptions). The budgets: Dyna-SINDy spends `real_steps` real steps on
// the SINDy data (R; its gate may take more, which the run counts) and trains for `model_steps`
// training steps; SAC trains on the real env for `real_steps`.
rl::RunConfig ReadConfig(const std::string& env, const std::string& agent, std::uint64_t seed,
                         const py::dict& given) {
  rl::RunConfig c;
  c.env = env;
  c.agent = agent;
  c.seed = seed;
  std::optional<long> real_steps, model_steps;
  for (const auto& [key_handle, value] : given) {
    const std::string key = py::cast<std::string>(key_handle);
    if (key == "real_steps") real_steps = py::cast<long>(value);
    else if (key == "model_steps") model_steps = py::cast<long>(value);
    else if (key == "eval_interval") c.eval_interval = py::cast<long>(value);
    else if (key == "eval_episodes") c.eval_episodes = py::cast<int>(value);
    else if (key == "learning_starts") c.learning_starts = py::cast<long>(value);
    else if (key == "updates_per_step") c.updates_per_step = py::cast<int>(value);
    else if (key == "buffer_size") c.buffer_size = py::cast<long>(value);
    else if (key == "hidden") c.hidden = py::cast<std::vector<int>>(value);
    else if (key == "batch_size") c.batch_size = py::cast<int>(value);
    else if (key == "learning_rate") c.learning_rate = py::cast<double>(value);
    else if (key == "gamma") c.gamma = py::cast<double>(value);
    else if (key == "tau") c.tau = py::cast<double>(value);
    else if (key == "target_entropy") c.target_entropy = py::cast<double>(value);
    else if (key == "return_threshold") c.return_threshold = py::cast<double>(value);
    else if (key == "exploration_rollouts") c.exploration_rollouts = py::cast<int>(value);
    else if (key == "model_episodes") c.model_episodes = py::cast<int>(value);
    else if (key == "max_real_episodes") c.max_real_episodes = py::cast<int>(value);
    else if (key == "real_when_solved") c.real_when_solved = py::cast<bool>(value);
    else if (key == "refit") c.refit = py::cast<bool>(value);
    else if (key == "region_margin") c.region_margin = py::cast<double>(value);
    else if (key == "exploration") c.exploration = py::cast<std::string>(value);
    else if (key == "warmup_correlation") c.warmup_correlation = py::cast<double>(value);
    else if (key == "policy_noise_correlation") c.policy_noise_correlation = py::cast<double>(value);
    else if (key == "library") c.library = py::cast<std::string>(value);
    else if (key == "threshold") c.threshold = py::cast<double>(value);
    else if (key == "fit") c.fit = py::cast<std::string>(value);
    else if (key == "gate") c.gate = py::cast<std::string>(value);
    else if (key == "gate_min_fit") c.gate_min_fit = py::cast<double>(value);
    else if (key == "force") c.force_unvalidated = py::cast<bool>(value);
    else if (key == "checkpoint_seconds") c.checkpoint_seconds = py::cast<double>(value);
    else if (key == "model_rollouts") c.model_rollouts = py::cast<long>(value);
    else if (key == "hyperparameters") c.hyperparameters = py::cast<std::string>(value);
    else throw std::invalid_argument("unknown training option '" + key + "'");
  }
  if (c.hyperparameters == "rl-zoo") {
    for (const rl::PresetSetting& setting : rl::RlZooPresetSettings()) {
      if (given.contains(setting.keyword)) {
        throw std::invalid_argument(rl::RlZooPresetConflict(setting.keyword));
      }
    }
  }
  if (agent == "sac" || agent == "mbpo") {
    if (model_steps) {
      throw std::invalid_argument("model_steps: agent '" + agent +
                                  "' counts its budget in real steps; give real_steps");
    }
    if (real_steps) c.steps = *real_steps;
  } else {
    if (real_steps) c.exploration_steps = static_cast<int>(*real_steps);
    if (model_steps) c.steps = *model_steps;
  }
  return c;
}

json CurveJson(const std::vector<rl::CurvePoint>& curve) {
  json points = json::array();
  for (const rl::CurvePoint& p : curve) {
    points.push_back({{"real_steps", p.real_steps},
                      {"model_steps", p.model_steps},
                      {"return_mean", p.return_mean},
                      {"return_std", p.return_std},
                      {"wall_seconds", p.wall_seconds}});
  }
  return points;
}

// Returns (summary JSON text with its "curve", TrainedRun). The run lives in `out` (created;
// refused when it holds a run already) or continues the run in `resume`: config.json,
// checkpoints, learning_curve.csv, summary.json, model.json as `sindy train` writes them.
// `progress` (or None) is called after every episode with a dict; Ctrl-C stops the run at the
// next episode boundary (checkpoint written) and raises KeyboardInterrupt.
py::tuple Train(const std::string& env_name, const std::string& agent_name, std::uint64_t seed,
                const py::dict& settings, py::object progress, const std::string& out,
                const std::string& resume) {
  std::optional<rl::TrainingRun> run;
  const std::string command = "sindy.train (Python)";
  if (!resume.empty()) {
    if (settings.size() > 0) {
      throw std::invalid_argument("resume: the run continues with the options in " + resume +
                                  "/config.json; give no other option");
    }
    run.emplace(rl::TrainingRun::Resume(resume, &ValidationGate, command));
  } else {
    run.emplace(rl::TrainingRun::Start(out, ReadConfig(env_name, agent_name, seed, settings),
                                       &ValidationGate, command));
  }
  std::atomic<bool> stop{false};
  bool interrupted = false;
  std::optional<py::error_already_set> callback_error;
  const auto on_progress = [&](const rl::Progress& p) {
    py::gil_scoped_acquire acquire;
    if (PyErr_CheckSignals() != 0) {  // Ctrl-C: stop at this episode boundary
      PyErr_Clear();
      interrupted = true;
      stop.store(true);
      return;
    }
    if (progress.is_none() || callback_error) return;
    py::dict d;
    d["real_steps"] = p.real_steps;
    d["model_steps"] = p.model_steps;
    d["training_steps"] = p.training_steps;
    d["last_episode_return"] = p.last_episode_return;
    d["last_episode_real"] = p.last_episode_real;
    d["wall_seconds"] = p.wall_seconds;
    try {
      progress(d);
    } catch (py::error_already_set& e) {
      callback_error = std::move(e);
      stop.store(true);
    }
  };
  rl::TrainStatus status;
  {
    py::gil_scoped_release release;
    status = run->Run(&stop, on_progress);
  }
  if (callback_error) throw *callback_error;
  if (interrupted) {
    PyErr_SetNone(PyExc_KeyboardInterrupt);
    throw py::error_already_set();
  }
  if (status == rl::TrainStatus::kModelRejected) {
    throw std::runtime_error("the gate refused the SINDy model, so nothing was trained on it (" +
                             run->trainer().gate_report() +
                             "); force=True trains on it anyway; more data: real_steps, "
                             "exploration_rollouts");
  }
  const rl::RunSummary summary = run->Summary(status);
  json doc = json::parse(rl::RunSummaryJson(summary));
  doc["curve"] = CurveJson(summary.curve);
  return py::make_tuple(doc.dump(), TrainedRun(std::move(*run)));
}

}  // namespace

void BindRl(py::module_& m) {
  py::class_<ModelEnvHandle, std::unique_ptr<ModelEnvHandle>>(
      m, "ModelEnv", "A learned model stepped as an env; use sindy.make_model_env.")
      .def(py::init<const ModelHandle&, const std::string&, py::handle, std::optional<double>,
                    py::handle, py::handle, std::uint64_t>(),
           py::arg("model"), py::arg("env"), py::arg("data") = py::none(),
           py::arg("margin") = py::none(), py::arg("low") = py::none(),
           py::arg("high") = py::none(), py::arg("seed") = 0)
      .def("reset_to_state", &ModelEnvHandle::ResetToState, py::arg("state"))
      .def("step", &ModelEnvHandle::Step, py::arg("action"))
      .def_property_readonly("state", &ModelEnvHandle::State)
      .def_property_readonly("observation", &ModelEnvHandle::Observation)
      .def_property_readonly("region", &ModelEnvHandle::Region);

  py::class_<TrainedRun, std::unique_ptr<TrainedRun>>(m, "TrainedRun")
      .def("act", &TrainedRun::Act, py::arg("observation"), py::arg("deterministic") = true)
      .def_property_readonly("model", &TrainedRun::Model)
      .def_property_readonly("gate_report", &TrainedRun::GateReport)
      .def_property_readonly("dir", &TrainedRun::Dir);

  m.def("train", &Train, py::arg("env"), py::arg("agent"), py::arg("seed"), py::arg("settings"),
        py::arg("progress") = py::none(), py::arg("out") = "", py::arg("resume") = "");
  // `sindy sweep --aggregate DIR`'s statistics (rl::AggregateSweep), as JSON; reads only.
  m.def(
      "aggregate_sweep",
      [](const std::string& dir) {
        py::gil_scoped_release release;
        return rl::SweepAggregateJson(rl::AggregateSweep(dir));
      },
      py::arg("dir"));
}

}  // namespace sindy_python
