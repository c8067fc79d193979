#pragma once
// The main() of the Google Benchmark programs that time what the `sindy` command runs: the same
// heap policy first (sysid/memory.hpp), so that large arrays cost what they cost in the tool.
#include <benchmark/benchmark.h>

#include "sysid/memory.hpp"

namespace bench {

inline int RunWithToolHeapPolicy(int argc, char** argv) {
  sysid::TuneHeapForLargeArrays();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}

}  // namespace bench
