// End to end: a closed-loop procedure over real loopback UDP, seamtrackd (sim
// camera fed by the robot simulator's pose channel, renderer + vision) as a
// separate process, the robot side in `seamtrack demo`. Given the default
// gentle-S seam and track-known, when the demo runs, then the laser spot stays
// within the paper's 0.1 mm of the seam over (nearly) the whole seam.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "e2e_support.hpp"

namespace {

// The paper's requirement for the laser spot (mm).
constexpr double kLaserMaxErrorMm = 0.1;
// Welded at least this fraction of the seam (the run-in and the weld start
// where L reaches the measured seam take the first millimetres).
constexpr double kMinWeldedFraction = 0.9;
// The UDP loop sees few camera errors (pose channel behind on a loaded
// machine): at most this fraction of the triggers.
constexpr double kMaxCameraErrorFraction = 0.05;

nlohmann::json run_demo(const std::string& procedure, const std::filesystem::path& out) {
  const std::string exe = std::string(SEAMTRACK_BINARY_DIR) + "/cli/seamtrack";
  const std::string cmd = exe + " demo --udp --procedure " + procedure + " --out " +
                          (out / "demo").string() + " > " + (out / "stdout.txt").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  std::ifstream log(out / "stdout.txt");
  const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << cmd << "\n" << text;
  std::ifstream f(out / "demo" / (procedure + "_udp.json"));
  if (!f) {
    ADD_FAILURE() << "no summary written; output:\n" << text;
    return {};
  }
  return nlohmann::json::parse(f);
}

TEST(UdpProcedure, TrackKnownKeepsTheLaserWithinTenthOfAMillimetre) {
  const auto out = seamtrack::test::e2e_out_dir("track_known");
  const nlohmann::json j = run_demo("track-known", out);
  ASSERT_FALSE(j.is_null());
  EXPECT_TRUE(j.at("completed").get<bool>()) << j.dump(2);
  EXPECT_GE(j.at("welded_length_mm").get<double>(),
            kMinWeldedFraction * j.at("seam_length_mm").get<double>())
      << j.dump(2);
  EXPECT_LT(j.at("laser_perp_max_mm").get<double>(), kLaserMaxErrorMm) << j.dump(2);
  EXPECT_LE(j.at("camera_errors").get<double>(),
            kMaxCameraErrorFraction * j.at("triggers_sent").get<double>())
      << j.dump(2);
  EXPECT_TRUE(std::filesystem::exists(out / "demo" / "track-known_udp.png"));
  std::filesystem::remove_all(out);
}

}  // namespace
