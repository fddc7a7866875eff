// Fast triangulation: full-frame pixel (column u, sub-pixel row v) -> point
// p_S on the laser plane, through per-column tables built once from the exact
// SensorModel::triangulate (OpenCV camera model with distortion, ray-plane
// intersection).
//
// Stripe extraction yields one sub-pixel row per integer column, so the
// tables hold, for each full-frame column u of the region they cover, p_S at
// every integer row v (plus two rows margin each side) and the interpolation is
// a cubic (Catmull-Rom) along v. tests/vision checks the result against the
// exact computation over the whole array (target: within 0.1 um).
//
// Units: mm, full-frame pixels. Frame: S. Memory: the tables (4 floats per
// node: x, y, z and a zero that makes a node one SIMD vector; about 2.1 MB
// for 512 x 256) are allocated in the constructor; lookup()
// does not allocate and is thread safe (const).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"

namespace seamtrack::vision {

class TriangulationTable {
 public:
  TriangulationTable() = default;
  // Covers full-frame columns [region.x, region.x + region.width) and rows
  // [region.y, region.y + region.height). Throws std::invalid_argument if a
  // pixel of the region has no ray-plane intersection.
  TriangulationTable(const SensorModel& model, const Roi& region);

  // p_S of full-frame column u (integer) at sub-pixel row v. Returns false
  // outside the region (v may go half a pixel beyond its first/last row).
  // Always inlined (GCC/Clang attribute): build_profile() calls it once a
  // column, and as a call it cost a third more (spills around the call).
  [[gnu::always_inline]] bool lookup(int u, double v, Eigen::Vector3d* p_S) const {
    const int iu = u - region_.x;
    const double fv = v - region_.y;
    if (iu < 0 || iu >= region_.width || !(fv >= -0.5) || !(fv <= region_.height - 0.5))
      return false;
    // Node j holds row j - 2 (rows -2 .. height + 1); interpolate between
    // nodes i and i + 1 with i - 1 and i + 2 as the outer support. In float
    // (the nodes are float offsets of a few mm from origin_: ~1 nm
    // resolution), the origin added in double.
    const float t = static_cast<float>(fv) + 2.0f;
    const int i = std::min(static_cast<int>(t), region_.height + 1);  // 1 .. height + 1
    const float f = t - static_cast<float>(i);
    const float* n = nodes_.data() +
                     (static_cast<std::size_t>(iu) * rows_ + static_cast<std::size_t>(i - 1)) * 4;
    // Catmull-Rom weights for nodes i-1, i, i+1, i+2.
    const float f2 = f * f, f3 = f2 * f;
    const float w0 = -0.5f * f3 + f2 - 0.5f * f;
    const float w1 = 1.5f * f3 - 2.5f * f2 + 1.0f;
    const float w2 = -1.5f * f3 + 2.0f * f2 + 0.5f * f;
    const float w3 = 0.5f * f3 - 0.5f * f2;
    // x, y, z at once (one 4-float vector per node).
    using Node = Eigen::Map<const Eigen::Array4f>;
    const Eigen::Array4f r = w0 * Node(n) + w1 * Node(n + 4) + w2 * Node(n + 8) + w3 * Node(n + 12);
    // Written out (the loop was kept, with r stored and reloaded per pass).
    *p_S = Eigen::Vector3d(origin_[0] + static_cast<double>(r[0]),
                           origin_[1] + static_cast<double>(r[1]),
                           origin_[2] + static_cast<double>(r[2]));
    return true;
  }

  const Roi& region() const { return region_; }

 private:
  Roi region_;
  int rows_ = 0;                                      // nodes per column: height + 4
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();  // table values are relative to it
  std::vector<float> nodes_;  // [column][node][xyz0], mm relative to origin_
};

}  // namespace seamtrack::vision
