#include "cli_common.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>

#include "sysid/derivative.hpp"
#include "sysid/files.hpp"
#include "sysid/fit.hpp"
#include "sysid/pipeline.hpp"

namespace app {

namespace {
std::vector<std::pair<int, CommandAdder>>& Registry() {
  static std::vector<std::pair<int, CommandAdder>> registry;
  return registry;
}
std::vector<std::string>& StoredArguments() {
  static std::vector<std::string> arguments;
  return arguments;
}
}  // namespace

namespace {

// A FLOAT option given a value that strtold reads as NaN or beyond a double's range (CLI11 would
// pass it on; "nan" or "1e400" would then mean "not given" or +inf).
void CheckFiniteOptions(const CLI::App& command) {
  for (const CLI::Option* option : command.get_options()) {
    if (option->count() == 0 || option->get_type_name().find("FLOAT") == std::string::npos) continue;
    for (const std::string& value : option->results()) {
      const char* begin = value.c_str();
      char* end = nullptr;
      const long double number = std::strtold(begin, &end);
      if (end == begin) continue;  // not a number at all: CLI11 reports it
      if (!std::isfinite(static_cast<double>(number))) {
        throw UsageError(option->get_name() + " '" + value +
                         "': not a finite number; expected a finite value");
      }
    }
  }
}

}  // namespace

CommandRegistration::CommandRegistration(int order, CommandAdder adder) {
  Registry().emplace_back(order, adder);
}

void AddRegisteredCommands(CLI::App& app) {
  auto commands = Registry();
  std::stable_sort(commands.begin(), commands.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [order, adder] : commands) adder(app);
  for (CLI::App* command : app.get_subcommands([](CLI::App*) { return true; })) {
    command->parse_complete_callback([command] { CheckFiniteOptions(*command); });
  }
}

void CheckArguments(const CLI::App& app, int argc, char** argv) {
  if (argc >= 2 && argv[1][0] != '-') {
    const std::string name = argv[1];
    bool known = false;
    std::string names;
    for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
      known = known || sub->get_name() == name;
      names += (names.empty() ? "" : ", ") + sub->get_name();
    }
    if (!known) {
      throw UsageError("unknown subcommand '" + name + "'; the subcommands are " + names +
                       " (sindy --help)");
    }
  }
}

std::vector<std::string> SplitNames(const std::vector<std::string>& values, std::string_view option) {
  std::vector<std::string> names;
  for (const std::string& value : values) {
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = value.find(',', start);
      std::string item = value.substr(start, comma == std::string::npos ? std::string::npos
                                                                       : comma - start);
      const auto first = item.find_first_not_of(" \t");
      const auto last = item.find_last_not_of(" \t");
      item = first == std::string::npos ? "" : item.substr(first, last - first + 1);
      if (item.empty()) {
        throw UsageError(std::string(option) + " '" + value +
                         "': empty name; expected comma-separated column names");
      }
      names.push_back(item);
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
  }
  return names;
}

std::vector<double> ParseNumbers(std::string_view text, std::string_view option) {
  std::vector<double> numbers;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    std::string_view item =
        text.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    while (!item.empty() && (item.front() == ' ' || item.front() == '\t')) item.remove_prefix(1);
    while (!item.empty() && (item.back() == ' ' || item.back() == '\t')) item.remove_suffix(1);
    if (!item.empty() && item.front() == '+') item.remove_prefix(1);
    double value = 0.0;
    const auto result = std::from_chars(item.data(), item.data() + item.size(), value);
    if (item.empty() || result.ec != std::errc() || result.ptr != item.data() + item.size() ||
        !std::isfinite(value)) {
      throw UsageError(std::string(option) + " '" + std::string(text) + "': item " +
                       std::to_string(numbers.size() + 1) + " '" + std::string(item) +
                       "' is not a finite number; expected comma-separated numbers");
    }
    numbers.push_back(value);
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return numbers;
}

void WriteOutput(const std::string& path, std::string_view contents) {
  if (path.empty() || path == "-") {
    std::cout << contents;
    std::cout.flush();
    return;
  }
  sysid::WriteFileAtomically(path, contents);
}

void RefuseOutputOverInputs(const std::string& output, const std::vector<std::string>& inputs,
                            std::string_view option) {
  std::vector<std::filesystem::path> paths(inputs.begin(), inputs.end());
  try {
    sysid::RefuseOutputOverInput(output, paths, option);
    // A failed run writes NAME.partial.EXT instead: that must not be an input either.
    if (!output.empty() && output != "-") {
      sysid::RefuseOutputOverInput(sysid::PartialOutputPath(output), paths,
                                   std::string(option) + " (its partial result)");
    }
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
}

std::string WritePartialOutput(const std::string& path, std::string_view contents) {
  if (path.empty() || path == "-") {
    WriteOutput(path, contents);
    return "";
  }
  const std::filesystem::path partial = sysid::PartialOutputPath(path);
  sysid::WriteFileAtomically(partial, contents);
  return "the samples computed before the failure are in " + partial.string() + " (" + path +
         " was not written)";
}

std::pair<std::string, std::string> ParseDerive(const std::string& text) {
  const std::size_t eq = text.find('=');
  const bool ok = eq != std::string::npos && eq > 0 && text.size() > eq + 4 &&
                  text.compare(eq + 1, 2, "d(") == 0 && text.back() == ')';
  if (!ok) throw UsageError("--derive '" + text + "': expected NEW=d(COLUMN), e.g. v=d(x)");
  return {text.substr(0, eq), text.substr(eq + 3, text.size() - eq - 4)};
}

void ApplyModelDerivations(sysid::Table& table, const sysid::SparseModel& model,
                           const sysid::TrajectoryColumns& layout) {
  sysid::AddDerivedColumns(table, model.provenance().derived_columns, layout);
}

std::string TimeColumnFor(const std::string& given, const sysid::SparseModel& model) {
  if (!given.empty()) return given;
  const std::string& recorded = model.provenance().time_column;
  return recorded.empty() ? "t" : recorded;
}

integrators::ControlHold ParseHoldOption(const std::string& text, const std::string& option) {
  try {
    return integrators::ParseControlHold(text);
  } catch (const std::invalid_argument& e) {
    throw UsageError(option + " " + e.what());
  }
}

void SetCommandLine(int argc, char** argv) {
  StoredArguments().assign(argv, argv + argc);
}
const std::vector<std::string>& CommandArguments() { return StoredArguments(); }
std::string CommandLine() {
  std::string line;
  for (const std::string& argument : StoredArguments()) {
    if (!line.empty()) line += ' ';
    line += ShellWord(argument);
  }
  return line;
}
std::string ProgramName() {
  const auto& arguments = StoredArguments();
  return arguments.empty() || arguments[0].empty() ? "sindy" : ShellWord(arguments[0]);
}

std::string ShellWord(const std::string& token) {
  for (const char c : token) {
    const bool safe = std::isalnum(static_cast<unsigned char>(c)) ||
                      std::string_view("-_./=:,+@%").find(c) != std::string_view::npos;
    if (!safe) return ShellQuote(token);
  }
  return token.empty() ? "''" : token;
}

std::vector<std::string> SplitShellWords(const std::string& line) {
  std::vector<std::string> words;
  std::string word;
  bool in_word = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (c == ' ' || c == '\t' || c == '\n' || c == '\r') {
      if (in_word) words.push_back(word);
      word.clear();
      in_word = false;
    } else if (c == '\'') {
      in_word = true;
      const std::size_t end = line.find('\'', i + 1);
      if (end == std::string::npos) return {};  // unterminated: not a command we wrote
      word += line.substr(i + 1, end - i - 1);
      i = end;
    } else if (c == '"') {
      in_word = true;
      for (++i; i < line.size() && line[i] != '"'; ++i) {
        if (line[i] == '\\' && i + 1 < line.size() && (line[i + 1] == '"' || line[i + 1] == '\\')) ++i;
        word += line[i];
      }
      if (i >= line.size()) return {};  // unterminated
    } else if (c == '\\' && i + 1 < line.size()) {
      in_word = true;
      word += line[++i];
    } else {
      in_word = true;
      word += c;
    }
  }
  if (in_word) words.push_back(word);
  return words;
}

std::string ShellQuote(const std::string& text) {
  std::string quoted = "'";
  for (const char c : text) {
    if (c == '\'') {
      quoted += "'\\''";
    } else {
      quoted += c;
    }
  }
  return quoted + "'";
}

bool RunGnuplotAtomically(const std::filesystem::path& dir, const std::string& script,
                          const std::string& png) {
  return sysid::RunGnuplot(dir, script, png);
}

}  // namespace app
