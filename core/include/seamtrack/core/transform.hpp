// Rigid transforms shared by every part of seamtrack.
//
// Convention (docs/conventions.md, "The seam point and its angle"): T_a_b is the pose of frame b
// expressed in frame a, so p_a = T_a_b * p_b and T_a_c = T_a_b * T_b_c. Translations are in
// millimetres, angles in radians. In files a transform is written as
// {t_mm: [x, y, z], q_wxyz: [w, x, y, z]} with w FIRST (Eigen's coeffs() order
// is x, y, z, w; never hand coeffs() to a file).
//
// Pure functions, no state; thread safe.
#pragma once

#include <Eigen/Geometry>
#include <array>

namespace seamtrack {

using Transform = Eigen::Isometry3d;

// Builds T from a translation (mm) and a rotation. The quaternion is
// normalised; it must not be zero.
Transform make_transform(const Eigen::Vector3d& t_mm, const Eigen::Quaterniond& q);

// Same, from the file order: q_wxyz = {w, x, y, z}.
Transform make_transform_wxyz(const std::array<double, 3>& t_mm,
                              const std::array<double, 4>& q_wxyz);

// The rotation of T as {w, x, y, z}, with w >= 0 (q and -q are the same
// rotation; the sign is fixed so that files compare byte for byte).
std::array<double, 4> quaternion_wxyz(const Transform& T);

// Translation of T as an array (mm), for files.
std::array<double, 3> translation_mm(const Transform& T);

// Angle (rad, in [0, pi]) of the rotation that takes a's orientation onto b's.
double rotation_angle_between(const Transform& a, const Transform& b);

// Distance (mm) between the origins of a and b.
double translation_distance(const Transform& a, const Transform& b);

// Rotation about a unit axis by an angle (rad), as a transform with no
// translation; small helper for tests and scenario files.
Transform rotation_about(const Eigen::Vector3d& axis, double angle_rad);

// True when every coefficient of T is finite and its rotation part is
// orthonormal with determinant +1 to within tol.
bool is_valid_rigid(const Transform& T, double tol = 1e-9);

}  // namespace seamtrack
