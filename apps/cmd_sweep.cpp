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
// is installed): the rl library's sweep aggregation (rl/sweep.hpp, where the statistics, the
// groups by agent and hyperparameter preset and the comparisons of dyna-sindy with SAC and MBPO
// are defined), which this file only calls.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "cli_common.hpp"
#include "envs/env.hpp"
#include "rl/sweep.hpp"
#include "rl/training_run.hpp"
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

// Runs the jobs `width` at a time (Run() returns the failed ones' descriptions). A job whose
// directory holds a config.json but no finished summary was interrupted: it continues with
// `train --resume DIR` (and the options of its config.json). SIGINT/SIGTERM to the sweep stop new
// starts and are passed on to the running jobs.
class JobRunner {
 public:
  JobRunner(const std::string& binary, const std::vector<Job>& jobs, int width)
      : binary_(binary), jobs_(jobs), width_(width) {}

  std::vector<std::string> Run() {
    InstallHandlers();
    while (next_ < jobs_.size() || !running_.empty()) {
      StartJobs();
      if (running_.empty()) break;
      // Poll rather than block in waitpid: a signal that lands between the stop check and a
      // blocking wait would otherwise go unnoticed until a job ends on its own (hours).
      int status = 0;
      const pid_t pid = waitpid(-1, &status, WNOHANG);
      if (pid < 0) {
        if (errno == EINTR) continue;
        break;
      }
      if (pid == 0) {
        ForwardSignals();
        std::this_thread::sleep_for(std::chrono::milliseconds(50));  // prompt, and no load
        continue;
      }
      Reap(pid, status);
    }
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
    if (g_sweep_stop.load() && next_ < jobs_.size()) {
      failures_.push_back("interrupted: " + std::to_string(jobs_.size() - next_) +
                          " job(s) not started; run the same sweep again to continue");
    }
    if (skipped_ > 0) std::cerr << "sweep: " << skipped_ << " run(s) already finished, skipped\n";
    return failures_;
  }

 private:
  void InstallHandlers() {
    struct sigaction action {};
    action.sa_handler = &OnSweepSignal;
    sigemptyset(&action.sa_mask);
    g_sweep_stop.store(false);
    g_sweep_signal.store(0);
    g_sweep_signals.store(0);
    sigaction(SIGINT, &action, &old_int_);
    sigaction(SIGTERM, &action, &old_term_);
    sigemptyset(&stop_signals_);
    sigaddset(&stop_signals_, SIGINT);
    sigaddset(&stop_signals_, SIGTERM);
  }

  // Starts jobs until `width` run, the list is done or a signal came.
  void StartJobs() {
    while (!g_sweep_stop.load() && next_ < jobs_.size() &&
           static_cast<int>(running_.size()) < width_) {
      const Job& job = jobs_[next_];
      if (Finished(job.dir)) {
        ++skipped_;
        ++next_;
        continue;
      }
      fs::create_directories(job.dir);
      const bool resume = fs::exists(job.dir / "config.json");
      int fork_errno = 0;
      const pid_t pid = Spawn(job, resume, fork_errno);
      if (pid < 0) {
        failures_.push_back(job.dir.string() + ": fork failed: " + std::strerror(fork_errno));
        ++next_;
        continue;
      }
      std::cerr << "sweep: " << (resume ? "resumed " : "started ") << job.env << " " << job.agent
                << " seed " << job.seed << " (" << next_ + 1 << "/" << jobs_.size() << ")";
      if (resume) std::cerr << " from its checkpoint, with the options of its config.json";
      std::cerr << '\n';
      running_[pid] = next_++;
    }
  }

  // Forks and execs the job (output to its train.log); returns the child's pid, or -1 with
  // `fork_errno` set.
  pid_t Spawn(const Job& job, bool resume, int& fork_errno) {
    const std::string log = (job.dir / "train.log").string();
    std::vector<std::string> args =
        resume ? std::vector<std::string>{"train", "--resume", job.dir.string()} : job.argv;
    args.insert(args.begin(), binary_);
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    // The job starts with SIGINT/SIGTERM blocked and its own handlers unblock them (see
    // cmd_train.cpp), so a signal passed on before then waits instead of being lost or killing
    // it without a checkpoint.
    sigset_t previous;
    sigprocmask(SIG_BLOCK, &stop_signals_, &previous);
    const pid_t pid = fork();
    if (pid == 0) {
      sigaction(SIGINT, &old_int_, nullptr);
      sigaction(SIGTERM, &old_term_, nullptr);
      const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (fd >= 0) {
        dup2(fd, STDOUT_FILENO);
        dup2(fd, STDERR_FILENO);
        close(fd);
      }
      execv(binary_.c_str(), argv.data());
      std::fprintf(stderr, "sindy sweep: cannot run %s: %s\n", binary_.c_str(),
                   std::strerror(errno));
      _exit(127);
    }
    fork_errno = errno;
    sigprocmask(SIG_SETMASK, &previous, nullptr);
    return pid;
  }

  // A Ctrl-C on a terminal reaches the jobs already (same process group); a kill of the sweep
  // alone does not. Each signal is passed on (a second Ctrl-C too); a job told twice still
  // checkpoints once.
  void ForwardSignals() {
    const int received = g_sweep_signals.load();
    if (received <= forwarded_) return;
    for (const auto& [child, index] : running_) {
      kill(child, g_sweep_signal.load());
      signalled_.insert(child);
    }
    forwarded_ = received;
  }

  // A job ended: reports it, and records a failure.
  void Reap(pid_t pid, int status) {
    const auto it = running_.find(pid);
    if (it == running_.end()) return;
    const Job& job = jobs_[it->second];
    running_.erase(it);
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    if (!ok) {
      std::ostringstream what;
      what << job.dir.string() << ": ";
      const bool interrupted = signalled_.count(pid) > 0;
      if (interrupted) what << "interrupted, ";
      if (WIFEXITED(status)) what << "exit " << WEXITSTATUS(status);
      else what << "killed by signal " << WTERMSIG(status);
      what << " (see " << (job.dir / "train.log").string() << ")";
      failures_.push_back(what.str());
      std::cerr << (interrupted ? "sweep: stopped " : "sweep: FAILED ") << what.str() << '\n';
    } else {
      std::cerr << "sweep: done " << job.env << " " << job.agent << " seed " << job.seed << '\n';
    }
    signalled_.erase(pid);
  }

  const std::string& binary_;
  const std::vector<Job>& jobs_;
  const int width_;
  struct sigaction old_int_ {}, old_term_ {};
  sigset_t stop_signals_{};
  std::map<pid_t, std::size_t> running_;
  std::set<pid_t> signalled_;  // jobs the sweep passed a signal on to
  std::vector<std::string> failures_;
  std::size_t next_ = 0;
  long skipped_ = 0;
  int forwarded_ = 0;  // signals passed on so far
};

// The checks of the options, and the env ids they name.
std::vector<std::string> CheckedEnvs(const SweepArgs& args, const std::vector<std::string>& extras) {
  if (args.envs.empty()) throw UsageError("--env is required (or --aggregate DIR)");
  if (args.agents.empty()) {
    throw UsageError("--agent is required (dyna-sindy, sac, mbpo; comma-separated)");
  }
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
  return envs;
}

// The grid: one job per env × agent × seed, in that order, in the sweep directory `out`.
struct Grid {
  fs::path out;
  std::vector<Job> jobs;
};

Grid MakeGrid(const SweepArgs& args, const std::vector<std::string>& extras) {
  const std::vector<std::string> envs = CheckedEnvs(args, extras);
  const std::vector<std::string> agents = SplitNames(args.agents, "--agent");
  for (const std::string& agent : agents) {
    try {
      rl::ParseAgentKind(agent);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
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
  return {out, std::move(jobs)};
}

// OUT/jobs.txt and OUT/slurm.sh.
void WriteJobFiles(const std::string& binary, const std::vector<Job>& jobs, const fs::path& out) {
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
}

void RunSweep(const SweepArgs& args, const std::vector<std::string>& extras) {
  const Grid grid = MakeGrid(args, extras);
  const fs::path& out = grid.out;
  const std::vector<Job>& jobs = grid.jobs;
  const std::string binary = fs::read_symlink("/proc/self/exe").string();
  WriteJobFiles(binary, jobs, out);
  std::cout << jobs.size() << " runs; job list in " << (out / "jobs.txt").string()
            << " (parallel -j " << args.jobs << " < jobs.txt), Slurm array in "
            << (out / "slurm.sh").string() << '\n';
  if (args.dry_run) return;
  const std::vector<std::string> failures = JobRunner(binary, jobs, args.jobs).Run();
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

// --aggregate: rl::AggregateRuns over every run below DIR, written by rl::WriteSweepAggregate
// (aggregate.csv, summary.md, the plots; definitions in rl/sweep.hpp); summary.md is printed.
void AggregateSweep(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw UsageError("--aggregate " + dir.string() + ": not a directory");
  std::vector<rl::SweepRun> runs;
  for (const fs::path& summary : rl::FindRunSummaries(dir)) {
    runs.push_back(rl::ReadSweepRun(summary.parent_path()));
  }
  if (runs.empty()) {
    throw UsageError("--aggregate " + dir.string() + ": no summary.json below it (no finished "
                                                     "sindy train runs)");
  }
  std::cout << rl::WriteSweepAggregate(rl::AggregateRuns(std::move(runs)), dir);
}

}  // namespace

void AddSweepCommand(CLI::App& app);
namespace {
const CommandRegistration kRegistration{90, &AddSweepCommand};
}  // namespace

void AddSweepCommand(CLI::App& app) {
  auto args = std::make_shared<SweepArgs>();
  CLI::App* cmd = app.add_subcommand(
      "sweep",
      "Run a grid of sindy train runs (env x agent x seed) here, write it as a GNU "
      "parallel job list and a Slurm array script, or merge finished runs "
      "(--aggregate): mean +- std curves, real steps to threshold, speedups over SAC and "
      "MBPO");
  cmd->add_option("--env", args->envs, "Environments (comma-separated ids or aliases)")
      ->delimiter(',');
  cmd->add_option("--agent", args->agents, "Agents: dyna-sindy, sac, mbpo (comma-separated)")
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
