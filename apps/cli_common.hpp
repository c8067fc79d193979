#pragma once
// Conventions shared by every `sindy` subcommand (docs/CLI.md): exit 0 on success, 2 on
// bad usage or bad input (message names the file, line, column or option), 1 when the method
// itself fails; output files are written atomically; --json prints one JSON object on stdout.

#include <CLI/CLI.hpp>
#include <stdexcept>
#include <string>

namespace app {

/// Thrown for bad usage or bad input that the library does not already report (exit code 2).
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
/// Thrown when the method fails on valid input, e.g. a model that diverges (exit code 1).
struct MethodFailure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Each subcommand lives in its own apps/cmd_<name>.cpp and registers itself with a
/// namespace-scope `const CommandRegistration registration{order, &AddXCommand};`. main() adds
/// them to the app in `order` (the order of `sindy --help`). A subcommand's callback does the work
/// and throws UsageError / MethodFailure / std::invalid_argument / std::runtime_error on failure.
using CommandAdder = void (*)(CLI::App&);
struct CommandRegistration {
  CommandRegistration(int order, CommandAdder adder);
};
/// Adds every registered subcommand to `app`, in order.
void AddRegisteredCommands(CLI::App& app);
/// Checks before CLI11 parses: the first argument that is not an option must be a subcommand
/// ("unknown subcommand 'frobnicate'; the subcommands are fit, predict, ..."). Throws UsageError.
/// (AddRegisteredCommands also makes every subcommand refuse a FLOAT option whose value is NaN or
/// beyond a double's range, "nan", "inf", "1e400": CLI11 would pass them on, and most options
/// read NaN as "not given".)
void CheckArguments(const CLI::App& app, int argc, char** argv);

}  // namespace app

#include <filesystem>
#include <string_view>
#include <vector>

#include "sysid/csv.hpp"
#include "sysid/model.hpp"
#include "sysid/trajectory.hpp"

namespace app {

/// Splits "a,b,c" (and several repeats of an option) into names; empty items are an error naming
/// the option.
std::vector<std::string> SplitNames(const std::vector<std::string>& values, std::string_view option);
/// Parses "1.5,-2,3e-4" into numbers (exactly, with from_chars); errors name the option and the item.
std::vector<double> ParseNumbers(std::string_view text, std::string_view option);
/// Writes to `path` atomically, or to stdout when path is empty or "-".
void WriteOutput(const std::string& path, std::string_view contents);
/// A UsageError (exit 2, before anything is read or written) when `output` is one of `inputs`
/// (the same file by device and inode: another spelling, a symbolic or a hard link).
void RefuseOutputOverInputs(const std::string& output, const std::vector<std::string>& inputs,
                            std::string_view option);
/// Writes the partial result of a run that failed: never over an existing `path` (the user's
/// earlier result stays); to PartialOutputPath(path) ("run.csv" -> "run.partial.csv") instead.
/// Returns a sentence saying where it went, for the failure message. Stdout ("" or "-") is
/// written as usual.
std::string WritePartialOutput(const std::string& path, std::string_view contents);
/// "--derive v=d(q)" → {"v", "q"}; anything else is a UsageError naming the option.
std::pair<std::string, std::string> ParseDerive(const std::string& text);
/// Adds the columns a model was fitted with but that `table` lacks: each of its
/// provenance().derived_columns is recomputed from its source column, per episode, with the same
/// derivative method as in the fit (sysid::AddDerivedColumns).
void ApplyModelDerivations(sysid::Table& table, const sysid::SparseModel& model,
                           const sysid::TrajectoryColumns& layout);
/// `given` if non-empty; else the time column the model was fitted with (its
/// provenance().time_column); else "t".
std::string TimeColumnFor(const std::string& given, const sysid::SparseModel& model);
/// "zoh" or "linear" for the option `option` (e.g. "--hold"); anything else is a UsageError.
integrators::ControlHold ParseHoldOption(const std::string& text, const std::string& option);
/// `text` in single quotes for a POSIX shell (a ' inside becomes '\'').
std::string ShellQuote(const std::string& text);
/// `token` as a POSIX shell reads it back: bare when it holds only safe characters
/// (letters, digits, -_./=:,+@%), else ShellQuote(token).
std::string ShellWord(const std::string& token);
/// Splits a command line the way a POSIX shell splits words: blanks separate words, single quotes
/// keep everything literally, double quotes keep all but \" and \\, a backslash escapes the next
/// character. (For the commands this tool writes into its files with ShellWord.) An unterminated
/// quote gives no words at all.
std::vector<std::string> SplitShellWords(const std::string& line);
/// The program as the user invoked it (argv[0], e.g. "build/sindy" or "sindy"), ready to paste
/// into a shell: every command the tool prints for the user to run starts with it.
std::string ProgramName();
/// Runs the gnuplot script `script` in `dir`, whose `set output '<png>'` line names the plot, with
/// the output sent to a hidden temporary file that is renamed over dir/png only when gnuplot
/// succeeds: a failed or killed plot never leaves a half-written PNG. Returns false (and writes
/// nothing) when gnuplot is not installed or fails.
bool RunGnuplotAtomically(const std::filesystem::path& dir, const std::string& script,
                          const std::string& png);
/// The command line as one string, each argument ShellWord-quoted (it runs as printed), for
/// provenance in output files.
std::string CommandLine();
/// The command line's arguments as given (argv), for provenance in output files.
const std::vector<std::string>& CommandArguments();
void SetCommandLine(int argc, char** argv);

}  // namespace app
