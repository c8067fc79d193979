// CSV throughput: parsing 10^6 rows × 5 columns from memory (the text `sindy record` writes:
// shortest round-trip doubles), and formatting the same table. bytes_per_second is the rate in
// text bytes, so the "MB/s" figure compares directly with the 50 MB/s target.
//
//   build/bench/bench_csv

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <random>
#include <string>

#include "sysid/csv.hpp"

namespace {

constexpr long kNumRows = 1'000'000;
constexpr int kNumColumns = 5;

// t, then four signals of ordinary size with full-precision digits (≈ 19 characters a field).
const Eigen::MatrixXd& Values() {
  static const Eigen::MatrixXd values = [] {
    std::mt19937_64 generator(1);
    std::normal_distribution<double> signal(0.0, 3.0);
    Eigen::MatrixXd v(kNumRows, kNumColumns);
    for (long r = 0; r < kNumRows; ++r) {
      v(r, 0) = 0.01 * static_cast<double>(r);
      for (int c = 1; c < kNumColumns; ++c) v(r, c) = signal(generator);
    }
    return v;
  }();
  return values;
}

const std::vector<std::string>& Names() {
  static const std::vector<std::string> names = {"t", "theta", "theta_dot", "x", "x_dot"};
  return names;
}

const std::string& Text() {
  static const std::string text = sysid::FormatCsv(Names(), Values());
  return text;
}

void BM_ParseCsv(benchmark::State& state) {
  const std::string& text = Text();
  for (auto _ : state) {
    sysid::Table table = sysid::ParseCsv(text, "bench.csv");
    benchmark::DoNotOptimize(table.values.data());
  }
  state.SetBytesProcessed(state.iterations() * static_cast<long>(text.size()));
  state.counters["rows"] = static_cast<double>(kNumRows);
  state.counters["text_MB"] = static_cast<double>(text.size()) / 1e6;
}
BENCHMARK(BM_ParseCsv)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_FormatCsv(benchmark::State& state) {
  const Eigen::MatrixXd& values = Values();
  long bytes = 0;
  for (auto _ : state) {
    const std::string text = sysid::FormatCsv(Names(), values);
    bytes = static_cast<long>(text.size());
    benchmark::DoNotOptimize(text.data());
  }
  state.SetBytesProcessed(state.iterations() * bytes);
}
BENCHMARK(BM_FormatCsv)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
