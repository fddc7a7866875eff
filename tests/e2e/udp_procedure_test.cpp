// End to end: a closed-loop procedure over real loopback UDP, seamtrackd (sim
// camera fed by the robot simulator's pose channel, renderer + vision) as a
// separate process, the robot side in `seamtrack demo`. Given the default
// gentle-S seam and track-known, when the demo runs, then the laser spot stays
// within the paper's 0.1 mm of the seam over (nearly) the whole seam.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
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
// A robot loop that woke this late (ms) has lost most of the controller's
// lost_after_mm of travel (6 mm at 250 mm/s: 24 ms) to the machine, not to
// the sensor: the controller's controlled stop is then the right answer, and
// the run says nothing about tracking. Such a run is repeated once.
constexpr double kMachineStallMs = 16.0;

// The number after `label` in the demo's output (its report lines), or -1.
long long number_after(const std::string& text, const std::string& label) {
  std::smatch m;
  if (std::regex_search(text, m, std::regex(label + " ([0-9]+)"))) return std::stoll(m[1].str());
  return -1;
}

// The robot loop's worst wake-up in the demo's output (ms), or -1.
double worst_wake_up_ms(const std::string& text) {
  std::smatch m;
  if (std::regex_search(text, m, std::regex("worst wake-up ([0-9.]+) ms"))) {
    return std::stod(m[1].str());
  }
  return -1.0;
}

// Why a run ended where it did, from its summary and its output. A
// tracking run ends (a controlled stop, `completed` still true) when it
// reaches the seam's end, when no seam location was accepted over the
// controller's lost_after_mm of travel (results missing or rejected), or
// when the seam buffer restarts its fit after welding began (measurements
// that no longer line up); it does not end at rest on an IK failure or at
// the cycle limit.
std::string why_it_ended(const nlohmann::json& j, const std::string& output) {
  std::ostringstream o;
  if (j.is_null()) return "no summary";
  const double seam = j.value("seam_length_mm", 0.0);
  const double welded = j.value("welded_length_mm", 0.0);
  const long long restarts = number_after(output, "restarts");
  o << "the run ";
  if (!j.value("completed", false)) {
    o << "did not end at rest: " << j.value("error", std::string("?"));
  } else if (welded >= kMinWeldedFraction * seam) {
    o << "reached the seam's end";
  } else if (restarts > 0) {
    o << "stopped tracking when the seam buffer restarted its fit (" << restarts
      << " restart(s): measurements that no longer line up, a jump in the measured seam)";
  } else {
    // At the demo's 250 mm/s lost_after_mm (6 mm) is 6 cycles: a robot loop
    // that wakes 24 ms late runs its missed cycles back to back, their
    // triggers closer than the camera's frame time get BUSY, and no location
    // arrives over those 6 mm of simulated travel.
    o << "lost the seam: no location accepted over the controller's lost_after_mm of travel "
         "(a stall of the robot loop or the daemon: its catch-up cycles' triggers get BUSY)";
  }
  o << "; welded " << welded << " of " << seam << " mm; triggers " << j.value("triggers_sent", 0)
    << ", ok " << j.value("results_ok", 0) << ", lost " << j.value("lost", 0) << ", busy "
    << number_after(output, "busy") << "; robot loop overruns "
    << number_after(output, "loop overruns") << ", worst wake-up " << worst_wake_up_ms(output)
    << " ms; camera errors " << j.value("camera_errors", 0) << ", seam locations rejected "
    << j.value("seam_rejected", 0) << "\nthe demo's output:\n"
    << output;
  return o.str();
}

std::string read_text(const std::filesystem::path& p) {
  std::ifstream f(p);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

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
  nlohmann::json j = run_demo("track-known", out);
  ASSERT_FALSE(j.is_null());
  std::string text = read_text(out / "stdout.txt");
  if (j.value("welded_length_mm", 0.0) < kMinWeldedFraction * j.value("seam_length_mm", 0.0) &&
      worst_wake_up_ms(text) >= kMachineStallMs) {
    std::printf("the robot loop stalled (worst wake-up %.1f ms): the run is repeated once\n%s\n",
                worst_wake_up_ms(text), why_it_ended(j, text).c_str());
    std::filesystem::remove_all(out / "demo");
    j = run_demo("track-known", out);
    ASSERT_FALSE(j.is_null());
    text = read_text(out / "stdout.txt");
  }
  const std::string why = why_it_ended(j, text);
  EXPECT_TRUE(j.at("completed").get<bool>()) << why;
  EXPECT_GE(j.at("welded_length_mm").get<double>(),
            kMinWeldedFraction * j.at("seam_length_mm").get<double>())
      << why;
  EXPECT_LT(j.at("laser_perp_max_mm").get<double>(), kLaserMaxErrorMm) << why;
  EXPECT_LE(j.at("camera_errors").get<double>(),
            kMaxCameraErrorFraction * j.at("triggers_sent").get<double>())
      << why;
  EXPECT_TRUE(std::filesystem::exists(out / "demo" / "track-known_udp.png"));
  std::filesystem::remove_all(out);
}

}  // namespace
