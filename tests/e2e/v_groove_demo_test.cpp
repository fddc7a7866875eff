// End to end, in process: `seamtrack demo --scenario teach_v_groove.yaml`
// (robot simulator, sensor timing model, renderer + vision pipeline, the
// robot side's tracker and per-frame sync) teaches the V-groove seam, and the
// reconstructed seam is compared with the truth, which for a V-groove is its
// root (docs/conventions.md, "The seam point and its angle"). Given the V scenario, when the demo
// teaches it, then the per-frame seam lies on the root within the teach target, most frames
// measure, and no point is anywhere near the plate surface 2.5 mm above the root (where the truth
// lay before).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "e2e_support.hpp"

namespace {

// The teach target (robot/README.md), per-frame perpendicular RMS (mm).
constexpr double kPerpRmsMm = 0.020;
// Along the seam: the 10 um target, plus the d_net error that
// --skip-calibration leaves (the demo's default 100 us against the
// scenario's 110 us: 2.5 um at 250 mm/s).
constexpr double kAlongRmsMm = 0.0125;
// No single point off by more than this (mm): a fifth of the V's depth, so a
// truth on the plate surface (2.5 mm off) fails by far.
constexpr double kPerpMaxMm = 0.5;
// At least this many per-frame points on the seam (about 120 of the ~160
// triggers along the seam's extent measure it in the reference runs).
constexpr std::size_t kMinPoints = 80;

struct Errors {
  std::vector<double> perp_mm, along_mm;
};

// seam.csv: mode,seq,s_true_mm,x_B_mm,y_B_mm,z_B_mm,x_true_mm,y_true_mm,z_true_mm,perp_mm,along_mm
Errors read_per_frame(const std::filesystem::path& csv) {
  Errors e;
  std::ifstream f(csv);
  std::string line;
  std::getline(f, line);  // header
  while (std::getline(f, line)) {
    std::stringstream ss(line);
    std::vector<std::string> cols;
    for (std::string c; std::getline(ss, c, ',');) cols.push_back(c);
    if (cols.size() != 11 || cols[0] != "per_frame") continue;
    e.perp_mm.push_back(std::stod(cols[9]));
    e.along_mm.push_back(std::stod(cols[10]));
  }
  return e;
}

double rms(const std::vector<double>& xs) {
  double s = 0.0;
  for (double x : xs) s += x * x;
  return xs.empty() ? 0.0 : std::sqrt(s / static_cast<double>(xs.size()));
}

TEST(VGrooveDemo, TheTaughtSeamIsTheRootWithinTheTeachTarget) {
  const auto out = seamtrack::test::e2e_out_dir("v_groove");
  const std::string exe = std::string(SEAMTRACK_BINARY_DIR) + "/cli/seamtrack";
  const std::string scenario =
      std::string(SEAMTRACK_SOURCE_DIR) + "/robot/scenarios/teach_v_groove.yaml";
  const std::string cmd = exe + " demo --camera render --skip-calibration --scenario " + scenario +
                          " --out " + (out / "demo").string() + " > " +
                          (out / "stdout.txt").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  std::ifstream log(out / "stdout.txt");
  const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  ASSERT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << cmd << "\n" << text;

  const Errors e = read_per_frame(out / "demo" / "seam.csv");
  ASSERT_GE(e.perp_mm.size(), kMinPoints) << text;
  double perp_max = 0.0;
  for (double p : e.perp_mm) perp_max = std::max(perp_max, std::abs(p));
  EXPECT_LT(rms(e.perp_mm), kPerpRmsMm) << text;
  EXPECT_LT(rms(e.along_mm), kAlongRmsMm) << text;
  EXPECT_LT(perp_max, kPerpMaxMm) << text;
  std::filesystem::remove_all(out);
}

}  // namespace
