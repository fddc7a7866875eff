// Hard butt joints as the daemon tracks them: a butt seam seen frame after
// frame as the robot moves along it, replayed into seamtrackd with tracking
// on (vision.tracking, gap_prior: true) and, beside it, the same frames with
// tracking off. Scenes drawn at random with a fixed seed
// (SEAMTRACK_VISION_SEED=N draws another sample: an out-of-sample check;
// the asserted figures belong to the default seed).
//
// Ranges, per sequence (those of tests/vision/butt_tilt_test.cpp's tilted
// sets): seam normal tilt |alpha| <= 25 deg, gap 0..1 mm, mismatch
// -0.5..+0.5 mm, seam point y_S -4..4 mm, z_S -2.5..3 mm, stripe sigma
// 1.0..2.0 px, peak 0.6..0.95 of full scale, walls diffuse or bright (every
// surface 1/sin|alpha| times brighter, capped at 3), the hard preset with
// fresh artefacts per frame (the frame index mixed into every seed). Along
// the seam, per frame: y_S moves by a lateral velocity of at most
// kMaxYStepMm per frame that changes by up to +-kYAccelMm per frame (it
// turns back at the range's ends); z_S drifts by up to +-kZStepMm, the gap
// and the mismatch by up to +-kGapStepMm, alpha by up to +-kAlphaStepDeg
// (uniform steps, clamped to the ranges).
//
// Per sequence and over all: frames, measurable frames, ok, wrong (ok and
// more than kWrongMm off the truth, or ok where the truth flags the frame),
// seam RMS (worse of y, z) and max over the right ok frames, printed as
// [tracking-hard] lines. The census of the measurable frames
// (tests/vision/butt_census.hpp: ok, wrong, refused within 25 um by the gate
// that refused it, ...) is printed as [tracking-hard-census] lines; it needs
// the pipeline's detail, which the daemon does not send, so the test
// replays the daemon's tracking on the same frames in process (the same
// windows from the RESULTs' frame numbers and acquisition starts, with the
// daemon's own SeamTrack) and checks that every frame's answer is the
// daemon's. One
// more run, in process only: with a near-perfect prior from the truth (what
// the seam search gives where a track confirms the seam); and one with the
// daemon's track on evenly spaced triggers (what the track gives free of
// the host's scheduling: the asserted tracking figure); and one with the
// daemon's track on a busy host, seeded (busy_schedule: triggers answered
// BUSY in bursts, late acquisition starts). With
// SEAMTRACK_KEEP_FRAMES set the replay folders stay (tracking_hard_<s>_<pid>
// under the test's temporary directory) for a look at a frame (`seamtrack
// process --overlay`).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "../vision/butt_census.hpp"
#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/firmware/seam_track.hpp"
#include "seamtrack/sim/render.hpp"
#include "seamtrack/sim/workpiece.hpp"
#include "seamtrack/vision/pipeline.hpp"
#include "test_support.hpp"

namespace seamtrack::firmware::test {
namespace {

using net::ResultStatus;

constexpr double kDeg = M_PI / 180.0;
constexpr std::uint64_t kDefaultSeed = 20;  // committed: what CI asserts
constexpr int kSequences = 4;
constexpr int kFramesPerSequence = 60;
// The ranges (butt_tilt_test.cpp's tilted sets).
constexpr double kMaxAlphaDeg = 25.0;
constexpr double kMaxGapMm = 1.0;
constexpr double kMaxMismatchMm = 0.5;
constexpr double kMinYMm = -4.0, kMaxYMm = 4.0;
constexpr double kMinZMm = -2.5, kMaxZMm = 3.0;
// The drift along the seam, per frame.
constexpr double kMaxYStepMm = 0.05;    // the lateral velocity's bound
constexpr double kYAccelMm = 0.005;     // its change per frame, at most
constexpr double kZStepMm = 0.01;       // depth
constexpr double kGapStepMm = 0.004;    // gap and mismatch
constexpr double kAlphaStepDeg = 0.15;  // tilt
// vision.max_gap_mm (SeamParams::max_gap_mm): the widest gap drawn plus two
// columns (2 x 25.4 um), as butt_tilt_test.cpp's kGapSpecMm.
constexpr double kGapSpecMm = kMaxGapMm + 0.05;
constexpr double kWrongMm = 0.1;  // "silent wrong answer": ok but farther off than this
// The tracking keys (firmware/README.md, "Tracking"): the defaults, and the
// track's gap prior on.
constexpr double kHalfWidthMm = 1.0;
constexpr int kMaxAgeFrames = 25;
// The robot's trigger period. The replay camera (pace: virtual) starts a
// frame when its trigger arrives; the robot side sends the next trigger
// only once the last RESULT is in, so the period only has to exceed one
// frame's round trip (replay read, vision, result: a few milliseconds on a
// loaded 2-core host). What the track sees is the motion per frame; the
// period sets how much a late trigger (the host's scheduling) distorts the
// per-time velocity: 1 ms late is 10 % of a frame's motion here.
constexpr std::chrono::milliseconds kTriggerPeriod{10};

std::uint64_t seed_from_env() {
  const char* v = std::getenv("SEAMTRACK_VISION_SEED");
  return v ? std::strtoull(v, nullptr, 10) : kDefaultSeed;
}

// One frame of a sequence: its scenario and ground truth.
struct SeqFrame {
  cv::Mat image;
  sim::GroundTruth truth;
  sim::Scenario scenario;  // as rendered (SEAMTRACK_VISION_POINTS prints it)
  double y_mm = 0.0, z_mm = 0.0, alpha_deg = 0.0;  // the seam's placement in S
};

// A sequence drawn from the ranges; a draw whose seam leaves the field of
// view on some frame (the renderer refuses it) is drawn again.
std::vector<SeqFrame> draw_sequence(const SensorModel& sensor, std::mt19937_64& rng, int frames,
                                    std::uint64_t first_frame_index) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const auto in = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  for (;;) {
    sim::Scenario sc;
    sc.name = "tracking_hard";
    sim::Workpiece& w = sc.workpiece;
    w.joint = JointType::kButt;
    double gap = in(0.0, kMaxGapMm), mis = in(-kMaxMismatchMm, kMaxMismatchMm);
    double alpha = in(-kMaxAlphaDeg, kMaxAlphaDeg);
    const bool bright = u(rng) < 0.5;
    double y = in(kMinYMm, kMaxYMm), z = in(kMinZMm, kMaxZMm);
    double v = in(-kMaxYStepMm, kMaxYStepMm);
    sc.options.stripe.sigma_px = in(1.0, 2.0);
    sc.options.stripe.peak_fs = in(0.6, 0.95);
    sim::Artefacts& a = sc.options.artefacts;
    sim::apply_preset(a, sim::ArtefactPreset::kHard);
    std::uniform_int_distribution<std::uint64_t> seeds;
    a.read_noise.seed = seeds(rng);
    a.shot_noise.seed = seeds(rng);
    a.speckle.seed = seeds(rng);
    a.background.seed = seeds(rng);
    a.ghost.seed = seeds(rng);
    a.spatter.seed = seeds(rng);
    a.dropouts.seed = seeds(rng);
    std::vector<SeqFrame> out;
    bool seen = true;
    for (int k = 0; k < frames && seen; ++k) {
      if (k > 0) {
        v = std::clamp(v + in(-kYAccelMm, kYAccelMm), -kMaxYStepMm, kMaxYStepMm);
        if (y + v < kMinYMm || y + v > kMaxYMm) v = -v;  // turns back at the range's end
        y += v;
        z = std::clamp(z + in(-kZStepMm, kZStepMm), kMinZMm, kMaxZMm);
        gap = std::clamp(gap + in(-kGapStepMm, kGapStepMm), 0.0, kMaxGapMm);
        mis = std::clamp(mis + in(-kGapStepMm, kGapStepMm), -kMaxMismatchMm, kMaxMismatchMm);
        alpha = std::clamp(alpha + in(-kAlphaStepDeg, kAlphaStepDeg), -kMaxAlphaDeg, kMaxAlphaDeg);
      }
      w.gap_mm = gap;
      w.mismatch_mm = mis;
      w.optics.diffuse =
          bright ? std::min(3.0, 1.0 / std::max(std::sin(std::abs(alpha * kDeg)), 1e-3)) : 1.0;
      sc.placement.T_B_W = sim::place_seam_T_S_W(w, Eigen::Vector3d(0.0, y, z), alpha * kDeg);
      sc.options.frame_index = first_frame_index + static_cast<std::uint64_t>(k);
      try {
        sim::RenderResult r = sim::render(sensor, sc);
        out.push_back({r.image, r.truth, sc, y, z, alpha});
      } catch (const ConfigError&) {
        seen = false;  // the seam left the field of view: draw again
      }
    }
    if (seen) return out;
  }
}

std::filesystem::path replay_dir(const std::string& name) {
  // The process id in the name: runs of the test side by side (two
  // builds, two seeds) do not overwrite each other's frames.
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / (name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

std::string frame_file(int k) {
  char name[32];
  std::snprintf(name, sizeof name, "frame%03d.png", k);
  return name;
}

std::string replay_yaml(const std::filesystem::path& dir, bool tracking) {
  return "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1]}\n"
         "realtime: {policy: off}\n"
         "camera:\n"
         "  backend: replay\n"
         "  replay: {folder: " +
         dir.string() +
         ", pace: virtual, loop: false}\n"
         "vision: {max_gap_mm: " +
         std::to_string(kGapSpecMm) +
         ", tracking: {half_width_mm: " + std::to_string(tracking ? kHalfWidthMm : 0.0) +
         ", max_age_frames: " + std::to_string(kMaxAgeFrames) + ", gap_prior: true}}\n";
}

// The robot side: one trigger per period, each after the last RESULT.
std::vector<net::Result> run(const DaemonConfig& cfg, int frames) {
  Daemon d(cfg);
  d.start();
  Client robot(kLoopback, kLoopback, d.local_address().port);
  std::vector<net::Result> out;
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < frames; ++k) {
    std::this_thread::sleep_until(t0 + k * kTriggerPeriod);
    if (!robot.trigger(static_cast<std::uint32_t>(k + 1), k)) break;
    const auto r = robot.receive<net::Result>();
    if (!r) break;
    out.push_back(*r);
  }
  d.stop();
  return out;
}

// The ledger of the track's losses: each measurable frame the truth's
// prior makes ok and the daemon's track (even triggers) does not, by what
// the track's window was on it; and the frames the track makes ok that the
// truth's prior does not (gained). A window's centre farther than
// kLedgerOffMm from the seam is off it; a gap prior farther than half its
// own tolerance (SeamWindow::kPriorGapTolMm + 10 %) from the truth's gap is
// off; a gap prior neither off nor centred off is near the truth's.
enum LedgerClass {
  kLedgerBeforeFirstWindow,  // no window yet in this sequence (its first frames)
  kLedgerNoWindowAfter,      // no window, after one (the track dropped)
  kLedgerNoPriorOnSeam,      // a window without a gap prior, centred on the seam
  kLedgerNoPriorOffSeam,     // ... centred off it
  kLedgerPriorOffSeam,       // a gap prior whose window is centred off the seam
  kLedgerPriorGapOff,        // a gap prior whose gap is off
  kLedgerPriorNear,          // a gap prior near the truth's, the answer refused all the same
  kLedgerCount
};
constexpr const char* kLedgerNames[kLedgerCount] = {"no window before the sequence's first",
                                                    "no window after one",
                                                    "window without gap prior on the seam",
                                                    "window without gap prior off the seam",
                                                    "gap prior off the seam",
                                                    "gap prior's gap off",
                                                    "gap prior near the truth's"};
constexpr double kLedgerOffMm = 0.1;  // kWrongMm: a window centred farther off is not the seam's
struct Ledger {
  int lost[kLedgerCount] = {};
  int lost_ok_track = 0;  // of them, windows from the ok results' track
  int gained = 0;
  void add(const Ledger& o) {
    for (int c = 0; c < kLedgerCount; ++c) lost[c] += o.lost[c];
    lost_ok_track += o.lost_ok_track;
    gained += o.gained;
  }
  std::string text() const {
    int n = 0;
    for (const int v : lost) n += v;
    std::string t = "lost " + std::to_string(n) + " (";
    for (int c = 0; c < kLedgerCount; ++c)
      t += std::string(c ? ", " : "") + kLedgerNames[c] + " " + std::to_string(lost[c]);
    return t + "; windows from the ok results' track " + std::to_string(lost_ok_track) +
           "), gained " + std::to_string(gained);
  }
};

struct Figures {
  Ledger ledger;
  vision::test::Census census;
  int frames = 0, measurable = 0, ok = 0, wrong = 0, flagged_ok = 0, n = 0;
  int no_seam = 0, low_quality = 0, other = 0;
  int mirror_differs = 0;       // frames whose in-process answer is not the daemon's
  int windowed = 0, prior = 0;  // frames measured in a track's window, with its gap prior
  int busy = 0;                 // trigger slots answered BUSY (kTrackingBusy)
  double s2_y = 0.0, s2_z = 0.0, max_err = 0.0;
  double flagged_max_err = 0.0;  // the farthest ok answer on a flagged frame, mm
  double ok_fraction() const { return measurable ? static_cast<double>(ok) / measurable : 0.0; }
  double rms_mm() const { return n ? std::sqrt(std::max(s2_y, s2_z) / n) : 0.0; }
  void add(const Figures& o) {
    for (int c = 0; c < vision::test::kClassCount; ++c) census.n[c] += o.census.n[c];
    for (int g = 0; g < vision::test::kGateCount; ++g) census.gate[g] += o.census.gate[g];
    census.measurable += o.census.measurable;
    frames += o.frames;
    measurable += o.measurable;
    ok += o.ok;
    wrong += o.wrong;
    flagged_ok += o.flagged_ok;
    n += o.n;
    no_seam += o.no_seam;
    low_quality += o.low_quality;
    other += o.other;
    ledger.add(o.ledger);
    mirror_differs += o.mirror_differs;
    windowed += o.windowed;
    prior += o.prior;
    busy += o.busy;
    s2_y += o.s2_y;
    s2_z += o.s2_z;
    max_err = std::max(max_err, o.max_err);
    flagged_max_err = std::max(flagged_max_err, o.flagged_max_err);
  }
};

// A near-perfect track's prior, from the truth (butt_tilt_test.cpp's
// track_prior, the [accuracy-track] lines' prior): the window centred
// within +-kTruthOffsetMm of the truth's y_S, sigma kTruthSigmaMm, the gap
// within +-kTruthGapErr (relative) of the truth's; deterministic per frame.
// What the seam search gives where the track confirms the seam: the figure
// the daemon's own track is measured against.
constexpr double kTruthOffsetMm = 0.02;
constexpr double kTruthSigmaMm = 0.03;
constexpr double kTruthGapErr = 0.05;
double frac(double x) {
  return x - std::floor(x);
}
vision::SeamWindow truth_prior(const sim::GroundTruth& gt, std::size_t k) {
  const auto x = static_cast<double>(k);
  vision::SeamWindow w{
      gt.seam.p_S_mm.y() + kTruthOffsetMm * (2.0 * frac(x * 0.3819660113 + 0.41) - 1.0),
      kHalfWidthMm};
  w.expected_gap_mm =
      gt.seam.gap_mm * (1.0 + kTruthGapErr * (2.0 * frac(x * 0.1415926536 + 0.29) - 1.0));
  w.center_sigma_mm = kTruthSigmaMm;
  return w;
}

// kTrackingEven: the daemon's track in process, its triggers exactly
// kTriggerPeriod apart (frame k+1 starts at k periods): what the track
// gives without the host's scheduling in its time stamps, deterministic.
// kTrackingBusy: the daemon's track in process on a busy host, seeded
// (busy_schedule): triggers on the same slots, a fraction of them answered
// BUSY and the others' acquisition starts late.
enum class Mode { kTracking, kAlone, kTruthPrior, kTrackingEven, kTrackingBusy };
constexpr int kModes = 5;
constexpr const char* kModeNames[] = {"tracking", "alone", "truth's prior",
                                      "tracking, even triggers", "tracking, busy host"};

// A busy host, as the daemon meets it (firmware/src/daemon.cpp, the trigger
// thread): a trigger that arrives while the camera is still marked busy
// (the last frame not read out) or with no free frame buffer (the vision
// thread behind) is answered BUSY at once: no acquisition, no frame number
// (frames_started counts started frames only), nothing for the track. The
// robot moves on, so that slot's scene is never seen. Per sequence, a
// fraction kMinBusyFraction..kMaxBusyFraction of the kTriggerPeriod slots
// is answered busy, in bursts of 1..kMaxBusyBurst slots (a host busy for
// a while drops consecutive triggers); each started frame's acquisition
// starts 0..kMaxStartLate periods after its slot (the trigger thread woken
// late), its scene the slot's (as the replay camera gives it the daemon:
// the late start distorts the track's time stamps, as in the daemon's own
// runs on a loaded host). Seeded by the test's seed and the sequence,
// apart from the scenes' draw (every mode sees the same frames).
constexpr double kMinBusyFraction = 0.1;
constexpr double kMaxBusyFraction = 0.3;
constexpr int kMaxBusyBurst = 4;
constexpr double kMaxStartLate = 0.3;
struct BusySchedule {
  std::vector<bool> busy;      // per slot: answered BUSY
  std::vector<Nanos> late_ns;  // per slot: its acquisition start after the slot
};
BusySchedule busy_schedule(std::uint64_t seed, int sequence, int slots) {
  std::mt19937_64 rng(seed * 7919u + static_cast<std::uint64_t>(sequence) * 104729u + 17u);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double fraction = kMinBusyFraction + (kMaxBusyFraction - kMinBusyFraction) * u(rng);
  // Bursts of mean length (1 + kMaxBusyBurst) / 2 started with probability
  // p per free slot give the fraction p L / (1 + p L).
  const double mean_burst = 0.5 * (1.0 + kMaxBusyBurst);
  const double p = fraction / ((1.0 - fraction) * mean_burst);
  std::uniform_int_distribution<int> burst(1, kMaxBusyBurst);
  const Nanos period = std::chrono::duration_cast<std::chrono::nanoseconds>(kTriggerPeriod).count();
  BusySchedule b;
  b.busy.assign(static_cast<std::size_t>(slots), false);
  b.late_ns.assign(static_cast<std::size_t>(slots), 0);
  for (int k = 1; k < slots; ++k) {  // the first trigger meets an idle camera
    if (u(rng) < p) {
      for (int n = burst(rng); n > 0 && k < slots; --n, ++k)
        b.busy[static_cast<std::size_t>(k)] = true;
      --k;
    }
  }
  for (int k = 0; k < slots; ++k)
    b.late_ns[static_cast<std::size_t>(k)] =
        static_cast<Nanos>(kMaxStartLate * static_cast<double>(period) * u(rng));
  return b;
}

// The daemon's RESULTs of one sequence into its figures (kTracking,
// kAlone); the census from the in-process replay of the same frames (with
// the daemon's track when tracking). kTruthPrior, kTrackingEven: no daemon
// (rs empty), the in-process answers with the truth's prior, or with the
// daemon's track on evenly spaced triggers.
// truth_ok: per frame of the sequence, whether the truth's prior made it
// ok (written by kTruthPrior, read by kTrackingEven for the ledger).
// busy: kTrackingBusy's schedule.
Figures account(const std::vector<SeqFrame>& seq, const std::vector<net::Result>& rs,
                const DaemonConfig& cfg, Mode mode, int sequence, std::vector<bool>* truth_ok,
                const BusySchedule& busy) {
  const bool tracking =
      mode == Mode::kTracking || mode == Mode::kTrackingEven || mode == Mode::kTrackingBusy;
  vision::PipelineConfig pc;
  pc.sensor = cfg.sensor;
  pc.seam.joint = JointType::kButt;
  pc.seam.quality_threshold = cfg.vision.quality_threshold;
  pc.seam.max_gap_mm = cfg.vision.max_gap_mm;
  vision::Pipeline pipeline(pc);
  vision::PipelineDetail d(pipeline);
  SeamTrack track;  // the daemon's own (firmware/include/seamtrack/firmware/seam_track.hpp)
  const TrackingConfig& tc = cfg.vision.tracking;
  Figures f;
  const auto ok_status = static_cast<std::uint8_t>(ResultStatus::kOk);
  const bool in_process =
      mode == Mode::kTruthPrior || mode == Mode::kTrackingEven || mode == Mode::kTrackingBusy;
  const std::size_t frames = in_process ? seq.size() : rs.size();
  if (mode == Mode::kTruthPrior) truth_ok->assign(frames, false);
  bool had_window = false;    // a window on an earlier frame of the sequence
  std::uint64_t started = 0;  // kTrackingBusy: frames started (the daemon's frame numbers)
  for (std::size_t k = 0; k < frames; ++k) {
    const sim::GroundTruth& gt = seq[k].truth;
    if (mode == Mode::kTrackingBusy && busy.busy[k]) {
      ++f.busy;  // answered BUSY: no frame, the track untouched
      continue;
    }
    ++f.frames;
    vision::SeamWindow w;
    const vision::SeamWindow* wp = nullptr;
    TrackFrame tf;  // the daemon's preset and ROI stay the same over a run
    tf.max_gap_mm = cfg.vision.max_gap_mm;
    if (mode == Mode::kTruthPrior) {
      w = truth_prior(gt, k);
      wp = &w;
    } else if (tracking) {
      // The daemon's frame_window: the agreeing answers' window where they
      // give one, else the ok results' track's.
      if (in_process) {
        tf.t_start_ns =
            static_cast<Nanos>(k) *
            std::chrono::duration_cast<std::chrono::nanoseconds>(kTriggerPeriod).count();
        tf.frame = k + 1;
        if (mode == Mode::kTrackingBusy) {
          tf.t_start_ns += busy.late_ns[k];
          tf.frame = ++started;
        }
      } else {
        tf.t_start_ns = rs[k].t_rx_ns + rs[k].start_offset_ns;
        tf.frame = rs[k].frame;
      }
      wp = track.window(tc, tf, &w);
    }
    const ConsensusTrack::SetInfo set = tracking && track.window_from_agreeing()
                                            ? track.agreeing().held_set()
                                            : ConsensusTrack::SetInfo{};
    SeamMeasurement m = pipeline.process(seq[k].image, gt.roi, &d, wp);
    if (tracking) m = track.observe(tc, tf, m, d.features);  // the daemon's answer
    net::Result r;  // the daemon's answer, or (in process) the in-process one
    if (in_process) {
      r.status = static_cast<std::uint8_t>(m.status);
      r.p_S_mm = {m.p_S.x(), m.p_S.y(), m.p_S.z()};
    } else {
      r = rs[k];
    }
    const bool same =
        static_cast<std::uint8_t>(m.status) == r.status &&
        (m.status != SeamStatus::kOk || (m.p_S.y() == r.p_S_mm[1] && m.p_S.z() == r.p_S_mm[2]));
    if (!same) ++f.mirror_differs;
    const bool before_first_window = !had_window;
    had_window = had_window || wp != nullptr;
    if (wp) ++f.windowed;
    if (wp && wp->center_sigma_mm > 0.0) ++f.prior;
    if (!gt.seam.visible || gt.expect_flag) {
      if (r.status == ok_status && gt.expect_flag) {
        ++f.flagged_ok;
        f.flagged_max_err = std::max(
            f.flagged_max_err,
            std::hypot(r.p_S_mm[1] - gt.seam.p_S_mm.y(), r.p_S_mm[2] - gt.seam.p_S_mm.z()));
      }
      continue;
    }
    ++f.measurable;
    if (r.status == static_cast<std::uint8_t>(ResultStatus::kNoSeam)) ++f.no_seam;
    if (r.status == static_cast<std::uint8_t>(ResultStatus::kLowQuality)) ++f.low_quality;
    if (r.status != ok_status && r.status != static_cast<std::uint8_t>(ResultStatus::kNoSeam) &&
        r.status != static_cast<std::uint8_t>(ResultStatus::kLowQuality))
      ++f.other;
    if (mode == Mode::kTruthPrior) (*truth_ok)[k] = r.status == ok_status;
    if (mode == Mode::kTrackingEven && (*truth_ok)[k] && r.status != ok_status) {
      const bool off = wp && std::abs(wp->center_y_mm - gt.seam.p_S_mm.y()) > kLedgerOffMm;
      LedgerClass c = kLedgerPriorNear;
      if (!wp) {
        c = before_first_window ? kLedgerBeforeFirstWindow : kLedgerNoWindowAfter;
      } else if (!wp->has_prior()) {
        c = off ? kLedgerNoPriorOffSeam : kLedgerNoPriorOnSeam;
      } else if (off) {
        c = kLedgerPriorOffSeam;
      } else if (std::abs(wp->expected_gap_mm - gt.seam.gap_mm) >
                 0.5 * (vision::SeamWindow::kPriorGapTolMm + 0.1 * gt.seam.gap_mm)) {
        c = kLedgerPriorGapOff;
      }
      ++f.ledger.lost[c];
      if (wp && !track.window_from_agreeing()) ++f.ledger.lost_ok_track;
    }
    if (mode == Mode::kTrackingEven && !(*truth_ok)[k] && r.status == ok_status) ++f.ledger.gained;
    if (r.status == ok_status) {
      ++f.ok;
      const double ey = r.p_S_mm[1] - gt.seam.p_S_mm.y(), ez = r.p_S_mm[2] - gt.seam.p_S_mm.z();
      if (std::hypot(ey, ez) > kWrongMm) {
        ++f.wrong;
      } else {
        f.s2_y += ey * ey;
        f.s2_z += ez * ez;
        f.max_err = std::max({f.max_err, std::abs(ey), std::abs(ez)});
        ++f.n;
      }
    }
    const vision::test::CensusClass c =
        vision::test::census_add(f.census, m, d, gt, kWrongMm, kGapSpecMm);
    if (std::getenv("SEAMTRACK_VISION_CENSUS")) {
      std::printf(
          "[tracking-hard-frame] %s sequence %d k %zu gap %.3f mis %+.3f alpha %+.1f: %s err %.4f "
          "q %.2f (fit %.2f cov %.2f dir %.2f) "
          "window %s prior %s (geometry %.2f unique %.2f support %.2f clutter %.2f from "
          "track %d dropout %.3f room %.2f wall %d ray %.3f) gap read %.3f; window off %+.3f, gap "
          "prior off %+.3f, sigma "
          "%.3f, from %s (set %d, accepted %d, from track %d)\n",
          kModeNames[static_cast<int>(mode)], sequence, k, gt.seam.gap_mm, gt.seam.mismatch_mm,
          gt.seam.alpha_rad / kDeg, vision::test::kClassNames[c],
          std::hypot(m.p_S.y() - gt.seam.p_S_mm.y(), m.p_S.z() - gt.seam.p_S_mm.z()), m.quality,
          d.features.q_fit, d.features.q_coverage, d.features.q_direction, wp ? "yes" : "no",
          wp && wp->center_sigma_mm > 0.0 ? "yes" : "no", d.features.q_geometry,
          d.features.q_unique, d.features.q_support, d.features.gap_clutter_points,
          d.features.gap_from_track ? 1 : 0, d.features.dropout_evidence_mm,
          d.features.butt_geometry.dropout_room, d.features.gap_wall ? 1 : 0,
          d.features.wall_ray_edge_mm, m.gap_mm, wp ? wp->center_y_mm - gt.seam.p_S_mm.y() : 0.0,
          wp && wp->center_sigma_mm > 0.0 ? wp->expected_gap_mm - gt.seam.gap_mm : 0.0,
          wp ? wp->center_sigma_mm : 0.0,
          !tracking ? "-" : (track.window_from_agreeing() ? "agreeing" : "ok-track"), set.members,
          set.accepted, set.from_track);
    }
    // SEAMTRACK_VISION_FRAME="s k": sequence s's frame k listed too.
    const char* named = std::getenv("SEAMTRACK_VISION_FRAME");
    const bool this_frame =
        named && std::string(named) == std::to_string(sequence) + " " + std::to_string(k);
    if (const char* around = std::getenv("SEAMTRACK_VISION_POINTS");
        around && (c == vision::test::kClassWrong || this_frame)) {
      // A wrong answer's (or the named frame's) segments and its profile points within N columns
      // (SEAMTRACK_VISION_POINTS=N) of the truth's seam column, beside the
      // rendered truth of their columns (the lit and seen surface point).
      const double half = std::max(1.0, std::atof(around));
      std::printf("   truth seam column %.1f p_S (%.4f %.4f); features %d %d\n", gt.seam.column,
                  gt.seam.p_S_mm.y(), gt.seam.p_S_mm.z(), d.features.seg[0], d.features.seg[1]);
      // The scene, exactly (to render it again elsewhere: a unit test).
      const SeqFrame& sf = seq[k];
      const sim::Artefacts& ar = sf.scenario.options.artefacts;
      std::printf(
          "   scene gap %.17g mis %.17g diffuse %.17g y %.17g z %.17g alpha_deg %.17g sigma %.17g "
          "peak %.17g frame_index %llu seeds %llu %llu %llu %llu %llu %llu %llu\n",
          sf.scenario.workpiece.gap_mm, sf.scenario.workpiece.mismatch_mm,
          sf.scenario.workpiece.optics.diffuse, sf.y_mm, sf.z_mm, sf.alpha_deg,
          sf.scenario.options.stripe.sigma_px, sf.scenario.options.stripe.peak_fs,
          static_cast<unsigned long long>(sf.scenario.options.frame_index),
          static_cast<unsigned long long>(ar.read_noise.seed),
          static_cast<unsigned long long>(ar.shot_noise.seed),
          static_cast<unsigned long long>(ar.speckle.seed),
          static_cast<unsigned long long>(ar.background.seed),
          static_cast<unsigned long long>(ar.ghost.seed),
          static_cast<unsigned long long>(ar.spatter.seed),
          static_cast<unsigned long long>(ar.dropouts.seed));
      for (int i = 0; i < d.segments.count; ++i) {
        const vision::Segment& g = d.segments.seg[static_cast<std::size_t>(i)];
        std::printf("   seg %d [%d..%d] col %.0f..%.0f dir %+.3f %+.3f rms %.4f len %.3f\n", i,
                    g.first, g.last, d.profile.column[static_cast<std::size_t>(g.first)],
                    d.profile.column[static_cast<std::size_t>(g.last)], g.dir.x(), g.dir.y(),
                    g.rms_mm, g.length_mm());
      }
      for (int i = 0; i < d.profile.count; ++i) {
        const auto ui = static_cast<std::size_t>(i);
        const double col = d.profile.column[ui];
        // ...and those between the chosen plates' ends (a junction elsewhere).
        const bool between =
            d.features.seg_count >= 2 &&
            i >= d.segments.seg[static_cast<std::size_t>(d.features.seg[0])].last - 3 &&
            i <= d.segments.seg[static_cast<std::size_t>(d.features.seg[1])].first + 3;
        if (std::abs(col - gt.seam.column) > half && !between) continue;
        const auto cc = static_cast<std::size_t>(std::lround(col));
        const auto& tp = cc < gt.p_S_mm.size() ? gt.p_S_mm[cc] : std::nullopt;
        std::printf("   pt %d col %.0f row %.2f y %+.4f z %+.4f pk %.0f w %.2f | truth", i, col,
                    d.profile.row_px[ui], d.profile.y_mm[ui], d.profile.z_mm[ui],
                    d.profile.peak[ui], d.profile.width_px[ui]);
        if (tp && gt.row[cc])
          std::printf(" row %.2f y %+.4f z %+.4f%s", *gt.row[cc], tp->y(), tp->z(),
                      gt.dropout[cc] ? " dropout" : "");
        else
          std::printf(" none%s", cc < gt.dropout.size() && gt.dropout[cc] ? " dropout" : "");
        std::printf("\n");
      }
    }
  }
  return f;
}

void print(const char* what, const std::string& which, std::uint64_t seed, const Figures& f) {
  std::printf(
      "[tracking-hard] %s %s seed %llu: frames %d, measurable %d, ok %d (%.1f %%; no_seam %d, "
      "low_quality %d, other %d), wrong %d (ok on a flagged frame %d, at most %.1f um off), seam "
      "RMS %.2f um "
      "(worse of y, z), max %.2f um; in a track's window %d, with its gap prior %d; triggers "
      "answered busy %d\n",
      what, which.c_str(), static_cast<unsigned long long>(seed), f.frames, f.measurable, f.ok,
      100.0 * f.ok_fraction(), f.no_seam, f.low_quality, f.other, f.wrong, f.flagged_ok,
      1e3 * f.flagged_max_err, 1e3 * f.rms_mm(), 1e3 * f.max_err, f.windowed, f.prior, f.busy);
}

// The targets (issue 20, butt hard): >= 60 % ok, seam RMS <= 25 um, no
// silent wrong answer.
constexpr double kTargetRmsMm = 0.025;
// Asserted on the committed seed (seed 20), over all sequences. With the
// daemon's track (agreeing answers, refused ones included, give the window
// and the gap prior) on evenly spaced triggers, in process (deterministic):
// measured 54 of 225 measurable frames; the floor one frame below.
constexpr int kMinOkTrackingEvenFrames = 53;
// The daemon itself: its track's lines run over acquisition starts, so its
// windows depend on when the triggers arrived (the host's scheduling). Its
// own runs on a loaded host measured as the even triggers, and at load 8 on
// 2 cores it gave about 20 % below the even triggers' figure. The floor 43
// leaves that spread (20 % below 54), still ten times what the seam search
// gives alone (4): it fails when the daemon's track does not work.
constexpr int kMinOkTrackingFrames = 43;
// The daemon's track on a busy host (in process, deterministic: the
// seeded busy_schedule): measured 36 of 195 measurable frames started; the
// floor one frame below.
constexpr int kMinOkTrackingBusyFrames = 35;
// With the truth's prior (in process, deterministic): measured 84 of 225;
// the floor one frame below.
constexpr int kMinOkTruthPriorFrames = 83;
TEST(TrackingHard, TiltedButtSequencesReplayedWithTheTracksPrior) {
  const std::uint64_t seed = seed_from_env();
  // SEAMTRACK_TRACKING_IN_PROCESS=1: the in-process modes only (no daemon
  // runs: deterministic and faster, figures only).
  const bool in_process_only = std::getenv("SEAMTRACK_TRACKING_IN_PROCESS") != nullptr;
  const DaemonConfig probe = config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n");
  std::mt19937_64 rng(seed * 1000003u + 7u);
  Figures all[kModes];
  for (int s = 0; s < kSequences; ++s) {
    const std::vector<SeqFrame> seq = draw_sequence(
        probe.sensor, rng, kFramesPerSequence,
        static_cast<std::uint64_t>(s) * static_cast<std::uint64_t>(kFramesPerSequence));
    const std::filesystem::path dir = replay_dir("tracking_hard_" + std::to_string(s));
    for (int k = 0; k < kFramesPerSequence; ++k)
      cv::imwrite((dir / frame_file(k)).string(), seq[static_cast<std::size_t>(k)].image);
    const std::string which = "sequence " + std::to_string(s);
    std::vector<bool> truth_ok;  // per frame: ok with the truth's prior (the ledger)
    const BusySchedule busy = busy_schedule(seed, s, kFramesPerSequence);
    for (const Mode mode : {Mode::kTracking, Mode::kAlone, Mode::kTruthPrior, Mode::kTrackingEven,
                            Mode::kTrackingBusy}) {
      const auto mi = static_cast<int>(mode);
      const bool daemon = mode == Mode::kTracking || mode == Mode::kAlone;
      if (daemon && in_process_only) continue;
      const DaemonConfig cfg = config_from_yaml(replay_yaml(dir, mode != Mode::kAlone));
      std::vector<net::Result> rs;
      if (daemon) {
        rs = run(cfg, kFramesPerSequence);
        ASSERT_EQ(rs.size(), static_cast<std::size_t>(kFramesPerSequence)) << which;
      }
      const Figures f = account(seq, rs, cfg, mode, s, &truth_ok, busy);
      print(kModeNames[mi], which, seed, f);
      EXPECT_EQ(f.mirror_differs, 0)
          << which << " " << kModeNames[mi] << ": the in-process replay differs from the daemon";
      all[mi].add(f);
    }
    if (!std::getenv("SEAMTRACK_KEEP_FRAMES")) std::filesystem::remove_all(dir);
  }
  for (int mi = 0; mi < kModes; ++mi) {
    print(kModeNames[mi], "all", seed, all[mi]);
    std::printf("[tracking-hard-census] %s seed %llu: %s\n", kModeNames[mi],
                static_cast<unsigned long long>(seed),
                vision::test::census_text(all[mi].census).c_str());
  }
  std::printf(
      "[tracking-hard-ledger] seed %llu: the truth's prior ok, the track (even triggers) "
      "not: %s\n",
      static_cast<unsigned long long>(seed),
      all[static_cast<int>(Mode::kTrackingEven)].ledger.text().c_str());
  const Figures& on = all[static_cast<int>(Mode::kTracking)];
  const Figures& even = all[static_cast<int>(Mode::kTrackingEven)];
  const Figures& truth = all[static_cast<int>(Mode::kTruthPrior)];
  const Figures& busy = all[static_cast<int>(Mode::kTrackingBusy)];
  if (seed != kDefaultSeed || in_process_only) return;  // figures only
  // Zero silent wrong answers from the daemon, tracking or not (ok more
  // than kWrongMm off, or ok on a frame the truth flags). The truth's prior
  // runs in process: its ok answers on flagged frames are printed only.
  // Ok on frames the truth flags ("a dropout hides the stripe at the
  // seam"): alone none; with the track, as with the truth's prior, the
  // frames where the dropout lies inside a wide gap (0.9 mm) and both plate
  // edges are seen: ok within kWrongMm, never more of them than the truth's
  // prior passes (measured 4, and 6 with the truth's prior).
  const Figures& alone = all[static_cast<int>(Mode::kAlone)];
  EXPECT_EQ(alone.wrong + alone.flagged_ok, 0) << "alone";
  EXPECT_EQ(on.wrong, 0) << "tracking";
  EXPECT_LE(on.flagged_ok, truth.flagged_ok) << "tracking: ok on frames the truth flags";
  EXPECT_LE(on.flagged_max_err, kWrongMm) << "tracking: ok on a flagged frame, off";
  EXPECT_EQ(truth.wrong, 0);
  EXPECT_EQ(even.wrong, 0) << "tracking, even triggers";
  EXPECT_GE(even.ok, kMinOkTrackingEvenFrames);
  EXPECT_EQ(busy.wrong, 0) << "tracking, busy host";
  EXPECT_GE(busy.ok, kMinOkTrackingBusyFrames);
  EXPECT_LE(busy.rms_mm(), kTargetRmsMm);
  EXPECT_GE(on.ok, kMinOkTrackingFrames);
  EXPECT_GE(truth.ok, kMinOkTruthPriorFrames);
  EXPECT_LE(on.rms_mm(), kTargetRmsMm);
  EXPECT_LE(even.rms_mm(), kTargetRmsMm);
  EXPECT_LE(truth.rms_mm(), kTargetRmsMm);
}

}  // namespace
}  // namespace seamtrack::firmware::test
