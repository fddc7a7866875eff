// run_procedure(): the closed loop of a procedure in simulation, and its
// evaluation against the ground truth (see procedures.hpp).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "seamtrack/robot/procedures.hpp"

namespace seamtrack::robot {

PolylineDistance distance_to_polyline(const std::vector<Eigen::Vector3d>& polyline,
                                      const Eigen::Vector3d& p_B) {
  PolylineDistance best;
  best.distance_mm = std::numeric_limits<double>::infinity();
  if (polyline.empty()) return best;
  if (polyline.size() == 1) return {(p_B - polyline[0]).norm(), 0.0};
  double s = 0.0;
  for (std::size_t i = 0; i + 1 < polyline.size(); ++i) {
    const Eigen::Vector3d a = polyline[i];
    const Eigen::Vector3d ab = polyline[i + 1] - a;
    const double len2 = ab.squaredNorm();
    const double len = std::sqrt(len2);
    const double u = len2 > 0.0 ? std::clamp((p_B - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const double d = (p_B - (a + u * ab)).norm();
    if (d < best.distance_mm) best = {d, s + u * len};
    s += len;
  }
  return best;
}

namespace {

double polyline_length(const std::vector<Eigen::Vector3d>& p) {
  double s = 0.0;
  for (std::size_t i = 1; i < p.size(); ++i) s += (p[i] - p[i - 1]).norm();
  return s;
}

// A point counts as on the seam (for the errors) when its nearest point is
// inside the polyline, not at one of its ends.
constexpr double kEndMarginMm = 0.5;

}  // namespace

ProcedureReport run_procedure(const ProcedureOptions& options, const Kinematics& kinematics,
                              const JointVector& q_start, ProcedureIo& io,
                              const std::vector<Eigen::Vector3d>& truth_B, std::size_t max_cycles) {
  ProcedureReport rep;
  rep.procedure = options.procedure;
  rep.truth_B = truth_B;
  const double truth_len = polyline_length(truth_B);
  ProcedureController ctl(options, kinematics);
  ctl.start(q_start);
  const double T = static_cast<double>(options.motion.cycle_ns) * 1e-9;

  std::vector<SeamLocation> arrived;
  arrived.reserve(16);
  JointVector q_m = q_start;
  std::vector<Transform> tool;  // setpoints for the finite differences
  tool.reserve(4);
  bool started = false;
  double min_cruise = std::numeric_limits<double>::infinity();
  std::size_t prev_ahead = 0;
  double sum_speed = 0.0;
  std::size_t moving_cycles = 0;
  double laser_sq = 0.0;
  std::size_t laser_n = 0;
  double weld_s_min = 1e300, weld_s_max = -1e300;
  bool finished = false;
  for (std::size_t k = 0; k < max_cycles; ++k) {
    const CycleCommand cmd = ctl.cycle(arrived, q_m);
    if (!cmd.ik_ok && rep.error.empty()) {
      rep.error = "inverse kinematics failed at cycle " + std::to_string(k);
    }
    q_m = io.robot_step(cmd.q_d, cmd.qd_d);
    arrived.clear();
    io.sensor_cycle(arrived);
    rep.seam_locations += arrived.size();
    ++rep.cycles;

    // Setpoint figures (every setpoint).
    tool.push_back(cmd.tool.T_B_T);
    if (tool.size() > 3) tool.erase(tool.begin());
    if (tool.size() >= 2) {
      const Eigen::Vector3d d1 =
          tool[tool.size() - 1].translation() - tool[tool.size() - 2].translation();
      const double v1 = d1.norm() / T;
      rep.max_speed_mm_s = std::max(rep.max_speed_mm_s, v1);
      rep.max_angular_velocity_rad_s =
          std::max(rep.max_angular_velocity_rad_s,
                   rotation_angle_between(tool[tool.size() - 1], tool[tool.size() - 2]) / T);
      if (v1 > 0.0) {
        started = true;
        sum_speed += v1;
        ++moving_cycles;
      }
      // While locations remain ahead (before and after this setpoint; the
      // arrival at the last one is the end, not a stop).
      if (started && prev_ahead > 0 && cmd.tool.locations_ahead > 0) {
        min_cruise = std::min(min_cruise, v1);
      }
      if (tool.size() == 3) {
        const Eigen::Vector3d d0 = tool[1].translation() - tool[0].translation();
        const double v0 = d0.norm() / T;
        const double at = (v1 - v0) / T;
        rep.max_tangential_accel_mm_s2 = std::max(rep.max_tangential_accel_mm_s2, at);
        rep.max_tangential_decel_mm_s2 = std::max(rep.max_tangential_decel_mm_s2, -at);
        const Eigen::Vector3d a = (d1 - d0) / (T * T);
        if ((d1 + d0).norm() > 1e-12) {
          const Eigen::Vector3d t = (d1 + d0).normalized();
          rep.max_lateral_accel_mm_s2 =
              std::max(rep.max_lateral_accel_mm_s2, (a - a.dot(t) * t).norm());
        }
      }
    }
    prev_ahead = cmd.tool.locations_ahead;

    // Ground truth: where the sensor and the laser really are.
    const Transform T_B_N = io.true_T_B_N();
    const Eigen::Vector3d p_S = (T_B_N * options.tool.T_N_S).translation();
    const Eigen::Vector3d p_L = (T_B_N * options.tool.T_N_L).translation();
    rep.sensor_B.push_back(p_S);
    rep.laser_B.push_back(p_L);
    const PolylineDistance dS = distance_to_polyline(truth_B, p_S);
    if (dS.s_mm > kEndMarginMm && dS.s_mm < truth_len - kEndMarginMm) {
      rep.sensor_offset_max_mm = std::max(rep.sensor_offset_max_mm, dS.distance_mm);
    }
    if (cmd.welding) {
      const PolylineDistance dL = distance_to_polyline(truth_B, p_L);
      if (dL.s_mm > kEndMarginMm && dL.s_mm < truth_len - kEndMarginMm) {
        rep.laser_error.emplace_back(dL.s_mm, dL.distance_mm);
        rep.laser_perp_max_mm = std::max(rep.laser_perp_max_mm, dL.distance_mm);
        laser_sq += dL.distance_mm * dL.distance_mm;
        ++laser_n;
        weld_s_min = std::min(weld_s_min, dL.s_mm);
        weld_s_max = std::max(weld_s_max, dL.s_mm);
      }
    }
    if (cmd.finished) {
      finished = true;
      break;
    }
  }
  rep.completed = finished && rep.error.empty();
  if (!finished && rep.error.empty()) rep.error = "did not finish within the cycle limit";
  rep.duration_s = static_cast<double>(rep.cycles) * T;
  rep.min_speed_cruise_mm_s = std::isfinite(min_cruise) ? min_cruise : 0.0;
  // A stop with locations ahead shows as a zero speed there.
  rep.stopped_with_locations = started && rep.min_speed_cruise_mm_s <= 0.0;
  rep.mean_speed_mm_s = moving_cycles > 0 ? sum_speed / static_cast<double>(moving_cycles) : 0.0;
  if (laser_n > 0) {
    rep.laser_perp_rms_mm = std::sqrt(laser_sq / static_cast<double>(laser_n));
    rep.welded_length_mm = weld_s_max - weld_s_min;
  }

  const SeamBuffer& seam = ctl.seam();
  rep.seam_stats = seam.stats();
  double sq = 0.0;
  std::size_t n = 0;
  double s_lo = 1e300, s_hi = -1e300;
  for (std::size_t i = 0; i < seam.filtered_count(); ++i) {
    const Eigen::Vector3d p = seam.filtered(i).p_B;
    rep.taught_B.push_back(p);
    const PolylineDistance d = distance_to_polyline(truth_B, p);
    if (d.s_mm <= kEndMarginMm || d.s_mm >= truth_len - kEndMarginMm) continue;
    rep.taught_error.emplace_back(d.s_mm, d.distance_mm);
    sq += d.distance_mm * d.distance_mm;
    rep.taught_perp_max_mm = std::max(rep.taught_perp_max_mm, d.distance_mm);
    s_lo = std::min(s_lo, d.s_mm);
    s_hi = std::max(s_hi, d.s_mm);
    ++n;
  }
  rep.taught_points = n;
  if (n > 0) {
    rep.taught_perp_rms_mm = std::sqrt(sq / static_cast<double>(n));
    rep.taught_length_mm = s_hi - s_lo;
  }
  return rep;
}

std::string format_report(const ProcedureReport& r) {
  std::ostringstream o;
  char line[256];
  o << "procedure " << to_string(r.procedure) << ": "
    << (r.completed ? "completed" : "NOT completed")
    << (r.error.empty() ? "" : " (" + r.error + ")") << "\n";
  std::snprintf(line, sizeof line,
                "  cycles %zu (%.3f s), seam locations arrived %zu, accepted %zu\n", r.cycles,
                r.duration_s, r.seam_locations, r.seam_stats.accepted);
  o << line;
  std::snprintf(
      line, sizeof line,
      "  rejected: status %zu, low quality %zu, order %zu, gate %zu, local fit %zu, replaced %zu, "
      "restarts %zu\n",
      r.seam_stats.bad_status, r.seam_stats.low_quality, r.seam_stats.out_of_order,
      r.seam_stats.outlier_gate, r.seam_stats.outlier_fit, r.seam_stats.outlier_replaced,
      r.seam_stats.restarts);
  o << line;
  std::snprintf(line, sizeof line,
                "  setpoints: max speed %.2f mm/s, mean %.2f, min while locations ahead %.2f%s\n",
                r.max_speed_mm_s, r.mean_speed_mm_s, r.min_speed_cruise_mm_s,
                r.stopped_with_locations ? " (STOPPED)" : "");
  o << line;
  std::snprintf(
      line, sizeof line,
      "  setpoints: max accel %.0f, decel %.0f, lateral %.0f mm/s^2, angular %.2f rad/s\n",
      r.max_tangential_accel_mm_s2, r.max_tangential_decel_mm_s2, r.max_lateral_accel_mm_s2,
      r.max_angular_velocity_rad_s);
  o << line;
  std::snprintf(line, sizeof line,
                "  taught seam: %zu points over %.1f mm, perpendicular RMS %.1f um, max %.1f um\n",
                r.taught_points, r.taught_length_mm, r.taught_perp_rms_mm * 1e3,
                r.taught_perp_max_mm * 1e3);
  o << line;
  if (r.procedure == Procedure::kTrackKnown || r.procedure == Procedure::kTrackUnknown) {
    std::snprintf(line, sizeof line,
                  "  laser spot while welding: %.1f mm, perpendicular RMS %.1f um, max %.1f um\n",
                  r.welded_length_mm, r.laser_perp_rms_mm * 1e3, r.laser_perp_max_mm * 1e3);
    o << line;
  }
  std::snprintf(line, sizeof line, "  sensor origin off the seam: max %.2f mm\n",
                r.sensor_offset_max_mm);
  o << line;
  return o.str();
}

}  // namespace seamtrack::robot
