// Ceres refinement and ensemble bagging on a noisy forced, damped Duffing oscillator
// (x' = v, v' = −x − 0.2v − 0.5x³ + u; library poly:3 over x, v plus u, 11 terms, 5 non-zero):
//   BM_Refine/N:       RefineModel on N samples (segments of 20 intervals, 4 RK4 steps each),
//                      from the STLSQ fit; counters: LM iterations, samples/s.
//   BM_RefineCost/N:   one evaluation of the cost and its AD gradient (EvaluateRefineCost).
//   BM_Ensemble50/N:   FitEnsemble with 50 bootstrap members on N samples.
// Single thread.
//
//   build/bench/bench_refine --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include <cmath>
#include <map>
#include <random>

#include "sysid/ensemble.hpp"
#include "sysid/fit.hpp"
#include "sysid/refine.hpp"

namespace {

// N samples at dt = 0.05 (RK4, 10 steps per interval), Gaussian noise of 2% of each state's std.
const sysid::Trajectory& Data(long n) {
  static std::map<long, sysid::Trajectory> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return it->second;
  auto f = [](double x, double v, double u, double& dx, double& dv) {
    dx = v;
    dv = -x - 0.2 * v - 0.5 * x * x * x + u;
  };
  sysid::Episode e;
  e.t.resize(n);
  e.x.resize(n, 2);
  e.u.resize(n, 1);
  const double dt = 0.05;
  double x = 1.5, v = 0.0;
  for (long k = 0; k < n; ++k) {
    e.t[k] = k * dt;
    // Two incommensurate tones keep the forced response from settling on one orbit.
    e.u(k, 0) = std::sin(1.1 * e.t[k]) + 0.5 * std::sin(0.31 * e.t[k]);
    e.x(k, 0) = x;
    e.x(k, 1) = v;
    const double h = dt / 10;
    for (int s = 0; s < 10; ++s) {
      const double u = e.u(k, 0);
      double k1x, k1v, k2x, k2v, k3x, k3v, k4x, k4v;
      f(x, v, u, k1x, k1v);
      f(x + h / 2 * k1x, v + h / 2 * k1v, u, k2x, k2v);
      f(x + h / 2 * k2x, v + h / 2 * k2v, u, k3x, k3v);
      f(x + h * k3x, v + h * k3v, u, k4x, k4v);
      x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
      v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    }
  }
  std::mt19937 engine(5);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int j = 0; j < 2; ++j) {
    const double mean = e.x.col(j).mean();
    const double sd = std::sqrt((e.x.col(j).array() - mean).square().sum() / (n - 1));
    for (long k = 0; k < n; ++k) e.x(k, j) += 0.02 * sd * gauss(engine);
  }
  sysid::Trajectory t;
  t.source = "duffing";
  t.state_names = {"x", "v"};
  t.control_names = {"u"};
  t.episodes.push_back(std::move(e));
  return cache.emplace(n, std::move(t)).first->second;
}

sysid::Library Library() {
  return sysid::LibraryFromSpec("poly:3:x,v", {"x", "v"}, {"u"})
      .Concatenate(sysid::Library::FromStrings({"u"}));
}

sysid::FitOptions Options() {
  sysid::FitOptions options;
  options.derivative = sysid::ParseDerivativeSpec("savgol:15:3");
  options.stlsq.threshold = 0.1;
  return options;
}

void BM_Refine(benchmark::State& state) {
  const sysid::Trajectory& data = Data(state.range(0));
  const sysid::FitResult fit = sysid::FitModel(data, Library(), Options());
  int iterations = 0;
  for (auto _ : state) {
    const sysid::RefineResult refined = sysid::RefineModel(fit.model, data);
    iterations = refined.iterations;
    benchmark::DoNotOptimize(refined.final_cost);
  }
  state.counters["lm_iterations"] = iterations;
  state.counters["samples/s"] = benchmark::Counter(
      static_cast<double>(state.range(0)) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Refine)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);

void BM_RefineCost(benchmark::State& state) {
  const sysid::Trajectory& data = Data(state.range(0));
  const sysid::FitResult fit = sysid::FitModel(data, Library(), Options());
  for (auto _ : state) {
    const sysid::RefineCost cost = sysid::EvaluateRefineCost(fit.model, data);
    benchmark::DoNotOptimize(cost.cost);
  }
  state.counters["samples/s"] = benchmark::Counter(
      static_cast<double>(state.range(0)) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RefineCost)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);

void BM_Ensemble50(benchmark::State& state) {
  const sysid::Trajectory& data = Data(state.range(0));
  sysid::EnsembleOptions options;
  options.num_models = 50;
  for (auto _ : state) {
    const sysid::EnsembleResult ensemble = sysid::FitEnsemble(data, Library(), Options(), options);
    benchmark::DoNotOptimize(ensemble.mean.data());
  }
  state.counters["samples/s"] = benchmark::Counter(
      static_cast<double>(state.range(0)) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Ensemble50)->Arg(100000)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
