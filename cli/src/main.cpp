// seamtrack: the one command-line tool (docs/conventions.md, "The commands' common behaviour").
#include <cstdio>
#include <exception>
#include <opencv2/core/utils/logger.hpp>
#include <string>
#include <vector>

#include "command.hpp"
#include "seamtrack/core/config.hpp"

namespace seamtrack::cli {

namespace {
std::vector<CommandSetup>& registry() {
  static std::vector<CommandSetup> commands;
  return commands;
}
int g_exit_code = 0;
}  // namespace

int register_command(CommandSetup setup) {
  registry().push_back(setup);
  return static_cast<int>(registry().size());
}
CLI::App* subcommand_group(CLI::App& app, const std::string& name, const std::string& description) {
  for (CLI::App* sub : app.get_subcommands({})) {
    if (sub->get_name() == name) return sub;
  }
  CLI::App* sub = app.add_subcommand(name, description);
  sub->require_subcommand(1);
  return sub;
}

void set_exit_code(int code) {
  g_exit_code = code;
}
int exit_code() {
  return g_exit_code;
}

}  // namespace seamtrack::cli

namespace {

// The subcommand path that was being parsed ("calib handeye"), for messages.
std::string command_path(const CLI::App& app) {
  std::string path = "seamtrack";
  const CLI::App* at = &app;
  for (;;) {
    const auto subs = at->get_subcommands();
    if (subs.empty()) break;
    at = subs.front();
    path += " " + at->get_name();
  }
  return path;
}

}  // namespace

int main(int argc, char** argv) {
  // Line-buffered whether on a terminal or piped, so progress and results
  // appear as they happen.
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  // The tools say what went wrong in their own one line; OpenCV's log
  // would print its own first.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  CLI::App app{
      "seamtrack: laser-line seam-tracking sensor tools (sensor model, rendering, processing,\n"
      "probing a sensor, calibration and the end-to-end demo)"};
  app.set_version_flag("--version", std::string("seamtrack ") + SEAMTRACK_VERSION);
  app.require_subcommand(1);
  app.footer(seamtrack::cli::kExitCodeHelp);
  for (auto setup : seamtrack::cli::registry()) setup(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Every usage error exits 2 with one line (not CLI11's own codes). A
    // missing subcommand or option reported while an unknown word is left
    // over is that word's fault: name it.
    std::string what = e.what();
    const std::vector<std::string> rest = app.remaining(true);
    if (dynamic_cast<const CLI::RequiredError*>(&e) != nullptr && !rest.empty())
      what = "'" + rest.front() + "' is not a subcommand or option here";
    std::fprintf(stderr, "%s: bad usage: %s (see %s --help)\n", command_path(app).c_str(),
                 what.c_str(), command_path(app).c_str());
    return seamtrack::cli::kExitBadInput;
  } catch (const seamtrack::ConfigError& e) {
    std::fprintf(stderr, "%s: %s\n", command_path(app).c_str(), e.what());
    return seamtrack::cli::kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", command_path(app).c_str(), e.what());
    return seamtrack::cli::kExitProblem;
  }
  return seamtrack::cli::exit_code();
}
