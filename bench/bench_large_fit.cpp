// Memory and time of `sindy fit`'s pipeline on a large CSV: ReadCsv -> MakeTrajectory -> FitModel
// (discrete, poly:2 over 4 states + 1 control, 21 terms). A plain timing program (not a Google
// Benchmark loop: one pass over 10^7 rows is the measurement). It writes a CSV of ROWS rows of a
// known polynomial map to a temporary file, then reports per stage the wall time, the growth of
// the peak resident set (getrusage ru_maxrss) and the resident set after the stage
// (/proc/self/statm), and the peak per input byte and per sample.
//
//   build/bench/bench_large_fit [ROWS]     (default 1000000; the size is 10000000)
//
// The map (dt = 0.01, u uniform in [-1, 1], seed 1):
//   a+ = 0.95 a + 0.1 b            b+ = -0.1 a + 0.95 b + 0.5 u
//   c+ = 0.9 c + 0.2 a b           d+ = 0.8 d + 0.3 c^2 - 0.2 u
// The recovered coefficients are checked against it (values written with 10 significant digits).
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "sysid/csv.hpp"
#include "sysid/fit.hpp"
#include "sysid/library.hpp"
#include "sysid/trajectory.hpp"

namespace {

double PeakRssBytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) * 1024.0;  // Linux: kilobytes
}

double CurrentRssBytes() {
  std::ifstream statm("/proc/self/statm");
  long pages = 0, resident = 0;
  statm >> pages >> resident;
  return static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE));
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

constexpr double kMiB = 1024.0 * 1024.0;

void WriteData(const std::filesystem::path& path, long rows) {
  std::FILE* file = std::fopen(path.c_str(), "w");
  if (file == nullptr) throw std::runtime_error("cannot write " + path.string());
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> control(-1.0, 1.0);
  double a = 0.5, b = -0.3, c = 0.2, d = 0.1;
  std::fputs("t,a,b,c,d,u\n", file);
  for (long k = 0; k < rows; ++k) {
    const double u = control(rng);
    // Round the state to what is written, so that the file is exactly a trajectory of the map
    // up to the rounding of each step's result (relative 5e-11).
    char line[256];
    std::snprintf(line, sizeof line, "%.10g,%.10g,%.10g,%.10g,%.10g", a, b, c, d, u);
    double ra = 0, rb = 0, rc = 0, rd = 0, ru = 0;
    std::sscanf(line, "%lf,%lf,%lf,%lf,%lf", &ra, &rb, &rc, &rd, &ru);
    std::fprintf(file, "%.10g,%s\n", 0.01 * static_cast<double>(k), line);
    a = 0.95 * ra + 0.1 * rb;
    b = -0.1 * ra + 0.95 * rb + 0.5 * ru;
    c = 0.9 * rc + 0.2 * ra * rb;
    d = 0.8 * rd + 0.3 * rc * rc - 0.2 * ru;
  }
  std::fclose(file);
}

}  // namespace

int main(int argc, char** argv) {
  const long rows = argc > 1 ? std::stol(argv[1]) : 1000000;
  const auto path = std::filesystem::temp_directory_path() /
                    ("bench_large_fit_" + std::to_string(::getpid()) + ".csv");
  WriteData(path, rows);
  const double input_bytes = static_cast<double>(std::filesystem::file_size(path));
  std::printf("rows %ld, file %.1f MiB (%.1f bytes/row)\n", rows, input_bytes / kMiB,
              input_bytes / static_cast<double>(rows));
  std::printf("%-16s %9s %14s %14s %12s\n", "stage", "seconds", "peak [MiB]", "peak growth",
              "RSS after");
  double peak = PeakRssBytes();
  const double baseline = peak;
  std::printf("%-16s %9s %14.1f %14s %12.1f\n", "start", "-", peak / kMiB, "-",
              CurrentRssBytes() / kMiB);
  const auto report = [&](const char* stage, std::chrono::steady_clock::time_point start) {
    const double seconds = Seconds(start);
    const double now = PeakRssBytes();
    std::printf("%-16s %9.2f %14.1f %14.1f %12.1f\n", stage, seconds, now / kMiB,
                (now - peak) / kMiB, CurrentRssBytes() / kMiB);
    peak = now;
  };

  auto start = std::chrono::steady_clock::now();
  sysid::Table table = sysid::ReadCsv(path);
  report("ReadCsv", start);
  std::filesystem::remove(path);

  start = std::chrono::steady_clock::now();
  sysid::TrajectoryColumns columns;
  columns.state = {"a", "b", "c", "d"};
  columns.control = {"u"};
  const sysid::Trajectory trajectory = sysid::MakeTrajectory(table, columns);
  report("MakeTrajectory", start);

  start = std::chrono::steady_clock::now();
  sysid::FitOptions options;
  options.time = sysid::TimeKind::kDiscrete;
  options.stlsq.threshold = 0.005;
  const sysid::Library library = sysid::PolynomialLibrary({"a", "b", "c", "d", "u"}, 2);
  const sysid::FitResult fit = sysid::FitModel(trajectory, library, options);
  report("FitModel", start);

  const double growth = peak - baseline;
  std::printf("peak growth over the start: %.1f MiB = %.2f bytes per input byte = %.1f bytes per "
              "sample (a sample: 6 doubles = 48 bytes in the table)\n",
              growth / kMiB, growth / input_bytes, growth / static_cast<double>(rows));

  // The recovered map against the true one.
  const std::vector<std::string> names = library.names();
  const auto truth = [&](int state, const std::string& term) {
    static const std::vector<std::vector<std::pair<std::string, double>>> kTruth = {
        {{"a", 0.95}, {"b", 0.1}},
        {{"a", -0.1}, {"b", 0.95}, {"u", 0.5}},
        {{"c", 0.9}, {"a*b", 0.2}},
        {{"d", 0.8}, {"c^2", 0.3}, {"u", -0.2}}};
    for (const auto& [name, value] : kTruth[static_cast<std::size_t>(state)]) {
      if (name == term) return value;
    }
    return 0.0;
  };
  double max_error = 0.0;
  const Eigen::MatrixXd& xi = fit.stlsq.coefficients;
  for (int state = 0; state < 4; ++state) {
    for (int j = 0; j < library.size(); ++j) {
      const double value = xi(j, state);  // Ξ: F × n
      const double error = std::abs(value - truth(state, names[static_cast<std::size_t>(j)]));
      if (error > 1e-6) {
        std::printf("  state %d, term %s: recovered %.9g\n", state,
                    names[static_cast<std::size_t>(j)].c_str(), value);
      }
      max_error = std::max(max_error, error);
    }
  }
  std::printf("max |coefficient error| = %.3g over %d terms x 4 states (%ld samples fitted)\n",
              max_error, library.size(), fit.num_samples);
  return max_error < 1e-6 ? 0 : 1;
}
