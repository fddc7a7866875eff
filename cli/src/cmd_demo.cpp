// seamtrack demo: the whole system in simulation (docs/conventions.md, "The commands' common
// behaviour").
//
// Default procedure (teach-known, the paper's figure 3): a delay calibration
// run (1 Hz sine across a straight seam, same timing) gives DeltaT and d_net;
// then the sensor is moved along L1 -> L2 at 250 mm/s over a curved seam, the
// results are synchronised in both modes side by side, and the reconstructed
// seam is compared with the truth. The camera is the renderer + vision
// pipeline (--camera render, default) or the geometric ideal camera
// (--camera ideal). Writes seam.csv, errors.csv and seam.png into --out.
//
// Without --udp everything runs in one process (robot simulator, sensor
// timing model, renderer + vision, the robot side's tracker and sync). With
// --udp seamtrackd runs as a separate process over loopback UDP: the
// two-mode teach (its sim camera moves by the deterministic formula), or,
// with --procedure NAME, the closed-loop procedure, the daemon rendering the
// robot simulator's true pose from the pose channel (robot/README.md).
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>

#include "command.hpp"
#include "output.hpp"
#include "progress.hpp"
#include "seamtrack/calib/delay.hpp"
#include "seamtrack/cli/demo_scene.hpp"
#include "seamtrack/firmware/realtime.hpp"
#include "seamtrack/firmware/sim_pose_channel.hpp"
#include "seamtrack/robot/procedures.hpp"
#include "seamtrack/robot/sensor_client.hpp"
#include "seamtrack/robot/sim_run.hpp"
#include "seamtrack/robot/sim_step.hpp"
#include "seamtrack/sim/render.hpp"
#include "seamtrack/vision/pipeline.hpp"

namespace seamtrack::cli {
namespace {

constexpr double kCalibrationSeconds = 10.0;
constexpr double kCalibrationAmplitudeMm = 4.0;
// UDP demo's delay stage (renderer + vision, ~7 um of error on y_S): the
// lag's standard error is about sigma_y / (2 pi f A sqrt(N / 2)), 26 us with
// 2 mm for 4 s, 8 us with 4 mm for 10 s, 5 us with 5 mm for 16 s at 250 Hz
// (the weave stays 1.5 mm inside the 13 mm field of view).
constexpr double kUdpCalibrationSeconds = 16.0;
constexpr double kUdpCalibrationAmplitudeMm = 5.0;
// The weave's period: 1 Hz nominal, but NOT a whole number of 4 ms trigger
// cycles (1 s is exactly 250). The vision's error is mostly a deterministic
// function of the seam's sub-pixel position (pixel locking, ~7 um RMS); with
// a period of exactly 250 cycles every period resamples the same 250 weave
// phases, the error does not average out and aliases into a lag error that
// depends on where the trigger grid falls on the weave: +17..+33 us in
// process (same phase every run), -21..+32 us over UDP (random phase). A
// period of 250 + 0.618 cycles (golden fraction) spreads the samples over
// all phases: the renderer + vision then recover the weave's timing to
// about +-4 us (robot/README.md, delay calibration).
constexpr double kCalibrationPeriodS = (250.0 + 0.6180339887) * 4e-3;
// Closed-loop procedures: the approximately known seam of track-known, and
// teach-unknown's motion (as robot/TRAJECTORY.md's figures).
const Eigen::Vector3d kApproxShiftMm(0.3, -0.4, 0.2);
constexpr double kApproxTurnDeg = 0.3;
constexpr double kApproxStepMm = 5.0;
constexpr double kTeachUnknownAccelMmS2 = 20000.0;
constexpr double kTeachUnknownSpacingMm = 0.5;
constexpr double kTeachUnknownPursuitMm = 4.0;
// UDP demo: plate half width in the daemon's scenario (field of view 13 mm,
// the seam wanders up to 5 mm from L1 -> L2).
constexpr double kDemoPlateHalfWidthMm = 14.0;
// UDP demo: a result later than this after its trigger is counted lost. The
// joint history covers about 1 s, so a result that comes late because the
// sim camera renders slower than the real readout is still placed exactly.
constexpr Nanos kDemoResultTimeoutNs = 200 * kNanosPerMilli;
// UDP demo: SCHED_FIFO of the robot loop, above the daemon's threads (80, 70).
constexpr int kRobotLoopPriority = 85;

// The renderer + vision pipeline as the simulated camera: each ROI column is
// rendered with the true pose at its own sample time, then processed exactly
// as the daemon would. The ground truth comes from the exact geometry (the
// seam points' curve, robot::true_seam).
class RenderCamera : public robot::SimCamera {
 public:
  RenderCamera(const SensorModel& sensor, const robot::SimScenario& sc, const Transform& T_B_S_mid)
      : sensor_(sensor), seam_(robot::true_seam(sc)) {
    sim::Scenario vs = demo_scene(sc, T_B_S_mid, sensor.roi);
    vs.options.artefacts.read_noise.enabled = true;
    renderer_ = std::make_unique<sim::Renderer>(sensor, vs);
    vision::PipelineConfig pc;
    pc.sensor = sensor;
    pc.largest_roi = sensor.roi;
    pc.seam.joint = sc.joint;
    pipeline_ = std::make_unique<vision::Pipeline>(pc);
  }
  robot::CameraFrame capture(const std::function<Transform(double)>& T_B_S_at,
                             std::uint64_t frame) override {
    robot::CameraFrame f;
    renderer_->set_frame_index(frame);
    renderer_->render_into(T_B_S_at, image_, nullptr);
    f.measurement = pipeline_->process(image_, sensor_.roi);
    const auto hit = robot::find_seam_hit(sensor_, seam_, T_B_S_at, s_hint_);
    if (hit) {
      s_hint_ = hit->s_mm;
      f.s_true_mm = hit->s_mm;
      f.p_true_B = seam_.point_B(hit->s_mm);
    }
    if (!hit)
      f.measurement.status = f.measurement.valid() ? SeamStatus::kNoSeam : f.measurement.status;
    if (f.measurement.valid()) {
      f.seam_offset_ns =
          sensor_.readout.column_offset_ns(f.measurement.column - sensor_.roi.x, sensor_.roi);
    }
    return f;
  }

 private:
  SensorModel sensor_;
  robot::SeamCurve seam_;
  std::unique_ptr<sim::Renderer> renderer_;
  std::unique_ptr<vision::Pipeline> pipeline_;
  cv::Mat image_;
  double s_hint_ = 0.0;
};

// The run's progress line (stderr), set by the subcommand's callback.
Progress* g_progress = nullptr;
void progress_phase(const std::string& name, std::uint64_t total) {
  if (g_progress != nullptr) g_progress->phase(name, total);
}
void progress_step() {
  if (g_progress != nullptr) g_progress->step();
}
void progress_done() {
  if (g_progress != nullptr) g_progress->finish();
}

// A camera that counts its frames on the progress line.
class CountingCamera : public robot::SimCamera {
 public:
  explicit CountingCamera(std::unique_ptr<robot::SimCamera> inner) : inner_(std::move(inner)) {}
  robot::CameraFrame capture(const std::function<Transform(double)>& T_B_S_at,
                             std::uint64_t frame) override {
    robot::CameraFrame f = inner_->capture(T_B_S_at, frame);
    progress_step();
    return f;
  }

 private:
  std::unique_ptr<robot::SimCamera> inner_;
};

// Frames a scenario's trigger grid gives over a simulated run.
std::uint64_t expected_frames(const robot::SimScenario& sc, const robot::RobotSim& rsim) {
  const double period = static_cast<double>(kRobotCycleNs) * std::max(1, sc.trigger_every_cycles);
  return static_cast<std::uint64_t>(static_cast<double>(rsim.end_ns()) / period) + 1;
}

struct DemoArgs {
  std::string procedure;  // empty: teach-known with both sync modes (the main job)
  std::string scenario;
  std::string camera = "render";
  std::string out = "demo_out";
  double loss = 0.0;     // split evenly between triggers and results
  double spatter = 0.0;  // --udp procedures: fraction of frames the daemon renders with spatter
  std::optional<bool>
      root_prior;  // --udp: the daemon's vision.tracking.root_prior (unset: default)
  bool skip_calibration = false;
  bool udp = false;
  std::string seamtrackd;
  bool force = false;
  bool quiet = false;
  std::string shown_out;  // --out as the user gave it; `out` is the staging folder while running
};

std::unique_ptr<robot::SimCamera> make_camera(const std::string& kind, const SensorModel& sensor,
                                              const robot::SimScenario& sc,
                                              const robot::RobotSim& rsim) {
  if (kind == "ideal") {
    return std::make_unique<CountingCamera>(std::make_unique<robot::IdealCamera>(
        sensor, robot::true_seam(sc), sc.measurement_noise_mm, sc.seed + 17));
  }
  return std::make_unique<CountingCamera>(std::make_unique<RenderCamera>(
      sensor, sc, rsim.T_B_S_true(0.5 * static_cast<double>(rsim.end_ns()))));
}

// The calibration experiment with the teach scenario's timing, ROI and tool.
robot::SimScenario calibration_scenario(const robot::SimScenario& teach) {
  robot::SimScenario c = teach;
  c.name = teach.name + "_delay";
  const Eigen::Vector3d mid = teach.seam.point_B(0.5 * teach.seam.length_mm());
  Transform T_B_P = teach.seam.T_B_P();
  T_B_P.translation() = mid - 30.0 * (T_B_P.linear().col(0));
  c.seam = robot::SeamCurve(T_B_P, {{60.0, 0.0}});
  c.motion = robot::MotionSpec{};
  c.motion.speed_mm_s = 0.0;
  c.motion.lateral_amplitude_mm = kCalibrationAmplitudeMm;
  c.motion.lateral_frequency_hz = 1.0 / kCalibrationPeriodS;
  c.motion.duration_s = kCalibrationSeconds;
  c.timing.trigger_loss = 0.0;
  c.timing.result_loss = 0.0;
  c.seed = teach.seed + 1000;
  return c;
}

// ---- the plot ----
struct Panel {
  cv::Rect r;
  double x0, x1, y0, y1;
  cv::Point map(double x, double y) const {
    const double u = (x - x0) / (x1 - x0), v = (y - y0) / (y1 - y0);
    return {r.x + static_cast<int>(std::lround(u * r.width)),
            r.y + r.height - static_cast<int>(std::lround(v * r.height))};
  }
};

void frame_panel(cv::Mat& img, const Panel& p, const std::string& title, const std::string& xl,
                 const std::string& yl) {
  cv::rectangle(img, p.r, cv::Scalar(0, 0, 0), 1);
  cv::putText(img, title, {p.r.x + 5, p.r.y - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.55,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g", p.x0);
  cv::putText(img, buf, {p.r.x, p.r.y + p.r.height + 16}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0},
              1, cv::LINE_AA);
  std::snprintf(buf, sizeof buf, "%.3g %s", p.x1, xl.c_str());
  cv::putText(img, buf, {p.r.x + p.r.width - 120, p.r.y + p.r.height + 16},
              cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  std::snprintf(buf, sizeof buf, "%.3g", p.y1);
  cv::putText(img, buf, {p.r.x - 48, p.r.y + 10}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1,
              cv::LINE_AA);
  std::snprintf(buf, sizeof buf, "%.3g", p.y0);
  cv::putText(img, buf, {p.r.x - 48, p.r.y + p.r.height}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0},
              1, cv::LINE_AA);
  cv::putText(img, yl, {p.r.x - 48, p.r.y + p.r.height / 2}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
              {0, 0, 0}, 1, cv::LINE_AA);
  if (p.y0 < 0 && p.y1 > 0)
    cv::line(img, p.map(p.x0, 0), p.map(p.x1, 0), cv::Scalar(180, 180, 180), 1);
}

bool write_png(const std::filesystem::path& file, const robot::SimScenario& sc,
               const robot::TeachMotion& motion, const robot::RunReport& rep) {
  const int W = 1400, H = 1000;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar kTruth(60, 60, 60), kFixed(40, 40, 220), kFrame(40, 160, 40), kLine(200, 140, 0);
  // Seam in the line frame: u along L1 -> L2, v across (mm).
  const Eigen::Vector3d L1 = motion.L1(), d = (motion.L2() - motion.L1()).normalized();
  const Eigen::Vector3d n = motion.T_B_S(0).linear().col(1);
  auto uv = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector2d((p - L1).dot(d), (p - L1).dot(n));
  };
  double vmin = 1e9, vmax = -1e9;
  std::vector<Eigen::Vector2d> truth;
  const robot::SeamCurve seam_true = robot::true_seam(sc);
  for (double s = 0; s <= sc.seam.length_mm(); s += 0.1) {
    truth.push_back(uv(seam_true.point_B(s)));
    vmin = std::min(vmin, truth.back().y());
    vmax = std::max(vmax, truth.back().y());
  }
  const double umax = (motion.L2() - motion.L1()).norm();
  const double pad = 0.15 * (vmax - vmin + 1.0);
  Panel top{cv::Rect(80, 40, W - 120, 380), 0.0, umax, vmin - pad, vmax + pad};
  frame_panel(img, top,
              "seam in B (line frame L1->L2; across exaggerated): true (grey), fixed-delay (red), "
              "per-frame (green)",
              "mm along L1->L2", "mm");
  cv::line(img, top.map(0, 0), top.map(umax, 0), kLine, 1, cv::LINE_AA);
  for (std::size_t i = 1; i < truth.size(); ++i) {
    cv::line(img, top.map(truth[i - 1].x(), truth[i - 1].y()), top.map(truth[i].x(), truth[i].y()),
             kTruth, 2, cv::LINE_AA);
  }
  for (int m = 0; m < robot::kSyncModeCount; ++m) {
    for (const auto& e : rep.modes[static_cast<std::size_t>(m)].errors) {
      const Eigen::Vector2d q = uv(e.p_meas_B);
      cv::circle(img, top.map(q.x(), q.y()), m == 0 ? 4 : 2, m == 0 ? kFixed : kFrame,
                 m == 0 ? 1 : -1, cv::LINE_AA);
    }
  }
  // Error panels.
  double emax_p = 1e-3, emax_a = 1e-3;
  for (const auto& mo : rep.modes) {
    for (const auto& e : mo.errors) {
      emax_p = std::max(emax_p, std::abs(e.perp_mm) * 1e3);
      emax_a = std::max(emax_a, std::abs(e.along_mm) * 1e3);
    }
  }
  const double L = sc.seam.length_mm();
  Panel pp{cv::Rect(80, 480, W - 120, 200), 0.0, L, -1.1 * emax_p, 1.1 * emax_p};
  Panel pa{cv::Rect(80, 750, W - 120, 200), 0.0, L, -1.1 * emax_a, 1.1 * emax_a};
  frame_panel(img, pp,
              "perpendicular error (um) along the seam: fixed-delay (red), per-frame (green)",
              "mm of seam", "um");
  frame_panel(img, pa, "along-seam error (um): fixed-delay (red), per-frame (green)", "mm of seam",
              "um");
  for (int m = 0; m < robot::kSyncModeCount; ++m) {
    const auto& errs = rep.modes[static_cast<std::size_t>(m)].errors;
    const cv::Scalar c = m == 0 ? kFixed : kFrame;
    for (std::size_t i = 0; i < errs.size(); ++i) {
      const auto& e = errs[i];
      cv::circle(img, pp.map(e.s_true_mm, e.perp_mm * 1e3), 2, c, -1, cv::LINE_AA);
      cv::circle(img, pa.map(e.s_true_mm, e.along_mm * 1e3), 2, c, -1, cv::LINE_AA);
      if (i > 0) {
        cv::line(img, pp.map(errs[i - 1].s_true_mm, errs[i - 1].perp_mm * 1e3),
                 pp.map(e.s_true_mm, e.perp_mm * 1e3), c, 1, cv::LINE_AA);
        cv::line(img, pa.map(errs[i - 1].s_true_mm, errs[i - 1].along_mm * 1e3),
                 pa.map(e.s_true_mm, e.along_mm * 1e3), c, 1, cv::LINE_AA);
      }
    }
  }
  return cv::imwrite(file.string(), img);
}

// The reconstruction error of both synchronisation modes side by side, and
// the along-seam ratio (fixed delay / per frame).
// One line of trigger and result counts (every demo path prints it).
void print_trigger_counts(const char* lead, const robot::TrackerStats& st) {
  std::printf(
      "  %s %llu, results %llu (ok %llu, no seam %llu, busy %llu, error %llu), lost %llu, late "
      "%llu\n",
      lead, static_cast<unsigned long long>(st.triggers_sent),
      static_cast<unsigned long long>(st.results), static_cast<unsigned long long>(st.ok),
      static_cast<unsigned long long>(st.no_measurement), static_cast<unsigned long long>(st.busy),
      static_cast<unsigned long long>(st.errors), static_cast<unsigned long long>(st.lost),
      static_cast<unsigned long long>(st.late));
}

// The results' statuses one by one (the tracker's `no seam` above counts
// no_line, no_seam and low_quality together).
void print_status_counts(const std::vector<std::uint8_t>& statuses) {
  using RS = net::ResultStatus;
  std::map<std::uint8_t, std::uint64_t> n;
  for (const std::uint8_t st : statuses) ++n[st];
  const auto count = [&](RS st) {
    const auto it = n.find(static_cast<std::uint8_t>(st));
    return static_cast<unsigned long long>(it == n.end() ? 0 : it->second);
  };
  std::uint64_t other = statuses.size();
  for (const RS st : {RS::kOk, RS::kNoLine, RS::kNoSeam, RS::kLowQuality, RS::kBusy})
    other -= count(st);
  std::printf(
      "  result statuses: ok %llu, no_line %llu, no_seam %llu, low_quality %llu, busy %llu, "
      "other %llu\n",
      count(RS::kOk), count(RS::kNoLine), count(RS::kNoSeam), count(RS::kLowQuality),
      count(RS::kBusy), static_cast<unsigned long long>(other));
}

void print_status_counts(const robot::SensorClient& c) {
  std::vector<std::uint8_t> st;
  for (const auto& lr : c.result_log()) st.push_back(lr.result.status);
  print_status_counts(st);
}

void print_error_table(const robot::RunReport& rep, const std::string& source) {
  std::printf("  reconstruction error against the true seam (%s):\n", source.c_str());
  std::printf("    %-12s %7s %14s %14s %14s %14s\n", "mode", "points", "perp RMS um", "perp max um",
              "along RMS um", "along max um");
  for (const auto& mo : rep.modes) {
    const auto& s = mo.summary;
    std::printf("    %-12s %7zu %14.2f %14.2f %14.2f %14.2f\n", robot::to_string(mo.mode), s.points,
                s.perp_rms_mm * 1e3, s.perp_max_mm * 1e3, s.along_rms_mm * 1e3,
                s.along_max_mm * 1e3);
  }
  const double ratio = rep.modes[1].summary.along_rms_mm > 0
                           ? rep.modes[0].summary.along_rms_mm / rep.modes[1].summary.along_rms_mm
                           : 0.0;
  std::printf("    along-seam RMS, fixed-delay / per-frame: %.1fx\n", ratio);
}

void write_csv(const std::filesystem::path& file, const robot::RunReport& rep) {
  std::ofstream out(file);
  out << "mode,seq,s_true_mm,x_B_mm,y_B_mm,z_B_mm,x_true_mm,y_true_mm,z_true_mm,perp_mm,along_mm\n";
  out.precision(10);
  for (const auto& mo : rep.modes) {
    for (const auto& e : mo.errors) {
      out << robot::to_string(mo.mode) << ',' << e.seq << ',' << e.s_true_mm << ','
          << e.p_meas_B.x() << ',' << e.p_meas_B.y() << ',' << e.p_meas_B.z() << ','
          << e.p_true_B.x() << ',' << e.p_true_B.y() << ',' << e.p_true_B.z() << ',' << e.perp_mm
          << ',' << e.along_mm << '\n';
    }
  }
}

int run_teach_known(const DemoArgs& a) {
  const std::filesystem::path file = a.scenario.empty()
                                         ? robot::scenario_dir() / "teach_s_curve.yaml"
                                         : std::filesystem::path(a.scenario);
  robot::SimScenario sc = robot::load_sim_scenario(file);
  if (a.loss > 0.0) {
    sc.timing.trigger_loss = 0.5 * a.loss;
    sc.timing.result_loss = 0.5 * a.loss;
  }
  if (a.camera != "render" && a.camera != "ideal") {
    std::fprintf(stderr, "seamtrack demo: --camera must be render or ideal, got '%s'\n",
                 a.camera.c_str());
    return 2;
  }
  const robot::Kinematics kin(robot::load_robot_model(sc.robot_model));
  SensorModel sensor = load_sensor_model(sc.sensor_model);
  if (sc.roi) sensor.roi = *sc.roi;
  std::printf("seamtrack demo (procedure teach-known): %s\n", file.string().c_str());
  std::printf(
      "  mode: IN-PROCESS simulation (robot simulator, sensor timing model, %s camera, robot-side "
      "tracker\n"
      "        and sync in one process; --udp runs seamtrackd as a separate process over "
      "loopback UDP)\n",
      a.camera == "render" ? "renderer + vision pipeline" : "ideal geometric");
  std::printf("  clocks: robot = true %+.6f s, sensor = true %+.6f s\n",
              ns_to_s(sc.timing.robot_clock_offset_ns), ns_to_s(sc.timing.sensor_clock_offset_ns));
  std::printf(
      "  timing: wire %.0f us + [0,%.0f) us, start latency %.0f us + [0,%.0f) us, readout %.3f ms "
      "(ROI %dx%d)\n",
      ns_to_us(sc.timing.wire_delay_ns), ns_to_us(sc.timing.wire_jitter_ns),
      ns_to_us(sc.timing.camera_start_latency_ns), ns_to_us(sc.timing.sensor_jitter_ns),
      ns_to_ms(sensor.readout.readout_ns(sensor.roi)), sensor.roi.width, sensor.roi.height);

  robot::RunOptions opt;
  opt.sync.T_N_S = sc.T_N_S;
  // 1. Delay calibration (paper section 5) with the same timing.
  if (!a.skip_calibration) {
    const robot::SimScenario cs = calibration_scenario(sc);
    const robot::RobotSim crobot = robot::simulate_robot(cs, kin);
    auto ccam = make_camera(a.camera, sensor, cs, crobot);
    progress_phase("delay calibration, frames", expected_frames(cs, crobot));
    const robot::RunReport crep = robot::run_in_process(cs, sensor, crobot, *ccam, opt);
    progress_done();
    const robot::LateralRecording lr = robot::record_lateral(cs, crobot, crep);
    calib::DelayRecording rec;
    rec.robot.t_ns = lr.robot_t_ns;
    rec.robot.value = lr.robot_lateral_mm;
    rec.t_send_ns = lr.t_send_ns;
    rec.seam_offset_ns = lr.seam_offset_ns;
    rec.y_mm = lr.y_mm;
    const calib::DelayCalibration cal = calib::calibrate_delays(rec);
    if (!cal.delta_T.ok || !cal.d_net.ok) {
      std::fprintf(stderr, "seamtrack demo: delay calibration failed: %s %s\n",
                   cal.delta_T.error.c_str(), cal.d_net.error.c_str());
      return 1;
    }
    opt.sync.delta_T_ns = std::llround(cal.delta_T.delay_ns);
    opt.sync.d_net_ns = std::llround(cal.d_net.delay_ns);
    std::printf(
        "  delay calibration (%.4f Hz sine, %.0f s, %zu results): DeltaT %.3f us (true mean %.3f), "
        "d_net %.3f us "
        "(true mean %.3f)\n",
        1.0 / kCalibrationPeriodS, kCalibrationSeconds, rec.t_send_ns.size(),
        cal.delta_T.delay_ns * 1e-3, crep.true_delta_T_ns * 1e-3, cal.d_net.delay_ns * 1e-3,
        crep.true_d_net_ns * 1e-3);
  }
  // 2. Teach the seam.
  const robot::TeachMotion motion(sc);
  const robot::RobotSim rsim = robot::simulate_robot(sc, kin);
  auto cam = make_camera(a.camera, sensor, sc, rsim);
  progress_phase("teach, frames", expected_frames(sc, rsim));
  const robot::RunReport rep = robot::run_in_process(sc, sensor, rsim, *cam, opt);
  progress_done();
  const auto& st = rep.stats;
  std::printf("  seam: %.1f mm (%s), taught along L1->L2 = %.1f mm at %.0f mm/s\n",
              sc.seam.length_mm(), std::string(to_string(sc.joint)).c_str(),
              (motion.L2() - motion.L1()).norm(), sc.motion.speed_mm_s);
  print_trigger_counts("triggers sent", st);
  {
    std::vector<std::uint8_t> statuses;
    for (const auto& f : rep.frames) {
      if (f.trigger_lost || f.result_lost) continue;
      statuses.push_back(f.result.status);  // kBusy for a busy frame
    }
    print_status_counts(statuses);
  }
  std::printf("  round trip t_send -> result: p50 %.3f ms, p99 %.3f ms (simulated timing model)\n",
              ns_to_ms(rep.latency_p50_ns), ns_to_ms(rep.latency_p99_ns));
  print_error_table(rep, a.camera);
  std::filesystem::create_directories(a.out);
  const auto dir = std::filesystem::path(a.out);
  write_csv(dir / "seam.csv", rep);
  const bool png = write_png(dir / "seam.png", sc, motion, rep);
  const auto shown = std::filesystem::path(a.shown_out);
  std::printf("  wrote %s%s\n", (shown / "seam.csv").c_str(),
              png ? (", " + (shown / "seam.png").string()).c_str() : "");
  return 0;
}

// ------------------------------------------------------------- UDP demo ---
// seamtrackd (sim camera) and this process talk real UDP on loopback. The
// meeting point with the daemon's sim camera (firmware/sim_camera.hpp): it
// moves the sensor by T_B_S(t) = T_B_S0 * Trans(v t, a sin(2 pi t / P), 0)
// with t the SENSOR clock (CLOCK_MONOTONIC here); the demo writes the vision
// scenario (same seam, T_B_S0 chosen so that S passes L1 at a chosen t0)
// and the daemon config, and this process's simulated robot reports joints
// for that same true pose (IK + encoder noise) on its own clock
// (CLOCK_MONOTONIC + a deliberate offset). The robot side sees only its
// clock, t_send and the results' offsets; the ground truth below uses the
// daemon's clock because the simulator knows both.

struct Daemon {
  pid_t pid = -1;
  int out_fd = -1;
  ~Daemon() {
    if (pid > 0) {
      kill(pid, SIGTERM);
      int st = 0;
      waitpid(pid, &st, 0);
    }
    if (out_fd >= 0) close(out_fd);
  }
};

std::filesystem::path find_seamtrackd(const std::string& given) {
  if (!given.empty()) return given;
  std::error_code ec;
  const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const auto p = self.parent_path().parent_path() / "firmware" / "seamtrackd";
    if (std::filesystem::exists(p)) return p;
  }
  return {};
}

bool start_daemon(const std::filesystem::path& exe, const std::filesystem::path& config, Daemon& d,
                  std::string* why) {
  int fds[2];
  if (pipe(fds) != 0) {
    *why = "pipe failed";
    return false;
  }
  const std::string exe_s = exe.string(), cfg_s = config.string();
  char* argv[] = {const_cast<char*>(exe_s.c_str()), const_cast<char*>("--config"),
                  const_cast<char*>(cfg_s.c_str()), nullptr};
  // fork + exec rather than posix_spawn: the child asks the kernel for
  // SIGKILL when this thread dies (PR_SET_PDEATHSIG), so the daemon never
  // outlives the demo, whatever signal ends it. Only async-signal-safe calls
  // between fork and exec.
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid == 0) {
    if (prctl(PR_SET_PDEATHSIG, SIGKILL) != 0 || getppid() != parent) _exit(127);
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    dup2(fds[1], 1);
    close(fds[0]);
    close(fds[1]);
    execv(argv[0], argv);
    _exit(127);
  }
  close(fds[1]);
  d.out_fd = fds[0];
  if (pid < 0) {
    d.pid = -1;
    *why = "cannot start " + exe_s + ": fork failed";
    return false;
  }
  d.pid = pid;
  // Wait (bounded) for "listening".
  std::string text;
  const Nanos deadline = net::clock_now_ns(CLOCK_MONOTONIC) + 20 * kNanosPerSecond;
  while (net::clock_now_ns(CLOCK_MONOTONIC) < deadline) {
    pollfd p{d.out_fd, POLLIN, 0};
    if (poll(&p, 1, 200) > 0) {
      char buf[512];
      const ssize_t n = read(d.out_fd, buf, sizeof buf);
      if (n <= 0) break;
      text.append(buf, static_cast<std::size_t>(n));
      if (text.find("listening") != std::string::npos) return true;
    }
  }
  *why = "seamtrackd did not report 'listening' within 20 s; its output: " + text;
  return false;
}

std::string yaml_transform(const Transform& T) {
  YAML::Emitter e;
  e << YAML::Flow;
  emit_transform(e, T);
  return e.c_str();
}

struct UdpRun {
  std::unique_ptr<robot::SensorClient> client;
  Transform T_B_S0;
};

// The daemon's sim motion, reproduced for the robot (and the truth).
Transform daemon_pose(const Transform& T_B_S0, double v_mm_s, double amp_mm, double period_s,
                      double t_sensor_ns) {
  const double t = t_sensor_ns * 1e-9;
  double y = 0.0;
  if (amp_mm != 0.0)
    y = amp_mm * std::sin(2.0 * std::numbers::pi * std::fmod(t, period_s) / period_s);
  Transform T = T_B_S0;
  T.translation() += T_B_S0.linear() * Eigen::Vector3d(v_mm_s * t, y, 0.0);
  return T;
}

// A free loopback UDP port: bind port 0, read it, close (the daemon binds it next).
std::uint16_t free_udp_port() {
  net::UdpOptions o;
  o.bind_address = "127.0.0.1";
  o.allow_unbound_device = true;
  std::string e;
  auto ep = net::UdpEndpoint::open(o, &e);
  if (!ep) throw std::runtime_error("no UDP port: " + e);
  return ep->port();
}

// The daemon's vision scenario (the seam fixed in B, T_B_S_ref its reference
// pose) and config (sim camera, real pace, the scenario's camera timing);
// sim_motion: the YAML lines of the sim camera's motion (the formula, or the
// pose channel); realtime_policy: the daemon's (off, warn); root_prior: the
// daemon's vision.tracking.root_prior when set (else its default). `seam` is
// the plate-surface path the workpiece is swept along. Returns the config file.
std::filesystem::path write_daemon_files(const std::filesystem::path& dir, const std::string& tag,
                                         const robot::SimScenario& sc, const SensorModel& sensor,
                                         const robot::SeamCurve& seam, const Transform& T_B_S_ref,
                                         std::uint16_t port, const std::string& sim_motion,
                                         const std::string& realtime_policy,
                                         std::optional<bool> root_prior) {
  // A seam of one straight piece is placed as a straight seam (T_B_W: the
  // renderer's fast exact section); a curved one as a path. The plates end
  // kDemoPlateHalfWidthMm from the seam: wider than the 13 mm field of view
  // plus the seam's excursion, and far fewer swept face points per column.
  const bool straight = seam.pieces().size() == 1 && seam.pieces()[0].radius_mm == 0.0;
  std::string placement;
  if (straight) {
    placement = "T_B_W: " + yaml_transform(seam.T_B_P()) + "\n";
  } else {
    placement = "path:\n  T_B_P: " + yaml_transform(seam.T_B_P()) + "\n  pieces:\n";
    for (const auto& p : seam.pieces()) {
      char line[160];
      std::snprintf(line, sizeof line, "  - {length_mm: %.17g, radius_mm: %.17g}\n", p.length_mm,
                    p.radius_mm);
      placement += line;
    }
  }
  const auto scen = dir / (tag + "_scenario.yaml");
  {
    std::ofstream f(scen);
    f.precision(17);
    const sim::Workpiece w = demo_workpiece(sc);
    f << "name: demo_" << tag << "\nworkpiece: {joint: " << to_string(w.joint)
      << ", gap_mm: " << w.gap_mm << ", plate_thickness_mm: " << w.plate_thickness_mm;
    if (w.joint == JointType::kVGroove) {
      f << ", depth_mm: " << w.depth_mm
        << ", opening_angle_deg: " << w.opening_angle_rad * 180.0 / std::numbers::pi;
    }
    f << ", half_width_mm: " << kDemoPlateHalfWidthMm << "}\n"
      << placement << "T_B_S: " << yaml_transform(T_B_S_ref) << "\ncheck_field_of_view: false\n"
      << "image: {roi: {x: " << sensor.roi.x << ", y: " << sensor.roi.y
      << ", width: " << sensor.roi.width << ", height: " << sensor.roi.height << "}}\n";
  }
  const auto cfg = dir / (tag + "_seamtrackd.yaml");
  {
    std::ofstream f(cfg);
    f << "sensor_id: demo\nsensor_model: " << std::filesystem::absolute(sc.sensor_model).string()
      << "\nnetwork: {bind_address: 127.0.0.1, port: " << port
      << ", allowlist: [127.0.0.1], timestamps: software}\n"
      << "clock: monotonic\nrealtime: {policy: " << realtime_policy
      << ", lock_memory: false}\ncamera:\n  backend: sim\n  roi: {x: " << sensor.roi.x
      << ", y: " << sensor.roi.y << ", width: " << sensor.roi.width
      << ", height: " << sensor.roi.height
      << "}\n  exposure_us: 100\n  sim:\n    pace: real\n    start_latency_us: "
      << ns_to_us(sc.timing.camera_start_latency_ns)
      << "\n    start_jitter_us: " << ns_to_us(sc.timing.sensor_jitter_ns)
      << "\n    scenario: " << scen.filename().string() << "\n"
      << sim_motion << "vision: {joint: " << to_string(sc.joint);
    if (root_prior) f << ", tracking: {root_prior: " << (*root_prior ? "true" : "false") << "}";
    f << "}\n";
  }
  return cfg;
}

// --loss F: half on triggers, half on results; a hash of (seed, seq,
// direction) so that the two are independent and the run repeatable.
void install_loss(robot::SensorClientOptions& co, std::uint64_t seed, double loss) {
  if (!(loss > 0.0)) return;
  auto lost = [seed, p = 0.5 * loss](std::uint32_t seq, std::uint64_t way) {
    std::uint64_t x = seed * 0x9E3779B97F4A7C15ull + seq * 0xBF58476D1CE4E5B9ull + way;
    x ^= x >> 31;
    x *= 0x94D049BB133111EBull;
    x ^= x >> 29;
    return static_cast<double>(x >> 11) * 0x1.0p-53 < p;
  };
  co.drop_trigger = [lost](std::uint32_t seq) { return lost(seq, 1); };
  co.drop_result = [lost](std::uint32_t seq) { return lost(seq, 2); };
}

int run_udp_once(const robot::SimScenario& sc, const SensorModel& sensor,
                 const robot::Kinematics& kin, const std::filesystem::path& exe,
                 const std::filesystem::path& dir, const std::string& tag,
                 const robot::SeamCurve& seam, const Transform& T_line, double v, double amp,
                 double period, double duration_s, const robot::SyncParams& sync, double loss,
                 std::optional<bool> root_prior, std::unique_ptr<robot::SensorClient>* out_client,
                 Transform* out_T0) {
  const std::uint16_t port = free_udp_port();
  const double lead_s = 2.0;  // daemon start-up margin before S reaches L1
  const Nanos t0 = net::clock_now_ns(CLOCK_MONOTONIC) + static_cast<Nanos>(lead_s * 1e9);
  Transform T0 = T_line;
  T0.translation() -= T_line.linear() * Eigen::Vector3d(v * ns_to_s(t0), 0.0, 0.0);
  *out_T0 = T0;
  std::ostringstream motion;
  motion.precision(17);
  motion << "    motion: {speed_mm_s: " << v << ", weave_amplitude_mm: " << amp
         << ", weave_period_s: " << period << "}\n";
  // Real-time priorities where granted (as the closed loop; see there).
  const auto cfg =
      write_daemon_files(dir, tag, sc, sensor, seam, T0, port, motion.str(), "warn", root_prior);
  {
    std::string rt_why;
    if (!firmware::set_thread_fifo(kRobotLoopPriority, &rt_why))
      std::printf("  robot loop: no SCHED_FIFO (%s); running at normal priority\n", rt_why.c_str());
  }
  Daemon d;
  std::string why;
  if (!start_daemon(exe, cfg, d, &why)) throw std::runtime_error(why);
  robot::SensorClientOptions co;
  co.sensor = net::SocketAddress{0x7F000001u, port};
  co.robot_clock_offset_ns = sc.timing.robot_clock_offset_ns;
  co.trigger_every_cycles = sc.trigger_every_cycles;
  co.sync = sync;
  co.result_log_capacity = 1 << 14;
  co.tracker.result_timeout_ns = kDemoResultTimeoutNs;
  install_loss(co, sc.seed, loss);
  std::string e;
  auto client = robot::SensorClient::open(co, kin, &e);
  if (!client) throw std::runtime_error("sensor client: " + e);
  std::mt19937_64 rng(sc.seed);
  std::normal_distribution<double> noise(0.0, sc.dynamics.encoder_noise_rad);
  robot::JointVector q_prev = kin.model().q_home;
  const Transform T_S_N = sc.T_N_S.inverse();
  const Nanos t_end = t0 + static_cast<Nanos>(duration_s * 1e9);
  // Start triggering 0.2 s before t0.
  while (net::clock_now_ns(CLOCK_MONOTONIC) < t0 - 200 * kNanosPerMilli) usleep(10000);
  const auto cycles =
      static_cast<std::uint64_t>((t_end - net::clock_now_ns(CLOCK_MONOTONIC)) / kRobotCycleNs);
  progress_phase(tag + " over UDP, cycles", cycles);
  client->run(cycles, [&](Nanos t_robot) {
    progress_step();
    const double t_true =
        static_cast<double>(t_robot - co.robot_clock_offset_ns);  // the simulator's knowledge
    const auto q = kin.inverse_nearest(daemon_pose(T0, v, amp, period, t_true) * T_S_N, q_prev);
    if (q) q_prev = *q;
    robot::JointVector qm = q_prev;
    for (int j = 0; j < robot::kJointCount; ++j) qm[j] += noise(rng);
    return qm;
  });
  progress_done();
  *out_client = std::move(client);
  return 0;
}

int run_teach_udp(const DemoArgs& a) {
  const std::filesystem::path file = a.scenario.empty()
                                         ? robot::scenario_dir() / "teach_s_curve.yaml"
                                         : std::filesystem::path(a.scenario);
  const robot::SimScenario sc = robot::load_sim_scenario(file);
  const robot::Kinematics kin(robot::load_robot_model(sc.robot_model));
  SensorModel sensor = load_sensor_model(sc.sensor_model);
  if (sc.roi) sensor.roi = *sc.roi;
  const auto exe = find_seamtrackd(a.seamtrackd);
  if (exe.empty()) {
    std::fprintf(
        stderr,
        "seamtrack demo --udp: seamtrackd not found (build it, or give --seamtrackd PATH)\n");
    return 2;
  }
  std::filesystem::create_directories(a.out);
  const auto dir = std::filesystem::absolute(a.out);
  const robot::TeachMotion motion(sc);
  Transform T_line = motion.T_B_S(0);
  T_line.translation() = motion.L1();
  const double v = sc.motion.speed_mm_s;
  std::printf("seamtrack demo (procedure teach-known) over UDP with %s: %s\n", exe.c_str(),
              file.string().c_str());
  std::printf(
      "  robot clock = CLOCK_MONOTONIC %+.6f s; sensor clock = CLOCK_MONOTONIC (seamtrackd)\n",
      ns_to_s(sc.timing.robot_clock_offset_ns));
  robot::SyncParams sync;
  sync.T_N_S = sc.T_N_S;
  // 1. Delay calibration: the daemon weaves across a straight seam (1 Hz
  // nominal, kCalibrationPeriodS). T_line passes through the seam points
  // (TeachMotion: a V's root); the workpiece is placed by its plate surface,
  // `line` (the truth is `line_true`, seam_point_W above it).
  {
    const Eigen::Vector2d seam_W = robot::seam_point_W(sc);
    Transform T_P = sc.seam.T_B_P();
    T_P.linear() =
        T_line.linear() * Eigen::AngleAxisd(0.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T_P.translation() =
        T_line.translation() - 30.0 * T_line.linear().col(0) - seam_W.y() * T_line.linear().col(2);
    const robot::SeamCurve line(T_P, {{60.0, 0.0}});
    const robot::SeamCurve line_true = robot::seam_point_curve(sc, line);
    std::unique_ptr<robot::SensorClient> c;
    Transform T0;
    run_udp_once(sc, sensor, kin, exe, dir, "delay", line, T_line, 0.0, kUdpCalibrationAmplitudeMm,
                 kCalibrationPeriodS, kUdpCalibrationSeconds, sync, a.loss, a.root_prior, &c, &T0);
    calib::DelayRecording rec;
    // Robot lateral from the joints the client pushed is not kept; recompute it from the same
    // model.
    const Eigen::Vector3d y_dir = T_line.linear().col(1);
    for (const auto& lr : c->result_log()) {
      if (lr.result.status != static_cast<std::uint8_t>(net::ResultStatus::kOk)) continue;
      rec.t_send_ns.push_back(lr.result.t_send_ns);
      rec.seam_offset_ns.push_back(lr.result.seam_offset_ns);
      rec.y_mm.push_back(lr.result.p_S_mm[1]);
    }
    print_trigger_counts("delay run: triggers", c->tracker().stats());
    if (rec.t_send_ns.empty()) throw std::runtime_error("delay run: no ok results from seamtrackd");
    const Nanos t_first = rec.t_send_ns.front() - 100 * kNanosPerMilli,
                t_last = rec.t_send_ns.back() + 100 * kNanosPerMilli;
    for (Nanos t = t_first; t <= t_last; t += kRobotCycleNs) {
      const double t_true = static_cast<double>(t - sc.timing.robot_clock_offset_ns);
      rec.robot.t_ns.push_back(t);
      rec.robot.value.push_back(
          daemon_pose(T0, 0.0, kUdpCalibrationAmplitudeMm, kCalibrationPeriodS, t_true)
              .translation()
              .dot(y_dir));
    }
    calib::write_delay_csv(rec, dir / "delay_udp_robot.csv", dir / "delay_udp_sensor.csv");
    // Per-frame truth (simulator knowledge, the daemon's clock): the seam's
    // y_S at the frame's t_seam against the measured one, and the weave's
    // velocity there (a lag shows as an error proportional to it).
    {
      std::ofstream f(dir / "delay_udp_truth.csv");
      f << "t_seam_sensor_ns,column_px,y_meas_mm,y_true_mm,vy_true_mm_s,z_meas_mm,z_true_mm,"
           "column_true_px,start_offset_ns,seam_offset_ns\n";
      f.precision(12);
      auto seam_S = [&](double tau) {
        const Transform T_S_B =
            daemon_pose(T0, 0.0, kUdpCalibrationAmplitudeMm, kCalibrationPeriodS, tau).inverse();
        const Eigen::Vector3d a0 = T_S_B * line_true.T_B_P().translation();
        const Eigen::Vector3d b = T_S_B.linear() * line_true.T_B_P().linear().col(0);
        return Eigen::Vector3d(a0 + (-a0.x() / b.x()) * b);
      };
      for (const auto& lr : c->result_log()) {
        if (lr.result.status != static_cast<std::uint8_t>(net::ResultStatus::kOk)) continue;
        const double tau = static_cast<double>(lr.result.t_rx_ns + lr.result.seam_offset_ns);
        const Eigen::Vector3d p = seam_S(tau);
        const double vy = (seam_S(tau + 1e5).y() - seam_S(tau - 1e5).y()) / 2e-4;
        f << static_cast<Nanos>(tau) << ',' << lr.result.column_px << ',' << lr.result.p_S_mm[1]
          << ',' << p.y() << ',' << vy << ',' << lr.result.p_S_mm[2] << ',' << p.z() << ','
          << (sensor.project_S(p) ? sensor.project_S(p)->x() : -1.0) << ','
          << lr.result.start_offset_ns << ',' << lr.result.seam_offset_ns << '\n';
      }
    }
    const calib::DelayCalibration cal = calib::calibrate_delays(rec);
    if (!cal.delta_T.ok || !cal.d_net.ok) {
      throw std::runtime_error("delay calibration over UDP failed: " + cal.delta_T.error + " " +
                               cal.d_net.error);
    }
    // The truth (simulator knowledge: both clocks are this machine's
    // CLOCK_MONOTONIC, the robot's shifted by its offset): the mean of
    // t_seam - t_send and of t_rx - t_send over the same results, and their
    // medians (a loaded machine's rare acquisition stalls, 100 ms late, move
    // the mean by tens of us but not the delay of the typical frame).
    std::vector<double> dT_true, dnet_true;
    for (const auto& lr : c->result_log()) {
      if (lr.result.status != static_cast<std::uint8_t>(net::ResultStatus::kOk)) continue;
      const double t_send_true =
          static_cast<double>(lr.result.t_send_ns - sc.timing.robot_clock_offset_ns);
      dT_true.push_back(static_cast<double>(lr.result.t_rx_ns + lr.result.seam_offset_ns) -
                        t_send_true);
      dnet_true.push_back(static_cast<double>(lr.result.t_rx_ns) - t_send_true);
    }
    const auto mean_of = [](const std::vector<double>& xs) {
      return std::accumulate(xs.begin(), xs.end(), 0.0) / static_cast<double>(xs.size());
    };
    const auto median_of = [](std::vector<double> xs) {
      const auto mid = xs.begin() + static_cast<std::ptrdiff_t>(xs.size() / 2);
      std::nth_element(xs.begin(), mid, xs.end());
      return *mid;
    };
    const double true_dT = mean_of(dT_true), true_dnet = mean_of(dnet_true);
    const double med_dT = median_of(dT_true), med_dnet = median_of(dnet_true);
    sync.delta_T_ns = std::llround(cal.delta_T.delay_ns);
    sync.d_net_ns = std::llround(cal.d_net.delay_ns);
    std::printf(
        "  delay calibration over UDP (%.4f Hz, %.0f mm weave, %.0f s, %zu results): DeltaT %.3f "
        "us (true mean %.3f, error %+.3f us; true median %.3f, error %+.3f us), d_net %.3f us "
        "(true mean %.3f, error %+.3f us; true median %.3f, error %+.3f us)\n",
        1.0 / kCalibrationPeriodS, kUdpCalibrationAmplitudeMm, kUdpCalibrationSeconds,
        rec.t_send_ns.size(), cal.delta_T.delay_ns * 1e-3, true_dT * 1e-3,
        (cal.delta_T.delay_ns - true_dT) * 1e-3, med_dT * 1e-3,
        (cal.delta_T.delay_ns - med_dT) * 1e-3, cal.d_net.delay_ns * 1e-3, true_dnet * 1e-3,
        (cal.d_net.delay_ns - true_dnet) * 1e-3, med_dnet * 1e-3,
        (cal.d_net.delay_ns - med_dnet) * 1e-3);
  }
  // 2. Teach.
  std::unique_ptr<robot::SensorClient> c;
  Transform T0;
  const double duration = (motion.L2() - motion.L1()).norm() / v;
  run_udp_once(sc, sensor, kin, exe, dir, "teach", sc.seam, T_line, v, 0.0, 1.0, duration, sync,
               a.loss, a.root_prior, &c, &T0);
  // Ground truth per seq from the daemon's clock (simulator knowledge): the
  // seam points' curve (a V's root line), not the surface path.
  const robot::SeamCurve seam_true = robot::true_seam(sc);
  std::map<std::uint32_t, double> s_true;
  double hint = 0.0;
  for (const auto& lr : c->result_log()) {
    // Every acquired frame (the errors below use the ok ones; the results CSV all).
    using RS = net::ResultStatus;
    const auto st = static_cast<RS>(lr.result.status);
    if (st != RS::kOk && st != RS::kNoLine && st != RS::kNoSeam && st != RS::kLowQuality) continue;
    const double tau_start = static_cast<double>(lr.result.t_rx_ns + lr.result.start_offset_ns);
    const auto hit = robot::find_seam_hit(
        sensor, seam_true,
        [&](double off) { return daemon_pose(T0, v, 0.0, 1.0, tau_start + off); }, hint);
    if (hit) {
      hint = hit->s_mm;
      s_true[lr.seq] = hit->s_mm;
    }
  }
  // Every result of the teach run with its status and the true arc length
  // under the laser (empty when the truth is not in the image).
  {
    std::ofstream f(dir / "teach_udp_results.csv");
    f << "seq,status,quality,column_px,y_S_mm,z_S_mm,s_true_mm\n";
    f.precision(10);
    for (const auto& lr : c->result_log()) {
      const auto it = s_true.find(lr.seq);
      f << lr.seq << ',' << net::to_string(static_cast<net::ResultStatus>(lr.result.status)) << ','
        << lr.result.quality << ',' << lr.result.column_px << ',' << lr.result.p_S_mm[1] << ','
        << lr.result.p_S_mm[2] << ',';
      if (it != s_true.end()) f << it->second;
      f << '\n';
    }
  }
  robot::RunReport rep;
  for (int m = 0; m < robot::kSyncModeCount; ++m) {
    robot::ModeOutcome& mo = rep.modes[static_cast<std::size_t>(m)];
    mo.mode = static_cast<robot::SyncMode>(m);
    const auto& buf = c->buffer(mo.mode);
    for (std::size_t i = 0; i < buf.size(); ++i) {
      const auto it = s_true.find(buf[i].seq);
      if (it == s_true.end() || it->second < 0.0 || it->second > sc.seam.length_mm()) continue;
      mo.errors.push_back(
          robot::point_error(seam_true, buf[i].seq, buf[i].T_B_C.translation(), it->second));
    }
    mo.summary = robot::summarise(mo.errors);
  }
  const auto& st = c->tracker().stats();
  print_trigger_counts("triggers sent", st);
  print_status_counts(*c);
  std::printf(
      "  round trip t_send -> result (kernel stamps): p50 %.3f ms, p99 %.3f ms; loop overruns "
      "%llu, worst wake-up %.3f ms\n",
      ns_to_ms(c->tracker().latency_percentile(50)), ns_to_ms(c->tracker().latency_percentile(99)),
      static_cast<unsigned long long>(c->loop_stats().overruns),
      ns_to_ms(c->loop_stats().max_lateness_ns));
  print_error_table(rep, "renderer + vision in seamtrackd");
  write_csv(dir / "seam_udp.csv", rep);
  const bool png = write_png(dir / "seam_udp.png", sc, motion, rep);
  const auto shown = std::filesystem::path(a.shown_out);
  std::printf("  wrote %s%s\n", (shown / "seam_udp.csv").c_str(),
              png ? (", " + (shown / "seam_udp.png").string()).c_str() : "");
  return 0;
}

// What a closed-loop procedure run needs, in process or over UDP.
struct ProcedureSetup {
  std::filesystem::path file;
  robot::SimScenario sc;
  std::unique_ptr<robot::Kinematics> kin;  // the controller keeps a reference
  SensorModel sensor;
  robot::ProcedureOptions po;
  robot::JointVector q_start = robot::JointVector::Zero();
  std::vector<Eigen::Vector3d> truth;       // the true seam, 0.25 mm apart, 20 mm beyond both ends
  Transform T_mid = Transform::Identity();  // a reference pose over the middle of the seam
};

// Returns 0, or the exit code after printing why.
int procedure_setup(const DemoArgs& a, robot::Procedure proc, ProcedureSetup* out) {
  ProcedureSetup& ps = *out;
  // Defaults: the seams of robot/TRAJECTORY.md (10 mm bends to teach, the
  // gentle S to track).
  const bool track =
      proc == robot::Procedure::kTrackKnown || proc == robot::Procedure::kTrackUnknown;
  ps.file = a.scenario.empty()
                ? robot::scenario_dir() / (track ? "gentle_s.yaml" : "s_curve_10.yaml")
                : std::filesystem::path(a.scenario);
  ps.sc = robot::load_sim_scenario(ps.file);
  robot::SimScenario& sc = ps.sc;
  if (a.loss > 0.0) {
    sc.timing.trigger_loss = 0.5 * a.loss;
    sc.timing.result_loss = 0.5 * a.loss;
  }
  if (a.camera != "render" && a.camera != "ideal") {
    std::fprintf(stderr, "seamtrack demo: --camera must be render or ideal, got '%s'\n",
                 a.camera.c_str());
    return 2;
  }
  ps.kin = std::make_unique<robot::Kinematics>(robot::load_robot_model(sc.robot_model));
  const robot::Kinematics& kin = *ps.kin;
  ps.sensor = load_sensor_model(sc.sensor_model);
  if (sc.roi) ps.sensor.roi = *sc.roi;
  robot::ProcedureOptions& po = ps.po;
  po.procedure = proc;
  po.motion.velocity_mm_s = sc.motion.speed_mm_s > 0.0 ? sc.motion.speed_mm_s : 250.0;
  po.tool = robot::default_tool_geometry();
  sc.T_N_S = po.tool.T_N_S;  // the simulated sensor sits where the controller thinks it does
  // The controller's seam is the seam points' curve (a V's root line); the
  // renderer's workpiece stays on sc.seam, the plate surface.
  const robot::SeamCurve seam_true = robot::true_seam(sc);
  po.start_p_B = seam_true.point_B(0.0);
  po.start_dir_B = seam_true.tangent_B(0.0);
  po.surface_normal_B = -sc.seam.T_B_P().linear().col(2);
  po.seam_length_mm = sc.seam.length_mm();
  po.servo_natural_hz = sc.dynamics.natural_hz;
  const robot::TeachMotion motion(sc);
  po.approx_path_B = {motion.L1(), motion.L2()};
  if (proc == robot::Procedure::kTeachKnown) {
    po.start_p_B = motion.L1();
    po.start_dir_B = (motion.L2() - motion.L1()).normalized();
  }
  if (proc == robot::Procedure::kTrackKnown) {
    // Approximately known: the true seam shifted by kApproxShiftMm and turned
    // by kApproxTurnDeg about z_B (a fixture error), sampled every kApproxStepMm.
    po.approx_path_B.clear();
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(kApproxTurnDeg * std::numbers::pi / 180.0, Eigen::Vector3d::UnitZ())
            .toRotationMatrix();
    const Eigen::Vector3d p0 = seam_true.point_B(0.0);
    for (double s = 0.0; s <= sc.seam.length_mm() + 1e-9; s += kApproxStepMm) {
      po.approx_path_B.push_back(p0 + R * (seam_true.point_B(s) - p0) + kApproxShiftMm);
    }
  }
  if (proc == robot::Procedure::kTeachUnknown) {
    // Teaching moves only the sensor head: a shorter committed path (stopping
    // distance) and denser locations keep the prediction short
    // (robot/TRAJECTORY.md).
    po.motion.accel_mm_s2 = po.motion.decel_mm_s2 = kTeachUnknownAccelMmS2;
    po.location_spacing_mm = kTeachUnknownSpacingMm;
    po.pursuit_mm = kTeachUnknownPursuitMm;
  }
  const std::string why = po.validate();
  if (!why.empty()) {
    std::fprintf(stderr, "seamtrack demo: procedure options: %s\n", why.c_str());
    return 2;
  }
  robot::ProcedureController probe(po, kin);
  const auto q_start = kin.inverse_nearest(probe.start_T_B_N(), kin.model().q_home);
  if (!q_start) {
    std::fprintf(stderr, "seamtrack demo: the start pose of '%s' is out of reach\n",
                 std::string(to_string(proc)).c_str());
    return 1;
  }
  ps.q_start = *q_start;
  for (double s = -20.0; s <= sc.seam.length_mm() + 20.0; s += 0.25)
    ps.truth.push_back(seam_true.point_B(s));
  ps.T_mid.linear().col(0) = (motion.L2() - motion.L1()).normalized();
  ps.T_mid.linear().col(2) = sc.seam.T_B_P().linear().col(2);
  ps.T_mid.linear().col(1) = ps.T_mid.linear().col(2).cross(ps.T_mid.linear().col(0));
  ps.T_mid.translation() = seam_true.point_B(0.5 * sc.seam.length_mm());
  return 0;
}

// The report's PNG into --out, and the exit code.
int finish_procedure(const DemoArgs& a, const robot::ProcedureReport& rep,
                     const std::string& png_name) {
  progress_done();
  std::printf("%s\n", robot::format_report(rep).c_str());
  std::filesystem::create_directories(a.out);
  const std::string png = (std::filesystem::path(a.out) / png_name).string();
  std::string err;
  if (robot::write_procedure_png(rep, png, &err)) {
    std::printf("  wrote %s\n", (std::filesystem::path(a.shown_out) / png_name).c_str());
  } else {
    std::fprintf(stderr, "seamtrack demo: %s\n", err.c_str());
  }
  return rep.completed ? 0 : 1;
}

// The trajectory engineer's closed-loop procedures (procedures.hpp), wired to
// the stepwise simulator: robot servo, sensor timing, camera, per-frame sync.
int run_closed_loop(const DemoArgs& a, robot::Procedure proc) {
  ProcedureSetup ps;
  if (const int rc = procedure_setup(a, proc, &ps); rc != 0) return rc;
  const robot::SimScenario& sc = ps.sc;
  const robot::Kinematics& kin = *ps.kin;
  robot::SyncParams sync;
  sync.T_N_S = sc.T_N_S;
  // d_net: the scenario's wire delay plus half its jitter (what `seamtrack calib delay` measures).
  sync.d_net_ns = sc.timing.wire_delay_ns + sc.timing.wire_jitter_ns / 2;
  std::unique_ptr<robot::SimCamera> cam;
  if (a.camera == "ideal") {
    cam = std::make_unique<CountingCamera>(std::make_unique<robot::IdealCamera>(
        ps.sensor, robot::true_seam(sc), sc.measurement_noise_mm, sc.seed + 17));
  } else {
    cam = std::make_unique<CountingCamera>(std::make_unique<RenderCamera>(ps.sensor, sc, ps.T_mid));
  }
  progress_phase(std::string(to_string(proc)) + ", frames", 0);
  robot::StepSimulator sim(sc, ps.sensor, kin, *cam, sync, ps.q_start);
  robot::ProcedureIo io;
  io.robot_step = [&](const robot::JointVector& q_d, const robot::JointVector&) {
    return sim.robot_step(q_d);
  };
  io.sensor_cycle = [&](std::vector<robot::SeamLocation>& arrived) { sim.sensor_cycle(arrived); };
  io.true_T_B_N = [&]() { return sim.true_T_B_N(); };
  std::printf("seamtrack demo (procedure %s): %s\n", std::string(to_string(proc)).c_str(),
              ps.file.string().c_str());
  std::printf(
      "  mode: IN-PROCESS closed loop (stepwise robot simulator, %s camera, per-frame sync)\n",
      a.camera.c_str());
  const robot::ProcedureReport rep = robot::run_procedure(ps.po, kin, ps.q_start, io, ps.truth);
  const auto& st = sim.tracker().stats();
  std::printf(
      "  triggers sent %llu, results %llu (ok %llu), lost %llu, latency p50 %.3f ms, p99 %.3f ms\n",
      static_cast<unsigned long long>(st.triggers_sent),
      static_cast<unsigned long long>(st.results), static_cast<unsigned long long>(st.ok),
      static_cast<unsigned long long>(st.lost), ns_to_ms(sim.tracker().latency_percentile(50)),
      ns_to_ms(sim.tracker().latency_percentile(99)));
  return finish_procedure(a, rep, std::string(to_string(proc)) + ".png");
}

// The closed-loop procedures over UDP with seamtrackd as a separate process
// (robot/README.md). The robot simulator (StepSimulator: servo, encoder noise,
// joint velocities) is stepped once per real 4 ms cycle by the
// ProcedureController; after each step it writes the true T_B_S of the cycle
// it has just integrated (every kPoseSampleNs, stamped on the SENSOR clock)
// into the pose channel, before the cycle's trigger goes out, so the daemon's
// sim camera renders every column with the robot's true pose at that
// column's sample time. The robot side sees only its clock, t_send and the
// results' offsets; d_net comes from the round trips of a warm-up (robot
// clock: arrival - t_send - (t_tx - t_rx), halved), the truth beside it.
constexpr Nanos kPoseSampleNs = 100 * kNanosPerMicro;
constexpr std::size_t kPoseChannelCapacity = 1u << 15;  // 3.3 s of samples
constexpr int kWarmUpCycles = 50;                       // robot at rest, d_net from round trips
constexpr double kPoseWaitMs = 20.0;

int run_closed_loop_udp(const DemoArgs& a, robot::Procedure proc) {
  ProcedureSetup ps;
  if (const int rc = procedure_setup(a, proc, &ps); rc != 0) return rc;
  const robot::SimScenario& sc = ps.sc;
  const robot::Kinematics& kin = *ps.kin;
  if (a.camera != "render") {
    std::fprintf(stderr,
                 "seamtrack demo --udp: the daemon's camera is the renderer (--camera "
                 "render)\n");
    return 2;
  }
  const auto exe = find_seamtrackd(a.seamtrackd);
  if (exe.empty()) {
    std::fprintf(
        stderr,
        "seamtrack demo --udp: seamtrackd not found (build it, or give --seamtrackd PATH)\n");
    return 2;
  }
  std::filesystem::create_directories(a.out);
  const auto dir = std::filesystem::absolute(a.out);
  const std::string tag = std::string(to_string(proc));
  const auto chan_file = dir / (tag + "_poses.shm");
  std::string err;
  auto chan = firmware::PoseChannelWriter::create(chan_file, kPoseChannelCapacity, &err);
  if (!chan) throw std::runtime_error("pose channel: " + err);
  const std::uint16_t port = free_udp_port();
  char motion[256];
  std::snprintf(motion, sizeof motion,
                "    pose_channel: %s\n    pose_wait_ms: %g\n    spatter_fraction: %.17g\n",
                chan_file.filename().c_str(), kPoseWaitMs, a.spatter);
  const Transform T_S_start = kin.forward(ps.q_start) * sc.T_N_S;
  // Real-time priorities where the machine grants them (root, CAP_SYS_NICE):
  // the closed loop needs a result every cycle, and a loaded machine (a
  // parallel build) otherwise starves the daemon's renderer into BUSY storms.
  const auto cfg = write_daemon_files(dir, tag, sc, ps.sensor, sc.seam, T_S_start, port, motion,
                                      "warn", a.root_prior);
  {
    std::string rt_why;
    if (!firmware::set_thread_fifo(kRobotLoopPriority, &rt_why))
      std::printf("  robot loop: no SCHED_FIFO (%s); running at normal priority\n", rt_why.c_str());
  }
  std::printf("seamtrack demo (procedure %s) over UDP with %s: %s\n", tag.c_str(), exe.c_str(),
              ps.file.string().c_str());
  std::printf(
      "  mode: CLOSED LOOP over loopback UDP: seamtrackd (renderer + vision) renders the robot "
      "simulator's\n        true T_B_S from the pose channel %s; robot clock = CLOCK_MONOTONIC "
      "%+.6f s, sensor clock = CLOCK_MONOTONIC\n",
      chan_file.filename().c_str(), ns_to_s(sc.timing.robot_clock_offset_ns));
  Daemon d;
  if (!start_daemon(exe, cfg, d, &err)) throw std::runtime_error(err);

  robot::SensorClientOptions co;
  co.sensor = net::SocketAddress{0x7F000001u, port};
  co.robot_clock_offset_ns = sc.timing.robot_clock_offset_ns;
  co.sync.T_N_S = sc.T_N_S;
  co.result_log_capacity = 1 << 16;
  co.tracker.result_timeout_ns = kDemoResultTimeoutNs;
  install_loss(co, sc.seed, a.loss);
  auto client = robot::SensorClient::open(co, kin, &err);
  if (!client) throw std::runtime_error("sensor client: " + err);

  robot::StepSimulator sim(sc, kin, ps.q_start);
  client->begin();
  // tau (the simulator's time, 0 at the start) = CLOCK_MONOTONIC - t0_ns.
  const Nanos t0_ns = client->wait_cycle() - sc.timing.robot_clock_offset_ns;
  chan->write(t0_ns, T_S_start);
  client->push_joints(t0_ns + sc.timing.robot_clock_offset_ns, ps.q_start);
  Nanos tau_ns = 0;
  std::uint64_t pose_refused = 0;
  robot::JointVector q_m = ps.q_start;
  std::vector<robot::SyncedSeam> synced;
  synced.reserve(16);
  // One real 4 ms cycle: the servo over [tau, tau + 4 ms] towards q_d, its
  // true poses into the channel, the trigger, then sleep to the next slot,
  // the joints measured there, and the results that have come in.
  progress_phase(tag + " over UDP, cycles", 0);
  auto tick = [&](const robot::JointVector& q_d) {
    progress_step();
    q_m = sim.robot_step(q_d);
    for (Nanos t = tau_ns + kPoseSampleNs; t <= tau_ns + kRobotCycleNs; t += kPoseSampleNs) {
      if (!chan->write(t0_ns + t, sim.true_T_B_S(static_cast<double>(t)))) ++pose_refused;
    }
    tau_ns += kRobotCycleNs;
    client->send_trigger();
    const Nanos t_robot = client->wait_cycle();
    (void)t_robot;  // = t0 + tau + offset: the slot grid is the simulator's time
    const robot::JointVector qd = sim.measured_qd();
    client->push_joints(t0_ns + tau_ns + sc.timing.robot_clock_offset_ns, q_m, &qd);
    synced.clear();
    client->poll(&synced);
  };
  // Warm-up at rest: d_net from the round trips (robot clock and sensor offsets only).
  for (int k = 0; k < kWarmUpCycles; ++k) tick(ps.q_start);
  std::vector<double> half_rtt, true_dnet;
  for (const auto& lr : client->result_log()) {
    if (lr.result.t_tx_ns == 0) continue;
    half_rtt.push_back(0.5 * static_cast<double>(lr.t_arrival_ns - lr.result.t_send_ns -
                                                 (lr.result.t_tx_ns - lr.result.t_rx_ns)));
    true_dnet.push_back(static_cast<double>(lr.result.t_rx_ns) -
                        static_cast<double>(lr.result.t_send_ns - sc.timing.robot_clock_offset_ns));
  }
  if (half_rtt.empty()) throw std::runtime_error("warm-up: seamtrackd did not answer");
  std::sort(half_rtt.begin(), half_rtt.end());
  double true_mean = 0.0;
  for (double x : true_dnet) true_mean += x / static_cast<double>(true_dnet.size());
  const double d_net = half_rtt[half_rtt.size() / 2];
  client->set_d_net(std::llround(d_net));
  std::printf(
      "  warm-up (%d cycles at rest): d_net %.1f us from the round trips (median of %zu), true "
      "mean t_rx - t_send %.1f us\n",
      kWarmUpCycles, d_net * 1e-3, half_rtt.size(), true_mean * 1e-3);

  robot::ProcedureIo io;
  io.robot_step = [&](const robot::JointVector& q_d, const robot::JointVector&) {
    tick(q_d);
    return q_m;
  };
  io.sensor_cycle = [&](std::vector<robot::SeamLocation>& arrived) {
    for (const auto& s : synced)
      arrived.push_back(robot::make_seam_location(s.seq, s.T_B_C, s.measurement));
  };
  io.true_T_B_N = [&]() { return sim.true_T_B_N(); };
  const robot::ProcedureReport rep = robot::run_procedure(ps.po, kin, ps.q_start, io, ps.truth);
  const auto& st = client->tracker().stats();
  print_trigger_counts("triggers sent", st);
  std::uint64_t cam_err = 0, cam_timeout = 0;
  for (const auto& lr : client->result_log()) {
    cam_err += lr.result.status == static_cast<std::uint8_t>(net::ResultStatus::kCameraError);
    cam_timeout += lr.result.status == static_cast<std::uint8_t>(net::ResultStatus::kCameraTimeout);
  }
  std::printf(
      "  round trip t_send -> result (kernel stamps): p50 %.3f ms, p99 %.3f ms; loop overruns "
      "%llu, worst wake-up %.3f ms; camera_error %llu, camera_timeout %llu (pose channel: %llu "
      "samples, %llu refused)\n",
      ns_to_ms(client->tracker().latency_percentile(50)),
      ns_to_ms(client->tracker().latency_percentile(99)),
      static_cast<unsigned long long>(client->loop_stats().overruns),
      ns_to_ms(client->loop_stats().max_lateness_ns), static_cast<unsigned long long>(cam_err),
      static_cast<unsigned long long>(cam_timeout),
      static_cast<unsigned long long>(chan->written()),
      static_cast<unsigned long long>(pose_refused));
  // A machine-readable summary (the e2e test reads it).
  {
    nlohmann::json j;
    j["procedure"] = tag;
    j["completed"] = rep.completed;
    j["error"] = rep.error;
    j["taught_points"] = rep.taught_points;
    j["taught_length_mm"] = rep.taught_length_mm;
    j["taught_perp_rms_mm"] = rep.taught_perp_rms_mm;
    j["taught_perp_max_mm"] = rep.taught_perp_max_mm;
    j["welded_length_mm"] = rep.welded_length_mm;
    j["laser_perp_rms_mm"] = rep.laser_perp_rms_mm;
    j["laser_perp_max_mm"] = rep.laser_perp_max_mm;
    j["seam_length_mm"] = sc.seam.length_mm();
    j["triggers_sent"] = st.triggers_sent;
    j["results_ok"] = st.ok;
    j["lost"] = st.lost;
    j["camera_errors"] = cam_err + cam_timeout;
    j["spatter_fraction"] = a.spatter;
    j["seam_rejected"] = rep.seam_stats.bad_status + rep.seam_stats.low_quality +
                         rep.seam_stats.outlier_gate + rep.seam_stats.outlier_fit;
    j["d_net_us"] = d_net * 1e-3;
    j["true_d_net_us"] = true_mean * 1e-3;
    std::ofstream(dir / (tag + "_udp.json")) << j.dump(2) << "\n";
  }
  std::error_code ec;
  std::filesystem::remove(chan_file, ec);  // the mappings stay valid until both sides unmap
  return finish_procedure(a, rep, tag + "_udp.png");
}

// Conflicting or out-of-range options, named with the reason; empty when
// the options make sense together.
std::string check_options(const DemoArgs& a, bool spatter_given, bool camera_given,
                          bool seamtrackd_given) {
  char buf[256];
  if (!(std::isfinite(a.loss) && a.loss >= 0.0 && a.loss < 1.0)) {
    std::snprintf(buf, sizeof buf, "--loss: %g is not a fraction in [0, 1) (e.g. 0.1)", a.loss);
    return buf;
  }
  if (!(std::isfinite(a.spatter) && a.spatter >= 0.0 && a.spatter <= 1.0)) {
    std::snprintf(buf, sizeof buf, "--spatter: %g is not a fraction in [0, 1]", a.spatter);
    return buf;
  }
  if (a.camera != "render" && a.camera != "ideal")
    return "--camera: '" + a.camera + "' is neither render nor ideal";
  if (!a.procedure.empty() && !robot::procedure_from_string(a.procedure)) {
    return "--procedure: unknown procedure '" + a.procedure +
           "' (teach-known, teach-unknown, track-known, track-unknown)";
  }
  if (a.udp && camera_given && a.camera != "render") {
    return "--camera " + a.camera +
           " conflicts with --udp: over UDP the camera is seamtrackd's sim camera (the renderer)";
  }
  if (a.root_prior && !a.udp) {
    return "--root-prior needs --udp: it sets seamtrackd's vision.tracking.root_prior, and the "
           "in-process demo runs no seamtrackd";
  }
  if (spatter_given && !(a.udp && !a.procedure.empty())) {
    return "--spatter needs --udp --procedure NAME: only the daemon's closed-loop sim camera "
           "renders spatter";
  }
  if (seamtrackd_given && !a.udp) return "--seamtrackd needs --udp (the in-process demo runs none)";
  if (a.skip_calibration && (a.udp || (!a.procedure.empty() && a.procedure != "teach-known"))) {
    return "--skip-calibration applies to the in-process teach-known run only; with --udp or "
           "--procedure " +
           (a.procedure.empty() ? std::string("NAME") : a.procedure) + " there is no delay run";
  }
  return {};
}

int run_demo(const DemoArgs& a) {
  // Without --procedure (and in process with teach-known): the paper's
  // teach run with both synchronisation modes side by side;
  // --udp --procedure NAME: the ProcedureController closed loop over UDP.
  if (a.procedure.empty() || (a.procedure == "teach-known" && !a.udp))
    return a.udp ? run_teach_udp(a) : run_teach_known(a);
  const auto proc = robot::procedure_from_string(a.procedure);
  return a.udp ? run_closed_loop_udp(a, *proc) : run_closed_loop(a, *proc);
}

// The staging folder a signal must not leave behind (the signal thread
// removes it), and whether the run has moved it into place.
std::string g_staging;
std::atomic<bool> g_committed{false};

// SIGTERM, SIGINT and SIGHUP are blocked in every thread of the demo and
// taken by one thread: it removes the staging folder and exits with 128 +
// the signal; seamtrackd dies with the demo (PR_SET_PDEATHSIG).
void start_signal_thread() {
  static sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::thread([] {
    int sig = 0;
    if (sigwait(&set, &sig) != 0) return;
    if (!g_committed.load()) {
      std::error_code ec;
      std::filesystem::remove_all(g_staging, ec);
    }
    std::fprintf(stderr, "\nseamtrack demo: %s: stopped, nothing written\n",
                 sig == SIGTERM  ? "SIGTERM"
                 : sig == SIGINT ? "SIGINT"
                                 : "SIGHUP");
    _exit(128 + sig);
  }).detach();
}

void setup_demo(CLI::App& app) {
  auto* d = app.add_subcommand(
      "demo", "The whole system in simulation: teach a curved seam at 250 mm/s, both sync modes");
  static DemoArgs args;
  d->add_option("--procedure", args.procedure,
                "teach-known, teach-unknown, track-known, track-unknown (default: teach-known "
                "with both sync modes side by side; with --udp and a NAME: that procedure closed "
                "loop over UDP)");
  d->add_option("--scenario", args.scenario,
                "robot simulator scenario (default robot/scenarios/teach_s_curve.yaml)");
  static CLI::Option* camera_opt = d->add_option(
      "--camera", args.camera, "render (renderer + vision pipeline, default) or ideal (geometric)");
  d->add_option("--loss", args.loss,
                "fraction of packets lost, half triggers and half results, in [0, 1) (e.g. 0.1)");
  d->add_option("--out", args.out,
                "output folder (default demo_out); an existing one is refused unless --force");
  d->add_flag("--force", args.force, "replace an existing --out folder");
  static CLI::Option* spatter_opt = d->add_option(
      "--spatter", args.spatter,
      "--udp --procedure: fraction of the frames seamtrackd renders with weld spatter "
      "(e.g. 0.05)");
  d->add_option_function<std::string>(
      "--root-prior",
      [](const std::string& v) {
        if (v != "on" && v != "off") throw CLI::ValidationError("--root-prior", "on or off");
        args.root_prior = v == "on";
      },
      "--udp: seamtrackd's V-groove root prior (vision.tracking.root_prior), on or off (default: "
      "the daemon's default, on)");
  d->add_flag("--udp", args.udp,
              "run seamtrackd (sim camera) as a separate process over loopback UDP");
  static CLI::Option* seamtrackd_opt =
      d->add_option("--seamtrackd", args.seamtrackd,
                    "--udp: path of seamtrackd (default: beside this build's seamtrack)");
  d->add_flag("--skip-calibration", args.skip_calibration,
              "in-process teach-known: use the default DeltaT/d_net instead of calibrating");
  d->add_flag("--quiet", args.quiet, "no progress line on stderr");
  d->callback([] {
    const std::string why = check_options(args, spatter_opt->count() > 0, camera_opt->count() > 0,
                                          seamtrackd_opt->count() > 0);
    if (!why.empty()) {
      std::fprintf(stderr, "seamtrack demo: %s\n", why.c_str());
      set_exit_code(kExitBadInput);
      return;
    }
    if (args.udp && !args.seamtrackd.empty()) {
      // A given daemon must be an executable file (not found only after
      // the wait for its 'listening' line).
      std::error_code ec;
      const bool is_file = std::filesystem::is_regular_file(args.seamtrackd, ec);
      if (!is_file || ::access(args.seamtrackd.c_str(), X_OK) != 0) {
        std::fprintf(stderr, "seamtrack demo: --seamtrackd: '%s' %s\n", args.seamtrackd.c_str(),
                     !std::filesystem::exists(args.seamtrackd, ec) ? "does not exist"
                     : !is_file                                    ? "is not a file"
                                                                   : "is not executable");
        set_exit_code(kExitBadInput);
        return;
      }
    }
    if (args.udp && find_seamtrackd(args.seamtrackd).empty()) {
      std::fprintf(stderr,
                   "seamtrack demo --udp: seamtrackd not found beside this seamtrack (build it, "
                   "or give --seamtrackd PATH)\n");
      set_exit_code(kExitBadInput);
      return;
    }
    std::string err;
    auto staged = StagedDir::prepare(args.out, args.force, "--out", &err);
    if (!staged) {
      std::fprintf(stderr, "seamtrack demo: %s\n", err.c_str());
      set_exit_code(kExitBadInput);
      return;
    }
    g_staging = staged->work().string();
    start_signal_thread();
    DemoArgs run_args = args;
    run_args.shown_out = args.out;
    run_args.out = staged->work().string();
    Progress progress(args.quiet);
    g_progress = &progress;
    int rc = kExitProblem;
    bool broke_off = false;
    try {
      rc = run_demo(run_args);
    } catch (const ConfigError& e) {
      std::fprintf(stderr, "seamtrack demo: %s\n", e.what());
      rc = kExitBadInput;
      broke_off = true;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "seamtrack demo: %s\n", e.what());
      rc = kExitProblem;
      broke_off = true;
    }
    progress.finish();
    g_progress = nullptr;
    // The outputs describe a run that happened (0, or 1: it found a
    // problem); after bad input or a run that broke off nothing is kept.
    if (!broke_off && (rc == kExitOk || rc == kExitProblem)) {
      if (!staged->commit(&err)) {
        std::fprintf(stderr, "seamtrack demo: %s\n", err.c_str());
        rc = kExitProblem;
      } else {
        g_committed = true;
      }
    }
    set_exit_code(rc);
  });
}

}  // namespace
}  // namespace seamtrack::cli

SEAMTRACK_COMMAND(seamtrack::cli::setup_demo)
