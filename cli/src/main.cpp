// seamtrack: the one command-line tool (DESIGN.md section 7).
#include <cstdio>
#include <exception>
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

int main(int argc, char** argv) {
  CLI::App app{
      "seamtrack: laser-line seam-tracking sensor tools (sensor model, rendering, processing,\n"
      "probing a sensor, calibration and the end-to-end demo)"};
  app.set_version_flag("--version", std::string("seamtrack ") + SEAMTRACK_VERSION);
  app.require_subcommand(1);
  for (auto setup : seamtrack::cli::registry()) setup(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const seamtrack::ConfigError& e) {
    std::fprintf(stderr, "seamtrack: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "seamtrack: error: %s\n", e.what());
    return 1;
  }
  return seamtrack::cli::exit_code();
}
