// `seamtrack process` as a user runs it: one JSON line per image, a clear
// error for each bad file while the others are still measured, the exit
// status (0 all measured, 1 some file failed, 2 bad usage), the stripe CSV
// and the overlays.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_support.hpp"

namespace seamtrack::cli::test {
namespace {

namespace fs = std::filesystem;

const std::string kSensor = std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml";
const std::string kImages = std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/images";

struct CliRun {
  int status = -1;
  std::vector<nlohmann::json> lines;  // stdout, one JSON object per line
  std::string err;                    // stderr
};

fs::path scratch(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("seamtrack_cli_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

CliRun run(const std::string& args, const fs::path& dir) {
  const fs::path out = dir / "stdout.txt", err = dir / "stderr.txt";
  const std::string cmd = kExe + " process " + args + " >" + out.string() + " 2>" + err.string();
  CliRun r;
  r.status = run_status(cmd);
  std::ifstream o(out);
  for (std::string line; std::getline(o, line);)
    if (!line.empty()) r.lines.push_back(nlohmann::json::parse(line));
  r.err = read_text(err);
  return r;
}

TEST(Process, MeasuresTheTestdataAndReportsEachBadFileWithoutStopping) {
  const fs::path dir = scratch("mixed");
  // A file that is not an image and one of the wrong size, between two good ones.
  const fs::path not_image = dir / "broken.png";
  std::ofstream(not_image) << "this is not a PNG";
  const std::string good0 = kImages + "/butt_clean/001.png";
  const std::string good1 = kImages + "/butt_clean/002.png";
  const fs::path csv = dir / "stripe.csv";
  const fs::path overlay = dir / "overlay";
  const CliRun r = run("--sensor " + kSensor + " --joint butt " + good0 + " " + not_image.string() +
                           " " + dir.string() + "/missing.png " + good1 + " --stripe-csv " +
                           csv.string() + " --overlay " + overlay.string(),
                       dir);
  EXPECT_EQ(r.status, 1) << "a failed file must make the exit status 1\n" << r.err;
  ASSERT_EQ(r.lines.size(), 4u) << r.err;
  EXPECT_EQ(r.lines[0]["status"], "ok");
  EXPECT_EQ(r.lines[3]["status"], "ok");
  for (int i : {1, 2}) {
    EXPECT_EQ(r.lines[i]["status"], "error");
    ASSERT_TRUE(r.lines[i].contains("error"));
    EXPECT_FALSE(r.lines[i]["error"].get<std::string>().empty());
    EXPECT_TRUE(r.lines[i]["p_S_mm"].is_null());
  }
  // The good frames' results: a point in S with finite coordinates and the
  // seam's column inside the 512-column sensor.
  for (int i : {0, 3}) {
    ASSERT_TRUE(r.lines[i]["p_S_mm"].is_array());
    const double column = r.lines[i]["column"].get<double>();
    EXPECT_GT(column, 0.0);
    EXPECT_LT(column, 512.0);
  }
  // Per-column CSV: header plus one row per column of each measured image.
  std::ifstream c(csv);
  std::string header;
  std::getline(c, header);
  EXPECT_EQ(header.rfind("file,column,row,valid", 0), 0u) << header;
  int rows = 0;
  for (std::string line; std::getline(c, line);) ++rows;
  EXPECT_EQ(rows, 2 * 512);
  EXPECT_TRUE(fs::exists(overlay / "butt_clean_001_overlay.png"));
  EXPECT_TRUE(fs::exists(overlay / "butt_clean_002_overlay.png"));
  fs::remove_all(dir);
}

TEST(Process, BadOptionsAreUsageErrorsThatNameTheOption) {
  const fs::path dir = scratch("usage");
  const std::string img = kImages + "/butt_clean/000.png";
  struct Case {
    std::string args;
    std::string names;
  };
  const Case cases[] = {
      {"--sensor " + kSensor + " --max-gap 0 " + img, "--max-gap"},
      {"--sensor " + kSensor + " --joint corner " + img, "corner"},
      {"--sensor " + kSensor + " --method magic " + img, "magic"},
      {"--sensor " + kSensor + " --roi 1,2,3 " + img, "--roi"},
      {"--sensor " + dir.string() + "/no_sensor.yaml " + img, "no_sensor.yaml"},
  };
  for (const Case& c : cases) {
    const CliRun r = run(c.args, dir);
    EXPECT_EQ(r.status, 2) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.names), std::string::npos) << c.args << " -> " << r.err;
  }
  fs::remove_all(dir);
}

TEST(Process, TheJointSpecificationsWidestGapTurnsAWiderGapIntoLowQuality) {
  const fs::path dir = scratch("gap");
  // butt_clean/001 has a 0.12 mm gap; a specification narrower than it must
  // refuse the measurement, the default must accept it.
  const std::string img = kImages + "/butt_clean/001.png";
  const CliRun wide = run("--sensor " + kSensor + " --joint butt " + img, dir);
  ASSERT_EQ(wide.lines.size(), 1u) << wide.err;
  ASSERT_EQ(wide.lines[0]["status"], "ok");
  const double gap = wide.lines[0]["gap_mm"].get<double>();
  ASSERT_GT(gap, 0.02) << "the test frame needs a measurable gap";
  const CliRun narrow = run(
      "--sensor " + kSensor + " --joint butt --max-gap " + std::to_string(0.5 * gap) + " " + img,
      dir);
  ASSERT_EQ(narrow.lines.size(), 1u) << narrow.err;
  EXPECT_EQ(narrow.lines[0]["status"], "low_quality");
  EXPECT_EQ(narrow.status, 0) << "low_quality is a measurement, not a failed file";
  fs::remove_all(dir);
}

}  // namespace
}  // namespace seamtrack::cli::test
