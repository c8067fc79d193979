// Stepping speed of the environments: steps per second (items_per_second) of Env::Step for each
// env, of the pure dynamics functions, of the model-based task functions the RL layer calls on
// learned-model states, and, as the floor for InvertedPendulum, two bare mj_step calls on the same
// model. Run: build/bench/bench_envs

#include <benchmark/benchmark.h>
#include <mujoco/mujoco.h>

#include <Eigen/Core>
#include <memory>
#include <stdexcept>
#include <string>

#include "envs/cartpole.hpp"
#include "envs/env.hpp"
#include "envs/inverted_pendulum.hpp"
#include "envs/mountain_car.hpp"
#include "envs/pendulum.hpp"

namespace {

// A bounded, deterministic action sequence that keeps each env away from termination for a while.
Eigen::VectorXd ActionFor(const envs::EnvSpec& spec, long k) {
  Eigen::VectorXd action(1);
  if (spec.action_space.type == envs::ActionType::kDiscrete) {
    action[0] = static_cast<double>(k % 2);
  } else {
    action[0] = (k % 2 == 0 ? 0.5 : -0.5) * spec.action_space.high[0];
  }
  return action;
}

// Env::Step with the observation written into a preallocated vector; the episode restarts from
// the same state on termination (rare: counted in the time).
void BM_EnvStep(benchmark::State& state, const std::string& name) {
  std::unique_ptr<envs::Env> env = envs::MakeEnv(name);
  const envs::EnvSpec& spec = env->spec();
  env->Reset(1);
  const Eigen::VectorXd start = env->state();
  const Eigen::VectorXd actions[2] = {ActionFor(spec, 0), ActionFor(spec, 1)};
  Eigen::VectorXd observation(spec.observation_dim());
  long k = 0;
  for (auto _ : state) {
    const envs::StepResult result = env->Step(actions[k & 1], observation);
    benchmark::DoNotOptimize(observation.data());
    if (result.terminated || result.truncated) env->ResetToState(start);
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK_CAPTURE(BM_EnvStep, cartpole, std::string("cartpole"));
BENCHMARK_CAPTURE(BM_EnvStep, pendulum, std::string("pendulum"));
BENCHMARK_CAPTURE(BM_EnvStep, mountaincar, std::string("mountaincar"));
BENCHMARK_CAPTURE(BM_EnvStep, invertedpendulum, std::string("invertedpendulum"));

// The pure dynamics of the classic envs (no episode bookkeeping, no checks).
void BM_CartPoleDynamics(benchmark::State& state) {
  Eigen::VectorXd s = Eigen::VectorXd::Zero(4);
  const envs::Effects effects;
  long k = 0;
  for (auto _ : state) {
    envs::CartPole::Dynamics(effects, s, (k & 1) ? 10.0 : -10.0, s);
    benchmark::DoNotOptimize(s.data());
    if ((++k & 255) == 0) s.setZero();  // stay in the region an episode visits
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_CartPoleDynamics);

void BM_PendulumDynamics(benchmark::State& state) {
  Eigen::VectorXd s(2);
  s << 0.5, 0.0;
  const envs::Effects effects;
  long k = 0;
  for (auto _ : state) {
    envs::Pendulum::Dynamics(effects, s, (k & 64) ? 1.0 : -1.0, s);
    benchmark::DoNotOptimize(s.data());
    if ((++k & 255) == 0) s << 0.5, 0.0;  // keep theta bounded: sin slows for large arguments
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PendulumDynamics);

// With every effect on: the cost of the hidden-effect path.
void BM_PendulumDynamicsWithEffects(benchmark::State& state) {
  Eigen::VectorXd s(2);
  s << 0.5, 0.0;
  const envs::Effects effects{
      .viscous = 0.1, .coulomb = 0.1, .drag = 0.1, .deadzone = 0.1, .saturation = 0.1, .bias = 0.1};
  long k = 0;
  for (auto _ : state) {
    envs::Pendulum::Dynamics(effects, s, (k & 64) ? 1.0 : -1.0, s);
    benchmark::DoNotOptimize(s.data());
    if ((++k & 255) == 0) s << 0.5, 0.0;  // keep theta bounded: sin slows for large arguments
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PendulumDynamicsWithEffects);

void BM_MountainCarDynamics(benchmark::State& state) {
  Eigen::VectorXd s(2);
  s << -0.5, 0.0;
  const envs::Effects effects;
  long k = 0;
  for (auto _ : state) {
    envs::MountainCar::Dynamics(effects, s, (k++ & 64) ? 1.0 : -1.0, s);
    benchmark::DoNotOptimize(s.data());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_MountainCarDynamics);

// What the RL layer evaluates per learned-model step: reward, termination and observation.
void BM_TaskFunctions(benchmark::State& state, const std::string& name) {
  const envs::Task& task = envs::GetTask(name);
  const envs::EnvSpec& spec = task.spec();
  Eigen::VectorXd s = Eigen::VectorXd::Constant(spec.state_dim(), 0.01);
  Eigen::VectorXd next = Eigen::VectorXd::Constant(spec.state_dim(), 0.02);
  const Eigen::VectorXd action = ActionFor(spec, 0);
  Eigen::VectorXd observation(spec.observation_dim());
  for (auto _ : state) {
    const double reward = task.Reward(s, action, next);
    const bool terminated = task.Terminated(next);
    task.Observe(next, observation);
    benchmark::DoNotOptimize(reward);
    benchmark::DoNotOptimize(terminated);
    benchmark::DoNotOptimize(observation.data());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK_CAPTURE(BM_TaskFunctions, cartpole, std::string("cartpole"));
BENCHMARK_CAPTURE(BM_TaskFunctions, pendulum, std::string("pendulum"));

// The floor for InvertedPendulum: two bare mj_step calls on the shipped model per env step.
void BM_TwoMjSteps(benchmark::State& state) {
  const std::string path = envs::FindModelFile(envs::kInvertedPendulumModel).string();
  char error[1000] = "";
  mjModel* model = mj_loadXML(path.c_str(), nullptr, error, sizeof error);
  if (model == nullptr) throw std::runtime_error(path + ": " + error);
  mjData* data = mj_makeData(model);
  data->qpos[1] = 0.01;
  mj_forward(model, data);
  long k = 0;
  for (auto _ : state) {
    data->ctrl[0] = (k++ & 1) ? 1.5 : -1.5;
    mj_step(model, data);
    mj_step(model, data);
    benchmark::DoNotOptimize(data->qpos);
    if (std::abs(data->qpos[1]) > 0.2) {
      mj_resetData(model, data);
      data->qpos[1] = 0.01;
      mj_forward(model, data);
    }
  }
  state.SetItemsProcessed(state.iterations());
  mj_deleteData(data);
  mj_deleteModel(model);
}
BENCHMARK(BM_TwoMjSteps);

}  // namespace

BENCHMARK_MAIN();
