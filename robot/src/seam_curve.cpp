// Planar line/arc seam paths (see the header).
#include "seamtrack/robot/seam_curve.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace seamtrack::robot {

namespace {
constexpr int kProjectIterations = 30;
constexpr double kProjectTolMm = 1e-12;
}  // namespace

SeamCurve::SeamCurve(const Transform& T_B_P, std::vector<CurvePiece> pieces)
    : T_B_P_(T_B_P), pieces_(std::move(pieces)) {
  if (pieces_.empty()) throw std::invalid_argument("a seam path needs at least one piece");
  Eigen::Vector3d st(0.0, 0.0, 0.0);
  double s = 0.0;
  for (std::size_t i = 0; i < pieces_.size(); ++i) {
    const CurvePiece& p = pieces_[i];
    if (!(p.length_mm > 0.0)) {
      throw std::invalid_argument("piece " + std::to_string(i) + ": length_mm must be positive");
    }
    if (p.radius_mm != 0.0 && std::abs(p.radius_mm) < kMinRadiusMm) {
      throw std::invalid_argument("piece " + std::to_string(i) +
                                  ": |radius_mm| must be at least 0.5 (0 = straight)");
    }
    start_s_.push_back(s);
    start_.push_back(st);
    const double h = st.z();
    if (p.radius_mm == 0.0) {
      st += Eigen::Vector3d(p.length_mm * std::cos(h), p.length_mm * std::sin(h), 0.0);
    } else {
      const double k = 1.0 / p.radius_mm;
      const double h1 = h + k * p.length_mm;
      st = Eigen::Vector3d(st.x() + (std::sin(h1) - std::sin(h)) / k,
                           st.y() - (std::cos(h1) - std::cos(h)) / k, h1);
    }
    s += p.length_mm;
  }
  length_mm_ = s;
  start_s_.push_back(s);
  start_.push_back(st);
}

Eigen::Vector3d SeamCurve::state_P(double s, double* curvature) const {
  *curvature = 0.0;
  if (s <= 0.0) {
    const double h = start_.front().z();
    return Eigen::Vector3d(s * std::cos(h), s * std::sin(h), h);
  }
  if (s >= length_mm_) {
    const Eigen::Vector3d& e = start_.back();
    const double ds = s - length_mm_;
    return Eigen::Vector3d(e.x() + ds * std::cos(e.z()), e.y() + ds * std::sin(e.z()), e.z());
  }
  std::size_t i = 0;
  while (i + 1 < pieces_.size() && s >= start_s_[i + 1]) ++i;
  const Eigen::Vector3d& st = start_[i];
  const double ds = s - start_s_[i];
  const double h = st.z();
  const CurvePiece& p = pieces_[i];
  if (p.radius_mm == 0.0)
    return Eigen::Vector3d(st.x() + ds * std::cos(h), st.y() + ds * std::sin(h), h);
  const double k = 1.0 / p.radius_mm;
  *curvature = k;
  const double h1 = h + k * ds;
  return Eigen::Vector3d(st.x() + (std::sin(h1) - std::sin(h)) / k,
                         st.y() - (std::cos(h1) - std::cos(h)) / k, h1);
}

Eigen::Vector3d SeamCurve::point_B(double s) const {
  double k;
  const Eigen::Vector3d st = state_P(s, &k);
  return T_B_P_ * Eigen::Vector3d(st.x(), st.y(), 0.0);
}

Eigen::Vector3d SeamCurve::tangent_B(double s) const {
  double k;
  const Eigen::Vector3d st = state_P(s, &k);
  return T_B_P_.linear() * Eigen::Vector3d(std::cos(st.z()), std::sin(st.z()), 0.0);
}

double SeamCurve::curvature(double s) const {
  double k;
  state_P(s, &k);
  return k;
}

Transform SeamCurve::frame_B(double s) const {
  double k;
  const Eigen::Vector3d st = state_P(s, &k);
  Transform T_P_W = Transform::Identity();
  T_P_W.linear() = Eigen::AngleAxisd(st.z(), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T_P_W.translation() = Eigen::Vector3d(st.x(), st.y(), 0.0);
  return T_B_P_ * T_P_W;
}

double SeamCurve::project(const Eigen::Vector3d& p_B, double s) const {
  for (int it = 0; it < kProjectIterations; ++it) {
    const Eigen::Vector3d d = p_B - point_B(s);
    const Eigen::Vector3d t = tangent_B(s);
    // d/ds of (p - c(s)) . t(s) = -1 + (p - c) . t' with |t'| = curvature, towards the normal.
    const double k = curvature(s);
    const Eigen::Vector3d n =
        T_B_P_.linear().col(2).cross(t);  // in-plane normal (towards +y_P turns)
    const double denom = 1.0 - k * d.dot(n);
    const double step = d.dot(t) / (std::abs(denom) > 1e-6 ? denom : 1.0);
    s += step;
    if (std::abs(step) < kProjectTolMm) break;
  }
  return s;
}

}  // namespace seamtrack::robot
