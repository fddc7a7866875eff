// libFuzzer target: any bytes as a laser-plane views file (calib's
// load_laser_plane_views, against testdata/sensor.yaml). Views that name an
// image are read relative to the scratch directory (no images there: the
// reader must refuse them with a ConfigError).
#include <string>

#include "fuzz_config_common.hpp"
#include "seamtrack/calib/laser_plane.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const seamtrack::SensorModel sensor = seamtrack::load_sensor_model(
      std::filesystem::path(SEAMTRACK_SOURCE_DIR) / "testdata" / "sensor.yaml");
  const std::filesystem::path file = seamtrack::fuzz::write_scratch("views.yaml", data, size);
  seamtrack::fuzz::expect_config_error_only("fuzz_calib_laser_plane", [&] {
    (void)seamtrack::calib::load_laser_plane_views(file, sensor);
  });
  return 0;
}
