// The daemon's tracking mode (vision.tracking): after an ok frame the seam is
// looked for only near the last ok seam's y_S, so a second junction elsewhere
// (a dropout's hole on a plate) no longer makes the frame ambiguous; the
// window is dropped when it is older than max_age_frames (re-acquisition over
// the whole ROI) and on a preset change. Replayed images, rendered here.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "seamtrack/firmware/consensus_track.hpp"
#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/firmware/seam_track.hpp"
#include "seamtrack/sim/render.hpp"
#include "seamtrack/sim/workpiece.hpp"
#include "seamtrack/vision/pipeline.hpp"
#include "test_support.hpp"

namespace seamtrack::firmware::test {
namespace {

using net::ResultStatus;

constexpr double kSeamYMm = -1.5;      // y_S of the seam at first
constexpr double kMovedSeamYMm = 2.5;  // ... after it jumps (4 mm: outside the window)
constexpr double kHoleOffsetMm = 3.0;  // a dropout's hole this far from the seam, on a plate
constexpr double kHoleWidthMm = 0.5;   // wider than the seam's gap: it wins without a window
constexpr double kSeamGapMm = 0.2;     // the butt joint's gap
constexpr double kSeamZMm = 0.0;       // depth of the plates' surface at the seam
constexpr double kSeamYTolMm = 0.05;   // vision's accuracy on these clean frames, with margin
constexpr double kSeamYVMm = 0.6;      // the V-groove frames' root in S
constexpr double kSeamZVMm = 1.2;
constexpr double kRootGapMm = 0.3;       // ... and their root gap
constexpr double kRootTargetMm = 0.010;  // the seam target on the noisy set
constexpr double kRootGainRatio = 0.7;   // the root prior's gain on noisy frames, at least
constexpr int kMaxAgeFrames = 2;         // the test's vision.tracking.max_age_frames
constexpr std::uint16_t kPresetId = 5;   // a preset with the default ROI
// The robot triggers at a fixed period, as a controller does: the daemon
// predicts the seam along its velocity per time (frames answered busy start
// no frame), so the frames' motion per trigger is the motion per period.
constexpr std::chrono::milliseconds kTriggerPeriod{50};

cv::Mat render_butt(const SensorModel& sensor, double seam_y_mm) {
  sim::Scenario sc;
  sc.name = "tracking";
  sc.workpiece.joint = JointType::kButt;
  sc.workpiece.gap_mm = kSeamGapMm;
  sc.placement.T_B_W =
      sim::place_seam_T_S_W(sc.workpiece, Eigen::Vector3d(0.0, seam_y_mm, kSeamZMm), 0.0);
  return sim::render(sensor, sc).image;
}

// Blanks the stripe's columns over y_S in hole_y_mm +- kHoleWidthMm / 2 (a dropout).
cv::Mat with_hole(const SensorModel& sensor, cv::Mat image, double hole_y_mm) {
  const auto a = sensor.project_S(Eigen::Vector3d(0.0, hole_y_mm - 0.5 * kHoleWidthMm, kSeamZMm));
  const auto b = sensor.project_S(Eigen::Vector3d(0.0, hole_y_mm + 0.5 * kHoleWidthMm, kSeamZMm));
  if (!a || !b) throw std::runtime_error("hole outside the image");
  const int c0 = static_cast<int>(std::floor(std::min(a->x(), b->x())));
  const int c1 = static_cast<int>(std::ceil(std::max(a->x(), b->x())));
  image.colRange(std::max(0, c0), std::min(image.cols, c1 + 1)).setTo(cv::Scalar(0));
  return image;
}

// An empty replay folder under the test's temporary directory.
std::filesystem::path replay_dir(const std::string& name) {
  // The process id in the name: runs of the test side by side (two
  // builds, two seeds) do not overwrite each other's frames.
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / (name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

struct Frame {
  const char* file;
  std::uint16_t preset;
};

// Writes the replay folder: one frame per trigger, in this order.
//   0 seam            the seam alone: ok, starts the track
//   1 seam + hole     two junctions: ok at the seam with the window only
//   2..4 moved seam   outside the window: no seam while the track is young,
//                     then (age > max_age) re-acquired over the whole ROI
//   5 moved + hole    tracked at the moved seam
//   6 moved + hole    the same with a preset: the track is dropped
std::filesystem::path write_frames(const SensorModel& sensor) {
  const std::filesystem::path dir = replay_dir("tracking_frames");
  const cv::Mat seam = render_butt(sensor, kSeamYMm);
  const cv::Mat moved = render_butt(sensor, kMovedSeamYMm);
  const cv::Mat two = with_hole(sensor, seam.clone(), kSeamYMm + kHoleOffsetMm);
  const cv::Mat moved_two = with_hole(sensor, moved.clone(), kMovedSeamYMm - kHoleOffsetMm);
  const cv::Mat* order[] = {&seam, &two, &moved, &moved, &moved, &moved_two, &moved_two};
  for (int i = 0; i < 7; ++i)
    cv::imwrite((dir / ("frame" + std::to_string(i) + ".png")).string(), *order[i]);
  return dir;
}

std::string replay_yaml(const std::filesystem::path& dir, double half_width_mm,
                        int max_age_frames = kMaxAgeFrames, const std::string& tracking_extra = "",
                        const std::string& vision_extra = "") {
  return "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1]}\n"
         "realtime: {policy: off}\n"
         "camera:\n"
         "  backend: replay\n"
         "  replay: {folder: " +
         dir.string() +
         ", pace: virtual, loop: false}\n"
         "vision: {" +
         vision_extra + "tracking: {half_width_mm: " + std::to_string(half_width_mm) +
         ", max_age_frames: " + std::to_string(max_age_frames) + tracking_extra +
         "}}\n"
         "presets: [{id: " +
         std::to_string(kPresetId) + ", roi: {x: 0, y: 0, width: 512, height: 256}}]\n";
}

// Trigger k goes out at slot slots[k] of the period (k when none given).
std::vector<net::Result> run(const DaemonConfig& cfg, int frames = 7, int preset_at = 6,
                             const std::vector<int>& slots = {},
                             std::chrono::milliseconds period = kTriggerPeriod) {
  Daemon d(cfg);
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);
  std::vector<net::Result> out;
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < frames; ++k) {
    const int slot = slots.empty() ? k : slots[static_cast<std::size_t>(k)];
    std::this_thread::sleep_until(t0 + slot * period);
    const std::uint16_t preset = k == preset_at ? kPresetId : 0;
    if (!robot.trigger(static_cast<std::uint32_t>(k + 1), k, preset)) break;
    const auto r = robot.receive<net::Result>();
    if (!r) break;
    out.push_back(*r);
  }
  d.stop();
  return out;
}

bool ok_at(const net::Result& r, double y_mm) {
  return r.status == static_cast<std::uint8_t>(ResultStatus::kOk) &&
         std::abs(r.p_S_mm[1] - y_mm) < kSeamYTolMm;
}

TEST(Tracking, TheWindowPicksTheSeamDropsWhenOldAndOnAPresetChange) {
  const DaemonConfig probe = config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n");
  const std::filesystem::path dir = write_frames(probe.sensor);

  // Given tracking on (window +- 1 mm, max age 2 frames),
  const std::vector<net::Result> on = run(config_from_yaml(replay_yaml(dir, 1.0)));
  ASSERT_EQ(on.size(), 7u);
  // the lone seam is found and starts the track,
  EXPECT_TRUE(ok_at(on[0], kSeamYMm)) << "status " << int(on[0].status) << " y " << on[0].p_S_mm[1];
  // then with a wider hole elsewhere the window takes the seam, ok,
  EXPECT_TRUE(ok_at(on[1], kSeamYMm)) << "status " << int(on[1].status) << " y " << on[1].p_S_mm[1];
  // a seam that jumped out of the window is not found while the track is young,
  EXPECT_EQ(on[2].status, static_cast<std::uint8_t>(ResultStatus::kNoSeam));
  EXPECT_EQ(on[3].status, static_cast<std::uint8_t>(ResultStatus::kNoSeam));
  // and is re-acquired over the whole ROI once the track is older than max_age,
  EXPECT_TRUE(ok_at(on[4], kMovedSeamYMm)) << "status " << int(on[4].status);
  // the new track then picks the moved seam beside another hole,
  EXPECT_TRUE(ok_at(on[5], kMovedSeamYMm)) << "status " << int(on[5].status);
  // and a preset change drops it: the same frame is ambiguous again.
  EXPECT_EQ(on[6].preset_id, kPresetId);
  EXPECT_NE(on[6].status, static_cast<std::uint8_t>(ResultStatus::kOk));

  // Without tracking the frames with two junctions are not ok (the hole,
  // wider than the seam's gap, makes them ambiguous), and the moved seam is
  // found at once.
  const std::vector<net::Result> off = run(config_from_yaml(replay_yaml(dir, 0.0)));
  ASSERT_EQ(off.size(), 7u);
  EXPECT_TRUE(ok_at(off[0], kSeamYMm));
  EXPECT_NE(off[1].status, static_cast<std::uint8_t>(ResultStatus::kOk));
  EXPECT_TRUE(ok_at(off[2], kMovedSeamYMm));
  EXPECT_NE(off[5].status, static_cast<std::uint8_t>(ResultStatus::kOk));
}

// The daemon's vision for butt frames, in process: the pipeline it builds
// (firmware/src/daemon.cpp) and its SeamTrack, each frame's number and
// acquisition start given. With times chosen by the test it is what the
// track does free of the host's scheduling (deterministic); with the
// daemon's RESULTs' numbers and starts it is what the daemon did.
class InProcess {
 public:
  explicit InProcess(const DaemonConfig& cfg) : cfg_(cfg), pipeline_(pipeline_config(cfg)) {}

  net::Result answer(const cv::Mat& image, std::uint64_t frame, Nanos t_start_ns) {
    const Roi roi{0, 0, image.cols, image.rows};
    const TrackFrame tf{frame, t_start_ns, 0, roi, JointType::kButt, cfg_.vision.max_gap_mm};
    vision::SeamWindow w;
    const vision::SeamWindow* wp = track_.window(cfg_.vision.tracking, tf, &w);
    const SeamMeasurement m =
        track_.observe(cfg_.vision.tracking, tf, pipeline_.process(image, roi, nullptr, wp),
                       pipeline_.last_features());
    net::Result r;
    r.frame = frame;
    r.status = static_cast<std::uint8_t>(m.status);
    if (m.status == SeamStatus::kOk) r.p_S_mm = {m.p_S.x(), m.p_S.y(), m.p_S.z()};
    return r;
  }

 private:
  static vision::PipelineConfig pipeline_config(const DaemonConfig& cfg) {
    vision::PipelineConfig pc;
    pc.sensor = cfg.sensor;
    pc.largest_roi = Roi{0, 0, cfg.sensor.image.width, cfg.sensor.image.height};
    pc.seam.joint = JointType::kButt;
    pc.seam.quality_threshold = cfg.vision.quality_threshold;
    pc.seam.max_gap_mm = cfg.vision.max_gap_mm;
    return pc;
  }
  DaemonConfig cfg_;
  vision::Pipeline pipeline_;
  SeamTrack track_;
};

// Frame k of the replay folder, as the daemon reads it.
std::vector<cv::Mat> read_frames(const std::filesystem::path& dir, int frames) {
  std::vector<cv::Mat> out;
  for (int k = 0; k < frames; ++k)
    out.push_back(
        cv::imread((dir / ("frame" + std::to_string(k) + ".png")).string(), cv::IMREAD_UNCHANGED));
  return out;
}

// Frame k in process, acquired at slot slots[k] of `period` exactly (k
// when none given), frame number k + 1 (the daemon counts every started
// frame from 1).
std::vector<net::Result> run_even(const DaemonConfig& cfg, const std::vector<cv::Mat>& images,
                                  const std::vector<int>& slots = {},
                                  std::chrono::milliseconds period = kTriggerPeriod) {
  InProcess vision(cfg);
  std::vector<net::Result> out;
  const Nanos period_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(period).count();
  for (std::size_t k = 0; k < images.size(); ++k) {
    const int slot = slots.empty() ? static_cast<int>(k) : slots[k];
    out.push_back(vision.answer(images[k], k + 1, static_cast<Nanos>(slot) * period_ns));
  }
  return out;
}

// The daemon's answers against the in-process ones for the frame numbers
// and acquisition starts its RESULTs carry (t_rx + start_offset): the
// frames whose answer (status, and the seam point of an ok one) differs.
// Exact whatever the host's scheduling: the daemon's windows follow from
// those times alone.
int differs_from_in_process(const DaemonConfig& cfg, const std::vector<cv::Mat>& images,
                            const std::vector<net::Result>& daemon) {
  InProcess vision(cfg);
  int differs = 0;
  for (std::size_t k = 0; k < daemon.size(); ++k) {
    const net::Result& d = daemon[k];
    const net::Result r = vision.answer(images[k], d.frame, d.t_rx_ns + d.start_offset_ns);
    const bool ok = d.status == static_cast<std::uint8_t>(ResultStatus::kOk);
    if (r.status != d.status ||
        (ok && (r.p_S_mm[1] != d.p_S_mm[1] || r.p_S_mm[2] != d.p_S_mm[2]))) {
      ++differs;
      ADD_FAILURE() << "frame " << k << ": daemon status " << int(d.status) << " y " << d.p_S_mm[1]
                    << ", in process status " << int(r.status) << " y " << r.p_S_mm[1];
    }
  }
  return differs;
}

// A seam that speeds up across the field of view (a curve), a hole 3 mm
// behind it on every frame but the first: the window's centre is predicted
// from the last two ok results, so the 0.8 mm steps per period stay inside
// a 0.5 mm window (around the last position alone the third frame would
// lose it). One trigger slot is left out (a trigger answered busy starts no
// frame): the next frame's seam moved two periods' worth, 1.6 mm, and the
// prediction per time follows it (one per frame would put it 0.8 mm short).
constexpr double kCurveHalfWidthMm = 0.5;
// Per trigger slot 0, 1, 2, 4, 5 (slot 3 skipped): steps 0.4, then 0.8 mm per period.
constexpr double kCurveSeamYsMm[] = {-3.0, -2.6, -1.8, -0.2, 0.6};
constexpr int kCurveFrames = 5;
const std::vector<int> kCurveSlots = {0, 1, 2, 4, 5};
constexpr int kCurveSkippedAfter = 2;  // the frame before the skipped slot

std::filesystem::path write_curve_frames(const SensorModel& sensor) {
  const std::filesystem::path dir = replay_dir("tracking_curve_frames");
  for (int k = 0; k < kCurveFrames; ++k) {
    cv::Mat img = render_butt(sensor, kCurveSeamYsMm[k]);
    if (k > 0) img = with_hole(sensor, img, kCurveSeamYsMm[k] - kHoleOffsetMm);
    cv::imwrite((dir / ("frame" + std::to_string(k) + ".png")).string(), img);
  }
  return dir;
}

// In process, the triggers exactly on their slots (no host scheduling in
// the times): every frame ok at its seam; without tracking the frames with
// the hole are not ok; with the frames' starts evenly spaced (as a
// prediction per frame would see them) the frame after the skipped slot is
// lost.
TEST(Tracking, TheWindowFollowsASeamThatCurvesAcrossTheFieldOfView) {
  const DaemonConfig probe = config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n");
  const std::filesystem::path dir = write_curve_frames(probe.sensor);
  const std::vector<cv::Mat> images = read_frames(dir, kCurveFrames);
  const DaemonConfig on = config_from_yaml(replay_yaml(dir, kCurveHalfWidthMm, 25));
  const std::vector<net::Result> rs = run_even(on, images, kCurveSlots);
  for (int k = 0; k < kCurveFrames; ++k) {
    const net::Result& r = rs[static_cast<std::size_t>(k)];
    EXPECT_TRUE(ok_at(r, kCurveSeamYsMm[k]))
        << "frame " << k << " status " << int(r.status) << " y " << r.p_S_mm[1];
  }
  // Without tracking the frames with the hole are not ok.
  const std::vector<net::Result> off =
      run_even(config_from_yaml(replay_yaml(dir, 0.0)), images, kCurveSlots);
  for (int k = 1; k < kCurveFrames; ++k)
    EXPECT_NE(off[static_cast<std::size_t>(k)].status, static_cast<std::uint8_t>(ResultStatus::kOk))
        << "frame " << k;
  // The starts one period apart (the skipped slot not seen): the prediction
  // falls 0.8 mm short of the seam, outside the window.
  const std::vector<net::Result> per_frame = run_even(on, images);
  const net::Result& after = per_frame[kCurveSkippedAfter + 1];
  EXPECT_FALSE(ok_at(after, kCurveSeamYsMm[kCurveSkippedAfter + 1]))
      << "found with the starts evenly spaced: the test does not need the prediction per time";
}

// The same frames through the daemon, its triggers at the same slots (a
// smoke test of the daemon's tracking). The host's scheduling moves each
// acquisition start by the trigger's delay, and the prediction per time
// with it (frame 1 more than 7 ms late puts frame 2's prediction over 0.5
// mm short of its seam, out of the window), so the answers from frame 2 on
// are asserted only to be the in-process ones for the daemon's own frame
// numbers and starts (exact under any load); frames 0 and 1 do not depend
// on when the triggers came (frame 1's window is around frame 0's seam: no
// velocity yet) and are asserted ok at the seam. Under load (two `nice -n
// 0` busy loops on the 2 cores, 10 runs) these held every time.
TEST(Tracking, TheDaemonFollowsTheCurvingSeamAsItsTrackPredicts) {
  const DaemonConfig probe = config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n");
  const std::filesystem::path dir = write_curve_frames(probe.sensor);
  const std::vector<cv::Mat> images = read_frames(dir, kCurveFrames);
  const DaemonConfig cfg = config_from_yaml(replay_yaml(dir, kCurveHalfWidthMm, 25));
  const std::vector<net::Result> rs = run(cfg, kCurveFrames, -1, kCurveSlots);
  ASSERT_EQ(rs.size(), static_cast<std::size_t>(kCurveFrames));
  for (int k = 0; k < 2; ++k)
    EXPECT_TRUE(ok_at(rs[static_cast<std::size_t>(k)], kCurveSeamYsMm[k]))
        << "frame " << k << " status " << int(rs[static_cast<std::size_t>(k)].status);
  EXPECT_EQ(differs_from_in_process(cfg, images, rs), 0);
}

// A seam that accelerates out of the window (a bend entered between sparse
// frames): the frame after the miss looks in a window widened by its half
// width, around the same prediction, and finds it; the fixed window would
// have missed it until the track aged out (25 frames here).
constexpr double kAccelHalfWidthMm = 1.0;
// Per trigger period: 0.2 mm, then 1.6 (out of the +-1 mm window around
// the prediction -2.6), then 0.6 and 0.4.
constexpr double kAccelSeamYsMm[] = {-3.0, -2.8, -1.2, -0.6, -0.2};
constexpr int kAccelFrames = 5, kAccelMissed = 2;

std::filesystem::path write_accelerating_frames(const SensorModel& sensor) {
  const std::filesystem::path dir = replay_dir("tracking_accelerating_frames");
  for (int k = 0; k < kAccelFrames; ++k) {
    cv::imwrite((dir / ("frame" + std::to_string(k) + ".png")).string(),
                render_butt(sensor, kAccelSeamYsMm[k]));
  }
  return dir;
}

// In process, the triggers exactly one period apart.
TEST(Tracking, AfterAMissTheWindowWidensAndFindsASeamThatAccelerated) {
  const DaemonConfig probe = config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n");
  const std::filesystem::path dir = write_accelerating_frames(probe.sensor);
  const std::vector<net::Result> rs = run_even(
      config_from_yaml(replay_yaml(dir, kAccelHalfWidthMm, 25)), read_frames(dir, kAccelFrames));
  for (int k = 0; k < kAccelFrames; ++k) {
    const net::Result& r = rs[static_cast<std::size_t>(k)];
    if (k == kAccelMissed) {
      EXPECT_EQ(r.status, static_cast<std::uint8_t>(ResultStatus::kNoSeam))
          << "outside the window: y " << r.p_S_mm[1];
    } else {
      EXPECT_TRUE(ok_at(r, kAccelSeamYsMm[k]))
          << "frame " << k << " status " << int(r.status) << " y " << r.p_S_mm[1];
    }
  }
}

// The same frames through the daemon (smoke test): frame 2's miss and the
// windows after it depend on the acquisition starts (frame 4's prediction
// moves 1.1 mm per period of delay, its seam 0.7 mm inside a 1 mm window:
// 14 ms late loses it), so they are asserted to be the in-process answers
// for the daemon's own frame numbers and starts; frames 0 and 1 (no
// velocity yet) ok at the seam. Held under load as the test above.
TEST(Tracking, TheDaemonWidensItsWindowAfterAMissAsItsTrackPredicts) {
  const DaemonConfig probe = config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n");
  const std::filesystem::path dir = write_accelerating_frames(probe.sensor);
  const std::vector<cv::Mat> images = read_frames(dir, kAccelFrames);
  const DaemonConfig cfg = config_from_yaml(replay_yaml(dir, kAccelHalfWidthMm, 25));
  const std::vector<net::Result> rs = run(cfg, kAccelFrames, -1);
  ASSERT_EQ(rs.size(), static_cast<std::size_t>(kAccelFrames));
  for (int k = 0; k < 2; ++k)
    EXPECT_TRUE(ok_at(rs[static_cast<std::size_t>(k)], kAccelSeamYsMm[k]))
        << "frame " << k << " status " << int(rs[static_cast<std::size_t>(k)].status);
  EXPECT_EQ(differs_from_in_process(cfg, images, rs), 0);
}

// The track's prior (vision.tracking.gap_prior: true): after five ok frames of a
// still seam, a dropout on the +y plate right beside the gap makes the dark
// stretch 0.7 mm wide. With the prior the seam and its 0.2 mm gap come back
// (the -y edge puts the seam where the track predicts it); without it the
// stretch's midpoint is reported ok, a quarter of a millimetre off.
TEST(Tracking, TheTracksGapTellsTheSeamFromADropoutBesideIt) {
  constexpr int kFrames = 7, kBeside = 5;
  constexpr double kGapTolMm = 0.03;  // the gap reported on the dropout frame
  const DaemonConfig probe = config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n");
  const std::filesystem::path dir = replay_dir("tracking_beside_frames");
  const cv::Mat seam = render_butt(probe.sensor, kSeamYMm);
  const double beside_y = kSeamYMm + 0.5 * kSeamGapMm + 0.5 * kHoleWidthMm;
  const cv::Mat beside = with_hole(probe.sensor, seam.clone(), beside_y);
  for (int k = 0; k < kFrames; ++k) {
    cv::imwrite((dir / ("frame" + std::to_string(k) + ".png")).string(),
                k == kBeside ? beside : seam);
  }
  const std::vector<net::Result> on =
      run(config_from_yaml(replay_yaml(dir, 1.0, 25, ", gap_prior: true")), kFrames, -1);
  ASSERT_EQ(on.size(), static_cast<std::size_t>(kFrames));
  for (int k = 0; k < kFrames; ++k) {
    const net::Result& r = on[static_cast<std::size_t>(k)];
    EXPECT_TRUE(ok_at(r, kSeamYMm))
        << "frame " << k << " status " << int(r.status) << " y " << r.p_S_mm[1];
  }
  EXPECT_NEAR(on[kBeside].gap_mm, kSeamGapMm, kGapTolMm);
  // Without the prior (the default): ok at the stretch's midpoint.
  const std::vector<net::Result> off =
      run(config_from_yaml(replay_yaml(dir, 1.0, 25)), kFrames, -1);
  ASSERT_EQ(off.size(), static_cast<std::size_t>(kFrames));
  EXPECT_TRUE(ok_at(off[kBeside], kSeamYMm + 0.5 * kHoleWidthMm))
      << "status " << int(off[kBeside].status) << " y " << off[kBeside].p_S_mm[1];
}

// Replay file k (zero-padded: the order reads the same in any listing).
std::string frame_file(int k) {
  char name[32];
  std::snprintf(name, sizeof name, "frame%03d.png", k);
  return name;
}

// A V-groove frame under the noisy preset (a new pattern per frame index)
// with its root at (0, y, z) in S.
cv::Mat render_v_groove(const SensorModel& sensor, double root_gap_mm, double y_mm, double z_mm,
                        int frame) {
  sim::Scenario sc;
  sc.name = "tracking_v";
  sc.workpiece.joint = JointType::kVGroove;
  sc.workpiece.gap_mm = root_gap_mm;
  sc.workpiece.depth_mm = 2.0;
  sc.workpiece.plate_thickness_mm = 3.0;
  sc.workpiece.opening_angle_rad = 60.0 * M_PI / 180.0;
  sc.placement.T_B_W =
      sim::place_seam_T_S_W(sc.workpiece, Eigen::Vector3d(0.0, y_mm, z_mm), 4.0 * M_PI / 180.0);
  sim::apply_preset(sc.options.artefacts, sim::ArtefactPreset::kNoisy);
  sc.options.frame_index = static_cast<std::uint64_t>(frame);
  return sim::render(sensor, sc).image;
}

// The track's root height (vision.tracking.root_prior, on by default): a
// still V-groove seam under the noisy preset's speckle, a new speckle and
// noise pattern each frame. One frame reads the root's depth from its two
// face ends alone (about 10 um RMS here); once the track has
// kMinRootFrames ok frames, it passes their mean root height and their
// scatter, and the frames after that are set by both.
TEST(Tracking, TheTracksRootHeightSetsTheVGroovesRootDepth) {
  constexpr int kFrames = 16;
  const DaemonConfig probe = config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n");
  const std::filesystem::path dir = replay_dir("tracking_v_groove_frames");
  for (int k = 0; k < kFrames; ++k) {
    cv::imwrite((dir / frame_file(k)).string(),
                render_v_groove(probe.sensor, kRootGapMm, kSeamYVMm, kSeamZVMm, k));
  }
  const std::string joint = "joint: v_groove, ";
  const auto rms_z_after = [&](const std::vector<net::Result>& rs, int first, int* ok) {
    double s2 = 0.0;
    *ok = 0;
    for (int k = first; k < static_cast<int>(rs.size()); ++k) {
      const net::Result& r = rs[static_cast<std::size_t>(k)];
      if (!ok_at(r, kSeamYVMm)) continue;
      s2 += std::pow(r.p_S_mm[2] - kSeamZVMm, 2);
      ++*ok;
    }
    return *ok > 0 ? std::sqrt(s2 / *ok) : 1.0;
  };
  const std::vector<net::Result> on =
      run(config_from_yaml(replay_yaml(dir, 1.0, 25, "", joint)), kFrames, -1);
  const std::vector<net::Result> off =
      run(config_from_yaml(replay_yaml(dir, 1.0, 25, ", root_prior: false", joint)), kFrames, -1);
  ASSERT_EQ(on.size(), static_cast<std::size_t>(kFrames));
  ASSERT_EQ(off.size(), static_cast<std::size_t>(kFrames));
  // The frames before the prior are the same either way.
  const int first = TrackingConfig::kMinRootFrames;
  for (int k = 0; k < first; ++k) {
    EXPECT_EQ(on[static_cast<std::size_t>(k)].p_S_mm[2], off[static_cast<std::size_t>(k)].p_S_mm[2])
        << "frame " << k;
  }
  int ok_on = 0, ok_off = 0;
  const double rms_on = rms_z_after(on, first, &ok_on), rms_off = rms_z_after(off, first, &ok_off);
  std::printf(
      "[tracking-root] z rms over frames %d..%d: with the prior %.2f um (%d ok), without "
      "%.2f um (%d ok)\n",
      first, kFrames - 1, rms_on * 1e3, ok_on, rms_off * 1e3, ok_off);
  EXPECT_GE(ok_on, ok_off - 2);
  EXPECT_LT(rms_on, kRootTargetMm);
  EXPECT_LT(rms_on, kRootGainRatio * rms_off);
}

// A step in the root gap (0.3 -> 0.45 mm: the root 0.13 mm higher above
// the faces' intersection) after 8 frames: the frames after it contradict
// the track's root height and are low_quality, kMaxRootMismatches of them;
// then the track measures its root anew and the frames are ok again, at the
// root. (Without the re-measurement they would stay low_quality until the
// track aged out, 25 frames.)
TEST(Tracking, AfterAStepInTheRootGapTheTrackMeasuresItsRootAnew) {
  constexpr int kFrames = 20, kStep = 8;
  constexpr double kWideGapMm = 0.45;
  constexpr double kRootZTolMm = 0.03;  // one noisy frame alone, with margin
  const DaemonConfig probe = config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n");
  const std::filesystem::path dir = replay_dir("tracking_v_groove_step_frames");
  for (int k = 0; k < kFrames; ++k) {
    cv::imwrite((dir / frame_file(k)).string(),
                render_v_groove(probe.sensor, k < kStep ? kRootGapMm : kWideGapMm, kSeamYVMm,
                                kSeamZVMm, k));
  }
  const std::vector<net::Result> rs =
      run(config_from_yaml(replay_yaml(dir, 1.0, 25, "", "joint: v_groove, ")), kFrames, -1);
  ASSERT_EQ(rs.size(), static_cast<std::size_t>(kFrames));
  const auto status = [&](int k) { return rs[static_cast<std::size_t>(k)].status; };
  const auto ok = static_cast<std::uint8_t>(ResultStatus::kOk);
  const auto low = static_cast<std::uint8_t>(ResultStatus::kLowQuality);
  int ok_before = 0;
  for (int k = 0; k < kStep; ++k) ok_before += status(k) == ok ? 1 : 0;
  EXPECT_GE(ok_before, kStep - 1);
  for (int k = kStep; k < kStep + TrackingConfig::kMaxRootMismatches; ++k) {
    EXPECT_EQ(status(k), low) << "frame " << k << " against the track's root";
  }
  int ok_after = 0;
  for (int k = kStep + TrackingConfig::kMaxRootMismatches; k < kFrames; ++k) {
    const net::Result& r = rs[static_cast<std::size_t>(k)];
    if (!ok_at(r, kSeamYVMm)) continue;
    ++ok_after;
    EXPECT_NEAR(r.p_S_mm[2], kSeamZVMm, kRootZTolMm) << "frame " << k;
    EXPECT_NEAR(r.gap_mm, kWideGapMm, 2.0 * kRootZTolMm) << "frame " << k;
  }
  EXPECT_GE(ok_after, kFrames - kStep - TrackingConfig::kMaxRootMismatches - 2);
}

// Frames that disagree about the root (the root gap alternating between 0.3
// and 0.45 mm): their scatter about the track's mean exceeds
// kMaxRootSigmaMm, so the track passes no root prior, and each frame is
// measured alone. (With the prior, its wide sigma would let the mean pull
// every frame about 60 um off its root, reported ok.)
TEST(Tracking, ATrackWhoseFramesDisagreeAboutTheRootPassesNoRootPrior) {
  constexpr int kFrames = 12;
  constexpr double kWideGapMm = 0.45;
  constexpr double kRootZTolMm = 0.04;  // one noisy frame alone: about 2.5 sigma
  const DaemonConfig probe = config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n");
  const std::filesystem::path dir = replay_dir("tracking_v_groove_alternating_frames");
  for (int k = 0; k < kFrames; ++k) {
    cv::imwrite((dir / frame_file(k)).string(),
                render_v_groove(probe.sensor, k % 2 == 0 ? kRootGapMm : kWideGapMm, kSeamYVMm,
                                kSeamZVMm, k));
  }
  const std::vector<net::Result> rs =
      run(config_from_yaml(replay_yaml(dir, 1.0, 25, "", "joint: v_groove, ")), kFrames, -1);
  ASSERT_EQ(rs.size(), static_cast<std::size_t>(kFrames));
  int ok = 0;
  for (int k = 0; k < kFrames; ++k) {
    const net::Result& r = rs[static_cast<std::size_t>(k)];
    if (!ok_at(r, kSeamYVMm)) continue;
    ++ok;
    EXPECT_NEAR(r.p_S_mm[2], kSeamZVMm, kRootZTolMm) << "frame " << k;
  }
  EXPECT_GE(ok, kFrames - 2);
}

// The track from agreeing answers (gap_prior on; ConsensusTrack): three
// refused answers whose seam points lie on a line over their acquisition
// starts and whose gaps agree give the next frame's window, centred where
// the line puts it, with their mean gap and the prior's sigma; a reading off
// the line or with another gap does not join; the last set's line is held
// for max_age_frames frames, without the prior, then dropped.
TEST(Tracking, ThreeAgreeingRefusedAnswersStartTheTrack) {
  constexpr std::int64_t kPeriodNs = 4'000'000;  // 250 Hz
  constexpr double kV = 1.0e-8;                  // mm per ns: 10 mm/s, 40 um per frame
  constexpr double kGap = 0.2;
  constexpr double kOffLineMm = 0.2;    // a dropout's edge: far off the line
  constexpr double kOtherGapMm = 0.5;   // a dark stretch wider than the gap
  constexpr double kExactMm = 1e-9;     // the line through exact points: rounding only
  constexpr double kScatterMm = 0.002;  // readings within 2 um of the line
  TrackingConfig tc;
  tc.gap_prior = true;
  tc.max_age_frames = 5;
  const auto y_at = [&](std::uint64_t f) { return kSeamYMm + kV * kPeriodNs * f; };
  const auto t_at = [&](std::uint64_t f) { return static_cast<std::int64_t>(f) * kPeriodNs; };
  vision::SeamWindow w;
  ConsensusTrack c;
  c.add(1, t_at(1), y_at(1), kGap, false, false);
  c.add(2, t_at(2), y_at(2) + kScatterMm, kGap + 0.01, false, false);
  EXPECT_EQ(c.window(tc, 3, t_at(3), &w), nullptr) << "two answers always lie on a line";
  c.add(3, t_at(3), y_at(3) + kOffLineMm, kGap, false, false);
  EXPECT_EQ(c.window(tc, 4, t_at(4), &w), nullptr) << "a reading off the line joined";
  c.add(4, t_at(4), y_at(4) - kOffLineMm, kOtherGapMm, false, false);
  EXPECT_EQ(c.window(tc, 5, t_at(5), &w), nullptr) << "off the line, another gap: joined";
  c.add(5, t_at(5), y_at(5), kOtherGapMm, false, false);
  EXPECT_EQ(c.window(tc, 6, t_at(6), &w), nullptr) << "on the line with another gap: joined";
  c.add(6, t_at(6), y_at(6) - kScatterMm, kGap - 0.01, false, false);
  const vision::SeamWindow* got = c.window(tc, 7, t_at(7), &w);
  ASSERT_NE(got, nullptr) << "three agreeing answers gave no window";
  // The line runs through two of the three agreeing readings (frames 1, 2,
  // 6), each within kScatterMm of the seam, at least a frame apart: at
  // frame f it is off by at most kScatterMm * (2 f - 1).
  const auto line_tol = [&](std::uint64_t f) { return kScatterMm * (2.0 * f - 1.0); };
  EXPECT_NEAR(got->center_y_mm, y_at(7), line_tol(7));
  EXPECT_DOUBLE_EQ(got->half_width_mm, tc.half_width_mm);
  EXPECT_NEAR(got->expected_gap_mm, kGap, kExactMm);  // (0.2 + 0.21 + 0.19) / 3
  EXPECT_NEAR(got->center_sigma_mm, TrackingConfig::kConsensusMinSigmaMm, kExactMm);
  // No new answers: the set is found again while its first answer (frame
  // 1) is among the last kConsensusFrames frames (up to frame 11), with its
  // prior; then its line is held for max_age_frames frames, the window
  // alone (no set confirms it: its centre drifts with the time since, the
  // velocity's error times it, and a prior about it would pass answers off
  // the seam).
  const std::uint64_t last_found = 1 + TrackingConfig::kConsensusFrames;
  const std::uint64_t last_held = last_found + static_cast<std::uint64_t>(tc.max_age_frames);
  for (std::uint64_t f = 8; f <= last_held; ++f) {
    got = c.window(tc, f, t_at(f), &w);
    ASSERT_NE(got, nullptr) << "frame " << f;
    EXPECT_EQ(got->has_prior(), f <= last_found) << "frame " << f;
    EXPECT_EQ(c.held_set().prior, f <= last_found) << "frame " << f;
    if (f <= last_found) {
      EXPECT_NEAR(got->center_sigma_mm, TrackingConfig::kConsensusMinSigmaMm, kExactMm)
          << "frame " << f;
    }
    EXPECT_NEAR(got->center_y_mm, y_at(f), line_tol(f)) << "frame " << f;
  }
  EXPECT_EQ(c.window(tc, last_held + 1, t_at(last_held + 1), &w), nullptr)
      << "held past max_age_frames";
  // A preset or ROI change: the daemon resets it.
  c.reset();
  EXPECT_EQ(c.window(tc, 20, t_at(20), &w), nullptr);
}

// A set's line is fitted to all its answers (ConsensusTrack::fit_line):
// five answers of a still seam scattered +-kScatterMm about it, alternately
// (within kConsensusAgreeMm of one line: one set). The line through two of
// them (frames 1 and 3, both +kScatterMm) would put the seam kScatterMm off
// on every later frame; the fitted line puts it at the answers' mean.
TEST(Tracking, AnAgreeingSetsLineIsFittedToAllItsAnswers) {
  constexpr std::int64_t kPeriodNs = 4'000'000;  // 250 Hz
  constexpr double kScatterMm = 0.012;
  static_assert(2.0 * kScatterMm <= TrackingConfig::kConsensusAgreeMm);
  constexpr double kGap = 0.3;
  // The five answers' mean: kScatterMm / 5 off, the fitted slope through
  // alternating scatter adds less than that again ten frames ahead.
  constexpr double kFitTolMm = 0.5 * kScatterMm;
  TrackingConfig tc;
  tc.gap_prior = true;
  const auto t_at = [&](std::uint64_t f) { return static_cast<std::int64_t>(f) * kPeriodNs; };
  ConsensusTrack c;
  for (std::uint64_t f = 1; f <= 5; ++f)
    c.add(f, t_at(f), kSeamYMm + (f % 2 == 1 ? kScatterMm : -kScatterMm), kGap, true, false);
  vision::SeamWindow w;
  for (const std::uint64_t f : {6u, 10u}) {
    const vision::SeamWindow* got = c.window(tc, f, t_at(f), &w);
    ASSERT_NE(got, nullptr) << "frame " << f;
    EXPECT_EQ(c.held_set().members, 5);
    EXPECT_NEAR(got->center_y_mm, kSeamYMm, kFitTolMm) << "frame " << f;
  }
}

// Refused answers misread alike (a dropout or a step's shadow beside the
// gap, frame after frame: the seam point 0.2 mm off, the gap read wide, the
// geometry refusing each) agree on a line: their window is given, but not
// their gap prior, so the relaxed gates and the track's gap do not turn the
// next frame into an ok answer there (TrackingConfig::kConsensusTightGapMm).
// An answer the geometry accepted gives the prior; so do own gap readings
// within kConsensusTightGapMm; readings that are the track's gap do not;
// a refused answer wider than the joint's widest gap does not join.
TEST(Tracking, RefusedAnswersMisreadAlikeGiveNoGapPrior) {
  constexpr std::int64_t kPeriodNs = 4'000'000;  // 250 Hz
  constexpr double kMisreadMm = 0.2;             // off the seam, every frame alike
  // Wide readings of a 0.35 mm gap: they agree (within kPriorGapTolMm + 10 %
  // of their mean) but spread beyond kConsensusTightGapMm.
  constexpr double kWideGaps[] = {0.55, 0.68, 0.62};
  constexpr double kTightGapMm = 0.6;
  static_assert(kWideGaps[1] - kWideGaps[0] > TrackingConfig::kConsensusTightGapMm);
  TrackingConfig tc;
  tc.gap_prior = true;
  const auto y_at = [&](std::uint64_t) { return kSeamYMm + kMisreadMm; };
  const auto t_at = [&](std::uint64_t f) { return static_cast<std::int64_t>(f) * kPeriodNs; };
  vision::SeamWindow w;
  {
    ConsensusTrack c;
    for (std::uint64_t f = 1; f <= 3; ++f)
      c.add(f, t_at(f), y_at(f), kWideGaps[f - 1], false, false);
    const vision::SeamWindow* got = c.window(tc, 4, t_at(4), &w);
    ASSERT_NE(got, nullptr) << "three agreeing answers gave no window";
    EXPECT_FALSE(got->has_prior())
        << "refused wide readings gave a gap prior of " << got->expected_gap_mm << " mm";
    // One answer whose geometry accepted its reading joins: the prior.
    c.add(4, t_at(4), y_at(4), kWideGaps[2], true, false);
    got = c.window(tc, 5, t_at(5), &w);
    ASSERT_NE(got, nullptr);
    EXPECT_TRUE(got->has_prior());
  }
  {
    // Own readings within kConsensusTightGapMm: the prior.
    ConsensusTrack c;
    for (std::uint64_t f = 1; f <= 3; ++f)
      c.add(f, t_at(f), y_at(f), kTightGapMm + 0.01 * (static_cast<double>(f) - 2.0), false, false);
    const vision::SeamWindow* got = c.window(tc, 4, t_at(4), &w);
    ASSERT_NE(got, nullptr);
    EXPECT_TRUE(got->has_prior());
    EXPECT_NEAR(got->expected_gap_mm, kTightGapMm, 1e-9);
  }
  {
    // The narrowest three own readings within kConsensusTightGapMm evidence
    // the gap: a wider fourth (a dropout beside the gap in that frame) does
    // not withhold it; three readings widened alike above a narrower one do
    // not give it (a dropout widens a reading, never narrows it: taking any
    // three that agree let a prior 0.14 mm too wide in, TrackingHard seed
    // 38, sequence 0, frames 39-41, and in the daemon's own run an ok
    // answer 0.12 mm off under it).
    constexpr double kWidenedOnce[] = {0.30, 0.31, 0.33, 0.40};
    constexpr double kWidenedAlike[] = {0.50, 0.58, 0.60, 0.62};
    static_assert(kWidenedOnce[2] - kWidenedOnce[0] <= TrackingConfig::kConsensusTightGapMm);
    static_assert(kWidenedOnce[3] - kWidenedOnce[0] > TrackingConfig::kConsensusTightGapMm);
    static_assert(kWidenedAlike[3] - kWidenedAlike[1] <= TrackingConfig::kConsensusTightGapMm);
    static_assert(kWidenedAlike[2] - kWidenedAlike[0] > TrackingConfig::kConsensusTightGapMm);
    for (const double* gaps : {kWidenedOnce, kWidenedAlike}) {
      ConsensusTrack c;
      for (std::uint64_t f = 1; f <= 4; ++f) c.add(f, t_at(f), y_at(f), gaps[4 - f], false, false);
      const vision::SeamWindow* got = c.window(tc, 5, t_at(5), &w);
      ASSERT_NE(got, nullptr);
      EXPECT_EQ(c.held_set().members, 4);
      EXPECT_EQ(got->has_prior(), gaps == kWidenedOnce) << "readings from " << gaps[0] << " mm";
    }
  }
  {
    // The track's gap read back (gap_from_track) is no reading of its own.
    ConsensusTrack c;
    for (std::uint64_t f = 1; f <= 3; ++f) c.add(f, t_at(f), y_at(f), kTightGapMm, false, true);
    const vision::SeamWindow* got = c.window(tc, 4, t_at(4), &w);
    ASSERT_NE(got, nullptr);
    EXPECT_FALSE(got->has_prior());
  }
  {
    // Through SeamTrack: refused answers wider than the joint's widest gap
    // (accepted by no geometry: it calls them dropouts) do not join; the
    // same answers within it do.
    for (const double gap : {1.2, 0.6}) {
      SeamTrack track;
      vision::SeamFeatures features;
      features.q_geometry = 0.5;  // would make the set's gap evidenced
      for (std::uint64_t f = 1; f <= 3; ++f) {
        TrackFrame tf;
        tf.frame = f;
        tf.t_start_ns = t_at(f);
        tf.max_gap_mm = 1.0;
        SeamMeasurement m;
        m.status = SeamStatus::kLowQuality;
        m.p_S = Eigen::Vector3d(0.0, y_at(f), 0.0);
        m.gap_mm = gap;
        (void)track.observe(tc, tf, m, features);
      }
      TrackFrame next;
      next.frame = 4;
      next.t_start_ns = t_at(4);
      next.max_gap_mm = 1.0;
      const vision::SeamWindow* got = track.window(tc, next, &w);
      if (gap > next.max_gap_mm) {
        EXPECT_EQ(got, nullptr) << "answers wider than the joint's widest gap joined";
      } else {
        ASSERT_NE(got, nullptr);
        EXPECT_TRUE(got->has_prior());
      }
    }
  }
}

// The track refuses an ok butt answer whose gap reads narrower than its
// gap prior's by more than the prior's tolerance (a pure step read where
// a 0.41 mm gap is: SeamTrack::contradicts_gap_prior): low_quality,
// quality 0, and it neither feeds the ok results' track nor counts as an
// answer its geometry accepted. Within the tolerance, wider (the seam
// search's to read), with no prior, or under a prior that no accepted
// answer evidences, the answer stands.
TEST(Tracking, AnOkStepReadUnderAWideGapPriorIsRefusedByTheTrack) {
  constexpr std::int64_t kPeriodNs = 4'000'000;  // 250 Hz
  constexpr double kGapMm = 0.41;                // the track's gap (seed 43's)
  // The prior's tolerance for that gap: SeamWindow::kPriorGapTolMm plus a tenth.
  constexpr double kTolMm = vision::SeamWindow::kPriorGapTolMm + 0.1 * kGapMm;
  constexpr double kMarginMm = 0.005;  // either side of the tolerance's edge
  TrackingConfig tc;
  tc.gap_prior = true;
  const auto frame_at = [&](std::uint64_t f) {
    TrackFrame tf;
    tf.frame = f;
    tf.t_start_ns = static_cast<std::int64_t>(f) * kPeriodNs;
    tf.max_gap_mm = 1.0;
    return tf;
  };
  const auto answer = [&](SeamStatus status, double gap_mm) {
    SeamMeasurement m;
    m.status = status;
    m.quality = status == SeamStatus::kOk ? 0.9 : 0.0;
    m.p_S = Eigen::Vector3d(0.0, kSeamYMm, 0.0);
    m.gap_mm = gap_mm;
    return m;
  };
  vision::SeamFeatures features;
  features.q_geometry = 0.99;  // the geometry accepted each reading
  // A track whose three ok answers agree on the seam and its gap: the
  // fourth frame's window carries the gap prior; frame 4's answer is `gap`.
  const auto fourth = [&](double gap_mm, bool prior, SeamTrack* track) {
    TrackingConfig t = tc;
    t.gap_prior = prior;
    vision::SeamWindow w;
    for (std::uint64_t f = 1; f <= 3; ++f) {
      (void)track->window(t, frame_at(f), &w);
      (void)track->observe(t, frame_at(f), answer(SeamStatus::kOk, kGapMm), features);
    }
    const vision::SeamWindow* got = track->window(t, frame_at(4), &w);
    EXPECT_TRUE(got != nullptr && got->has_prior() == prior) << "frame 4's window";
    return track->observe(t, frame_at(4), answer(SeamStatus::kOk, gap_mm), features);
  };
  {
    SeamTrack track;
    const SeamMeasurement m = fourth(0.0, true, &track);
    EXPECT_EQ(m.status, SeamStatus::kLowQuality) << "a pure step under a 0.41 mm gap prior";
    EXPECT_EQ(m.quality, 0.0);
    EXPECT_EQ(track.ok_track().ok_count(), 3) << "the refused answer fed the ok results' track";
  }
  for (const double gap : {kGapMm - kTolMm + kMarginMm, kGapMm + 2.0 * kTolMm}) {
    SeamTrack track;
    EXPECT_EQ(fourth(gap, true, &track).status, SeamStatus::kOk) << "gap " << gap;
    EXPECT_EQ(track.ok_track().ok_count(), 4);
  }
  {
    SeamTrack track;
    EXPECT_EQ(fourth(kGapMm - kTolMm - kMarginMm, true, &track).status, SeamStatus::kLowQuality);
  }
  {
    SeamTrack track;  // no gap prior (gap_prior off): the track does not judge the gap
    EXPECT_EQ(fourth(0.0, false, &track).status, SeamStatus::kOk);
  }
  {
    // Not a butt joint (the gap prior is the butt search's), not ok, or
    // no window: nothing to refuse.
    vision::SeamWindow w{kSeamYMm, 1.0};
    w.expected_gap_mm = kGapMm;
    w.center_sigma_mm = TrackingConfig::kConsensusMinSigmaMm;
    const SeamMeasurement step = answer(SeamStatus::kOk, 0.0);
    EXPECT_TRUE(SeamTrack::contradicts_gap_prior(&w, JointType::kButt, step));
    EXPECT_FALSE(SeamTrack::contradicts_gap_prior(&w, JointType::kVGroove, step));
    EXPECT_FALSE(SeamTrack::contradicts_gap_prior(nullptr, JointType::kButt, step));
    EXPECT_FALSE(SeamTrack::contradicts_gap_prior(&w, JointType::kButt,
                                                  answer(SeamStatus::kLowQuality, 0.0)));
  }
  {
    // A prior of refused readings that agree alone (no answer accepted by
    // its geometry: kConsensusTightGapMm) does not overrule an ok answer.
    SeamTrack track;
    vision::SeamFeatures refused;  // q_geometry 0: not accepted
    vision::SeamWindow w;
    for (std::uint64_t f = 1; f <= 3; ++f) {
      (void)track.window(tc, frame_at(f), &w);
      (void)track.observe(tc, frame_at(f), answer(SeamStatus::kLowQuality, kGapMm), refused);
    }
    const vision::SeamWindow* got = track.window(tc, frame_at(4), &w);
    ASSERT_TRUE(got != nullptr && got->has_prior());
    EXPECT_EQ(track.agreeing().held_set().accepted, 0);
    EXPECT_EQ(track.observe(tc, frame_at(4), answer(SeamStatus::kOk, 0.0), features).status,
              SeamStatus::kOk);
  }
  {
    // A real change (a pure step from frame 4 on): the refused answers
    // still join the agreeing answers with their own gap, so once the new
    // gap's set outnumbers the three of the old gap (its own readings agree
    // within kConsensusTightGapMm: its prior), the steps are ok again.
    SeamTrack track;
    vision::SeamWindow w;
    for (std::uint64_t f = 1; f <= 3; ++f) {
      (void)track.window(tc, frame_at(f), &w);
      (void)track.observe(tc, frame_at(f), answer(SeamStatus::kOk, kGapMm), features);
    }
    constexpr std::uint64_t kFirstOk = 4 + 3 + 1;  // 4 new answers outnumber the old set's 3
    for (std::uint64_t f = 4; f <= kFirstOk + 4; ++f) {
      ASSERT_NE(track.window(tc, frame_at(f), &w), nullptr) << "frame " << f;
      EXPECT_EQ(track.observe(tc, frame_at(f), answer(SeamStatus::kOk, 0.0), features).status,
                f < kFirstOk ? SeamStatus::kLowQuality : SeamStatus::kOk)
          << "frame " << f;
    }
  }
}

// A refused answer whose geometry accepted its reading evidences its
// agreeing set's gap (the set's gap prior), unless most columns beside the
// seam were lost (q_support below SeamTrack::kMinAcceptedSupport): three
// refused readings of a wide gap agreeing alike (not within
// kConsensusTightGapMm) give the window alone then; with the support, the
// prior.
TEST(Tracking, ARefusedAnswerThatLostItsSupportDoesNotEvidenceTheGap) {
  constexpr std::int64_t kPeriodNs = 4'000'000;  // 250 Hz
  // Wide readings (seed 34's: 0.91, 0.98, 0.89 mm) that agree within the
  // consensus tolerance, spread beyond kConsensusTightGapMm.
  constexpr double kGaps[] = {0.91, 0.98, 0.89};
  static_assert(kGaps[1] - kGaps[2] > TrackingConfig::kConsensusTightGapMm);
  constexpr double kLostSupport = 0.36;  // seed 34, sequence 2, frame 15
  TrackingConfig tc;
  tc.gap_prior = true;
  for (const double support : {kLostSupport, 1.0}) {
    SeamTrack track;
    vision::SeamWindow w;
    for (std::uint64_t f = 1; f <= 3; ++f) {
      TrackFrame tf;
      tf.frame = f;
      tf.t_start_ns = static_cast<std::int64_t>(f) * kPeriodNs;
      tf.max_gap_mm = 1.05;
      (void)track.window(tc, tf, &w);
      SeamMeasurement m;
      m.status = SeamStatus::kLowQuality;
      m.p_S = Eigen::Vector3d(0.0, kSeamYMm, 0.0);
      m.gap_mm = kGaps[f - 1];
      vision::SeamFeatures features;  // frame 3: accepted by its geometry
      features.q_geometry = f == 3 ? 0.91 : 0.0;
      features.q_support = support;
      (void)track.observe(tc, tf, m, features);
    }
    TrackFrame next;
    next.frame = 4;
    next.t_start_ns = 4 * kPeriodNs;
    next.max_gap_mm = 1.05;
    const vision::SeamWindow* got = track.window(tc, next, &w);
    ASSERT_NE(got, nullptr) << "support " << support;
    EXPECT_EQ(got->has_prior(), support >= SeamTrack::kMinAcceptedSupport) << "support " << support;
  }
}

// A narrower stretch read at a set's gap withholds the set's gap prior
// (ConsensusTrack::narrower_at_the_gap): three refused readings widened
// alike (a lit wall or a dropout that stays beside a 0.52 mm gap: 0.82-0.84
// mm, within kConsensusTightGapMm, their seam points half the widening
// off) agree on a line; an answer that saw the 0.52 mm stretch at the seam
// is left out of their set by the gap tolerance. Its reading withholds the
// prior (the window stays); a reading of no gap (a step seen) does not.
// Where the set holds an accepted answer, one narrower reading does not
// withhold it (a ghost inside the gap), the same narrower stretch read
// twice does.
TEST(Tracking, ANarrowerStretchAtTheGapWithholdsAWidenedSetsPrior) {
  constexpr std::int64_t kPeriodNs = 10'000'000;  // TrackingHard's period
  constexpr double kGap = 0.52;
  constexpr double kWideGaps[] = {0.83, 0.84, 0.82};
  static_assert(kWideGaps[1] - kWideGaps[2] <= TrackingConfig::kConsensusTightGapMm);
  constexpr double kWideOffMm = 0.5 * (0.83 - kGap);  // the widened stretch's centre
  TrackingConfig tc;
  tc.gap_prior = true;
  const auto t_at = [&](std::uint64_t f) { return static_cast<std::int64_t>(f) * kPeriodNs; };
  // narrower: the gaps of the answers read before the widened ones, at
  // the seam; accepted: whether the widened set's last answer was
  // accepted by its geometry. Returns whether frame 6's window has a prior.
  const auto prior_with = [&](std::initializer_list<double> narrower, bool accepted) {
    ConsensusTrack c;
    std::uint64_t f = 1;
    for (const double g : narrower) {
      c.add(f, t_at(f), kSeamYMm, g, false, false);
      ++f;
    }
    for (int i = 0; i < 3; ++i, ++f)
      c.add(f, t_at(f), kSeamYMm + kWideOffMm, kWideGaps[i], accepted && i == 2, false);
    vision::SeamWindow w;
    const vision::SeamWindow* got = c.window(tc, f, t_at(f), &w);
    EXPECT_NE(got, nullptr);
    if (got == nullptr) return false;
    EXPECT_NEAR(got->center_y_mm, kSeamYMm + kWideOffMm, 0.01);
    if (got->has_prior()) {
      EXPECT_NEAR(got->expected_gap_mm, 0.83, 0.01);
    }
    return got->has_prior();
  };
  EXPECT_TRUE(prior_with({}, false)) << "the widened readings alone: their prior";
  EXPECT_FALSE(prior_with({kGap}, false)) << "a narrower stretch at the gap did not withhold it";
  EXPECT_TRUE(prior_with({0.0}, false)) << "a step seen (no gap) withheld it";
  EXPECT_TRUE(prior_with({kGap}, true)) << "one narrower reading withheld an accepted set's prior";
  EXPECT_FALSE(prior_with({kGap, kGap + 0.01}, true))
      << "the narrower stretch read twice did not withhold an accepted set's prior";
}

// An ok answer measured in the window of an agreeing set that holds no
// accepted answer and passes no gap prior (refused readings that agree on
// a line, their gaps spread) is refused by the track (low_quality): such a
// set says nothing that it is the seam, and a fixed junction elsewhere (a
// dropout's edge on a plate) that the search over the whole ROI finds as
// good as the seam lines up three times while the seam drifts slowly; the
// window then settles the ambiguity there (TrackingHard, busy host, seed
// 43, sequence 0, frame 54: ok 3.7 mm off). With one answer of the set
// accepted by its geometry the answer stays ok.
TEST(Tracking, AnOkAnswerInTheWindowOfAnUnevidencedSetIsRefused) {
  constexpr std::int64_t kPeriodNs = 10'000'000;  // TrackingHard's period
  // Refused readings that agree within the consensus tolerance, spread
  // beyond kConsensusTightGapMm (no prior from them alone).
  constexpr double kGaps[] = {0.41, 0.48, 0.39};
  static_assert(kGaps[1] - kGaps[2] > TrackingConfig::kConsensusTightGapMm);
  TrackingConfig tc;
  tc.gap_prior = true;
  const auto frame_at = [&](std::uint64_t f) {
    TrackFrame tf;
    tf.frame = f;
    tf.t_start_ns = static_cast<std::int64_t>(f) * kPeriodNs;
    tf.max_gap_mm = 1.05;
    return tf;
  };
  for (const bool accepted : {false, true}) {
    SeamTrack track;
    vision::SeamWindow w;
    for (std::uint64_t f = 1; f <= 3; ++f) {
      (void)track.window(tc, frame_at(f), &w);
      SeamMeasurement m;
      m.status = SeamStatus::kLowQuality;
      m.p_S = Eigen::Vector3d(0.0, kSeamYMm, 0.0);
      m.gap_mm = kGaps[f - 1];
      vision::SeamFeatures features;  // frame 3: accepted by its geometry, or not
      features.q_geometry = accepted && f == 3 ? 0.9 : 0.0;
      features.q_support = 1.0;
      (void)track.observe(tc, frame_at(f), m, features);
    }
    const vision::SeamWindow* got = track.window(tc, frame_at(4), &w);
    ASSERT_NE(got, nullptr) << "accepted " << accepted;
    ASSERT_TRUE(track.window_from_agreeing());
    EXPECT_EQ(got->has_prior(), accepted);
    SeamMeasurement m;
    m.status = SeamStatus::kOk;
    m.quality = 0.7;
    m.p_S = Eigen::Vector3d(0.0, kSeamYMm, 0.0);
    m.gap_mm = 0.42;
    const SeamMeasurement judged = track.observe(tc, frame_at(4), m, vision::SeamFeatures{});
    EXPECT_EQ(judged.status, accepted ? SeamStatus::kOk : SeamStatus::kLowQuality)
        << "accepted " << accepted;
  }
}

}  // namespace
}  // namespace seamtrack::firmware::test
