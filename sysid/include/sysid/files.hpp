#pragma once
// Reading and writing files safely: bounded input, outputs that never replace an input, report
// directories that never delete a file the tool did not write. Every reader and writer of the
// command line goes through these, so the guarantees in the README's reliability section hold
// for every subcommand (and for library users who call them).

#include <cstddef>
#include <filesystem>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace sysid {

/// Limits on what a reader accepts, so that `/dev/zero`, a pipe that never ends or a file of one
/// endless line fails with a message instead of growing memory without bound.
struct InputLimits {
  /// Largest input file [bytes]. Default 2 GiB; the environment variable SINDY_MAX_INPUT_BYTES
  /// overrides it (a positive integer).
  std::size_t max_bytes = std::size_t{2} << 30;
  /// Longest line of a text input [bytes]. Default 64 MiB (a CSV row of 10^6 numbers);
  /// SINDY_MAX_LINE_BYTES overrides it.
  std::size_t max_line_bytes = std::size_t{64} << 20;
  /// Throws std::invalid_argument for a zero limit.
  void Validate() const;
};

/// The limits in force: the defaults above with the environment's overrides, read once. Throws
/// std::invalid_argument naming the variable when an override is not a positive integer.
const InputLimits& CurrentInputLimits();

/// Reads a whole file (regular file, pipe or device) within `limits`. Throws std::runtime_error
/// "path: ..." when it cannot be opened or read, when it exceeds limits.max_bytes (a regular
/// file is refused from its size before anything is read), when a line exceeds
/// limits.max_line_bytes (checked while reading), or when memory runs out.
std::string ReadFileBounded(const std::filesystem::path& path,
                            const InputLimits& limits = CurrentInputLimits());

/// Refuses an output path that is one of `inputs`: the same file by device and inode (so another
/// spelling, a symbolic link or a hard link to it counts). Throws std::invalid_argument
/// "<option> PATH: is the input INPUT (the same file); choose another output path" . An output
/// that does not exist yet, "" or "-" (stdout) passes.
void RefuseOutputOverInput(const std::filesystem::path& output,
                           const std::vector<std::filesystem::path>& inputs,
                           std::string_view option);

/// Where a failed run writes its partial result instead of replacing `path`:
/// "run.csv" -> "run.partial.csv", "out" -> "out.partial".
std::filesystem::path PartialOutputPath(const std::filesystem::path& path);

/// Removes the temporaries that WriteFileAtomically (".NAME.tmp.PID.N") left beside `path` when
/// their process was killed: those whose PID no longer runs. Returns how many were removed.
/// Errors are ignored (a temporary that cannot be removed is left).
int RemoveStaleTemporaries(const std::filesystem::path& path);

/// Runs the gnuplot script `script` (a file in `dir` holding the line "set output 'PNG'") so that
/// `png` appears in `dir` whole or not at all: the plot is drawn into a hidden temporary file,
/// then renamed. Returns false (and leaves no file behind) when gnuplot is not on PATH or fails.
bool RunGnuplot(const std::filesystem::path& dir, const std::string& script,
                const std::string& png);

/// A report directory (`--report DIR` of compare, diagnose and validate). The tool never deletes
/// or replaces a file it did not write there:
/// - a DIR that does not exist, or is empty, is created and becomes a report of ours;
/// - a DIR holding the marker file `.sindy-report` is a report of ours: the files the marker lists
///   (the previous report's) are replaced or removed, any other file is left alone;
/// - a DIR with files but no marker, or a path that is not a directory, is refused
///   (std::invalid_argument naming DIR) before anything is written.
/// Files are staged in a hidden directory on the report's file system (inside DIR when it exists,
/// beside it otherwise) and moved in on Commit(), each by an atomic rename. Commit checks DIR
/// again: a name of the new report that exists there but is not listed by the marker (a file the
/// user saved meanwhile) is refused, never replaced. The marker is rewritten first with the union
/// of the old and new names, so that an interruption leaves every file of ours listed. A failed
/// Commit keeps the staging directory and names it in its exception; without Commit() the staging
/// is removed. The marker must be a regular file (a symbolic link is refused).
class ReportDirectory {
 public:
  /// `kind` names the report in the marker ("compare", "diagnose", "validate").
  ReportDirectory(std::filesystem::path dir, std::string kind);
  ~ReportDirectory();
  ReportDirectory(const ReportDirectory&) = delete;
  ReportDirectory& operator=(const ReportDirectory&) = delete;

  /// The directory in which the report's files are made (e.g. gnuplot runs there).
  const std::filesystem::path& staging() const { return staging_; }
  const std::filesystem::path& dir() const { return dir_; }
  /// Writes staging()/name (a plain file name, no directory part).
  void Write(const std::string& name, std::string_view contents);
  /// Moves every regular file of staging() into dir(), removes the files of the previous report
  /// of ours that this one did not write, writes the marker, removes the staging. Returns the
  /// names moved in, sorted.
  std::vector<std::string> Commit();

  /// The refusals of the constructor, without creating anything: for a command to check its
  /// `--report DIR` before minutes of work.
  static void Check(const std::filesystem::path& dir);

  /// The marker file's name.
  static constexpr const char* kMarker = ".sindy-report";

 private:
  std::filesystem::path dir_;
  std::string kind_;
  std::filesystem::path staging_;
  std::set<std::string> previous_;  // files listed by an existing marker
  bool committed_ = false;
  bool keep_staging_ = false;  // a failed Commit keeps the new report there, and says so
};

}  // namespace sysid
