// libFuzzer target: any bytes as a hand-eye data set (calib's dataset
// reader, point / sphere / board kinds). The reader takes a file: the input
// is written to a scratch file in a directory that also holds a copy of
// testdata/sensor.yaml (so that `sensor: sensor.yaml` resolves).
#include <string>

#include "fuzz_config_common.hpp"
#include "seamtrack/calib/dataset.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace fs = std::filesystem;
  static const bool copied = [] {
    fs::copy_file(fs::path(SEAMTRACK_SOURCE_DIR) / "testdata" / "sensor.yaml",
                  seamtrack::fuzz::scratch_dir() / "sensor.yaml",
                  fs::copy_options::overwrite_existing);
    return true;
  }();
  (void)copied;
  const fs::path file = seamtrack::fuzz::write_scratch("handeye.yaml", data, size);
  seamtrack::fuzz::expect_config_error_only(
      "fuzz_calib_handeye", [&] { (void)seamtrack::calib::load_handeye_dataset(file); });
  return 0;
}
