// The hand-eye report: the page and its PNGs exist and are valid (the PNGs
// decode, the page names every plot) and the page's figures are the result
// YAML's, the bound's and the achieved error's.
#include "seamtrack/calib/report.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>

#include "seamtrack/calib/dataset.hpp"
#include "seamtrack/calib/synthetic.hpp"
#include "seamtrack/core/config.hpp"

namespace seamtrack::calib {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
// The page prints 6 significant digits (%.6g): a printed value is within
// 5e-6 relative of the true one; 1e-5 leaves room for the YAML's 12 digits.
constexpr double kPrintedRelative = 1e-5;
constexpr double kPrintedAbsolute = 1e-12;
constexpr int kMinPlotSide = 200;  // px: every plot is at least this wide and high

std::filesystem::path fresh_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("seamtrack_report_" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

std::string read(const std::filesystem::path& f) {
  std::ifstream in(f);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The page's figures by id (<td id="x">v</td>, <span id="x">v</span>); a
// hand-written scan (std::regex trips GCC 12's -Wmaybe-uninitialized in the
// sanitized build).
std::map<std::string, double> figures(const std::string& html) {
  std::map<std::string, double> m;
  const std::string key = "id=\"";
  for (std::size_t at = html.find(key); at != std::string::npos; at = html.find(key, at + 1)) {
    const std::size_t id_end = html.find('"', at + key.size());
    if (id_end == std::string::npos || html.compare(id_end, 2, "\">") != 0) continue;
    const std::string value = html.substr(id_end + 2, html.find('<', id_end) - id_end - 2);
    char* end = nullptr;
    const double v = std::strtod(value.c_str(), &end);
    if (value.empty() || end != value.c_str() + value.size()) continue;  // not a number
    m[html.substr(at + key.size(), id_end - at - key.size())] = v;
  }
  return m;
}

void expect_printed(const std::map<std::string, double>& page, const std::string& id, double v) {
  const auto it = page.find(id);
  ASSERT_NE(it, page.end()) << "the page has no figure " << id;
  EXPECT_NEAR(it->second, v, kPrintedRelative * std::abs(v) + kPrintedAbsolute) << id;
}

// Files and plots; the figures the page shares with the result YAML.
std::map<std::string, double> check_page(const HandEyeResult& r, const std::filesystem::path& dir) {
  for (const auto& f : handeye_report_files()) {
    EXPECT_TRUE(std::filesystem::is_regular_file(dir / f)) << f;
  }
  const std::string html = read(dir / "index.html");
  EXPECT_NE(html.find("<html>"), std::string::npos);
  EXPECT_NE(html.find("</html>"), std::string::npos);
  for (const auto& f : handeye_report_files()) {
    if (f == "index.html") continue;
    EXPECT_NE(html.find("src=\"" + f + "\""), std::string::npos) << "the page does not show " << f;
    const cv::Mat img = cv::imread((dir / f).string(), cv::IMREAD_COLOR);
    EXPECT_FALSE(img.empty()) << f << " does not decode";
    EXPECT_GE(img.cols, kMinPlotSide) << f;
    EXPECT_GE(img.rows, kMinPlotSide) << f;
  }
  const auto page = figures(html);
  const ConfigNode y = ConfigNode::parse(handeye_result_yaml(r, "set.yaml"), "result");
  const auto t = y.at("T_N_S").at("t_mm").as_doubles();
  const auto q = y.at("T_N_S").at("q_wxyz").as_doubles();
  const auto st = y.at("sigma_S").at("t_mm").as_doubles();
  const auto sr = y.at("sigma_S").at("rot_deg").as_doubles();
  const char* ax[] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    expect_printed(page, std::string("t_") + ax[i], t[i]);
    expect_printed(page, std::string("q_") + ax[i], q[i + 1]);
    expect_printed(page, std::string("sigma_t_") + ax[i], st[i]);
    expect_printed(page, std::string("sigma_rot_") + ax[i], sr[i]);
  }
  expect_printed(page, "q_w", q[0]);
  expect_printed(page, "rms", y.at("residuals").at("rms").as_double());
  expect_printed(page, "max", y.at("residuals").at("max").as_double());
  expect_printed(page, "outliers", static_cast<double>(y.at("residuals").at("outliers").as_int()));
  expect_printed(page, "noise_scale", y.at("noise").at("estimated_scale").as_double());
  const auto obs = y.at("observations").elements();
  for (std::size_t j = 0; j < obs.size(); ++j)
    expect_printed(page, "obs_rms_" + std::to_string(j), obs[j].at("rms").as_double());
  EXPECT_NE(html.find(y.at("noise").at("verdict").as_string()), std::string::npos);
  return page;
}

TEST(Report, PointSetWithItsTruth) {
  const auto dir = fresh_dir("point");
  SyntheticOptions o;
  const auto set = make_point_set(20, 4242, o);
  save_point_dataset(set, o, dir / "set.yaml");
  const HandEyeDataset ds = load_handeye_dataset(dir / "set.yaml");
  ASSERT_TRUE(ds.truth_T_N_S);
  EXPECT_LT(pose_error_S(*ds.truth_T_N_S, set.T_N_S_true).t_mm.norm(), 1e-9);
  const HandEyeResult r = calibrate_point_based(ds.points);
  ASSERT_TRUE(r.ok) << r.error;
  const auto out = dir / "report";
  std::filesystem::create_directories(out);
  std::string err;
  ASSERT_TRUE(write_handeye_report(r, ds, out, &err)) << err;
  const auto page = check_page(r, out);
  // The prediction: the bound of the inliers at the result; the achieved
  // error against the truth.
  std::vector<PointObservation> in;
  for (std::size_t j = 0; j < ds.points.size(); ++j)
    if (!r.observations[j].outlier) in.push_back(ds.points[j]);
  const CramerRaoBound b = point_based_crlb(in, r.T_N_S, r.p_B);
  ASSERT_TRUE(b.ok);
  const PoseError e = pose_error_S(r.T_N_S, set.T_N_S_true);
  const char* ax[] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    expect_printed(page, std::string("crb_t_") + ax[i], b.sigma_t_mm[i]);
    expect_printed(page, std::string("crb_rot_") + ax[i], b.sigma_rot_deg[i]);
    expect_printed(page, std::string("error_t_") + ax[i], std::abs(e.t_mm[i]));
    expect_printed(page, std::string("error_rot_") + ax[i], std::abs(e.rot_rad[i]) * kRadToDeg);
  }
}

TEST(Report, BoardSetWithoutTruthIsPredictedOnly) {
  const auto dir = fresh_dir("board");
  const std::string sensor_file = std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml";
  const SensorModel sensor = load_sensor_model(sensor_file);
  SyntheticOptions o;
  const auto set = make_board_set(12, 4343, sensor, ChessboardSpec{}, o);
  save_board_dataset(set, o, ChessboardSpec{}, sensor_file, dir / "set.yaml");
  HandEyeDataset ds = load_handeye_dataset(dir / "set.yaml");
  ASSERT_TRUE(ds.truth_T_N_S);
  ds.truth_T_N_S.reset();  // as a user's measured set
  const HandEyeResult r = calibrate_pose_based(ds.boards, *ds.sensor);
  ASSERT_TRUE(r.ok) << r.error;
  const auto out = dir / "report";
  std::filesystem::create_directories(out);
  std::string err;
  ASSERT_TRUE(write_handeye_report(r, ds, out, &err)) << err;
  const auto page = check_page(r, out);
  EXPECT_EQ(page.count("error_rot_x"), 0u);
  EXPECT_NE(read(out / "index.html").find("predicted only"), std::string::npos);
  std::vector<BoardObservation> in;
  for (std::size_t j = 0; j < ds.boards.size(); ++j)
    if (!r.observations[j].outlier) in.push_back(ds.boards[j]);
  const CramerRaoBound b = pose_based_crlb(in, *ds.sensor, r.T_N_S, r.T_B_T);
  ASSERT_TRUE(b.ok);
  expect_printed(page, "crb_rot_z", b.sigma_rot_deg.z());
}

TEST(Report, RefusesAResultOfAnotherSet) {
  const auto dir = fresh_dir("mismatch");
  SyntheticOptions o;
  const auto set = make_point_set(20, 4444, o);
  save_point_dataset(set, o, dir / "set.yaml");
  HandEyeDataset ds = load_handeye_dataset(dir / "set.yaml");
  const HandEyeResult r = calibrate_point_based(ds.points);
  ASSERT_TRUE(r.ok) << r.error;
  ds.points.pop_back();
  std::string err;
  EXPECT_FALSE(write_handeye_report(r, ds, dir, &err));
  EXPECT_NE(err.find("does not belong"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(dir / "index.html"));
}

}  // namespace
}  // namespace seamtrack::calib
