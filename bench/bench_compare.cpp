// `sindy compare` on 25,000 samples of a 2-state model: one-step, 10-step and 50-step windows
// and the free run (validation::Compare with its defaults), for a linear model and for the same
// model with a Coulomb friction term sign(v) (event location and sliding in every window and in
// the free run). Data: the simulated stick-slip drive (validation/stick_slip.hpp) at 1 kHz, with
// its exact velocity as the second state. Arguments: {0 linear, 1 with sign(v)} × {threads: 0
// automatic, 1}. The aim (README): under 0.3 s with and without sign terms.
//   build/bench/bench_compare --benchmark_counters_tabular=true

#include <benchmark/benchmark.h>

#include "bench_main.hpp"
#include "sysid/library.hpp"
#include "sysid/model.hpp"
#include "validation/compare.hpp"
#include "validation/stick_slip.hpp"

namespace {

struct Case {
  sysid::Trajectory data;
  sysid::SparseModel linear;
  sysid::SparseModel coulomb;
};

const Case& Data() {
  static const Case c = [] {
    validation::StickSlipOptions options;  // 25 s at 1 kHz: 25,001 samples
    Eigen::MatrixXd exact;
    sysid::Trajectory data = validation::SimulateStickSlip(options, &exact);
    data.state_names = {"x", "v"};
    data.episodes.front().x = exact;
    const sysid::Library library = sysid::Library::FromStrings({"v", "F", "sign(v)"});
    // x' = v; v' = (F − F_c sign(v) − c v)/m, and the same without the friction term.
    Eigen::MatrixXd with(3, 2), without(3, 2);
    const double m = options.mass;
    with << 1.0, -options.viscous / m, 0.0, 1.0 / m, 0.0, -options.coulomb / m;
    without = with;
    without(2, 1) = 0.0;
    return Case{data,
                sysid::SparseModel(sysid::TimeKind::kContinuous, 1e-3, {"x", "v"}, {"F"},
                                   library, without),
                sysid::SparseModel(sysid::TimeKind::kContinuous, 1e-3, {"x", "v"}, {"F"},
                                   library, with)};
  }();
  return c;
}

void BM_Compare25k(benchmark::State& state) {
  const Case& c = Data();
  const sysid::SparseModel& model = state.range(0) == 0 ? c.linear : c.coulomb;
  validation::CompareOptions options;
  options.prediction.threads = static_cast<int>(state.range(1));
  long substeps = 0;
  for (auto _ : state) {
    const validation::Comparison result = validation::Compare(model, c.data, options);
    substeps = result.rk4_substeps;
    benchmark::DoNotOptimize(result.states.front().simulation.rmse);
  }
  state.counters["samples"] = static_cast<double>(c.data.num_samples());
  state.counters["switches"] = model.switch_dim();
  state.counters["rk4_substeps"] = static_cast<double>(substeps);
}

}  // namespace

BENCHMARK(BM_Compare25k)
    ->ArgsProduct({{0, 1}, {0, 1}})
    ->ArgNames({"sign", "threads"})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
int main(int argc, char** argv) { return bench::RunWithToolHeapPolicy(argc, argv); }
