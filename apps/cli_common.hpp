#pragma once
// Conventions shared by every `sindy` subcommand (../shared/specs/CLI.md): exit 0 on success, 2 on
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

/// Each subcommand registers itself on the top-level app; its callback does the work and throws
/// UsageError / MethodFailure / std::invalid_argument / std::runtime_error on failure.
void AddFitCommand(CLI::App& app);
void AddPredictCommand(CLI::App& app);
void AddSimulateCommand(CLI::App& app);
void AddRecordCommand(CLI::App& app);
void AddEnvsCommand(CLI::App& app);

}  // namespace app
