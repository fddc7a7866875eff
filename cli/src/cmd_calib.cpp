// seamtrack calib handeye | intrinsics | laser-plane | synth: calibration of
// the sensor tool frame T_N_S, the camera and the laser plane (calib/README.md
// documents the input files). Exit status: 0 done, 1 refused or failed (a
// degenerate or inconsistent set), 2 bad usage or unreadable input.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "command.hpp"
#include "seamtrack/calib/dataset.hpp"
#include "seamtrack/calib/handeye.hpp"
#include "seamtrack/calib/intrinsics.hpp"
#include "seamtrack/calib/laser_plane.hpp"
#include "seamtrack/calib/synthetic.hpp"
#include "seamtrack/core/config.hpp"
#include "seamtrack/core/sensor_model.hpp"

namespace seamtrack::cli {
namespace {

namespace fs = std::filesystem;
using namespace seamtrack::calib;

bool write_file(const fs::path& file, const std::string& text, const char* who) {
  std::ofstream out(file);
  if (!out) {
    std::fprintf(stderr, "seamtrack calib %s: cannot write %s\n", who, file.string().c_str());
    return false;
  }
  out << text;
  return static_cast<bool>(out);
}

// ---------------------------------------------------------------- handeye ---

struct HandEyeArgs {
  std::string data;
  std::string output;
  std::string png;
  bool no_robust = false;
  bool quiet = false;
};

void run_handeye(const HandEyeArgs& a) {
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
  const std::string out = a.output.empty() ? "handeye_result.yaml" : a.output;
  if (!write_file(out, handeye_result_yaml(r, a.data), "handeye")) {
    set_exit_code(2);
    return;
  }
  const std::string png = a.png.empty() ? fs::path(out).replace_extension(".png").string() : a.png;
  std::string err;
  if (!write_residual_png(r, png, &err)) {
    std::fprintf(stderr, "seamtrack calib handeye: %s\n", err.c_str());
    set_exit_code(2);
    return;
  }
  if (!a.quiet) std::printf("wrote %s and %s\n", out.c_str(), png.c_str());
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
  bool free_principal_point = false;
};

void run_intrinsics(const IntrinsicsArgs& a) {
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

// ------------------------------------------------------------------ synth ---

struct SynthArgs {
  std::string kind;
  std::string out_dir = ".";
  std::string sensor;
  int poses = 20;
  std::uint64_t seed = 1;
  int outliers = 2;
};

void run_synth(const SynthArgs& a) {
  fs::create_directories(a.out_dir);
  SyntheticOptions o;
  o.outliers = a.outliers;
  const fs::path dir(a.out_dir);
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
  h->add_option("DATA", he.data, "data set (YAML, calib/README.md)")
      ->required()
      ->check(CLI::ExistingFile);
  h->add_option("-o,--output", he.output, "result YAML (default handeye_result.yaml)");
  h->add_option("--png", he.png, "residual plot (default: the result's name with .png)");
  h->add_flag("--no-robust", he.no_robust, "plain least squares, no outlier rejection");
  h->add_flag("-q,--quiet", he.quiet, "no report on stdout");
  h->callback([] { guarded("handeye", [] { run_handeye(he); }); });

  static IntrinsicsArgs in;
  auto* i = calib->add_subcommand("intrinsics", "Camera intrinsics from chessboard images");
  i->add_option("--sensor", in.sensor,
                "sensor model to start from (its T_S_K, plane, ROI are kept)")
      ->required()
      ->check(CLI::ExistingFile);
  i->add_option("--cols", in.cols, "inner corners along the board's x (default 7)");
  i->add_option("--rows", in.rows, "inner corners along the board's y (default 4)");
  i->add_option("--square-mm", in.square_mm, "square size, mm (default 1.0)");
  i->add_flag("--fix-k2", in.fix_k2, "also fix k2 (k3 is always fixed)");
  i->add_flag("--free-principal-point", in.free_principal_point,
              "estimate cx, cy too (kept from the model by default: weakly observable)");
  i->add_option("-o,--output", in.output, "sensor model to write")->required();
  i->add_option("IMAGES", in.images, "full-frame chessboard images")->required();
  i->callback([] { guarded("intrinsics", [] { run_intrinsics(in); }); });

  static LaserPlaneArgs lp;
  auto* l = calib->add_subcommand("laser-plane",
                                  "Laser plane from stripe images of a flat target at known poses");
  l->add_option("--sensor", lp.sensor, "sensor model (camera and T_S_K used; laser plane replaced)")
      ->required()
      ->check(CLI::ExistingFile);
  l->add_option("VIEWS", lp.views, "views file (YAML: T_S_P and image or stripe_px per view)")
      ->required()
      ->check(CLI::ExistingFile);
  l->add_option("-o,--output", lp.output, "sensor model to write")->required();
  l->callback([] { guarded("laser-plane", [] { run_laser_plane(lp); }); });

  static SynthArgs sy;
  auto* s = calib->add_subcommand("synth", "Write synthetic calibration data with ground truth");
  s->add_option("KIND", sy.kind, "point, sphere, board, laser-plane or intrinsics")->required();
  s->add_option("--out", sy.out_dir, "output directory (default .)");
  s->add_option("--sensor", sy.sensor, "sensor model (board, laser-plane, intrinsics)");
  s->add_option("--poses", sy.poses, "poses / views / images (default 20)");
  s->add_option("--seed", sy.seed, "random seed (default 1)");
  s->add_option("--outliers", sy.outliers, "outlier observations (default 2)");
  s->callback([] { guarded("synth", [] { run_synth(sy); }); });
}

}  // namespace
}  // namespace seamtrack::cli

SEAMTRACK_COMMAND(seamtrack::cli::setup_calib)
