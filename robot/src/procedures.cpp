// The four procedures of trajectory-based control (see the header).
//
// Seam coordinate sigma: arc length along the seam from the prior start
// point. Before the first measurement the seam is the prior (a straight line
// from the start point along the initial direction, or the approximate
// path); once measured, sigma = s + seam_offset_ where s is the Seam
// Location Buffer's arc length and seam_offset_ is where the first accepted
// point lies on the prior. Before the first measured point the seam is the
// straight extension of the measured start.
#include "seamtrack/robot/procedures.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace seamtrack::robot {
namespace {

constexpr double kMinPlanarNorm = 1e-9;

Eigen::Vector3d planar(const Eigen::Vector3d& v, const Eigen::Vector3d& z) {
  return v - v.dot(z) * z;
}

constexpr int kChordIterations = 12;
constexpr double kChordTolMm = 1e-4;
// Teach-unknown: the appended path turns no tighter than kPathRadiusMargin
// times what the lateral limit and the arc-step limit allow at full speed,
// and the tool turns at most kAngularShare of its angular limit.
constexpr double kPathRadiusMargin = 1.3;
constexpr double kArcStepsPerRadian = 4.0;  // setpoint_generator.cpp: 0.25 rad per cycle
constexpr double kAngularShare = 0.9;
constexpr double kHeightSmoothingMm = 4.0;  // teach-unknown: height low-pass length
// Tracking: position-domain smoothing length of the tool's rotation about z_L.
constexpr double kRotationSmoothingMm = 4.0;
// Tracking run-in: the laser path converges onto the measured seam over this
// length before the seam's first measured point, once this much seam is
// measured (see seam_at).
constexpr double kRunInBlendMm = 10.0;
constexpr double kRunInBaseMm = 8.0;
// Tracking unknown: the sensor is steered from the measured seam once this
// much of it is measured (until then the tool keeps its rotation).
constexpr double kSteerMinMeasuredMm = 4.0;

Eigen::Vector3d turn_towards(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                             double max_turn_rad, const Eigen::Vector3d& z) {
  const Eigen::Vector3d a = planar(from, z).normalized();
  const Eigen::Vector3d b = planar(to, z).normalized();
  const double turn = std::atan2(a.cross(b).dot(z), a.dot(b));
  return Eigen::AngleAxisd(std::clamp(turn, -max_turn_rad, max_turn_rad), z) * a;
}

}  // namespace

std::string_view to_string(Procedure p) {
  switch (p) {
    case Procedure::kTeachKnown:
      return "teach-known";
    case Procedure::kTeachUnknown:
      return "teach-unknown";
    case Procedure::kTrackKnown:
      return "track-known";
    case Procedure::kTrackUnknown:
      return "track-unknown";
  }
  return "unknown";
}

std::optional<Procedure> procedure_from_string(std::string_view name) {
  for (Procedure p : {Procedure::kTeachKnown, Procedure::kTeachUnknown, Procedure::kTrackKnown,
                      Procedure::kTrackUnknown}) {
    if (to_string(p) == name) return p;
  }
  return std::nullopt;
}

ToolGeometry default_tool_geometry() {
  ToolGeometry g;
  g.T_N_L = Transform::Identity();
  g.T_N_L.translation() = Eigen::Vector3d(0.0, 0.0, 300.0);
  g.T_N_S = Transform::Identity();
  g.T_N_S.translation() = Eigen::Vector3d(35.0, 0.0, 300.0);
  return g;
}

std::string ProcedureOptions::validate() const {
  if (std::string m = motion.validate(); !m.empty()) return "motion." + m;
  if (std::string m = seam.validate(); !m.empty()) return "seam." + m;
  if (motion_capacity < 4) return "motion_capacity must be at least 4";
  if (!is_valid_rigid(tool.T_N_L, 1e-6)) return "tool.T_N_L is not a rigid transform";
  if (!is_valid_rigid(tool.T_N_S, 1e-6)) return "tool.T_N_S is not a rigid transform";
  if (!start_p_B.allFinite()) return "start_p_B must be finite";
  if (!(start_dir_B.allFinite() && start_dir_B.norm() > 1e-9)) {
    return "start_dir_B must be a finite non-zero vector";
  }
  if (!(surface_normal_B.allFinite() && surface_normal_B.norm() > 1e-9)) {
    return "surface_normal_B must be a finite non-zero vector";
  }
  if (planar(start_dir_B.normalized(), surface_normal_B.normalized()).norm() < 1e-3) {
    return "start_dir_B must not be parallel to surface_normal_B";
  }
  const bool known = procedure == Procedure::kTeachKnown || procedure == Procedure::kTrackKnown;
  if (known && approx_path_B.size() < 2) {
    return "approx_path_B needs at least 2 points for " + std::string(to_string(procedure));
  }
  if (!(seam_length_mm > 0.0)) return "seam_length_mm must be > 0";
  if (!(location_spacing_mm > 0.05)) return "location_spacing_mm must be > 0.05";
  if (!(lookahead_mm >= 0.0)) return "lookahead_mm must be >= 0";
  if (!(pursuit_mm > 0.0)) return "pursuit_mm must be > 0";
  if (!(prediction_curvature_share >= 0.0 && prediction_curvature_share <= 1.0)) {
    return "prediction_curvature_share must be in [0, 1]";
  }
  if (!(run_in_mm >= 0.0)) return "run_in_mm must be >= 0";
  if (!(lost_after_mm > 0.0)) return "lost_after_mm must be > 0";
  if (!(servo_natural_hz >= 0.0)) return "servo_natural_hz must be >= 0";
  if (!(servo_damping >= 0.0)) return "servo_damping must be >= 0";
  return {};
}

// ------------------------------------------------------------ controller ---

namespace {
ProcedureOptions checked(const ProcedureOptions& o) {
  const std::string problem = o.validate();
  if (!problem.empty()) throw std::invalid_argument("ProcedureOptions: " + problem);
  return o;
}
bool tracking(Procedure p) {
  return p == Procedure::kTrackKnown || p == Procedure::kTrackUnknown;
}
}  // namespace

ProcedureController::ProcedureController(const ProcedureOptions& options,
                                         const Kinematics& kinematics)
    : options_(checked(options)),
      kin_(kinematics),
      seam_(options.seam),
      generator_(options.motion, options.motion_capacity) {
  const Transform& T_N_T = tracking(options_.procedure) ? options_.tool.T_N_L : options_.tool.T_N_S;
  T_T_N_ = T_N_T.inverse();
  T_L_S_ = options_.tool.T_N_L.inverse() * options_.tool.T_N_S;
  z_tool_B_ = -options_.surface_normal_B.normalized();
  const Eigen::Vector3d lead = planar(T_L_S_.translation(), Eigen::Vector3d::UnitZ());
  lead_mm_ = lead.norm();
  const bool known =
      options_.procedure == Procedure::kTeachKnown || options_.procedure == Procedure::kTrackKnown;
  if (known) {
    prior_p_B_ = options_.approx_path_B.front();
    prior_dir_B_ = planar(options_.approx_path_B[1] - options_.approx_path_B[0], z_tool_B_);
    approx_s_.reserve(options_.approx_path_B.size());
    double s = 0.0;
    for (std::size_t i = 0; i < options_.approx_path_B.size(); ++i) {
      if (i > 0) s += (options_.approx_path_B[i] - options_.approx_path_B[i - 1]).norm();
      approx_s_.push_back(s);
    }
  } else {
    prior_p_B_ = options_.start_p_B;
    prior_dir_B_ = planar(options_.start_dir_B, z_tool_B_);
  }
  prior_dir_B_.normalize();
  last_x_dir_B_ = prior_dir_B_;
}

double ProcedureController::lookahead() const {
  if (options_.lookahead_mm > 0.0) return options_.lookahead_mm;
  const MotionDescriptor& m = options_.motion;
  return m.velocity_mm_s * m.velocity_mm_s / (2.0 * m.decel_mm_s2) +
         2.0 * options_.location_spacing_mm + 1.0;
}

Eigen::Matrix3d ProcedureController::tool_rotation(const Eigen::Vector3d& x_dir_B) const {
  Eigen::Vector3d x = planar(x_dir_B, z_tool_B_);
  if (x.norm() < kMinPlanarNorm) x = last_x_dir_B_;
  x.normalize();
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = z_tool_B_.cross(x);
  R.col(2) = z_tool_B_;
  return R;
}

Transform ProcedureController::start_T_B_N() const {
  Transform T_B_T = Transform::Identity();
  Eigen::Vector3d x = prior_dir_B_;
  Eigen::Vector3d p = prior_p_B_;
  if (tracking(options_.procedure)) {
    // S run_in_mm before the start, L lead_mm behind it.
    const double back = lead_mm_ + options_.run_in_mm;
    p = prior_p_B_ - back * prior_dir_B_;
    const Eigen::Vector3d t = T_L_S_.translation();
    const double phi = std::atan2(t.y(), t.x());
    x = Eigen::AngleAxisd(-phi, z_tool_B_) * prior_dir_B_;
  }
  T_B_T.linear() = tool_rotation(x);
  T_B_T.translation() = p;
  return T_B_T * T_T_N_;
}

void ProcedureController::start(const JointVector& q_now) {
  seam_.clear();
  const Transform T_B_T = kin_.forward(q_now) * T_T_N_.inverse();
  generator_.reset(T_B_T);
  q_prev_ = q_now;
  have_prev_ = true;
  q_d1_ = q_d2_ = q_now;
  lag_.setZero();
  shaped_count_ = 0;
  appended_ = append_refused_ = 0;
  approx_index_ = 0;
  seam_offset_ = 0.0;
  seam_started_ = seam_lost_ = done_appending_ = flushed_ = false;
  last_accept_gen_s_ = 0.0;
  restarts_seen_ = 0;
  weld_start_s_ = weld_end_s_ = -1.0;
  last_x_dir_B_ = prior_dir_B_;
  path_dir_B_ = prior_dir_B_;
  // Seam coordinate of the first location to append.
  sigma_next_ = tracking(options_.procedure) ? -(lead_mm_ + options_.run_in_mm) : 0.0;
  sigma_next_ += options_.location_spacing_mm;
  append_locations();
}

void ProcedureController::abort() {
  generator_.request_stop();
  done_appending_ = true;
}

std::optional<SeamEstimate> ProcedureController::seam_at(double sigma,
                                                         double curvature_share) const {
  SeamEstimate prior;
  prior.s_mm = sigma;
  prior.p_B = prior_p_B_ + sigma * prior_dir_B_;
  prior.tangent_B = prior_dir_B_;
  if (!seam_started_) return prior;
  const double s = sigma - seam_offset_;
  if (s < 0.0) {
    // Before the first measured point (the run-in): the prior, converging
    // onto the backward continuation of the measured seam over the last
    // kRunInBlendMm. The continuation's direction is the chord over the
    // first kRunInBaseMm (or more) of measured seam: a tangent from the
    // first few points, a few hundredths of a millimetre apart while the
    // robot accelerates, swings by tenths of a radian, and 35 mm of run-in
    // turn that into millimetres: the path would hook (TRAJECTORY.md).
    const double measured = seam_.measured_end_s() - seam_.measured_start_s();
    const double w_base = std::clamp((measured - kRunInBaseMm) / kRunInBaseMm, 0.0, 1.0);
    const double u = std::clamp(1.0 + s / kRunInBlendMm, 0.0, 1.0);
    const double w = w_base * u * u * (3.0 - 2.0 * u);  // smoothstep
    if (w <= 0.0) return prior;
    const double s0 = seam_.measured_start_s();
    auto e0 = seam_.estimate(s0);
    auto e1 = seam_.estimate(std::min(seam_.measured_end_s(), s0 + 2.0 * kRunInBaseMm));
    if (!e0 || !e1) return prior;
    Eigen::Vector3d t = e1->p_B - e0->p_B;
    if (t.norm() < kMinPlanarNorm) return prior;
    t.normalize();
    SeamEstimate e = *e0;
    e.s_mm = sigma;
    e.p_B = prior.p_B + w * (e0->p_B + (s - s0) * t - prior.p_B);
    e.tangent_B = (prior_dir_B_ + w * (t - prior_dir_B_)).normalized();
    e.curvature_per_mm = 0.0;
    return e;
  }
  const double s0 = seam_.measured_start_s();
  if (s < s0) {
    // Before the oldest point still held (after a restart of the fit): the
    // straight backward continuation.
    auto e0 = seam_.estimate(s0);
    if (!e0) return std::nullopt;
    e0->p_B += (s - s0) * e0->tangent_B;
    e0->s_mm = sigma;
    return e0;
  }
  auto e = seam_.estimate(s, curvature_share);
  if (e) e->s_mm = sigma;
  return e;
}

bool ProcedureController::append_tool(const Eigen::Vector3d& p_B, const Eigen::Vector3d& x_dir_B) {
  Transform T = Transform::Identity();
  T.linear() = tool_rotation(x_dir_B);
  T.translation() = p_B;
  const AppendResult r = generator_.append(T);
  if (r == AppendResult::kOk) {
    ++appended_;
    last_x_dir_B_ = T.linear().col(0);
    return true;
  }
  ++append_refused_;
  return false;
}

void ProcedureController::append_locations() {
  if (done_appending_) return;
  const double spacing = options_.location_spacing_mm;
  const double horizon = lookahead();
  switch (options_.procedure) {
    case Procedure::kTeachKnown: {
      // Open loop: the approximate locations as they are (the paper's fig. 3).
      while (approx_index_ < options_.approx_path_B.size() && !generator_.full()) {
        const std::size_t i = approx_index_;
        const std::size_t j = std::min(i + 1, options_.approx_path_B.size() - 1);
        const std::size_t h = j == i ? i - 1 : i;
        const Eigen::Vector3d dir = options_.approx_path_B[j] - options_.approx_path_B[h];
        const Eigen::Vector3d p = options_.approx_path_B[i];
        if ((p - generator_.last_location().translation()).norm() >=
            SetpointGenerator::kMinSegmentMm) {
          append_tool(p, dir);
        }
        ++approx_index_;
      }
      if (approx_index_ >= options_.approx_path_B.size()) done_appending_ = true;
      return;
    }
    case Procedure::kTeachUnknown: {
      // Pure pursuit on the seam estimate: from the last location, step
      // towards the estimate pursuit_mm ahead of its projection.
      while (generator_.remaining_mm() < horizon && !generator_.full()) {
        const Eigen::Vector3d P = generator_.last_location().translation();
        Eigen::Vector3d next, x_dir;
        double sigma_here = 0.0;
        if (!seam_started_) {
          sigma_here = (P - prior_p_B_).dot(prior_dir_B_);
          next = prior_p_B_ + (sigma_here + spacing) * prior_dir_B_;
          x_dir = prior_dir_B_;
        } else {
          auto s_proj = seam_.project(P, seam_.measured_end_s());
          if (!s_proj) return;
          sigma_here = *s_proj + seam_offset_;
          const double share = options_.prediction_curvature_share;
          auto aim = seam_at(sigma_here + options_.pursuit_mm, share);
          auto ahead = seam_at(sigma_here + spacing, share);
          if (!aim || !ahead) {
            // Too little measured for a prediction yet: the prior direction
            // through the last measured point.
            auto lm = seam_.last_measured();
            if (!lm || seam_.measured_end_s() - seam_.measured_start_s() >=
                           options_.seam.max_prediction_mm)
              return;
            SeamEstimate e;
            e.tangent_B = prior_dir_B_;
            const double u = (P - lm->p_B).dot(prior_dir_B_);
            e.p_B = lm->p_B + (u + options_.pursuit_mm) * prior_dir_B_;
            aim = e;
            e.p_B = lm->p_B + (u + spacing) * prior_dir_B_;
            ahead = e;
          }
          Eigen::Vector3d d = planar(aim->p_B - P, z_tool_B_);
          if (d.norm() < kMinPlanarNorm) return;
          d.normalize();
          // Turn by at most spacing / r_min per location, so the path stays
          // smooth enough for full speed through its corner arcs.
          const MotionDescriptor& m = options_.motion;
          const double r_min = kPathRadiusMargin *
                               std::max(m.velocity_mm_s * m.velocity_mm_s / m.lateral_accel_mm_s2,
                                        kArcStepsPerRadian * m.velocity_mm_s * 1e-9 *
                                            static_cast<double>(m.cycle_ns));
          d = turn_towards(path_dir_B_, d, spacing / r_min, z_tool_B_);
          // The height follows the measured seam (it may not be planar),
          // low-passed over kHeightSmoothingMm: the height of the estimate
          // ahead, a tangent's small vertical error times the distance
          // beyond the measured end, zigzags from one location to the next
          // and makes every corner a sharp one in 3D.
          next = P + spacing * d;
          const auto at_end = seam_.last_measured();
          const Eigen::Vector3d h_ref = at_end ? at_end->p_B : ahead->p_B;
          next += std::min(1.0, spacing / kHeightSmoothingMm) * z_tool_B_ *
                  (h_ref - next).dot(z_tool_B_);
          // Orientation towards the seam's direction, turning no faster than
          // a fraction of the angular limit allows at full speed (so the
          // generator's angular cap does not slow the motion down).
          path_dir_B_ = d;
          x_dir = turn_towards(last_x_dir_B_, ahead->tangent_B,
                               kAngularShare * m.angular_velocity_rad_s * spacing / m.velocity_mm_s,
                               z_tool_B_);
        }
        if (sigma_here >= options_.seam_length_mm) {
          done_appending_ = true;
          return;
        }
        if (!append_tool(next, x_dir)) return;
      }
      return;
    }
    case Procedure::kTrackKnown:
    case Procedure::kTrackUnknown: {
      const Eigen::Vector3d t_LS = T_L_S_.translation();
      const double phi = std::atan2(t_LS.y(), t_LS.x());
      while (generator_.remaining_mm() < horizon && !generator_.full()) {
        if (sigma_next_ > options_.seam_length_mm) {
          done_appending_ = true;
          weld_end_s_ = generator_.remaining_mm() + generator_.current().s_mm;
          return;
        }
        // L only on seam that is measured and filtered (or the run-in).
        if (sigma_next_ >= 0.0) {
          if (!seam_started_) return;
          // Measured 2 h beyond: every point within h of it has then had
          // its local-fit test (the filter's own delay).
          const double s_needed =
              sigma_next_ - seam_offset_ + 2.0 * options_.seam.filter_half_width_mm;
          if (s_needed > seam_.measured_end_s()) {
            return;  // wait for the sensor
          }
        }
        auto eL = seam_at(sigma_next_);
        if (!eL) return;
        const Eigen::Vector3d pL = eL->p_B;
        // Where the sensor goes: the seam point lead_mm (chord) ahead of L,
        // on the estimate (unknown) or the approximate path (known).
        Eigen::Vector3d x_dir = last_x_dir_B_;
        double sigma_q = sigma_next_ + lead_mm_;
        bool have_q = false;
        Eigen::Vector3d q;
        // Steer only from a measured seam long enough for a direction (the
        // first points, or the first after a restart of the fit, may still
        // hold an outlier that tilts the end's tangent).
        const bool can_steer =
            options_.procedure == Procedure::kTrackKnown ||
            (seam_started_ &&
             seam_.measured_end_s() - seam_.measured_start_s() >= kSteerMinMeasuredMm);
        for (int it = 0; can_steer && it < kChordIterations; ++it) {
          Eigen::Vector3d qp, qt;
          if (options_.procedure == Procedure::kTrackKnown) {
            // Point of the approximate polyline at its arc length sigma_q.
            const auto& path = options_.approx_path_B;
            std::size_t k = 1;
            while (k + 1 < path.size() && approx_s_[k] < sigma_q) ++k;
            qt = (path[k] - path[k - 1]).normalized();
            qp = path[k - 1] + (sigma_q - approx_s_[k - 1]) * qt;
          } else {
            // Beyond the measured end: the straight continuation of the
            // measured seam (a curvature extrapolated 10 mm and more, then
            // amplified by the lever lead_mm, makes the loop unstable).
            const double sigma_end = seam_.measured_end_s() + seam_offset_;
            auto e = seam_at(std::min(sigma_q, sigma_end));
            if (!e) break;
            qp = e->p_B + std::max(0.0, sigma_q - sigma_end) * e->tangent_B;
            qt = e->tangent_B;
          }
          const Eigen::Vector3d d = planar(qp - pL, z_tool_B_);
          const double len = d.norm();
          if (len < kMinPlanarNorm) break;
          q = qp;
          have_q = true;
          const double slope = std::max(0.2, d.dot(planar(qt, z_tool_B_)) / len);
          const double step = (lead_mm_ - len) / slope;
          sigma_q += step;
          if (std::abs(step) < kChordTolMm) break;
        }
        if (have_q) {
          const Eigen::Vector3d d = planar(q - pL, z_tool_B_).normalized();
          const Eigen::Vector3d want = Eigen::AngleAxisd(-phi, z_tool_B_) * d;
          // The sensor sits lead_mm from the rotation axis: a small error of
          // the direction moves it a lot. Low-pass the rotation in the
          // position domain (time constant kRotationSmoothingMm of seam)
          // and turn no faster than the angular limit allows at full speed.
          const MotionDescriptor& m = options_.motion;
          const double alpha = std::min(1.0, spacing / kRotationSmoothingMm);
          const Eigen::Vector3d blended = last_x_dir_B_ + alpha * (want - last_x_dir_B_);
          x_dir = turn_towards(last_x_dir_B_, blended,
                               kAngularShare * m.angular_velocity_rad_s * spacing / m.velocity_mm_s,
                               z_tool_B_);
        }
        if (!append_tool(pL, x_dir)) {
          sigma_next_ += options_.location_spacing_mm;
          continue;
        }
        if (sigma_next_ >= 0.0 && weld_start_s_ < 0.0) {
          weld_start_s_ = generator_.current().s_mm + generator_.remaining_mm();
        }
        sigma_next_ += spacing;
      }
      return;
    }
  }
}

CycleCommand ProcedureController::cycle(const std::vector<SeamLocation>& arrived,
                                        const JointVector& q_measured) {
  for (const SeamLocation& loc : arrived) {
    const bool was_empty = seam_.empty();
    const SeamAddResult added = seam_.add(loc);
    if (added != SeamAddResult::kAccepted) continue;
    last_accept_gen_s_ = generator_.current().s_mm;
    if (was_empty && !seam_started_) {
      seam_started_ = true;
      seam_offset_ = (loc.p_B - prior_p_B_).dot(prior_dir_B_);
    }
  }
  // Seam lost: nothing accepted over lost_after_mm of travel (after the
  // run-in for tracking) -> no more locations; the buffer runs empty and the
  // motion ends in a controlled stop. Tracking also stops when the seam
  // buffer restarts its fit once welding has begun: the seam it measures
  // jumped (a step, or measurements that no longer line up, e.g. a broken
  // synchronisation), and the laser must not follow a jump.
  const bool restarted = seam_.stats().restarts > restarts_seen_;
  restarts_seen_ = seam_.stats().restarts;
  if (!done_appending_ && options_.procedure != Procedure::kTeachKnown) {
    const double s = generator_.current().s_mm;
    const double grace = tracking(options_.procedure) ? options_.run_in_mm : 0.0;
    const double since = seam_started_ ? s - last_accept_gen_s_ : s - grace;
    const bool jumped = restarted && tracking(options_.procedure) && weld_start_s_ >= 0.0;
    if (since > options_.lost_after_mm || jumped) {
      seam_lost_ = true;
      done_appending_ = true;
      if (tracking(options_.procedure) && weld_start_s_ >= 0.0) {
        weld_end_s_ = generator_.current().s_mm + generator_.remaining_mm();
      }
    }
  }
  append_locations();

  CycleCommand cmd;
  cmd.tool = generator_.next();
  cmd.T_B_N = cmd.tool.T_B_T * T_T_N_;
  const JointVector seed = have_prev_ ? q_prev_ : q_measured;
  auto q = kin_.inverse_nearest(cmd.T_B_N, seed);
  if (!q) {
    cmd.ik_ok = false;
    cmd.q_d = seed;
    abort();
  } else {
    cmd.q_d = *q;
  }
  const double T = static_cast<double>(options_.motion.cycle_ns) * 1e-9;
  if (options_.servo_natural_hz > 0.0) {
    // One cycle of look-ahead: command the previous setpoint plus its
    // servo lag e. For q to follow q_d exactly through
    // q'' = w^2 (r - q) + 2 zeta w (r' - q'), r = q_d + e needs
    // w^2 e + 2 zeta w e' = q_d'': e is q_d'' / w^2 low-passed with the time
    // constant 2 zeta / w (10 ms at 25 Hz, zeta 0.8). Commanding only
    // e = q_d'' / w^2 would leave the damping term 2 zeta q_d''' / w: 45-50 um
    // of laser error at the gentle S's curvature steps.
    const double w = 2.0 * M_PI * options_.servo_natural_hz;
    const JointVector acc = (cmd.q_d - 2.0 * q_d1_ + q_d2_) / (T * T);
    if (shaped_count_ >= 2) {
      const double tau = 2.0 * options_.servo_damping / w;
      const double alpha = tau > 0.0 ? 1.0 - std::exp(-T / tau) : 1.0;
      lag_ += alpha * (JointVector(acc / (w * w)) - lag_);
    }
    const JointVector r = shaped_count_ >= 2 ? JointVector(q_d1_ + lag_) : q_d1_;
    const JointVector rd = (cmd.q_d - q_d2_) / (2.0 * T);
    q_d2_ = q_d1_;
    q_d1_ = cmd.q_d;
    ++shaped_count_;
    cmd.q_d = r;
    cmd.qd_d = rd;
  } else {
    cmd.qd_d = (cmd.q_d - q_prev_) / T;
  }
  q_prev_ = q ? *q : seed;
  have_prev_ = true;
  const double s = cmd.tool.s_mm;
  cmd.welding = tracking(options_.procedure) && weld_start_s_ >= 0.0 && s >= weld_start_s_ &&
                (weld_end_s_ < 0.0 || s <= weld_end_s_);
  cmd.finished = done_appending_ && !generator_.moving();
  if (cmd.finished && !flushed_) {
    seam_.flush();
    flushed_ = true;
  }
  return cmd;
}

}  // namespace seamtrack::robot
