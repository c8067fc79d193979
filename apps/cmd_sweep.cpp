// sindy sweep --env LIST --agent LIST --seeds A..B --out DIR [--jobs J] [--dry-run] [train options]
// sindy sweep --aggregate DIR
//
// A grid of `sindy train` runs (env × agent × seed), one run directory each:
// DIR/ENV/AGENT/seedS. The sweep writes the job list in two forms that existing engines run:
//  - DIR/jobs.txt: one shell command per line (`parallel -j J < DIR/jobs.txt` on this machine,
//    `parallel --sshloginfile FILE < DIR/jobs.txt` across machines that share DIR and the binary);
//  - DIR/slurm.sh: an sbatch array script, task i running line i of jobs.txt;
// and, unless --dry-run, runs the jobs here J at a time (fork/exec of this binary; each job's
// output goes to its DIR/ENV/AGENT/seedS/train.log). A failed job is reported and the others go
// on; runs whose summary.json says "finished" are skipped, so a sweep can be re-run after an
// interruption. SIGINT or SIGTERM to the sweep: no new job starts, the signal is passed on to the
// running jobs (which checkpoint and stop, exit 1) and the sweep exits 1 naming them; running the
// same sweep again resumes them from their checkpoints.
//
// --aggregate DIR reads every summary.json under DIR (recursively) with its learning_curve.csv
// and writes DIR/aggregate.csv, DIR/summary.md and per env DIR/ENV.gp (+ DIR/ENV.png when gnuplot
// is installed); see AggregateSweep for the definitions.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "cli_common.hpp"
#include "envs/env.hpp"
#include "envs/protocol.hpp"
#include "sysid/csv.hpp"

namespace app {

namespace {

namespace fs = std::filesystem;

struct SweepArgs {
  std::vector<std::string> envs;
  std::vector<std::string> agents;
  std::string seeds;
  std::string out;
  int jobs = 1;
  bool dry_run = false;
  std::string aggregate;
};

// Per env, what the comparison is measured against, from the protocol table (envs/protocol.hpp,
// the one validate and train read): the threshold for runs that recorded none (the issue's;
// Pendulum has no reward_threshold), the goal for dyna-sindy (real-step budgets) and the
// paper's speedup of Dyna-SINDy over SAC in real steps (Arora, da Silva & Moss 2022). Envs
// without a protocol (names read from summary files) have none of them.
std::optional<double> DefaultThreshold(const std::string& env) {
  const envs::EnvProtocol* protocol = envs::FindProtocol(env);
  return protocol ? std::optional<double>(protocol->comparison_threshold) : std::nullopt;
}
std::string PaperSpeedup(const std::string& env) {
  const envs::EnvProtocol* protocol = envs::FindProtocol(env);
  return protocol ? protocol->paper_speedup : "-";
}
std::string Goal(const std::string& env) {
  const envs::EnvProtocol* protocol = envs::FindProtocol(env);
  return protocol ? protocol->Goal() : "";
}

// "A..B" (inclusive) or "N".
std::vector<std::uint64_t> ParseSeeds(const std::string& text) {
  const auto bad = [&](const std::string& why) {
    return UsageError("--seeds '" + text + "': " + why + " (expected A..B, e.g. 0..9, or one seed)");
  };
  const auto parse = [&](const std::string& part) {
    if (part.empty() || part.find_first_not_of("0123456789") != std::string::npos) {
      throw bad("'" + part + "' is not a non-negative integer");
    }
    try {
      return static_cast<std::uint64_t>(std::stoull(part));
    } catch (const std::out_of_range&) {
      throw bad("'" + part + "' is too large");
    }
  };
  const auto dots = text.find("..");
  const std::uint64_t first = parse(dots == std::string::npos ? text : text.substr(0, dots));
  const std::uint64_t last = dots == std::string::npos ? first : parse(text.substr(dots + 2));
  if (last < first) throw bad("the last seed is below the first");
  if (last - first >= 100000) throw bad("more than 100000 seeds");
  std::vector<std::uint64_t> seeds;
  for (std::uint64_t s = first; s <= last; ++s) seeds.push_back(s);
  return seeds;
}

struct Job {
  std::string env, agent;
  std::uint64_t seed = 0;
  fs::path dir;
  std::vector<std::string> argv;  // without the program
};

std::string JobLine(const std::string& binary, const Job& job) {
  // A rerun of the line (a requeued Slurm task, parallel --retries) continues an interrupted run.
  const std::string dir = ShellQuote(job.dir.string());
  const std::string config = ShellQuote((job.dir / "config.json").string());
  std::string line = "mkdir -p " + dir + " && if [ -e " + config + " ]; then " +
                     ShellQuote(binary) + " train --resume " + dir + "; else " + ShellQuote(binary);
  for (const std::string& arg : job.argv) line += " " + ShellQuote(arg);
  return line + "; fi >> " + ShellQuote((job.dir / "train.log").string()) + " 2>&1";
}

std::atomic<bool> g_sweep_stop{false};
std::atomic<int> g_sweep_signal{0};   // the last SIGINT/SIGTERM received
std::atomic<int> g_sweep_signals{0};  // how many were received
extern "C" void OnSweepSignal(int signal) {
  g_sweep_signal.store(signal);
  g_sweep_signals.fetch_add(1);
  g_sweep_stop.store(true);
}

bool Finished(const fs::path& dir) {
  std::ifstream in(dir / "summary.json");
  if (!in) return false;
  try {
    return nlohmann::json::parse(in).value("status", std::string()) == "finished";
  } catch (const nlohmann::json::exception&) {
    return false;
  }
}

// Runs the jobs `width` at a time; returns the failed ones' descriptions. A job whose directory
// holds a config.json but no finished summary was interrupted: it continues with
// `train --resume DIR` (and the options of its config.json).
std::vector<std::string> RunJobs(const std::string& binary, const std::vector<Job>& jobs,
                                 int width) {
  struct sigaction action {}, old_int {}, old_term {};
  action.sa_handler = &OnSweepSignal;
  sigemptyset(&action.sa_mask);
  g_sweep_stop.store(false);
  g_sweep_signal.store(0);
  g_sweep_signals.store(0);
  sigaction(SIGINT, &action, &old_int);
  sigaction(SIGTERM, &action, &old_term);
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  std::map<pid_t, std::size_t> running;
  std::set<pid_t> signalled;  // jobs the sweep passed a signal on to
  std::vector<std::string> failures;
  std::size_t next = 0;
  long done = 0, skipped = 0;
  int forwarded = 0;  // signals passed on so far
  while (next < jobs.size() || !running.empty()) {
    while (!g_sweep_stop.load() && next < jobs.size() && static_cast<int>(running.size()) < width) {
      const Job& job = jobs[next];
      if (Finished(job.dir)) {
        ++skipped;
        ++next;
        continue;
      }
      fs::create_directories(job.dir);
      const bool resume = fs::exists(job.dir / "config.json");
      const std::string log = (job.dir / "train.log").string();
      std::vector<std::string> args =
          resume ? std::vector<std::string>{"train", "--resume", job.dir.string()} : job.argv;
      args.insert(args.begin(), binary);
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      // The job starts with SIGINT/SIGTERM blocked and its own handlers unblock them (see
      // cmd_train.cpp), so a signal passed on before then waits instead of being lost or killing
      // it without a checkpoint.
      sigset_t previous;
      sigprocmask(SIG_BLOCK, &stop_signals, &previous);
      const pid_t pid = fork();
      if (pid == 0) {
        sigaction(SIGINT, &old_int, nullptr);
        sigaction(SIGTERM, &old_term, nullptr);
        const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
        if (fd >= 0) {
          dup2(fd, STDOUT_FILENO);
          dup2(fd, STDERR_FILENO);
          close(fd);
        }
        execv(binary.c_str(), argv.data());
        std::fprintf(stderr, "sindy sweep: cannot run %s: %s\n", binary.c_str(),
                     std::strerror(errno));
        _exit(127);
      }
      const int fork_errno = errno;
      sigprocmask(SIG_SETMASK, &previous, nullptr);
      if (pid < 0) {
        failures.push_back(job.dir.string() + ": fork failed: " + std::strerror(fork_errno));
        ++next;
        continue;
      }
      std::cerr << "sweep: " << (resume ? "resumed " : "started ") << job.env << " " << job.agent
                << " seed " << job.seed << " (" << next + 1 << "/" << jobs.size() << ")";
      if (resume) std::cerr << " from its checkpoint, with the options of its config.json";
      std::cerr << '\n';
      running[pid] = next++;
    }
    if (running.empty()) break;
    // Poll rather than block in waitpid: a signal that lands between the stop check and a
    // blocking wait would otherwise go unnoticed until a job ends on its own (hours).
    int status = 0;
    const pid_t pid = waitpid(-1, &status, WNOHANG);
    if (pid < 0) {
      if (errno == EINTR) continue;
      break;
    }
    if (pid == 0) {
      const int received = g_sweep_signals.load();
      if (received > forwarded) {
        // A Ctrl-C on a terminal reaches the jobs already (same process group); a kill of the
        // sweep alone does not. Each signal is passed on (a second Ctrl-C too); a job told twice
        // still checkpoints once.
        for (const auto& [child, index] : running) {
          kill(child, g_sweep_signal.load());
          signalled.insert(child);
        }
        forwarded = received;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));  // prompt, and no load
      continue;
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const Job& job = jobs[it->second];
    running.erase(it);
    ++done;
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    if (!ok) {
      std::ostringstream what;
      what << job.dir.string() << ": ";
      const bool interrupted = signalled.count(pid) > 0;
      if (interrupted) what << "interrupted, ";
      if (WIFEXITED(status)) what << "exit " << WEXITSTATUS(status);
      else what << "killed by signal " << WTERMSIG(status);
      what << " (see " << (job.dir / "train.log").string() << ")";
      failures.push_back(what.str());
      std::cerr << (interrupted ? "sweep: stopped " : "sweep: FAILED ") << what.str() << '\n';
    } else {
      std::cerr << "sweep: done " << job.env << " " << job.agent << " seed " << job.seed << '\n';
    }
    signalled.erase(pid);
  }
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  if (g_sweep_stop.load() && next < jobs.size()) {
    failures.push_back("interrupted: " + std::to_string(jobs.size() - next) +
                       " job(s) not started; run the same sweep again to continue");
  }
  if (skipped > 0) std::cerr << "sweep: " << skipped << " run(s) already finished, skipped\n";
  return failures;
}

void RunSweep(const SweepArgs& args, const std::vector<std::string>& extras);
void AggregateSweep(const fs::path& dir);

void RunSweep(const SweepArgs& args, const std::vector<std::string>& extras) {
  if (args.envs.empty()) throw UsageError("--env is required (or --aggregate DIR)");
  if (args.agents.empty()) throw UsageError("--agent is required (dyna-sindy, sac or both)");
  if (args.seeds.empty()) throw UsageError("--seeds is required (A..B)");
  if (args.out.empty()) throw UsageError("--out is required");
  if (args.jobs < 1) throw UsageError("--jobs " + std::to_string(args.jobs) + ": expected >= 1");
  for (const std::string& extra : extras) {
    for (const char* own : {"--seed", "--resume", "--out", "--env", "--agent"}) {
      if (extra == own || extra.rfind(std::string(own) + "=", 0) == 0) {
        throw UsageError("sindy sweep: " + extra + " is set per run by the sweep itself");
      }
    }
  }
  std::vector<std::string> envs;
  for (const std::string& name : SplitNames(args.envs, "--env")) {
    try {
      envs.push_back(envs::ResolveEnvId(name));
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--env: ") + e.what());
    }
  }
  const std::vector<std::string> agents = SplitNames(args.agents, "--agent");
  for (const std::string& agent : agents) {
    if (agent != "sac" && agent != "dyna-sindy") {
      throw UsageError("--agent '" + agent + "': expected dyna-sindy or sac");
    }
  }
  const std::vector<std::uint64_t> seeds = ParseSeeds(args.seeds);
  const fs::path out = fs::absolute(args.out);
  std::vector<Job> jobs;
  for (const std::string& env : envs) {
    for (const std::string& agent : agents) {
      for (const std::uint64_t seed : seeds) {
        Job job{env, agent, seed, out / env / agent / ("seed" + std::to_string(seed)), {}};
        job.argv = {"train", "--env", env, "--agent", agent, "--seed", std::to_string(seed),
                    "--out", job.dir.string()};
        job.argv.insert(job.argv.end(), extras.begin(), extras.end());
        jobs.push_back(std::move(job));
      }
    }
  }
  const std::string binary = fs::read_symlink("/proc/self/exe").string();
  std::string lines;
  for (const Job& job : jobs) lines += JobLine(binary, job) + "\n";
  fs::create_directories(out);
  sysid::WriteFileAtomically(out / "jobs.txt", lines);
  std::ostringstream slurm;
  slurm << "#!/bin/bash\n"
        << "# Written by: " << CommandLine() << "\n"
        << "# Submit with: sbatch " << ShellQuote((out / "slurm.sh").string()) << "\n"
        << "# Task i runs line i of jobs.txt (one sindy train run, one core).\n"
        << "#SBATCH --job-name=sindy-sweep\n"
        << "#SBATCH --array=1-" << jobs.size() << "\n"
        << "#SBATCH --ntasks=1\n#SBATCH --cpus-per-task=1\n"
        << "#SBATCH --output=" << (out / "slurm-%A_%a.out").string() << "\n"
        << "set -euo pipefail\n"
        << "line=$(sed -n \"${SLURM_ARRAY_TASK_ID}p\" " << ShellQuote((out / "jobs.txt").string())
        << ")\n"
        << "exec bash -c \"$line\"\n";
  sysid::WriteFileAtomically(out / "slurm.sh", slurm.str());
  fs::permissions(out / "slurm.sh", fs::perms::owner_exec | fs::perms::group_exec,
                  fs::perm_options::add);
  std::cout << jobs.size() << " runs; job list in " << (out / "jobs.txt").string()
            << " (parallel -j " << args.jobs << " < jobs.txt), Slurm array in "
            << (out / "slurm.sh").string() << '\n';
  if (args.dry_run) return;
  const std::vector<std::string> failures = RunJobs(binary, jobs, args.jobs);
  if (!failures.empty()) {
    std::string message = std::to_string(failures.size()) + " of " + std::to_string(jobs.size()) +
                          " runs failed:";
    for (const std::string& f : failures) message += "\n  " + f;
    throw MethodFailure(message);
  }
  std::cout << "all runs finished; merge them with " << ProgramName() << " sweep --aggregate "
            << ShellWord(out.string())
            << '\n';
}

// One run as read back.
struct Run {
  fs::path dir;
  std::string env, agent, status;
  std::uint64_t seed = 0;
  std::optional<double> threshold;
  double wall_seconds = 0.0;
  Eigen::MatrixXd curve;  // rows: real_steps, model_steps, return_mean, return_std, wall_seconds
};

Run ReadRun(const fs::path& summary_path) {
  Run run;
  run.dir = summary_path.parent_path();
  std::ifstream in(summary_path);
  nlohmann::json summary;
  try {
    summary = nlohmann::json::parse(in);
    run.env = summary.at("env").get<std::string>();
    run.agent = summary.at("agent").get<std::string>();
    run.seed = summary.at("seed").get<std::uint64_t>();
    run.status = summary.value("status", std::string("finished"));
    if (summary.contains("threshold") && !summary["threshold"].is_null()) {
      run.threshold = summary["threshold"].get<double>();
    }
    run.wall_seconds = summary.at("wall_seconds").get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw UsageError(summary_path.string() + ": " + e.what());
  }
  const fs::path curve_path = run.dir / "learning_curve.csv";
  if (!fs::exists(curve_path)) {
    throw UsageError(curve_path.string() + ": missing (every run directory with a summary.json "
                                           "needs its learning_curve.csv)");
  }
  const sysid::Table table = sysid::ReadCsv(curve_path);
  const std::vector<std::string> columns{"real_steps", "model_steps", "return_mean", "return_std",
                                         "wall_seconds"};
  run.curve.resize(table.values.rows(), 5);
  for (int c = 0; c < 5; ++c) {
    const auto it = std::find(table.names.begin(), table.names.end(), columns[c]);
    if (it == table.names.end()) {
      throw UsageError(curve_path.string() + ":" + std::to_string(table.header_line) +
                       ": no column '" + columns[c] + "'");
    }
    run.curve.col(c) = table.values.col(it - table.names.begin());
  }
  return run;
}

// Mean and population standard deviation (ddof 0) of the values.
std::pair<double, double> MeanStd(const std::vector<double>& values) {
  if (values.empty()) return {std::nan(""), std::nan("")};
  double mean = 0.0;
  for (const double v : values) mean += v;
  mean /= static_cast<double>(values.size());
  double var = 0.0;
  for (const double v : values) var += (v - mean) * (v - mean);
  return {mean, std::sqrt(var / static_cast<double>(values.size()))};
}

std::string Number(double value) {
  std::ostringstream out;
  out << std::setprecision(4) << value;
  return out.str();
}

std::string MeanStdText(const std::vector<double>& values) {
  if (values.empty()) return "-";
  const auto [mean, std] = MeanStd(values);
  return Number(mean) + " ± " + Number(std);
}

// An integer with thousands separators: 27000 -> "27,000" (rounded to the nearest).
std::string Grouped(double value) {
  if (!std::isfinite(value)) return "-";
  const long long rounded = std::llround(value);
  std::string digits = std::to_string(rounded < 0 ? -rounded : rounded);
  for (int i = static_cast<int>(digits.size()) - 3; i > 0; i -= 3) digits.insert(i, ",");
  return (rounded < 0 ? "-" : "") + digits;
}

// Mean ± std of step counts, rounded, with thousands separators ("-" for none).
std::string StepsText(const std::vector<double>& values) {
  if (values.empty()) return "-";
  const auto [mean, std] = MeanStd(values);
  return Grouped(mean) + " ± " + Grouped(std);
}

struct Group {
  std::vector<Run> runs;  // finished runs, by seed
  std::vector<Run> other;  // rejected, stopped
  std::optional<double> threshold;
  // Per finished run that reached the threshold: real steps, model steps, wall seconds there.
  std::vector<double> real_to, model_to, wall_to;
  std::vector<double> wall, final_return;
};

/// --aggregate: per env × agent over the finished runs (summary.json status "finished"):
///  - aggregate.csv: one row per evaluation point i that every seed has (evaluations come every
///    --eval-interval training steps, so point i is the same training budget in every seed):
///    env, agent, point, seeds, real_steps and model_steps (the seeds' means; identical across
///    seeds for sac, and for dyna-sindy without real rollouts), return_mean and return_std (mean
///    and population std over seeds of each seed's mean evaluation return), wall_seconds (mean).
///  - summary.md: per env and agent, real steps to threshold = the real steps at the first
///    evaluation whose mean return reaches the threshold (the run's threshold, else the issue's:
///    CartPole 475, Pendulum -200, MountainCar 90, InvertedPendulum 950), mean ± population std
///    over the seeds that reached it and how many did; the same for model steps and wall seconds;
///    wall seconds per run and the final return; then the speedup = mean real steps to threshold
///    of sac / of dyna-sindy, next to the paper's. When no sac seed reached the threshold, the
///    speedup is bounded below by the smallest sac budget in real steps over dyna-sindy's mean.
// The real steps of the group's shortest finished run (its last evaluation); infinity if none
// has an evaluation.
double ShortestBudget(const Group& group) {
  double budget = std::numeric_limits<double>::infinity();
  for (const Run& run : group.runs) {
    if (run.curve.rows() > 0) budget = std::min(budget, run.curve(run.curve.rows() - 1, 0));
  }
  return budget;
}

void AggregateSweep(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw UsageError("--aggregate " + dir.string() + ": not a directory");
  std::vector<fs::path> summaries;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (entry.is_regular_file() && entry.path().filename() == "summary.json") {
      summaries.push_back(entry.path());
    }
  }
  std::sort(summaries.begin(), summaries.end());
  if (summaries.empty()) {
    throw UsageError("--aggregate " + dir.string() + ": no summary.json below it (no finished "
                                                     "sindy train runs)");
  }
  std::map<std::string, std::map<std::string, Group>> groups;  // env -> agent -> group
  for (const fs::path& path : summaries) {
    Run run = ReadRun(path);
    Group& group = groups[run.env][run.agent];
    if (run.status != "finished") {
      group.other.push_back(std::move(run));
      continue;
    }
    group.runs.push_back(std::move(run));
  }
  std::ostringstream csv;
  csv << std::setprecision(std::numeric_limits<double>::max_digits10);
  csv << "env,agent,point,seeds,real_steps,model_steps,return_mean,return_std,wall_seconds\n";
  std::ostringstream md, overview;
  overview << "\n## Dyna-SINDy against SAC\n\n"
           << "| env (goal for dyna-sindy) | dyna-sindy: real steps to threshold | sac: real "
              "steps to threshold | ratio | paper | wall s to threshold, dyna-sindy / sac | "
              "final return, dyna-sindy / sac |\n|---|---|---|---|---|---|---|\n";
  md << "# Sweep summary\n\n"
     << "Real steps to threshold: the real-environment steps (SINDy data included) at the first "
        "evaluation whose mean return (deterministic policy) reaches the threshold; mean ± "
        "population std over the seeds that reached it (reached: how many of the finished "
        "runs). Model steps and wall seconds are taken at the same evaluation. Final return: the "
        "last evaluation, mean ± std over seeds.\n";
  for (auto& [env, agents] : groups) {
    std::optional<double> threshold;
    for (auto& [agent, group] : agents) {
      std::sort(group.runs.begin(), group.runs.end(),
                [](const Run& a, const Run& b) { return a.seed < b.seed; });
      for (const Run& run : group.runs) {
        const std::optional<double> t = run.threshold ? run.threshold : DefaultThreshold(env);
        if (t) threshold = t;
        group.threshold = t;
        group.wall.push_back(run.wall_seconds);
        if (run.curve.rows() > 0) group.final_return.push_back(run.curve(run.curve.rows() - 1, 2));
        if (!t) continue;
        for (long i = 0; i < run.curve.rows(); ++i) {
          if (run.curve(i, 2) >= *t) {
            group.real_to.push_back(run.curve(i, 0));
            group.model_to.push_back(run.curve(i, 1));
            group.wall_to.push_back(run.curve(i, 4));
            break;
          }
        }
      }
      // The curve over the evaluation points every seed has.
      long points = std::numeric_limits<long>::max();
      for (const Run& run : group.runs) points = std::min(points, static_cast<long>(run.curve.rows()));
      if (group.runs.empty()) points = 0;
      std::ostringstream dat;
      dat << std::setprecision(std::numeric_limits<double>::max_digits10);
      for (long i = 0; i < points; ++i) {
        std::vector<double> real, model, ret, wall;
        for (const Run& run : group.runs) {
          real.push_back(run.curve(i, 0));
          model.push_back(run.curve(i, 1));
          ret.push_back(run.curve(i, 2));
          wall.push_back(run.curve(i, 4));
        }
        const auto [ret_mean, ret_std] = MeanStd(ret);
        const double real_mean = MeanStd(real).first, model_mean = MeanStd(model).first;
        csv << env << ',' << agent << ',' << i << ',' << group.runs.size() << ',' << real_mean
            << ',' << model_mean << ',' << ret_mean << ',' << ret_std << ','
            << MeanStd(wall).first << '\n';
        dat << real_mean << ' ' << real_mean + model_mean << ' ' << ret_mean << ' ' << ret_std
            << '\n';
      }
      sysid::WriteFileAtomically(dir / ("curve-" + env + "-" + agent + ".dat"), dat.str());
    }
    md << "\n## " << env;
    if (threshold) md << " (threshold " << Number(*threshold) << ")";
    md << "\n\n| agent | runs | reached | real steps to threshold | model steps to threshold | "
          "wall s to threshold | wall s per run | final return |\n"
       << "|---|---|---|---|---|---|---|---|\n";
    for (const auto& [agent, group] : agents) {
      md << "| " << agent << " | " << group.runs.size();
      if (!group.other.empty()) md << " (+" << group.other.size() << " not finished)";
      md << " | " << group.real_to.size() << "/" << group.runs.size() << " | "
         << StepsText(group.real_to) << " | " << StepsText(group.model_to) << " | "
         << MeanStdText(group.wall_to) << " | " << MeanStdText(group.wall) << " | "
         << MeanStdText(group.final_return) << " |\n";
    }
    for (const auto& [agent, group] : agents) {
      for (const Run& run : group.other) {
        md << "\n" << agent << " seed " << run.seed << ": status " << run.status << " ("
           << run.dir.string() << ")";
      }
    }
    const auto sac = agents.find("sac");
    const auto dyna = agents.find("dyna-sindy");
    // The speedup: `ratio` is the number ("> N" for a lower bound, "-" when undefined), `note`
    // what qualifies it.
    std::string ratio = "-", note;
    const double sac_budget =
        sac != agents.end() ? ShortestBudget(sac->second) : std::numeric_limits<double>::infinity();
    if (sac != agents.end() && dyna != agents.end() && !sac->second.real_to.empty() &&
        !dyna->second.real_to.empty()) {
      ratio = Number(MeanStd(sac->second.real_to).first / MeanStd(dyna->second.real_to).first);
      if (sac->second.real_to.size() < sac->second.runs.size() ||
          dyna->second.real_to.size() < dyna->second.runs.size()) {
        note = " (over the seeds that reached the threshold only)";
      }
    } else if (sac != agents.end() && dyna != agents.end() && !sac->second.runs.empty() &&
               !dyna->second.real_to.empty()) {
      // SAC never reached it: its budget bounds the speedup from below.
      if (std::isfinite(sac_budget)) {
        ratio = "> " + Number(sac_budget / MeanStd(dyna->second.real_to).first);
        note = " (sac reached the threshold in none of its " +
               std::to_string(sac->second.runs.size()) + " runs of at least " +
               Grouped(sac_budget) + " real steps";
        if (dyna->second.real_to.size() < dyna->second.runs.size()) {
          note += "; dyna-sindy over the seeds that reached it only";
        }
        note += ")";
      } else {
        note = " (the sac runs have no evaluations)";
      }
    } else {
      note = " (needs both agents with at least one seed at the threshold)";
    }
    md << "\n\nSpeedup in real steps to threshold (sac / dyna-sindy): " << ratio
       << (ratio == "-" ? "" : "×") << note << "; the paper's: " << PaperSpeedup(env) << "\n";
    // The overview row, the README's table.
    const auto steps_cell = [&](const char* agent) -> std::string {
      const auto it = agents.find(agent);
      if (it == agents.end() || it->second.runs.empty()) return "-";
      const Group& g = it->second;
      const std::string reached =
          std::to_string(g.real_to.size()) + "/" + std::to_string(g.runs.size());
      if (g.real_to.empty()) {
        return "not reached (" + reached + " in " + Grouped(ShortestBudget(g)) + " real steps)";
      }
      return StepsText(g.real_to) + " (" + reached + ")";
    };
    const auto wall_cell = [&](const char* agent) -> std::string {
      const auto it = agents.find(agent);
      if (it == agents.end() || it->second.wall_to.empty()) return "-";
      return Grouped(MeanStd(it->second.wall_to).first);
    };
    const auto final_cell = [&](const char* agent) -> std::string {
      const auto it = agents.find(agent);
      return it == agents.end() ? "-" : MeanStdText(it->second.final_return);
    };
    const std::string goal = Goal(env);
    overview << "| " << env << (goal.empty() ? "" : " (" + goal + ")") << " | "
             << steps_cell("dyna-sindy") << " | " << steps_cell("sac") << " | " << ratio
             << (ratio == "-" ? "" : "×") << " | " << PaperSpeedup(env) << " | "
             << wall_cell("dyna-sindy") << " / " << wall_cell("sac") << " | "
             << final_cell("dyna-sindy") << " / " << final_cell("sac") << " |\n";
    // The plot: both curves against real steps (log scale) and against training steps.
    std::ostringstream gp;
    gp << "# gnuplot " << env << ".gp  (run in this directory)\n"
       << "set terminal pngcairo size 1400,600\nset output '" << env << ".png'\n"
       << "set multiplot layout 1,2 title '" << env << ": mean +- std over seeds'\n"
       << "set key bottom right\nset grid\nset ylabel 'evaluation return'\n";
    for (int panel = 0; panel < 2; ++panel) {
      if (panel == 0) gp << "set logscale x\nset xlabel 'real-environment steps'\n";
      else gp << "unset logscale x\nset xlabel 'training steps (real + model)'\n";
      gp << "plot ";
      const char* separator = "";
      for (const auto& [agent, group] : agents) {
        if (group.runs.empty()) continue;
        gp << separator << "'curve-" << env << "-" << agent << ".dat' using " << (panel + 1)
           << ":3:4 with yerrorlines title '" << agent << " (" << group.runs.size() << " seeds)'";
        separator = ", ";
      }
      if (threshold) gp << separator << Number(*threshold) << " title 'threshold' dt 2";
      gp << "\n";
    }
    gp << "unset multiplot\n";
    sysid::WriteFileAtomically(dir / (env + ".gp"), gp.str());
    if (RunGnuplotAtomically(dir, env + ".gp", env + ".png")) {
      md << "\n![" << env << "](" << env << ".png)\n";
    }
  }
  sysid::WriteFileAtomically(dir / "aggregate.csv", csv.str());
  // The overview goes first, after the definitions.
  std::string text = md.str();
  const std::size_t first_env = text.find("\n## ");
  text.insert(first_env == std::string::npos ? text.size() : first_env, overview.str());
  sysid::WriteFileAtomically(dir / "summary.md", text);
  std::cout << text;
}

}  // namespace

void AddSweepCommand(CLI::App& app);
namespace {
const CommandRegistration kRegistration{90, &AddSweepCommand};
}  // namespace

void AddSweepCommand(CLI::App& app) {
  auto args = std::make_shared<SweepArgs>();
  CLI::App* cmd = app.add_subcommand(
      "sweep", "Run a grid of sindy train runs (env x agent x seed) here, write it as a GNU "
               "parallel job list and a Slurm array script, or merge finished runs "
               "(--aggregate): mean +- std curves, real steps to threshold, speedup");
  cmd->add_option("--env", args->envs, "Environments (comma-separated ids or aliases)")
      ->delimiter(',');
  cmd->add_option("--agent", args->agents, "Agents: dyna-sindy, sac (comma-separated)")
      ->delimiter(',');
  cmd->add_option("--seeds", args->seeds, "Seeds A..B (inclusive), or one seed");
  cmd->add_option("--out", args->out, "Sweep directory (runs in OUT/ENV/AGENT/seedS)");
  cmd->add_option("--jobs", args->jobs, "Runs at a time on this machine")->capture_default_str();
  cmd->add_flag("--dry-run", args->dry_run, "Write jobs.txt and slurm.sh only");
  cmd->add_option("--aggregate", args->aggregate,
                  "Merge the finished runs below this directory into aggregate.csv, summary.md "
                  "and a plot per env");
  cmd->allow_extras();
  cmd->footer("Any other option is passed to every sindy train run (e.g. --steps 20000).");
  cmd->callback([args, cmd] {
    const std::vector<std::string> extras = cmd->remaining();
    if (!args->aggregate.empty()) {
      if (!args->envs.empty() || !args->out.empty() || !extras.empty()) {
        throw UsageError("--aggregate DIR takes no other option");
      }
      AggregateSweep(args->aggregate);
      return;
    }
    RunSweep(*args, extras);
  });
}

}  // namespace app
