// Accuracy of the hand-eye calibration over seeded synthetic trials: the
// RMS error of T_N_S, the honesty of its reported sigmas, outlier flags and
// the noise check, beside the Cramer-Rao lower bound of the same pose sets;
// --plan: planned against random poses. Usage: calib_accuracy --help
#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "seamtrack/calib/handeye.hpp"
#include "seamtrack/calib/intrinsics.hpp"
#include "seamtrack/calib/laser_plane.hpp"
#include "seamtrack/calib/planner.hpp"
#include "seamtrack/calib/synthetic.hpp"
#include "seamtrack/core/config.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/robot/kinematics.hpp"

namespace {

using namespace seamtrack;
using namespace seamtrack::calib;
constexpr double kRadToDeg = 180.0 / M_PI;
constexpr int kMaxFailurePrints = 3;

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / v.size();
}
double within_3(const std::vector<double>& z) {
  int n = 0;
  for (double v : z) n += std::abs(v) <= 3.0 ? 1 : 0;
  return z.empty() ? NAN : static_cast<double>(n) / z.size();
}
double rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return v.empty() ? NAN : std::sqrt(s / v.size());
}

// Normalised errors e_i / sigma_i of every component of every trial (their
// RMS is 1 when the reported sigmas are right).
std::vector<double> g_z;

bool g_verbose = false;

bool within_3_sigma(const HandEyeResult& r, const Transform& truth, int trial) {
  const PoseError e = pose_error_S(r.T_N_S, truth);
  double z[6];
  for (int i = 0; i < 3; ++i) {
    z[i] = e.t_mm[i] / r.sigma_t_mm[i];
    z[3 + i] = e.rot_rad[i] * kRadToDeg / r.sigma_rot_deg[i];
    g_z.push_back(z[i]);
    g_z.push_back(z[3 + i]);
  }
  if (g_verbose) {
    double zmax = 0.0;
    for (double v : z) zmax = std::max(zmax, std::abs(v));
    if (zmax > 3.0) {
      std::printf(
          "  trial %d outside 3 sigma: error/sigma t [%.2f %.2f %.2f] rot [%.2f %.2f %.2f], "
          "residual variance %.3f, %d outliers\n",
          trial, z[0], z[1], z[2], z[3], z[4], z[5], r.residual_variance, r.outlier_count);
    }
  }
  for (int i = 0; i < 3; ++i) {
    if (std::abs(e.t_mm[i]) > 3.0 * r.sigma_t_mm[i]) return false;
    if (std::abs(e.rot_rad[i]) * kRadToDeg > 3.0 * r.sigma_rot_deg[i]) return false;
  }
  return true;
}

// Mean of the bound's traces over the trials: sqrt of it is the smallest RMS
// error any unbiased estimator can have over the same sets.
struct BoundAccumulator {
  double sum_t = 0.0, sum_r = 0.0;
  Eigen::Vector3d sum_axis_t = Eigen::Vector3d::Zero(), sum_axis_r = Eigen::Vector3d::Zero();
  int n = 0;
  void add(const CramerRaoBound& b) {
    if (!b.ok) return;
    sum_t += b.rms_t_mm * b.rms_t_mm;
    sum_r += b.rms_rot_deg * b.rms_rot_deg;
    sum_axis_t += b.sigma_t_mm.cwiseAbs2();
    sum_axis_r += b.sigma_rot_deg.cwiseAbs2();
    ++n;
  }
  double rms_t() const { return std::sqrt(sum_t / std::max(n, 1)); }
  double rms_r() const { return std::sqrt(sum_r / std::max(n, 1)); }
  void print(double achieved_t, double achieved_r) const {
    const Eigen::Vector3d at = (sum_axis_t / std::max(n, 1)).cwiseSqrt();
    const Eigen::Vector3d ar = (sum_axis_r / std::max(n, 1)).cwiseSqrt();
    std::printf(
        "  Cramer-Rao    bound on the RMS error over these sets: translation %.4f mm, rotation "
        "%.4f deg (%d sets)\n",
        rms_t(), rms_r(), n);
    std::printf(
        "                per axis (x_S, y_S, z_S): t [%.4f %.4f %.4f] mm, rot [%.4f %.4f %.4f] "
        "deg\n",
        at.x(), at.y(), at.z(), ar.x(), ar.y(), ar.z());
    if (std::isfinite(achieved_t)) {
      std::printf("                achieved RMS / bound: translation %.2f, rotation %.2f\n",
                  achieved_t / rms_t(), achieved_r / rms_r());
    }
  }
};

// Scales the noise an observation states (the truth unchanged): factor 2
// states twice the true noise.
void state_noise(double factor, std::vector<PointObservation>* obs) {
  for (auto& o : *obs) {
    o.sigma_mm *= factor;
    if (o.sigma_across_mm > 0.0) o.sigma_across_mm *= factor;
    o.pose_sqrt_cov *= factor;
  }
}
void state_noise(double factor, std::vector<BoardObservation>* obs) {
  for (auto& o : *obs) {
    o.sigma_px *= factor;
    o.pose_sqrt_cov *= factor;
  }
}

// Accumulates one design's trials.
struct DesignStats {
  std::vector<double> et, er;  // |t| mm, |rot| deg
  Eigen::Vector3d sum_t2 = Eigen::Vector3d::Zero(), sum_r2 = Eigen::Vector3d::Zero();
  BoundAccumulator bound;
  int ok = 0, covered = 0, failed = 0, warned = 0;
  void add(const HandEyeResult& r, const Transform& truth, int trial) {
    if (!r.ok) {
      ++failed;
      return;
    }
    ++ok;
    const PoseError e = pose_error_S(r.T_N_S, truth);
    et.push_back(e.t_mm.norm());
    er.push_back(e.rot_rad.norm() * kRadToDeg);
    sum_t2 += e.t_mm.cwiseAbs2();
    sum_r2 += (e.rot_rad * kRadToDeg).cwiseAbs2();
    covered += within_3_sigma(r, truth, trial) ? 1 : 0;
    warned += r.noise_verdict != "consistent" ? 1 : 0;
  }
  void print(const char* name) const {
    const Eigen::Vector3d at = (sum_t2 / std::max(ok, 1)).cwiseSqrt();
    const Eigen::Vector3d ar = (sum_r2 / std::max(ok, 1)).cwiseSqrt();
    std::printf(
        "  %-8s solved %d (%d refused/failed): T_N_S error RMS |t| %.4f mm, |rot| %.4f deg; per "
        "axis t [%.4f %.4f %.4f] mm, rot [%.4f %.4f %.4f] deg; within 3 sigma %.1f %%; noise "
        "warnings %d\n",
        name, ok, failed, rms(et), rms(er), at.x(), at.y(), at.z(), ar.x(), ar.y(), ar.z(),
        100.0 * covered / std::max(ok, 1), warned);
    std::printf("           predicted (Cramer-Rao) RMS |t| %.4f mm, |rot| %.4f deg\n",
                bound.rms_t(), bound.rms_r());
  }
};

// --plan: the planner's poses against random poses within the same limits,
// each driven through the simulator and solved.
int run_plan(int trials, int poses, int outliers, const PlanOptions& base, SyntheticOptions opt,
             const HandEyeOptions& he, bool run_point, bool run_board, double stated,
             int seed_offset) {
  const SensorModel sensor =
      load_sensor_model(std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml");
  opt.outliers = outliers;
  opt.flange_rot_sigma_deg = base.flange_rot_sigma_deg;
  opt.flange_trans_sigma_mm = base.flange_trans_sigma_mm;
  opt.point_sigma_mm = base.sensor_sigma_mm;
  opt.pixel_sigma_px = base.pixel_sigma_px;
  const Transform T_N_S = synthetic_T_N_S();
  const Eigen::Vector3d p_B(750.0, 120.0, 250.0);
  const Transform T_B_T = make_transform(
      Eigen::Vector3d(700.0, -50.0, 200.0),
      Eigen::Quaterniond(Eigen::Matrix3d(Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal())));
  std::printf(
      "plan: %d poses from %d candidates (seed = trial), criterion %s, tilt %.0f-%.0f deg, turn "
      "+-%.0f deg, flange noise %.3f deg / %.3f mm, sensor %.3f mm, pixels %.2f px, %d outliers, "
      "stated noise x%.2f, seed offset %d\n",
      poses, base.candidates, base.criterion.c_str(), base.tilt_min_deg, base.tilt_max_deg,
      base.turn_max_deg, base.flange_rot_sigma_deg, base.flange_trans_sigma_mm,
      base.sensor_sigma_mm, base.pixel_sigma_px, outliers, stated, seed_offset);
  for (const char* method : {"point", "board"}) {
    const bool board = std::string(method) == "board";
    if ((board && !run_board) || (!board && !run_point)) continue;
    g_z.clear();
    DesignStats planned, naive;
    int plan_failures = 0;
    for (int k = 0; k < trials; ++k) {
      PlanOptions po = base;
      po.method = method;
      po.poses = poses;
      po.seed = static_cast<std::uint64_t>(seed_offset + k + 1);
      const PosePlan plan = plan_poses(po, sensor, T_N_S, p_B, T_B_T);
      if (!plan.ok) {
        if (++plan_failures <= kMaxFailurePrints)
          std::printf("plan %d: %s\n", k, plan.error.c_str());
        continue;
      }
      for (int design = 0; design < 2; ++design) {
        std::vector<Transform> T;
        for (const auto& p : design == 0 ? plan.poses : plan.naive) T.push_back(p.T_B_N);
        DesignStats& st = design == 0 ? planned : naive;
        const std::uint64_t seed = 7000 + static_cast<std::uint64_t>(seed_offset + k);
        if (!board) {
          const auto set = observe_point_poses(T, T_N_S, p_B, seed, opt);
          std::vector<PointObservation> in;
          for (std::size_t j = 0; j < set.observations.size(); ++j)
            if (!set.is_outlier[j]) in.push_back(set.observations[j]);
          st.bound.add(point_based_crlb(in, T_N_S, p_B));
          auto given = set.observations;
          state_noise(stated, &given);
          st.add(calibrate_point_based(given, he), T_N_S, k);
        } else {
          const auto set =
              observe_board_poses(T, T_N_S, T_B_T, sensor, seed, ChessboardSpec{}, opt);
          std::vector<BoardObservation> in;
          for (std::size_t j = 0; j < set.observations.size(); ++j)
            if (!set.is_outlier[j]) in.push_back(set.observations[j]);
          st.bound.add(pose_based_crlb(in, sensor, T_N_S, T_B_T));
          auto given = set.observations;
          state_noise(stated, &given);
          st.add(calibrate_pose_based(given, sensor, he), T_N_S, k);
        }
      }
    }
    std::printf("%s-based, %d trials (%d plans failed):\n", method, trials, plan_failures);
    planned.print("planned");
    std::printf("           achieved / predicted: translation %.2f, rotation %.2f\n",
                rms(planned.et) / planned.bound.rms_t(), rms(planned.er) / planned.bound.rms_r());
    naive.print("random");
    std::printf("  gain of the plan over random poses: translation x%.2f, rotation x%.2f\n",
                rms(naive.et) / rms(planned.et), rms(naive.er) / rms(planned.er));
    if (!board) {
      PlanOptions po = base;
      po.poses = poses;
      const PointRotationBound any = point_rotation_bound(po, sensor, T_N_S);
      if (!any.ok) {
        std::printf("  bound over every point plan: %s\n", any.error.c_str());
      } else {
        std::printf(
            "  bound over every point plan (feature anywhere in the image, p_B known, any "
            "tilts): RMS |rot| >= %.4f deg (design found %.4f deg, per axis [%.4f %.4f %.4f] "
            "deg, %d pixels); planned achieved / it %.2f, random achieved / it %.2f\n",
            any.rms_rot_deg, any.design_rms_rot_deg, any.sigma_rot_deg.x(), any.sigma_rot_deg.y(),
            any.sigma_rot_deg.z(), any.grid_points, rms(planned.er) / any.rms_rot_deg,
            rms(naive.er) / any.rms_rot_deg);
        for (std::size_t i = 0; i < any.support_p_S.size(); ++i)
          std::printf(
              "    design: %.1f %% of the poses with the feature at p_S [%.2f %.2f %.2f] mm\n",
              100.0 * any.support_share[i], any.support_p_S[i].x(), any.support_p_S[i].y(),
              any.support_p_S[i].z());
      }
    }
  }
  return 0;
}

// --sets: the committed intrinsics and laser-plane sets against the model
// they were rendered with (testdata/sensor.yaml; the views file's truth),
// and one view in ten of another scene over `sweeps` seeded laser-plane sets.
int run_sets(int sweeps, int first_seed) {
  const std::string root = std::string(SEAMTRACK_SOURCE_DIR) + "/testdata";
  const SensorModel truth = load_sensor_model(root + "/sensor.yaml");
  std::vector<std::pair<std::string, cv::Mat>> images;
  for (int v = 0; v < 12; ++v) {
    char name[64];
    std::snprintf(name, sizeof name, "/calib/intrinsics/board_%02d.png", v);
    images.emplace_back(root + name, cv::imread(root + name, cv::IMREAD_GRAYSCALE));
  }
  struct Case {
    const char* name;
    bool fix_k1, fix_k2;
  };
  std::printf(
      "committed intrinsics (testdata/calib/intrinsics, 12 images; truth testdata/sensor.yaml):\n");
  for (const Case c : {Case{"default", false, false}, Case{"--fix-k2", false, true},
                       Case{"--fix-k1 --fix-k2", true, true}}) {
    IntrinsicsOptions io;
    io.fix_k1 = c.fix_k1;
    io.fix_k2 = c.fix_k2;
    const IntrinsicsResult r = calibrate_intrinsics(images, ChessboardSpec{}, truth, io);
    if (!r.ok) {
      std::printf("  %-18s refused: %s\n", c.name, r.error.c_str());
      continue;
    }
    const char* names[] = {"fx", "fy", "k1", "k2", "p1", "p2"};
    const double est[] = {r.camera.fx,      r.camera.fy,      r.camera.dist[0],
                          r.camera.dist[1], r.camera.dist[2], r.camera.dist[3]};
    const double sig[] = {r.sigma.fx,      r.sigma.fy,      r.sigma.dist[0],
                          r.sigma.dist[1], r.sigma.dist[2], r.sigma.dist[3]};
    const double tru[] = {truth.camera.fx,      truth.camera.fy,      truth.camera.dist[0],
                          truth.camera.dist[1], truth.camera.dist[2], truth.camera.dist[3]};
    std::printf("  %-18s written, RMS %.4f px; |error| / stated sigma of the free values:", c.name,
                r.rms_px);
    double worst = 0.0;
    for (int i = 0; i < 6; ++i) {
      if (!(sig[i] > 0.0)) {
        std::printf(" %s fixed (%s)", names[i], est[i] == tru[i] ? "= truth" : "NOT the truth");
        continue;
      }
      const double z = std::abs(est[i] - tru[i]) / sig[i];
      worst = std::max(worst, z);
      std::printf(" %s %.2f", names[i], z);
    }
    std::printf("; largest %.2f (within 1 sigma: %s)\n", worst, worst <= 1.0 ? "yes" : "no");
  }
  // The committed laser-plane views.
  const std::string views_file = root + "/calib/laser_plane/views.yaml";
  const ConfigNode vf = ConfigNode::load_file(views_file);
  LaserPlane lp_truth;
  lp_truth.n_S = Eigen::Vector3d(vf.at("truth").at("n").as_doubles().data()).normalized();
  lp_truth.d_mm = vf.at("truth").at("d_mm").as_double();
  const LaserPlaneResult lp =
      calibrate_laser_plane(load_laser_plane_views(views_file, truth), truth);
  if (!lp.ok) {
    std::printf("committed laser-plane views: refused: %s\n", lp.error.c_str());
  } else {
    const double angle = std::acos(std::min(1.0, lp.plane.n_S.dot(lp_truth.n_S))) * kRadToDeg;
    const double tilt_sigma = std::hypot(lp.sigma_tilt_deg[0], lp.sigma_tilt_deg[1]);
    std::printf(
        "committed laser-plane views (6): normal %.6f deg from the truth (stated tilt sigma %.6f / "
        "%.6f deg, error / their RSS %.2f), offset error %.6f mm (stated sigma %.6f mm, ratio "
        "%.2f), RMS %.5f mm\n",
        angle, lp.sigma_tilt_deg[0], lp.sigma_tilt_deg[1], angle / tilt_sigma,
        lp.plane.d_mm - lp_truth.d_mm, lp.sigma_d_mm,
        std::abs(lp.plane.d_mm - lp_truth.d_mm) / lp.sigma_d_mm, lp.rms_mm);
  }
  // One view in ten of another scene (view 3 shows view 7's image).
  constexpr int kViews = 10;
  constexpr std::size_t kBad = 3, kSource = 7;
  SensorModel t2 = truth;
  t2.laser_plane_S.n_S = Eigen::Vector3d(1.0, 0.004, -0.0035).normalized();
  t2.laser_plane_S.d_mm = 0.05;
  int named = 0, only_it = 0, solved = 0, clean_ok = 0, clean_rejected = 0;
  std::vector<double> angles, clean_angles;
  for (int k = 0; k < sweeps; ++k) {
    const auto set = make_laser_plane_set(t2, kViews, static_cast<std::uint64_t>(first_seed + k));
    std::vector<LaserPlaneView> views;
    for (std::size_t v = 0; v < set.images.size(); ++v)
      views.push_back({"view " + std::to_string(v), set.T_S_P[v],
                       extract_stripe_pixels(set.images[v == kBad ? kSource : v], truth)});
    std::vector<LaserPlaneView> clean;
    for (std::size_t v = 0; v < set.images.size(); ++v)
      clean.push_back(
          {"view " + std::to_string(v), set.T_S_P[v], extract_stripe_pixels(set.images[v], truth)});
    const LaserPlaneResult c = calibrate_laser_plane(clean, truth);
    clean_ok += c.ok ? 1 : 0;
    clean_rejected += c.ok ? static_cast<int>(c.rejected_views.size()) : 0;
    if (c.ok)
      clean_angles.push_back(std::acos(std::min(1.0, c.plane.n_S.dot(t2.laser_plane_S.n_S))) *
                             kRadToDeg);
    const LaserPlaneResult r = calibrate_laser_plane(views, truth);
    if (!r.ok) continue;
    ++solved;
    const bool it = std::find(r.rejected_views.begin(), r.rejected_views.end(), "view 3") !=
                    r.rejected_views.end();
    named += it ? 1 : 0;
    only_it += it && r.rejected_views.size() == 1 ? 1 : 0;
    angles.push_back(std::acos(std::min(1.0, r.plane.n_S.dot(t2.laser_plane_S.n_S))) * kRadToDeg);
  }
  std::printf(
      "one view of another scene in ten, seeds %d-%d: solved %d/%d, the bad view named and left "
      "out %d, only it %d; plane error RMS %.5f deg, max %.5f deg   [target 0.05 deg]\n",
      first_seed, first_seed + sweeps - 1, solved, sweeps, named, only_it, rms(angles),
      angles.empty() ? NAN : *std::max_element(angles.begin(), angles.end()));
  std::printf(
      "the same sets with every view right: solved %d/%d, views wrongly left out %d; plane error "
      "RMS %.5f deg, max %.5f deg\n",
      clean_ok, sweeps, clean_rejected, rms(clean_angles),
      clean_angles.empty() ? NAN : *std::max_element(clean_angles.begin(), clean_angles.end()));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  int trials = 100, poses = 20, outliers = 2;
  double joint_deg = 0.01;
  bool sphere = false, fk = false, run_point = true, run_board = true, bound_only = false,
       exact_poses = false;
  SyntheticOptions opt;
  HandEyeOptions he_options;
  bool wide = false;
  std::vector<double> board_spread;
  CLI::App app(
      "calib_accuracy: hand-eye accuracy of T_N_S against its Cramer-Rao bound over seeded "
      "synthetic trials");
  app.add_option("--trials", trials, "seeded trials");
  app.add_option("--poses", poses, "robot poses per set");
  app.add_option("--outliers", outliers, "outlier observations per set");
  app.add_option("--joint-deg", joint_deg, "joint noise, 1 sigma (deg)");
  app.add_option("--point-mm", opt.point_sigma_mm, "sensor point noise, 1 sigma (mm)");
  app.add_option("--tilt-min", opt.tilt_min_deg, "smallest sensor tilt about the feature (deg)");
  app.add_option("--tilt-max", opt.tilt_max_deg, "largest sensor tilt about the feature (deg)");
  app.add_option("--turn-max", opt.turn_max_deg, "largest turn about the sensor axis (deg)");
  app.add_option("--fov-half-width", opt.fov_half_width_mm, "feature within +-W across (mm)");
  app.add_option("--depth-min", opt.fov_depth_min_mm, "feature depth range, z_S min (mm)");
  app.add_option("--depth-max", opt.fov_depth_max_mm, "feature depth range, z_S max (mm)");
  app.add_option("--board-spread", board_spread,
                 "board centre half-ranges about the S origin, K axes (mm): X Y Z")
      ->expected(3)
      ->delimiter(',');
  app.add_flag("--fov-corners", opt.fov_corners, "the feature at the corners of the field of view");
  app.add_flag("--wide", wide,
               "the best realistic set: --fov-corners --fov-half-width 6 --depth-min -4.5 "
               "--depth-max 4.8 --tilt-min 20 --tilt-max 45 --turn-max 90");
  app.add_flag("--sphere", sphere, "the feature is a sphere's centre (else a corner)");
  app.add_flag("--fk", fk, "joint noise through the RX160 kinematics (else flange-pose noise)");
  bool point_only = false, board_only = false;
  app.add_flag("--point-only", point_only, "point-based only")
      ->excludes(app.add_flag("--board-only", board_only, "pose-based (board) only"));
  app.add_flag("--bound-only", bound_only,
               "the Cramer-Rao bound of the pose sets only (no solving)");
  app.add_flag("--exact-poses", exact_poses,
               "the estimators are told the flange poses are exact (ablation of the "
               "errors-in-variables pose corrections)");
  app.add_option("--scale-floor", he_options.min_covariance_scale,
                 "covariance scaled by max(residual variance, F) (default 1; 0: literal)");
  app.add_flag("!--no-robust", he_options.robust,
               "plain least squares (no Cauchy loss, no outlier rejection)");
  app.add_flag("--verbose", g_verbose, "name every trial whose error is outside 3 sigma");
  bool plan_mode = false;
  double stated = 1.0;
  int seed_offset = 0;
  PlanOptions plan_options;
  plan_options.flange_rot_sigma_deg = 0.007;
  plan_options.flange_trans_sigma_mm = 0.03;
  app.add_flag("--plan", plan_mode,
               "planned poses (seamtrack calib plan) against random poses within the same limits, "
               "flange-pose noise --flange-deg / --flange-mm (outliers default 0)");
  app.add_option("--flange-deg", plan_options.flange_rot_sigma_deg,
                 "--plan: flange rotation noise per axis, 1 sigma (default 0.007 deg)");
  app.add_option("--flange-mm", plan_options.flange_trans_sigma_mm,
                 "--plan: flange translation noise per axis, 1 sigma (default 0.03 mm)");
  app.add_option("--candidates", plan_options.candidates, "--plan: random candidates per plan");
  app.add_option("--criterion", plan_options.criterion, "--plan: A or D");
  app.add_option("--plan-tilt-max", plan_options.tilt_max_deg, "--plan: largest tilt (deg)");
  app.add_option("--plan-turn-max", plan_options.turn_max_deg, "--plan: largest turn (deg)");
  app.add_option("--seed", seed_offset,
                 "--plan: offset of the plan and noise seeds (another offset: out-of-sample)");
  bool sets_mode = false;
  int sweeps = 20, first_seed = 31;
  app.add_flag("--sets", sets_mode,
               "the committed intrinsics and laser-plane sets against their truth, and one "
               "laser-plane view in ten of another scene over --sweeps seeded sets");
  app.add_option("--sweeps", sweeps, "--sets: seeded laser-plane sets (default 20)");
  app.add_option("--first-seed", first_seed, "--sets: the first seed (default 31)");
  auto* outliers_opt = app.get_option("--outliers");
  app.add_option("--stated-noise", stated,
                 "the noise the estimator is told, as a multiple of the true noise (default 1)");
  CLI11_PARSE(app, argc, argv);
  if (sets_mode) return run_sets(sweeps, first_seed);
  if (plan_mode) {
    if (point_only) run_board = false;
    if (board_only) run_point = false;
    plan_options.sensor_sigma_mm = opt.point_sigma_mm;
    plan_options.pixel_sigma_px = opt.pixel_sigma_px;
    return run_plan(trials, poses, outliers_opt->count() > 0 ? outliers : 0, plan_options, opt,
                    he_options, run_point, run_board, stated, seed_offset);
  }
  if (trials < 1 || poses < 3 || outliers < 0 || joint_deg < 0.0 || opt.point_sigma_mm < 0.0 ||
      opt.fov_half_width_mm <= 0.0 || he_options.min_covariance_scale < 0.0) {
    std::fprintf(stderr,
                 "calib_accuracy: --trials must be >= 1, --poses >= 3, --outliers, --joint-deg, "
                 "--point-mm and --scale-floor >= 0, --fov-half-width > 0\n");
    return 2;
  }
  if (point_only) run_board = false;
  if (board_only) run_point = false;
  if (board_spread.size() == 3)
    opt.board_spread_mm = Eigen::Vector3d(board_spread[0], board_spread[1], board_spread[2]);
  if (wide) {
    // The best realistic pose set found with the bound (calib/README.md):
    // the feature at the corners of the field of view (0.3-0.5 mm inside
    // the sensor's edges), tilts of 20-45 deg, turns of up to 90 deg.
    opt.fov_corners = true;
    opt.fov_half_width_mm = 6.0;
    opt.fov_depth_min_mm = -4.5;
    opt.fov_depth_max_mm = 4.8;
    opt.tilt_min_deg = 20.0;
    opt.tilt_max_deg = 45.0;
    opt.turn_max_deg = 90.0;
  }
  opt.joint_sigma_deg = joint_deg;
  opt.outliers = outliers;
  opt.sphere = sphere;
  // --fk: joint noise through the RX160 model's forward kinematics (else the
  // equivalent flange-pose noise).
  const robot::Kinematics kin(robot::load_robot_model(robot::default_robot_model_path()));
  if (fk) {
    opt.fk = [&](const Vector6d& q) { return kin.forward(q); };
    opt.ik = [&](const Transform& T, const Vector6d& seed) -> std::optional<Vector6d> {
      const auto q = kin.inverse_nearest(T, seed);
      if (!q) return std::nullopt;
      return Vector6d(*q);
    };
    opt.q_seed = kin.model().q_home;
  }
  std::printf("robot noise: %s\n",
              fk ? "joint noise through the RX160 forward kinematics"
                 : "equivalent flange-pose noise (sqrt(2) sigma_q, sigma_q x 650 mm)");

  // ---- point-based
  if (run_point) {
    g_z.clear();
    std::vector<double> et, er, st, sr, rv;
    BoundAccumulator bound;
    int ok = 0, covered = 0, failures = 0, outliers_found = 0, outliers_true = 0, false_flags = 0,
        noise_warnings = 0;
    for (int k = 0; k < trials; ++k) {
      const auto set = make_point_set(poses, 1000 + k, opt);
      // The bound of the observations an estimator keeps (the true inliers),
      // with the generator's noise: a corner's p_S is on the laser plane
      // (noise in y_S and z_S only); a sphere centre has the fit's sigma.
      std::vector<PointObservation> inliers;
      std::vector<Eigen::Matrix3d> cov;
      for (std::size_t j = 0; j < set.observations.size(); ++j) {
        if (set.is_outlier[j]) continue;
        const auto& o = set.observations[j];
        inliers.push_back(o);
        const double s2 = o.sigma_mm * o.sigma_mm;
        // Without robot noise an exact x_S = 0 would be an exact constraint
        // (infinite information): then the estimator's model, s^2 on all three.
        const bool in_plane = !sphere && joint_deg > 0.0;
        cov.push_back(in_plane ? Eigen::Matrix3d(Eigen::Vector3d(0.0, s2, s2).asDiagonal())
                               : Eigen::Matrix3d(s2 * Eigen::Matrix3d::Identity()));
      }
      bound.add(point_based_crlb(inliers, set.T_N_S_true, set.p_B_true, cov));
      if (bound_only) continue;
      std::vector<PointObservation> given = set.observations;
      if (exact_poses)
        for (auto& o : given) o.pose_sqrt_cov.setZero();
      state_noise(stated, &given);
      const HandEyeResult r = calibrate_point_based(given, he_options);
      if (!r.ok) {
        if (++failures <= kMaxFailurePrints)
          std::printf("point trial %d failed: %s\n", k, r.error.c_str());
        continue;
      }
      ++ok;
      const PoseError e = pose_error_S(r.T_N_S, set.T_N_S_true);
      et.push_back(e.t_mm.norm());
      er.push_back(e.rot_rad.norm() * kRadToDeg);
      st.push_back(r.sigma_t_mm.norm());
      sr.push_back(r.sigma_rot_deg.norm());
      rv.push_back(r.residual_variance);
      noise_warnings += r.noise_verdict != "consistent" ? 1 : 0;
      covered += within_3_sigma(r, set.T_N_S_true, k) ? 1 : 0;
      for (std::size_t j = 0; j < set.is_outlier.size(); ++j) {
        outliers_true += set.is_outlier[j];
        outliers_found += set.is_outlier[j] && r.observations[j].outlier;
        false_flags += !set.is_outlier[j] && r.observations[j].outlier;
      }
    }
    char placement[160];
    if (sphere) {
      std::snprintf(placement, sizeof placement,
                    "sphere centre at x_S +-(0.4-0.8) R, y_S +-2, z_S -0.5..3 mm (R %.1f mm)",
                    opt.sphere_radius_mm);
    } else {
      std::snprintf(placement, sizeof placement, "feature %s in y_S +-%.1f, z_S %.1f..%.1f mm",
                    opt.fov_corners ? "at the corners" : "uniform", opt.fov_half_width_mm,
                    opt.fov_depth_min_mm, opt.fov_depth_max_mm);
    }
    std::printf(
        "point-based (%s), %d poses, joint noise %.3f deg, point noise %.3f mm, %d outliers, "
        "tilt %.0f-%.0f deg, turn +-%.0f deg, %s%s: %d/%d trials solved%s\n",
        sphere ? "sphere centres" : "corner points", poses, joint_deg, opt.point_sigma_mm, outliers,
        opt.tilt_min_deg, opt.tilt_max_deg, opt.turn_max_deg, placement,
        exact_poses ? ", estimator told the poses are exact" : "", ok, trials,
        bound_only ? " (bound only: nothing solved)" : "");
    if (!bound_only) {
      std::printf(
          "  T_N_S error   translation RMS %.4f mm (median %.4f), rotation RMS %.4f deg (median "
          "%.4f)   [target 0.05 mm / 0.01 deg]\n",
          rms(et), median(et), rms(er), median(er));
      std::printf(
          "  reported      sigma |t| median %.4f mm, sigma |rot| median %.4f deg; residual "
          "variance mean %.3f (1 = stated noise right)\n",
          median(st), median(sr), mean(rv));
      std::printf("  within 3-sigma (all 6 components): %d/%d = %.1f %%\n", covered, ok,
                  100.0 * covered / std::max(ok, 1));
      std::printf(
          "  RMS of error / reported sigma over all components: %.2f (1 = honest); components "
          "within 3 sigma %.1f %%\n",
          rms(g_z), 100.0 * within_3(g_z));
      std::printf("  outliers flagged %d/%d, inliers wrongly flagged %d\n", outliers_found,
                  outliers_true, false_flags);
      std::printf("  noise check: warned in %d/%d solved sets (stated noise x%.2f the true)\n",
                  noise_warnings, ok, stated);
    }
    bound.print(bound_only ? NAN : rms(et), rms(er));
    if (!sphere && !(joint_deg > 0.0)) {
      std::printf(
          "                (no robot noise: bound with the point noise on x_S too; the corners "
          "have none across the laser plane, so it does not bound this estimator)\n");
    }
  }

  // ---- pose-based
  if (run_board) {
    g_z.clear();
    const SensorModel sensor =
        load_sensor_model(std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml");
    std::vector<double> et, er, pt, pr, at, ar, bt, br;
    BoundAccumulator bound;
    int ok = 0, covered = 0, failures = 0, noise_warnings = 0;
    for (int k = 0; k < trials; ++k) {
      const auto set = make_board_set(poses, 5000 + k, sensor, ChessboardSpec{}, opt);
      std::vector<BoardObservation> inliers;
      for (std::size_t j = 0; j < set.observations.size(); ++j)
        if (!set.is_outlier[j]) inliers.push_back(set.observations[j]);
      bound.add(pose_based_crlb(inliers, sensor, set.T_N_S_true, set.T_B_T_true));
      if (bound_only) continue;
      std::vector<BoardObservation> given = set.observations;
      if (exact_poses)
        for (auto& o : given) o.pose_sqrt_cov.setZero();
      state_noise(stated, &given);
      const HandEyeResult r = calibrate_pose_based(given, sensor, he_options);
      if (!r.ok) {
        if (++failures <= kMaxFailurePrints)
          std::printf("board trial %d failed: %s\n", k, r.error.c_str());
        continue;
      }
      ++ok;
      const PoseError e = pose_error_S(r.T_N_S, set.T_N_S_true);
      et.push_back(e.t_mm.norm());
      er.push_back(e.rot_rad.norm() * kRadToDeg);
      noise_warnings += r.noise_verdict != "consistent" ? 1 : 0;
      covered += within_3_sigma(r, set.T_N_S_true, k) ? 1 : 0;
      for (const auto& cf : r.closed_form) {
        if (!cf.ok) continue;
        const PoseError c = pose_error_S(cf.T_N_S, set.T_N_S_true);
        (cf.method == "PARK" ? pt : at).push_back(c.t_mm.norm());
        (cf.method == "PARK" ? pr : ar).push_back(c.rot_rad.norm() * kRadToDeg);
      }
    }
    std::printf(
        "pose-based (chessboard 7x4 x 1 mm), %d poses, joint noise %.3f deg, pixel noise %.2f px, "
        "%d outlier poses, tilt %.0f-%.0f deg, board spread +-[%.1f %.1f %.1f] mm%s: %d/%d "
        "solved%s\n",
        poses, joint_deg, opt.pixel_sigma_px, outliers, opt.tilt_min_deg, opt.tilt_max_deg,
        opt.board_spread_mm.x(), opt.board_spread_mm.y(), opt.board_spread_mm.z(),
        exact_poses ? ", estimator told the poses are exact" : "", ok, trials,
        bound_only ? " (bound only: nothing solved)" : "");
    if (!bound_only) {
      std::printf(
          "  refined       median translation %.4f mm, rotation %.4f deg (RMS %.4f mm, %.4f "
          "deg)\n",
          median(et), median(er), rms(et), rms(er));
      std::printf("  PARK          median translation %.4f mm, rotation %.4f deg\n", median(pt),
                  median(pr));
      std::printf("  ANDREFF       median translation %.4f mm, rotation %.4f deg\n", median(at),
                  median(ar));
      const double bpt = std::min(median(pt), median(at)), bpr = std::min(median(pr), median(ar));
      std::printf(
          "  improvement over the better closed form: translation x%.2f, rotation x%.2f   [target "
          "x2 on both]\n",
          bpt / median(et), bpr / median(er));
      std::printf("  within 3-sigma (all 6 components): %d/%d = %.1f %%\n", covered, ok,
                  100.0 * covered / std::max(ok, 1));
      std::printf(
          "  RMS of error / reported sigma over all components: %.2f (1 = honest); components "
          "within 3 sigma %.1f %%\n",
          rms(g_z), 100.0 * within_3(g_z));
      std::printf("  noise check: warned in %d/%d solved sets (stated noise x%.2f the true)\n",
                  noise_warnings, ok, stated);
    }
    bound.print(bound_only ? NAN : rms(et), rms(er));
  }
  return 0;
}
