// seamtrack sensor check FILE: validate a sensor model and print its figures.
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "command.hpp"
#include "seamtrack/core/sensor_model.hpp"

namespace seamtrack::cli {
namespace {

void print_figures(const SensorModel& m, const SensorFigures& f) {
  std::printf("sensor model %s: OK\n", m.source.c_str());
  std::printf("  image            %d x %d px, ROI x=%d y=%d %d x %d\n", m.image.width,
              m.image.height, m.roi.x, m.roi.y, m.roi.width, m.roi.height);
  std::printf("  camera           fx %.2f  fy %.2f  cx %.2f  cy %.2f px\n", m.camera.fx,
              m.camera.fy, m.camera.cx, m.camera.cy);
  std::printf("  standoff         %.2f mm (camera centre to the S origin)\n", f.standoff_mm);
  std::printf("  triangulation    %.2f deg (camera axis to the laser direction z_S)\n",
              f.triangulation_angle_deg);
  std::printf("  depth range      z_S %.3f .. %.3f mm (%.3f mm)\n", f.depth_near_mm, f.depth_far_mm,
              f.depth_far_mm - f.depth_near_mm);
  std::printf("  field of view    %.3f mm wide near, %.3f mm at the centre row, %.3f mm far\n",
              f.width_near_mm, f.width_centre_mm, f.width_far_mm);
  const char* where[] = {"centre", "top-left", "top-right", "bottom-left", "bottom-right"};
  std::printf("  resolution       %-13s %12s %12s\n", "", "across um/px", "depth um/px");
  for (std::size_t i = 0; i < 5; ++i) {
    std::printf("                   %-13s %12.2f %12.2f\n", where[i],
                1000.0 * f.mm_per_px_across[i], 1000.0 * f.mm_per_px_depth[i]);
  }
  std::printf("  readout          %.3f ms full frame, %.3f ms for the ROI\n", f.readout_full_ms,
              f.readout_roi_ms);
}

nlohmann::json figures_json(const SensorModel& m, const SensorFigures& f) {
  return {{"file", m.source},
          {"status", "ok"},
          {"standoff_mm", f.standoff_mm},
          {"triangulation_angle_deg", f.triangulation_angle_deg},
          {"depth_range_mm", {f.depth_near_mm, f.depth_far_mm}},
          {"width_mm",
           {{"near", f.width_near_mm}, {"centre", f.width_centre_mm}, {"far", f.width_far_mm}}},
          {"mm_per_px_across", f.mm_per_px_across},
          {"mm_per_px_depth", f.mm_per_px_depth},
          {"readout_full_ms", f.readout_full_ms},
          {"readout_roi_ms", f.readout_roi_ms}};
}

void setup_sensor(CLI::App& app) {
  CLI::App* sensor = subcommand_group(app, "sensor", "Sensor model tools");
  auto* check = sensor->add_subcommand(
      "check", "Validate a sensor model (sensor.yaml) and print its figures");
  static std::string file;
  static bool as_json = false;
  check->add_option("FILE", file, "sensor model file")->required();
  check->add_flag("--json", as_json, "print the figures as one JSON object");
  check->callback([] {
    try {
      const SensorModel m = load_sensor_model(file);
      const SensorFigures f = compute_sensor_figures(m);
      if (as_json) {
        std::printf("%s\n", figures_json(m, f).dump().c_str());
      } else {
        print_figures(m, f);
      }
      set_exit_code(0);
    } catch (const ConfigError& e) {
      std::fprintf(stderr, "seamtrack sensor check: %s\n", e.what());
      set_exit_code(2);
    }
  });
}

}  // namespace
}  // namespace seamtrack::cli

SEAMTRACK_COMMAND(seamtrack::cli::setup_sensor)
