// The `sindy` command line: subcommands registered from apps/cmd_*.cpp.
#include <exception>
#include <new>
#include <stdexcept>
#include <iostream>

#include "cli_common.hpp"
#include "sysid/memory.hpp"

int main(int argc, char** argv) {
  sysid::TuneHeapForLargeArrays();  // see sysid/memory.hpp: reuse of large arrays, huge pages
  CLI::App app{
      "sindy: sparse identification of nonlinear dynamics, and model-based RL on the result"};
  app::SetCommandLine(argc, argv);
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Every subcommand's help");
  app::AddRegisteredCommands(app);
  try {
    app::CheckArguments(app, argc, argv);
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11 names the option at fault; --help is a "success" parse error with exit code 0.
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  } catch (const app::MethodFailure& e) {
    std::cerr << "sindy: failed: " << e.what() << '\n';
    return 1;
  } catch (const std::bad_alloc&) {
    std::cerr << "sindy: error: out of memory (an input too large for this machine?)\n";
    return 2;
  } catch (const std::length_error& e) {
    std::cerr << "sindy: error: a size beyond what this machine can hold (" << e.what()
              << "): an input or an option too large?\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "sindy: error: " << e.what() << '\n';
    return 2;
  }
  return 0;
}
