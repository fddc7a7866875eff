// The aravis backend against Aravis's own fake cameras: the in-process Fake
// interface camera "Fake_1", and a GigE Vision fake camera served on
// loopback (arv_gv_fake_camera_new), so the GVCP/GVSP path itself runs. The
// fake cameras' fill pattern is the renderer, so the real pipeline measures
// a real stripe; ROI changes go through stop / new buffers / start.
#include <arv.h>
#include <gtest/gtest.h>

#include <cmath>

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

}  // namespace
}  // namespace seamtrack::firmware::test
