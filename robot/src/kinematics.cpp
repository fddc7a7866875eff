// Forward and inverse kinematics of a spherical-wrist 6R arm (see the header
// for the convention and the structure the closed-form IK relies on).
#include "seamtrack/robot/kinematics.hpp"

#include <Eigen/SVD>
#include <cmath>
#include <numbers>

namespace seamtrack::robot {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegToRad = kPi / 180.0;
// Structure checks of the model file (how close to 0 or +-1 a value must be).
constexpr double kStructureTol = 1e-9;
// |sin q5| below this is treated as the wrist singularity.
constexpr double kWristSingularSin = 1e-10;
// Wrist centre closer than this to axis 1 is the shoulder singularity (mm).
constexpr double kShoulderSingularMm = 1e-9;
// Poses this far (relative) beyond full stretch are still clamped onto it.
constexpr double kReachSlack = 1e-12;

Eigen::Matrix3d rot_z(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}
Eigen::Matrix3d rot_x(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
}

Transform dh_transform(const DhLink& l, double theta) {
  Transform T = Transform::Identity();
  const double ct = std::cos(theta), st = std::sin(theta);
  const double ca = std::cos(l.alpha_rad), sa = std::sin(l.alpha_rad);
  Eigen::Matrix3d R;
  R << ct, -st * ca, st * sa,  //
      st, ct * ca, -ct * sa,   //
      0.0, sa, ca;
  T.linear() = R;
  T.translation() = Eigen::Vector3d(l.a_mm * ct, l.a_mm * st, l.d_mm);
  return T;
}

bool near(double v, double target) {
  return std::abs(v - target) <= kStructureTol;
}

// The joint value q + 2 pi k within [lo, hi] nearest to seed; when none is in
// range, the one nearest to seed, and in_range = false.
double wrap_near(double q, double seed, double lo, double hi, bool& in_range) {
  double best = q;
  double best_dist = std::numeric_limits<double>::infinity();
  bool found = false;
  for (int k = -3; k <= 3; ++k) {
    const double c = q + 2.0 * kPi * k;
    const bool ok = c >= lo && c <= hi;
    const double dist = std::abs(c - seed);
    if ((ok && !found) || (ok == found && dist < best_dist)) {
      best = c;
      best_dist = dist;
      found = found || ok;
    }
  }
  in_range = found;
  return best;
}

}  // namespace

double wrap_angle(double rad) {
  double a = std::remainder(rad, 2.0 * kPi);  // [-pi, pi]
  if (a <= -kPi) a += 2.0 * kPi;
  return a;
}

RobotModel parse_robot_model(const ConfigNode& root) {
  root.reject_unknown_keys(
      {"name", "source", "dh_convention", "joints", "T_B_0", "T_6_N", "home_deg"});
  RobotModel m;
  m.source = root.source();
  m.name = root.get_string("name");
  const std::string convention = root.get_string("dh_convention", "standard");
  if (convention != "standard") {
    root.at("dh_convention")
        .fail("only 'standard' (Rz(theta) Tz(d) Tx(a) Rx(alpha)) is supported, got '" + convention +
              "'");
  }
  const std::vector<ConfigNode> joints = root.at("joints").elements();
  if (joints.size() != static_cast<std::size_t>(kJointCount)) {
    root.at("joints").fail("expected 6 joints, got " + std::to_string(joints.size()));
  }
  for (int i = 0; i < kJointCount; ++i) {
    const ConfigNode& j = joints[static_cast<std::size_t>(i)];
    j.reject_unknown_keys(
        {"a_mm", "alpha_deg", "d_mm", "offset_deg", "min_deg", "max_deg", "max_velocity_deg_s"});
    DhLink& l = m.links[static_cast<std::size_t>(i)];
    l.a_mm = j.get_double("a_mm");
    l.alpha_rad = j.get_double("alpha_deg") * kDegToRad;
    l.d_mm = j.get_double("d_mm");
    l.offset_rad = j.get_double("offset_deg", 0.0) * kDegToRad;
    l.q_min_rad = j.get_double("min_deg") * kDegToRad;
    l.q_max_rad = j.get_double("max_deg") * kDegToRad;
    l.qd_max_rad_s = j.get_double("max_velocity_deg_s") * kDegToRad;
    if (!(l.q_min_rad < l.q_max_rad)) j.at("max_deg").fail("max_deg must be greater than min_deg");
    if (l.q_max_rad - l.q_min_rad > 4.0 * kPi)
      j.at("max_deg").fail("more than 720 deg of travel is not supported");
    if (!(l.qd_max_rad_s > 0.0)) j.at("max_velocity_deg_s").fail("must be positive");
  }
  if (auto n = root.find("T_B_0")) m.T_B_0 = n->as_transform();
  if (auto n = root.find("T_6_N")) m.T_6_N = n->as_transform();
  if (auto n = root.find("home_deg")) {
    const auto h = n->as_array<kJointCount>();
    for (int i = 0; i < kJointCount; ++i) m.q_home[i] = h[static_cast<std::size_t>(i)] * kDegToRad;
  }
  // The structure the closed-form inverse kinematics needs.
  const auto& L = m.links;
  auto fail_joint = [&](int i, const std::string& key, const std::string& why) {
    joints[static_cast<std::size_t>(i)].at(key).fail(
        why +
        " (the inverse kinematics needs a spherical wrist "
        "and parallel axes 2 and 3)");
  };
  if (!near(std::abs(std::sin(L[0].alpha_rad)), 1.0)) fail_joint(0, "alpha_deg", "must be +-90");
  if (!near(std::sin(L[1].alpha_rad), 0.0) || !near(std::cos(L[1].alpha_rad), 1.0))
    fail_joint(1, "alpha_deg", "must be 0");
  if (!near(std::abs(std::sin(L[3].alpha_rad)), 1.0)) fail_joint(3, "alpha_deg", "must be +-90");
  if (!near(std::abs(std::sin(L[4].alpha_rad)), 1.0)) fail_joint(4, "alpha_deg", "must be +-90");
  if (!near(L[3].a_mm, 0.0)) fail_joint(3, "a_mm", "must be 0");
  if (!near(L[4].a_mm, 0.0)) fail_joint(4, "a_mm", "must be 0");
  if (!near(L[5].a_mm, 0.0)) fail_joint(5, "a_mm", "must be 0");
  if (!near(L[4].d_mm, 0.0)) fail_joint(4, "d_mm", "must be 0");
  if (!(L[1].a_mm > 0.0)) fail_joint(1, "a_mm", "the upper arm length must be positive");
  for (int i = 0; i < kJointCount; ++i) {
    const DhLink& l = L[static_cast<std::size_t>(i)];
    if (m.q_home[i] < l.q_min_rad || m.q_home[i] > l.q_max_rad) {
      root.at("home_deg").fail("joint " + std::to_string(i + 1) + " is outside its limits");
    }
  }
  return m;
}

RobotModel load_robot_model(const std::filesystem::path& file) {
  return parse_robot_model(ConfigNode::load_file(file));
}

std::filesystem::path default_robot_model_path() {
  return std::filesystem::path(SEAMTRACK_ROBOT_MODELS_DIR) / "staubli_rx160.yaml";
}

Kinematics::Kinematics(RobotModel model) : model_(std::move(model)) {
  const auto& L = model_.links;
  // Wrist centre in frame 2 at theta3 = 0 (planar part): w3 = (a3, -sin(alpha3) d4).
  const Eigen::Vector2d w3(L[2].a_mm, -std::sin(L[2].alpha_rad) * L[3].d_mm);
  forearm_mm_ = w3.norm();
  forearm_angle_ = std::atan2(w3.y(), w3.x());
  reach_mm_ = std::abs(L[0].a_mm) + L[1].a_mm + forearm_mm_;
  if (!(forearm_mm_ > 0.0)) {
    throw ConfigError(model_.source, "joints", "the forearm (a_3, d_4) has zero length");
  }
}

Transform Kinematics::link_transform(int i, double q) const {
  const DhLink& l = model_.links[static_cast<std::size_t>(i)];
  return dh_transform(l, q + l.offset_rad);
}

Transform Kinematics::forward(const JointVector& q) const {
  Transform T = model_.T_B_0;
  for (int i = 0; i < kJointCount; ++i) T = T * link_transform(i, q[i]);
  return T * model_.T_6_N;
}

std::array<Transform, kJointCount + 2> Kinematics::frames(const JointVector& q) const {
  std::array<Transform, kJointCount + 2> out;
  out[0] = model_.T_B_0;
  for (int i = 0; i < kJointCount; ++i) {
    out[static_cast<std::size_t>(i) + 1] =
        out[static_cast<std::size_t>(i)] * link_transform(i, q[i]);
  }
  out[kJointCount + 1] = out[kJointCount] * model_.T_6_N;
  return out;
}

Jacobian Kinematics::jacobian(const JointVector& q) const {
  const auto f = frames(q);
  const Eigen::Vector3d p_N = f[kJointCount + 1].translation();
  Jacobian J;
  for (int i = 0; i < kJointCount; ++i) {
    const Transform& Ti = f[static_cast<std::size_t>(i)];  // joint i+1 turns about z of frame i
    const Eigen::Vector3d z = Ti.linear().col(2);
    J.block<3, 1>(0, i) = z.cross(p_N - Ti.translation());
    J.block<3, 1>(3, i) = z;
  }
  return J;
}

double Kinematics::singularity_measure(const JointVector& q) const {
  Jacobian J = jacobian(q);
  J.topRows<3>() /= reach_mm_;
  Eigen::JacobiSVD<Jacobian> svd(J);
  return svd.singularValues()[kJointCount - 1];
}

bool Kinematics::within_limits(const JointVector& q) const {
  for (int i = 0; i < kJointCount; ++i) {
    const DhLink& l = model_.links[static_cast<std::size_t>(i)];
    if (!(q[i] >= l.q_min_rad && q[i] <= l.q_max_rad)) return false;
  }
  return true;
}

IkSolutions Kinematics::inverse_all(const Transform& T_B_N, const JointVector& q_seed) const {
  IkSolutions out;
  const auto& L = model_.links;
  const Transform T_0_6 = model_.T_B_0.inverse() * T_B_N * model_.T_6_N.inverse();
  const Eigen::Vector3d p_w = T_0_6.translation() - L[5].d_mm * T_0_6.linear().col(2);
  const Eigen::Matrix3d R_0_6 = T_0_6.linear();

  const double s1 = std::sin(L[0].alpha_rad);  // +-1
  // Lateral offset of the wrist centre from the arm plane (along z_1).
  const double d_lat = L[1].d_mm + L[2].d_mm + std::cos(L[2].alpha_rad) * L[3].d_mm;
  const double e = -d_lat / s1;  // required (-px sin t1 + py cos t1)
  const double r = std::hypot(p_w.x(), p_w.y());

  std::array<double, 2> theta1{};
  if (std::abs(e) <= kShoulderSingularMm && r < kShoulderSingularMm) {
    // Wrist centre on axis 1: any theta1 will do; keep the seed's.
    theta1[0] = q_seed[0] + L[0].offset_rad;
    theta1[1] = theta1[0] + kPi;
  } else if (r < std::abs(e)) {
    return out;  // inside the cylinder the lateral offset sweeps out
  } else {
    const double phi = std::atan2(p_w.y(), p_w.x());
    const double as = std::asin(std::clamp(e / r, -1.0, 1.0));
    theta1[0] = phi - as;
    theta1[1] = phi - (kPi - as);
  }

  const double a1 = L[0].a_mm, a2 = L[1].a_mm, lf = forearm_mm_;
  const double s4 = std::sin(L[3].alpha_rad), s5 = std::sin(L[4].alpha_rad);
  for (int shoulder = 0; shoulder < 2; ++shoulder) {
    const double t1 = theta1[static_cast<std::size_t>(shoulder)];
    const double c1 = std::cos(t1), sn1 = std::sin(t1);
    const Eigen::Vector3d u(p_w.x() * c1 + p_w.y() * sn1, -p_w.x() * sn1 + p_w.y() * c1,
                            p_w.z() - L[0].d_mm);
    const Eigen::Vector2d P(u.x() - a1, s1 * u.z());  // wrist centre in the arm plane (frame 1)
    const double c3 = (P.squaredNorm() - a2 * a2 - lf * lf) / (2.0 * a2 * lf);
    if (std::abs(c3) > 1.0 + kReachSlack) continue;
    const double acos3 = std::acos(std::clamp(c3, -1.0, 1.0));
    for (int elbow = 0; elbow < 2; ++elbow) {
      const double t3 = (elbow == 0 ? acos3 : -acos3) - forearm_angle_;
      const Eigen::Vector2d u2 =
          Eigen::Vector2d(a2, 0.0) +
          Eigen::Rotation2Dd(t3) *
              Eigen::Vector2d(lf * std::cos(forearm_angle_), lf * std::sin(forearm_angle_));
      const double t2 = std::atan2(P.y(), P.x()) - std::atan2(u2.y(), u2.x());

      JointVector q;
      q[0] = t1 - L[0].offset_rad;
      q[1] = t2 - L[1].offset_rad;
      q[2] = t3 - L[2].offset_rad;
      const Eigen::Matrix3d R_0_3 =
          (dh_transform(L[0], t1) * dh_transform(L[1], t2) * dh_transform(L[2], t3)).linear();
      const Eigen::Matrix3d R = R_0_3.transpose() * R_0_6;  // R_3_6
      // |sin q5| from the third column's x, y (accurate near 0, unlike sqrt(1 - c^2)).
      const double c5 = -s4 * s5 * R(2, 2);
      const double sin5_abs = std::hypot(R(0, 2), R(1, 2));
      for (int flip = 0; flip < 2; ++flip) {
        const double sigma = flip == 0 ? 1.0 : -1.0;
        const double t5 = std::atan2(sigma * sin5_abs, c5);
        double t4;
        if (sin5_abs < kWristSingularSin) {
          t4 = q_seed[3] + L[3].offset_rad;
        } else {
          t4 = std::atan2(s5 * sigma * R(1, 2), s5 * sigma * R(0, 2));
        }
        const Eigen::Matrix3d M =
            (rot_z(t4) * rot_x(L[3].alpha_rad) * rot_z(t5) * rot_x(L[4].alpha_rad)).transpose() * R;
        const double t6 = std::atan2(M(1, 0), M(0, 0));
        q[3] = t4 - L[3].offset_rad;
        q[4] = t5 - L[4].offset_rad;
        q[5] = t6 - L[5].offset_rad;

        IkSolution& s = out.solution[static_cast<std::size_t>(out.count++)];
        s.config = static_cast<std::uint8_t>(shoulder | (elbow << 1) | (flip << 2));
        s.within_limits = true;
        for (int i = 0; i < kJointCount; ++i) {
          const DhLink& l = L[static_cast<std::size_t>(i)];
          bool ok = false;
          s.q[i] = wrap_near(wrap_angle(q[i]), q_seed[i], l.q_min_rad, l.q_max_rad, ok);
          s.within_limits = s.within_limits && ok;
        }
      }
    }
  }
  return out;
}

std::optional<JointVector> Kinematics::inverse_nearest(const Transform& T_B_N,
                                                       const JointVector& q_current) const {
  const IkSolutions all = inverse_all(T_B_N, q_current);
  std::optional<JointVector> best;
  double best_dist = std::numeric_limits<double>::infinity();
  for (int i = 0; i < all.count; ++i) {
    const IkSolution& s = all.solution[static_cast<std::size_t>(i)];
    if (!s.within_limits) continue;
    const double dist = (s.q - q_current).squaredNorm();
    if (dist < best_dist) {
      best_dist = dist;
      best = s.q;
    }
  }
  return best;
}

}  // namespace seamtrack::robot
