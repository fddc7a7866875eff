// The seam measurement every part speaks about (docs/conventions.md, "The seam point and its
// angle"): joint types, measurement status, the seam point p_S with its one angle alpha, and the
// seam frame T_S_C built from them.
//
// alpha is the rotation about x_S that takes -z_S onto the seam normal n (unit,
// out of the material towards the sensor), so n = (0, sin alpha, -cos alpha)
// and alpha = atan2(n_y, -n_z); a flat plate facing the sensor has alpha = 0.
// Plain values, no allocation, thread safe.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string_view>

#include "seamtrack/core/transform.hpp"

namespace seamtrack {

enum class JointType : std::uint8_t { kButt = 0, kLap = 1, kFillet = 2, kVGroove = 3 };
inline constexpr int kJointTypeCount = 4;

// File and command-line names: butt, lap, fillet, v_groove.
std::string_view to_string(JointType type);
std::optional<JointType> joint_type_from_string(std::string_view name);

// Status of one frame's measurement; the names are those of docs/conventions.md
// section 5 (ok, no_line, no_seam, low_quality, error).
enum class SeamStatus : std::uint8_t {
  kOk = 0,
  kNoLine = 1,
  kNoSeam = 2,
  kLowQuality = 3,
  kError = 4
};
std::string_view to_string(SeamStatus status);
std::optional<SeamStatus> seam_status_from_string(std::string_view name);

struct SeamMeasurement {
  SeamStatus status = SeamStatus::kError;
  JointType joint = JointType::kButt;
  Eigen::Vector3d p_S = Eigen::Vector3d::Zero();  // mm
  double alpha_rad = 0.0;
  double gap_mm = 0.0;       // butt: gap; v_groove: root gap
  double mismatch_mm = 0.0;  // butt: z(+y plate) - z(-y plate); lap: step height
  double width_mm = 0.0;     // v_groove: width at the top surface
  double quality = 0.0;      // 0..1, see vision/README.md for its meaning
  double column = 0.0;       // full-frame sub-pixel column of the seam point
  bool valid() const { return status == SeamStatus::kOk; }
};

// n = (0, sin alpha, -cos alpha) and back.
Eigen::Vector3d seam_normal_S(double alpha_rad);
double seam_alpha_from_normal(const Eigen::Vector3d& n_S);

// T_S_C: origin p_S, z_C = -n, x_C = x_S projected perpendicular to n,
// y_C = z_C x x_C.
Transform seam_frame_T_S_C(const Eigen::Vector3d& p_S, double alpha_rad);

}  // namespace seamtrack
