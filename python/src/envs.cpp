// sindy._core.Env: an episode of one of the four reference environments (envs::MakeEnv), with
// its static description as a dict. The Gymnasium-style wrapper (reset draws from numpy's
// generator, spaces, the (obs, reward, terminated, truncated, info) tuple) is sindy/_envs.py.

#include <map>
#include <stdexcept>

#include <pybind11/eigen.h>

#include "common.hpp"
#include "envs/env.hpp"
#include "envs/recording.hpp"

namespace sindy_python {

namespace {

std::vector<double> Values(const Eigen::VectorXd& v) {
  return std::vector<double>(v.data(), v.data() + v.size());
}

py::dict SpecDict(const envs::EnvSpec& spec) {
  py::dict d;
  d["id"] = spec.id;
  d["alias"] = spec.alias;
  d["dt"] = spec.dt;
  d["max_episode_steps"] = spec.max_episode_steps;
  d["reward_threshold"] = spec.reward_threshold ? py::object(py::float_(*spec.reward_threshold))
                                                : py::object(py::none());
  d["state_names"] = spec.state_names;
  d["state_low"] = Values(spec.state_low);
  d["state_high"] = Values(spec.state_high);
  d["action_type"] = std::string(envs::ToString(spec.action_space.type));
  d["num_actions"] = spec.action_space.num_choices;
  d["action_low"] = Values(spec.action_space.low);
  d["action_high"] = Values(spec.action_space.high);
  d["control_name"] = spec.control_name;
  d["control_unit"] = spec.control_unit;
  d["control_limit"] = spec.control_limit;
  d["observation_names"] = spec.observation_names;
  d["observation_low"] = Values(spec.observation_low);
  d["observation_high"] = Values(spec.observation_high);
  d["float32_observation"] = spec.float32_observation;
  std::vector<std::string> effects;
  for (envs::Effect effect : spec.effects) effects.emplace_back(envs::ToString(effect));
  d["effects"] = effects;
  d["effects_act_on"] = spec.effects_act_on;
  return d;
}

// {name: magnitude} -> Effects; unknown names and out-of-range values are the library's errors.
envs::Effects EffectsFromDict(const std::map<std::string, double>& values) {
  envs::Effects effects;
  for (const auto& [name, value] : values) effects.Set(envs::ParseEffectName(name), value);
  effects.Validate();
  return effects;
}

std::map<std::string, double> EffectsDict(const envs::Effects& effects) {
  std::map<std::string, double> out;
  for (envs::Effect effect : effects.active()) out[envs::ToString(effect)] = effects.Get(effect);
  return out;
}

py::list TrueModelList(const envs::Task& task, const envs::Effects& effects) {
  py::list out;
  for (const envs::TrueTerm& term : task.TrueModel(effects)) {
    out.append(py::make_tuple(term.state, term.term, term.coefficient));
  }
  return out;
}

py::tuple Step(envs::Env& env, py::handle action) {
  const Eigen::VectorXd a = ToVector(action, "action", env.spec().action_dim());
  Eigen::VectorXd observation(env.spec().observation_dim());
  const envs::StepResult result = env.Step(a, observation);
  return py::make_tuple(ToNumpy(observation), result.reward, result.terminated, result.truncated,
                        std::string(envs::ToString(result.status)), env.last_message());
}

}  // namespace

// sindy.record: envs::Record, the rows `sindy record` writes (columns, values with NaN for the
// empty cells of each episode's last row, per-episode summaries).
py::tuple Record(const std::string& env, int steps, int episodes, std::uint64_t seed,
                 const std::string& policy, py::object explore, py::object period,
                 py::object amplitude, py::object init_state, py::object actions,
                 const std::map<std::string, double>& effects) {
  envs::RecordOptions options;
  options.steps = steps;
  options.episodes = episodes;
  options.seed = seed;
  options.exploration.kind = policy;
  if (!explore.is_none()) options.exploration.explore = py::cast<double>(explore);
  if (!period.is_none()) options.exploration.period = py::cast<int>(period);
  if (!amplitude.is_none()) options.exploration.amplitude = py::cast<double>(amplitude);
  if (!init_state.is_none()) {
    options.init_state = py::cast<Eigen::VectorXd>(init_state);
  }
  if (!actions.is_none()) {
    const Eigen::MatrixXd rows = py::cast<Eigen::MatrixXd>(actions);
    for (Eigen::Index r = 0; r < rows.rows(); ++r) options.actions.push_back(rows.row(r));
  }
  options.effects = EffectsFromDict(effects);
  envs::Recording recording;
  {
    py::gil_scoped_release release;
    recording = envs::Record(env, options);
  }
  py::list summaries;
  for (const envs::EpisodeSummary& e : recording.episodes) {
    py::dict d;
    d["steps"] = e.steps;
    d["return"] = e.total_reward;
    d["terminated"] = e.terminated;
    d["truncated"] = e.truncated;
    summaries.append(d);
  }
  return py::make_tuple(recording.columns, recording.values, summaries);
}

void BindEnvs(py::module_& m) {
  m.def("record", &Record, py::arg("env"), py::arg("steps"), py::arg("episodes"), py::arg("seed"),
        py::arg("policy"), py::arg("explore"), py::arg("period"), py::arg("amplitude"),
        py::arg("init_state"), py::arg("actions"), py::arg("effects"));
  m.def("env_ids", &envs::EnvIds, "The Gymnasium ids of the four envs.");
  m.def(
      "resolve_env_id", [](const std::string& name) { return envs::ResolveEnvId(name); },
      py::arg("name"));
  m.def(
      "env_spec", [](const std::string& name) { return SpecDict(envs::GetTask(name).spec()); },
      py::arg("name"));
  m.def(
      "true_model",
      [](const std::string& name, const std::map<std::string, double>& effects) {
        return TrueModelList(envs::GetTask(name), EffectsFromDict(effects));
      },
      py::arg("name"), py::arg("effects") = std::map<std::string, double>{},
      "The exact discrete-time model as (state, term, coefficient) tuples; empty where the env "
      "is not exactly representable.");
  m.def(
      "parse_effects",
      [](const std::vector<std::string>& assignments) {
        envs::Effects effects;
        for (const std::string& text : assignments) envs::ParseEffectAssignment(text, effects);
        return EffectsDict(effects);
      },
      py::arg("assignments"), "NAME=VALUE strings (the --effect syntax) as a dict.");

  py::class_<envs::Env, std::unique_ptr<envs::Env>>(m, "Env",
                                                    "An episode of a real env; use sindy.make.")
      .def_property_readonly("spec", [](const envs::Env& env) { return SpecDict(env.spec()); })
      .def_property_readonly("effects",
                             [](const envs::Env& env) { return EffectsDict(env.effects()); })
      .def(
          "reset_seeded",
          [](envs::Env& env, std::uint64_t seed) {
            env.Reset(seed);
            return ToNumpy(env.observation());
          },
          py::arg("seed"),
          "The library's own seeded reset (std::mt19937_64), for envs without a numpy reset.")
      .def(
          "reset_to_state",
          [](envs::Env& env, py::handle state) {
            env.ResetToState(ToVector(state, "state", env.spec().state_dim()));
            return ToNumpy(env.observation());
          },
          py::arg("state"))
      .def("step", &Step, py::arg("action"),
           "(observation, reward, terminated, truncated, status, message)")
      .def(
          "true_step",
          [](envs::Env& env, py::handle state, py::handle action) {
            Eigen::VectorXd next(env.spec().state_dim());
            const envs::StepResult r =
                env.TrueStep(ToVector(state, "state", env.spec().state_dim()),
                             ToVector(action, "action", env.spec().action_dim()), next);
            return py::make_tuple(ToNumpy(next), r.reward, r.terminated);
          },
          py::arg("state"), py::arg("action"))
      .def("true_model",
           [](const envs::Env& env) { return TrueModelList(env.task(), env.effects()); })
      .def(
          "control",
          [](const envs::Env& env, py::handle action) {
            const Eigen::VectorXd a = ToVector(action, "action", env.spec().action_dim());
            env.task().CheckAction(a);
            return env.task().Control(a)[0];
          },
          py::arg("action"), "The nominal control (force or torque) the dynamics see.")
      .def_property_readonly("state", [](const envs::Env& env) { return ToNumpy(env.state()); })
      .def_property_readonly(
          "observation",
          [](const envs::Env& env) {
            if (env.state().size() == 0) {
              throw std::runtime_error(env.spec().id + ": no observation before the first reset");
            }
            return ToNumpy(env.observation());
          })
      .def_property_readonly("elapsed_steps", &envs::Env::elapsed_steps)
      .def_property_readonly("terminated", &envs::Env::terminated)
      .def_property("max_episode_steps", &envs::Env::max_episode_steps,
                    &envs::Env::set_max_episode_steps);

  m.def(
      "make_env",
      [](const std::string& name, const std::map<std::string, double>& effects) {
        return envs::MakeEnv(name, EffectsFromDict(effects));
      },
      py::arg("name"), py::arg("effects") = std::map<std::string, double>{});
}

}  // namespace sindy_python
