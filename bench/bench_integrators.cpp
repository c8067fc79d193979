// The cost of one simulation: 1000 samples (dt = 0.01 s) of a 4-state nonlinear controlled system,
// as sysid and validation run it for every candidate model. CVODE (BDF and Adams, with and without
// the analytic Jacobian) and RK4. Time per iteration is time per simulation.
//
//   build/bench/bench_integrators
//
// The counters give the work per simulation: internal steps and right-hand-side evaluations.

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <cmath>
#include <random>

#include "integrators/cvode.hpp"
#include "integrators/rk4.hpp"

namespace {

using ConstRef = Eigen::Ref<const Eigen::VectorXd>;

constexpr int kNumSamples = 1000;
constexpr double kSampleTime = 0.01;  // [s]

// Two damped pendulums coupled by a torsion spring, the first driven by a torque u:
//   θ1' = ω1,  ω1' = −(g/l) sin θ1 − c ω1 + κ (θ2 − θ1) + u
//   θ2' = ω2,  ω2' = −(g/l) sin θ2 − c ω2 + κ (θ1 − θ2)
class CoupledPendulums final : public integrators::OdeSystem {
 public:
  int state_dim() const override { return 4; }
  int control_dim() const override { return 1; }
  void Rhs(double, const ConstRef& x, const ConstRef& u,
           Eigen::Ref<Eigen::VectorXd> dxdt) const override {
    dxdt[0] = x[1];
    dxdt[1] =
        -kGravityOverLength * std::sin(x[0]) - kDamping * x[1] + kSpring * (x[2] - x[0]) + u[0];
    dxdt[2] = x[3];
    dxdt[3] = -kGravityOverLength * std::sin(x[2]) - kDamping * x[3] + kSpring * (x[0] - x[2]);
  }
  bool has_jacobian() const override { return true; }
  void Jacobian(double, const ConstRef& x, const ConstRef&,
                Eigen::Ref<Eigen::MatrixXd> jacobian) const override {
    jacobian.setZero();
    jacobian(0, 1) = 1.0;
    jacobian(1, 0) = -kGravityOverLength * std::cos(x[0]) - kSpring;
    jacobian(1, 1) = -kDamping;
    jacobian(1, 2) = kSpring;
    jacobian(2, 3) = 1.0;
    jacobian(3, 0) = kSpring;
    jacobian(3, 2) = -kGravityOverLength * std::cos(x[2]) - kSpring;
    jacobian(3, 3) = -kDamping;
  }

 private:
  static constexpr double kGravityOverLength = 9.81;  // [1/s²]
  static constexpr double kDamping = 0.2;             // [1/s]
  static constexpr double kSpring = 2.0;              // [1/s²]
};

struct Problem {
  CoupledPendulums system;
  Eigen::VectorXd x0 = (Eigen::VectorXd(4) << 1.0, 0.0, -0.5, 0.0).finished();
  Eigen::VectorXd times =
      Eigen::VectorXd::LinSpaced(kNumSamples, 0.0, (kNumSamples - 1) * kSampleTime);
  Eigen::MatrixXd controls;
  // held = false: a new random torque in [−2, 2] at every sample (a restart each sample);
  // held = true: one constant torque (one run, no restarts).
  explicit Problem(bool held) : controls(kNumSamples, 1) {
    std::mt19937 generator(42);
    std::uniform_real_distribution<double> torque(-2.0, 2.0);
    for (int k = 0; k < kNumSamples; ++k) controls(k, 0) = held ? 0.5 : torque(generator);
  }
};

void Run(benchmark::State& state, const integrators::Integrator& integrator, bool held) {
  const Problem problem(held);
  integrators::SimulationResult result;
  for (auto _ : state) {
    result = integrator.Integrate(problem.system, problem.x0, problem.times, problem.controls);
    benchmark::DoNotOptimize(result.states.data());
  }
  if (!result.ok()) state.SkipWithError(result.message.c_str());
  state.counters["steps"] = static_cast<double>(result.steps);
  state.counters["rhs_evals"] = static_cast<double>(result.rhs_evaluations);
}

void Cvode(benchmark::State& state, integrators::CvodeOptions::Method method, bool use_jacobian,
           bool held, double relative_tolerance) {
  integrators::CvodeOptions options;
  options.method = method;
  options.use_jacobian = use_jacobian;
  options.relative_tolerance = relative_tolerance;
  options.absolute_tolerance = relative_tolerance * 1e-2;
  Run(state, integrators::CvodeIntegrator(options), held);
}

void Rk4(benchmark::State& state, double max_step, bool held) {
  integrators::Rk4Options options;
  options.max_step = max_step;
  Run(state, integrators::Rk4Integrator(options), held);
}

using Method = integrators::CvodeOptions::Method;

// Default tolerances (rtol 1e-8, atol 1e-10), a new control at every sample.
BENCHMARK_CAPTURE(Cvode, bdf_jacobian, Method::kBdf, true, false, 1e-8)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Cvode, bdf_difference_quotients, Method::kBdf, false, false, 1e-8)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Cvode, adams_jacobian, Method::kAdams, true, false, 1e-8)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Cvode, adams_difference_quotients, Method::kAdams, false, false, 1e-8)
    ->Unit(benchmark::kMicrosecond);
// Looser tolerances (rtol 1e-6), a new control at every sample.
BENCHMARK_CAPTURE(Cvode, bdf_jacobian_loose_tolerance, Method::kBdf, true, false, 1e-6)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Cvode, adams_jacobian_loose_tolerance, Method::kAdams, true, false, 1e-6)
    ->Unit(benchmark::kMicrosecond);
// One held control: a single run with no restarts, CVODE interpolating at the samples.
BENCHMARK_CAPTURE(Cvode, bdf_jacobian_held_control, Method::kBdf, true, true, 1e-8)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Cvode, adams_jacobian_held_control, Method::kAdams, true, true, 1e-8)
    ->Unit(benchmark::kMicrosecond);

// The fixed cost of one Integrate() call (SUNDIALS context, vector, matrix, solver and CVODE
// memory, created and freed once per call), measured on a single 0.01 s interval.
void CvodeSetup(benchmark::State& state) {
  const CoupledPendulums system;
  const Eigen::VectorXd x0 = Eigen::VectorXd::Constant(4, 0.1);
  const Eigen::VectorXd times = (Eigen::VectorXd(2) << 0.0, kSampleTime).finished();
  const Eigen::MatrixXd controls = Eigen::MatrixXd::Zero(2, 1);
  const integrators::CvodeIntegrator integrator;
  for (auto _ : state) {
    const integrators::SimulationResult result = integrator.Integrate(system, x0, times, controls);
    benchmark::DoNotOptimize(result.states.data());
  }
}
BENCHMARK(CvodeSetup)->Unit(benchmark::kMicrosecond);

// RK4 with one step per sample (h = 0.01 s) and with ten (h = 1 ms, the default).
BENCHMARK_CAPTURE(Rk4, h_10ms, 0.01, false)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(Rk4, h_1ms, 1e-3, false)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
