// A planar seam path: straight lines and circular arcs chained in the x-y
// plane of a path frame P (pose T_B_P in some base frame B). It starts at P's
// origin heading along +x_P; a piece's signed radius turns it towards +y_P
// when positive (an S-curve is two arcs of opposite sign). The renderer sweeps
// a workpiece's cross-section along it (sim::SeamPath) and the robot
// simulator steers along the same path (robot::SeamCurve), so that one
// scenario gives both one seam.
//
// Arc length s in mm from the start; any s is valid: beyond either end the
// path continues straight along its end tangent. The frame at s is
// T_B_W(s): origin on the path, x_W the tangent, z_W = z_P, y_W = z_W x x_W.
// Units: mm, rad. Plain value, thread safe to read; the queries do not
// allocate.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "seamtrack/core/transform.hpp"

namespace seamtrack {

struct PathPiece {
  double length_mm = 0.0;
  double radius_mm = 0.0;  // 0: straight; else signed radius (positive turns towards +y_P)
};

class PlanarSeamPath {
 public:
  PlanarSeamPath() = default;  // empty: the straight line along x_P
  // Throws std::invalid_argument naming the piece for an empty list, a
  // length that is not positive and finite, a radius below kMinRadiusMm in
  // magnitude (or not finite), or a T_B_P that is not rigid.
  PlanarSeamPath(const Transform& T_B_P, std::vector<PathPiece> pieces);
  static constexpr double kMinRadiusMm = 0.5;

  double length_mm() const { return length_mm_; }
  const Transform& T_B_P() const { return T_B_P_; }
  const std::vector<PathPiece>& pieces() const { return pieces_; }
  bool empty() const { return pieces_.empty(); }

  // Point and unit tangent in B at arc length s.
  Eigen::Vector3d point_B(double s_mm) const;
  Eigen::Vector3d tangent_B(double s_mm) const;
  // Signed curvature (1/mm) at s (0 on lines and beyond the ends).
  double curvature(double s_mm) const;
  // T_B_W(s), see above.
  Transform frame_B(double s_mm) const;

 protected:
  // (x, y, heading) in P at s, and the signed curvature there.
  Eigen::Vector3d state_P(double s_mm, double* curvature) const;

 private:
  Transform T_B_P_ = Transform::Identity();
  std::vector<PathPiece> pieces_;
  std::vector<double> start_s_;         // arc length at each piece start, then the length
  std::vector<Eigen::Vector3d> start_;  // (x, y, heading) at each piece start, then the end
  double length_mm_ = 0.0;
};

}  // namespace seamtrack
