// libFuzzer target: any bytes as the two CSV files of `seamtrack calib delay`
// (calib's read_delay_csv, whose errors name the file and line): the input is split at its first
// NUL byte into the robot CSV and the sensor CSV (no NUL: both get the whole input).
#include <algorithm>
#include <string>

#include "fuzz_config_common.hpp"
#include "seamtrack/calib/delay.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::uint8_t* end = data + size;
  const std::uint8_t* nul = std::find(data, end, std::uint8_t{0});
  const std::size_t robot_size = static_cast<std::size_t>(nul - data);
  const std::uint8_t* sensor_data = nul == end ? data : nul + 1;
  const std::size_t sensor_size = nul == end ? size : static_cast<std::size_t>(end - sensor_data);
  const auto robot = seamtrack::fuzz::write_scratch("robot.csv", data, robot_size);
  const auto sensor = seamtrack::fuzz::write_scratch("sensor.csv", sensor_data, sensor_size);
  // read_delay_csv refuses with std::runtime_error "<file>:<line>: reason";
  // the message must name one of the two files.
  try {
    (void)seamtrack::calib::read_delay_csv(robot, sensor);
  } catch (const std::exception& e) {
    const std::string what = e.what();
    if (what.find(robot.string()) == std::string::npos &&
        what.find(sensor.string()) == std::string::npos) {
      std::fprintf(stderr, "fuzz_calib_delay: the error names neither file: %s\n", e.what());
      std::abort();
    }
  }
  return 0;
}
