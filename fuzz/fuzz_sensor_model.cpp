// libFuzzer target: any bytes as a sensor.yaml (core's sensor model reader,
// parse + validate). A ConfigError is the only acceptable refusal; a model
// it accepts must also write out and read back.
#include <string>

#include "fuzz_config_common.hpp"
#include "seamtrack/core/sensor_model.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  seamtrack::fuzz::expect_config_error_only("fuzz_sensor_model", [&] {
    const auto root = seamtrack::ConfigNode::parse(text, "fuzz.yaml");
    const seamtrack::SensorModel m = seamtrack::parse_sensor_model(root);
    seamtrack::validate_sensor_model(m);
    const std::string again = seamtrack::sensor_model_to_yaml(m);
    seamtrack::validate_sensor_model(
        seamtrack::parse_sensor_model(seamtrack::ConfigNode::parse(again, "fuzz-rewritten.yaml")));
  });
  return 0;
}
