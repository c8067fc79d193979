#pragma once
// Small helpers shared by the test executables (header-only, test code only).

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <boost/test/unit_test.hpp>

namespace test_util {

/// Whether `text` contains `needle`; on a miss the text is logged (BOOST_TEST_MESSAGE).
inline bool Contains(const std::string& text, const std::string& needle) {
  const bool found = text.find(needle) != std::string::npos;
  if (!found) BOOST_TEST_MESSAGE("text was: " << text << "\n(expected: " << needle << ")");
  return found;
}

/// A path in single quotes for a POSIX shell (a ' inside becomes '\''), for the command lines of
/// RunSindy. (Built by appending: GCC 12 reports a false -Wrestrict overlap for
/// "'" + std::string&&.)
inline std::string Quote(const std::filesystem::path& path) {
  std::string quoted(1, '\'');
  for (const char c : path.string()) {
    if (c == '\'') {
      quoted.append("'\\''");
    } else {
      quoted.push_back(c);
    }
  }
  quoted.push_back('\'');
  return quoted;
}


/// A predicate for BOOST_CHECK_EXCEPTION: the exception's message contains `needle`.
struct MessageContains {
  std::string needle;
  explicit MessageContains(std::string n) : needle(std::move(n)) {}
  bool operator()(const std::exception& e) const {
    const bool ok = std::string(e.what()).find(needle) != std::string::npos;
    if (!ok) std::fprintf(stderr, "message was: %s\n(expected to contain: %s)\n", e.what(), needle.c_str());
    return ok;
  }
};

/// A fresh, empty directory under the system temp dir, removed when the object dies.
class TempDir {
 public:
  explicit TempDir(const std::string& tag = "sindy_test") {
    std::random_device device;
    path_ = std::filesystem::temp_directory_path() /
            (tag + "_" + std::to_string(::getpid()) + "_" + std::to_string(device()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

inline void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}
inline std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

/// The outcome of running a command.
struct RunResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

/// build/sindy, as the tests invoke it (so the commands it prints start with this).
inline std::string SindyExe() { return std::string(SINDY_BINARY_DIR) + "/sindy"; }

/// Runs `command_line` with /bin/sh exactly as written (e.g. a command the tool printed for the
/// user) and captures stdout, stderr and the exit code. `dir` holds the captured streams.
inline RunResult RunCommand(const std::string& command_line, const std::filesystem::path& dir) {
  const auto out = dir / "stdout.txt";
  const auto err = dir / "stderr.txt";
  const std::string command =
      command_line + " >" + Quote(out) + " 2>" + Quote(err);
  const int status = std::system(command.c_str());
  RunResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  result.out = ReadText(out);
  result.err = ReadText(err);
  return result;
}

/// Runs build/sindy with `args` (a shell-quoted string); see RunCommand.
inline RunResult RunSindy(const std::string& args, const std::filesystem::path& dir) {
  return RunCommand(SindyExe() + " " + args, dir);
}

/// Starts build/sindy with `args` in the background, stdout and stderr to `log`, and returns its
/// pid (the caller waits for it). PATH is `path_dir` only: an empty directory there skips the
/// gnuplot step, whose grandchild a signal to sindy does not reach.
inline pid_t SpawnSindy(const std::vector<std::string>& args, const std::filesystem::path& log,
                        const std::filesystem::path& path_dir) {
  const std::string exe = std::string(SINDY_BINARY_DIR) + "/sindy";
  std::vector<std::string> storage{exe};
  storage.insert(storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& s : storage) argv.push_back(s.data());
  argv.push_back(nullptr);
  std::string path_var = "PATH=" + path_dir.string();
  char* envp[] = {path_var.data(), nullptr};
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      ::close(fd);
    }
    ::execve(exe.c_str(), argv.data(), envp);
    ::_exit(127);
  }
  return pid;
}

/// The cells of a markdown table row "| a | b |", trimmed.
inline std::vector<std::string> TableCells(const std::string& row) {
  std::vector<std::string> cells;
  std::istringstream fields(row.substr(1));
  for (std::string cell; std::getline(fields, cell, '|');) {
    const auto begin = cell.find_first_not_of(' ');
    const auto end = cell.find_last_not_of(' ');
    cells.push_back(begin == std::string::npos ? "" : cell.substr(begin, end - begin + 1));
  }
  return cells;
}

/// `value` with `decimals` digits after the point, as the README prints it.
inline std::string Fixed(double value, int decimals) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(decimals);
  out << value;
  return out.str();
}

}  // namespace test_util
