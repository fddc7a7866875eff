// The robot simulator's seam path in B: the planar line/arc path of
// core/seam_path.hpp (the one the renderer sweeps a workpiece along, so that
// a scenario gives both one seam), with the projection of a point onto it.
//
// Arc length s in mm from the start; beyond either end the path continues
// straight along its end tangent. Units: mm, rad. Plain value, thread safe to
// read; the queries do not allocate.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "seamtrack/core/seam_path.hpp"
#include "seamtrack/core/transform.hpp"

namespace seamtrack::robot {

class SeamCurve : public PlanarSeamPath {
 public:
  using PlanarSeamPath::PlanarSeamPath;

  // Arc length of the point of the curve nearest to p_B, by Newton steps
  // from s_hint (the curve's own parameter, not clamped to [0, length]).
  double project(const Eigen::Vector3d& p_B, double s_hint_mm) const;
};

}  // namespace seamtrack::robot
