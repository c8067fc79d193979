// `sindy fit` as a user runs it: one whole process on a 12 MB CSV of 10^5 samples with a degree-3
// polynomial library of 56 terms over 4 states and 1 control, against the floor of any `sindy`
// process (`sindy --help`: loading the program and its shared libraries) and with the stages
// of the same pipeline timed in this process. A plain timing program (whole processes cannot be
// a Google Benchmark loop).
//
//   build/bench/bench_fit_process [RUNS]      (default 21; medians and minima are printed)
//
// The data: a forced Duffing oscillator and two driven first-order states, simulated with RK4 at
// dt = 1 ms (the file holds the RK4 solution at full precision, shortest round-trip digits):
//   a' = b
//   b' = -a - 0.1 b - 0.5 a^3 + u
//   c' = -0.5 c + a b
//   d' = -d + 0.2 c^2 + 0.5 u
//   u(t) = sin(1.3 t) + 0.5 sin(3.7 t) + 0.25 sin(7.9 t)
// The fit's largest coefficient error against these values is printed as a check that the timed
// run did the real work (the second-order differences of the default differentiator leave ~1e-4).
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "sysid/csv.hpp"
#include "sysid/memory.hpp"
#include "sysid/model.hpp"
#include "sysid/pipeline.hpp"
#include "sysid/trajectory.hpp"

extern char** environ;

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr long kRows = 100000;
constexpr double kDt = 1e-3;

double Forcing(double t) {
  return std::sin(1.3 * t) + 0.5 * std::sin(3.7 * t) + 0.25 * std::sin(7.9 * t);
}

void Rhs(const double x[4], double u, double dxdt[4]) {
  dxdt[0] = x[1];
  dxdt[1] = -x[0] - 0.1 * x[1] - 0.5 * x[0] * x[0] * x[0] + u;
  dxdt[2] = -0.5 * x[2] + x[0] * x[1];
  dxdt[3] = -x[3] + 0.2 * x[2] * x[2] + 0.5 * u;
}

// The true coefficients by equation and term name (the library's names).
const std::map<std::string, double>& Truth(int state) {
  static const std::vector<std::map<std::string, double>> truth = {
      {{"b", 1.0}},
      {{"a", -1.0}, {"b", -0.1}, {"a^3", -0.5}, {"u", 1.0}},
      {{"c", -0.5}, {"a*b", 1.0}},
      {{"d", -1.0}, {"c^2", 0.2}, {"u", 0.5}}};
  return truth[static_cast<std::size_t>(state)];
}

void WriteData(const fs::path& path) {
  Eigen::MatrixXd values(kRows, 6);
  double x[4] = {1.0, 0.0, 0.5, -0.5};
  for (long k = 0; k < kRows; ++k) {
    const double t = kDt * static_cast<double>(k);
    // The control is held over each step (zero-order hold), as a sampled system applies it.
    const double u = Forcing(t);
    values.row(k) << t, x[0], x[1], x[2], x[3], u;
    double k1[4], k2[4], k3[4], k4[4], y[4];
    Rhs(x, u, k1);
    for (int i = 0; i < 4; ++i) y[i] = x[i] + 0.5 * kDt * k1[i];
    Rhs(y, u, k2);
    for (int i = 0; i < 4; ++i) y[i] = x[i] + 0.5 * kDt * k2[i];
    Rhs(y, u, k3);
    for (int i = 0; i < 4; ++i) y[i] = x[i] + kDt * k3[i];
    Rhs(y, u, k4);
    for (int i = 0; i < 4; ++i) x[i] += kDt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
  }
  sysid::WriteCsv(path, {"t", "a", "b", "c", "d", "u"}, values);
}

// Runs argv as a child process with stdout and stderr discarded; returns its wall time [s].
double RunProcess(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  const auto start = Clock::now();
  pid_t pid = 0;
  if (posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ) != 0) {
    throw std::runtime_error("cannot run " + args[0]);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  posix_spawn_file_actions_destroy(&actions);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw std::runtime_error(args[0] + " " + args[1] + " failed");
  }
  return seconds;
}

struct Stats {
  double median = 0.0;
  double minimum = 0.0;
};

Stats Summarise(std::vector<double> seconds) {
  std::sort(seconds.begin(), seconds.end());
  return {seconds[seconds.size() / 2], seconds.front()};
}

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

}  // namespace

int main(int argc, char** argv) {
  const int runs = argc > 1 ? std::max(1, std::atoi(argv[1])) : 21;
  const std::string cli = SINDY_CLI_PATH;
  const fs::path dir = fs::temp_directory_path() / ("bench_fit_process_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const fs::path data = dir / "data.csv";
  const fs::path model = dir / "model.json";
  WriteData(data);
  const std::vector<std::string> fit = {cli, "fit", data.string(), "--state", "a,b,c,d",
                                        "--control", "u", "--library", "poly:3",
                                        "--threshold", "0.05", "-o", model.string()};
  const std::vector<std::string> floor = {cli, "--help"};

  // Whole processes, alternating, after one warm-up of each (the file in the page cache).
  RunProcess(fit);
  RunProcess(floor);
  std::vector<double> fit_seconds, floor_seconds;
  for (int r = 0; r < runs; ++r) {
    fit_seconds.push_back(RunProcess(fit));
    floor_seconds.push_back(RunProcess(floor));
  }

  // The same pipeline's stages in this process (as `sindy fit` runs them), medians of `runs`.
  sysid::TuneHeapForLargeArrays();
  std::vector<double> read, trajectory_seconds, pipeline, save;
  double max_error = 0.0;
  for (int r = 0; r < runs; ++r) {
    auto start = Clock::now();
    sysid::Table table = sysid::ReadCsv(data);
    read.push_back(SecondsSince(start));
    start = Clock::now();
    sysid::TrajectoryColumns columns;
    columns.state = {"a", "b", "c", "d"};
    columns.control = {"u"};
    const sysid::Trajectory trajectory = sysid::MakeTrajectory(table, columns);
    trajectory_seconds.push_back(SecondsSince(start));
    start = Clock::now();
    sysid::FitPipelineOptions options;
    options.libraries = {"poly:3"};
    options.fit.stlsq.threshold = 0.05;
    const sysid::FitPipelineResult result = sysid::RunFitPipeline(trajectory, options, {});
    pipeline.push_back(SecondsSince(start));
    start = Clock::now();
    result.model.Save(model);
    save.push_back(SecondsSince(start));
    const std::vector<std::string> names = result.library.names();
    for (int k = 0; k < 4; ++k) {
      for (std::size_t j = 0; j < names.size(); ++j) {
        const auto found = Truth(k).find(names[j]);
        const double truth = found == Truth(k).end() ? 0.0 : found->second;
        max_error = std::max(max_error, std::abs(result.model.coefficients()(static_cast<long>(j), k) - truth));
      }
    }
  }
  const double megabytes = static_cast<double>(fs::file_size(data)) / 1e6;
  fs::remove_all(dir);

  const Stats whole = Summarise(fit_seconds);
  const Stats start_up = Summarise(floor_seconds);
  std::printf("data: %ld samples x 6 columns, %.1f MB; library poly:3 over a,b,c,d,u (56 terms)\n",
              kRows, megabytes);
  std::printf("%-44s %10s %10s\n", "", "median ms", "min ms");
  std::printf("%-44s %10.1f %10.1f\n", "sindy fit, whole process", whole.median * 1e3,
              whole.minimum * 1e3);
  std::printf("%-44s %10.1f %10.1f\n", "sindy --help (the floor: loading)", start_up.median * 1e3,
              start_up.minimum * 1e3);
  std::printf("stages in this process:\n");
  const auto row = [](const char* name, const std::vector<double>& s) {
    const Stats stats = Summarise(s);
    std::printf("  %-42s %10.1f %10.1f\n", name, stats.median * 1e3, stats.minimum * 1e3);
  };
  row("ReadCsv (map + parse)", read);
  std::printf("  %-42s %10.0f MB/s\n", "  read rate (median)", megabytes / Summarise(read).median);
  row("MakeTrajectory", trajectory_seconds);
  row("RunFitPipeline (derivatives, Θ, STLSQ)", pipeline);
  row("SparseModel::Save", save);
  std::printf("largest coefficient error against the true system: %.2e\n", max_error);
  return 0;
}
