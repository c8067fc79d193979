// The hot paths of identification, on synthetic data of a 4-state, 1-control system with a
// degree-3 polynomial library (56 terms): Θ assembly, the normal equations, the full STLSQ fit, and
// a 1000-step simulation of a fitted model (CVODE BDF, ERK and the automatic choice), and the weak
// form's fit against the strong form's on 10^5 samples of Lorenz. Single thread.
//
//   build/bench/bench_sysid --benchmark_counters_tabular=true
//
// Counters: samples/s, and for the fit the arithmetic rate of forming ΘᵀΘ (N·F(F+1) flops for the
// lower triangle) as a fraction of this machine's dense matrix-multiply rate (BM_Gemm, 512³).
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <chrono>
#include <map>
#include <random>
#include <string>

#include "bench_main.hpp"
#include "integrators/rk4.hpp"
#include "sysid/fit.hpp"

namespace {

const std::vector<std::string> kVariables{"a", "b", "c", "d", "u"};

// Inputs uniform in [-1, 1]⁵, targets Θ Ξ with a sparse Ξ (4 non-zeros per state) plus noise.
struct Synthetic {
  sysid::Library library = sysid::PolynomialLibrary(kVariables, 3);
  Eigen::MatrixXd inputs;
  Eigen::MatrixXd targets;
};

const Synthetic& Data(long n) {
  static std::map<long, Synthetic> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return it->second;
  Synthetic s;
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> dist(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 1e-3);
  s.inputs.resize(n, 5);
  for (Eigen::Index i = 0; i < s.inputs.size(); ++i) s.inputs.data()[i] = dist(rng);
  const Eigen::MatrixXd theta = sysid::EvaluateLibrary(s.library, kVariables, s.inputs);
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(56, 4);
  for (int k = 0; k < 4; ++k) {
    for (int r = 0; r < 4; ++r) xi((7 * k + 11 * r + 1) % 56, k) = 0.5 + 0.25 * r;
  }
  s.targets = theta * xi;
  for (Eigen::Index i = 0; i < s.targets.size(); ++i) s.targets.data()[i] += noise(rng);
  return cache.emplace(n, std::move(s)).first->second;
}

double GemmFlopsPerSecond() {
  static double rate = [] {
    const int n = 512;
    Eigen::MatrixXd a = Eigen::MatrixXd::Constant(n, n, 0.5), b = a, c(n, n);
    c.noalias() = a * b;  // warm up
    const auto start = std::chrono::steady_clock::now();
    const int reps = 8;
    for (int r = 0; r < reps; ++r) {
      c.noalias() = a * b;
      benchmark::DoNotOptimize(c.data());
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return 2.0 * n * n * n * reps / seconds;
  }();
  return rate;
}

void BM_Gemm(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(GemmFlopsPerSecond());
  state.counters["GFLOP/s"] = GemmFlopsPerSecond() / 1e9;
}

void BM_ThetaAssembly(benchmark::State& state) {
  const Synthetic& s = Data(state.range(0));
  Eigen::MatrixXd theta;
  const sysid::CompiledExpressions compiled(s.library.terms(), kVariables);
  for (auto _ : state) {
    compiled.EvaluateColumns(s.inputs, theta);
    benchmark::DoNotOptimize(theta.data());
  }
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(state.range(0)), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_NormalEquations(benchmark::State& state) {
  const Synthetic& s = Data(state.range(0));
  for (auto _ : state) {
    const auto normal = sysid::AssembleNormalEquations(s.library, kVariables, s.inputs, s.targets);
    benchmark::DoNotOptimize(normal.gram.data());
  }
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(state.range(0)), benchmark::Counter::kIsIterationInvariantRate);
}

// The whole fit as `sindy fit` runs it: Θ streamed into ΘᵀΘ, then STLSQ on the 56 × 56 system.
void BM_StlsqFit(benchmark::State& state) {
  const Synthetic& s = Data(state.range(0));
  sysid::StlsqOptions options;
  options.threshold = 0.05;
  double seconds = 0.0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    const auto normal = sysid::AssembleNormalEquations(s.library, kVariables, s.inputs, s.targets);
    const auto fit = sysid::FitStlsq(normal, options);
    benchmark::DoNotOptimize(fit.coefficients.data());
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  const double f = 56.0;
  const double flops = static_cast<double>(state.range(0)) * f * (f + 1.0);
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(state.range(0)), benchmark::Counter::kIsIterationInvariantRate);
  const double rate = flops * static_cast<double>(state.iterations()) / seconds;
  state.counters["GFLOP/s"] = rate / 1e9;
  state.counters["of_gemm"] = rate / GemmFlopsPerSecond();
}

// 10^5 samples of Lorenz (dt = 0.001 s, one 100 s trajectory, RK4 with 4 steps per sample) with
// 1% measurement noise: what the weak form is for.
const sysid::Trajectory& LorenzRecording() {
  static const sysid::Trajectory data = [] {
    const integrators::FunctionOde lorenz(
        3, 0,
        [](double, const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>&,
           Eigen::Ref<Eigen::VectorXd> dxdt) {
          dxdt[0] = 10.0 * (x[1] - x[0]);
          dxdt[1] = x[0] * (28.0 - x[2]) - x[1];
          dxdt[2] = x[0] * x[1] - 8.0 / 3.0 * x[2];
        });
    const long n = 100000;
    const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(n, 0.0, 0.001 * (n - 1));
    integrators::Rk4Options rk4;
    rk4.max_step = 0.00025;
    const auto run = integrators::Rk4Integrator(rk4).Integrate(
        lorenz, Eigen::Vector3d(-8.0, 7.0, 27.0), times, Eigen::MatrixXd(n, 0));
    sysid::Trajectory t;
    t.source = "lorenz";
    t.state_names = {"x", "y", "z"};
    sysid::Episode e;
    e.t = run.times;
    e.x = run.states;
    e.u.resize(n, 0);
    std::mt19937_64 rng(2);
    std::normal_distribution<double> noise(0.0, 0.08);  // ~1% of each state's spread
    for (Eigen::Index i = 0; i < e.x.size(); ++i) e.x.data()[i] += noise(rng);
    t.episodes.push_back(std::move(e));
    return t;
  }();
  return data;
}

// The strong form (fd4, as --derivative auto picks it here) and the weak form (its defaults) on
// the same 10^5 samples, timed alternately in one loop so that both see the same machine state.
// Arg: the library's degree (poly:2 = 10 terms, poly:3 = 20, poly:4 = 35).
void BM_WeakVsStrong(benchmark::State& state) {
  const sysid::Trajectory& data = LorenzRecording();
  const sysid::Library library =
      sysid::LibraryFromSpec("poly:" + std::to_string(state.range(0)), data.state_names, {});
  sysid::FitOptions strong;
  strong.derivative = sysid::ParseDerivativeSpec("fd4");
  strong.stlsq.threshold = 0.5;
  sysid::FitOptions weak = strong;
  weak.weak = true;
  double strong_seconds = 0.0, weak_seconds = 0.0;
  long rows = 0;
  for (auto _ : state) {
    auto start = std::chrono::steady_clock::now();
    const auto s = sysid::FitModel(data, library, strong);
    benchmark::DoNotOptimize(s.model.coefficients().data());
    auto middle = std::chrono::steady_clock::now();
    const auto w = sysid::FitModel(data, library, weak);
    benchmark::DoNotOptimize(w.model.coefficients().data());
    auto end = std::chrono::steady_clock::now();
    strong_seconds += std::chrono::duration<double>(middle - start).count();
    weak_seconds += std::chrono::duration<double>(end - middle).count();
    rows = w.num_samples;
  }
  const double iterations = static_cast<double>(state.iterations());
  state.counters["strong_ms"] = 1e3 * strong_seconds / iterations;
  state.counters["weak_ms"] = 1e3 * weak_seconds / iterations;
  state.counters["weak/strong"] = weak_seconds / strong_seconds;
  state.counters["weak_rows"] = static_cast<double>(rows);
}

// STLSQ alone, from precomputed normal equations: the cost that does not grow with N.
void BM_StlsqSolveOnly(benchmark::State& state) {
  const Synthetic& s = Data(10000);
  const auto normal = sysid::AssembleNormalEquations(s.library, kVariables, s.inputs, s.targets);
  sysid::StlsqOptions options;
  options.threshold = 0.05;
  for (auto _ : state) {
    const auto fit = sysid::FitStlsq(normal, options);
    benchmark::DoNotOptimize(fit.coefficients.data());
  }
}

// A 1000-sample simulation of a 4-state model with a control held over each sample, as
// `sindy simulate` runs it (SparseModel::Simulate): two coupled damped oscillators with a cubic
// spring, x' = v, v' = -x - 0.2 v - 0.5 x³ + u, ...
// Arg 0, the input: 0/1 a new control held over each sample (zero-order hold) at rtol 1e-6 / 1e-8;
// 2/3 the same controls interpolated linearly (no restarts) at rtol 1e-6 / 1e-8; 4 one control
// held over the whole run, rtol 1e-6. Arg 1, the method: 0 CVODE BDF, 1 ERK, 2 auto (the default).
// Counters: steps, rhs_evals, and max_error, the largest deviation of any state at any sample from
// a CVODE BDF run at rtol 1e-12 (atol 1e-14) of the same case.
void BM_Simulate1000(benchmark::State& state) {
  const sysid::Library lib = sysid::Library::FromStrings(
      {"a", "b", "c", "d", "u", "a^3", "c^3", "a*c"});
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(8, 4);
  xi(1, 0) = 1.0;                                              // a' = b
  xi(0, 1) = -1.0; xi(1, 1) = -0.2; xi(5, 1) = -0.5; xi(4, 1) = 1.0;  // b' = -a - 0.2b - 0.5a³ + u
  xi(3, 2) = 1.0;                                              // c' = d
  xi(2, 3) = -2.0; xi(3, 3) = -0.1; xi(6, 3) = -0.3; xi(7, 3) = 0.2;  // d' = -2c - 0.1d - 0.3c³ + 0.2ac
  const sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.01, {"a", "b", "c", "d"}, {"u"},
                                 lib, xi);
  const int n = 1001;
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(n, 0.0, 10.0);
  Eigen::MatrixXd controls(n, 1);
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> dist(-1.0, 1.0);
  for (int k = 0; k < n; ++k) controls(k, 0) = dist(rng);
  Eigen::VectorXd x0(4);
  x0 << 0.5, 0.0, -0.3, 0.1;
  using Method = integrators::AdaptiveOptions::Method;
  const Method methods[] = {Method::kBdf, Method::kErk, Method::kAuto};
  integrators::AdaptiveOptions options;
  options.method = methods[state.range(1)];
  options.relative_tolerance = state.range(0) % 2 == 0 ? 1e-6 : 1e-8;
  options.absolute_tolerance = options.relative_tolerance * 1e-2;
  if (state.range(0) == 2 || state.range(0) == 3) {
    options.control_hold = integrators::ControlHold::kLinear;
  }
  if (state.range(0) == 4) controls.setConstant(0.3);
  integrators::AdaptiveOptions tight = options;
  tight.method = Method::kBdf;
  tight.relative_tolerance = 1e-12;
  tight.absolute_tolerance = 1e-14;
  const Eigen::MatrixXd reference = model.Simulate(x0, times, controls, tight).states;
  integrators::SimulationResult result;
  for (auto _ : state) {
    result = model.Simulate(x0, times, controls, options);
    benchmark::DoNotOptimize(result.states.data());
  }
  if (!result.ok()) state.SkipWithError(result.message.c_str());
  state.counters["rhs_evals"] = static_cast<double>(result.rhs_evaluations);
  state.counters["steps"] = static_cast<double>(result.steps);
  state.counters["max_error"] = (result.states - reference).cwiseAbs().maxCoeff();
  const char* labels[] = {"zoh, rtol 1e-6", "zoh, rtol 1e-8", "linear, rtol 1e-6",
                          "linear, rtol 1e-8", "constant control, rtol 1e-6"};
  state.SetLabel(std::string(labels[state.range(0)]) + ", " +
                 integrators::ToString(options.method) + " -> " + result.method);
}

}  // namespace

BENCHMARK(BM_Gemm)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ThetaAssembly)->Arg(10000)->Arg(100000)->Arg(1000000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_NormalEquations)->Arg(10000)->Arg(100000)->Arg(1000000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StlsqFit)->Arg(10000)->Arg(100000)->Arg(1000000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StlsqSolveOnly)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_WeakVsStrong)->DenseRange(2, 4)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Simulate1000)->ArgsProduct({{0, 1, 2, 3, 4}, {0, 1, 2}})->Unit(benchmark::kMillisecond);
int main(int argc, char** argv) { return bench::RunWithToolHeapPolicy(argc, argv); }
