// SAC network updates per second at the reference size (two hidden layers of 256, batch 256) on
// Pendulum's dimensions (3 observations, 1 action), one thread, against the float matrix-multiply
// rate of this machine measured in the same run; the end-to-end rate of `sindy train --agent sac`
// (env step, action, replay, one update per step); discrete SAC's update on CartPole's
// dimensions; and the cost of one step of each env's learned SINDy model (LearnedModelEnv::Step:
// the model, state limits, reward, termination), against which a Dyna-SINDy training step (one
// model step + one update) is almost all update.
//
//   build/bench/bench_rl --benchmark_counters_tabular=true
//
// Counters: updates/s; GFLOP/s, the arithmetic rate implied by the GEMM work of one update
// (counted from the layer sizes below); of_gemm, that rate as a share of the 256 × 256 × 256 float
// GEMM rate (the shape of the hidden layers), measured in the same loop, between the updates
// (gemm_GFLOP/s); BM_GemmFloat shows the same rate as its own row.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <random>

#include "bench_main.hpp"
#include "envs/env.hpp"
#include "rl/dyna.hpp"
#include "rl/sac.hpp"

namespace {

// 2·B·Σ s_l s_{l+1}: the multiply-adds of one forward pass (the bias and activations are O(B·s)).
double ForwardFlops(const std::vector<int>& sizes, int batch) {
  double flops = 0.0;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l) flops += 2.0 * batch * sizes[l] * sizes[l + 1];
  return flops;
}

// One Sac::Update: actor forward on o' and on o (2 F_a), the two target critics (2 F_c), the two
// critics forward + parameter backward (dW and dX except the first layer's dX: ≈ 3 F_c each), the
// two critics forward + input backward on (o, ã) (2 F_c each), the actor's parameter backward
// (≈ 2 F_a).
double UpdateFlops(int obs_dim, int action_dim, int hidden, int batch) {
  const double actor = ForwardFlops({obs_dim, hidden, hidden, 2 * action_dim}, batch);
  const double critic = ForwardFlops({obs_dim + action_dim, hidden, hidden, 1}, batch);
  return 4.0 * actor + 2.0 * critic + 2.0 * 3.0 * critic + 2.0 * 2.0 * critic;
}

// 10,000 transitions with standard-normal observations and a one-component action: tanh of a
// normal draw (continuous) or alternating indices 0, 1 (discrete).
rl::ReplayBuffer RandomBuffer(int obs_dim, bool discrete, std::mt19937_64& rng) {
  rl::ReplayBuffer buffer(100000, obs_dim, 1);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::VectorXd obs(obs_dim), next(obs_dim), action(1);
  for (int i = 0; i < 10000; ++i) {
    for (int k = 0; k < obs_dim; ++k) {
      obs[k] = normal(rng);
      next[k] = normal(rng);
    }
    action[0] = discrete ? i % 2 : std::tanh(normal(rng));
    buffer.Add(obs, action, -obs.squaredNorm(), next, false, false);
  }
  return buffer;
}

void BM_SacUpdate(benchmark::State& state) {
  const int hidden = static_cast<int>(state.range(0));
  const int batch_size = static_cast<int>(state.range(1));
  rl::SacOptions options;
  options.hidden = {hidden, hidden};
  options.batch_size = batch_size;
  rl::Sac agent(3, Eigen::VectorXd::Constant(1, -2), Eigen::VectorXd::Constant(1, 2), options, 1);
  std::mt19937_64 rng(2);
  rl::ReplayBuffer buffer = RandomBuffer(3, false, rng);
  rl::Batch batch;
  // The machine's speed drifts by 10-20% over seconds here (a shared virtual machine), so the
  // GEMM rate the update is compared with is measured in the same loop: after every update, one
  // product to bring its operands back into the cache (untimed), then two timed 256 × 256 × 256
  // products, at the hot-cache rate BM_GemmFloat measures.
  Eigen::MatrixXf a = Eigen::MatrixXf::Random(256, 256), b = Eigen::MatrixXf::Random(256, 256);
  Eigen::MatrixXf c(256, 256);
  double seconds = 0.0;
  double gemm_seconds = 0.0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    buffer.Sample(batch_size, rng, batch);
    benchmark::DoNotOptimize(agent.Update(batch));
    const auto between_update = std::chrono::steady_clock::now();
    c.noalias() = a * b;  // untimed: brings a, b and c back into the cache the update used
    benchmark::DoNotOptimize(c.data());
    const auto between = std::chrono::steady_clock::now();
    for (int k = 0; k < 2; ++k) {
      c.noalias() = a * b;
      benchmark::DoNotOptimize(c.data());
    }
    const auto end = std::chrono::steady_clock::now();
    const double update_seconds = std::chrono::duration<double>(between_update - start).count();
    seconds += update_seconds;
    gemm_seconds += std::chrono::duration<double>(end - between).count();
    state.SetIterationTime(update_seconds);
  }
  const double gemm_rate =
      2.0 * 2.0 * 256.0 * 256.0 * 256.0 * static_cast<double>(state.iterations()) / gemm_seconds;
  const double flops = UpdateFlops(3, 1, hidden, batch_size);
  const double per_update = seconds / static_cast<double>(state.iterations());
  state.counters["updates/s"] = 1.0 / per_update;
  state.counters["GFLOP/s"] = flops / per_update * 1e-9;
  state.counters["of_gemm"] = flops / per_update / gemm_rate;
  state.counters["gemm_GFLOP/s"] = gemm_rate * 1e-9;
}
BENCHMARK(BM_SacUpdate)->Args({256, 256})->Args({64, 256})->UseManualTime()->Unit(benchmark::kMillisecond);

// `sindy train --env Pendulum-v1 --agent sac` end to end, after its learning_starts: each training
// step is an env step, an action from the actor (batch 1), a replay insertion and one update at
// 256 × 256, batch 256; evaluation is left out (eval_interval beyond the run). One iteration is
// one Trainer run of learning_starts + 500 steps; the rate counts the 500 steps with updates, from
// the run's wall time minus that of a run of learning_starts steps alone.
double TrainSeconds(long steps, long learning_starts) {
  auto env = envs::MakeEnv("Pendulum-v1");
  rl::TrainOptions options = rl::EnvTrainOptions(env->spec(), rl::AgentKind::kSac);
  options.total_steps = steps;
  options.learning_starts = learning_starts;
  options.eval_interval = 1000000;
  options.eval_episodes = 1;
  rl::Trainer trainer(std::move(env), options, 0);
  const auto start = std::chrono::steady_clock::now();
  trainer.Run();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void BM_SacTrainStep(benchmark::State& state) {
  constexpr long kStarts = 256;
  constexpr long kUpdated = 500;
  Eigen::MatrixXf a = Eigen::MatrixXf::Random(256, 256), b = Eigen::MatrixXf::Random(256, 256);
  Eigen::MatrixXf c(256, 256);
  double updated_seconds = 0.0;
  double gemm_seconds = 0.0;
  for (auto _ : state) {
    const double with_updates = TrainSeconds(kStarts + kUpdated, kStarts);
    const double without = TrainSeconds(kStarts, kStarts);
    updated_seconds += with_updates - without;
    state.SetIterationTime(with_updates);
    const auto start = std::chrono::steady_clock::now();  // the GEMM rate of the same moment
    for (int k = 0; k < 200; ++k) {
      c.noalias() = a * b;
      benchmark::DoNotOptimize(c.data());
    }
    gemm_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  const double iterations = static_cast<double>(state.iterations());
  const double gemm_rate = 200.0 * 2.0 * 256.0 * 256.0 * 256.0 * iterations / gemm_seconds;
  const double per_step = updated_seconds / (iterations * kUpdated);
  state.counters["steps/s"] = 1.0 / per_step;
  state.counters["of_gemm"] = UpdateFlops(3, 1, 256, 256) / per_step / gemm_rate;
}
BENCHMARK(BM_SacTrainStep)->UseManualTime()->Iterations(3)->Unit(benchmark::kMillisecond);

void BM_DiscreteSacUpdate(benchmark::State& state) {
  rl::SacOptions options;  // 256 × 256, batch 256
  rl::DiscreteSac agent(4, 2, options, 1);
  std::mt19937_64 rng(2);
  rl::ReplayBuffer buffer = RandomBuffer(4, true, rng);
  rl::Batch batch;
  for (auto _ : state) {
    buffer.Sample(options.batch_size, rng, batch);
    benchmark::DoNotOptimize(agent.Update(batch));
  }
  state.counters["updates/s"] = benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_DiscreteSacUpdate)->Unit(benchmark::kMillisecond);

// The env's SINDy model as `sindy train` fits it (seed 0, the env's defaults, 1 training step),
// stepped under uniformly random actions from resets of the env's distribution.
const char* const kEnvs[] = {"Pendulum-v1", "MountainCarContinuous-v0", "CartPole-v1",
                             "InvertedPendulum-v4"};
void BM_LearnedModelStep(benchmark::State& state) {
  const std::string id = kEnvs[state.range(0)];
  auto env = envs::MakeEnv(id);
  const envs::EnvSpec spec = env->spec();
  rl::TrainOptions options = rl::EnvTrainOptions(spec, rl::AgentKind::kDynaSindy);
  options.total_steps = 1;
  options.dyna.force_unvalidated = true;
  options.sac.hidden = {8};
  rl::Trainer trainer(std::move(env), options, 0);
  trainer.Run();
  const sysid::SparseModel model = *trainer.model();
  rl::ModelRegion region;
  region.low = Eigen::VectorXd::Constant(spec.state_dim(), -1e300);
  region.high = -region.low;
  rl::LearnedModelEnv model_env(envs::GetTask(id), model, region);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Eigen::VectorXd action(spec.action_dim());
  double reward = 0.0;
  bool terminated = false;
  model_env.Reset(rng);
  long steps = 0;
  for (auto _ : state) {
    for (int i = 0; i < spec.action_dim(); ++i) {
      action[i] = spec.action_space.type == envs::ActionType::kDiscrete
                      ? static_cast<double>(rng() % spec.action_space.num_choices)
                      : spec.action_space.low[i] +
                            (spec.action_space.high[i] - spec.action_space.low[i]) * unit(rng);
    }
    if (model_env.Step(action, reward, terminated) != rl::ModelStepStatus::kOk || terminated ||
        ++steps % 1000 == 0) {
      model_env.Reset(rng);
    }
    benchmark::DoNotOptimize(reward);
  }
  state.SetLabel(id + ", " + std::to_string(model.num_nonzero()) + " terms");
  state.counters["steps/s"] = benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_LearnedModelStep)->DenseRange(0, 3);

void BM_GemmFloat(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  std::mt19937_64 rng(3);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  Eigen::MatrixXf a(n, n), b(n, n), c(n, n);
  for (long i = 0; i < a.size(); ++i) {
    a.data()[i] = normal(rng);
    b.data()[i] = normal(rng);
  }
  for (auto _ : state) {
    c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * n * n * n * 1e-9,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_GemmFloat)->Arg(256)->Arg(512);

}  // namespace

int main(int argc, char** argv) { return bench::RunWithToolHeapPolicy(argc, argv); }
