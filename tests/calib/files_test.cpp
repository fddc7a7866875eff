// The calibration input files against their schemas (calib/doc/files.md):
// the committed sets and views pass; a file with one bad key is refused
// naming the file, the key path and the reason, before any value is used.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "seamtrack/calib/dataset.hpp"
#include "seamtrack/calib/laser_plane.hpp"
#include "seamtrack/core/config.hpp"
#include "seamtrack/core/schema.hpp"
#include "seamtrack/core/sensor_model.hpp"

namespace seamtrack::calib {
namespace {

namespace fs = std::filesystem;

const std::string kSource = SEAMTRACK_SOURCE_DIR;
// The calibration refuses fewer than 6 observations (calib/doc/files.md); the
// committed sets hold more.
constexpr std::size_t kMinObservations = 6;

fs::path scratch() {
  const fs::path d =
      fs::temp_directory_path() / ("seamtrack_calib_files_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

fs::path write(const std::string& name, const std::string& text) {
  const fs::path f = scratch() / name;
  std::ofstream(f) << text;
  return f;
}

// A point set whose flange poses and points are plausible (so that only the
// key under test is wrong).
const std::string kPointHead =
    "kind: point\nsensor_noise_mm: 0.02\npose_noise: {rot_deg: 0.01, trans_mm: 0.1}\n";
const std::string kPointObs =
    "observations:\n"
    "  - {T_B_N: {t_mm: [700, 100, 400], q_wxyz: [1, 0, 0, 0]}, p_S_mm: [0, 1, 2]}\n";
const std::string kBoardHead =
    "kind: board\nsensor: " + kSource +
    "/testdata/sensor.yaml\nboard: {cols: 7, rows: 4, square_mm: 1}\npixel_noise_px: 0.1\n"
    "pose_noise: {rot_deg: 0.01, trans_mm: 0.1}\n";
const std::string kView = "  - {T_S_P: {t_mm: [0, 0, 1], q_wxyz: [1, 0, 0, 0]}, ";

struct BadCase {
  std::string what;
  std::string text;
  std::string key;     // the key path the error must name
  std::string reason;  // a word of the reason
};

void expect_refused(const BadCase& c, bool views) {
  const fs::path f = write("bad.yaml", c.text);
  try {
    if (views)
      (void)load_laser_plane_views(f, load_sensor_model(kSource + "/testdata/sensor.yaml"));
    else
      (void)load_handeye_dataset(f);
    ADD_FAILURE() << c.what << ": accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.source(), f.string()) << c.what << ": " << e.what();
    EXPECT_EQ(e.key(), c.key) << c.what << ": " << e.what();
    EXPECT_NE(e.reason().find(c.reason), std::string::npos) << c.what << ": " << e.what();
  }
}

TEST(CalibFiles, TheCommittedSetsAndViewsPassTheirSchemas) {
  for (const char* name : {"point_handeye.yaml", "board_handeye.yaml", "sphere_handeye.yaml"}) {
    const HandEyeDataset ds = load_handeye_dataset(kSource + "/testdata/calib/" + name);
    EXPECT_GE(ds.points.size() + ds.boards.size(), kMinObservations) << name;
    EXPECT_TRUE(ds.truth_T_N_S.has_value()) << name;
  }
  const auto views = load_laser_plane_views(kSource + "/testdata/calib/laser_plane/views.yaml",
                                            load_sensor_model(kSource + "/testdata/sensor.yaml"));
  EXPECT_GE(views.size(), kMinObservations);
}

TEST(CalibFiles, TheWritersWriteWhatTheSchemasAccept) {
  SyntheticOptions o;
  const SyntheticPointSet points = make_point_set(8, 3, o);
  const fs::path pf = scratch() / "points.yaml";
  save_point_dataset(points, o, pf);
  handeye_point_schema().check(ConfigNode::load_file(pf));
  o.sphere = true;
  const SyntheticPointSet spheres = make_point_set(8, 4, o);
  const fs::path sf = scratch() / "spheres.yaml";
  save_point_dataset(spheres, o, sf);
  handeye_point_schema().check(ConfigNode::load_file(sf));
  const fs::path sensor = kSource + "/testdata/sensor.yaml";
  const SyntheticBoardSet boards =
      make_board_set(8, 5, load_sensor_model(sensor), ChessboardSpec{}, SyntheticOptions{});
  const fs::path bf = scratch() / "boards.yaml";
  save_board_dataset(boards, SyntheticOptions{}, ChessboardSpec{}, sensor, bf);
  handeye_board_schema().check(ConfigNode::load_file(bf));
  EXPECT_EQ(load_handeye_dataset(bf).boards.size(), 8u);
}

TEST(CalibFiles, AHandEyeSetWithOneBadKeyIsRefusedNamingIt) {
  const std::vector<BadCase> cases = {
      {"a board key in a point set",
       kPointHead + "board: {cols: 7, rows: 4, square_mm: 1}\n" + kPointObs, "board",
       "unknown key"},
      {"a misspelt key inside truth", kPointHead + "truth: {outlier: [1]}\n" + kPointObs,
       "truth.outlier", "unknown key (known here: T_N_S, p_B_mm, outliers)"},
      {"a board's truth in a point set",
       kPointHead + "truth: {T_B_T: {t_mm: [0, 0, 0], q_wxyz: [1, 0, 0, 0]}}\n" + kPointObs,
       "truth.T_B_T", "unknown key"},
      {"a zero pose sigma",
       "kind: point\nsensor_noise_mm: 0.02\npose_noise: {rot_deg: 0, trans_mm: 0.1}\n" + kPointObs,
       "pose_noise.rot_deg", "out of range"},
      {"a negative across-plane sigma", kPointHead + "sensor_noise_across_mm: -1\n" + kPointObs,
       "sensor_noise_across_mm", "out of range"},
      {"a missing sensor noise",
       "kind: point\npose_noise: {rot_deg: 0.01, trans_mm: 0.1}\n" + kPointObs, "sensor_noise_mm",
       "missing key"},
      {"an outlier index that is not an integer",
       kPointHead + "truth: {outliers: [1.5]}\n" + kPointObs, "truth.outliers[0]", "integer"},
      {"side with a point",
       kPointHead + "observations:\n  - {T_B_N: {t_mm: [700, 100, 400], q_wxyz: [1, 0, 0, 0]}, "
                    "p_S_mm: [0, 1, 2], side: 1}\n",
       "observations[0].side", "profile"},
      {"a side of 2",
       kPointHead + "sphere_radius_mm: 5\nobservations:\n  - {T_B_N: {t_mm: [700, 100, 400], "
                    "q_wxyz: [1, 0, 0, 0]}, side: 2, profile_S_mm: [[0, 1, 2]]}\n",
       "observations[0].side", "out of range"},
      {"sigma_mm with a profile",
       kPointHead + "sphere_radius_mm: 5\nobservations:\n  - {T_B_N: {t_mm: [700, 100, 400], "
                    "q_wxyz: [1, 0, 0, 0]}, side: 1, sigma_mm: 0.1, profile_S_mm: [[0, 1, 2]]}\n",
       "observations[0].sigma_mm", "fit"},
      {"joint angles beyond two turns",
       kPointHead + "observations:\n  - {q_deg: [0, 0, 0, 0, 0, 1000], p_S_mm: [0, 1, 2]}\n",
       "observations[0].q_deg[5]", "out of range"},
      {"a point key in a board set", kBoardHead + "sensor_noise_mm: 0.02\nobservations: []\n",
       "sensor_noise_mm", "unknown key"},
      {"a board square of 1e300 mm",
       "kind: board\nsensor: s.yaml\nboard: {cols: 7, rows: 4, square_mm: 1e300}\n"
       "pixel_noise_px: 0.1\nobservations: []\n",
       "board.square_mm", "out of range"},
      {"a board set without a sensor",
       "kind: board\nboard: {cols: 7, rows: 4, square_mm: 1}\npixel_noise_px: 0.1\n"
       "observations: []\n",
       "sensor", "missing key"},
      {"a corner at 1e9 px",
       kBoardHead + "observations:\n  - {T_B_N: {t_mm: [700, 100, 400], q_wxyz: [1, 0, 0, 0]}, "
                    "corners_px: [[1, 1e9]]}\n",
       "observations[0].corners_px[0][1]", "out of range"},
  };
  for (const BadCase& c : cases) expect_refused(c, false);
}

TEST(CalibFiles, AViewsFileWithOneBadKeyIsRefusedNamingIt) {
  const std::vector<BadCase> cases = {
      {"a misspelt top-level key", "view:\n" + kView + "stripe_px: [[1, 2]]}\n", "view",
       "unknown key"},
      {"a misspelt key inside truth",
       "truth: {n: [1, 0, 0], d: 0}\nviews:\n" + kView + "stripe_px: [[1, 2]]}\n", "truth.d",
       "unknown key"},
      {"truth without its offset",
       "truth: {n: [1, 0, 0]}\nviews:\n" + kView + "stripe_px: [[1, 2]]}\n", "truth.d_mm",
       "missing key"},
      {"a view without its pose", "views:\n  - {stripe_px: [[1, 2]]}\n", "views[0].T_S_P",
       "missing key"},
      {"a negative stripe pixel", "views:\n" + kView + "stripe_px: [[1, -3]]}\n",
       "views[0].stripe_px[0][1]", "out of range"},
      {"a stripe pixel of three numbers", "views:\n" + kView + "stripe_px: [[1, 2, 3]]}\n",
       "views[0].stripe_px[0]", "expected 2 numbers"},
  };
  for (const BadCase& c : cases) expect_refused(c, true);
}

}  // namespace
}  // namespace seamtrack::calib
