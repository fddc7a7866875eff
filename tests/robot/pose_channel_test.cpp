// The simulation pose channel between the robot simulator and seamtrackd's
// sim camera (firmware/sim_pose_channel.hpp): interpolation, the refusals,
// and a sim camera fed by it rendering the same image as the motion formula.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <opencv2/core.hpp>

#include "seamtrack/core/config.hpp"
#include "seamtrack/firmware/daemon_config.hpp"
#include "seamtrack/firmware/sim_camera.hpp"
#include "seamtrack/firmware/sim_pose_channel.hpp"

namespace seamtrack::firmware {
namespace {

constexpr Nanos kSampleNs = 100 * kNanosPerMicro;
constexpr double kSpeedMmPerNs = 250e-9;      // 250 mm/s
constexpr double kTurnRadPerNs = 5e-9;        // 5 rad/s about z
constexpr double kInterpToleranceMm = 1e-9;   // linear motion: exact
constexpr double kInterpToleranceRad = 1e-9;  // constant-rate turn: slerp is exact
constexpr double kImageMaxDiffLsb = 2.0;      // pose channel vs formula camera
constexpr double kImageMeanDiffLsb = 0.01;

std::filesystem::path temp_file(const std::string& name) {
  return std::filesystem::temp_directory_path() /
         (name + "_" + std::to_string(::getpid()) + ".shm");
}

Transform motion_at(double t_ns) {
  Transform T = Transform::Identity();
  T.linear() = Eigen::AngleAxisd(kTurnRadPerNs * t_ns, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(10.0 + kSpeedMmPerNs * t_ns, -3.0, 600.0);
  return T;
}

TEST(PoseChannel, InterpolatesBetweenSamplesAndRefusesWhatItDoesNotHold) {
  const auto file = temp_file("pose_channel_interp");
  std::string err;
  auto w = PoseChannelWriter::create(file, 64, &err);
  ASSERT_TRUE(w) << err;
  auto r = PoseChannelReader::open(file, &err);
  ASSERT_TRUE(r) << err;
  Transform T;
  EXPECT_EQ(r->at(0.0, &T), PoseLookup::kEmpty);
  const Nanos t0 = 5'000'000'000;
  for (int i = 0; i < 100; ++i) {
    const Nanos t = t0 + i * kSampleNs;
    ASSERT_TRUE(w->write(t, motion_at(static_cast<double>(t - t0))));
  }
  EXPECT_FALSE(w->write(t0, Transform::Identity()));  // not after the newest: refused
  EXPECT_EQ(w->written(), 100u);
  // Midway between samples 80 and 81 (both still in the 64-sample ring).
  const double t_mid = static_cast<double>(t0 + 80 * kSampleNs) + 0.37 * kSampleNs;
  ASSERT_EQ(r->at(t_mid, &T), PoseLookup::kOk);
  const Transform truth = motion_at(t_mid - static_cast<double>(t0));
  EXPECT_LT((T.translation() - truth.translation()).norm(), kInterpToleranceMm);
  EXPECT_LT(Eigen::AngleAxisd(T.linear().transpose() * truth.linear()).angle(),
            kInterpToleranceRad);
  Nanos newest = 0;
  ASSERT_EQ(r->newest(&newest), PoseLookup::kOk);
  EXPECT_EQ(newest, t0 + 99 * kSampleNs);
  EXPECT_EQ(r->at(static_cast<double>(newest + 1), &T), PoseLookup::kNotYet);
  EXPECT_EQ(r->at(static_cast<double>(t0 + 10 * kSampleNs), &T), PoseLookup::kTooOld);
  std::filesystem::remove(file);
}

TEST(PoseChannel, OpenNamesTheFileAndTheReason) {
  std::string err;
  EXPECT_FALSE(PoseChannelReader::open("/nonexistent/poses.shm", &err));
  EXPECT_NE(err.find("/nonexistent/poses.shm"), std::string::npos) << err;
  const auto file = temp_file("pose_channel_junk");
  std::ofstream(file) << std::string(4096, 'x');
  EXPECT_FALSE(PoseChannelReader::open(file, &err));
  EXPECT_NE(err.find("not a pose channel"), std::string::npos) << err;
  EXPECT_FALSE(PoseChannelWriter::create(file, 2, &err));
  EXPECT_NE(err.find("capacity"), std::string::npos) << err;
  std::filesystem::remove(file);
}

DaemonConfig sim_config(const std::string& sim_yaml) {
  const std::string text = "sensor_model: " + std::string(SEAMTRACK_SOURCE_DIR) +
                           "/testdata/sensor.yaml\nnetwork: {port: 0}\n"
                           "camera: {backend: sim, roi: {x: 0, y: 64, width: 512, height: 128}, "
                           "sim: {pace: virtual, start_jitter_us: 0, " +
                           sim_yaml + "}}\n";
  return parse_daemon_config(ConfigNode::parse(text, "test.yaml"),
                             std::filesystem::temp_directory_path());
}

// Given a weave of the formula camera, when the same poses are written into
// the channel every 100 us, then the channel camera renders the same image.
TEST(PoseChannel, SimCameraRendersTheChannelsPosesLikeTheFormula) {
  const auto file = temp_file("pose_channel_camera");
  std::string err;
  auto w = PoseChannelWriter::create(file, 1024, &err);
  ASSERT_TRUE(w) << err;
  const DaemonConfig formula =
      sim_config("motion: {speed_mm_s: 0, weave_amplitude_mm: 3, weave_period_s: 0.25}");
  const DaemonConfig channel = sim_config("pose_channel: " + file.filename().string());
  const Nanos t_rx = 2'000'000'000;
  for (Nanos t = t_rx - 5 * kNanosPerMilli; t <= t_rx + 10 * kNanosPerMilli; t += kSampleNs) {
    ASSERT_TRUE(w->write(t, sim_T_B_S(formula.sim, static_cast<double>(t))));
  }
  auto cam_f = make_sim_camera(formula.sensor, formula.sim);
  auto cam_c = make_sim_camera(channel.sensor, channel.sim);
  cv::Mat img_f(128, 512, cam_f->info().cv_type), img_c(128, 512, cam_c->info().cv_type);
  Nanos ts_f = 0, ts_c = 0, tr = 0;
  ASSERT_EQ(cam_f->start(1, t_rx, &ts_f), CameraStatus::kOk);
  ASSERT_EQ(cam_f->wait_frame(img_f, &tr), CameraStatus::kOk);
  ASSERT_EQ(cam_c->start(1, t_rx, &ts_c), CameraStatus::kOk);
  ASSERT_EQ(cam_c->wait_frame(img_c, &tr), CameraStatus::kOk);
  ASSERT_EQ(ts_f, ts_c);
  cv::Mat diff;
  cv::absdiff(img_f, img_c, diff);
  double max_diff = 0.0;
  cv::minMaxLoc(diff, nullptr, &max_diff);
  EXPECT_LE(max_diff, kImageMaxDiffLsb);
  EXPECT_LT(cv::mean(diff)[0], kImageMeanDiffLsb);
  double max_v = 0.0;
  cv::minMaxLoc(img_c, nullptr, &max_v);
  EXPECT_GT(max_v, 100.0);  // a stripe is there
  // A frame the channel does not cover (the simulator behind): camera_timeout, no crash.
  ASSERT_EQ(cam_c->start(2, t_rx + 50 * kNanosPerMilli, &ts_c), CameraStatus::kOk);
  EXPECT_EQ(cam_c->wait_frame(img_c, &tr), CameraStatus::kTimeout);
  std::filesystem::remove(file);
}

TEST(PoseChannel, ConfigRefusesAMissingChannelNamingTheKey) {
  try {
    sim_config("pose_channel: /nonexistent/poses.shm");
    FAIL() << "accepted a missing pose channel";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("pose_channel"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace seamtrack::firmware
