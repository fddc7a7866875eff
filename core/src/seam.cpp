#include "seamtrack/core/seam.hpp"

#include <cmath>

namespace seamtrack {

std::string_view to_string(JointType type) {
  switch (type) {
    case JointType::kButt:
      return "butt";
    case JointType::kLap:
      return "lap";
    case JointType::kFillet:
      return "fillet";
    case JointType::kVGroove:
      return "v_groove";
  }
  return "unknown";
}

std::optional<JointType> joint_type_from_string(std::string_view name) {
  for (int i = 0; i < kJointTypeCount; ++i) {
    const auto t = static_cast<JointType>(i);
    if (to_string(t) == name) return t;
  }
  return std::nullopt;
}

std::string_view to_string(SeamStatus status) {
  switch (status) {
    case SeamStatus::kOk:
      return "ok";
    case SeamStatus::kNoLine:
      return "no_line";
    case SeamStatus::kNoSeam:
      return "no_seam";
    case SeamStatus::kLowQuality:
      return "low_quality";
    case SeamStatus::kError:
      return "error";
  }
  return "error";
}

std::optional<SeamStatus> seam_status_from_string(std::string_view name) {
  for (int i = 0; i <= static_cast<int>(SeamStatus::kError); ++i) {
    const auto s = static_cast<SeamStatus>(i);
    if (to_string(s) == name) return s;
  }
  return std::nullopt;
}

Eigen::Vector3d seam_normal_S(double alpha_rad) {
  return {0.0, std::sin(alpha_rad), -std::cos(alpha_rad)};
}

double seam_alpha_from_normal(const Eigen::Vector3d& n_S) {
  return std::atan2(n_S.y(), -n_S.z());
}

Transform seam_frame_T_S_C(const Eigen::Vector3d& p_S, double alpha_rad) {
  const Eigen::Vector3d n = seam_normal_S(alpha_rad);
  const Eigen::Vector3d z_C = -n;
  // n lies in S's y-z plane, so x_S is already perpendicular to it.
  const Eigen::Vector3d x_C =
      (Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitX().dot(n) * n).normalized();
  const Eigen::Vector3d y_C = z_C.cross(x_C);
  Transform T = Transform::Identity();
  T.linear().col(0) = x_C;
  T.linear().col(1) = y_C;
  T.linear().col(2) = z_C;
  T.translation() = p_S;
  return T;
}

}  // namespace seamtrack
