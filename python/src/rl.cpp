// sindy._core.ModelEnv, train and TrainedRun: a learned model dressed as an env
// (rl::LearnedModelEnv: the model's step, then the env's own limits, reward and termination), and
// the training drivers of `sindy train` (rl::Trainer with rl::EnvTrainOptions, the same gates)
// returning the summary, the learning curve and the trained policy.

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
#include "rl/sweep.hpp"
#include "sysid/library.hpp"
#include "validation/accuracy.hpp"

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

// A finished run: the trainer (its agent acts as the trained policy) and its env's spec.
class TrainedRun {
 public:
  explicit TrainedRun(std::unique_ptr<rl::Trainer> trainer, envs::EnvSpec spec)
      : trainer_(std::move(trainer)), spec_(std::move(spec)) {}

  // The policy's action for an observation: the mean action (tanh μ) or the most probable index
  // when deterministic, else a sample.
  py::array_t<double> Act(py::handle observation, bool deterministic) {
    const Eigen::VectorXd o = ToVector(observation, "observation", spec_.observation_dim());
    rl::Agent& agent = trainer_->agent();
    Eigen::VectorXd stored(agent.stored_action_dim()), action(spec_.action_dim());
    agent.Act(o, deterministic, stored, action);
    return ToNumpy(action);
  }
  py::object Model() const {
    if (trainer_->model() == nullptr) return py::none();
    return py::cast(ModelHandle(*trainer_->model(), trainer_->model()->metadata_json()));
  }
  std::string GateReport() const { return trainer_->gate_report(); }

 private:
  std::unique_ptr<rl::Trainer> trainer_;
  envs::EnvSpec spec_;
};

// The gate of `sindy train --gate validation`: validation::CheckModel's checks of coefficients
// (where the env has an exact model) and of the prediction of fresh real rollouts, seeded by the
// run's seed.
rl::ModelGate ValidationGate(const std::string& env_id, std::uint64_t seed) {
  return [env_id, seed](const sysid::SparseModel& model, const sysid::Trajectory&) {
    rl::GateDecision decision;
    std::ostringstream reason;
    try {
      validation::ValidationOptions options;
      options.seed = seed;
      const validation::ModelCheck check = validation::CheckModel(model, env_id, options);
      decision.accepted = check.gate.passed;
      reason << (decision.accepted ? "accepted" : "rejected")
             << " by the validation gate (validation::CheckModel)";
      const char* separator = ": ";
      for (const std::string& why : check.gate.reasons) {
        reason << separator << why;
        separator = "; ";
      }
    } catch (const std::invalid_argument& e) {
      decision.accepted = false;
      reason << "rejected: the validation gate cannot check this model: " << e.what()
             << " (gate='free-run' checks any model against its own data)";
    }
    decision.reason = reason.str();
    return decision;
  };
}

// Reads the options dict of sindy.train: every key is one of `sindy train`'s options (in
// Python's spelling), absent keys keep the per-env defaults of rl::EnvTrainOptions.
struct TrainSettings {
  rl::TrainOptions options;
  std::string gate = "validation";
  double gate_min_fit = 90.0;
};

TrainSettings ReadSettings(const envs::EnvSpec& spec, rl::AgentKind agent, const py::dict& given) {
  TrainSettings s;
  s.options = rl::EnvTrainOptions(spec, agent);
  rl::TrainOptions& o = s.options;
  o.dyna.fit.stlsq.threshold = 0.0009;  // `sindy train --threshold` default (the paper's)
  const bool dyna = agent == rl::AgentKind::kDynaSindy;
  std::optional<long> real_steps, model_steps;
  for (const auto& [key_handle, value] : given) {
    const std::string key = py::cast<std::string>(key_handle);
    if (key == "real_steps") {
      real_steps = py::cast<long>(value);
    } else if (key == "model_steps") {
      model_steps = py::cast<long>(value);
    } else if (key == "eval_interval") {
      o.eval_interval = py::cast<long>(value);
    } else if (key == "eval_episodes") {
      o.eval_episodes = py::cast<int>(value);
    } else if (key == "learning_starts") {
      o.learning_starts = py::cast<long>(value);
    } else if (key == "updates_per_step") {
      o.updates_per_step = py::cast<int>(value);
    } else if (key == "buffer_size") {
      o.replay_capacity = py::cast<long>(value);
    } else if (key == "hidden") {
      o.sac.hidden = py::cast<std::vector<int>>(value);
    } else if (key == "batch_size") {
      o.sac.batch_size = py::cast<int>(value);
    } else if (key == "learning_rate") {
      o.sac.learning_rate = py::cast<double>(value);
    } else if (key == "gamma") {
      o.sac.gamma = py::cast<double>(value);
    } else if (key == "tau") {
      o.sac.tau = py::cast<double>(value);
    } else if (key == "target_entropy") {
      o.sac.target_entropy = py::cast<double>(value);
    } else if (key == "return_threshold") {
      o.return_threshold = py::cast<double>(value);
    } else if (key == "exploration_rollouts") {
      o.dyna.exploration_rollouts = py::cast<int>(value);
    } else if (key == "model_episodes") {
      o.dyna.model_episodes_per_real = py::cast<int>(value);
    } else if (key == "max_real_episodes") {
      o.dyna.max_real_rollouts = py::cast<int>(value);
    } else if (key == "real_when_solved") {
      o.dyna.real_when_model_solved = py::cast<bool>(value);
    } else if (key == "refit") {
      o.dyna.refit = py::cast<bool>(value);
    } else if (key == "region_margin") {
      o.dyna.region_margin = py::cast<double>(value);
    } else if (key == "exploration") {
      o.dyna.exploration.kind = py::cast<std::string>(value);
    } else if (key == "warmup_correlation") {
      o.warmup_correlation = py::cast<double>(value);
    } else if (key == "policy_noise_correlation") {
      o.policy_noise_correlation = py::cast<double>(value);
    } else if (key == "library") {
      o.dyna.library = py::cast<std::string>(value);
    } else if (key == "threshold") {
      o.dyna.fit.stlsq.threshold = py::cast<double>(value);
    } else if (key == "fit") {
      const std::string fit = py::cast<std::string>(value);
      if (fit != "best-subset" && fit != "stlsq") {
        throw std::invalid_argument("fit '" + fit + "': expected best-subset or stlsq");
      }
      o.dyna.fit_method =
          fit == "stlsq" ? rl::DynaFitMethod::kStlsq : rl::DynaFitMethod::kBestSubset;
    } else if (key == "gate") {
      s.gate = py::cast<std::string>(value);
      if (s.gate != "validation" && s.gate != "free-run" && s.gate != "none") {
        throw std::invalid_argument("gate '" + s.gate + "': expected validation, free-run or none");
      }
    } else if (key == "gate_min_fit") {
      s.gate_min_fit = py::cast<double>(value);
      if (!std::isfinite(s.gate_min_fit))
        throw std::invalid_argument("gate_min_fit must be finite");
    } else if (key == "force") {
      o.dyna.force_unvalidated = py::cast<bool>(value);
    } else {
      throw std::invalid_argument("unknown training option '" + key + "'");
    }
  }
  // The budgets: Dyna-SINDy spends R real steps on the SINDy data (real_steps) and trains on the
  // model (model_steps, the training-step budget); SAC trains on the real env only.
  if (dyna) {
    if (real_steps) o.dyna.exploration_steps = static_cast<int>(*real_steps);
    o.total_steps = model_steps.value_or(20000);
  } else {
    if (model_steps) {
      throw std::invalid_argument(
          "model_steps: agent 'sac' trains on the real env only; give "
          "real_steps");
    }
    o.total_steps = real_steps.value_or(20000);
  }
  o.Validate();
  if (dyna) {
    envs::ExplorationPolicy probe(spec, o.dyna.exploration, 0, 0);  // env-specific checks
    sysid::LibraryFromSpec(o.dyna.library, spec.state_names, {spec.control_name});
  }
  return s;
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

// Returns (summary JSON text, TrainedRun). `progress` (or None) is called after every episode
// with a dict; Ctrl-C stops the run at the next episode boundary and raises KeyboardInterrupt.
py::tuple Train(const std::string& env_name, const std::string& agent_name, std::uint64_t seed,
                const py::dict& settings, py::object progress) {
  rl::AgentKind agent;
  if (agent_name == "dyna-sindy") {
    agent = rl::AgentKind::kDynaSindy;
  } else if (agent_name == "sac") {
    agent = rl::AgentKind::kSac;
  } else {
    throw std::invalid_argument("agent '" + agent_name + "': expected dyna-sindy or sac");
  }
  std::unique_ptr<envs::Env> env = envs::MakeEnv(env_name);
  const envs::EnvSpec spec = env->spec();
  const TrainSettings s = ReadSettings(spec, agent, settings);
  rl::ModelGate gate;
  if (s.gate == "validation") {
    gate = ValidationGate(spec.id, seed);
  } else if (s.gate == "free-run") {
    gate = rl::FreeRunGate(envs::GetTask(spec.id), s.gate_min_fit);
  } else {
    gate = [](const sysid::SparseModel&, const sysid::Trajectory&) {
      return rl::GateDecision{true, "accepted without checks (gate='none')"};
    };
  }
  rl::KeepFreedMemoryForTraining();  // process-wide; see rl/mlp.hpp
  auto trainer = std::make_unique<rl::Trainer>(std::move(env), s.options, seed, gate);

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
    status = trainer->Run(&stop, on_progress);
  }
  if (callback_error) throw *callback_error;
  if (interrupted) {
    PyErr_SetNone(PyExc_KeyboardInterrupt);
    throw py::error_already_set();
  }
  if (status == rl::TrainStatus::kModelRejected) {
    throw std::runtime_error("the gate refused the SINDy model, so nothing was trained on it (" +
                             trainer->gate_report() +
                             "); force=True trains on it anyway; more data: real_steps, "
                             "exploration_rollouts");
  }
  const auto& curve = trainer->curve();
  json summary = {
      {"env", spec.id},
      {"agent", agent_name},
      {"seed", seed},
      {"threshold", trainer->threshold() ? json(*trainer->threshold()) : json(nullptr)},
      {"real_steps_to_threshold", nullptr},
      {"final_return_mean", curve.empty() ? json(nullptr) : json(curve.back().return_mean)},
      {"final_return_std", curve.empty() ? json(nullptr) : json(curve.back().return_std)},
      {"real_steps", trainer->real_steps()},
      {"model_steps", trainer->model_steps()},
      {"wall_seconds", trainer->wall_seconds()},
      {"status", rl::ToString(status)},
      {"evaluation_episodes", s.options.eval_episodes},
      {"model_episodes", trainer->model_episodes()},
      {"cut_model_episodes", trainer->cut_episodes()},
      {"model_forced", trainer->model_forced()},
      {"final_alpha", trainer->agent().alpha()},
      {"target_entropy", trainer->agent().target_entropy()},
      {"curve", CurveJson(curve)}};
  if (const auto steps = trainer->RealStepsToThreshold())
    summary["real_steps_to_threshold"] = *steps;
  return py::make_tuple(summary.dump(), TrainedRun(std::move(trainer), spec));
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
      .def_property_readonly("gate_report", &TrainedRun::GateReport);

  m.def("train", &Train, py::arg("env"), py::arg("agent"), py::arg("seed"), py::arg("settings"),
        py::arg("progress") = py::none());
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
