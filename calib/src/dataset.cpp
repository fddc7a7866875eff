#include "seamtrack/calib/dataset.hpp"

#include <cmath>
#include <fstream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "seamtrack/calib/features.hpp"
#include "seamtrack/calib/intrinsics.hpp"
#include "seamtrack/robot/kinematics.hpp"

namespace seamtrack::calib {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr double kRadToDeg = 180.0 / M_PI;

std::filesystem::path resolve(const std::filesystem::path& base_file, const std::string& rel) {
  const std::filesystem::path p(rel);
  return p.is_absolute() ? p : base_file.parent_path() / p;
}

Eigen::Vector3d vec3(const ConfigNode& n) {
  const auto a = n.as_array<3>();
  return {a[0], a[1], a[2]};
}

// Physical bounds of the positions in a set: a flange within a robot cell
// (the largest industrial arms reach about 4 m), a point seen by the sensor
// within a metre of S (the field of view is about 13 x 10 mm).
constexpr double kMaxFlangeMm = 20000.0;
constexpr double kMaxSensorPointMm = 1000.0;

Eigen::Vector3d sensor_point(const ConfigNode& n) {
  const Eigen::Vector3d p = vec3(n);
  if (!(p.norm() <= kMaxSensorPointMm))
    n.fail("is " + std::to_string(p.norm()) + " mm from the sensor origin, beyond " +
           std::to_string(kMaxSensorPointMm) + " mm (not a point the sensor sees)");
  return p;
}

// The flange pose of one observation and its uncertainty.
struct PoseInput {
  std::unique_ptr<robot::Kinematics> kinematics;
  double joint_sigma_rad = 0.0;
  Matrix6d flange_L = Matrix6d::Zero();
  bool has_flange_noise = false;
};

void read_pose(const ConfigNode& ob, const PoseInput& in, Transform* T_B_N, Matrix6d* L) {
  const bool has_T = ob.has("T_B_N");
  const bool has_q = ob.has("q_deg");
  if (has_T == has_q) ob.fail("give exactly one of T_B_N (flange pose) and q_deg (joint angles)");
  if (has_T) {
    if (!in.has_flange_noise) {
      ob.fail("flange poses need pose_noise: {rot_deg, trans_mm} at the top of the file");
    }
    *T_B_N = ob.at("T_B_N").as_transform();
    if (!(T_B_N->translation().norm() <= kMaxFlangeMm))
      ob.at("T_B_N").at("t_mm").fail(
          "the flange is " + std::to_string(T_B_N->translation().norm()) +
          " mm from the base, beyond a robot cell (" + std::to_string(kMaxFlangeMm) + " mm)");
    *L = in.flange_L;
    return;
  }
  const ConfigNode qn = ob.at("q_deg");
  if (!in.kinematics)
    qn.fail("joint angles need robot_model: FILE and joint_noise_deg at the top of the file");
  const auto q = qn.as_array<6>();
  Vector6d q_rad;
  for (int i = 0; i < 6; ++i) q_rad[i] = q[static_cast<std::size_t>(i)] * kDegToRad;
  if (!in.kinematics->within_limits(q_rad))
    qn.fail("joint angles outside the limits of the robot model");
  const robot::Kinematics* kin = in.kinematics.get();
  const ForwardKinematics fk = [kin](const Vector6d& x) { return kin->forward(x); };
  *T_B_N = fk(q_rad);
  *L = joint_noise_sqrt_cov(fk, q_rad, in.joint_sigma_rad);
}

// Numbers in metres where millimetres belong: every flange position within
// kMetreLikeFlangeMm of the base origin (a robot's flange is hundreds of mm
// away), every sensor point within kMetreLikePointMm of the S origin (the
// field of view is about 13 x 10 mm).
constexpr double kMetreLikeFlangeMm = 5.0;
constexpr double kMetreLikePointMm = 0.05;

void check_units(const ConfigNode& root, const std::filesystem::path& file,
                 const HandEyeDataset& ds) {
  double t_max = 0.0, p_max = 0.0;
  bool any_T = false;
  for (const auto& ob : root.at("observations").elements()) any_T = any_T || ob.has("T_B_N");
  for (const auto& p : ds.points) {
    t_max = std::max(t_max, p.T_B_N.translation().norm());
    p_max = std::max(p_max, p.p_S.norm());
  }
  for (const auto& b : ds.boards) t_max = std::max(t_max, b.T_B_N.translation().norm());
  if (any_T && t_max < kMetreLikeFlangeMm) {
    throw ConfigError(file.string(), "observations",
                      "every T_B_N.t_mm is within " + std::to_string(kMetreLikeFlangeMm) +
                          " mm of the base origin: the flange positions look like metres; the "
                          "file takes millimetres (multiply by 1000)");
  }
  if (!ds.points.empty() && p_max < kMetreLikePointMm) {
    throw ConfigError(file.string(), "observations",
                      "every p_S_mm is within " + std::to_string(kMetreLikePointMm) +
                          " mm of the sensor origin: the sensor points look like metres; the "
                          "file takes millimetres (multiply by 1000)");
  }
}

// Ranges of the noise figures: positive (a zero sigma is an exact
// measurement, which no robot or sensor gives; the writers put at least
// 1e-6), and below what would make a set meaningless: 10 deg or 100 mm of
// flange noise, 10 mm of sensor noise in a 13 x 10 mm field of view, 100 px
// of corner noise.
constexpr double kMinSigma = 1e-6;
constexpr double kMaxRotSigmaDeg = 10.0;
constexpr double kMaxTransSigmaMm = 100.0;
constexpr double kMaxPointSigmaMm = 10.0;
constexpr double kMaxPixelSigmaPx = 100.0;
// Joint angles: the robot model's limits are checked by the reader; this is
// the widest a revolute joint of an industrial arm turns (+-2 turns).
constexpr double kMaxJointDeg = 720.0;
// Pixels: full-frame coordinates of the largest sensor the model allows.
constexpr double kMaxPixel = 65535.0;
constexpr double kMaxBoardCorners = 100.0;
constexpr double kMaxSquareMm = 1000.0;
constexpr double kMinSquareMm = 1e-3;
constexpr double kMaxSphereRadiusMm = 1000.0;
constexpr double kMaxOutlierIndex = 1e6;

// The keys both kinds of set share (the robot poses and `truth`), then the
// kind's own.
std::vector<KeySpec> handeye_keys(const std::string& kind, std::vector<KeySpec> own,
                                  std::vector<KeySpec> observation, KeySpec truth_feature) {
  std::vector<KeySpec> k = {
      string_key("kind", Need::kRequired, "'" + kind + "' for this kind of set"),
      map_key("pose_noise", Need::kOptional, "1-sigma of the flange poses T_B_N, per axis"),
      number_key("pose_noise.rot_deg", Need::kRequired, kMinSigma, kMaxRotSigmaDeg, "deg",
                 "orientation"),
      number_key("pose_noise.trans_mm", Need::kRequired, kMinSigma, kMaxTransSigmaMm, "mm",
                 "position"),
      string_key("robot_model", Need::kOptional,
                 "robot model for q_deg observations, relative to this file"),
      number_key("joint_noise_deg", Need::kOptional, kMinSigma, kMaxRotSigmaDeg, "deg",
                 "1-sigma of each joint angle (with robot_model)"),
  };
  k.insert(k.end(), own.begin(), own.end());
  const std::vector<KeySpec> common_obs = {
      list_key("observations", Need::kRequired, "one entry per robot pose"),
      map_key("observations[]", Need::kOptional, "one pose: T_B_N or q_deg"),
      transform_key("observations[].T_B_N", Need::kOptional, kMaxFlangeMm,
                    "flange pose in the robot base (needs pose_noise)"),
      numbers_key("observations[].q_deg", Need::kOptional, 6, 6, -kMaxJointDeg, kMaxJointDeg, "deg",
                  "joint angles (needs robot_model; within its limits)"),
  };
  k.insert(k.end(), common_obs.begin(), common_obs.end());
  k.insert(k.end(), observation.begin(), observation.end());
  const std::vector<KeySpec> truth = {
      map_key("truth", Need::kOptional, "written by calib synth; not used by the calibration"),
      transform_key("truth.T_N_S", Need::kOptional, kMaxFlangeMm,
                    "the true sensor tool frame (the report's achieved error)"),
      std::move(truth_feature),
      list_key("truth.outliers", Need::kOptional, "indices of the outlier observations"),
      integer_key("truth.outliers[]", Need::kOptional, 0, kMaxOutlierIndex, "",
                  "an observation index"),
  };
  k.insert(k.end(), truth.begin(), truth.end());
  return k;
}

}  // namespace

const FileSchema& handeye_point_schema() {
  static const FileSchema schema(
      "point-based hand-eye set (kind: point)",
      handeye_keys(
          "point",
          {
              string_key("sensor", Need::kOptional,
                         "sensor model (its laser plane), relative to this file"),
              number_key("sensor_noise_mm", Need::kRequired, kMinSigma, kMaxPointSigmaMm, "mm",
                         "1-sigma of p_S in the laser plane"),
              number_key("sensor_noise_across_mm", Need::kOptional, 0.0, kMaxPointSigmaMm, "mm",
                         "1-sigma across the plane (default 0: on the laser line)"),
              number_key("sphere_radius_mm", Need::kOptional, kMinSquareMm, kMaxSphereRadiusMm,
                         "mm", "sphere radius (for profile_S_mm)"),
          },
          {
              numbers_key("observations[].p_S_mm", Need::kOptional, 3, 3, -kMaxSensorPointMm,
                          kMaxSensorPointMm, "mm", "the feature as the sensor measured it"),
              list_key("observations[].profile_S_mm", Need::kOptional,
                       "a sphere's laser profile (instead of p_S_mm)"),
              numbers_key("observations[].profile_S_mm[]", Need::kOptional, 3, 3,
                          -kMaxSensorPointMm, kMaxSensorPointMm, "mm", "a profile point in S"),
              integer_key("observations[].side", Need::kOptional, -1, 1, "",
                          "profiles: +1 or -1, the side of the laser plane the centre is on"),
              number_key("observations[].sigma_mm", Need::kOptional, kMinSigma, kMaxPointSigmaMm,
                         "mm", "this point's sigma (default sensor_noise_mm)"),
          },
          numbers_key("truth.p_B_mm", Need::kOptional, 3, 3, -kMaxFlangeMm, kMaxFlangeMm, "mm",
                      "the true feature in B")));
  return schema;
}

const FileSchema& handeye_board_schema() {
  static const FileSchema schema(
      "pose-based (chessboard) hand-eye set (kind: board)",
      handeye_keys(
          "board",
          {
              string_key("sensor", Need::kRequired, "the camera model, relative to this file"),
              map_key("board", Need::kRequired, "the chessboard"),
              integer_key("board.cols", Need::kRequired, 2, kMaxBoardCorners, "",
                          "inner corners along a row"),
              integer_key("board.rows", Need::kRequired, 2, kMaxBoardCorners, "",
                          "inner corners along a column"),
              number_key("board.square_mm", Need::kRequired, kMinSquareMm, kMaxSquareMm, "mm",
                         "square size"),
              number_key("pixel_noise_px", Need::kRequired, kMinSigma, kMaxPixelSigmaPx, "px",
                         "1-sigma of a corner"),
          },
          {
              list_key("observations[].corners_px", Need::kOptional,
                       "cols x rows corners, row-major (or image)"),
              numbers_key("observations[].corners_px[]", Need::kOptional, 2, 2, -kMaxPixel,
                          kMaxPixel, "px", "a corner, full-frame [u, v]"),
              string_key("observations[].image", Need::kOptional,
                         "an image to detect the corners in, relative to this file"),
          },
          transform_key("truth.T_B_T", Need::kOptional, kMaxFlangeMm, "the true board pose in B")));
  return schema;
}

HandEyeDataset load_handeye_dataset(const std::filesystem::path& file) {
  const ConfigNode root = ConfigNode::load_file(file);
  HandEyeDataset ds;
  ds.source = file.string();
  if (!root.is_map()) root.fail("expected a map (a hand-eye set: kind, observations, ...)");
  ds.kind = root.get_string("kind");
  if (ds.kind != "point" && ds.kind != "board")
    root.at("kind").fail("must be 'point' or 'board', got '" + ds.kind + "'");
  // The whole file against its kind's schema before any value is used.
  (ds.kind == "point" ? handeye_point_schema() : handeye_board_schema()).check(root);

  if (const auto tr = root.find("truth")) {
    if (const auto tt = tr->find("T_N_S")) ds.truth_T_N_S = tt->as_transform();
  }
  PoseInput in;
  if (const auto pn = root.find("pose_noise")) {
    in.flange_L =
        flange_pose_sqrt_cov(pn->get_double("rot_deg") * kDegToRad, pn->get_double("trans_mm"));
    in.has_flange_noise = true;
  }
  if (const auto rm = root.find("robot_model")) {
    in.kinematics = std::make_unique<robot::Kinematics>(
        robot::load_robot_model(resolve(file, rm->as_string())));
    in.joint_sigma_rad = root.get_double("joint_noise_deg") * kDegToRad;
  }
  if (const auto sn = root.find("sensor"))
    ds.sensor = load_sensor_model(resolve(file, sn->as_string()));

  const ConfigNode list = root.at("observations");
  if (!list.is_sequence()) list.fail("must be a list of observations");
  const auto obs = list.elements();

  if (ds.kind == "point") {
    const double sigma = root.get_double("sensor_noise_mm");
    // Corners on the laser line have no noise across the plane (0, the
    // default); a point measured otherwise states its across-plane sigma.
    const double across = root.get_double("sensor_noise_across_mm", 0.0);
    const LaserPlane plane = ds.sensor ? ds.sensor->laser_plane_S : LaserPlane{};
    const double radius = root.get_double("sphere_radius_mm", 0.0);
    for (const auto& ob : obs) {
      PointObservation p;
      p.label = file.filename().string() + ": " + ob.path();
      read_pose(ob, in, &p.T_B_N, &p.pose_sqrt_cov);
      p.sigma_mm = ob.get_double("sigma_mm", sigma);
      if (ob.has("p_S_mm") == ob.has("profile_S_mm"))
        ob.fail("give exactly one of p_S_mm and profile_S_mm");
      // Keys the observation's kind would ignore.
      if (ob.has("p_S_mm") && ob.has("side"))
        ob.at("side").fail("only for profile_S_mm observations (a sphere profile)");
      if (ob.has("profile_S_mm") && ob.has("sigma_mm"))
        ob.at("sigma_mm").fail("only for p_S_mm observations (a profile's sigma is its fit's)");
      if (ob.has("p_S_mm")) {
        p.p_S = sensor_point(ob.at("p_S_mm"));
        p.sigma_across_mm = across;
        p.plane_normal_S = plane.n_S;
      } else {
        const ConfigNode prof = ob.at("profile_S_mm");
        if (!(radius > 0.0))
          prof.fail("sphere profiles need sphere_radius_mm at the top of the file");
        std::vector<Eigen::Vector3d> pts;
        for (const auto& e : prof.elements()) pts.push_back(sensor_point(e));
        const std::int64_t side = ob.get_int("side");
        const SphereFit fit = fit_sphere_from_profile(pts, plane, radius, static_cast<int>(side));
        if (!fit.ok) prof.fail("sphere fit: " + fit.error);
        for (const auto& w : fit.warnings) ds.notes.push_back(p.label + ": " + w);
        p.p_S = fit.centre_S;
        // The fit's own uncertainty, but never below the stated sensor noise / sqrt(points).
        p.sigma_mm = std::max(fit.sigma_mm, 1e-4);
      }
      ds.points.push_back(p);
    }
    check_units(root, file, ds);
    return ds;
  }

  // Board set.
  if (!ds.sensor) root.fail("board sets need sensor: FILE (the camera model)");
  const ConfigNode bn = root.at("board");
  ds.board.cols = static_cast<int>(bn.get_int("cols"));
  ds.board.rows = static_cast<int>(bn.get_int("rows"));
  ds.board.square_mm = bn.get_double("square_mm");
  const double sigma_px = root.get_double("pixel_noise_px");
  const std::vector<Eigen::Vector3d> corners_T = ds.board.corners_T();
  for (const auto& ob : obs) {
    BoardObservation b;
    b.label = file.filename().string() + ": " + ob.path();
    read_pose(ob, in, &b.T_B_N, &b.pose_sqrt_cov);
    b.sigma_px = sigma_px;
    b.p_T = corners_T;
    if (ob.has("corners_px") == ob.has("image"))
      ob.fail("give exactly one of corners_px and image");
    if (ob.has("corners_px")) {
      const auto list_uv = ob.at("corners_px").elements();
      if (list_uv.size() != corners_T.size()) {
        ob.at("corners_px")
            .fail("expected " + std::to_string(corners_T.size()) + " corners (" +
                  std::to_string(ds.board.cols) + " x " + std::to_string(ds.board.rows) +
                  "), got " + std::to_string(list_uv.size()));
      }
      for (const auto& e : list_uv) {
        const auto uv = e.as_array<2>();
        b.uv.emplace_back(uv[0], uv[1]);
      }
    } else {
      const ConfigNode im = ob.at("image");
      const std::filesystem::path path = resolve(file, im.as_string());
      const cv::Mat img = cv::imread(path.string(), cv::IMREAD_GRAYSCALE);
      if (img.empty()) im.fail("cannot read image " + path.string());
      const ChessboardDetection det = detect_chessboard(img, ds.board);
      if (!det.found)
        im.fail("no " + std::to_string(ds.board.cols) + " x " + std::to_string(ds.board.rows) +
                " chessboard found in " + path.string() +
                (det.error.empty() ? "" : ": " + det.error));
      b.uv = det.uv;
    }
    ds.boards.push_back(b);
  }
  // After the poses are read (before, every flange pose looked like 0 mm).
  check_units(root, file, ds);
  return ds;
}

// -------------------------------------------------------------- writing ---

namespace {

void emit_vec(YAML::Emitter& out, const Eigen::VectorXd& v) {
  out << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < v.size(); ++i) out << v[i];
  out << YAML::EndSeq;
}

void emit_noise_header(YAML::Emitter& out, const SyntheticOptions& o) {
  if (o.flange_rot_sigma_deg >= 0.0 && o.flange_trans_sigma_mm >= 0.0) {
    out << YAML::Key << "pose_noise" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key
        << "rot_deg" << YAML::Value << std::max(o.flange_rot_sigma_deg, 1e-6) << YAML::Key
        << "trans_mm" << YAML::Value << std::max(o.flange_trans_sigma_mm, 1e-6) << YAML::EndMap;
    return;
  }
  const double sq = o.joint_sigma_deg * kDegToRad;
  out << YAML::Key << "pose_noise" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key
      << "rot_deg" << YAML::Value << std::max(std::sqrt(2.0) * sq * kRadToDeg, 1e-6) << YAML::Key
      << "trans_mm" << YAML::Value << std::max(sq * o.equivalent_lever_mm, 1e-6) << YAML::EndMap;
}

void write_text(const std::filesystem::path& file, const std::string& header,
                const std::string& text) {
  std::ofstream out(file);
  if (!out) throw ConfigError(file.string(), "", "cannot write the file");
  out << header << text << "\n";
}

}  // namespace

void save_point_dataset(const SyntheticPointSet& set, const SyntheticOptions& o,
                        const std::filesystem::path& file) {
  YAML::Emitter out;
  out.SetDoublePrecision(12);
  out << YAML::BeginMap;
  out << YAML::Key << "kind" << YAML::Value << "point";
  out << YAML::Key << "sensor_noise_mm" << YAML::Value << std::max(o.point_sigma_mm, 1e-4);
  if (!o.sphere) out << YAML::Key << "sensor_noise_across_mm" << YAML::Value << 0.0;
  emit_noise_header(out, o);
  if (o.sphere) out << YAML::Key << "sphere_radius_mm" << YAML::Value << o.sphere_radius_mm;
  out << YAML::Key << "truth" << YAML::Value << YAML::BeginMap << YAML::Key << "T_N_S"
      << YAML::Value;
  emit_transform(out, set.T_N_S_true);
  out << YAML::Key << "p_B_mm" << YAML::Value;
  emit_vec(out, set.p_B_true);
  out << YAML::Key << "outliers" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (std::size_t j = 0; j < set.is_outlier.size(); ++j)
    if (set.is_outlier[j]) out << j;
  out << YAML::EndSeq << YAML::EndMap;
  out << YAML::Key << "observations" << YAML::Value << YAML::BeginSeq;
  for (std::size_t j = 0; j < set.observations.size(); ++j) {
    const auto& ob = set.observations[j];
    out << YAML::BeginMap << YAML::Key << "T_B_N" << YAML::Value;
    emit_transform(out, ob.T_B_N);
    if (o.sphere) {
      out << YAML::Key << "side" << YAML::Value << set.sphere_side[j];
      out << YAML::Key << "profile_S_mm" << YAML::Value << YAML::BeginSeq;
      for (const auto& p : set.profiles_S[j]) emit_vec(out, p);
      out << YAML::EndSeq;
    } else {
      out << YAML::Key << "p_S_mm" << YAML::Value;
      emit_vec(out, ob.p_S);
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  write_text(file,
             "# Synthetic point-based hand-eye set (seamtrack calib synth); 'truth' is ignored by\n"
             "# `seamtrack calib handeye` and kept for checking.\n",
             out.c_str());
}

void save_board_dataset(const SyntheticBoardSet& set, const SyntheticOptions& o,
                        const ChessboardSpec& board, const std::filesystem::path& sensor_file,
                        const std::filesystem::path& file) {
  YAML::Emitter out;
  out.SetDoublePrecision(12);
  out << YAML::BeginMap;
  out << YAML::Key << "kind" << YAML::Value << "board";
  out << YAML::Key << "sensor" << YAML::Value << sensor_file.string();
  out << YAML::Key << "board" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "cols"
      << YAML::Value << board.cols << YAML::Key << "rows" << YAML::Value << board.rows << YAML::Key
      << "square_mm" << YAML::Value << board.square_mm << YAML::EndMap;
  out << YAML::Key << "pixel_noise_px" << YAML::Value << std::max(o.pixel_sigma_px, 1e-4);
  emit_noise_header(out, o);
  out << YAML::Key << "truth" << YAML::Value << YAML::BeginMap << YAML::Key << "T_N_S"
      << YAML::Value;
  emit_transform(out, set.T_N_S_true);
  out << YAML::Key << "T_B_T" << YAML::Value;
  emit_transform(out, set.T_B_T_true);
  out << YAML::Key << "outliers" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (std::size_t j = 0; j < set.is_outlier.size(); ++j)
    if (set.is_outlier[j]) out << j;
  out << YAML::EndSeq << YAML::EndMap;
  out << YAML::Key << "observations" << YAML::Value << YAML::BeginSeq;
  for (const auto& ob : set.observations) {
    out << YAML::BeginMap << YAML::Key << "T_B_N" << YAML::Value;
    emit_transform(out, ob.T_B_N);
    out << YAML::Key << "corners_px" << YAML::Value << YAML::BeginSeq;
    for (const auto& uv : ob.uv) emit_vec(out, uv);
    out << YAML::EndSeq << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  write_text(file,
             "# Synthetic pose-based hand-eye set (seamtrack calib synth); 'truth' is ignored by\n"
             "# `seamtrack calib handeye` and kept for checking.\n",
             out.c_str());
}

std::string handeye_result_yaml(const HandEyeResult& r, const std::string& source) {
  const char* unit = r.method == "board" ? "px" : "mm";
  YAML::Emitter out;
  out.SetDoublePrecision(12);
  out << YAML::BeginMap;
  out << YAML::Key << "kind" << YAML::Value << "handeye_result";
  out << YAML::Key << "method" << YAML::Value << r.method;
  out << YAML::Key << "dataset" << YAML::Value << source;
  out << YAML::Key << "T_N_S" << YAML::Value;
  emit_transform(out, r.T_N_S);
  out << YAML::Key << "sigma_S" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key
      << "t_mm" << YAML::Value;
  emit_vec(out, r.sigma_t_mm);
  out << YAML::Key << "rot_deg" << YAML::Value;
  emit_vec(out, r.sigma_rot_deg);
  out << YAML::EndMap;
  out << YAML::Key << "covariance_S" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) out << r.covariance_S(i, j);
  out << YAML::EndSeq;
  if (r.method == "point") {
    out << YAML::Key << "p_B_mm" << YAML::Value;
    emit_vec(out, r.p_B);
    out << YAML::Key << "sigma_p_B_mm" << YAML::Value;
    emit_vec(out, r.sigma_p_B_mm);
  } else {
    out << YAML::Key << "T_B_T" << YAML::Value;
    emit_transform(out, r.T_B_T);
  }
  out << YAML::Key << "residuals" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "unit" << YAML::Value << unit;
  out << YAML::Key << "rms" << YAML::Value << r.rms;
  out << YAML::Key << "max" << YAML::Value << r.max_residual;
  out << YAML::Key << "ssr" << YAML::Value << r.ssr;
  out << YAML::Key << "residual_count" << YAML::Value << r.residual_count;
  out << YAML::Key << "parameter_count" << YAML::Value << r.parameter_count;
  out << YAML::Key << "sigma_scale" << YAML::Value << std::sqrt(r.covariance_scale);
  out << YAML::Key << "outliers" << YAML::Value << r.outlier_count;
  out << YAML::EndMap;
  out << YAML::Key << "noise" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "stated_scale" << YAML::Value << 1.0;
  out << YAML::Key << "estimated_scale" << YAML::Value << r.noise_scale;
  out << YAML::Key << "degrees_of_freedom" << YAML::Value << r.noise_dof;
  out << YAML::Key << "consistent_range" << YAML::Value << YAML::Flow << YAML::BeginSeq
      << r.noise_scale_low << r.noise_scale_high << YAML::EndSeq;
  out << YAML::Key << "robust_scale" << YAML::Value << r.robust_scale;
  out << YAML::Key << "verdict" << YAML::Value << r.noise_verdict;
  out << YAML::Key << "covariance_scale" << YAML::Value << r.covariance_scale;
  out << YAML::EndMap;
  out << YAML::Key << "observations" << YAML::Value << YAML::BeginSeq;
  for (const auto& o : r.observations) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "label" << YAML::Value << o.label
        << YAML::Key << "rms" << YAML::Value << o.rms << YAML::Key << "rms_fitted" << YAML::Value
        << o.rms_fitted << YAML::Key << "chi2" << YAML::Value << o.chi2 << YAML::Key
        << "pose_correction_mm" << YAML::Value << o.pose_correction_mm << YAML::Key
        << "pose_correction_deg" << YAML::Value << o.pose_correction_deg << YAML::Key << "outlier"
        << YAML::Value << o.outlier << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "observability" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "weakest_sigma_mm" << YAML::Value << r.observability.weakest_sigma_mm;
  out << YAML::Key << "diagnosis" << YAML::Value << r.observability.diagnosis;
  out << YAML::Key << "parameters" << YAML::Value << YAML::Flow << r.observability.parameter_names;
  out << YAML::Key << "singular_values" << YAML::Value << YAML::Flow
      << r.observability.singular_values;
  out << YAML::EndMap;
  out << YAML::Key << "closed_form" << YAML::Value << YAML::BeginSeq;
  for (const auto& c : r.closed_form) {
    out << YAML::BeginMap << YAML::Key << "method" << YAML::Value << c.method << YAML::Key << "ok"
        << YAML::Value << c.ok;
    if (c.ok) {
      out << YAML::Key << "T_N_S" << YAML::Value;
      emit_transform(out, c.T_N_S);
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "warnings" << YAML::Value << r.warnings;
  out << YAML::Key << "guidance" << YAML::Value << r.guidance;
  out << YAML::EndMap;
  return std::string(
             "# seamtrack calib handeye result. T_N_S: the sensor tool frame in the flange frame\n"
             "# (mm, q_wxyz); sigma_S: 1-sigma along the S axes; covariance_S: 6x6 row-major,\n"
             "# [rot (rad); t (mm)] of T_N_S_true = T_N_S * [exp(rot), t].\n") +
         out.c_str() + "\n";
}

std::string handeye_report(const HandEyeResult& r, const std::string& source) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  const char* unit = r.method == "board" ? "px" : "mm";
  os << "hand-eye calibration (" << (r.method == "board" ? "pose-based, chessboard" : "point-based")
     << ") of " << source << "\n";
  const Eigen::Vector3d t = r.T_N_S.translation();
  const auto q = quaternion_wxyz(r.T_N_S);
  const Eigen::Vector3d rpy = r.T_N_S.linear().eulerAngles(2, 1, 0) * kRadToDeg;
  os.precision(4);
  os << "  T_N_S  t_mm   [" << t.x() << ", " << t.y() << ", " << t.z() << "]\n";
  os.precision(8);
  os << "         q_wxyz [" << q[0] << ", " << q[1] << ", " << q[2] << ", " << q[3] << "]\n";
  os.precision(4);
  os << "         (Z-Y-X angles " << rpy[0] << ", " << rpy[1] << ", " << rpy[2] << " deg)\n";
  os << "  1-sigma along x_S, y_S, z_S:  position " << r.sigma_t_mm.x() << ", " << r.sigma_t_mm.y()
     << ", " << r.sigma_t_mm.z() << " mm;  rotation " << r.sigma_rot_deg.x() << ", "
     << r.sigma_rot_deg.y() << ", " << r.sigma_rot_deg.z() << " deg\n";
  if (r.method == "point") {
    os << "  feature p_B [" << r.p_B.x() << ", " << r.p_B.y() << ", " << r.p_B.z() << "] mm\n";
  }
  os << "  residuals (inliers, nominal poses): RMS " << r.rms << " " << unit << ", max "
     << r.max_residual << " " << unit << "\n";
  os.precision(3);
  os << "  noise check: residuals " << r.noise_scale << " x the stated noise (" << r.noise_dof
     << " degrees of freedom; a right stated noise gives " << r.noise_scale_low << "-"
     << r.noise_scale_high << "; robust scale " << r.robust_scale << "): " << r.noise_verdict
     << "; sigmas scaled by " << std::sqrt(r.covariance_scale) << "\n";
  os.precision(4);
  os << "  " << r.observations.size() << " observations, " << r.outlier_count << " outlier(s)\n";
  os << "  per pose (" << unit << "):  residual   fitted   pose corr. mm / deg   chi2\n";
  for (const auto& o : r.observations) {
    os << "    " << (o.outlier ? "OUTLIER " : "        ") << o.label << ":  " << o.rms << "  "
       << o.rms_fitted << "  " << o.pose_correction_mm << " / " << o.pose_correction_deg << "  "
       << o.chi2 << "\n";
  }
  for (const auto& c : r.closed_form) {
    if (!c.ok) {
      os << "  closed form " << c.method << ": failed\n";
      continue;
    }
    const PoseError e = pose_error_S(r.T_N_S, c.T_N_S);
    os << "  closed form " << c.method << ": differs from the result by " << e.t_mm.norm()
       << " mm, " << e.rot_rad.norm() * kRadToDeg << " deg\n";
  }
  os << "  observability: " << r.observability.diagnosis << "\n";
  for (const auto& w : r.warnings) os << "  WARNING: " << w << "\n";
  for (const auto& g : r.guidance) os << "  advice: " << g << "\n";
  return os.str();
}

bool write_residual_png(const HandEyeResult& r, const std::filesystem::path& file,
                        std::string* error) {
  const int n = static_cast<int>(r.observations.size());
  const int bar = 24, gap = 8, left = 70, right = 20, top = 50, bottom = 60, plot_h = 300;
  const int width = std::max(left + right + n * (bar + gap), 420);
  const int height = top + plot_h + bottom;
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  double vmax = 0.0;
  for (const auto& o : r.observations) vmax = std::max(vmax, o.rms);
  vmax = vmax > 0.0 ? 1.1 * vmax : 1.0;
  const char* unit = r.method == "board" ? "px" : "mm";
  const auto y_of = [&](double v) {
    return top + plot_h - static_cast<int>(std::lround(v / vmax * plot_h));
  };
  // Axis with 5 ticks.
  cv::line(img, {left, top}, {left, top + plot_h}, cv::Scalar(0, 0, 0), 1);
  cv::line(img, {left, top + plot_h}, {width - right, top + plot_h}, cv::Scalar(0, 0, 0), 1);
  for (int k = 0; k <= 5; ++k) {
    const double v = vmax * k / 5.0;
    const int y = y_of(v);
    cv::line(img, {left - 4, y}, {width - right, y}, cv::Scalar(225, 225, 225), 1);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    cv::putText(img, buf, {5, y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
  }
  for (int j = 0; j < n; ++j) {
    const auto& o = r.observations[j];
    const int x = left + gap / 2 + j * (bar + gap);
    const cv::Scalar colour = o.outlier ? cv::Scalar(40, 40, 220) : cv::Scalar(200, 140, 60);
    cv::rectangle(img, {x, y_of(o.rms)}, {x + bar, top + plot_h}, colour, cv::FILLED);
    // Fitted residual (with the pose correction) as a dark inner bar.
    cv::rectangle(img, {x + bar / 3, y_of(o.rms_fitted)}, {x + 2 * bar / 3, top + plot_h},
                  cv::Scalar(60, 60, 60), cv::FILLED);
    if (n <= 40 || j % 5 == 0) {
      cv::putText(img, std::to_string(j), {x + 2, top + plot_h + 15}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                  cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    }
  }
  char title[160];
  std::snprintf(
      title, sizeof title,
      "hand-eye residual per pose (%s RMS), %s; red: outlier, dark: after pose correction", unit,
      r.method == "board" ? "pose-based" : "point-based");
  cv::putText(img, title, {10, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  char sub[160];
  std::snprintf(sub, sizeof sub, "inlier RMS %.4f %s, %d outlier(s), noise %.2f x stated", r.rms,
                unit, r.outlier_count, r.noise_scale);
  cv::putText(img, sub, {10, 38}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  cv::putText(img, "pose", {width / 2, height - 15}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  try {
    if (!cv::imwrite(file.string(), img)) {
      *error = "cannot write " + file.string();
      return false;
    }
  } catch (const cv::Exception& e) {
    *error = "cannot write " + file.string() + ": " + e.what();
    return false;
  }
  return true;
}

}  // namespace seamtrack::calib
