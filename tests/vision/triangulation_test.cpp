// The per-column triangulation tables against core's exact
// SensorModel::triangulate, over the whole array.
#include "seamtrack/vision/triangulation.hpp"

#include <gtest/gtest.h>

#include <cstdio>

#include "synthetic.hpp"

namespace seamtrack::vision {
namespace {

constexpr double kTableTolMm = 1e-4;  // 0.1 um, far below the seam target
constexpr double kRowStepPx = 0.125;

TEST(Triangulation, TableEqualsTheExactComputationOverTheWholeArray) {
  const SensorModel model = test::default_sensor();
  const Roi full{0, 0, model.image.width, model.image.height};
  const TriangulationTable table(model, full);
  double worst = 0.0;
  for (int u = 0; u < full.width; ++u) {
    for (double v = -0.5; v <= full.height - 0.5 + 1e-9; v += kRowStepPx) {
      Eigen::Vector3d p;
      ASSERT_TRUE(table.lookup(u, v, &p)) << u << " " << v;
      const auto exact = model.triangulate(Eigen::Vector2d(u, v));
      ASSERT_TRUE(exact);
      worst = std::max(worst, (p - *exact).norm());
    }
  }
  std::printf("[triangulation] table vs exact, 512 x 256 every %.3f px: max %.3g um\n", kRowStepPx,
              worst * 1e3);
  EXPECT_LT(worst, kTableTolMm);
}

TEST(Triangulation, SubRegionUsesFullFrameCoordinatesAndRefusesOutside) {
  const SensorModel model = test::default_sensor();
  const TriangulationTable table(model, Roi{100, 50, 64, 32});
  Eigen::Vector3d p;
  ASSERT_TRUE(table.lookup(120, 60.3, &p));
  const auto exact = model.triangulate(Eigen::Vector2d(120, 60.3));
  EXPECT_LT((p - *exact).norm(), kTableTolMm);
  EXPECT_FALSE(table.lookup(99, 60.0, &p));
  EXPECT_FALSE(table.lookup(164, 60.0, &p));
  EXPECT_FALSE(table.lookup(120, 49.0, &p));
  EXPECT_FALSE(table.lookup(120, 82.0, &p));
}

}  // namespace
}  // namespace seamtrack::vision
