// The cost of one simulation: 1000 samples (dt = 0.01 s) of a 4-state nonlinear controlled system,
// as sysid and validation run it for every candidate model. CVODE (BDF and Adams, with and without
// the analytic Jacobian), ARKODE's explicit Dormand–Prince 5(4) (ERK), the automatic choice
// between ERK and BDF (AdaptiveIntegrator, the default of every simulation) and RK4. Time per
// iteration is time per simulation.
//
//   build/bench/bench_integrators --benchmark_counters_tabular=true
//
// The counters give the work per simulation: internal steps and right-hand-side evaluations;
// BM_Simulate1000 adds the accuracy (max_error, against CVODE BDF at rtol 1e-12) and a machine
// limit beside the time: rhs_ms, what the run's right-hand-side evaluations alone cost on this
// machine (rhs_evals × the time of one evaluation, BM_RhsEvaluation, measured in the same
// process). BM_SimulateStiff1000 is a stiff system, on which the automatic choice must pick BDF.

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <chrono>
#include <cmath>
#include <random>
#include <string>

#include "integrators/adaptive.hpp"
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

// ---- ERK, BDF and the automatic choice side by side ------------------------------------------

using AdaptiveMethod = integrators::AdaptiveOptions::Method;

// CVODE BDF at rtol 1e-12, atol 1e-14 on the same problem: the reference of max_error, independent
// of ERK. Its own error is ~1e-9 (it differs from ERK at rtol 1e-12 by 1.3e-9 with the held
// control, 7e-10 with the interpolated one), so a max_error of ~1e-9 means "as exact as the
// reference".
Eigen::MatrixXd Reference(const integrators::OdeSystem& system, const Eigen::VectorXd& x0,
                          const Eigen::VectorXd& times, const Eigen::MatrixXd& controls,
                          integrators::ControlHold hold) {
  integrators::AdaptiveOptions tight;
  tight.method = AdaptiveMethod::kBdf;
  tight.relative_tolerance = 1e-12;
  tight.absolute_tolerance = 1e-14;
  tight.max_steps_per_interval = 1000000;
  tight.control_hold = hold;
  return integrators::AdaptiveIntegrator(tight).Integrate(system, x0, times, controls).states;
}

// The time of one evaluation of the coupled pendulums' right-hand side [s], over states that vary
// (those of a simulated trajectory), measured once per process.
double RhsSeconds() {
  static const double seconds = [] {
    const Problem problem(false);
    const Eigen::MatrixXd states =
        Reference(problem.system, problem.x0, problem.times, problem.controls,
                  integrators::ControlHold::kZeroOrder);
    Eigen::VectorXd dxdt(4), x(4), u(1);
    double sink = 0.0;
    constexpr int kRepetitions = 2000;
    const auto start = std::chrono::steady_clock::now();
    for (int r = 0; r < kRepetitions; ++r) {
      for (Eigen::Index k = 0; k < states.rows(); ++k) {
        x = states.row(k).transpose();
        u[0] = problem.controls(k, 0);
        problem.system.Rhs(0.0, x, u, dxdt);
        sink += dxdt[1];
      }
    }
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    benchmark::DoNotOptimize(sink);
    return elapsed / (static_cast<double>(kRepetitions) * static_cast<double>(states.rows()));
  }();
  return seconds;
}

// One evaluation of f: the unit of rhs_ms.
void BM_RhsEvaluation(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(RhsSeconds());
  state.counters["ns_per_eval"] = RhsSeconds() * 1e9;
}
BENCHMARK(BM_RhsEvaluation)->Iterations(1);

// Arg 0, the method: 0 CVODE BDF, 1 ERK, 2 auto. Arg 1, the control: 0 a new random torque held
// over every sample (a restart at each), 1 the same torques interpolated linearly, 2 one torque
// held over the whole run. Arg 2: rtol 1e-6 (0) or 1e-8 (1), atol = rtol / 100.
void BM_Simulate1000(benchmark::State& state) {
  const AdaptiveMethod methods[] = {AdaptiveMethod::kBdf, AdaptiveMethod::kErk,
                                    AdaptiveMethod::kAuto};
  const Problem problem(state.range(1) == 2);
  integrators::AdaptiveOptions options;
  options.method = methods[state.range(0)];
  options.relative_tolerance = state.range(2) == 0 ? 1e-6 : 1e-8;
  options.absolute_tolerance = options.relative_tolerance * 1e-2;
  if (state.range(1) == 1) options.control_hold = integrators::ControlHold::kLinear;
  const Eigen::MatrixXd reference = Reference(problem.system, problem.x0, problem.times,
                                              problem.controls, options.control_hold);
  const integrators::AdaptiveIntegrator integrator(options);
  integrators::SimulationResult result;
  for (auto _ : state) {
    result = integrator.Integrate(problem.system, problem.x0, problem.times, problem.controls);
    benchmark::DoNotOptimize(result.states.data());
  }
  if (!result.ok()) state.SkipWithError(result.message.c_str());
  state.counters["steps"] = static_cast<double>(result.steps);
  state.counters["rhs_evals"] = static_cast<double>(result.rhs_evaluations);
  state.counters["max_error"] = (result.states - reference).cwiseAbs().maxCoeff();
  state.counters["rhs_ms"] = static_cast<double>(result.rhs_evaluations) * RhsSeconds() * 1e3;
  const char* controls[] = {"zoh", "linear", "constant"};
  state.SetLabel(std::string(controls[state.range(1)]) + ", rtol " +
                 (state.range(2) == 0 ? "1e-6" : "1e-8") + ", " +
                 integrators::ToString(options.method) + " -> " + result.method);
}
BENCHMARK(BM_Simulate1000)
    ->ArgsProduct({{0, 1, 2}, {0, 1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond);

// A stiff linear system with the same jumping input (1000 samples, dt = 0.01 s): a slow state
// x1' = −x1 + u and a fast one x2' = −1e5 (x2 − x1) that follows it, eigenvalues −1 and −1e5 1/s.
// ERK's steps are held to 3.3e-5 s by stability (300 per sample); the automatic choice must see
// that (stiffness index 1e5·0.01/3.3 = 303 > 10) and take BDF. Arg: the method as above.
void BM_SimulateStiff1000(benchmark::State& state) {
  const AdaptiveMethod methods[] = {AdaptiveMethod::kBdf, AdaptiveMethod::kErk,
                                    AdaptiveMethod::kAuto};
  const integrators::FunctionOde system(
      2, 1,
      [](double, const ConstRef& x, const ConstRef& u, Eigen::Ref<Eigen::VectorXd> dxdt) {
        dxdt[0] = -x[0] + u[0];
        dxdt[1] = -1e5 * (x[1] - x[0]);
      },
      [](double, const ConstRef&, const ConstRef&, Eigen::Ref<Eigen::MatrixXd> jacobian) {
        jacobian << -1.0, 0.0, 1e5, -1e5;
      });
  const Problem problem(false);
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(2);
  integrators::AdaptiveOptions options;
  options.method = methods[state.range(0)];
  options.relative_tolerance = 1e-6;
  options.absolute_tolerance = 1e-8;
  const Eigen::MatrixXd reference = Reference(system, x0, problem.times, problem.controls,
                                              options.control_hold);
  const integrators::AdaptiveIntegrator integrator(options);
  integrators::SimulationResult result;
  for (auto _ : state) {
    result = integrator.Integrate(system, x0, problem.times, problem.controls);
    benchmark::DoNotOptimize(result.states.data());
  }
  if (!result.ok()) state.SkipWithError(result.message.c_str());
  state.counters["steps"] = static_cast<double>(result.steps);
  state.counters["rhs_evals"] = static_cast<double>(result.rhs_evaluations);
  state.counters["max_error"] = (result.states - reference).cwiseAbs().maxCoeff();
  state.SetLabel(std::string("rtol 1e-6, ") + integrators::ToString(options.method) + " -> " +
                 result.method);
}
BENCHMARK(BM_SimulateStiff1000)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
