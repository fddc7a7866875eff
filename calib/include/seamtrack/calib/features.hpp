// Calibration features measured in one laser-line profile.
//
// Sphere: the laser plane cuts a sphere of known radius R in a circle; a
// geometric circle fit in the plane gives its centre c and radius r, and the
// sphere centre is c + side * sqrt(R^2 - r^2) * n (n the plane normal in S,
// side = +1 when the centre lies on the +n side). One profile cannot tell the
// side, so the user states it; the depth offset is ill-conditioned when the
// plane passes near the centre (r close to R), which is warned about.
//
// Points p_S in mm, in the sensor tool frame S. Pure functions, thread safe.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"

namespace seamtrack::calib {

struct CircleFit {
  bool ok = false;
  std::string error;
  Eigen::Vector3d centre_S = Eigen::Vector3d::Zero();  // in the laser plane, mm
  double radius_mm = 0.0;
  double rms_mm = 0.0;                                   // RMS of the radial residuals
  double arc_deg = 0.0;                                  // angle the points cover around the centre
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // of (u, v, r) in the plane, scaled
};

struct SphereFit {
  bool ok = false;
  std::string error;
  Eigen::Vector3d centre_S = Eigen::Vector3d::Zero();  // the sphere centre, mm
  double circle_radius_mm = 0.0;
  double offset_mm = 0.0;  // signed distance of the centre from the laser plane
  double rms_mm = 0.0;
  double sigma_mm = 0.0;  // 1-sigma of the centre (largest axis), from the fit
  std::vector<std::string> warnings;
};

// Geometric (orthogonal distance) circle fit of points in the plane
// n . p = d; points off the plane are projected onto it. At least 5 points
// spanning at least 20 deg of arc.
CircleFit fit_circle_in_plane(const std::vector<Eigen::Vector3d>& profile_S,
                              const LaserPlane& plane);

SphereFit fit_sphere_from_profile(const std::vector<Eigen::Vector3d>& profile_S,
                                  const LaserPlane& plane, double sphere_radius_mm, int side);

}  // namespace seamtrack::calib
