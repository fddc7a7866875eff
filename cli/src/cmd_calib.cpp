// seamtrack calib handeye | intrinsics | laser-plane | synth: calibration of
// the sensor tool frame T_N_S, the camera and the laser plane (calib/README.md
// documents the input files). Exit status: 0 done, 1 refused or failed (a
// degenerate or inconsistent set), 2 bad usage or unreadable input.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <string>
#include <vector>

#include "command.hpp"
#include "output.hpp"
#include "seamtrack/calib/dataset.hpp"
#include "seamtrack/calib/handeye.hpp"
#include "seamtrack/calib/intrinsics.hpp"
#include "seamtrack/calib/laser_plane.hpp"
#include "seamtrack/calib/planner.hpp"
#include "seamtrack/calib/report.hpp"
#include "seamtrack/calib/synthetic.hpp"
#include "seamtrack/core/config.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/robot/kinematics.hpp"

namespace seamtrack::cli {
namespace {

namespace fs = std::filesystem;
using namespace seamtrack::calib;

// An input file that must exist: a missing file or a directory is named and
// exits 2 (bad input), like every other unreadable input.
void require_file(const std::string& file, const char* what) {
  std::error_code ec;
  if (fs::is_directory(file, ec))
    throw ConfigError(file, "", std::string(what) + " is a directory, not a file");
  if (!fs::exists(file, ec)) throw ConfigError(file, "", std::string(what) + ": no such file");
}

bool write_file(const fs::path& file, const std::string& text, const char* who) {
  std::ofstream out(file);
  if (!out) {
    std::fprintf(stderr, "seamtrack calib %s: cannot write %s\n", who, file.string().c_str());
    return false;
  }
  out << text;
  return static_cast<bool>(out);
}

// A number given on the command line: finite and within [lo, hi], or a
// ConfigError naming the option (exit 2).
void require_option_range(const char* option, double v, double lo, double hi,
                          const std::string& what) {
  if (!std::isfinite(v) || v < lo || v > hi)
    throw ConfigError("command line", option,
                      "must be " + what + ", got " +
                          (std::isfinite(v) ? std::to_string(v) : std::string("nan/inf")));
}
void require_options_range(const char* option, const std::vector<double>& v, double lo, double hi,
                           const std::string& what) {
  for (double x : v) require_option_range(option, x, lo, hi, what);
}
// `a` given together with `b` (or `b`'s mode) is refused, naming both.
void refuse_conflict(const CLI::Option* a, bool conflicts, const std::string& why) {
  if (a != nullptr && a->count() > 0 && conflicts)
    throw ConfigError("command line", a->get_name(), why);
}

// A robot cell's extent: no flange position, feature or board lies farther
// from the base origin (the largest industrial arms reach about 4 m).
constexpr double kRobotCellMm = 20000.0;

// ---------------------------------------------------------------- handeye ---

struct HandEyeArgs {
  std::string data;
  std::string output;
  std::string png;
  std::string report;  // folder of the HTML report (staged)
  bool force = false;
  bool no_robust = false;
  bool quiet = false;
};

void run_handeye(const HandEyeArgs& a) {
  require_file(a.data, "the data set");
  const std::string out = a.output.empty() ? "handeye_result.yaml" : a.output;
  const std::string png = a.png.empty() ? fs::path(out).replace_extension(".png").string() : a.png;
  {
    // Unwritable outputs are refused before the work (StagedFile names them).
    std::string err;
    if (!StagedFile::prepare(out, true, "--output", &err) ||
        !StagedFile::prepare(png, true, "--png", &err))
      throw ConfigError("command line", "", err);
  }
  std::optional<StagedDir> report;
  if (!a.report.empty()) {
    std::string why;
    report = StagedDir::prepare(a.report, a.force, "--report", &why);
    if (!report) {
      std::fprintf(stderr, "seamtrack calib handeye: %s\n", why.c_str());
      set_exit_code(2);
      return;
    }
  }
  const HandEyeDataset ds = load_handeye_dataset(a.data);
  HandEyeOptions options;
  options.robust = !a.no_robust;
  const HandEyeResult r = ds.kind == "point" ? calibrate_point_based(ds.points, options)
                                             : calibrate_pose_based(ds.boards, *ds.sensor, options);
  for (const auto& n : ds.notes)
    std::fprintf(stderr, "seamtrack calib handeye: note: %s\n", n.c_str());
  if (!r.ok) {
    std::fprintf(stderr, "seamtrack calib handeye: %s: %s\n", a.data.c_str(), r.error.c_str());
    set_exit_code(1);
    return;
  }
  if (!a.quiet) std::printf("%s", handeye_report(r, a.data).c_str());
  // Both outputs are written under temporary names and moved into place
  // only when both were written: a failed PNG leaves no result YAML.
  std::string err;
  std::optional<StagedFile> yaml = StagedFile::prepare(out, /*force=*/true, "--output", &err);
  std::optional<StagedFile> plot;
  if (yaml) plot = StagedFile::prepare(png, /*force=*/true, "--png", &err);
  if (!yaml || !plot) throw ConfigError("command line", "", err);
  if (!write_file(yaml->work(), handeye_result_yaml(r, a.data), "handeye")) {
    set_exit_code(2);
    return;
  }
  // The PNG encoder picks the format by the extension: the work name keeps it.
  const fs::path png_work = fs::path(plot->work()).concat(fs::path(png).extension().string());
  if (!write_residual_png(r, png_work.string(), &err)) {
    std::error_code ec;
    fs::remove(png_work, ec);
    std::fprintf(stderr, "seamtrack calib handeye: --png: cannot write %s\n", png.c_str());
    set_exit_code(2);
    return;
  }
  std::error_code ec;
  fs::rename(png_work, plot->work(), ec);
  if (ec || !plot->commit(&err) || !yaml->commit(&err)) {
    std::fprintf(stderr, "seamtrack calib handeye: %s\n", ec ? ec.message().c_str() : err.c_str());
    set_exit_code(2);
    return;
  }
  if (!a.quiet) std::printf("wrote %s and %s\n", out.c_str(), png.c_str());
  if (report) {
    if (!write_handeye_report(r, ds, report->work(), &err) || !report->commit(&err)) {
      std::fprintf(stderr, "seamtrack calib handeye: --report: %s\n", err.c_str());
      set_exit_code(2);
      return;
    }
    if (!a.quiet) std::printf("wrote %s/index.html\n", report->final_dir().string().c_str());
  }
  set_exit_code(0);
}

// ------------------------------------------------------------- intrinsics ---

struct IntrinsicsArgs {
  std::string sensor;
  std::vector<std::string> images;
  int cols = 7, rows = 4;
  double square_mm = 1.0;
  std::string output;
  bool fix_k2 = false;
  bool fix_k1 = false;
  bool free_principal_point = false;
};

void run_intrinsics(const IntrinsicsArgs& a) {
  // A board of 2 x 2 to 100 x 100 inner corners, squares up to a metre.
  if (!(a.square_mm > 0.0) || !(a.square_mm <= 1000.0) || a.cols < 2 || a.rows < 2 ||
      a.cols > 100 || a.rows > 100) {
    std::fprintf(stderr,
                 "seamtrack calib intrinsics: impossible board: --square-mm %g, --cols %d, --rows "
                 "%d (the square size must be in (0, 1000] mm, 2 to 100 inner corners each way)\n",
                 a.square_mm, a.cols, a.rows);
    set_exit_code(2);
    return;
  }
  require_file(a.sensor, "the sensor model");
  for (const auto& f : a.images) require_file(f, "the image");
  SensorModel base = load_sensor_model(a.sensor);
  std::vector<std::pair<std::string, cv::Mat>> images;
  for (const auto& f : a.images) {
    const cv::Mat img = cv::imread(f, cv::IMREAD_GRAYSCALE);
    if (img.empty()) {
      std::fprintf(stderr, "seamtrack calib intrinsics: cannot read image %s\n", f.c_str());
      set_exit_code(2);
      return;
    }
    images.emplace_back(f, img);
  }
  ChessboardSpec board{a.cols, a.rows, a.square_mm};
  IntrinsicsOptions options;
  options.fix_k2 = a.fix_k2;
  options.fix_k1 = a.fix_k1;
  options.fix_principal_point = !a.free_principal_point;
  const IntrinsicsResult r = calibrate_intrinsics(images, board, base, options);
  for (const auto& w : r.warnings)
    std::fprintf(stderr, "seamtrack calib intrinsics: warning: %s\n", w.c_str());
  if (!r.ok) {
    std::fprintf(stderr, "seamtrack calib intrinsics: %s\n", r.error.c_str());
    set_exit_code(1);
    return;
  }
  std::printf("camera intrinsics from %zu of %zu images (board %d x %d inner corners, %.3f mm)\n",
              r.used.size(), images.size(), a.cols, a.rows, a.square_mm);
  std::printf("  fx %.3f +- %.3f   fy %.3f +- %.3f px\n", r.camera.fx, r.sigma.fx, r.camera.fy,
              r.sigma.fy);
  std::printf("  cx %.3f +- %.3f   cy %.3f +- %.3f px%s\n", r.camera.cx, r.sigma.cx, r.camera.cy,
              r.sigma.cy, a.free_principal_point ? "" : " (kept from the model)");
  std::printf(
      "  dist k1 %.5f +- %.5f  k2 %.5f +- %.5f  p1 %.6f +- %.6f  p2 %.6f +- %.6f  k3 %.5f%s\n",
      r.camera.dist[0], r.sigma.dist[0], r.camera.dist[1], r.sigma.dist[1], r.camera.dist[2],
      r.sigma.dist[2], r.camera.dist[3], r.sigma.dist[3], r.camera.dist[4], " (fixed)");
  std::printf("  reprojection RMS %.4f px (0.1 px is good, below 0.5 px expected)\n", r.rms_px);
  for (std::size_t i = 0; i < r.used.size(); ++i)
    std::printf("    %s: %.4f px\n", r.used[i].c_str(), r.per_image_rms_px[i]);
  base.camera = r.camera;
  base.source = a.output;
  validate_sensor_model(base);
  save_sensor_model(base, a.output);
  std::printf(
      "wrote %s (camera block replaced; T_S_K, laser plane, readout and ROI kept from %s)\n",
      a.output.c_str(), a.sensor.c_str());
  set_exit_code(0);
}

// ------------------------------------------------------------ laser-plane ---

struct LaserPlaneArgs {
  std::string sensor;
  std::string views;
  std::string output;
};

void run_laser_plane(const LaserPlaneArgs& a) {
  require_file(a.sensor, "the sensor model");
  require_file(a.views, "the views file");
  SensorModel sensor = load_sensor_model(a.sensor);
  const std::vector<LaserPlaneView> views = load_laser_plane_views(a.views, sensor);
  const LaserPlaneResult r = calibrate_laser_plane(views, sensor);
  for (const auto& w : r.warnings)
    std::fprintf(stderr, "seamtrack calib laser-plane: warning: %s\n", w.c_str());
  if (!r.ok) {
    std::fprintf(stderr, "seamtrack calib laser-plane: %s: %s\n", a.views.c_str(), r.error.c_str());
    set_exit_code(1);
    return;
  }
  std::printf("laser plane from %zu views, %d stripe points (%d rejected)\n", views.size(),
              r.points_used, r.points_rejected);
  std::printf("  n_S [%.7f, %.7f, %.7f], d %.4f mm\n", r.plane.n_S.x(), r.plane.n_S.y(),
              r.plane.n_S.z(), r.plane.d_mm);
  std::printf("  1-sigma: offset %.4f mm, tilt %.4f / %.4f deg; point-to-plane RMS %.4f mm\n",
              r.sigma_d_mm, r.sigma_tilt_deg[0], r.sigma_tilt_deg[1], r.rms_mm);
  std::printf("  %.4f deg from the previous normal in %s\n", r.angle_to_nominal_deg,
              a.sensor.c_str());
  for (std::size_t v = 0; v < views.size(); ++v)
    std::printf("    %s: mean offset %+.4f mm\n", views[v].label.c_str(), r.view_offset_mm[v]);
  sensor.laser_plane_S = r.plane;
  sensor.source = a.output;
  validate_sensor_model(sensor);
  save_sensor_model(sensor, a.output);
  std::printf("wrote %s (laser_plane_S replaced)\n", a.output.c_str());
  set_exit_code(0);
}

// ------------------------------------------------------------------- plan ---

struct PlanArgs {
  // The options whose presence matters (conflicts), set by setup_calib.
  struct Given {
    CLI::Option *feature_mm = nullptr, *board_mm = nullptr, *board_q = nullptr;
    CLI::Option *joint_noise = nullptr, *flange_noise_deg = nullptr, *flange_noise_mm = nullptr;
    CLI::Option *sensor_noise = nullptr, *pixel_noise = nullptr;
  } given;
  std::string sensor;
  std::string tool;
  std::string robot_model;
  std::string output = "pose_plan.yaml";
  std::vector<double> feature_mm, board_mm, board_q, flange_box, part_normal;
  double joint_noise_deg = 0.01;
  double flange_noise_deg = 0.014, flange_noise_mm = 0.113;
  PlanOptions o;
};

constexpr double kDegToRadCli = M_PI / 180.0;

void print_sigmas(const char* name, const CramerRaoBound& b) {
  std::printf(
      "  %-8s t_mm [%.4f %.4f %.4f]  rot_deg [%.4f %.4f %.4f]   RMS |t| %.4f mm, |rot| %.4f "
      "deg\n",
      name, b.sigma_t_mm.x(), b.sigma_t_mm.y(), b.sigma_t_mm.z(), b.sigma_rot_deg.x(),
      b.sigma_rot_deg.y(), b.sigma_rot_deg.z(), b.rms_t_mm, b.rms_rot_deg);
}

void emit_sigmas(YAML::Emitter& out, const char* key, const CramerRaoBound& b) {
  out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "t_mm"
      << YAML::Value << YAML::Flow << YAML::BeginSeq << b.sigma_t_mm.x() << b.sigma_t_mm.y()
      << b.sigma_t_mm.z() << YAML::EndSeq << YAML::Key << "rot_deg" << YAML::Value << YAML::Flow
      << YAML::BeginSeq << b.sigma_rot_deg.x() << b.sigma_rot_deg.y() << b.sigma_rot_deg.z()
      << YAML::EndSeq << YAML::Key << "rms_t_mm" << YAML::Value << b.rms_t_mm << YAML::Key
      << "rms_rot_deg" << YAML::Value << b.rms_rot_deg << YAML::EndMap;
}

// Every option of a plan within its range and none that the chosen method
// or noise model would ignore (exit 2 naming the option).
void check_plan_args(const PlanArgs& a) {
  if (a.o.method != "point" && a.o.method != "board")
    throw ConfigError("command line", "--method",
                      "must be point or board, got '" + a.o.method + "'");
  if (a.o.criterion != "A" && a.o.criterion != "D")
    throw ConfigError("command line", "--criterion", "must be A or D, got '" + a.o.criterion + "'");
  const bool board = a.o.method == "board";
  const bool robot = !a.robot_model.empty();
  const auto& g = a.given;
  refuse_conflict(g.feature_mm, board,
                  "--feature-mm conflicts with --method board (a board plan "
                  "takes --board-mm and --board-q)");
  refuse_conflict(g.board_mm, !board, "--board-mm needs --method board");
  refuse_conflict(g.board_q, !board, "--board-q needs --method board");
  refuse_conflict(g.pixel_noise, !board, "--pixel-noise-px needs --method board");
  refuse_conflict(g.sensor_noise, board, "--sensor-noise-mm conflicts with --method board");
  refuse_conflict(g.joint_noise, !robot, "--joint-noise-deg needs --robot-model");
  refuse_conflict(g.flange_noise_deg, robot,
                  "--flange-noise-deg conflicts with --robot-model (the joint noise is used)");
  refuse_conflict(g.flange_noise_mm, robot,
                  "--flange-noise-mm conflicts with --robot-model (the joint noise is used)");
  // The planner needs 6 poses (the 6 parameters of T_N_S) and at least as
  // many candidates.
  if (a.o.poses < 6 || a.o.poses > 10000)
    throw ConfigError("command line", "--poses",
                      "must be 6 to 10000, got " + std::to_string(a.o.poses));
  if (a.o.candidates < a.o.poses || a.o.candidates > 1000000)
    throw ConfigError("command line", "--candidates",
                      "must be at least --poses (" + std::to_string(a.o.poses) +
                          ") and at most 1000000, got " + std::to_string(a.o.candidates));
  const std::string cell = "finite and within +-" + std::to_string(int(kRobotCellMm)) + " mm";
  require_options_range("--feature-mm", a.feature_mm, -kRobotCellMm, kRobotCellMm, cell);
  require_options_range("--board-mm", a.board_mm, -kRobotCellMm, kRobotCellMm, cell);
  require_options_range("--flange-box", a.flange_box, -kRobotCellMm, kRobotCellMm, cell);
  require_options_range("--board-q", a.board_q, -1e6, 1e6, "finite");
  require_options_range("--part-normal", a.part_normal, -1e6, 1e6, "finite");
  require_option_range("--tilt-min", a.o.tilt_min_deg, 0.0, 89.0, "0 to 89 deg");
  require_option_range("--tilt-max", a.o.tilt_max_deg, a.o.tilt_min_deg, 89.0,
                       "from --tilt-min to 89 deg");
  require_option_range("--turn-max", a.o.turn_max_deg, 0.0, 180.0, "0 to 180 deg");
  require_option_range("--min-distance-mm", a.o.min_part_distance_mm, 0.0, kRobotCellMm, cell);
  // Noise: positive; the upper bounds are far beyond any robot or sensor
  // (a robot repeats its pose to about 0.1 mm, 0.01 deg).
  require_option_range("--joint-noise-deg", a.joint_noise_deg, 1e-9, 10.0, "in (0, 10] deg");
  require_option_range("--flange-noise-deg", a.flange_noise_deg, 1e-9, 10.0, "in (0, 10] deg");
  require_option_range("--flange-noise-mm", a.flange_noise_mm, 1e-9, 100.0, "in (0, 100] mm");
  require_option_range("--sensor-noise-mm", a.o.sensor_sigma_mm, 1e-9, 10.0, "in (0, 10] mm");
  require_option_range("--pixel-noise-px", a.o.pixel_sigma_px, 1e-9, 100.0, "in (0, 100] px");
}

void run_plan(PlanArgs a) {
  check_plan_args(a);
  require_file(a.sensor, "the sensor model");
  require_file(a.tool, "the tool file");
  if (!a.robot_model.empty()) require_file(a.robot_model, "the robot model");
  const SensorModel sensor = load_sensor_model(a.sensor);
  const ConfigNode tool = ConfigNode::load_file(a.tool);
  const Transform T_N_S = tool.at("T_N_S").as_transform();
  const bool board = a.o.method == "board";
  Eigen::Vector3d p_B = Eigen::Vector3d::Zero();
  Transform T_B_T = Transform::Identity();
  auto usage = [](const std::string& why) {
    std::fprintf(stderr, "seamtrack calib plan: %s\n", why.c_str());
    set_exit_code(2);
  };
  if (!board) {
    if (a.feature_mm.size() != 3) return usage("point plans need --feature-mm X,Y,Z (in B)");
    p_B = Eigen::Vector3d(a.feature_mm[0], a.feature_mm[1], a.feature_mm[2]);
  } else {
    if (a.board_mm.size() != 3 || a.board_q.size() != 4)
      return usage("board plans need --board-mm X,Y,Z and --board-q W,X,Y,Z (T_B_T)");
    T_B_T = make_transform(
        Eigen::Vector3d(a.board_mm[0], a.board_mm[1], a.board_mm[2]),
        Eigen::Quaterniond(a.board_q[0], a.board_q[1], a.board_q[2], a.board_q[3]).normalized());
  }
  if (!a.flange_box.empty()) {
    if (a.flange_box.size() != 6) return usage("--flange-box takes X0,Y0,Z0,X1,Y1,Z1 (mm, in B)");
    a.o.flange_box_B =
        Eigen::AlignedBox3d(Eigen::Vector3d(a.flange_box[0], a.flange_box[1], a.flange_box[2]),
                            Eigen::Vector3d(a.flange_box[3], a.flange_box[4], a.flange_box[5]));
    if (a.o.flange_box_B->isEmpty()) return usage("--flange-box: the minimum exceeds the maximum");
  }
  if (!a.part_normal.empty()) {
    if (a.part_normal.size() != 3) return usage("--part-normal takes X,Y,Z");
    a.o.part_normal_B = Eigen::Vector3d(a.part_normal[0], a.part_normal[1], a.part_normal[2]);
    if (!(a.o.part_normal_B.norm() > 0.0)) return usage("--part-normal must not be zero");
  }
  std::optional<robot::Kinematics> kin;
  if (!a.robot_model.empty()) kin.emplace(robot::load_robot_model(a.robot_model));
  a.o.joint_sigma_deg = a.joint_noise_deg;
  a.o.flange_rot_sigma_deg = a.flange_noise_deg;
  a.o.flange_trans_sigma_mm = a.flange_noise_mm;
  const PosePlan plan = plan_poses(a.o, sensor, T_N_S, p_B, T_B_T, kin ? &*kin : nullptr);
  if (!plan.ok) {
    std::fprintf(stderr, "seamtrack calib plan: %s\n", plan.error.c_str());
    set_exit_code(1);
    return;
  }
  std::printf(
      "pose plan (%s-based): %zu poses chosen from %d candidates within the limits (%d drawn), "
      "criterion %s\n",
      a.o.method.c_str(), plan.poses.size(), plan.candidates_valid, plan.candidates_tried,
      a.o.criterion.c_str());
  std::printf("predicted 1-sigma of T_N_S (Cramer-Rao bound with the stated noise), S axes:\n");
  print_sigmas("planned", plan.predicted);
  print_sigmas("naive", plan.naive_predicted);
  std::printf("  (naive: the first %zu random poses within the same limits)\n", plan.naive.size());

  YAML::Emitter out;
  out.SetDoublePrecision(12);
  out << YAML::BeginMap;
  out << YAML::Key << "kind" << YAML::Value << "pose_plan";
  out << YAML::Key << "method" << YAML::Value << a.o.method;
  out << YAML::Key << "criterion" << YAML::Value << a.o.criterion;
  out << YAML::Key << "T_N_S_assumed" << YAML::Value;
  emit_transform(out, T_N_S);
  if (!board) {
    out << YAML::Key << "feature_B_mm" << YAML::Value << YAML::Flow << YAML::BeginSeq << p_B.x()
        << p_B.y() << p_B.z() << YAML::EndSeq;
  } else {
    out << YAML::Key << "T_B_T_assumed" << YAML::Value;
    emit_transform(out, T_B_T);
  }
  out << YAML::Key << "noise" << YAML::Value << YAML::Flow << YAML::BeginMap;
  if (kin) {
    out << YAML::Key << "joint_noise_deg" << YAML::Value << a.joint_noise_deg;
  } else {
    out << YAML::Key << "flange_rot_deg" << YAML::Value << a.flange_noise_deg << YAML::Key
        << "flange_trans_mm" << YAML::Value << a.flange_noise_mm;
  }
  if (board)
    out << YAML::Key << "pixel_px" << YAML::Value << a.o.pixel_sigma_px;
  else
    out << YAML::Key << "sensor_mm" << YAML::Value << a.o.sensor_sigma_mm;
  out << YAML::EndMap;
  emit_sigmas(out, "predicted_sigma_S", plan.predicted);
  emit_sigmas(out, "naive_sigma_S", plan.naive_predicted);
  out << YAML::Key << "poses" << YAML::Value << YAML::BeginSeq;
  for (const auto& p : plan.poses) {
    out << YAML::BeginMap << YAML::Key << "T_B_N" << YAML::Value;
    emit_transform(out, p.T_B_N);
    if (p.q_rad) {
      out << YAML::Key << "q_deg" << YAML::Value << YAML::Flow << YAML::BeginSeq;
      for (int i = 0; i < 6; ++i) out << (*p.q_rad)[i] / kDegToRadCli;
      out << YAML::EndSeq;
    }
    if (!board) {
      out << YAML::Key << "p_S_mm" << YAML::Value << YAML::Flow << YAML::BeginSeq << p.p_S.x()
          << p.p_S.y() << p.p_S.z() << YAML::EndSeq;
    }
    out << YAML::Key << "tilt_deg" << YAML::Value << p.tilt_deg << YAML::Key << "turn_deg"
        << YAML::Value << p.turn_deg << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  if (!write_file(a.output,
                  std::string("# seamtrack calib plan: robot poses for the hand-eye calibration\n"
                              "# (T_B_N: flange pose to command; q_deg: joint angles with the\n"
                              "# robot model; p_S_mm: where the feature should appear).\n") +
                      out.c_str() + "\n",
                  "plan")) {
    set_exit_code(2);
    return;
  }
  std::printf("wrote %s\n", a.output.c_str());
  set_exit_code(0);
}

// ------------------------------------------------------------------ synth ---

struct SynthArgs {
  std::string kind;
  std::string out_dir = ".";
  std::string sensor;
  int poses = 20;
  std::uint64_t seed = 1;
  int outliers = 2;
  std::string plan;  // a pose plan to drive through instead of random poses
  CLI::Option *poses_given = nullptr, *sensor_given = nullptr;
};

// The flange poses of a plan file (kind: pose_plan).
std::vector<Transform> plan_poses_of(const std::string& file, const ConfigNode& root) {
  if (root.get_string("kind") != "pose_plan")
    root.at("kind").fail("is not a pose plan (kind: pose_plan)");
  std::vector<Transform> T;
  for (const auto& p : root.at("poses").elements()) T.push_back(p.at("T_B_N").as_transform());
  if (T.empty()) throw ConfigError(file, "poses", "the plan has no poses");
  return T;
}

// The kind, the options it uses and the output folder, checked before
// anything is written.
void check_synth_args(const SynthArgs& a) {
  const bool known = a.kind == "point" || a.kind == "sphere" || a.kind == "board" ||
                     a.kind == "laser-plane" || a.kind == "intrinsics";
  if (!known)
    throw ConfigError(
        "command line", "KIND",
        "unknown kind '" + a.kind + "' (point, sphere, board, laser-plane, intrinsics)");
  const bool needs_sensor = a.kind == "board" || a.kind == "laser-plane" || a.kind == "intrinsics";
  if (needs_sensor && a.sensor.empty())
    throw ConfigError("command line", "--sensor", "KIND " + a.kind + " needs --sensor FILE");
  refuse_conflict(a.sensor_given, !needs_sensor,
                  "--sensor conflicts with KIND " + a.kind +
                      " (only board, laser-plane and "
                      "intrinsics use a sensor model)");
  if (!a.plan.empty()) {
    if (a.kind != "point" && a.kind != "board")
      throw ConfigError("command line", "--plan",
                        "--plan takes KIND point or board, not " + a.kind);
    refuse_conflict(a.poses_given, true, "--poses conflicts with --plan (the plan sets the poses)");
  }
  if (a.poses < 3 || a.poses > 10000)
    throw ConfigError("command line", "--poses",
                      "must be 3 to 10000, got " + std::to_string(a.poses));
  // More outliers than half the set is not a calibration set (hand-eye
  // kinds only: laser-plane and intrinsics sets have none; a plan's size is
  // known only once it is read).
  const bool has_outliers = a.kind == "point" || a.kind == "sphere" || a.kind == "board";
  if (a.outliers < 0 || (has_outliers && a.plan.empty() && a.outliers > a.poses / 2))
    throw ConfigError("command line", "--outliers",
                      "must be 0 to half of --poses (" + std::to_string(a.poses / 2) + "), got " +
                          std::to_string(a.outliers));
  std::error_code ec;
  if (fs::exists(a.out_dir, ec) && !fs::is_directory(a.out_dir, ec))
    throw ConfigError("command line", "--out", "'" + a.out_dir + "' exists and is not a folder");
}

void run_synth_into(const SynthArgs& a);

// A new --out folder is removed again when the run fails (no empty
// folders left behind); an existing one is written into.
void run_synth(const SynthArgs& a) {
  check_synth_args(a);
  if (!a.sensor.empty()) require_file(a.sensor, "the sensor model");
  if (!a.plan.empty()) require_file(a.plan, "the plan");
  std::error_code ec;
  const bool made = !fs::exists(a.out_dir, ec);
  fs::create_directories(a.out_dir);
  try {
    run_synth_into(a);
  } catch (...) {
    if (made) fs::remove_all(a.out_dir, ec);
    throw;
  }
  if (made && exit_code() != 0) fs::remove_all(a.out_dir, ec);
}

void run_synth_into(const SynthArgs& a) {
  SyntheticOptions o;
  o.outliers = a.outliers;
  const fs::path dir(a.out_dir);
  if (!a.plan.empty()) {
    // The simulator driven through a plan: the true mounting is the synthetic
    // one, the feature / board where the plan assumed it.
    require_file(a.plan, "the plan");
    const ConfigNode root = ConfigNode::load_file(a.plan);
    const std::vector<Transform> T = plan_poses_of(a.plan, root);
    if (const auto n = root.at("noise").find("flange_rot_deg")) {
      o.flange_rot_sigma_deg = n->as_double();
      o.flange_trans_sigma_mm = root.at("noise").get_double("flange_trans_mm");
    }
    const std::string method = root.get_string("method");
    if (method != a.kind) {
      std::fprintf(stderr, "seamtrack calib synth: %s is a %s plan, not %s\n", a.plan.c_str(),
                   method.c_str(), a.kind.c_str());
      set_exit_code(2);
      return;
    }
    if (a.kind == "point") {
      const auto f = root.at("feature_B_mm").as_array<3>();
      const auto set =
          observe_point_poses(T, synthetic_T_N_S(), Eigen::Vector3d(f[0], f[1], f[2]), a.seed, o);
      const fs::path file = dir / "point_handeye.yaml";
      save_point_dataset(set, o, file);
      std::printf("wrote %s (%zu poses of %s)\n", file.string().c_str(), set.observations.size(),
                  a.plan.c_str());
    } else if (a.kind == "board") {
      const SensorModel sensor = load_sensor_model(a.sensor);
      const auto set =
          observe_board_poses(T, synthetic_T_N_S(), root.at("T_B_T_assumed").as_transform(), sensor,
                              a.seed, ChessboardSpec{}, o);
      const fs::path file = dir / "board_handeye.yaml";
      save_board_dataset(set, o, ChessboardSpec{},
                         fs::relative(fs::absolute(a.sensor), fs::absolute(dir)), file);
      std::printf("wrote %s (%zu poses of %s)\n", file.string().c_str(), set.observations.size(),
                  a.plan.c_str());
    } else {
      std::fprintf(stderr, "seamtrack calib synth: --plan takes point or board\n");
      set_exit_code(2);
      return;
    }
    set_exit_code(0);
    return;
  }
  if (a.kind == "point" || a.kind == "sphere") {
    o.sphere = a.kind == "sphere";
    const auto set = make_point_set(a.poses, a.seed, o);
    const fs::path f = dir / (a.kind + "_handeye.yaml");
    save_point_dataset(set, o, f);
    std::printf("wrote %s (%zu poses)\n", f.string().c_str(), set.observations.size());
  } else if (a.kind == "board") {
    const SensorModel sensor = load_sensor_model(a.sensor);
    const ChessboardSpec board;
    const auto set = make_board_set(a.poses, a.seed, sensor, board, o);
    const fs::path f = dir / "board_handeye.yaml";
    save_board_dataset(set, o, board, fs::relative(fs::absolute(a.sensor), fs::absolute(dir)), f);
    std::printf("wrote %s (%zu poses)\n", f.string().c_str(), set.observations.size());
  } else if (a.kind == "laser-plane") {
    SensorModel truth = load_sensor_model(a.sensor);
    // A laser plane 0.3 deg and 0.05 mm off the nominal one.
    truth.laser_plane_S.n_S = Eigen::Vector3d(1.0, 0.004, -0.0035).normalized();
    truth.laser_plane_S.d_mm = 0.05;
    const auto set = make_laser_plane_set(truth, a.poses, a.seed);
    YAML::Emitter out;
    out.SetDoublePrecision(12);
    out << YAML::BeginMap << YAML::Key << "truth" << YAML::Value << YAML::Flow << YAML::BeginMap
        << YAML::Key << "n" << YAML::Value << YAML::Flow << YAML::BeginSeq
        << truth.laser_plane_S.n_S.x() << truth.laser_plane_S.n_S.y() << truth.laser_plane_S.n_S.z()
        << YAML::EndSeq << YAML::Key << "d_mm" << YAML::Value << truth.laser_plane_S.d_mm
        << YAML::EndMap;
    out << YAML::Key << "views" << YAML::Value << YAML::BeginSeq;
    for (std::size_t v = 0; v < set.images.size(); ++v) {
      char name[32];
      std::snprintf(name, sizeof name, "plate_%02zu.png", v);
      cv::imwrite((dir / name).string(), set.images[v]);
      out << YAML::BeginMap << YAML::Key << "T_S_P" << YAML::Value;
      emit_transform(out, set.T_S_P[v]);
      out << YAML::Key << "image" << YAML::Value << name << YAML::EndMap;
    }
    out << YAML::EndSeq << YAML::EndMap;
    write_file(
        dir / "views.yaml",
        std::string(
            "# Synthetic laser-plane views (seamtrack calib synth laser-plane); 'truth' is the\n"
            "# plane the images were rendered with.\n") +
            out.c_str() + "\n",
        "synth");
    std::printf("wrote %s/views.yaml and %zu images\n", a.out_dir.c_str(), set.images.size());
  } else if (a.kind == "intrinsics") {
    const SensorModel sensor = load_sensor_model(a.sensor);
    const ChessboardSpec board;
    SyntheticOptions io = o;
    io.outliers = 0;
    const auto set = make_board_set(a.poses, a.seed, sensor, board, io);
    for (std::size_t v = 0; v < set.T_K_T_true.size(); ++v) {
      char name[32];
      std::snprintf(name, sizeof name, "board_%02zu.png", v);
      cv::imwrite((dir / name).string(), render_chessboard(sensor, board, set.T_K_T_true[v]));
    }
    std::printf("wrote %zu chessboard images (%d x %d inner corners, %.1f mm) to %s\n",
                set.T_K_T_true.size(), board.cols, board.rows, board.square_mm, a.out_dir.c_str());
  } else {
    std::fprintf(stderr,
                 "seamtrack calib synth: unknown kind '%s' (point, sphere, board, laser-plane, "
                 "intrinsics)\n",
                 a.kind.c_str());
    set_exit_code(2);
    return;
  }
  set_exit_code(0);
}

template <typename Fn>
void guarded(const char* who, Fn fn) {
  try {
    fn();
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "seamtrack calib %s: %s\n", who, e.what());
    set_exit_code(2);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "seamtrack calib %s: error: %s\n", who, e.what());
    set_exit_code(1);
  }
}

void setup_calib(CLI::App& app) {
  CLI::App* calib = subcommand_group(app, "calib", "Calibration");

  static HandEyeArgs he;
  auto* h =
      calib->add_subcommand("handeye", "Hand-eye calibration of T_N_S (point-based or chessboard)");
  h->add_option("DATA", he.data, "data set (YAML, calib/README.md)")->required();
  h->add_option("-o,--output", he.output, "result YAML (default handeye_result.yaml)");
  h->add_option("--png", he.png, "residual plot (default: the result's name with .png)");
  h->add_option("--report", he.report,
                "folder for an HTML report with PNG plots (refused if it exists, unless --force)");
  h->add_flag("--force", he.force, "replace an existing --report folder");
  h->add_flag("--no-robust", he.no_robust, "plain least squares, no outlier rejection");
  h->add_flag("-q,--quiet", he.quiet, "no report on stdout");
  h->callback([] { guarded("handeye", [] { run_handeye(he); }); });

  static IntrinsicsArgs in;
  auto* i = calib->add_subcommand("intrinsics", "Camera intrinsics from chessboard images");
  i->add_option("--sensor", in.sensor,
                "sensor model to start from (its T_S_K, plane, ROI are kept)")
      ->required();
  i->add_option("--cols", in.cols, "inner corners along the board's x (default 7)");
  i->add_option("--rows", in.rows, "inner corners along the board's y (default 4)");
  i->add_option("--square-mm", in.square_mm, "square size, mm (default 1.0)");
  i->add_flag("--fix-k2", in.fix_k2,
              "also fix k2 at the input model's value (k3 is always fixed at the model's)");
  i->add_flag("--fix-k1", in.fix_k1, "also fix k1 at the input model's value");
  i->add_flag("--free-principal-point", in.free_principal_point,
              "estimate cx, cy too (kept from the model by default: weakly observable)");
  i->add_option("-o,--output", in.output, "sensor model to write")->required();
  i->add_option("IMAGES", in.images, "full-frame chessboard images")->required();
  i->callback([] { guarded("intrinsics", [] { run_intrinsics(in); }); });

  static LaserPlaneArgs lp;
  auto* l = calib->add_subcommand("laser-plane",
                                  "Laser plane from stripe images of a flat target at known poses");
  l->add_option("--sensor", lp.sensor, "sensor model (camera and T_S_K used; laser plane replaced)")
      ->required();
  l->add_option("VIEWS", lp.views, "views file (YAML: T_S_P and image or stripe_px per view)")
      ->required();
  l->add_option("-o,--output", lp.output, "sensor model to write")->required();
  l->callback([] { guarded("laser-plane", [] { run_laser_plane(lp); }); });

  static PlanArgs pl;
  auto* p = calib->add_subcommand("plan", "Plan the robot poses of a hand-eye calibration");
  p->add_option("--sensor", pl.sensor, "sensor model (field of view, depth range, camera)")
      ->required();
  p->add_option("--tool", pl.tool,
                "YAML with the approximate T_N_S (a tool file or a previous handeye_result.yaml)")
      ->required();
  p->add_option("--method", pl.o.method, "point or board (default point)");
  pl.given.feature_mm =
      p->add_option("--feature-mm", pl.feature_mm, "point: the feature's approximate position in B")
          ->delimiter(',');
  pl.given.board_mm =
      p->add_option("--board-mm", pl.board_mm, "board: T_B_T's translation (mm)")->delimiter(',');
  pl.given.board_q =
      p->add_option("--board-q", pl.board_q, "board: T_B_T's rotation (w,x,y,z)")->delimiter(',');
  p->add_option("--poses", pl.o.poses, "poses to plan (6 to 10000, default 20)");
  p->add_option("--candidates", pl.o.candidates, "random candidates (default 2000)");
  p->add_option("--seed", pl.o.seed, "random seed (default 1)");
  p->add_option("--criterion", pl.o.criterion, "A (trace, default) or D (log det)");
  p->add_option("--robot-model", pl.robot_model,
                "robot model: joint limits, IK and joint noise (else flange noise)");
  p->add_option("--flange-box", pl.flange_box, "flange workspace X0,Y0,Z0,X1,Y1,Z1 (mm, in B)")
      ->delimiter(',');
  p->add_option("--tilt-min", pl.o.tilt_min_deg, "smallest tilt (deg, default 0)");
  p->add_option("--tilt-max", pl.o.tilt_max_deg, "largest tilt (deg, default 45)");
  p->add_option("--turn-max", pl.o.turn_max_deg, "largest turn about z_S (deg, default 90)");
  p->add_option("--part-normal", pl.part_normal, "the part's normal in B (default 0,0,1)")
      ->delimiter(',');
  p->add_option("--min-distance-mm", pl.o.min_part_distance_mm,
                "the flange at least this far from the part (default 100)");
  pl.given.joint_noise =
      p->add_option("--joint-noise-deg", pl.joint_noise_deg, "with --robot-model (default 0.01)");
  pl.given.flange_noise_deg =
      p->add_option("--flange-noise-deg", pl.flange_noise_deg, "per axis (default 0.014)");
  pl.given.flange_noise_mm =
      p->add_option("--flange-noise-mm", pl.flange_noise_mm, "per axis (default 0.113)");
  pl.given.sensor_noise =
      p->add_option("--sensor-noise-mm", pl.o.sensor_sigma_mm, "in the laser plane (default 0.02)");
  pl.given.pixel_noise =
      p->add_option("--pixel-noise-px", pl.o.pixel_sigma_px, "board corners (default 0.1)");
  p->add_option("-o,--output", pl.output, "plan file (default pose_plan.yaml)");
  p->callback([] { guarded("plan", [] { run_plan(pl); }); });

  static SynthArgs sy;
  auto* s = calib->add_subcommand("synth", "Write synthetic calibration data with ground truth");
  s->add_option("KIND", sy.kind, "point, sphere, board, laser-plane or intrinsics")->required();
  s->add_option("--out", sy.out_dir, "output directory (default .)");
  sy.sensor_given =
      s->add_option("--sensor", sy.sensor, "sensor model (board, laser-plane, intrinsics)");
  sy.poses_given =
      s->add_option("--poses", sy.poses, "poses / views / images (3 to 10000, default 20)");
  s->add_option("--seed", sy.seed, "random seed (default 1)");
  s->add_option("--outliers", sy.outliers, "outlier observations (default 2)");
  s->add_option("--plan", sy.plan,
                "drive the simulator through a pose plan (seamtrack calib plan) instead of "
                "random poses (point, board)");
  s->callback([] { guarded("synth", [] { run_synth(sy); }); });
}

}  // namespace
}  // namespace seamtrack::cli

SEAMTRACK_COMMAND(seamtrack::cli::setup_calib)
