// Planar line/arc seam paths (see the header).
#include "seamtrack/core/seam_path.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>
#include <string>

namespace seamtrack {

namespace {

// (x, y, heading) after ds mm of a piece of curvature k (0: straight) from st.
Eigen::Vector3d advance(const Eigen::Vector3d& st, double k, double ds) {
  const double h = st.z();
  if (k == 0.0) return Eigen::Vector3d(st.x() + ds * std::cos(h), st.y() + ds * std::sin(h), h);
  const double h1 = h + k * ds;
  return Eigen::Vector3d(st.x() + (std::sin(h1) - std::sin(h)) / k,
                         st.y() - (std::cos(h1) - std::cos(h)) / k, h1);
}

double curvature_of(const PathPiece& p) {
  return p.radius_mm == 0.0 ? 0.0 : 1.0 / p.radius_mm;
}

}  // namespace

PlanarSeamPath::PlanarSeamPath(const Transform& T_B_P, std::vector<PathPiece> pieces)
    : T_B_P_(T_B_P), pieces_(std::move(pieces)) {
  if (!is_valid_rigid(T_B_P_, 1e-6))
    throw std::invalid_argument("seam path: T_B_P is not a rigid transform");
  if (pieces_.empty()) throw std::invalid_argument("seam path: needs at least one piece");
  Eigen::Vector3d st(0.0, 0.0, 0.0);
  double s = 0.0;
  for (std::size_t i = 0; i < pieces_.size(); ++i) {
    const PathPiece& p = pieces_[i];
    if (!std::isfinite(p.length_mm) || !(p.length_mm > 0.0)) {
      throw std::invalid_argument("seam path: piece " + std::to_string(i) +
                                  ": length_mm must be positive");
    }
    if (!std::isfinite(p.radius_mm) ||
        (p.radius_mm != 0.0 && std::abs(p.radius_mm) < kMinRadiusMm)) {
      throw std::invalid_argument("seam path: piece " + std::to_string(i) +
                                  ": |radius_mm| must be at least 0.5 (0 = straight)");
    }
    start_s_.push_back(s);
    start_.push_back(st);
    st = advance(st, curvature_of(p), p.length_mm);
    s += p.length_mm;
  }
  length_mm_ = s;
  start_s_.push_back(s);
  start_.push_back(st);
}

Eigen::Vector3d PlanarSeamPath::state_P(double s, double* curvature) const {
  *curvature = 0.0;
  if (pieces_.empty() || s <= 0.0) {
    const double h = start_.empty() ? 0.0 : start_.front().z();
    return Eigen::Vector3d(s * std::cos(h), s * std::sin(h), h);
  }
  if (s >= length_mm_) return advance(start_.back(), 0.0, s - length_mm_);
  std::size_t i = 0;
  while (i + 1 < pieces_.size() && s >= start_s_[i + 1]) ++i;
  *curvature = curvature_of(pieces_[i]);
  return advance(start_[i], *curvature, s - start_s_[i]);
}

Eigen::Vector3d PlanarSeamPath::point_B(double s) const {
  double k;
  const Eigen::Vector3d st = state_P(s, &k);
  return T_B_P_ * Eigen::Vector3d(st.x(), st.y(), 0.0);
}

Eigen::Vector3d PlanarSeamPath::tangent_B(double s) const {
  double k;
  const Eigen::Vector3d st = state_P(s, &k);
  return T_B_P_.linear() * Eigen::Vector3d(std::cos(st.z()), std::sin(st.z()), 0.0);
}

double PlanarSeamPath::curvature(double s) const {
  double k;
  state_P(s, &k);
  return k;
}

Transform PlanarSeamPath::frame_B(double s) const {
  double k;
  const Eigen::Vector3d st = state_P(s, &k);
  const double c = std::cos(st.z()), sn = std::sin(st.z());
  Transform T_P_W = Transform::Identity();
  T_P_W.linear() << c, -sn, 0.0, sn, c, 0.0, 0.0, 0.0, 1.0;
  T_P_W.translation() = Eigen::Vector3d(st.x(), st.y(), 0.0);
  return T_B_P_ * T_P_W;
}

}  // namespace seamtrack
