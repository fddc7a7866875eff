// The aravis backend against Aravis's own fake cameras: the in-process Fake
// interface camera "Fake_1", and a GigE Vision fake camera served on
// loopback (arv_gv_fake_camera_new), so the GVCP/GVSP path itself runs. The
// fake cameras' fill pattern is the renderer, so the real pipeline measures
// a real stripe; ROI changes go through stop / new buffers / start. The
// GigE Vision fake camera is also stopped and started again while the
// daemon runs (the camera that disappears and comes back).
#include <arv.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "seamtrack/firmware/aravis_camera.hpp"
#include "seamtrack/firmware/daemon.hpp"
#include "test_support.hpp"

namespace seamtrack::firmware::test {
namespace {

// The default sim scenario puts the seam at p_S = 0; the fake camera's
// frames are rendered statically, so the pipeline must find it there.
constexpr double kSeamToleranceMm = 0.05;
constexpr int kTriggers = 30;

void run_and_check(Daemon& d, const Roi& expect_roi, int n, std::uint32_t seq0) {
  Client robot(kLoopback, d.local_address().ip == 0 ? kLoopback : d.local_address().ip,
               d.local_address().port);
  for (int k = 0; k < n; ++k) {
    const std::uint32_t seq = seq0 + static_cast<std::uint32_t>(k);
    ASSERT_TRUE(robot.trigger(seq, k));
    net::Header h;
    const auto r = robot.receive<net::Result>(&h);
    ASSERT_TRUE(r) << "trigger " << k;
    EXPECT_EQ(h.seq, seq);
    // A frame arrived, held the rendered stripe (the fake camera's fill
    // pattern is the renderer) and the pipeline measured the seam.
    ASSERT_EQ(r->status, static_cast<std::uint8_t>(net::ResultStatus::kOk))
        << "trigger " << k << " status "
        << net::to_string(static_cast<net::ResultStatus>(r->status));
    EXPECT_GT(r->frame, 0u);
    EXPECT_EQ((Roi{r->roi_x, r->roi_y, r->roi_width, r->roi_height}), expect_roi);
    EXPECT_NEAR(r->p_S_mm[1], 0.0, kSeamToleranceMm) << "trigger " << k;
    EXPECT_NEAR(r->p_S_mm[2], 0.0, kSeamToleranceMm) << "trigger " << k;
  }
}

void change_roi(Daemon& d, const Roi& roi) {
  Client robot(kLoopback, kLoopback, d.local_address().port);
  net::Config c;
  c.mask = net::kConfigRoi;
  c.roi_x = static_cast<std::uint16_t>(roi.x);
  c.roi_y = static_cast<std::uint16_t>(roi.y);
  c.roi_width = static_cast<std::uint16_t>(roi.width);
  c.roi_height = static_cast<std::uint16_t>(roi.height);
  ASSERT_TRUE(robot.send(1u, c));
  const auto ack = robot.receive<net::ConfigAck>();
  ASSERT_TRUE(ack);
  ASSERT_EQ(ack->status, static_cast<std::uint8_t>(net::ConfigStatus::kApplied))
      << net::get_text(ack->reason);
}

std::string aravis_yaml(const std::string& device, bool fake_interface) {
  return "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1]}\n"
         "realtime: {policy: off}\n"
         "camera:\n"
         "  backend: aravis\n"
         "  roi: {x: 0, y: 96, width: 512, height: 64}\n"
         "  exposure_us: 100\n"
         "  aravis: {device: '" +
         device + "', enable_fake_interface: " + (fake_interface ? "true" : "false") +
         ", fake_trigger_frequency_hz: 1000, frame_timeout_ms: 2000}\n";
}

TEST(AravisFake, FakeInterfaceCameraServesTriggersAndChangesRoi) {
  const DaemonConfig cfg = config_from_yaml(aravis_yaml("Fake_1", true));
  Daemon d(cfg);
  d.start();
  run_and_check(d, Roi{0, 96, 512, 64}, kTriggers, 0xFFFFFFF0u);
  change_roi(d, Roi{0, 112, 512, 32});
  run_and_check(d, Roi{0, 112, 512, 32}, kTriggers, 100);
  d.stop();
  EXPECT_EQ(counter(d.counters(), net::Counter::kResultsTx), 2u * kTriggers);
  EXPECT_EQ(counter(d.counters(), net::Counter::kResultsError), 0u);
}

TEST(AravisFake, GigEVisionFakeCameraOverLoopback) {
  ArvGvFakeCamera* gv = arv_gv_fake_camera_new("127.0.0.1", "GV01");
  ASSERT_NE(gv, nullptr);
  if (!arv_gv_fake_camera_is_running(gv)) {
    g_object_unref(gv);
    GTEST_SKIP() << "the GigE Vision fake camera could not listen on 127.0.0.1:3956; skipped";
  }
  ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(gv);
  arv_fake_camera_set_trigger_frequency(fake, 1000.0);
  DaemonConfig cfg = config_from_yaml(aravis_yaml("127.0.0.1", false));
  auto fill = install_render_fill(fake, cfg.sensor, cfg.sim.scenario);
  {
    Daemon d(cfg);
    d.start();
    run_and_check(d, Roi{0, 96, 512, 64}, kTriggers, 1);
    change_roi(d, Roi{0, 112, 512, 32});
    run_and_check(d, Roi{0, 112, 512, 32}, kTriggers, 100);
    d.stop();
  }
  g_object_unref(gv);
}

// One trigger and its RESULT (the robot waits for each before the next, so
// the camera is never busy): the status, or nullopt when no RESULT with this
// seq came within the reply timeout.
std::optional<net::ResultStatus> trigger_once(Client& robot, std::uint32_t seq) {
  if (!robot.trigger(seq, static_cast<std::int64_t>(seq))) return std::nullopt;
  net::Header h;
  const auto r = robot.receive<net::Result>(&h);
  if (!r || h.seq != seq) return std::nullopt;
  return static_cast<net::ResultStatus>(r->status);
}

bool is_camera_failure(net::ResultStatus s) {
  return s == net::ResultStatus::kCameraError || s == net::ResultStatus::kCameraTimeout;
}

// The GigE Vision fake camera stopped and started again on the same
// address while triggers keep coming (one every kTriggerSpacing after the
// previous RESULT). Each trigger gets exactly one RESULT: ok while the
// camera is there, camera_error / camera_timeout while it is gone; after
// its return the daemon reopens it by itself and frames come again. Two
// outages: a long one (longer than Aravis's 2.5 s of retries for the
// command that met the camera's departure) and a short one (the camera is
// back while that command is still waiting).
TEST(AravisFake, GigEVisionCameraThatDisappearsAndComesBackIsReopened) {
  constexpr auto kTriggerSpacing = std::chrono::milliseconds(5);
  // The target is 1 s from the camera's return to frames again;
  // the assertion leaves 3x that for a loaded machine (the figure printed
  // below is the measurement, not this bound).
  constexpr double kRecoveryBoundS = 3.0;
  const double kOutagesS[] = {3.0, 0.6};
  constexpr int kTriggersBetween = 20;

  ArvGvFakeCamera* gv = arv_gv_fake_camera_new("127.0.0.1", "GV01");
  ASSERT_NE(gv, nullptr);
  if (!arv_gv_fake_camera_is_running(gv)) {
    g_object_unref(gv);
    GTEST_SKIP() << "the GigE Vision fake camera could not listen on 127.0.0.1:3956; skipped";
  }
  std::string yaml = aravis_yaml("127.0.0.1", false);
  const auto at = yaml.find("frame_timeout_ms: 2000");
  ASSERT_NE(at, std::string::npos);
  yaml.replace(at, std::string("frame_timeout_ms: 2000").size(), "frame_timeout_ms: 500");
  DaemonConfig cfg = config_from_yaml(yaml);
  auto serve = [&](ArvGvFakeCamera* cam) {
    arv_fake_camera_set_trigger_frequency(arv_gv_fake_camera_get_fake_camera(cam), 1000.0);
    return install_render_fill(arv_gv_fake_camera_get_fake_camera(cam), cfg.sensor,
                               cfg.sim.scenario);
  };
  auto fill = serve(gv);
  auto camera = make_aravis_camera(cfg);
  const Camera* cam = camera.get();
  Daemon d(cfg, std::move(camera));
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);

  std::uint32_t seq = 1;
  std::uint64_t sent = 0, failures = 0, oks = 0, unanswered = 0, others = 0;
  auto one = [&]() -> std::optional<net::ResultStatus> {
    const auto st = trigger_once(robot, seq++);
    ++sent;
    if (!st) {
      ADD_FAILURE() << "trigger seq " << seq - 1 << " got no RESULT";
      ++unanswered;
    } else if (*st == net::ResultStatus::kOk) {
      ++oks;
    } else if (is_camera_failure(*st)) {
      ++failures;
    } else {
      ++others;
    }
    std::this_thread::sleep_for(kTriggerSpacing);
    return st;
  };
  // The fake camera's first frame builds its renderer (a few hundred ms on
  // a loaded machine, up to the frame timeout): the first RESULTs may be
  // camera_timeout until a frame comes.
  for (int k = 0; one() != net::ResultStatus::kOk; ++k) {
    ASSERT_LT(k, 1000) << "no frame from the fake camera at the start";
  }
  for (int k = 0; k < kTriggersBetween; ++k) {
    ASSERT_EQ(one(), net::ResultStatus::kOk) << "trigger " << k << " before any outage";
  }
  using Clock = std::chrono::steady_clock;
  int outage_index = 0;
  for (const double outage_s : kOutagesS) {
    g_object_unref(gv);  // the camera is gone (its threads and sockets stopped)
    gv = nullptr;
    const auto gone_at = Clock::now();
    std::uint64_t during = 0;
    while (std::chrono::duration<double>(Clock::now() - gone_at).count() < outage_s) {
      const auto st = one();
      ++during;
      ASSERT_TRUE(st) << "a trigger while the camera is gone got no RESULT";
      EXPECT_TRUE(is_camera_failure(*st)) << "while the camera is gone: " << net::to_string(*st);
    }
    gv = arv_gv_fake_camera_new("127.0.0.1", "GV01");
    ASSERT_TRUE(gv != nullptr && arv_gv_fake_camera_is_running(gv))
        << "the fake camera did not come back on 127.0.0.1:3956";
    fill = serve(gv);
    const auto back_at = Clock::now();
    std::uint64_t until_ok = 0;
    double recovery_s = 0.0;
    for (;;) {
      const auto st = one();
      ASSERT_TRUE(st) << "a trigger after the camera's return got no RESULT";
      if (*st == net::ResultStatus::kOk) {
        recovery_s = std::chrono::duration<double>(Clock::now() - back_at).count();
        break;
      }
      EXPECT_TRUE(is_camera_failure(*st)) << "before the reopen: " << net::to_string(*st);
      ++until_ok;
      ASSERT_LT(std::chrono::duration<double>(Clock::now() - back_at).count(), kRecoveryBoundS)
          << "no frame " << kRecoveryBoundS << " s after the camera's return";
    }
    // Frames again, and they stay: the rendered seam where the scenario puts it.
    run_and_check(d, Roi{0, 96, 512, 64}, kTriggersBetween, 1000u + 100u * outage_index);
    sent += kTriggersBetween;
    oks += kTriggersBetween;
    std::printf(
        "[ recovery ] outage %.1f s: %llu triggers answered camera_error/timeout while "
        "gone, %llu after the return; first ok RESULT %.0f ms after the return\n",
        outage_s, static_cast<unsigned long long>(during),
        static_cast<unsigned long long>(until_ok), recovery_s * 1e3);
    ++outage_index;
  }
  // Nothing more arrives: no trigger got a second RESULT.
  EXPECT_TRUE(robot.silent(100 * kNanosPerMilli));
  AravisStats stats;
  ASSERT_TRUE(aravis_stats(*cam, &stats));
  d.stop();
  EXPECT_EQ(unanswered, 0u);
  EXPECT_EQ(others, 0u);
  const auto& c = d.counters();
  EXPECT_EQ(counter(c, net::Counter::kTriggersRx), sent);
  EXPECT_EQ(counter(c, net::Counter::kResultsTx), sent);
  EXPECT_EQ(counter(c, net::Counter::kResultsOk), oks);
  EXPECT_EQ(counter(c, net::Counter::kCameraErrors) + counter(c, net::Counter::kCameraTimeouts),
            failures);
  EXPECT_EQ(counter(c, net::Counter::kResultsBusy), 0u);
  // At least one loss per outage (a frame lost right after a reopen would be
  // another), each one reopened.
  EXPECT_GE(stats.losses, std::size(kOutagesS));
  EXPECT_EQ(stats.reopens, stats.losses);
  g_object_unref(gv);
}

}  // namespace
}  // namespace seamtrack::firmware::test
