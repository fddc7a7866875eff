// libFuzzer target: any bytes as a seamtrackd config file (firmware's
// daemon_config parser). Relative paths in it (sensor_model, scenario, ...)
// are relative to testdata/, so that seeds can name testdata/sensor.yaml.
#include <string>

#include "fuzz_config_common.hpp"
#include "seamtrack/firmware/daemon_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path base =
      std::filesystem::path(SEAMTRACK_SOURCE_DIR) / "testdata";
  const std::string text(reinterpret_cast<const char*>(data), size);
  seamtrack::fuzz::expect_config_error_only("fuzz_daemon_config", [&] {
    const auto root = seamtrack::ConfigNode::parse(text, "fuzz-seamtrackd.yaml");
    (void)seamtrack::firmware::parse_daemon_config(root, base);
  });
  return 0;
}
