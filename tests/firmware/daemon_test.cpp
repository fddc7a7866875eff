// seamtrackd over loopback, in-process: every valid trigger answered once,
// seq and t_send echoed, timestamps monotonic, the seam measured at its own
// column's time, CONFIG applied at the acknowledged frame, bad input counted.
#include "seamtrack/firmware/daemon.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <numbers>
#include <thread>

#include "seamtrack/firmware/sim_camera.hpp"
#include "test_support.hpp"

namespace seamtrack::firmware::test {
namespace {

using net::Counter;
using net::ResultStatus;

// Robot clock = sensor clock + this (they must never be mixed).
constexpr Nanos kRobotClockOffsetNs = 3'600 * kNanosPerSecond + 123'456;
constexpr Nanos kRobotCycleNs = 4 * kNanosPerMilli;  // 250 Hz
// Weave of the simulated sensor across the seam: fast enough that a timing
// error of a quarter of the readout shows in p_S (peak speed 2 pi A / P =
// 251 mm/s, i.e. 0.22 mm per 0.875 ms).
constexpr double kWeaveAmplitudeMm = 2.0;
constexpr double kWeavePeriodS = 0.05;
// What the pipeline achieves on the clean simulated butt joint under this
// motion (vision's own accuracy plus the rolling-readout skew around the
// seam): measured worst case about 0.02 mm; a seam time off by 0.25 ms
// would give up to 0.06 mm.
constexpr double kSeamYToleranceMm = 0.05;
constexpr double kMinOkFraction = 0.99;

// The sim camera's scene: the weaving sensor below, rendered anew for every
// frame (each column at its own pose), or one still image rendered once per
// ROI and copied into every frame, for the tests that check the trigger
// path, not the measurement's timing (a render is most of a frame's cost:
// about 0.15 s for 512 columns in the ASan build).
enum class Scene { kWeaving, kStill };

// Tracking off: this weave moves the seam up to 1.0 mm per 4 ms frame,
// as far as the default search window reaches (vision.tracking; the
// Tracking tests below cover it).
std::string virtual_sim_yaml(int roi_y, int roi_h, Scene scene) {
  const std::string scene_yaml =
      scene == Scene::kStill
          ? std::string("    static_content: true\n")
          : "    motion: {weave_amplitude_mm: " + std::to_string(kWeaveAmplitudeMm) +
                ", weave_period_s: " + std::to_string(kWeavePeriodS) + "}\n";
  return "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1], "
         "receive_buffer_bytes: 4194304}\n"
         "realtime: {policy: off}\n"
         "vision: {tracking: {half_width_mm: 0}}\n"
         "camera:\n"
         "  backend: sim\n"
         "  roi: {x: 0, y: " +
         std::to_string(roi_y) + ", width: 512, height: " + std::to_string(roi_h) +
         "}\n"
         "  exposure_us: 100\n"
         "  sim:\n"
         "    pace: virtual\n"
         "    start_latency_us: 30\n"
         "    start_jitter_us: 10\n" +
         scene_yaml;
}

// y_S of the seam at sensor time t: the sensor weaves by +d, the seam moves by -d.
double expected_seam_y(const DaemonConfig& c, double t_ns) {
  const Transform T_B_S = sim_T_B_S(c.sim, t_ns);
  return -T_B_S.translation().y();
}

TEST(Daemon, TenThousandTriggersAt250HzVirtualTimeWithRoiChangeHalfWay) {
  // Given a daemon with the virtual-time sim camera, ROI 512 x 64,
  const DaemonConfig cfg = config_from_yaml(virtual_sim_yaml(96, 64, Scene::kWeaving));
  // Kernel receive stamps where the platform has them (not under qemu-user:
  // there every trigger must say that its stamp is the user-space clock's).
  const net::TimestampSource kExpectedStamp = kernel_rx_stamps_on_loopback()
                                                  ? net::TimestampSource::kKernelSoftware
                                                  : net::TimestampSource::kUser;
  Daemon d(cfg);
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);
  // The 10,000 triggers in the shipping build; 1,000 under
  // AddressSanitizer. The sanitizer run is there for memory errors on the same
  // path (the ROI change and the seq wrap come at the same fractions of the
  // count), not for the count: at -O1 all 10,000 took 118 s of the CI's
  // 152 s sanitized test pass on a 2-core machine, at -O0 they
  // outlast the 600 s limit.
#if defined(__SANITIZE_ADDRESS__)
  constexpr int kTriggers = 1'000;
#else
  constexpr int kTriggers = 10'000;
#endif
  constexpr int kConfigAt = kTriggers / 2;
  // Seq starts near the wrap and crosses it 40 % of the way through.
  constexpr std::uint32_t kSeqNearWrap =
      0xFFFFFFFFu - static_cast<std::uint32_t>(kTriggers * 2 / 5);
  const Roi kNewRoi{0, 112, 512, 32};
  std::uint64_t ack_first_frame = 0;
  std::uint64_t prev_frame = 0;
  Nanos prev_t_rx = 0, prev_t_tx = 0;
  int ok = 0, old_roi = 0, new_roi = 0;
  double worst_y_err = 0.0;
  for (int k = 0; k < kTriggers; ++k) {
    if (k == kConfigAt) {
      // When a CONFIG changes the ROI half way,
      net::Config c;
      c.mask = net::kConfigRoi;
      c.roi_x = static_cast<std::uint16_t>(kNewRoi.x);
      c.roi_y = static_cast<std::uint16_t>(kNewRoi.y);
      c.roi_width = static_cast<std::uint16_t>(kNewRoi.width);
      c.roi_height = static_cast<std::uint16_t>(kNewRoi.height);
      ASSERT_TRUE(robot.send(777u, c));
      net::Header h;
      const auto ack = robot.receive<net::ConfigAck>(&h);
      ASSERT_TRUE(ack);
      EXPECT_EQ(h.seq, 777u);
      ASSERT_EQ(ack->status, static_cast<std::uint8_t>(net::ConfigStatus::kApplied))
          << net::get_text(ack->reason);
      ack_first_frame = ack->first_frame;
      EXPECT_EQ(ack_first_frame, prev_frame + 1);
    }
    const std::uint32_t seq = kSeqNearWrap + static_cast<std::uint32_t>(k);
    const std::int64_t t_send = kRobotClockOffsetNs + static_cast<std::int64_t>(k) * kRobotCycleNs;
    ASSERT_TRUE(robot.trigger(seq, t_send));
    net::Header h;
    const auto r = robot.receive<net::Result>(&h);
    ASSERT_TRUE(r) << "no result for trigger " << k;
    // Then every trigger is answered once, in order, with its seq and t_send,
    ASSERT_EQ(h.seq, seq);
    EXPECT_EQ(r->t_send_ns, t_send);
    EXPECT_EQ(r->frame, prev_frame + 1);
    EXPECT_GT(r->t_rx_ns, prev_t_rx);
    EXPECT_GT(r->t_tx_ns, prev_t_tx);
    EXPECT_GE(r->t_tx_ns, r->t_rx_ns);
    EXPECT_EQ(r->timestamp_source, static_cast<std::uint8_t>(kExpectedStamp));
    prev_frame = r->frame;
    prev_t_rx = r->t_rx_ns;
    prev_t_tx = r->t_tx_ns;
    // the ROI changes exactly at the acknowledged frame,
    const Roi roi{r->roi_x, r->roi_y, r->roi_width, r->roi_height};
    if (ack_first_frame != 0 && r->frame >= ack_first_frame) {
      EXPECT_EQ(roi, kNewRoi) << "frame " << r->frame;
      ++new_roi;
    } else {
      EXPECT_EQ(roi, (Roi{0, 96, 512, 64})) << "frame " << r->frame;
      ++old_roi;
    }
    // and the measurement is where the seam was at t_seam (its own column).
    if (r->status == static_cast<std::uint8_t>(ResultStatus::kOk)) {
      ++ok;
      EXPECT_GE(r->start_offset_ns,
                30 * kNanosPerMicro + 50 * kNanosPerMicro);  // latency + exposure / 2
      const double t_seam = static_cast<double>(r->t_rx_ns + r->seam_offset_ns);
      const double err = std::abs(r->p_S_mm[1] - expected_seam_y(cfg, t_seam));
      worst_y_err = std::max(worst_y_err, err);
      EXPECT_LT(err, kSeamYToleranceMm) << "trigger " << k << " column " << r->column_px;
      const double col_ns = cfg.sensor.readout.column_offset_ns(r->column_px - roi.x, roi);
      EXPECT_NEAR(static_cast<double>(r->seam_offset_ns - r->start_offset_ns), col_ns, 1.0);
    }
  }
  d.stop();
  EXPECT_GE(ok, static_cast<int>(kMinOkFraction * kTriggers));
  EXPECT_EQ(old_roi, kConfigAt);
  EXPECT_EQ(new_roi, kTriggers - kConfigAt);
  const CounterArray c = d.counters();
  EXPECT_EQ(counter(c, Counter::kTriggersRx), static_cast<std::uint64_t>(kTriggers));
  EXPECT_EQ(counter(c, Counter::kResultsTx), static_cast<std::uint64_t>(kTriggers));
  EXPECT_EQ(counter(c, Counter::kResultsBusy), 0u);
  EXPECT_EQ(counter(c, Counter::kSeqGaps), 0u);
  EXPECT_EQ(counter(c, Counter::kSeqStale), 0u);
  EXPECT_EQ(counter(c, Counter::kConfigRx), 1u);
  RecordProperty("worst_seam_y_error_um", std::to_string(worst_y_err * 1000.0));
  std::printf("worst |p_S.y - truth(t_seam)| = %.4f mm over %d ok frames\n", worst_y_err, ok);
}

// Bad datagrams of every kind between valid triggers; a flood from a source
// that is not on the allowlist. Every counter must match what was sent.
TEST(Daemon, BadInputIsCountedAndNeverDelaysAValidTrigger) {
  const DaemonConfig cfg = config_from_yaml(virtual_sim_yaml(112, 32, Scene::kStill));
  Daemon d(cfg);
  d.start();
  const std::uint16_t port = d.local_address().port;
  Client robot(kLoopback, kLoopback, port);
  Client foreign(kForeign, kLoopback, port);
  constexpr int kRounds = 200;
  constexpr int kFloodPerRound = 10;
  std::uint64_t rng = 12345;
  int answered = 0;
  for (int k = 0; k < kRounds; ++k) {
    net::Trigger t;
    t.t_send_ns = kRobotClockOffsetNs + k;
    std::vector<std::uint8_t> good(net::kMaxDatagramSize);
    good.resize(net::encode(static_cast<std::uint32_t>(k), t, good));
    // truncated
    ASSERT_TRUE(robot.send_bytes(std::vector<std::uint8_t>(good.begin(), good.begin() + 20)));
    // oversized
    std::vector<std::uint8_t> big = good;
    big.resize(net::kMaxDatagramSize + 1, 0);
    ASSERT_TRUE(robot.send_bytes(big));
    // wrong magic
    std::vector<std::uint8_t> b = good;
    b[1] = 'X';
    ASSERT_TRUE(robot.send_bytes(b));
    // wrong major: refused, and told so at once with the sensor's version
    b = good;
    b[4] = 2;
    ASSERT_TRUE(robot.send_bytes(b));
    {
      net::Header vh;
      const auto v = robot.receive<net::VersionRefused>(&vh);
      ASSERT_TRUE(v) << "round " << k << ": no VERSION_REFUSED for a major-2 datagram";
      EXPECT_EQ(vh.seq, static_cast<std::uint32_t>(k));
      EXPECT_EQ(vh.version_major, net::kVersionMajor);
      EXPECT_EQ(v->received_major, 2);
      EXPECT_EQ(v->received_type, static_cast<std::uint8_t>(net::MsgType::kTrigger));
      EXPECT_EQ(v->sensor_major, net::kVersionMajor);
    }
    // unknown type
    b = good;
    b[6] = 42;
    ASSERT_TRUE(robot.send_bytes(b));
    // random bytes of at least a header's length (never starting with the magic)
    std::vector<std::uint8_t> junk(static_cast<std::size_t>(net::kHeaderSize + k % 100));
    for (auto& x : junk) {
      rng = rng * 6364136223846793005ull + 1442695040888963407ull;
      x = static_cast<std::uint8_t>(rng >> 56);
    }
    junk[0] = 0x00;
    ASSERT_TRUE(robot.send_bytes(junk));
    // a RESULT sent to the sensor
    ASSERT_TRUE(robot.send(1u, net::Result{}));
    // a flood of well-formed triggers from a foreign source
    for (int f = 0; f < kFloodPerRound; ++f) ASSERT_TRUE(foreign.send_bytes(good));
    // and the valid trigger
    ASSERT_TRUE(robot.send_bytes(good));
    net::Header h;
    const auto r = robot.receive<net::Result>(&h);
    ASSERT_TRUE(r) << "round " << k;
    EXPECT_EQ(h.seq, static_cast<std::uint32_t>(k));
    EXPECT_EQ(r->t_send_ns, t.t_send_ns);
    EXPECT_EQ(r->status, static_cast<std::uint8_t>(ResultStatus::kOk))
        << "round " << k << ": " << net::to_string(static_cast<ResultStatus>(r->status));
    ++answered;
  }
  // The foreign source got no answer at all.
  EXPECT_TRUE(foreign.silent(200 * kNanosPerMilli));
  // HELLO and STATUS still work, and STATUS reports the same counters.
  ASSERT_TRUE(robot.send(9u, net::Hello{}));
  const auto caps = robot.receive<net::Capabilities>();
  ASSERT_TRUE(caps);
  EXPECT_EQ(caps->image_width, 512);
  EXPECT_EQ(net::get_text(caps->sensor_id), "seamtrack");
  ASSERT_TRUE(robot.send(10u, net::StatusRequest{}));
  const auto st = robot.receive<net::StatusReply>();
  ASSERT_TRUE(st);
  d.stop();
  const CounterArray c = d.counters();
  const auto R = static_cast<std::uint64_t>(kRounds);
  EXPECT_EQ(answered, kRounds);
  EXPECT_EQ(counter(c, Counter::kDropTruncated), R);
  EXPECT_EQ(counter(c, Counter::kDropOversized), R);
  EXPECT_EQ(counter(c, Counter::kDropBadMagic), 2 * R);  // wrong magic + random bytes
  EXPECT_EQ(counter(c, Counter::kDropBadMajor), R);
  EXPECT_EQ(counter(c, Counter::kDropUnknownType), R);
  EXPECT_EQ(counter(c, Counter::kDropWrongDirection), R);
  EXPECT_EQ(counter(c, Counter::kDropNotAllowed), R * kFloodPerRound);
  EXPECT_EQ(counter(c, Counter::kTriggersRx), R);
  EXPECT_EQ(counter(c, Counter::kResultsTx), R);
  EXPECT_EQ(counter(c, Counter::kDatagramsRx), R * (8 + kFloodPerRound) + 2);
  EXPECT_EQ(counter(c, Counter::kHelloRx), 1u);
  EXPECT_EQ(counter(c, Counter::kStatusRx), 1u);
  EXPECT_EQ(st->counters[static_cast<std::size_t>(Counter::kDropNotAllowed)], R * kFloodPerRound);
  EXPECT_EQ(st->counters[static_cast<std::size_t>(Counter::kTriggersRx)], R);
  EXPECT_EQ(st->latency_window, static_cast<std::uint32_t>(kRounds));
}

TEST(Daemon, TriggerWhileBusyIsAnsweredBusyAtOnce) {
  // Real-time pacing, a camera that takes 300 ms to start and then 3.5 ms
  // to read the full frame: trigger 2 arrives while trigger 1 is in flight
  // even when this machine is loaded (a shorter window made it flaky).
  constexpr Nanos kStartLatencyNs = 300 * kNanosPerMilli;
  DaemonConfig cfg = config_from_yaml(
      "network: {bind_address: 127.0.0.1, port: 0}\n"
      "realtime: {policy: off}\n"
      "camera: {backend: sim, sim: {pace: real, start_latency_us: 300000, start_jitter_us: 0}}\n");
  Daemon d(cfg);
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);
  ASSERT_TRUE(robot.trigger(1, 100));
  ASSERT_TRUE(robot.trigger(2, 200));
  net::Header h;
  const auto first = robot.receive<net::Result>(&h);
  ASSERT_TRUE(first);
  // The BUSY answer to trigger 2 comes before the result of trigger 1.
  EXPECT_EQ(h.seq, 2u);
  EXPECT_EQ(first->status, static_cast<std::uint8_t>(ResultStatus::kBusy));
  EXPECT_EQ(first->frame, 0u);
  EXPECT_EQ(first->missed_triggers, 1u);
  EXPECT_LT(first->t_tx_ns - first->t_rx_ns, kStartLatencyNs);
  const auto second = robot.receive<net::Result>(&h);
  ASSERT_TRUE(second);
  EXPECT_EQ(h.seq, 1u);
  EXPECT_EQ(second->frame, 1u);
  EXPECT_GE(second->t_tx_ns - second->t_rx_ns,
            kStartLatencyNs + cfg.sensor.readout.readout_ns(cfg.camera.roi));
  d.stop();
  EXPECT_EQ(counter(d.counters(), Counter::kResultsBusy), 1u);
}

TEST(Daemon, SeqGapsAndStaleSeqsAreCountedAndStillAnswered) {
  Daemon d(config_from_yaml(virtual_sim_yaml(112, 32, Scene::kStill)));
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);
  for (std::uint32_t seq :
       {0xFFFFFFFEu, 0xFFFFFFFFu, 3u /* 3 missing: 0, 1, 2 */, 2u /* stale */, 4u}) {
    ASSERT_TRUE(robot.trigger(seq, 1));
    net::Header h;
    ASSERT_TRUE(robot.receive<net::Result>(&h));
    EXPECT_EQ(h.seq, seq);
  }
  d.stop();
  EXPECT_EQ(counter(d.counters(), Counter::kSeqGaps), 3u);
  EXPECT_EQ(counter(d.counters(), Counter::kSeqStale), 1u);
  EXPECT_EQ(counter(d.counters(), Counter::kResultsTx), 5u);
}

TEST(Daemon, BadConfigIsRefusedWithTheReasonAndChangesNothing) {
  Daemon d(config_from_yaml(virtual_sim_yaml(112, 32, Scene::kStill)));
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);
  auto ack_for = [&](const net::Config& c) {
    EXPECT_TRUE(robot.send(5u, c));
    return robot.receive<net::ConfigAck>();
  };
  net::Config c;
  c.mask = net::kConfigRoi;
  c.roi_x = 100;
  c.roi_width = 500;
  c.roi_height = 32;
  auto a = ack_for(c);
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status, static_cast<std::uint8_t>(net::ConfigStatus::kBadRoi));
  EXPECT_NE(net::get_text(a->reason).find("600 > image width 512"), std::string_view::npos)
      << net::get_text(a->reason);
  EXPECT_EQ(a->first_frame, 0u);
  c = net::Config{};
  a = ack_for(c);
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status, static_cast<std::uint8_t>(net::ConfigStatus::kEmpty));
  c.mask = 0x100;
  a = ack_for(c);
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status, static_cast<std::uint8_t>(net::ConfigStatus::kUnsupported));
  c.mask = net::kConfigJoint;
  c.joint = 9;
  a = ack_for(c);
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status, static_cast<std::uint8_t>(net::ConfigStatus::kBadJoint));
  // The ROI is unchanged.
  ASSERT_TRUE(robot.trigger(1, 1));
  const auto r = robot.receive<net::Result>();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->roi_y, 112);
  EXPECT_EQ(r->roi_height, 32);
  d.stop();
  EXPECT_EQ(counter(d.counters(), Counter::kConfigRefused), 4u);
}

TEST(Daemon, PresetAppliesToItsFrameAndUnknownPresetIsAnswered) {
  DaemonConfig cfg =
      config_from_yaml(virtual_sim_yaml(112, 32, Scene::kStill) +
                       "presets:\n  - {id: 3, roi: {x: 0, y: 64, width: 512, height: 128}}\n");
  Daemon d(cfg);
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);
  ASSERT_TRUE(robot.trigger(1, 1, 3));
  auto r = robot.receive<net::Result>();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->preset_id, 3);
  EXPECT_EQ(r->roi_height, 128);
  EXPECT_EQ(r->status, static_cast<std::uint8_t>(ResultStatus::kOk));
  ASSERT_TRUE(robot.trigger(2, 1, 4));
  r = robot.receive<net::Result>();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, static_cast<std::uint8_t>(ResultStatus::kBadPreset));
  d.stop();
}

// CAPABILITIES tells the settings in force and the highest trigger rate they
// allow: the camera's modelled frame time (trigger latency + jitter +
// exposure + readout of the current ROI) until frames have been measured,
// then also the measured time the camera was held and the pipeline's time.
TEST(Daemon, CapabilitiesReportTheCurrentRoiExposureAndHighestRate) {
  DaemonConfig cfg = config_from_yaml(
      "network: {bind_address: 127.0.0.1, port: 0}\n"
      "realtime: {policy: off}\n"
      "camera:\n  backend: sim\n  roi: {x: 0, y: 96, width: 512, height: 64}\n"
      "  exposure_us: 100\n"
      "  sim: {pace: real, start_latency_us: 20, start_jitter_us: 5, static_content: true}\n");
  Daemon d(cfg);
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);
  const auto rate_of = [&](const Roi& roi, Nanos exposure_ns) {
    const Nanos frame = 25 * kNanosPerMicro + exposure_ns + cfg.sensor.readout.readout_ns(roi);
    return static_cast<std::uint32_t>(kNanosPerSecond / frame);
  };
  const auto hello = [&]() {
    EXPECT_TRUE(robot.send(1u, net::Hello{}));
    return robot.receive<net::Capabilities>();
  };
  // At start: the start ROI and exposure, the rate from the model alone.
  const Roi start_roi{0, 96, 512, 64};
  auto caps = hello();
  ASSERT_TRUE(caps);
  EXPECT_EQ(caps->roi_y, 96);
  EXPECT_EQ(caps->roi_height, 64);
  EXPECT_EQ(caps->exposure_ns, 100 * kNanosPerMicro);
  EXPECT_EQ(caps->max_trigger_rate_hz, rate_of(start_roi, 100 * kNanosPerMicro));
  // After a CONFIG: its ROI and exposure, and the rate they allow (the old
  // ROI's measured frames no longer count).
  ASSERT_TRUE(robot.trigger(1, 1));
  ASSERT_TRUE(robot.receive<net::Result>());
  net::Config c;
  c.mask = net::kConfigRoi | net::kConfigExposure;
  c.roi_y = 112;
  c.roi_width = 512;
  c.roi_height = 32;
  c.exposure_ns = 300 * kNanosPerMicro;
  ASSERT_TRUE(robot.send(2u, c));
  const auto ack = robot.receive<net::ConfigAck>();
  ASSERT_TRUE(ack);
  ASSERT_EQ(ack->status, static_cast<std::uint8_t>(net::ConfigStatus::kApplied));
  const Roi new_roi{0, 112, 512, 32};
  caps = hello();
  ASSERT_TRUE(caps);
  EXPECT_EQ(caps->roi_y, 112);
  EXPECT_EQ(caps->roi_height, 32);
  EXPECT_EQ(caps->exposure_ns, 300 * kNanosPerMicro);
  EXPECT_EQ(caps->max_trigger_rate_hz, rate_of(new_roi, 300 * kNanosPerMicro));
  EXPECT_GT(caps->max_trigger_rate_hz, rate_of(start_roi, 100 * kNanosPerMicro));
  d.stop();
}

// The locked and resident sizes at start travel in STATUS (counter slots 27,
// 28) and in the log line; locked memory is resident, so it is at most the
// resident size.
TEST(Daemon, StatusCarriesTheLockedAndResidentSizeAtStart) {
  std::string yaml = virtual_sim_yaml(112, 32, Scene::kStill);
  const std::string off = "realtime: {policy: off}";
  yaml.replace(yaml.find(off), off.size(), "realtime: {policy: warn, lock_memory: true}");
  Daemon d(config_from_yaml(yaml));
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);
  ASSERT_TRUE(robot.send(1u, net::StatusRequest{}));
  const auto st = robot.receive<net::StatusReply>();
  ASSERT_TRUE(st);
  const std::uint64_t locked = st->counters[static_cast<std::size_t>(Counter::kMemoryLockedKib)];
  const std::uint64_t resident =
      st->counters[static_cast<std::size_t>(Counter::kMemoryResidentKib)];
  EXPECT_GT(resident, 0u);
  EXPECT_LE(locked, resident);
  bool lock_refused = false;
  for (const std::string& w : d.warnings()) lock_refused |= w.find("mlock") != std::string::npos;
#if defined(__SANITIZE_ADDRESS__)
  // ASan's interceptors turn mlock and mlockall into no-ops that succeed:
  // nothing is locked, and nothing says so.
  lock_refused = true;
#endif
  if (!lock_refused) {  // without CAP_IPC_LOCK the daemon warns instead
    EXPECT_GT(locked, 0u);
  }
  EXPECT_NE(d.memory_report().find("locked"), std::string::npos);
  d.stop();
}

// A camera that holds every frame kHoldNs longer than the sim camera's model.
class SlowCamera final : public Camera {
 public:
  static constexpr Nanos kHoldNs = 5 * kNanosPerMilli;
  explicit SlowCamera(std::unique_ptr<Camera> inner) : inner_(std::move(inner)) {}
  const CameraInfo& info() const override { return inner_->info(); }
  const CameraSettings& settings() const override { return inner_->settings(); }
  std::string configure(const CameraSettings& s) override { return inner_->configure(s); }
  CameraStatus start(std::uint64_t frame, Nanos t_rx_ns, Nanos* t_start_ns) override {
    return inner_->start(frame, t_rx_ns, t_start_ns);
  }
  CameraStatus wait_frame(cv::Mat& image, Nanos* t_ready_ns) override {
    const timespec ts{0, static_cast<long>(kHoldNs)};
    nanosleep(&ts, nullptr);
    return inner_->wait_frame(image, t_ready_ns);
  }

 private:
  std::unique_ptr<Camera> inner_;
};

TEST(Daemon, CapabilitiesRateFollowsTheMeasuredTimeTheCameraIsHeld) {
  // The model alone allows 1,000 Hz at 512 x 64; a camera held 5 ms more per
  // frame allows at most 200 Hz once frames were measured.
  const DaemonConfig cfg = config_from_yaml(
      "network: {bind_address: 127.0.0.1, port: 0}\n"
      "realtime: {policy: off}\n"
      "camera:\n  backend: sim\n  roi: {x: 0, y: 96, width: 512, height: 64}\n"
      "  sim: {pace: real, static_content: true}\n");
  Daemon d(cfg, std::make_unique<SlowCamera>(make_camera(cfg)));
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);
  ASSERT_TRUE(robot.send(1u, net::Hello{}));
  auto caps = robot.receive<net::Capabilities>();
  ASSERT_TRUE(caps);
  EXPECT_EQ(caps->max_trigger_rate_hz, 1000u);
  for (std::uint32_t k = 0; k < 10; ++k) {
    ASSERT_TRUE(robot.trigger(10 + k, 1));
    ASSERT_TRUE(robot.receive<net::Result>());
  }
  ASSERT_TRUE(robot.send(2u, net::Hello{}));
  caps = robot.receive<net::Capabilities>();
  ASSERT_TRUE(caps);
  EXPECT_LE(caps->max_trigger_rate_hz,
            static_cast<std::uint32_t>(kNanosPerSecond / SlowCamera::kHoldNs));
  EXPECT_GT(caps->max_trigger_rate_hz, 0u);
  d.stop();
}

// Injected camera faults (camera.sim.faults): every affected trigger gets
// exactly one RESULT with the fault's status, the others are measured, the
// counters say which fault was seen how often, and a camera that was gone
// is used again at the first trigger after its return.
TEST(Daemon, CameraFaultsGiveOneResultEachAndTheCameraIsUsedAgainWhenBack) {
  // Frame k: missing if k % 7 == 0, 30 ms late (beyond the 20 ms timeout) if
  // k % 11 == 0, corrupt if k % 5 == 0, wrong size if k % 9 == 0 (the first
  // that applies); the camera gone from frame 60 on for 300 ms.
  constexpr Nanos kGoneForNs = 300 * kNanosPerMilli;
  // A robot answering within a cycle triggers again after 4 ms (real time:
  // the virtual camera's clock is the receive stamps).
  constexpr auto kCycle = std::chrono::milliseconds(4);
  // Recovery bound of the issue: the camera is used within 1 s of its return.
  constexpr Nanos kRecoveryNs = kNanosPerSecond;
  const DaemonConfig cfg = config_from_yaml(
      virtual_sim_yaml(112, 32, Scene::kStill) +
      "    faults: {missing_every: 7, late_every: 11, late_ms: 30, corrupt_every: 5, "
      "wrong_size_every: 9, gone_at_frame: 60, gone_for_ms: 300}\n");
  Daemon d(cfg);
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);
  std::uint64_t timeouts = 0, errors = 0, ok = 0, gone = 0;
  Nanos gone_since = -1, back_at = -1;
  constexpr std::uint32_t kTriggers = 200;
  for (std::uint32_t k = 0; k < kTriggers; ++k) {
    ASSERT_TRUE(robot.trigger(k, 1));
    net::Header h;
    const auto r = robot.receive<net::Result>(&h);
    ASSERT_TRUE(r) << "no result for trigger " << k;
    ASSERT_EQ(h.seq, k);
    const std::uint64_t f = r->frame;
    ASSERT_EQ(f, k + 1u);
    const auto status = static_cast<ResultStatus>(r->status);
    const bool in_gone = gone_since >= 0 && r->t_rx_ns < gone_since + kGoneForNs;
    if (f >= 60 && gone_since < 0) gone_since = r->t_rx_ns;
    const bool absent = f >= 60 && (gone_since == r->t_rx_ns || in_gone);
    if (absent) {
      EXPECT_EQ(status, ResultStatus::kCameraError) << "frame " << f;
      ++errors;
      ++gone;
    } else if (f % 7 == 0 || f % 11 == 0) {
      EXPECT_EQ(status, ResultStatus::kCameraTimeout) << "frame " << f;
      ++timeouts;
    } else if (f % 5 == 0 || f % 9 == 0) {
      EXPECT_EQ(status, ResultStatus::kCameraError) << "frame " << f;
      ++errors;
    } else {
      EXPECT_EQ(status, ResultStatus::kOk) << "frame " << f;
      ++ok;
      if (f > 60 && back_at < 0) back_at = r->t_rx_ns;
    }
    if (status != ResultStatus::kOk) {  // frame-less: no measurement, ROI of the frame
      EXPECT_TRUE(std::isnan(r->p_S_mm[1]));
    }
    std::this_thread::sleep_for(kCycle);
  }
  d.stop();
  const CounterArray c = d.counters();
  EXPECT_GT(gone, 0u);
  EXPECT_GT(ok, 0u);
  EXPECT_EQ(counter(c, Counter::kTriggersRx), kTriggers);
  EXPECT_EQ(counter(c, Counter::kResultsTx), kTriggers);
  EXPECT_EQ(counter(c, Counter::kCameraTimeouts), timeouts);
  EXPECT_EQ(counter(c, Counter::kCameraErrors), errors);
  EXPECT_EQ(counter(c, Counter::kResultsOk), ok);
  // Back: the first trigger after the camera's return was measured.
  ASSERT_GE(back_at, 0);
  EXPECT_LE(back_at - (gone_since + kGoneForNs), kRecoveryNs);
}

// The real executable: config validated at start, SIGTERM stops it cleanly
// and it prints its counters.
TEST(Seamtrackd, RefusesABadConfigNamingTheKey) {
  const std::string file = ::testing::TempDir() + "/bad_seamtrackd.yaml";
  FILE* f = std::fopen(file.c_str(), "w");
  ASSERT_NE(f, nullptr);
  std::fprintf(f, "sensor_model: %s\nnetwork: {port: 70000}\ncamera: {backend: sim}\n",
               sensor_yaml_path().c_str());
  std::fclose(f);
  const std::string cmd = std::string(SEAMTRACKD_PATH) + " --config " + file + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  char buf[512] = {};
  std::string out;
  while (std::fgets(buf, sizeof buf, p) != nullptr) out += buf;
  const int status = pclose(p);
  EXPECT_EQ(WEXITSTATUS(status), 2);
  EXPECT_NE(out.find("network.port"), std::string::npos) << out;
  EXPECT_NE(out.find("0..65535"), std::string::npos) << out;
}

TEST(Seamtrackd, SigtermStopsCleanlyAndPrintsCounters) {
  const std::string file = ::testing::TempDir() + "/seamtrackd.yaml";
  FILE* f = std::fopen(file.c_str(), "w");
  ASSERT_NE(f, nullptr);
  std::fprintf(
      f, "%s",
      ("sensor_model: " + sensor_yaml_path() + "\n" + virtual_sim_yaml(112, 32, Scene::kStill))
          .c_str());
  std::fclose(f);
  int out_pipe[2];
  ASSERT_EQ(pipe(out_pipe), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    dup2(out_pipe[1], 1);
    close(out_pipe[0]);
    execl(SEAMTRACKD_PATH, "seamtrackd", "--config", file.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out_pipe[1]);
  FILE* out = fdopen(out_pipe[0], "r");
  char line[512] = {};
  ASSERT_NE(std::fgets(line, sizeof line, out), nullptr);
  const std::string first = line;
  const auto at = first.find("listening on ");
  ASSERT_NE(at, std::string::npos) << first;
  const auto addr =
      net::parse_socket_address(first.substr(at + 13, first.find(' ', at + 13) - at - 13));
  ASSERT_TRUE(addr) << first;
  Client robot(kLoopback, addr->ip, addr->port);
  constexpr int kSent = 20;
  for (int k = 0; k < kSent; ++k) {
    ASSERT_TRUE(robot.trigger(static_cast<std::uint32_t>(k), k));
    ASSERT_TRUE(robot.receive<net::Result>());
  }
  kill(pid, SIGTERM);
  std::string rest;
  while (std::fgets(line, sizeof line, out) != nullptr) rest += line;
  std::fclose(out);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_NE(rest.find("SIGTERM"), std::string::npos) << rest;
  EXPECT_NE(rest.find("triggers_rx " + std::to_string(kSent) + "\n"), std::string::npos) << rest;
  EXPECT_NE(rest.find("results_tx " + std::to_string(kSent) + "\n"), std::string::npos) << rest;
}

}  // namespace
}  // namespace seamtrack::firmware::test
