// A planar seam path in B for the robot simulator's scenarios: straight
// lines and circular arcs chained in the x-y plane of a path frame P (pose
// T_B_P), starting at P's origin heading along +x_P; a positive radius turns
// towards +y_P. The same definition as sim::SeamPath (sim/workpiece.hpp),
// so that a scenario gives the renderer and the robot one seam; the robot
// side keeps its own copy because robot/ does not depend on vision/.
//
// Arc length s in mm from the start; beyond either end the path continues
// straight along its end tangent. Units: mm, rad. Plain value, thread safe to
// read; point()/frame() do not allocate.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "seamtrack/core/transform.hpp"

namespace seamtrack::robot {

struct CurvePiece {
  double length_mm = 0.0;
  double radius_mm = 0.0;  // 0: straight; else signed radius (positive turns towards +y_P)
};

class SeamCurve {
 public:
  SeamCurve() = default;
  // Throws std::invalid_argument for an empty list, a non-positive length or
  // a radius below kMinRadiusMm in magnitude.
  SeamCurve(const Transform& T_B_P, std::vector<CurvePiece> pieces);
  static constexpr double kMinRadiusMm = 0.5;

  double length_mm() const { return length_mm_; }
  const Transform& T_B_P() const { return T_B_P_; }
  const std::vector<CurvePiece>& pieces() const { return pieces_; }

  // Point and unit tangent in B at arc length s (any s; straight beyond the ends).
  Eigen::Vector3d point_B(double s_mm) const;
  Eigen::Vector3d tangent_B(double s_mm) const;
  // Signed curvature (1/mm) at s (0 on lines and beyond the ends).
  double curvature(double s_mm) const;
  // T_B_W(s): origin on the path, x_W tangent, z_W = z_P, y_W = z_W x x_W.
  Transform frame_B(double s_mm) const;

  // Arc length of the point of the curve nearest to p_B, by Newton steps
  // from s_hint (the curve's own parameter, not clamped to [0, length]).
  double project(const Eigen::Vector3d& p_B, double s_hint_mm) const;

 private:
  // (x, y, heading) in P at s.
  Eigen::Vector3d state_P(double s_mm, double* curvature) const;
  Transform T_B_P_ = Transform::Identity();
  std::vector<CurvePiece> pieces_;
  std::vector<double> start_s_;
  std::vector<Eigen::Vector3d> start_;  // (x, y, heading) at each piece start
  double length_mm_ = 0.0;
};

}  // namespace seamtrack::robot
