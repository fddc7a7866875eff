// How `seamtrack` subcommands plug in. Each cmd_*.cpp file defines one
// function that adds its subcommand to the app and registers it with
// SEAMTRACK_COMMAND; main() calls every registered function. A subcommand's
// callback stores its exit status with set_exit_code() (kExitCodeHelp: the
// one table for every subcommand). A ConfigError that escapes a callback
// exits 2, any other exception 1, a usage error of the parser 2.
#pragma once

#include <CLI/CLI.hpp>

namespace seamtrack::cli {

// The exit codes of every subcommand (`seamtrack --help`, README.md).
inline constexpr int kExitOk = 0;
inline constexpr int kExitProblem = 1;   // the work ran and found a problem
inline constexpr int kExitBadInput = 2;  // bad usage or bad input, nothing done
inline constexpr const char* kExitCodeHelp =
    "Exit codes (every subcommand):\n"
    "  0  success\n"
    "  1  the work ran and found a problem (an image that failed, lost triggers or an error\n"
    "     RESULT, a calibration that did not converge, a procedure that did not complete)\n"
    "  2  bad usage or bad input (an unknown or conflicting option, a value out of range, a\n"
    "     missing, empty, unreadable or invalid file); one line names the option or the file,\n"
    "     key and reason, and nothing is written\n"
    "Progress goes to stderr on anything over about 2 s (--quiet turns it off).";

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
