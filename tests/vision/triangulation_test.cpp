// The per-column triangulation tables against core's exact
// SensorModel::triangulate, over the whole array.
#include "seamtrack/vision/triangulation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>

#include "seamtrack/vision/profile.hpp"
#include "synthetic.hpp"

namespace seamtrack::vision {
namespace {

#if SEAMTRACK_TRIANGULATION_AVX2
// lanes4_avx2 from a function built for AVX2, as build_profile calls it.
[[gnu::target("avx2")]] void lanes4_avx2_of(const TriangulationTable& table, int u0,
                                            const TriangulationTable::Lanes4& lanes, double* x,
                                            double* y, double* z) {
  table.reader().lanes4_avx2(u0, lanes, x, y, z);
}
// prepare8_avx2 from a function built for AVX2, as build_profile calls it.
[[gnu::target("avx2")]] int prepare8_avx2_of(const TriangulationTable& table, int u0,
                                             const float* v, TriangulationTable::Lanes4& lo,
                                             TriangulationTable::Lanes4& hi) {
  return table.reader().prepare8_avx2(u0, v, lo, hi);
}
bool cpu_has_avx2() {
  return __builtin_cpu_supports("avx2") != 0;
}
#endif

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

// The four-column path (build_profile's) computes what lookup() does, bit
// for bit, and refuses what it refuses: on a sub-region (full-frame
// coordinates), at random rows inside it and near and beyond its edges,
// with columns straddling its sides, and at non-finite rows.
TEST(Triangulation, FourColumnLanesEqualLookupBitForBit) {
  const SensorModel model = test::default_sensor();
  const Roi region{100, 50, 64, 32};
  const TriangulationTable table(model, region);
  std::mt19937 rng(20);  // fixed seed
  std::uniform_real_distribution<float> inside(region.y - 0.5f, region.y + region.height - 0.5f);
  std::uniform_real_distribution<float> around(region.y - 3.0f, region.y + region.height + 3.0f);
  int compared = 0, refused = 0, blocks = 0;
  for (int round = 0; round < 2000; ++round) {
    const int u0 = region.x - 2 + static_cast<int>(rng() % (region.width + 2));
    float v[4];
    for (float& r : v) r = round % 3 == 0 ? around(rng) : inside(rng);
    if (round % 50 == 0) v[round / 50 % 4] = std::numeric_limits<float>::quiet_NaN();
    if (round % 70 == 0) v[0] = region.y - 0.5f;                  // the first row's edge
    if (round % 90 == 0) v[3] = region.y + region.height - 0.5f;  // the last row's edge
    TriangulationTable::Lanes4 lanes;
    table.prepare4(u0, v, lanes);
    // All four lanes inside: lanes4() stores the four points at once.
    double x4[4], y4[4], z4[4];
    const bool all_ok = (lanes.ok[0] & lanes.ok[1] & lanes.ok[2] & lanes.ok[3]) != 0;
    double x8[4], y8[4], z8[4];  // lanes4_avx2's (where the CPU has AVX2)
    bool avx2 = false;
    if (all_ok) {
      table.lanes4(u0, lanes, x4, y4, z4);
      ++blocks;
#if SEAMTRACK_TRIANGULATION_AVX2
      avx2 = cpu_has_avx2();
      if (avx2) lanes4_avx2_of(table, u0, lanes, x8, y8, z8);
#endif
    }
    for (int k = 0; k < 4; ++k) {
      Eigen::Vector3d p;
      const bool ok = table.lookup(u0 + k, v[k], &p);
      ASSERT_EQ(ok, lanes.ok[k] != 0) << "u " << u0 + k << " v " << v[k];
      if (!ok) {
        ++refused;
        continue;
      }
      const Eigen::Vector3d q = table.lane(u0, lanes, k);
      ASSERT_EQ(std::memcmp(p.data(), q.data(), sizeof(double) * 3), 0)
          << "u " << u0 + k << " v " << v[k];
      if (all_ok) {
        const double block[3] = {x4[k], y4[k], z4[k]};
        ASSERT_EQ(std::memcmp(p.data(), block, sizeof block), 0)
            << "lanes4: u " << u0 + k << " v " << v[k];
        const double block8[3] = {x8[k], y8[k], z8[k]};
        if (avx2) {
          ASSERT_EQ(std::memcmp(p.data(), block8, sizeof block8), 0)
              << "lanes4_avx2: u " << u0 + k << " v " << v[k];
        }
      }
      ++compared;
    }
  }
  // Both outcomes were exercised.
  EXPECT_GT(compared, 4000);
  EXPECT_GT(refused, 500);
  EXPECT_GT(blocks, 500);
}

// build_profile's points are lookup()'s, bit for bit, with the stripe's
// row, peak and width beside them, in column order: random stripes on an
// ROI that does not start at column 0, mostly valid (blocks of four
// columns that all have a point, the path with AVX2 where the CPU has it)
// with empty columns among them, through a table that covers the whole
// image and one that leaves out both ends of the ROI (columns skipped).
TEST(Triangulation, BuildProfilePointsEqualLookupBitForBit) {
  const SensorModel model = test::default_sensor();
  const Roi roi{41, 0, 420, model.image.height};
  const TriangulationTable whole(model, Roi{0, 0, model.image.width, model.image.height});
  const TriangulationTable part(model, Roi{60, 0, 380, model.image.height});
  std::mt19937 rng(21);  // fixed seed
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  StripeColumns stripe(roi.width);
  Profile profile(roi.width);
  int points = 0, skipped = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const TriangulationTable& table = trial % 2 ? part : whole;
    const double empty = trial % 4 < 2 ? 0.02 : 0.3;  // nearly all blocks full, or many not
    stripe.roi = roi;
    stripe.count = roi.width;
    stripe.valid_count = 0;
    stripe.cut_count = 0;
    for (int c = 0; c < roi.width; ++c) {
      const auto i = static_cast<std::size_t>(c);
      stripe.row_px[i] = static_cast<float>(-0.5 + unit(rng) * model.image.height);
      stripe.peak[i] = static_cast<float>(50.0 + 200.0 * unit(rng));
      stripe.width_px[i] = static_cast<float>(2.0 + 4.0 * unit(rng));
      stripe.valid[i] = unit(rng) < empty ? 0 : 1;
      stripe.cut[i] = 0;
      stripe.valid_count += stripe.valid[i];
    }
    const int n = build_profile(stripe, table, profile);
    int k = 0;
    for (int c = 0; c < roi.width; ++c) {
      const auto i = static_cast<std::size_t>(c);
      if (!stripe.valid[i]) continue;
      Eigen::Vector3d p;
      if (!table.lookup(roi.x + c, stripe.row_px[i], &p)) {
        ++skipped;
        continue;
      }
      ASSERT_LT(k, n) << "trial " << trial;
      const auto s = static_cast<std::size_t>(k++);
      const double got[3] = {profile.x_mm[s], profile.y_mm[s], profile.z_mm[s]};
      ASSERT_EQ(std::memcmp(p.data(), got, sizeof got), 0) << "trial " << trial << " column " << c;
      ASSERT_EQ(profile.column[s], static_cast<float>(roi.x + c));
      ASSERT_EQ(profile.row_px[s], stripe.row_px[i]);
      ASSERT_EQ(profile.peak[s], stripe.peak[i]);
      ASSERT_EQ(profile.width_px[s], stripe.width_px[i]);
      ++points;
    }
    ASSERT_EQ(k, n) << "trial " << trial;
  }
  EXPECT_GT(points, 10000);
  EXPECT_GT(skipped, 500);  // the part table's columns outside it
}

// build_profile's ROI-cut marks (Profile::roi_cut) against their
// definition, point by point: a cut column within kCutReach columns before
// (after) a point whose row lies within kCutRowsPerColumn per column of the
// point's sets kCutBefore (kCutAfter). Random stripes on an ROI that does
// not start at column 0: columns valid, cut or empty, rows near their
// neighbours' or far from them; a stripe without a cut column as well.
TEST(Triangulation, BuildProfileMarksTheRoiCutNeighboursByTheirDefinition) {
  const SensorModel model = test::default_sensor();
  const Roi roi{40, 0, 400, model.image.height};
  const TriangulationTable table(model, Roi{0, 0, model.image.width, model.image.height});
  std::mt19937 rng(20);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  StripeColumns stripe(roi.width);
  Profile profile(roi.width);
  int before = 0, after = 0, both = 0, points = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const bool no_cut = trial % 8 == 7;
    stripe.roi = roi;
    stripe.count = roi.width;
    stripe.valid_count = 0;
    stripe.cut_count = 0;
    float row = 100.0f;
    for (int c = 0; c < roi.width; ++c) {
      const double r = unit(rng);
      // Rows drift by up to 4 rows a column, and now and then jump.
      row +=
          static_cast<float>(unit(rng) < 0.05 ? 60.0 * (unit(rng) - 0.5) : 8.0 * (unit(rng) - 0.5));
      row = std::clamp(row, 10.0f, static_cast<float>(roi.height - 10));
      const auto i = static_cast<std::size_t>(c);
      stripe.row_px[i] = row;
      stripe.peak[i] = 100.0f;
      stripe.width_px[i] = 3.0f;
      stripe.valid[i] = r < 0.75 ? 1 : 0;
      stripe.cut[i] = !no_cut && r >= 0.75 && r < 0.9 ? 1 : 0;
      stripe.valid_count += stripe.valid[i];
      stripe.cut_count += stripe.cut[i];
    }
    const int n = build_profile(stripe, table, profile);
    ASSERT_EQ(n, stripe.valid_count);
    for (int k = 0; k < n; ++k) {
      const int i = static_cast<int>(profile.column[static_cast<std::size_t>(k)]) - roi.x;
      const float v = stripe.row_px[static_cast<std::size_t>(i)];
      std::uint8_t want = 0;
      for (int d = 1; d <= Profile::kCutReach; ++d) {
        const float reach = Profile::kCutRowsPerColumn * static_cast<float>(d);
        const auto near = [&](int j) {
          return j >= 0 && j < stripe.count && stripe.cut[static_cast<std::size_t>(j)] &&
                 std::abs(stripe.row_px[static_cast<std::size_t>(j)] - v) <= reach;
        };
        if (near(i - d)) want |= Profile::kCutBefore;
        if (near(i + d)) want |= Profile::kCutAfter;
      }
      ASSERT_EQ(profile.roi_cut[static_cast<std::size_t>(k)], want)
          << "trial " << trial << " point " << k << " column " << i;
      before += (want & Profile::kCutBefore) != 0;
      after += (want & Profile::kCutAfter) != 0;
      both += want == (Profile::kCutBefore | Profile::kCutAfter);
      ++points;
    }
  }
  // Every outcome was exercised.
  EXPECT_GT(points, 10000);
  EXPECT_GT(before, 300);
  EXPECT_GT(after, 300);
  EXPECT_GT(both, 20);
}

#if SEAMTRACK_TRIANGULATION_AVX2
// The eight-column prepare (build_profile's with AVX2) gives two
// four-column prepares' lanes bit for bit (weights, nodes, ok), and its ok
// bits are theirs: rows inside, near and beyond the region's edges,
// columns straddling its sides, non-finite rows.
TEST(Triangulation, EightColumnPrepareEqualsTwoFourColumnOnes) {
  if (!cpu_has_avx2()) GTEST_SKIP() << "no AVX2";
  const SensorModel model = test::default_sensor();
  const Roi region{100, 50, 64, 32};
  const TriangulationTable table(model, region);
  std::mt19937 rng(20);  // fixed seed
  std::uniform_real_distribution<float> inside(region.y - 0.5f, region.y + region.height - 0.5f);
  std::uniform_real_distribution<float> around(region.y - 3.0f, region.y + region.height + 3.0f);
  int all_in = 0, some_out = 0;
  for (int round = 0; round < 2000; ++round) {
    const int u0 = region.x - 8 + static_cast<int>(rng() % (region.width + 8));
    float v[8];
    for (float& r : v) r = round % 3 == 0 ? around(rng) : inside(rng);
    if (round % 50 == 0) v[round / 50 % 8] = std::numeric_limits<float>::quiet_NaN();
    if (round % 70 == 0) v[0] = region.y - 0.5f;                  // the first row's edge
    if (round % 90 == 0) v[7] = region.y + region.height - 0.5f;  // the last row's edge
    TriangulationTable::Lanes4 lo, hi, lo4, hi4;
    const int ok = prepare8_avx2_of(table, u0, v, lo, hi);
    table.prepare4(u0, v, lo4);
    table.prepare4(u0 + 4, v + 4, hi4);
    ASSERT_EQ(std::memcmp(&lo, &lo4, sizeof lo), 0) << "u0 " << u0;
    ASSERT_EQ(std::memcmp(&hi, &hi4, sizeof hi), 0) << "u0 " << u0;
    int bits = 0;
    for (int k = 0; k < 4; ++k)
      bits |= (lo4.ok[k] != 0 ? 1 : 0) << k | (hi4.ok[k] != 0 ? 1 : 0) << (k + 4);
    ASSERT_EQ(ok, bits) << "u0 " << u0;
    ++(ok == 0xFF ? all_in : some_out);
  }
  EXPECT_GT(all_in, 300);
  EXPECT_GT(some_out, 300);
}
#endif

}  // namespace
}  // namespace seamtrack::vision
