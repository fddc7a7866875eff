// seamtrack schema [NAME]: the keys of an input file type as its reader
// enforces them (kind, required, physical range, meaning), as a Markdown
// table; the docs print these tables (tests check that they match).
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "command.hpp"
#include "seamtrack/core/schema.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/sim/render.hpp"
#ifdef SEAMTRACK_CLI_ROBOT
#include "seamtrack/calib/dataset.hpp"
#include "seamtrack/calib/laser_plane.hpp"
#include "seamtrack/robot/sim.hpp"
#endif

namespace seamtrack::cli {
namespace {

std::vector<std::pair<std::string, const FileSchema*>> schemas() {
  return {
      {"sensor", &sensor_model_schema()},
      {"scenario", &sim::scenario_schema()},
#ifdef SEAMTRACK_CLI_ROBOT
      {"robot-scenario", &robot::sim_scenario_schema()},
      {"handeye-point", &calib::handeye_point_schema()},
      {"handeye-board", &calib::handeye_board_schema()},
      {"laser-plane-views", &calib::laser_plane_views_schema()},
#endif
  };
}

void setup_schema(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "schema", "Print the keys, kinds and ranges of an input file type (Markdown table)");
  static std::string name;
  std::string names;
  for (const auto& [n, s] : schemas()) names += (names.empty() ? "" : ", ") + n;
  cmd->add_option("NAME", name, "file type: " + names + " (default: list them)");
  cmd->callback([] {
    std::string known;
    for (const auto& [n, s] : schemas()) {
      known += (known.empty() ? "" : ", ") + n;
      if (name == n) {
        std::printf("%s\n\n%s", s->name().c_str(), s->markdown_table().c_str());
        set_exit_code(kExitOk);
        return;
      }
    }
    if (name.empty()) {
      for (const auto& [n, s] : schemas()) std::printf("%-18s %s\n", n.c_str(), s->name().c_str());
      set_exit_code(kExitOk);
      return;
    }
    std::fprintf(stderr, "seamtrack schema: NAME: unknown file type '%s' (known: %s)\n",
                 name.c_str(), known.c_str());
    set_exit_code(kExitBadInput);
  });
}

}  // namespace
}  // namespace seamtrack::cli

SEAMTRACK_COMMAND(seamtrack::cli::setup_schema)
