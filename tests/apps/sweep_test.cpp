// `sindy sweep`: the job files of a dry run, a small local sweep where one job fails, a sweep
// stopped by a signal to itself alone, a rerun that resumes, the aggregation of fabricated
// run directories whose means and standard deviations are known, the per-env thresholds, goals
// and paper speedups (over SAC and MBPO) of the aggregate read from the protocol table
// (envs/protocol.hpp), and --aggregate as a thin shell over the rl library's sweep aggregation
// (rl/sweep.hpp; its statistics are tested in tests/rl/sweep_test.cpp).
#include <signal.h>
#include <sys/wait.h>

#include <boost/test/unit_test.hpp>
#include <chrono>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "envs/protocol.hpp"
#include "rl/sweep.hpp"
#include "sysid/csv.hpp"
#include "test_util.hpp"

namespace {

using test_util::Contains;
using test_util::Quote;

using test_util::ReadText;
using test_util::RunSindy;
using test_util::TempDir;

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// A run directory as sindy train leaves it: summary.json and learning_curve.csv.
void FakeRun(const std::filesystem::path& dir, const std::string& agent, int seed,
             const std::string& status, double wall, const std::vector<double>& real,
             const std::vector<double>& model, const std::vector<double>& returns,
             const std::string& env = "Pendulum-v1") {
  std::filesystem::create_directories(dir);
  // The gate keys as sindy train writes them: dyna-sindy's free-run gate takes no real step, sac
  // and mbpo have none.
  const bool gated = agent != "sac" && agent != "mbpo";
  const nlohmann::json summary = {{"env", env},
                                  {"agent", agent},
                                  {"seed", seed},
                                  {"threshold", nullptr},
                                  {"status", status},
                                  {"wall_seconds", wall},
                                  {"gate", gated ? nlohmann::json("free-run") : nlohmann::json()},
                                  {"gate_real_steps", 0}};
  std::ofstream(dir / "summary.json") << summary.dump(2);
  std::ofstream curve(dir / "learning_curve.csv");
  curve << "real_steps,model_steps,return_mean,return_std,wall_seconds\n";
  for (std::size_t i = 0; i < real.size(); ++i) {
    curve << real[i] << ',' << model[i] << ',' << returns[i] << ",1," << i << '\n';
  }
}

}  // namespace

BOOST_AUTO_TEST_SUITE(sweep)

// A dry run writes one sindy train command per env × agent × seed, with the extra options passed
// through, and a Slurm array over them; nothing is run.
BOOST_AUTO_TEST_CASE(dry_run_writes_the_job_list_and_slurm_array) {
  TempDir dir;
  const auto out = dir / "grid";
  const auto result = RunSindy("sweep --env pendulum,cartpole --agent dyna-sindy,sac --seeds 3..5 "
                               "--out " + Quote(out) + " --dry-run --steps 1234",
                               dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const auto lines = Lines(ReadText(out / "jobs.txt"));
  BOOST_TEST_REQUIRE(lines.size() == 12u);  // 2 envs × 2 agents × 3 seeds
  for (const std::string& line : lines) {
    BOOST_TEST(Contains(line, "'train' '--env' '"));
    BOOST_TEST(Contains(line, "'--steps' '1234'"));
    BOOST_TEST(Contains(line, "train.log"));
  }
  BOOST_TEST(Contains(lines.front(), "'--env' 'Pendulum-v1' '--agent' 'dyna-sindy' '--seed' '3'"));
  BOOST_TEST(Contains(lines.front(), (out / "Pendulum-v1" / "dyna-sindy" / "seed3").string()));
  BOOST_TEST(Contains(lines.back(), "'--env' 'CartPole-v1' '--agent' 'sac' '--seed' '5'"));
  const std::string slurm = ReadText(out / "slurm.sh");
  BOOST_TEST(Contains(slurm, "#SBATCH --array=1-12\n"));
  BOOST_TEST(Contains(slurm, "SLURM_ARRAY_TASK_ID"));
  BOOST_TEST(!std::filesystem::exists(out / "Pendulum-v1"));  // nothing ran
}

// Two tiny runs here: dyna-sindy with a linear library is refused by the validation gate (exit 1),
// sac is not affected by --library and finishes; the sweep reports the failure and exits 1.
BOOST_AUTO_TEST_CASE(local_sweep_reports_a_failed_job_and_runs_the_others) {
  TempDir dir;
  const auto out = dir / "local";
  const auto result = RunSindy(
      "sweep --env pendulum --agent dyna-sindy,sac --seeds 1 --jobs 1 --out " + Quote(out) +
          " --steps 300 --hidden 16,16 --batch-size 32 --eval-interval 150 --eval-episodes 1"
          " --learning-starts 100 --library poly:1",
      dir.path());
  BOOST_TEST(result.exit_code == 1);
  BOOST_TEST(Contains(result.err, "1 of 2 runs failed"));
  BOOST_TEST(Contains(result.err, "dyna-sindy"));
  BOOST_TEST(Contains(ReadText(out / "Pendulum-v1" / "dyna-sindy" / "seed1" / "train.log"),
                      "rejected by the validation gate"));
  const auto sac = nlohmann::json::parse(
      ReadText(out / "Pendulum-v1" / "sac" / "seed1" / "summary.json"));
  BOOST_TEST(sac["status"] == "finished");
}

// SIGTERM to the sweep process alone (as `kill PID` sends it; a Ctrl-C reaches the whole process
// group anyway) is passed on to the running job, which checkpoints and stops: the sweep exits 1
// within seconds, naming the job as interrupted, and no other job starts. The job is a SAC run of
// 2·10^7 steps with tiny networks (10^6 of them took 21 s here, so ~7 min); without the forwarding
// the sweep would wait for it to finish, so the 60 s bound below fails in that case and holds
// with a wide margin otherwise (the job stops at its next episode boundary, 200 steps, and the
// sweep polls every 50 ms). The signal is sent once the job's config.json exists, which sindy
// train writes after installing its handlers.
BOOST_AUTO_TEST_CASE(sigterm_to_the_sweep_alone_checkpoints_the_running_jobs) {
  using Clock = std::chrono::steady_clock;
  TempDir dir;
  const auto out = dir / "stopped";
  const auto empty = dir / "empty-path";
  std::filesystem::create_directories(empty);
  const auto run = out / "Pendulum-v1" / "sac" / "seed1";
  const pid_t pid = test_util::SpawnSindy(
      {"sweep", "--env", "pendulum", "--agent", "sac", "--seeds", "1..2", "--jobs", "1", "--out",
       out.string(), "--steps", "20000000", "--hidden", "16,16", "--batch-size", "32",
       "--eval-interval", "500000", "--learning-starts", "100"},
      dir / "sweep.log", empty);
  BOOST_TEST_REQUIRE(pid > 0);
  const auto started = Clock::now();
  while (Clock::now() - started < std::chrono::seconds(60) &&
         !std::filesystem::exists(run / "config.json")) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ::kill(pid, SIGTERM);
  const auto signalled = Clock::now();
  int status = 0;
  pid_t waited = 0;
  while ((waited = ::waitpid(pid, &status, WNOHANG)) == 0 &&
         Clock::now() - signalled < std::chrono::seconds(60)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (waited == 0) {  // still running: the signal was not passed on
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    ::system(("pkill -KILL -f " + Quote(out)).c_str());
  }
  BOOST_TEST_REQUIRE(waited == pid, "the sweep did not stop within 60 s of SIGTERM");
  BOOST_TEST(WIFEXITED(status));
  BOOST_TEST(WEXITSTATUS(status) == 1);
  const std::string log = ReadText(dir / "sweep.log");
  BOOST_TEST(Contains(log, "sweep: stopped " + run.string() + ": interrupted, exit 1"));
  BOOST_TEST(Contains(log, "1 job(s) not started"));
  BOOST_TEST(std::filesystem::exists(run / "checkpoint.bin"));
  BOOST_TEST(Contains(ReadText(run / "train.log"), "checkpoint written"));
  BOOST_TEST(!std::filesystem::exists(out / "Pendulum-v1" / "sac" / "seed2"));
}

// Running the same sweep again continues an interrupted run from its checkpoint (train --resume)
// to the learning curve of an uninterrupted one. The interruption is train's
// --stop-after-episodes, passed through by the first sweep (exit 1, "stopped" in summary.json).
BOOST_AUTO_TEST_CASE(running_the_sweep_again_resumes_interrupted_runs) {
  TempDir dir;
  const std::string grid = " --env pendulum --agent dyna-sindy --seeds 4 --jobs 1"
                           " --steps 600 --hidden 16,16 --batch-size 32 --eval-interval 200"
                           " --eval-episodes 1 --learning-starts 100";
  const auto whole = dir / "whole";
  const auto parts = dir / "parts";
  BOOST_TEST_REQUIRE(RunSindy("sweep --out " + Quote(whole) + grid, dir.path()).exit_code == 0);
  const auto stopped =
      RunSindy("sweep --out " + Quote(parts) + grid + " --stop-after-episodes 1", dir.path());
  BOOST_TEST_REQUIRE(stopped.exit_code == 1, stopped.err);
  const auto run = [](const std::filesystem::path& root) {
    return root / "Pendulum-v1" / "dyna-sindy" / "seed4";
  };
  BOOST_TEST(nlohmann::json::parse(ReadText(run(parts) / "summary.json"))["status"] == "stopped");
  const auto again = RunSindy("sweep --out " + Quote(parts) + grid, dir.path());
  BOOST_TEST_REQUIRE(again.exit_code == 0, again.err);
  BOOST_TEST(Contains(again.err, "sweep: resumed Pendulum-v1 dyna-sindy seed 4"));
  BOOST_TEST(nlohmann::json::parse(ReadText(run(parts) / "summary.json"))["status"] == "finished");
  const sysid::Table a = sysid::ReadCsv(run(whole) / "learning_curve.csv");
  const sysid::Table b = sysid::ReadCsv(run(parts) / "learning_curve.csv");
  BOOST_TEST_REQUIRE(a.values.rows() == b.values.rows());
  BOOST_TEST((a.values.leftCols(4) - b.values.leftCols(4)).cwiseAbs().maxCoeff() == 0.0);
  // The job list reruns a line the same way.
  const std::string jobs = ReadText(parts / "jobs.txt");
  BOOST_TEST(Contains(jobs, "/config.json' ]; then "));
  BOOST_TEST(Contains(jobs, " train --resume '" + run(parts).string() + "'; else "));
}

// Fabricated runs with round numbers. sac: seed 0 returns -1200, -1000, -150 and seed 1 -1400,
// -800, -250 at 0, 100, 200 real steps: means -1300, -900, -200 and population stds 100, 100, 50
// (all exact in binary floating point). Against Pendulum's threshold -200 only seed 0 gets there,
// at 200 real steps. dyna-sindy: 20 real steps throughout, seed 0 reaches -200 at 1000 model
// steps and seed 1 at 2000: real steps 20 ± 0, model steps 1500 ± 500, speedup 200 / 20 = 10.
// A rejected run is counted apart, not averaged.
BOOST_AUTO_TEST_CASE(aggregate_computes_the_documented_means) {
  TempDir dir;
  const auto root = dir / "sweep";
  FakeRun(root / "Pendulum-v1" / "sac" / "seed0", "sac", 0, "finished", 10.0, {0, 100, 200},
          {0, 0, 0}, {-1200, -1000, -150});
  FakeRun(root / "Pendulum-v1" / "sac" / "seed1", "sac", 1, "finished", 30.0, {0, 100, 200},
          {0, 0, 0}, {-1400, -800, -250});
  FakeRun(root / "Pendulum-v1" / "dyna-sindy" / "seed0", "dyna-sindy", 0, "finished", 5.0,
          {20, 20, 20}, {0, 1000, 2000}, {-1000, -190, -150});
  FakeRun(root / "Pendulum-v1" / "dyna-sindy" / "seed1", "dyna-sindy", 1, "finished", 5.0,
          {20, 20, 20}, {0, 1000, 2000}, {-1000, -500, -180});
  FakeRun(root / "Pendulum-v1" / "dyna-sindy" / "seed2", "dyna-sindy", 2, "model_rejected", 1.0,
          {20}, {0}, {-1500});
  const auto result = RunSindy("sweep --aggregate " + Quote(root), dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);

  const auto lines = Lines(ReadText(root / "aggregate.csv"));
  BOOST_TEST_REQUIRE(lines.size() == 7u);  // header + 3 points × 2 agents
  BOOST_TEST(lines[0] ==
             "env,agent,point,seeds,real_steps,model_steps,return_mean,return_std,wall_seconds");
  std::map<std::string, std::vector<double>> rows;  // "agent/point" -> numbers after `point`
  for (std::size_t i = 1; i < lines.size(); ++i) {
    std::vector<std::string> cells;
    std::istringstream in(lines[i]);
    for (std::string cell; std::getline(in, cell, ',');) cells.push_back(cell);
    BOOST_TEST_REQUIRE(cells.size() == 9u);
    BOOST_TEST(cells[0] == "Pendulum-v1");
    std::vector<double> numbers;
    for (std::size_t c = 3; c < cells.size(); ++c) numbers.push_back(std::stod(cells[c]));
    rows[cells[1] + "/" + cells[2]] = numbers;
  }
  // seeds, real_steps, model_steps, return_mean, return_std
  const auto check = [&](const std::string& key, std::vector<double> expected) {
    BOOST_TEST_REQUIRE(rows.count(key) == 1u, key);
    for (std::size_t i = 0; i < expected.size(); ++i) BOOST_TEST(rows[key][i] == expected[i], key);
  };
  check("sac/0", {2, 0, 0, -1300, 100});
  check("sac/1", {2, 100, 0, -900, 100});
  check("sac/2", {2, 200, 0, -200, 50});
  check("dyna-sindy/1", {2, 20, 1000, -345, 155});
  check("dyna-sindy/2", {2, 20, 2000, -165, 15});

  const std::string summary = ReadText(root / "summary.md");
  BOOST_TEST(Contains(summary, "## Pendulum-v1 (threshold -200)"));
  BOOST_TEST(Contains(summary, "| dyna-sindy | 2 (+1 not finished) | 2/2 | free-run gate, no "
                               "real steps | 20 ± 0 | 1,500 ± 500 |"));
  BOOST_TEST(Contains(summary, "| sac | 2 | 1/2 | - | 200 ± 0 | 0 ± 0 |"));
  BOOST_TEST(Contains(summary, "| 20 ± 10 |"));  // sac's wall seconds per run: 10 and 30
  BOOST_TEST(Contains(summary, "(sac / dyna-sindy): 10×"));
  BOOST_TEST(Contains(summary, "the paper's: 60×"));
  // The overview row (the README's table), before the per-env sections. No mbpo runs: its
  // three cells are "-", and so is the untuned-sac one (the sac column is untuned). Wall seconds at the threshold: the fabricated wall column is the
  // evaluation's index, dyna-sindy 1 and 2 (mean 1.5, rounded to 2), sac 2. Final returns:
  // dyna-sindy -150 and -180, sac -150 and -250. Stays solved: dyna-sindy from points 1 and 2
  // (20 real steps each), sac seed 0 from point 2 (200), seed 1 never (it ends at -250). Wall
  // seconds per run: dyna-sindy 5, sac 20 (10 and 30); no summary records updates.
  BOOST_TEST(Contains(summary,
                      "| Pendulum-v1 (20 real steps, no fine-tuning) | 20 ± 0 (2/2; "
                      "free-run gate, no real steps) | 200 ± 0 (1/2) | 10× | 60× | - | - | - "
                      "| - | 20 ± 0 (2/2) / 200 ± 0 (1/2) (10×) | 2 / 2 | -165 ± 15 / "
                      "-200 ± 50 | - | 5 s / 20 s / - |"));
  BOOST_TEST(summary.find("## Dyna-SINDy against SAC") < summary.find("## Pendulum-v1"));
  BOOST_TEST(Contains(summary, "status model_rejected"));
  BOOST_TEST(std::filesystem::exists(root / "Pendulum-v1.gp"));
}

// sac never reaches MountainCar's 90 within 3,000 and 4,000 real steps; dyna-sindy reaches it at
// 50 real steps: the speedup is bounded below by the shorter sac budget, 3000 / 50 = 60.
BOOST_AUTO_TEST_CASE(aggregate_bounds_the_speedup_when_sac_never_reaches_the_threshold) {
  TempDir dir;
  const auto root = dir / "sweep";
  const std::string env = "MountainCarContinuous-v0";
  FakeRun(root / env / "sac" / "seed0", "sac", 0, "finished", 10.0, {0, 1500, 3000}, {0, 0, 0},
          {-30, -1, 0}, env);
  FakeRun(root / env / "sac" / "seed1", "sac", 1, "finished", 10.0, {0, 2000, 4000}, {0, 0, 0},
          {-30, -2, -1}, env);
  FakeRun(root / env / "dyna-sindy" / "seed0", "dyna-sindy", 0, "finished", 5.0, {50, 50},
          {0, 1000}, {-1, 93}, env);
  const auto result = RunSindy("sweep --aggregate " + Quote(root), dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const std::string summary = ReadText(root / "summary.md");
  BOOST_TEST(Contains(summary, "| sac | 2 | 0/2 | - | - |"));  // no gate, not reached
  BOOST_TEST(Contains(summary, "(sac / dyna-sindy): > 60× (sac reached the threshold in none of "
                               "its 2 runs of at least 3,000 real steps)"), summary);
  BOOST_TEST(Contains(summary,
                      "| MountainCarContinuous-v0 (100 real steps) | 50 ± 0 (1/1; "
                      "free-run gate, no real steps) | not reached (0/2 in 3,000 real "
                      "steps) | > 60× | 500× | - | - | - | - | 50 ± 0 (1/1) / never (0/2) "
                      "(> 60×) | 1 / - |"));
}

// The aggregate's per-env threshold (for runs that recorded none), goal and paper speedups (over
// SAC and over MBPO) are the protocol table's, the one validate and train read (envs::Protocol):
// one fabricated run per env and agent, none of them recording a threshold. mbpo never reaches
// it in 1000 real steps, dyna-sindy at 20: the speedup over mbpo is > 50×.
BOOST_AUTO_TEST_CASE(aggregate_reads_thresholds_and_goals_from_the_protocol_table) {
  TempDir dir;
  const auto root = dir / "sweep";
  for (const envs::EnvProtocol& protocol : envs::Protocols()) {
    const std::string& env = protocol.env_id;
    FakeRun(root / env / "sac" / "seed0", "sac", 0, "finished", 10.0, {0, 1000}, {0, 0},
            {-1e4, -1e4}, env);
    FakeRun(root / env / "dyna-sindy" / "seed0", "dyna-sindy", 0, "finished", 5.0, {20, 20},
            {0, 1000}, {-1e4, 1e4}, env);
    FakeRun(root / env / "mbpo" / "seed0", "mbpo", 0, "finished", 10.0, {0, 1000}, {0, 0},
            {-1e4, -1e4}, env);
  }
  const auto result = RunSindy("sweep --aggregate " + Quote(root), dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const std::string summary = ReadText(root / "summary.md");
  for (const envs::EnvProtocol& protocol : envs::Protocols()) {
    std::ostringstream threshold;
    threshold << protocol.comparison_threshold;
    BOOST_TEST(Contains(summary, "## " + protocol.env_id + " (threshold " + threshold.str() + ")"),
               protocol.env_id);
    BOOST_TEST(Contains(summary, "| " + protocol.env_id + " (" + protocol.Goal() + ") | 20 ± 0 (1/1;"),
               protocol.env_id);
    BOOST_TEST(Contains(summary, "| " + protocol.paper_speedup + " |"), protocol.env_id);
    BOOST_TEST(Contains(summary, "| not reached (0/1 in 1,000 real steps) | > 50× | " +
                                     protocol.paper_mbpo_speedup + " |"),
               protocol.env_id);
    BOOST_TEST(Contains(summary,
                        "(mbpo / dyna-sindy): > 50× (mbpo reached the threshold in none "
                        "of its 1 runs of at least 1,000 real steps); the paper's: " +
                            protocol.paper_mbpo_speedup + "\n"),
               protocol.env_id);
  }
  BOOST_TEST(Contains(summary, "## Pendulum-v1 (threshold -200)"));
  BOOST_TEST(Contains(summary, "| MountainCarContinuous-v0 (100 real steps) |"));
}

// A real `sindy train` run with the validation gate, aggregated: its real steps to threshold (a
// threshold its first evaluation reaches) are the SINDy data's R plus the steps its gate took,
// which the summary names ("gate", "gate_real_steps"), and the speedup over a sac run divides by
// them; the overview's cell names the gate and its steps.
BOOST_AUTO_TEST_CASE(aggregate_counts_the_validation_gates_real_steps_in_the_ratio) {
  TempDir dir;
  const auto root = dir / "sweep";
  const auto run = root / "Pendulum-v1" / "dyna-sindy" / "seed3";
  const auto trained = RunSindy("train --env pendulum --agent dyna-sindy --seed 3 --steps 200 "
                                "--hidden 16,16 --batch-size 32 --eval-interval 200 "
                                "--eval-episodes 1 --learning-starts 100 --return-threshold -1e9 "
                                "--out " + Quote(run),
                                dir.path());
  BOOST_TEST_REQUIRE(trained.exit_code == 0, trained.err);
  const auto summary = nlohmann::json::parse(ReadText(run / "summary.json"));
  BOOST_TEST(summary["gate"] == "validation");
  const long gate_steps = summary["gate_real_steps"].get<long>();
  const long first = envs::Protocol("Pendulum-v1").rollout_steps + gate_steps;
  BOOST_TEST(gate_steps > 0);
  BOOST_TEST(summary["real_steps_to_threshold"].get<long>() == first);
  FakeRun(root / "Pendulum-v1" / "sac" / "seed0", "sac", 0, "finished", 10.0, {0, 5000},
          {0, 0}, {-1e4, 1e4});  // reaches -200 at 5000 real steps
  const auto result = RunSindy("sweep --aggregate " + Quote(root), dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  const rl::SweepAggregate aggregate = rl::AggregateSweep(root);
  const rl::SweepEnv& env = aggregate.envs.at("Pendulum-v1");
  BOOST_TEST(env.agents.at("dyna-sindy").real_steps_to_threshold.mean == first);
  BOOST_TEST(env.speedup.value == 5000.0 / first);
  const std::string text = ReadText(root / "summary.md");
  BOOST_TEST(env.agents.at("dyna-sindy").gate_real_steps.mean == gate_steps);
  const std::string gate = rl::SweepGateText(env.agents.at("dyna-sindy"));
  BOOST_TEST(gate.rfind("validation gate, ", 0) == 0u, gate);
  BOOST_TEST(Contains(text, "(1/1; " + gate + ")"), text);
}

// What --aggregate prints and writes is the rl library's rendering of rl::AggregateSweep over the
// same directory: summary.md (also printed), aggregate.csv, the plot scripts and data.
BOOST_AUTO_TEST_CASE(aggregate_prints_and_writes_the_rl_librarys_rendering) {
  TempDir dir;
  const auto root = dir / "sweep";
  const std::string car = "MountainCarContinuous-v0";
  FakeRun(root / "Pendulum-v1" / "sac" / "seed0", "sac", 0, "finished", 10.0, {0, 100, 200},
          {0, 0, 0}, {-1200, -1000, -150});
  FakeRun(root / "Pendulum-v1" / "sac" / "seed1", "sac", 1, "finished", 30.0, {0, 100},
          {0, 0}, {-1400, -800});
  FakeRun(root / "Pendulum-v1" / "dyna-sindy" / "seed0", "dyna-sindy", 0, "finished", 5.0,
          {20, 20, 20}, {0, 1000, 2000}, {-1000, -190, -150});
  FakeRun(root / "Pendulum-v1" / "dyna-sindy" / "seed1", "dyna-sindy", 1, "stopped", 1.0, {20},
          {0}, {-1500});
  FakeRun(root / car / "sac" / "seed0", "sac", 0, "finished", 10.0, {0, 3000}, {0, 0}, {-30, 0},
          car);
  FakeRun(root / car / "dyna-sindy" / "seed0", "dyna-sindy", 0, "finished", 5.0, {50, 50},
          {0, 1000}, {-1, 93}, car);
  const rl::SweepAggregate expected = rl::AggregateSweep(root);  // reads only
  const auto result = RunSindy("sweep --aggregate " + Quote(root), dir.path());
  BOOST_TEST_REQUIRE(result.exit_code == 0, result.err);
  std::set<std::string> plotted;  // the envs whose plot gnuplot drew (none without gnuplot)
  for (const auto& [env, ignored] : expected.envs) {
    if (std::filesystem::exists(root / (env + ".png"))) plotted.insert(env);
  }
  const std::string summary = rl::SweepSummaryMarkdown(expected, plotted);
  BOOST_TEST(result.out == summary);
  BOOST_TEST(ReadText(root / "summary.md") == summary);
  BOOST_TEST(ReadText(root / "aggregate.csv") == rl::SweepCurveCsv(expected));
  for (const auto& [env, e] : expected.envs) {
    BOOST_TEST(ReadText(root / (env + ".gp")) == rl::SweepPlotScript(e), env);
    for (const auto& [agent, group] : e.agents) {
      BOOST_TEST(ReadText(root / rl::SweepCurveDataName(group)) == rl::SweepCurveData(group), agent);
    }
  }
}

BOOST_AUTO_TEST_CASE(bad_input_exits_2_naming_the_option) {
  TempDir dir;
  const auto out = Quote(dir / "x");
  auto r = RunSindy("sweep --env pendulum --agent sac --seeds 3..1 --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "--seeds '3..1'"));
  r = RunSindy("sweep --env pendulum --agent ppo --seeds 0 --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "--agent 'ppo'"));
  r = RunSindy("sweep --env nowhere --agent sac --seeds 0 --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "--env"));
  r = RunSindy("sweep --env pendulum --agent sac --seeds 0 --seed 4 --out " + out, dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "--seed is set per run"));
  std::filesystem::create_directories(dir / "empty");
  r = RunSindy("sweep --aggregate " + Quote(dir / "empty"), dir.path());
  BOOST_TEST(r.exit_code == 2);
  BOOST_TEST(Contains(r.err, "no summary.json"));
}

// scripts/rl-sweep, which makes the shipped runs, runs every agent for the run lengths of the
// protocol table (envs::EnvProtocol::dyna_steps, sac_steps, mbpo_steps) that `sindy train` takes
// by default; only the rl-zoo runs may give their own (the zoo's budget, or less).
BOOST_AUTO_TEST_CASE(the_sweep_script_runs_the_protocols_run_lengths) {
  std::istringstream script(test_util::ReadText(std::string(SINDY_SOURCE_DIR) + "/scripts/rl-sweep"));
  const auto value = [](const std::string& line, const std::string& option) {
    const std::size_t at = line.find(" " + option + " ");
    if (at == std::string::npos) return std::string();
    const std::size_t from = at + option.size() + 2;
    return line.substr(from, line.find(' ', from) - from);
  };
  int checked = 0;
  for (std::string line; std::getline(script, line);) {
    if (line.rfind("sweep --env ", 0) != 0 || line.find("rl-zoo") != std::string::npos) continue;
    const std::string agent = value(line, "--agent");
    const std::string steps = value(line, "--steps");
    BOOST_TEST_REQUIRE(!steps.empty(), line);
    std::istringstream envs_list(value(line, "--env"));
    for (std::string env; std::getline(envs_list, env, ',');) {
      const envs::EnvProtocol& p = envs::Protocol(env);
      const long expected = agent == "dyna-sindy" ? p.dyna_steps
                            : agent == "sac"      ? p.sac_steps
                                                  : p.mbpo_steps;
      BOOST_TEST(std::stol(steps) == expected, line);
      ++checked;
    }
  }
  BOOST_TEST(checked >= 11);  // 4 dyna-sindy, 4 sac, 3 mbpo
}

BOOST_AUTO_TEST_SUITE_END()
