// Camera timing model, sim and replay cameras, the SPSC hand-off queue.
#include "seamtrack/firmware/camera.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "seamtrack/firmware/sim_camera.hpp"
#include "seamtrack/firmware/spsc_queue.hpp"
#include "seamtrack/net/udp.hpp"
#include "test_support.hpp"

namespace seamtrack::firmware::test {
namespace {

constexpr Nanos kLatencyNs = 40 * kNanosPerMicro;
constexpr Nanos kJitterNs = 10 * kNanosPerMicro;
constexpr Nanos kExposureNs = 200 * kNanosPerMicro;

TEST(SimTiming, VirtualStartIsTriggerPlusLatencyJitterAndHalfExposure) {
  TimingModel m;
  m.pace = Pace::kVirtual;
  m.start_latency_ns = kLatencyNs;
  m.start_jitter_ns = kJitterNs;
  SimTiming t(m);
  const Nanos t_rx = 1'000'000'000;
  Nanos lo = std::numeric_limits<Nanos>::max(), hi = 0;
  for (int i = 0; i < 1000; ++i) {
    const Nanos d = t.start(t_rx, kExposureNs) - t_rx;
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  EXPECT_GE(lo, kLatencyNs + kExposureNs / 2);
  EXPECT_LT(hi, kLatencyNs + kJitterNs + kExposureNs / 2);
  EXPECT_GT(hi - lo, kJitterNs / 2);  // the jitter is really there
}

TEST(SimTiming, ReadoutScalesWithTheRoiAndZeroReadoutHasNone) {
  TimingModel m;
  m.pace = Pace::kVirtual;
  SimTiming t(m);
  // 3.5 ms * (512 / 512) * (32 / 256) = 0.4375 ms.
  EXPECT_EQ(t.readout_end(0, Roi{0, 0, 512, 32}), 437'500);
  EXPECT_EQ(t.readout_end(0, Roi{0, 0, 256, 256}), 1'750'000);
  m.zero_readout = true;
  SimTiming z(m);
  EXPECT_EQ(z.readout_end(5, Roi{0, 0, 512, 256}), 5);
  EXPECT_EQ(z.start(77, kExposureNs), 77);
}

TEST(SimTiming, RealPaceSleepsUntilTheReadoutEnds) {
  TimingModel m;
  m.pace = Pace::kRealTime;
  SimTiming t(m);
  const Nanos start = net::clock_now_ns(CLOCK_MONOTONIC);
  const Nanos end = t.readout_end(start, Roi{0, 0, 512, 256});
  t.sleep_until(end);
  EXPECT_GE(net::clock_now_ns(CLOCK_MONOTONIC), end);
}

TEST(SimCamera, RendersAStripeInTheRoiAndFollowsConfigure) {
  const DaemonConfig cfg = config_from_yaml(
      "network: {port: 0}\ncamera: {backend: sim, roi: {x: 0, y: 96, width: 512, height: 64}, sim: "
      "{pace: virtual}}\n");
  auto cam = make_sim_camera(cfg.sensor, cfg.sim);
  cv::Mat img(64, 512, cam->info().cv_type);
  Nanos t_start = 0, t_ready = 0;
  ASSERT_EQ(cam->start(1, 1'000'000, &t_start), CameraStatus::kOk);
  ASSERT_EQ(cam->wait_frame(img, &t_ready), CameraStatus::kOk);
  EXPECT_EQ(t_ready - t_start, cfg.sensor.readout.readout_ns(Roi{0, 96, 512, 64}));
  double max_v = 0;
  cv::minMaxLoc(img, nullptr, &max_v);
  EXPECT_GT(max_v, 100.0);  // a stripe is there (peak 0.75 of full scale)
  EXPECT_EQ(cam->configure(CameraSettings{Roi{0, 0, 600, 10}, kExposureNs}),
            "roi: x + width = 600 > image width 512");
  EXPECT_EQ(cam->configure(CameraSettings{Roi{0, 112, 512, 32}, kExposureNs}), "");
  EXPECT_EQ(cam->settings().roi.height, 32);
}

TEST(ReplayCamera, PlaysImagesInOrderCroppedToTheRoi) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "replay_images";
  std::filesystem::create_directories(dir);
  for (int i = 0; i < 3; ++i) {
    cv::Mat m(256, 512, CV_8UC1, cv::Scalar(10 * (i + 1)));
    m.at<std::uint8_t>(100, 7) = 200;
    cv::imwrite((dir / ("img" + std::to_string(i) + ".png")).string(), m);
  }
  DaemonConfig cfg = config_from_yaml(
      "network: {port: 0}\ncamera: {backend: replay, roi: {x: 5, y: 90, width: 64, height: 20}, "
      "replay: {folder: " +
      dir.string() + ", pace: virtual, loop: false}}\n");
  auto cam = make_replay_camera(cfg.sensor, cfg.replay);
  cv::Mat img(20, 64, CV_8UC1);
  Nanos t_start = 0, t_ready = 0;
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(cam->start(1, 0, &t_start), CameraStatus::kOk);
    ASSERT_EQ(cam->wait_frame(img, &t_ready), CameraStatus::kOk);
    EXPECT_EQ(img.at<std::uint8_t>(0, 0), 10 * (i + 1));
    EXPECT_EQ(img.at<std::uint8_t>(10, 2), 200);  // full-frame (row 100, col 7)
  }
  ASSERT_EQ(cam->start(1, 0, &t_start), CameraStatus::kOk);
  EXPECT_EQ(cam->wait_frame(img, &t_ready),
            CameraStatus::kError);  // no loop: the folder is used up
}

// Frames dumped as frame1.png .. frame12.png play in that order (natural
// order: digit runs compare as numbers), not frame1, frame10, frame11, ...
TEST(ReplayCamera, PlaysFilesInNaturalOrder) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "replay_natural";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  // Written shuffled; the grey level tells each file's place: "b" sorts after
  // every "a<n>", "a007" equals 7 (with zeros, after "a7").
  const std::vector<std::pair<std::string, int>> files = {
      {"a10", 6}, {"a2", 2}, {"b1", 8}, {"a1", 1}, {"a007", 5}, {"a7", 4}, {"a3x", 3}, {"a12", 7}};
  for (const auto& [name, place] : files) {
    cv::imwrite((dir / (name + ".png")).string(), cv::Mat(256, 512, CV_8UC1, cv::Scalar(place)));
  }
  DaemonConfig cfg = config_from_yaml(
      "network: {port: 0}\ncamera: {backend: replay, replay: {folder: " + dir.string() +
      ", pace: virtual, loop: false}}\n");
  auto cam = make_replay_camera(cfg.sensor, cfg.replay);
  cv::Mat img(256, 512, CV_8UC1);
  Nanos t_start = 0, t_ready = 0;
  for (int place = 1; place <= static_cast<int>(files.size()); ++place) {
    ASSERT_EQ(cam->start(1, 0, &t_start), CameraStatus::kOk);
    ASSERT_EQ(cam->wait_frame(img, &t_ready), CameraStatus::kOk);
    EXPECT_EQ(img.at<std::uint8_t>(0, 0), place);
  }
}

TEST(ReplayCamera, RefusesAnImageOfTheWrongSizeNamingIt) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "replay_bad";
  std::filesystem::create_directories(dir);
  cv::imwrite((dir / "a.png").string(), cv::Mat(100, 100, CV_8UC1, cv::Scalar(0)));
  ReplayCameraOptions o;
  o.folder = dir;
  o.initial.roi = Roi{0, 0, 512, 256};
  SensorModel s = load_sensor_model(sensor_yaml_path());
  try {
    make_replay_camera(s, o);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("a.png: 100 x 100 px"), std::string::npos) << e.what();
  }
}

TEST(SpscQueue, FifoBoundedAndSafeAcrossThreads) {
  SpscQueue<int, 4> q;
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(q.try_push(i));
  EXPECT_FALSE(q.try_push(99));  // full: the caller counts the drop
  int v = -1;
  EXPECT_TRUE(q.try_pop(&v));
  EXPECT_EQ(v, 0);

  SpscQueue<std::uint64_t, 64> big;
  Doorbell bell;
  constexpr std::uint64_t kItems = 200'000;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kItems;) {
      if (big.try_push(i)) {
        ++i;
        bell.ring();
      }
    }
  });
  std::uint64_t expect = 0;
  while (expect < kItems) {
    const std::uint32_t seen = bell.armed();
    std::uint64_t x = 0;
    if (big.try_pop(&x)) {
      ASSERT_EQ(x, expect);
      ++expect;
      continue;
    }
    bell.wait(seen);
  }
  producer.join();
  EXPECT_TRUE(big.empty());
}

}  // namespace
}  // namespace seamtrack::firmware::test
