#include "seamtrack/core/transform.hpp"

#include <algorithm>
#include <cmath>

namespace seamtrack {

Transform make_transform(const Eigen::Vector3d& t_mm, const Eigen::Quaterniond& q) {
  Transform T = Transform::Identity();
  T.linear() = q.normalized().toRotationMatrix();
  T.translation() = t_mm;
  return T;
}

Transform make_transform_wxyz(const std::array<double, 3>& t_mm,
                              const std::array<double, 4>& q_wxyz) {
  // Eigen's constructor takes (w, x, y, z); its storage order is x, y, z, w.
  const Eigen::Quaterniond q(q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]);
  return make_transform(Eigen::Vector3d(t_mm[0], t_mm[1], t_mm[2]), q);
}

std::array<double, 4> quaternion_wxyz(const Transform& T) {
  Eigen::Quaterniond q(T.rotation());
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  return {q.w(), q.x(), q.y(), q.z()};
}

std::array<double, 3> translation_mm(const Transform& T) {
  return {T.translation().x(), T.translation().y(), T.translation().z()};
}

double rotation_angle_between(const Transform& a, const Transform& b) {
  const Eigen::Matrix3d R_a_b = a.rotation().transpose() * b.rotation();
  // atan2 of the axis-angle parts is accurate near 0 and near pi, unlike acos.
  const Eigen::Vector3d axis(R_a_b(2, 1) - R_a_b(1, 2), R_a_b(0, 2) - R_a_b(2, 0),
                             R_a_b(1, 0) - R_a_b(0, 1));
  return std::atan2(0.5 * axis.norm(), 0.5 * (R_a_b.trace() - 1.0));
}

double translation_distance(const Transform& a, const Transform& b) {
  return (a.translation() - b.translation()).norm();
}

Transform rotation_about(const Eigen::Vector3d& axis, double angle_rad) {
  Transform T = Transform::Identity();
  T.linear() = Eigen::AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
  return T;
}

bool is_valid_rigid(const Transform& T, double tol) {
  if (!T.matrix().allFinite()) return false;
  const Eigen::Matrix3d R = T.linear();
  if (!(R.transpose() * R).isApprox(Eigen::Matrix3d::Identity(), tol)) return false;
  if (std::abs(R.determinant() - 1.0) > tol) return false;
  const Eigen::RowVector4d last = T.matrix().row(3);
  return last.isApprox(Eigen::RowVector4d(0, 0, 0, 1));
}

}  // namespace seamtrack
