#include "seamtrack/vision/triangulation.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace seamtrack::vision {

TriangulationTable::TriangulationTable(const SensorModel& model, const Roi& region)
    : region_(region),
      rows_(region.height + 4),
      row_stride_(static_cast<std::size_t>(std::max(region.width, 0)) * 4) {
  if (region.width <= 0 || region.height <= 0)
    throw std::invalid_argument("triangulation table: empty region");
  // Values are stored relative to the triangulated centre of the region so
  // that float keeps sub-nanometre resolution.
  const auto centre = model.triangulate(
      Eigen::Vector2d(region.x + 0.5 * (region.width - 1), region.y + 0.5 * (region.height - 1)));
  if (!centre)
    throw std::invalid_argument(
        "triangulation table: the region's centre pixel does not see the laser plane");
  origin_ = *centre;
  nodes_.assign(static_cast<std::size_t>(region.width) * static_cast<std::size_t>(rows_) * 4, 0.0f);
  for (int iu = 0; iu < region.width; ++iu) {
    for (int j = 0; j < rows_; ++j) {
      const Eigen::Vector2d uv(region.x + iu, region.y + j - 2);
      const auto p = model.triangulate(uv);
      if (!p) {
        throw std::invalid_argument("triangulation table: pixel (" + std::to_string(uv.x()) + ", " +
                                    std::to_string(uv.y()) +
                                    ") has no intersection with the laser plane");
      }
      float* n = nodes_.data() + static_cast<std::size_t>(j) * row_stride_ +
                 static_cast<std::size_t>(iu) * 4;
      for (int k = 0; k < 3; ++k) n[k] = static_cast<float>((*p)[k] - origin_[k]);
    }
  }
}

}  // namespace seamtrack::vision
