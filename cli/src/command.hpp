// How `seamtrack` subcommands plug in. Each cmd_*.cpp file defines one
// function that adds its subcommand to the app and registers it with
// SEAMTRACK_COMMAND; main() calls every registered function. A subcommand's
// callback stores its exit status with set_exit_code() (0 ok, 1 the work
// failed, 2 bad usage or input).
#pragma once

#include <CLI/CLI.hpp>

namespace seamtrack::cli {

using CommandSetup = void (*)(CLI::App& app);

// Returns a dummy value so that it can initialise a namespace-scope constant.
int register_command(CommandSetup setup);

// A subcommand that several files add children to (e.g. `calib handeye` and
// `calib delay`): returns the existing one or creates it.
CLI::App* subcommand_group(CLI::App& app, const std::string& name, const std::string& description);
void set_exit_code(int code);
int exit_code();

}  // namespace seamtrack::cli

#define SEAMTRACK_CONCAT_INNER(a, b) a##b
#define SEAMTRACK_CONCAT(a, b) SEAMTRACK_CONCAT_INNER(a, b)
#define SEAMTRACK_COMMAND(setup_fn)                                    \
  namespace {                                                          \
  [[maybe_unused]] const int SEAMTRACK_CONCAT(registered_, __LINE__) = \
      ::seamtrack::cli::register_command(&(setup_fn));                 \
  }
