#include "seamtrack/calib/features.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace seamtrack::calib {
namespace {

constexpr int kMinProfilePoints = 5;
constexpr double kMinArcDeg = 20.0;
constexpr int kGaussNewtonIterations = 50;
// r / R above which the depth of the sphere centre is poorly conditioned.
constexpr double kIllConditionedRadiusRatio = 0.95;

}  // namespace

CircleFit fit_circle_in_plane(const std::vector<Eigen::Vector3d>& profile,
                              const LaserPlane& plane) {
  CircleFit f;
  if (static_cast<int>(profile.size()) < kMinProfilePoints) {
    f.error = "a circle needs at least " + std::to_string(kMinProfilePoints) +
              " profile points, got " + std::to_string(profile.size());
    return f;
  }
  for (const auto& p : profile) {
    if (!p.allFinite()) {
      f.error = "the profile contains a non-finite point";
      return f;
    }
  }
  const Eigen::Vector3d n = plane.n_S.normalized();
  const Eigen::Vector3d origin = plane.d_mm * n;
  // In-plane basis (e1, e2); for the nominal plane x_S = 0 these are y_S, z_S.
  Eigen::Vector3d e1 = n.cross(Eigen::Vector3d::UnitZ());
  if (e1.norm() < 0.1) e1 = n.cross(Eigen::Vector3d::UnitX());
  e1.normalize();
  e1 = -e1;  // for n = +x: -(x cross z) = +y
  const Eigen::Vector3d e2 = n.cross(e1);
  std::vector<Eigen::Vector2d> uv;
  for (const auto& p : profile) uv.emplace_back((p - origin).dot(e1), (p - origin).dot(e2));

  // Algebraic (Kasa) start: u^2 + v^2 + a u + b v + c = 0.
  Eigen::MatrixXd A(uv.size(), 3);
  Eigen::VectorXd b(uv.size());
  for (std::size_t i = 0; i < uv.size(); ++i) {
    A(i, 0) = uv[i].x();
    A(i, 1) = uv[i].y();
    A(i, 2) = 1.0;
    b[i] = -uv[i].squaredNorm();
  }
  const Eigen::Vector3d abc = A.colPivHouseholderQr().solve(b);
  Eigen::Vector2d c(-abc[0] / 2.0, -abc[1] / 2.0);
  double r2 = c.squaredNorm() - abc[2];
  if (!(r2 > 0.0) || !c.allFinite()) {
    f.error = "the profile points do not lie on a circle (they may be collinear)";
    return f;
  }
  double r = std::sqrt(r2);
  // Gauss-Newton on the orthogonal distances |p - c| - r.
  Eigen::Matrix3d JtJ;
  for (int it = 0; it < kGaussNewtonIterations; ++it) {
    JtJ.setZero();
    Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
    for (const auto& p : uv) {
      const Eigen::Vector2d d = p - c;
      const double dist = d.norm();
      if (dist < 1e-12) continue;
      const Eigen::Vector3d j(-d.x() / dist, -d.y() / dist, -1.0);
      const double res = dist - r;
      JtJ += j * j.transpose();
      Jtr += j * res;
    }
    const Eigen::Vector3d step = JtJ.ldlt().solve(-Jtr);
    c += step.head<2>();
    r += step[2];
    if (step.norm() < 1e-12) break;
  }
  double ss = 0.0;
  std::vector<double> angles;
  for (const auto& p : uv) {
    const Eigen::Vector2d d = p - c;
    ss += std::pow(d.norm() - r, 2);
    angles.push_back(std::atan2(d.y(), d.x()));
  }
  // Arc covered: 360 deg minus the largest gap between sorted angles.
  std::sort(angles.begin(), angles.end());
  double gap = angles.front() + 2.0 * M_PI - angles.back();
  for (std::size_t i = 1; i < angles.size(); ++i) gap = std::max(gap, angles[i] - angles[i - 1]);
  f.arc_deg = (2.0 * M_PI - gap) * 180.0 / M_PI;
  if (f.arc_deg < kMinArcDeg) {
    f.error = "the profile covers only " + std::to_string(f.arc_deg) +
              " deg of the circle (at least " + std::to_string(kMinArcDeg) + " needed)";
    return f;
  }
  const int dof = static_cast<int>(uv.size()) - 3;
  f.rms_mm = std::sqrt(ss / uv.size());
  const double s2 = dof > 0 ? ss / dof : 0.0;
  f.covariance = s2 * JtJ.inverse();
  f.radius_mm = r;
  f.centre_S = origin + c.x() * e1 + c.y() * e2;
  f.ok = std::isfinite(r) && r > 0.0;
  if (!f.ok) f.error = "the circle fit diverged";
  return f;
}

SphereFit fit_sphere_from_profile(const std::vector<Eigen::Vector3d>& profile,
                                  const LaserPlane& plane, double R, int side) {
  SphereFit s;
  if (!(R > 0.0) || !std::isfinite(R)) {
    s.error = "the sphere radius must be a positive number of mm";
    return s;
  }
  if (side != 1 && side != -1) {
    s.error = "side must be +1 or -1 (on which side of the laser plane the sphere centre lies)";
    return s;
  }
  const CircleFit c = fit_circle_in_plane(profile, plane);
  if (!c.ok) {
    s.error = c.error;
    return s;
  }
  if (c.radius_mm > R) {
    s.error = "the fitted circle (radius " + std::to_string(c.radius_mm) +
              " mm) is larger than the sphere (" + std::to_string(R) +
              " mm): wrong radius or not a sphere profile";
    return s;
  }
  const double h = std::sqrt(std::max(R * R - c.radius_mm * c.radius_mm, 0.0));
  s.circle_radius_mm = c.radius_mm;
  s.offset_mm = side * h;
  s.centre_S = c.centre_S + side * h * plane.n_S.normalized();
  s.rms_mm = c.rms_mm;
  // d h / d r = -r / h: propagate the radius variance into the offset.
  const double var_in_plane = std::max(c.covariance(0, 0), c.covariance(1, 1));
  const double var_offset = h > 1e-9 ? std::pow(c.radius_mm / h, 2) * c.covariance(2, 2) : 1e300;
  s.sigma_mm = std::sqrt(std::max(var_in_plane, var_offset));
  if (c.radius_mm > kIllConditionedRadiusRatio * R) {
    s.warnings.push_back(
        "the laser plane passes close to the sphere centre (circle radius " +
        std::to_string(c.radius_mm) + " of " + std::to_string(R) +
        " mm): the centre's offset from the plane is poorly determined; cut the sphere "
        "at 30-80 % of its radius from the centre");
  }
  s.ok = true;
  return s;
}

}  // namespace seamtrack::calib
