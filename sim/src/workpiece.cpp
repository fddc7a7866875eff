#include "seamtrack/sim/workpiece.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "seamtrack/core/config.hpp"

namespace seamtrack::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kMinOpeningRad = 10.0 * kPi / 180.0;
constexpr double kMaxOpeningRad = 170.0 * kPi / 180.0;
constexpr double kMaxDimensionMm = 1000.0;

std::string num(double v) {
  std::ostringstream os;
  os.precision(9);
  os << v;
  return os.str();
}

// Outward normal of a chain segment from a to b (material on the right when
// walking a -> b with y to the right and z down): (dz, -dy) normalised.
Eigen::Vector2d outward_normal(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d d = (b - a).normalized();
  return {d.y(), -d.x()};
}

void push_if_new(std::vector<Eigen::Vector2d>& pts, const Eigen::Vector2d& p) {
  if (pts.empty() || (pts.back() - p).norm() > 1e-12) pts.push_back(p);
}

}  // namespace

void validate_workpiece(const Workpiece& w, const std::string& source) {
  auto fail = [&](const std::string& key, const std::string& reason) {
    throw ConfigError(source, "workpiece." + key, reason);
  };
  auto finite_nonneg = [&](const std::string& key, double v) {
    if (!std::isfinite(v) || v < 0.0) fail(key, "must be a finite length >= 0 mm, got " + num(v));
    if (v > kMaxDimensionMm)
      fail(key, "must be at most " + num(kMaxDimensionMm) + " mm, got " + num(v));
  };
  auto positive = [&](const std::string& key, double v) {
    if (!std::isfinite(v) || !(v > 0.0))
      fail(key, "must be a positive length in mm, got " + num(v));
    if (v > kMaxDimensionMm)
      fail(key, "must be at most " + num(kMaxDimensionMm) + " mm, got " + num(v));
  };
  positive("plate_thickness_mm", w.plate_thickness_mm);
  positive("half_width_mm", w.half_width_mm);
  if (w.backing_depth_mm) finite_nonneg("backing_depth_mm", *w.backing_depth_mm);
  const auto check_optics = [&](const SurfaceOptics& o, const std::string& prefix) {
    if (!(o.diffuse >= 0.0) || !std::isfinite(o.diffuse)) {
      fail(prefix + "diffuse", "must be >= 0, got " + num(o.diffuse));
    }
    if (!(o.specular >= 0.0) || !std::isfinite(o.specular)) {
      fail(prefix + "specular", "must be >= 0, got " + num(o.specular));
    }
    if (!(o.shininess >= 1.0) || !std::isfinite(o.shininess)) {
      fail(prefix + "shininess", "must be >= 1, got " + num(o.shininess));
    }
  };
  check_optics(w.optics, "");
  if (w.wall_optics) check_optics(*w.wall_optics, "wall.");
  switch (w.joint) {
    case JointType::kButt:
      finite_nonneg("gap_mm", w.gap_mm);
      if (!std::isfinite(w.mismatch_mm) || std::abs(w.mismatch_mm) >= w.plate_thickness_mm) {
        fail("mismatch_mm", "must be smaller in magnitude than plate_thickness_mm (" +
                                num(w.plate_thickness_mm) + "), got " + num(w.mismatch_mm));
      }
      if (w.gap_mm >= w.half_width_mm) fail("gap_mm", "must be smaller than half_width_mm");
      break;
    case JointType::kLap:
      positive("step_mm", w.step_mm);
      break;
    case JointType::kFillet:
      if (!std::isfinite(w.opening_angle_rad) || w.opening_angle_rad < kMinOpeningRad ||
          w.opening_angle_rad > kMaxOpeningRad) {
        fail("opening_angle_deg",
             "must be within 10..170 deg, got " + num(w.opening_angle_rad * 180.0 / kPi) + " deg");
      }
      positive("upright_thickness_mm", w.upright_thickness_mm);
      positive("upright_height_mm", w.upright_height_mm);
      break;
    case JointType::kVGroove:
      if (!std::isfinite(w.opening_angle_rad) || w.opening_angle_rad < kMinOpeningRad ||
          w.opening_angle_rad > kMaxOpeningRad) {
        fail("opening_angle_deg",
             "must be within 10..170 deg, got " + num(w.opening_angle_rad * 180.0 / kPi) + " deg");
      }
      finite_nonneg("gap_mm", w.gap_mm);
      positive("depth_mm", w.depth_mm);
      if (w.depth_mm > w.plate_thickness_mm) {
        fail("depth_mm", "must not exceed plate_thickness_mm (" + num(w.plate_thickness_mm) +
                             "), got " + num(w.depth_mm));
      }
      if (w.gap_mm + 2.0 * w.depth_mm * std::tan(0.5 * w.opening_angle_rad) >=
          2.0 * w.half_width_mm) {
        fail("depth_mm", "the groove is wider than the plates (half_width_mm)");
      }
      break;
  }
}

bool is_wall_face(const Eigen::Vector2d& n_yz) {
  constexpr double kParallelTol = 1e-9;  // |n_z| of a face parallel to the plates: 1 to rounding
  return std::abs(n_yz.y()) < 1.0 - kParallelTol;
}

CrossSection cross_section(const Workpiece& w) {
  CrossSection cs;
  const double H = w.half_width_mm;
  const double T = w.plate_thickness_mm;
  auto chain = [&](std::initializer_list<Eigen::Vector2d> pts) {
    FaceChain c;
    for (const auto& p : pts) push_if_new(c.points_yz, p);
    if (c.points_yz.size() >= 2) cs.chains.push_back(std::move(c));
  };
  switch (w.joint) {
    case JointType::kButt: {
      const double g2 = 0.5 * w.gap_mm;
      const double zl = -0.5 * w.mismatch_mm, zr = 0.5 * w.mismatch_mm;
      chain({{-H, zl}, {-g2, zl}, {-g2, zl + T}});
      chain({{g2, zr + T}, {g2, zr}, {H, zr}});
      if (w.backing_depth_mm) {
        const double zb = std::max(zl, zr) + T + *w.backing_depth_mm;
        chain({{-H, zb}, {H, zb}});
      }
      break;
    }
    case JointType::kLap: {
      const double s = w.step_mm;
      chain({{-H, 0.0}, {H, 0.0}});              // lower plate top
      chain({{-H, -s}, {0.0, -s}, {0.0, 0.0}});  // upper plate top and edge
      break;
    }
    case JointType::kFillet: {
      const double a = w.opening_angle_rad, t = w.upright_thickness_mm;
      const Eigen::Vector2d u(std::cos(a), -std::sin(a));   // along the upright, away from the root
      const Eigen::Vector2d m(-std::sin(a), -std::cos(a));  // into the upright's material
      const Eigen::Vector2d F = w.upright_height_mm * u;    // top of the front face
      // The back face meets z = 0 at t m + r u with z = 0.
      const double r = -t * m.y() / u.y();
      const Eigen::Vector2d Bb = t * m + r * u;
      const Eigen::Vector2d Bt = F + t * m;
      if (w.corner_joint) {
        chain({{Bb.x(), T}, Bb, Bt, F, {0.0, 0.0}, {H, 0.0}});
      } else {
        chain({{-H, 0.0}, Bb, Bt, F, {0.0, 0.0}, {H, 0.0}});
      }
      break;
    }
    case JointType::kVGroove: {
      const double g2 = 0.5 * w.gap_mm, D = w.depth_mm;
      const double w2 = g2 + D * std::tan(0.5 * w.opening_angle_rad);
      if (w.gap_mm <= 0.0) {
        chain({{-H, 0.0}, {-w2, 0.0}, {0.0, D}, {w2, 0.0}, {H, 0.0}});
      } else {
        chain({{-H, 0.0}, {-w2, 0.0}, {-g2, D}, {-g2, T}});
        chain({{g2, T}, {g2, D}, {w2, 0.0}, {H, 0.0}});
        if (w.backing_depth_mm)
          chain({{-H, T + *w.backing_depth_mm}, {H, T + *w.backing_depth_mm}});
      }
      break;
    }
  }
  return cs;
}

SeamFeature2 seam_feature_W(const Workpiece& w) {
  SeamFeature2 f;
  switch (w.joint) {
    case JointType::kButt:
      f.point_yz = {0.0, 0.0};
      f.gap_mm = w.gap_mm;
      f.mismatch_mm = w.mismatch_mm;
      f.edge_minus_yz = {-0.5 * w.gap_mm, -0.5 * w.mismatch_mm};
      f.edge_plus_yz = {0.5 * w.gap_mm, 0.5 * w.mismatch_mm};
      break;
    case JointType::kLap:
      f.point_yz = {0.0, 0.0};
      f.mismatch_mm = w.step_mm;
      f.edge_minus_yz = {0.0, -w.step_mm};
      f.edge_plus_yz = {0.0, 0.0};
      break;
    case JointType::kFillet: {
      const double a = w.opening_angle_rad;
      const Eigen::Vector2d F = w.upright_height_mm * Eigen::Vector2d(std::cos(a), -std::sin(a));
      f.point_yz = {0.0, 0.0};
      f.face_normal_a_yz = {0.0, -1.0};                                   // base face
      f.face_normal_b_yz = outward_normal(F, Eigen::Vector2d(0.0, 0.0));  // upright front face
      f.normal_yz = (f.face_normal_a_yz + f.face_normal_b_yz).normalized();
      f.edge_minus_yz = f.edge_plus_yz = f.point_yz;
      break;
    }
    case JointType::kVGroove: {
      const double g2 = 0.5 * w.gap_mm, D = w.depth_mm;
      const double w2 = g2 + D * std::tan(0.5 * w.opening_angle_rad);
      f.point_yz = {0.0, D};
      f.gap_mm = w.gap_mm;
      f.width_mm = 2.0 * w2;
      f.face_normal_a_yz = outward_normal({-w2, 0.0}, {-g2, D});
      f.face_normal_b_yz = outward_normal({g2, D}, {w2, 0.0});
      f.normal_yz = (f.face_normal_a_yz + f.face_normal_b_yz).normalized();
      f.edge_minus_yz = {-g2, D};
      f.edge_plus_yz = {g2, D};
      break;
    }
  }
  return f;
}

Transform place_seam_T_S_W(const Workpiece& w, const Eigen::Vector3d& p_S_mm, double alpha_rad,
                           double yaw_rad) {
  const SeamFeature2 f = seam_feature_W(w);
  // The seam frame C in W: origin at the seam point, z_C = -n, x_C = x_W.
  Transform T_W_C = Transform::Identity();
  const Eigen::Vector3d z_C(0.0, -f.normal_yz.x(), -f.normal_yz.y());
  const Eigen::Vector3d x_C = Eigen::Vector3d::UnitX();
  T_W_C.linear().col(0) = x_C;
  T_W_C.linear().col(1) = z_C.cross(x_C);
  T_W_C.linear().col(2) = z_C;
  T_W_C.translation() = Eigen::Vector3d(0.0, f.point_yz.x(), f.point_yz.y());
  const Transform T_S_C = seam_frame_T_S_C(p_S_mm, alpha_rad) *
                          Transform(Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()));
  return T_S_C * T_W_C.inverse();
}

// ------------------------------------------------------------ seam paths ---

SeamPath SeamPath::straight(const Transform& T_B_P, double length_mm) {
  return SeamPath(T_B_P, {PathPiece{length_mm, 0.0}});
}

SeamPath SeamPath::arc(const Transform& T_B_P, double radius_mm, double angle_rad) {
  return SeamPath(
      T_B_P, {PathPiece{std::abs(radius_mm * angle_rad), radius_mm * (angle_rad < 0 ? -1 : 1)}});
}

SeamPath SeamPath::s_curve(const Transform& T_B_P, double radius_mm, double angle_rad) {
  const double len = std::abs(radius_mm * angle_rad);
  return SeamPath(T_B_P,
                  {PathPiece{len, std::abs(radius_mm)}, PathPiece{len, -std::abs(radius_mm)}});
}

}  // namespace seamtrack::sim
