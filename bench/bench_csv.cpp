// CSV throughput against the machine's own limit. The table is what `sindy record` and most
// loggers write: a time column and five signals as shortest round-trip doubles (≈ 19 characters a
// field), 10^5 rows = 10.4 MB (the 12 MB case of a 10^5-sample fit) and 10^6 rows = 105 MB.
//
//   build/bench/bench_csv --benchmark_counters_tabular=true
//
// BM_Scan is the limit: one memchr per line and one std::from_chars per field into a buffer that
// is reused, with no check at all (it accepts anything from_chars does). BM_ParseCsv is
// sysid::ParseCsv on the same bytes in memory, with every check it makes (encoding, ragged rows,
// blanks, comments, finite numbers, field positions for messages) and a fresh table each time;
// "of_scan" is its rate as a share of BM_Scan's, measured in the same run. BM_ReadCsv adds opening
// and mapping the file (from the page cache). Rates are in bytes of text per second of wall time:
// ParseCsv reads a text of 4 MiB or more in two halves on two threads (when there are two), so
// its CPU time is not its duration.
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <Eigen/Core>
#include <charconv>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "bench_main.hpp"
#include "sysid/csv.hpp"

namespace {

constexpr int kNumColumns = 6;

Eigen::MatrixXd Values(long rows) {
  std::mt19937_64 generator(1);
  std::normal_distribution<double> signal(0.0, 3.0);
  Eigen::MatrixXd v(rows, kNumColumns);
  for (long r = 0; r < rows; ++r) {
    v(r, 0) = 0.001 * static_cast<double>(r);
    for (int c = 1; c < kNumColumns; ++c) v(r, c) = signal(generator);
  }
  return v;
}

const std::vector<std::string>& Names() {
  static const std::vector<std::string> names = {"t", "a", "b", "c", "d", "u"};
  return names;
}

const std::string& Text(long rows) {
  static std::map<long, std::string> texts;
  auto it = texts.find(rows);
  if (it == texts.end()) it = texts.emplace(rows, sysid::FormatCsv(Names(), Values(rows))).first;
  return it->second;
}

// The limit: lines by memchr, fields by from_chars (which stops at the comma), no checks.
long Scan(std::string_view text, std::vector<double>& out) {
  const char* p = text.data() + text.find('\n') + 1;
  const char* const end = text.data() + text.size();
  long k = 0;
  while (p < end) {
    const char* line_end = static_cast<const char*>(std::memchr(p, '\n', end - p));
    if (line_end == nullptr) line_end = end;
    while (p < line_end) {
      double value = 0.0;
      const std::from_chars_result result = std::from_chars(p, line_end, value);
      out[static_cast<std::size_t>(k++)] = value;
      p = result.ptr + 1;
    }
    p = line_end + 1;
  }
  return k;
}

// Seconds per scan of `rows` rows: the fastest of 10 (the limit is a best case).
double ScanSeconds(long rows) {
  static std::map<long, double> cache;
  if (auto it = cache.find(rows); it != cache.end()) return it->second;
  const std::string& text = Text(rows);
  std::vector<double> out(static_cast<std::size_t>(rows * kNumColumns + kNumColumns));
  double best = 1e30;
  for (int rep = 0; rep < 10; ++rep) {
    const auto start = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(Scan(text, out));
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
                              .count());
  }
  return cache.emplace(rows, best).first->second;
}

void SetRates(benchmark::State& state, long rows, double seconds_per_iteration) {
  const std::string& text = Text(rows);
  state.SetBytesProcessed(state.iterations() * static_cast<long>(text.size()));
  state.counters["text_MB"] = static_cast<double>(text.size()) / 1e6;
  state.counters["scan_MB/s"] = static_cast<double>(text.size()) / ScanSeconds(rows) / 1e6;
  state.counters["of_scan"] = ScanSeconds(rows) / seconds_per_iteration;
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void BM_Scan(benchmark::State& state) {
  const long rows = state.range(0);
  const std::string& text = Text(rows);
  std::vector<double> out(static_cast<std::size_t>(rows * kNumColumns + kNumColumns));
  for (auto _ : state) benchmark::DoNotOptimize(Scan(text, out));
  state.SetBytesProcessed(state.iterations() * static_cast<long>(text.size()));
}
BENCHMARK(BM_Scan)->Arg(38'000)->Arg(100'000)->Arg(1'000'000)->Unit(benchmark::kMillisecond);

void BM_ParseCsv(benchmark::State& state) {
  const long rows = state.range(0);
  const std::string& text = Text(rows);
  double seconds = 0.0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    sysid::Table table = sysid::ParseCsv(text, "bench.csv");
    benchmark::DoNotOptimize(table.values.data());
    seconds += SecondsSince(start);
  }
  SetRates(state, rows, seconds / static_cast<double>(state.iterations()));
}
// 38,000 rows (3.95 MB) stay under ParseCsv's 4 MiB split: its one-thread rate.
BENCHMARK(BM_ParseCsv)->Arg(38'000)->Arg(100'000)->Arg(1'000'000)->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_ReadCsv(benchmark::State& state) {
  const long rows = state.range(0);
  const auto path = std::filesystem::temp_directory_path() /
                    ("bench_csv_" + std::to_string(::getpid()) + ".csv");
  {
    const std::string& text = Text(rows);
    sysid::WriteFileAtomically(path, text);
  }
  double seconds = 0.0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    sysid::Table table = sysid::ReadCsv(path);
    benchmark::DoNotOptimize(table.values.data());
    seconds += SecondsSince(start);
  }
  std::filesystem::remove(path);
  SetRates(state, rows, seconds / static_cast<double>(state.iterations()));
}
BENCHMARK(BM_ReadCsv)->Arg(100'000)->Arg(1'000'000)->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_FormatCsv(benchmark::State& state) {
  const Eigen::MatrixXd values = Values(state.range(0));
  long bytes = 0;
  for (auto _ : state) {
    const std::string text = sysid::FormatCsv(Names(), values);
    bytes = static_cast<long>(text.size());
    benchmark::DoNotOptimize(text.data());
  }
  state.SetBytesProcessed(state.iterations() * bytes);
}
BENCHMARK(BM_FormatCsv)->Arg(100'000)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) { return bench::RunWithToolHeapPolicy(argc, argv); }
