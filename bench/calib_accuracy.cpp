// Accuracy of the hand-eye calibration over seeded synthetic trials: the
// figures issue 7 asks for. Usage: calib_accuracy [--trials N] [--poses M]
//   [--joint-deg S] [--outliers K] [--sphere] [--fk]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "seamtrack/calib/handeye.hpp"
#include "seamtrack/calib/synthetic.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/robot/kinematics.hpp"

namespace {

using namespace seamtrack;
using namespace seamtrack::calib;
constexpr double kRadToDeg = 180.0 / M_PI;

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
double rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return v.empty() ? NAN : std::sqrt(s / v.size());
}

// Normalised errors e_i / sigma_i of every component of every trial (their
// RMS is 1 when the reported sigmas are right).
std::vector<double> g_z;

bool within_3_sigma(const HandEyeResult& r, const Transform& truth) {
  const PoseError e = pose_error_S(r.T_N_S, truth);
  for (int i = 0; i < 3; ++i) {
    g_z.push_back(e.t_mm[i] / r.sigma_t_mm[i]);
    g_z.push_back(e.rot_rad[i] * kRadToDeg / r.sigma_rot_deg[i]);
  }
  for (int i = 0; i < 3; ++i) {
    if (std::abs(e.t_mm[i]) > 3.0 * r.sigma_t_mm[i]) return false;
    if (std::abs(e.rot_rad[i]) * kRadToDeg > 3.0 * r.sigma_rot_deg[i]) return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  int trials = 100, poses = 20, outliers = 2;
  double joint_deg = 0.01;
  bool sphere = false;
  bool fk = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--trials" && i + 1 < argc)
      trials = std::atoi(argv[++i]);
    else if (a == "--poses" && i + 1 < argc)
      poses = std::atoi(argv[++i]);
    else if (a == "--outliers" && i + 1 < argc)
      outliers = std::atoi(argv[++i]);
    else if (a == "--joint-deg" && i + 1 < argc)
      joint_deg = std::atof(argv[++i]);
    else if (a == "--sphere")
      sphere = true;
    else if (a == "--fk")
      fk = true;
    else {
      std::fprintf(stderr,
                   "usage: calib_accuracy [--trials N] [--poses M] [--joint-deg S] [--outliers K] "
                   "[--sphere] [--fk]\n");
      return 2;
    }
  }
  SyntheticOptions opt;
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
  {
    g_z.clear();
    std::vector<double> et, er, st, sr;
    int ok = 0, covered = 0, outliers_found = 0, outliers_true = 0, false_flags = 0;
    for (int k = 0; k < trials; ++k) {
      const auto set = make_point_set(poses, 1000 + k, opt);
      const HandEyeResult r = calibrate_point_based(set.observations);
      if (!r.ok) {
        std::printf("point trial %d failed: %s\n", k, r.error.c_str());
        continue;
      }
      ++ok;
      const PoseError e = pose_error_S(r.T_N_S, set.T_N_S_true);
      et.push_back(e.t_mm.norm());
      er.push_back(e.rot_rad.norm() * kRadToDeg);
      st.push_back(r.sigma_t_mm.norm());
      sr.push_back(r.sigma_rot_deg.norm());
      covered += within_3_sigma(r, set.T_N_S_true) ? 1 : 0;
      for (std::size_t j = 0; j < set.is_outlier.size(); ++j) {
        outliers_true += set.is_outlier[j];
        outliers_found += set.is_outlier[j] && r.observations[j].outlier;
        false_flags += !set.is_outlier[j] && r.observations[j].outlier;
      }
    }
    std::printf(
        "point-based (%s), %d poses, joint noise %.3f deg, point noise %.3f mm, %d outliers: %d/%d "
        "trials solved\n",
        sphere ? "sphere centres" : "corner points", poses, joint_deg, opt.point_sigma_mm, outliers,
        ok, trials);
    std::printf(
        "  T_N_S error   translation RMS %.4f mm (median %.4f), rotation RMS %.4f deg (median "
        "%.4f)\n",
        rms(et), median(et), rms(er), median(er));
    std::printf("  reported      sigma |t| median %.4f mm, sigma |rot| median %.4f deg\n",
                median(st), median(sr));
    std::printf("  within 3-sigma (all 6 components): %d/%d = %.1f %%\n", covered, ok,
                100.0 * covered / std::max(ok, 1));
    std::printf("  RMS of error / reported sigma over all components: %.2f (1 = honest)\n",
                rms(g_z));
    std::printf("  outliers flagged %d/%d, inliers wrongly flagged %d\n", outliers_found,
                outliers_true, false_flags);
  }

  // ---- pose-based
  {
    g_z.clear();
    const SensorModel sensor =
        load_sensor_model(std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml");
    std::vector<double> et, er, pt, pr, at, ar, bt, br;
    int ok = 0, covered = 0;
    for (int k = 0; k < trials; ++k) {
      const auto set = make_board_set(poses, 5000 + k, sensor, ChessboardSpec{}, opt);
      const HandEyeResult r = calibrate_pose_based(set.observations, sensor);
      if (!r.ok) {
        std::printf("board trial %d failed: %s\n", k, r.error.c_str());
        continue;
      }
      ++ok;
      const PoseError e = pose_error_S(r.T_N_S, set.T_N_S_true);
      et.push_back(e.t_mm.norm());
      er.push_back(e.rot_rad.norm() * kRadToDeg);
      covered += within_3_sigma(r, set.T_N_S_true) ? 1 : 0;
      double best_t = INFINITY, best_r = INFINITY;
      for (const auto& cf : r.closed_form) {
        if (!cf.ok) continue;
        const PoseError c = pose_error_S(cf.T_N_S, set.T_N_S_true);
        (cf.method == "PARK" ? pt : at).push_back(c.t_mm.norm());
        (cf.method == "PARK" ? pr : ar).push_back(c.rot_rad.norm() * kRadToDeg);
        best_t = std::min(best_t, c.t_mm.norm());
        best_r = std::min(best_r, c.rot_rad.norm() * kRadToDeg);
      }
      bt.push_back(best_t);
      br.push_back(best_r);
    }
    std::printf(
        "pose-based (chessboard 7x4 x 1 mm), %d poses, joint noise %.3f deg, pixel noise %.2f px, "
        "%d outlier poses: %d/%d solved\n",
        poses, joint_deg, opt.pixel_sigma_px, outliers, ok, trials);
    std::printf(
        "  refined       median translation %.4f mm, rotation %.4f deg (RMS %.4f mm, %.4f deg)\n",
        median(et), median(er), rms(et), rms(er));
    std::printf("  PARK          median translation %.4f mm, rotation %.4f deg\n", median(pt),
                median(pr));
    std::printf("  ANDREFF       median translation %.4f mm, rotation %.4f deg\n", median(at),
                median(ar));
    const double bpt = std::min(median(pt), median(at)), bpr = std::min(median(pr), median(ar));
    std::printf("  improvement over the better closed form: translation x%.1f, rotation x%.1f\n",
                bpt / median(et), bpr / median(er));
    std::printf("  within 3-sigma (all 6 components): %d/%d = %.1f %%\n", covered, ok,
                100.0 * covered / std::max(ok, 1));
    std::printf("  RMS of error / reported sigma over all components: %.2f (1 = honest)\n",
                rms(g_z));
  }
  return 0;
}
