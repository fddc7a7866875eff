// Planar line/arc seam paths (see the header).
#include "seamtrack/robot/seam_curve.hpp"

#include <cmath>

namespace seamtrack::robot {

namespace {
constexpr int kProjectIterations = 30;
constexpr double kProjectTolMm = 1e-12;
}  // namespace

double SeamCurve::project(const Eigen::Vector3d& p_B, double s) const {
  for (int it = 0; it < kProjectIterations; ++it) {
    const Eigen::Vector3d d = p_B - point_B(s);
    const Eigen::Vector3d t = tangent_B(s);
    // d/ds of (p - c(s)) . t(s) = -1 + (p - c) . t' with |t'| = curvature, towards the normal.
    const double k = curvature(s);
    const Eigen::Vector3d n =
        T_B_P().linear().col(2).cross(t);  // in-plane normal (towards +y_P turns)
    const double denom = 1.0 - k * d.dot(n);
    const double step = d.dot(t) / (std::abs(denom) > 1e-6 ? denom : 1.0);
    s += step;
    if (std::abs(step) < kProjectTolMm) break;
  }
  return s;
}

}  // namespace seamtrack::robot
