// libFuzzer target: any bytes as a render scenario file (sim's scenario
// reader, parse + validate against testdata/sensor.yaml). A ConfigError is
// the only acceptable refusal.
#include <string>

#include "fuzz_config_common.hpp"
#include "seamtrack/sim/render.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const seamtrack::SensorModel sensor = seamtrack::load_sensor_model(
      std::filesystem::path(SEAMTRACK_SOURCE_DIR) / "testdata" / "sensor.yaml");
  const std::string text(reinterpret_cast<const char*>(data), size);
  seamtrack::fuzz::expect_config_error_only("fuzz_render_scenario", [&] {
    const auto root = seamtrack::ConfigNode::parse(text, "fuzz-scenario.yaml");
    const seamtrack::sim::Scenario s = seamtrack::sim::parse_scenario(root);
    seamtrack::sim::validate_scenario(sensor, s, "fuzz-scenario.yaml");
    (void)seamtrack::sim::scenario_to_json(s);
  });
  return 0;
}
