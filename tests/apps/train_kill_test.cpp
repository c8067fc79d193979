// `sindy train` killed with SIGKILL at seeded pseudo-random moments and restarted with --resume
// ends with the learning curve and summary of an uninterrupted run, and at every kill point each
// file in the run directory is complete (JSON parses, CSV parses): results and checkpoints are
// written to a temporary file and renamed.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/test/unit_test.hpp>
#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "sysid/csv.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using test_util::ReadText;
using test_util::TempDir;

// A small Dyna-SINDy run on Pendulum: about 150 episodes, ~1-3 s. --checkpoint-seconds 0.001
// checkpoints at (almost) every episode boundary, so a kill lands between checkpoints.
std::vector<std::string> TrainArgs(const fs::path& out) {
  return {"train", "--env", "pendulum", "--agent", "dyna-sindy", "--seed", "11",
          "--steps", "20000", "--hidden", "16,16", "--batch-size", "32",
          "--eval-interval", "2000", "--eval-episodes", "2", "--learning-starts", "100",
          "--model-episodes", "1", "--checkpoint-seconds", "0.001", "--out", out.string()};
}

// Started with test_util::SpawnSindy and an empty PATH directory (no gnuplot step: gnuplot runs
// as a grandchild that SIGKILL of sindy does not reach, and its PNG is not compared here).
const auto Spawn = test_util::SpawnSindy;

struct Outcome {
  bool killed = false;
  int exit_code = -1;
};

// Waits up to `delay` for the process; kills it with SIGKILL if it is still running then.
Outcome WaitOrKill(pid_t pid, std::chrono::microseconds delay) {
  const auto deadline = Clock::now() + delay;
  int status = 0;
  while (Clock::now() < deadline) {
    if (::waitpid(pid, &status, WNOHANG) == pid) {
      return {false, WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status)};
    }
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  if (WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) return {true, -1};
  return {false, WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status)};
}

int RunToEnd(const std::vector<std::string>& args, const fs::path& log, const fs::path& empty) {
  return WaitOrKill(Spawn(args, log, empty), std::chrono::minutes(5)).exit_code;
}

bool IsTemporary(const std::string& name) {
  return !name.empty() && name[0] == '.' && name.find(".tmp.") != std::string::npos;
}

// Every file of the run directory under its final name is complete. Returns the number of
// temporaries (hidden .NAME.tmp.PID.N files of a write the kill interrupted).
int CheckEveryFileIsComplete(const fs::path& dir, const std::string& context) {
  int temporaries = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (IsTemporary(name)) {
      ++temporaries;
      continue;
    }
    const std::string ext = entry.path().extension().string();
    if (ext == ".json") {
      BOOST_CHECK_NO_THROW(nlohmann::json::parse(ReadText(entry.path())));
    } else if (ext == ".csv") {
      BOOST_CHECK_NO_THROW(sysid::ReadCsv(entry.path()));
    } else {
      // checkpoint.bin: its completeness is checked by the --resume that reads it whole (a
      // truncated checkpoint is an error, exit 2). Text files: not empty.
      BOOST_TEST(fs::file_size(entry.path()) > 0u, context << ": " << name << " is empty");
    }
  }
  return temporaries;
}

// The learning curve without its wall-clock column.
Eigen::MatrixXd CurveWithoutWallTime(const fs::path& dir) {
  const sysid::Table table = sysid::ReadCsv(dir / "learning_curve.csv");
  BOOST_TEST_REQUIRE(table.names.size() == 5u);
  BOOST_TEST_REQUIRE(table.names[4] == "wall_seconds");
  return table.values.leftCols(4);
}

nlohmann::json SummaryWithoutWallTime(const fs::path& dir) {
  nlohmann::json summary = nlohmann::json::parse(ReadText(dir / "summary.json"));
  summary.erase("wall_seconds");
  return summary;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(train_kill)

BOOST_AUTO_TEST_CASE(sigkill_and_resume_end_with_the_uninterrupted_result) {
  TempDir dir;
  const fs::path empty = dir / "empty-path";
  fs::create_directories(empty);
  const fs::path whole = dir / "whole";
  const fs::path parts = dir / "parts";

  const auto start = Clock::now();
  BOOST_TEST_REQUIRE(RunToEnd(TrainArgs(whole), dir / "whole.log", empty) == 0,
                     ReadText(dir / "whole.log"));
  const auto duration =
      std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - start);

  // Kill moments: uniform in [5 %, 45 %] of the uninterrupted run's duration, from a fixed seed.
  // (Which episode a moment hits depends on the machine's speed; the result must not.)
  std::mt19937_64 rng(20261212);
  std::uniform_real_distribution<double> fraction(0.05, 0.45);
  int kills = 0;
  int temporaries = 0;
  bool started = false;  // a checkpoint exists, so the run continues with --resume
  bool finished = false;
  int resumed = 0;  // runs that continued from a checkpoint (their log says so)
  const auto count_resume = [&](const fs::path& log, bool from_checkpoint) {
    if (from_checkpoint && fs::exists(log)) {
      resumed += ReadText(log).find("from its checkpoint") != std::string::npos;
    }
  };
  for (int attempt = 0; attempt < 3 && !finished; ++attempt) {
    const auto args = started ? std::vector<std::string>{"train", "--resume", parts.string()}
                              : TrainArgs(parts);
    const auto delay = std::chrono::microseconds(
        static_cast<long>(fraction(rng) * static_cast<double>(duration.count())));
    const fs::path log = dir / ("parts" + std::to_string(attempt) + ".log");
    const Outcome outcome = WaitOrKill(Spawn(args, log, empty), delay);
    // A kill can land before a resumed run printed its first line: it is counted by what it said
    // (the run that finishes, in this loop or after it, says it in any case).
    count_resume(log, started);
    if (!outcome.killed) {
      BOOST_TEST_REQUIRE(outcome.exit_code == 0, ReadText(log));
      finished = true;
      break;
    }
    ++kills;
    const std::string context = "after kill " + std::to_string(kills);
    temporaries += CheckEveryFileIsComplete(parts, context);
    // Killed before the first checkpoint, the directory holds only config.json, and --resume
    // refuses it ("cannot open checkpoint.bin"); the original command starts it afresh then.
    started = fs::exists(parts / "checkpoint.bin");
  }
  if (!finished) {
    const auto args = started ? std::vector<std::string>{"train", "--resume", parts.string()}
                              : TrainArgs(parts);
    BOOST_TEST_REQUIRE(RunToEnd(args, dir / "final.log", empty) == 0, ReadText(dir / "final.log"));
    count_resume(dir / "final.log", started);
  }
  // A resume from a checkpoint happened: the first checkpoint is written after the first episode
  // (about 1% of the run at --checkpoint-seconds 0.001) and the first kill lands at 5% or later,
  // so the next run resumes, and the run that finishes (a resumed one) says so.
  BOOST_TEST(started);
  BOOST_TEST(resumed >= 1);
  // The first kill lands at most 45 % into a run as long as the uninterrupted one (plus the
  // checkpoints it writes), so at least one kill hits a running process.
  BOOST_TEST(kills >= 1);
  BOOST_TEST_MESSAGE("kills: " << kills << ", interrupted temporaries left: " << temporaries);
  CheckEveryFileIsComplete(parts, "at the end");

  const Eigen::MatrixXd expected = CurveWithoutWallTime(whole);
  const Eigen::MatrixXd actual = CurveWithoutWallTime(parts);
  BOOST_TEST_REQUIRE(actual.rows() == expected.rows());
  // Exact: the same seed and the same arithmetic; the CSV writes doubles that read back exactly.
  BOOST_TEST((actual.array() == expected.array()).all(), "learning curves differ:\n"
                                                             << actual << "\nvs\n" << expected);
  BOOST_TEST(SummaryWithoutWallTime(parts) == SummaryWithoutWallTime(whole),
             SummaryWithoutWallTime(parts).dump(1) << "\nvs\n" << SummaryWithoutWallTime(whole).dump(1));
}

BOOST_AUTO_TEST_SUITE_END()
