// Segmentation at holes and steps smaller than the split tolerance: a
// narrow butt gap with a small mismatch stays two plates, one noisy plate
// with speckle holes stays one line.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <random>

#include "seamtrack/vision/profile.hpp"
#include "seamtrack/vision/seam_features.hpp"
#include "synthetic.hpp"

namespace seamtrack::vision {
namespace {

constexpr double kPitchMm = 0.025;    // one column, y
constexpr double kStepMm = 0.04;      // below split_tol_mm (0.06) and merge_max_mm (0.08)
constexpr double kNoiseMm = 0.010;    // the noisy set's plate scatter
constexpr double kEdgeTolMm = 0.02;   // a plate edge within one column
constexpr double kStepTolMm = 0.005;  // mismatch from two exact plates

// z(y) sampled every column for y in [-6, 6); nullopt leaves a hole.
Profile sample(double (*z)(double), bool (*hole)(double), double noise, unsigned seed) {
  std::vector<Eigen::Vector2d> pts;
  std::vector<float> cols;
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i < 480; ++i) {
    const double y = -6.0 + i * kPitchMm;
    if (hole(y)) continue;
    pts.emplace_back(y, z(y) + noise * n(rng));
    cols.push_back(static_cast<float>(i + 16));
  }
  return test::make_profile(pts, cols);
}

// Two missing columns (y = -0.025, 0): a gap of about 0.05 mm between the
// plates' last and first samples at -0.05 and 0.025. Three missing columns
// start a new chain (SegmentParams::max_gap_columns 2: a 0.1 mm butt gap is
// 3.9 columns, of which a pixel-integrating camera may see 2 or 3 entirely
// dark beside two dimmed partial columns).
bool gap_at_zero(double y) {
  return y > -0.03 && y < 0.01;
}
constexpr double kGapMidMm = -0.0125;  // the middle of the two plates' edges
double stepped(double y) {
  return y < 0.0 ? 0.0 : kStepMm;
}
double flat(double) {
  return 0.0;
}

TEST(Segmentation, HoleWithASmallStepSplitsIntoTwoPlates) {
  const Profile pr = sample(stepped, gap_at_zero, 0.0, 1);
  Segmenter seg(SegmentParams{}, 512);
  SegmentList sl;
  ASSERT_EQ(seg.segment(pr, sl), 2);
  EXPECT_NEAR(sl.seg[0].end.x(), -0.05, kEdgeTolMm);
  EXPECT_NEAR(sl.seg[1].start.x(), 0.025, kEdgeTolMm);
  SeamParams p;
  p.joint = JointType::kButt;
  const SeamMeasurement m = measure_seam(pr, sl, LaserPlane{}, p);
  ASSERT_EQ(m.status, SeamStatus::kOk);
  EXPECT_NEAR(m.p_S.y(), kGapMidMm, kEdgeTolMm);
  EXPECT_NEAR(std::abs(m.mismatch_mm), kStepMm, kStepTolMm);
}

bool no_hole(double) {
  return false;
}
double bowed(double y) {
  return kStepMm * (1.0 - (y / 6.0) * (y / 6.0));
}  // 0.04 mm bow

TEST(Segmentation, AStepWithoutAHoleSplitsABowDoesNot) {
  Segmenter seg(SegmentParams{}, 512);
  SegmentList sl;
  // A zero-gap butt with a mismatch below split_tol_mm: two plates.
  ASSERT_EQ(seg.segment(sample(stepped, no_hole, 0.0, 1), sl), 2);
  EXPECT_NEAR(sl.seg[0].end.x(), -0.025, kEdgeTolMm);
  // A plate bowed as much: its halves meet, one line (q_fit sees the bow).
  EXPECT_EQ(seg.segment(sample(bowed, no_hole, 0.0, 1), sl), 1);
}

TEST(Segmentation, SpeckleHolesInOneNoisyPlateDoNotSplitIt) {
  for (unsigned seed = 1; seed <= 20; ++seed) {
    const Profile pr = sample(flat, gap_at_zero, kNoiseMm, seed);  // hole: 2 columns
    Segmenter seg(SegmentParams{}, 512);
    SegmentList sl;
    EXPECT_EQ(seg.segment(pr, sl), 1) << "seed " << seed;
  }
}

TEST(Segmentation, MergeNeedsOneLineToFitAboutAsWellAsTheTwoPieces) {
  // The same step with no hole: the chord test alone keeps it one line (the
  // step is below split_tol_mm), the merge test cannot see it; with the
  // ratio check off (a huge floor) the hole split is off too.
  SegmentParams loose;
  loose.merge_rms_floor_mm = 1.0;
  const Profile pr = sample(stepped, gap_at_zero, 0.0, 1);
  Segmenter seg(loose, 512);
  SegmentList sl;
  EXPECT_EQ(seg.segment(pr, sl), 1);
}

// A steep face (a V-groove wall at 45 deg) whose last two points are a
// third as bright as the face: the next surface (a root gap's wall lit at
// grazing incidence, measured onto the face's line by a method whose width
// stays narrow there). They leave the face; a plate's dim end does not.
TEST(Segmentation, ASteepFacesFarDimmerEndPointsLeaveIt) {
  constexpr float kFacePeak = 150.0f, kWallPeak = 50.0f, kWidthPx = 3.7f;
  constexpr int kPoints = 80;
  for (const double slope : {1.0, 0.0}) {  // face at 45 deg, plate
    std::vector<Eigen::Vector2d> pts;
    std::vector<float> cols;
    for (int i = 0; i < kPoints; ++i) {
      pts.emplace_back(i * kPitchMm, slope * i * kPitchMm);
      cols.push_back(static_cast<float>(i + 100));
    }
    Profile pr = test::make_profile(pts, cols);
    for (int i = 0; i < kPoints; ++i) {
      pr.peak[static_cast<std::size_t>(i)] = i >= kPoints - 2 ? kWallPeak : kFacePeak;
      pr.width_px[static_cast<std::size_t>(i)] = kWidthPx;
    }
    Segmenter seg(SegmentParams{}, 512);
    SegmentList sl;
    ASSERT_EQ(seg.segment(pr, sl), 1);
    const int expected_last = slope > 0.0 ? kPoints - 3 : kPoints - 1;
    const int last = sl.seg[0].last;
    int inlier_last = last;
    while (inlier_last > 0 && !seg.inlier_mask()[inlier_last]) --inlier_last;
    EXPECT_EQ(inlier_last, expected_last) << "slope " << slope;
  }
}

// The segmenter fits its lines from running sums of the points' moments
// (one pass over the profile, then O(1) a line); its lines must be the
// direct total-least-squares fits of their inlier points: on V-grooves and
// stepped butt joints with noise, holes and spatter, far from S's origin
// (where running sums of squares lose digits first).
constexpr double kRunningFitTolMm = 1e-9;  // the pipeline's promise for results computed two ways
constexpr double kRunningFitTolRad = 1e-9;

// Random V-grooves (even scenes) and butt joints with a gap (odd), at
// random places, with speckle holes and spatter, from a fixed seed.
struct RandomScenes {
  explicit RandomScenes(unsigned seed) : rng(seed) {}
  Profile next(int scene);
  std::mt19937 rng;
  std::normal_distribution<double> noise{0.0, 1.0};
  std::uniform_real_distribution<double> uni{0.0, 1.0};
};
Profile RandomScenes::next(int scene) {
  const bool groove = scene % 2 == 0;
  const double y0 = 8.0 * (uni(rng) - 0.5), z0 = 60.0 + 40.0 * uni(rng);  // mm
  const double sigma = scene % 4 < 2 ? 0.002 : 0.010;
  std::vector<Eigen::Vector2d> pts;
  std::vector<float> cols;
  for (int i = 0; i < 480; ++i) {
    const double y = -6.0 + i * kPitchMm;
    if (uni(rng) < 0.03) continue;                                    // speckle holes
    if (!groove && y > 0.0 && y < 0.1 + 0.3 * (scene % 3)) continue;  // the butt gap
    double z = groove ? std::max(0.0, 1.5 - std::abs(y)) : (y < 0.0 ? 0.0 : 0.2);
    if (uni(rng) < 0.01) z += 0.5;  // spatter
    pts.emplace_back(y0 + y, z0 + z + sigma * noise(rng));
    cols.push_back(static_cast<float>(i + 16));
  }
  return test::make_profile(pts, cols);
}

// The segmenter's AVX2 paths (running sums, chain cuts, the chord split,
// the step split's search) against its SSE2 ones: the same segments and
// inlier mask, to the last bit, on random scenes.
TEST(Segmentation, Avx2PathsGiveTheSameBits) {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "no AVX2 on this CPU";
#else
  GTEST_SKIP() << "the AVX2 loop is built for x86-64 only";
#endif
  RandomScenes scenes(11);  // fixed seed
  SegmentParams sse;
  sse.use_avx2 = false;
  Segmenter wide(SegmentParams{}, 512), narrow(sse, 512);
  int lines = 0;
  for (int scene = 0; scene < 40; ++scene) {
    const Profile pr = scenes.next(scene);
    SegmentList a, b;
    ASSERT_EQ(wide.segment(pr, a), narrow.segment(pr, b)) << "scene " << scene;
    for (int k = 0; k < a.count; ++k) {
      const Segment& s = a.seg[static_cast<std::size_t>(k)];
      const Segment& t = b.seg[static_cast<std::size_t>(k)];
      ASSERT_EQ(s.first, t.first);
      ASSERT_EQ(s.last, t.last);
      ASSERT_EQ(s.chain, t.chain);
      const double u[] = {s.centroid.x(), s.centroid.y(), s.dir.x(),   s.dir.y(), s.rms_mm,
                          s.max_dev_mm,   s.start.x(),    s.start.y(), s.end.x(), s.end.y()};
      const double v[] = {t.centroid.x(), t.centroid.y(), t.dir.x(),   t.dir.y(), t.rms_mm,
                          t.max_dev_mm,   t.start.x(),    t.start.y(), t.end.x(), t.end.y()};
      EXPECT_EQ(std::memcmp(u, v, sizeof u), 0) << "scene " << scene << " segment " << k;
      ++lines;
    }
    EXPECT_EQ(
        std::memcmp(wide.inlier_mask(), narrow.inlier_mask(), static_cast<std::size_t>(pr.count)),
        0);
  }
  EXPECT_GT(lines, 100);  // the scenes gave many lines to compare
}

// The step split's AVX2 search over a line that holds outliers (a spatter
// point on each plate, dropped as a one-point chain and merged across):
// the same split as the SSE2 path's, to the last bit, on noisy small steps;
// also without the boundary refinement (which would move a split point
// found one point off back to the best one).
class Avx2StepSplit : public ::testing::TestWithParam<int> {};
TEST_P(Avx2StepSplit, AcrossOutliersGivesTheSameBits) {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "no AVX2 on this CPU";
#else
  GTEST_SKIP() << "the AVX2 loop is built for x86-64 only";
#endif
  constexpr double kSpatterMm = 0.5;  // beyond max_jump_mm: a chain of its own
  SegmentParams avx;
  avx.refine_iterations = GetParam();
  SegmentParams sse = avx;
  sse.use_avx2 = false;
  Segmenter wide(avx, 512), narrow(sse, 512);
  std::mt19937 rng(5);  // fixed seed
  std::normal_distribution<double> n(0.0, 1.0);
  int splits = 0;
  for (int scene = 0; scene < 40; ++scene) {
    std::vector<Eigen::Vector2d> pts;
    std::vector<float> cols;
    const int spatter_a = 40 + scene, spatter_b = 300 + 3 * scene;
    for (int i = 0; i < 480; ++i) {
      const double y = -6.0 + i * kPitchMm;
      double z = stepped(y) + 0.002 * n(rng);
      if (i == spatter_a || i == spatter_b) z += kSpatterMm;
      pts.emplace_back(y, z);
      cols.push_back(static_cast<float>(i + 16));
    }
    const Profile pr = test::make_profile(pts, cols);
    SegmentList a, b;
    ASSERT_EQ(wide.segment(pr, a), narrow.segment(pr, b)) << "scene " << scene;
    for (int k = 0; k < a.count; ++k) {
      const Segment& s = a.seg[static_cast<std::size_t>(k)];
      const Segment& t = b.seg[static_cast<std::size_t>(k)];
      ASSERT_EQ(s.first, t.first) << "scene " << scene;
      ASSERT_EQ(s.last, t.last) << "scene " << scene;
      const double u[] = {s.centroid.x(), s.centroid.y(), s.dir.x(), s.dir.y(), s.rms_mm};
      const double v[] = {t.centroid.x(), t.centroid.y(), t.dir.x(), t.dir.y(), t.rms_mm};
      EXPECT_EQ(std::memcmp(u, v, sizeof u), 0) << "scene " << scene << " segment " << k;
    }
    splits += a.count == 2 ? 1 : 0;
  }
  EXPECT_GT(splits, 30);  // the step split found the step in most scenes
}
INSTANTIATE_TEST_SUITE_P(RefineIterations, Avx2StepSplit, ::testing::Values(2, 0));

TEST(Segmentation, LinesAreTheDirectFitsOfTheirInliers) {
  RandomScenes scenes(7);  // fixed seed
  int lines = 0;
  for (int scene = 0; scene < 40; ++scene) {
    const Profile pr = scenes.next(scene);
    Segmenter seg(SegmentParams{}, 512);
    SegmentList sl;
    ASSERT_GT(seg.segment(pr, sl), 0);
    const std::uint8_t* mask = seg.inlier_mask();
    for (int k = 0; k < sl.count; ++k) {
      const Segment& s = sl.seg[static_cast<std::size_t>(k)];
      const TlsFit f = tls_fit(pr, [&](auto&& visit) {
        for (int i = s.first; i <= s.last; ++i)
          if (mask[i]) visit(i);
      });
      ASSERT_GT(f.n, 0);
      EXPECT_LT((s.centroid - f.centroid).norm(), kRunningFitTolMm) << "scene " << scene;
      EXPECT_LT(std::abs(s.dir.x() * f.dir.y() - s.dir.y() * f.dir.x()), kRunningFitTolRad)
          << "scene " << scene;
      EXPECT_NEAR(s.rms_mm, f.rms_mm, kRunningFitTolMm) << "scene " << scene;
      double max_dev = 0.0;
      for (int i = s.first; i <= s.last; ++i)
        if (mask[i]) max_dev = std::max(max_dev, std::abs(s.distance(pr.yz(i))));
      EXPECT_NEAR(s.max_dev_mm, max_dev, kRunningFitTolMm) << "scene " << scene;
      ++lines;
    }
  }
  EXPECT_GT(lines, 100);  // the scenes gave many lines to compare
}

// A line's largest deviation is the largest distance (Segment::distance)
// of its inliers to the last bit, on lines whose range holds outliers
// (spatter dropped and merged across; the pass goes run of inliers by run)
// as on lines that hold none, with and without AVX2.
TEST(Segmentation, MaxDeviationIsExactlyTheInliersLargestDistance) {
  SegmentParams sse;
  sse.use_avx2 = false;
  for (const SegmentParams& params : {SegmentParams{}, sse}) {
    RandomScenes scenes(13);  // fixed seed
    Segmenter seg(params, 512);
    int with_outliers = 0;
    for (int scene = 0; scene < 40; ++scene) {
      const Profile pr = scenes.next(scene);
      SegmentList sl;
      ASSERT_GT(seg.segment(pr, sl), 0);
      const std::uint8_t* mask = seg.inlier_mask();
      for (int k = 0; k < sl.count; ++k) {
        const Segment& s = sl.seg[static_cast<std::size_t>(k)];
        double max_dev = 0.0;
        int out = 0;
        for (int i = s.first; i <= s.last; ++i) {
          if (mask[i])
            max_dev = std::max(max_dev, std::abs(s.distance(pr.yz(i))));
          else
            ++out;
        }
        EXPECT_EQ(s.max_dev_mm, max_dev) << "scene " << scene << " segment " << k;
        with_outliers += out > 0 ? 1 : 0;
      }
    }
    EXPECT_GT(with_outliers, 20);  // many lines held outliers in their range
  }
}

// The V-groove jump limits (SegmentParams::steep_jump_mm, steep_course_px;
// the pipeline's values for the default sensor: 0.30 mm, 0.51 mm, 1.5 rows
// per column). A shallow face (under 1 row per column in the image) ends
// at the root gap's lit wall, which goes down 0.36 mm (9 rows) below the
// face's end across a lost column: a step beyond max_jump_mm from a chain
// running flatter than steep_course_px starts a new chain (the wall's
// points are no part of the face's chain). A steep face at 8 rows per
// column steps 0.38 mm a column along its own course: one chain, one line.
TEST(Segmentation, AStepBeyondTheJumpLimitFollowsOnlyASteepChain) {
  constexpr double kFaceRowsPerColumn = 0.7, kFaceMmPerColumn = 0.03;
  constexpr double kWallDropMm = 0.36, kWallRows = 9.0;  // across one lost column
  constexpr double kWallMmPerColumn = 0.2, kWallRowsPerColumn = 5.0;
  constexpr double kSteepMmPerColumn = 0.38, kSteepRowsPerColumn = 8.0;
  constexpr int kFace = 40, kWall = 8, kSteep = 20;
  std::vector<Eigen::Vector2d> pts;
  std::vector<float> cols, rows;
  for (int k = 0; k < kFace; ++k) {
    pts.emplace_back(k * kPitchMm, k * kFaceMmPerColumn);
    cols.push_back(static_cast<float>(100 + k));
    rows.push_back(static_cast<float>(100.0 + k * kFaceRowsPerColumn));
  }
  const Eigen::Vector2d face_end = pts.back();
  const float face_end_row = rows.back();
  for (int k = 0; k < kWall; ++k) {  // column 100 + kFace lost
    pts.emplace_back(face_end.x() + (k + 2) * kPitchMm,
                     face_end.y() + kWallDropMm + k * kWallMmPerColumn);
    cols.push_back(static_cast<float>(100 + kFace + 1 + k));
    rows.push_back(static_cast<float>(face_end_row + kWallRows + k * kWallRowsPerColumn));
  }
  for (int k = 0; k < kSteep; ++k) {  // after a run of empty columns: its own chain
    pts.emplace_back(1.0 + k * kPitchMm, k * kSteepMmPerColumn);
    cols.push_back(static_cast<float>(200 + k));
    rows.push_back(static_cast<float>(50.0 + k * kSteepRowsPerColumn));
  }
  Profile pr = test::make_profile(pts, cols);
  for (std::size_t i = 0; i < rows.size(); ++i) pr.row_px[i] = rows[i];
  SegmentParams p;
  p.max_jump_mm = 0.30;
  p.steep_jump_mm = 0.43;
  p.steep_course_px = 1.5;
  Segmenter seg(p, 128);
  SegmentList sl;
  seg.segment(pr, sl);
  const auto segment_of = [&](int i) {
    for (int s = 0; s < sl.count; ++s)
      if (sl.seg[s].first <= i && i <= sl.seg[s].last) return s;
    return -1;
  };
  const int face = segment_of(kFace / 2), wall = segment_of(kFace + kWall / 2),
            steep = segment_of(kFace + kWall + kSteep / 2);
  ASSERT_GE(face, 0);
  ASSERT_GE(wall, 0);
  ASSERT_GE(steep, 0);
  EXPECT_NE(sl.seg[face].chain, sl.seg[wall].chain);
  EXPECT_EQ(sl.seg[steep].first, kFace + kWall);
  EXPECT_EQ(sl.seg[steep].last, kFace + kWall + kSteep - 1);
}

// A V-groove face running 1.6 rows per column (0.07 mm) whose light, across
// one lost column, steps 0.43 mm on into the root gap's floor (within
// steep_jump_mm, and the face's course is steep in the image) is not the
// face going on: the step per column is 3 times the face's own. With
// steep_step_ratio the face's chain ends at its last point; without it the
// chain runs on through the floor into the other face (VGrooveSteep noisy
// seed 26 frame 30 at max_slope_px 10: the floor's short piece took the
// face's last two points, and the root was read 0.100 mm off, ok).
TEST(Segmentation, AStepFarBeyondTheChainsOwnStepEndsASteepChain) {
  constexpr double kFaceDyMm = 0.025, kFaceDzMm = 0.065, kFaceRowsPerColumn = 1.6;
  constexpr double kFloorDropMm = 0.43, kFloorRows = 10.6;  // across one lost column
  constexpr double kFloorDzMm = -0.03, kFloorRowsPerColumn = -0.7;
  constexpr double kRiseMm = -0.2, kRiseRows = -5.0;  // up to the other face
  constexpr double kOtherDzMm = -0.018, kOtherRowsPerColumn = -0.45;
  constexpr int kFace = 40, kFloor = 4, kOther = 40;
  std::vector<Eigen::Vector2d> pts;
  std::vector<float> cols, rows;
  for (int k = 0; k < kFace; ++k) {
    pts.emplace_back(k * kFaceDyMm, k * kFaceDzMm);
    cols.push_back(static_cast<float>(100 + k));
    rows.push_back(static_cast<float>(100.0 + k * kFaceRowsPerColumn));
  }
  for (int k = 0; k < kFloor; ++k) {  // column 100 + kFace lost
    const Eigen::Vector2d& end = pts[kFace - 1];
    pts.emplace_back(end.x() + (k + 2) * kPitchMm, end.y() + kFloorDropMm + k * kFloorDzMm);
    cols.push_back(static_cast<float>(100 + kFace + 1 + k));
    rows.push_back(static_cast<float>(rows[kFace - 1] + kFloorRows + k * kFloorRowsPerColumn));
  }
  for (int k = 0; k < kOther; ++k) {
    const Eigen::Vector2d floor_end = pts[kFace + kFloor - 1];
    const float floor_row = rows[kFace + kFloor - 1];
    pts.emplace_back(floor_end.x() + (k + 1) * kPitchMm, floor_end.y() + kRiseMm + k * kOtherDzMm);
    cols.push_back(static_cast<float>(100 + kFace + 1 + kFloor + k));
    rows.push_back(static_cast<float>(floor_row + kRiseRows + k * kOtherRowsPerColumn));
  }
  Profile pr = test::make_profile(pts, cols);
  for (std::size_t i = 0; i < rows.size(); ++i) pr.row_px[i] = rows[i];
  SegmentParams p;
  p.max_jump_mm = 0.30;
  p.steep_jump_mm = 0.50;
  p.steep_course_px = 1.5;
  ASSERT_EQ(p.steep_step_ratio, 2.0);  // the default
  Segmenter seg(p, 128);
  SegmentList sl;
  seg.segment(pr, sl);
  const auto segment_of = [&](int i) {
    for (int s = 0; s < sl.count; ++s)
      if (sl.seg[s].first <= i && i <= sl.seg[s].last) return s;
    return -1;
  };
  const int face = segment_of(kFace / 2), other = segment_of(kFace + kFloor + kOther / 2);
  ASSERT_GE(face, 0);
  ASSERT_GE(other, 0);
  EXPECT_NE(sl.seg[face].chain, sl.seg[other].chain);
  EXPECT_EQ(sl.seg[face].last, kFace - 1);
  // (A face stepping beyond max_jump_mm at every column, along its own
  // course, stays one chain: AStepBeyondTheJumpLimitFollowsOnlyASteepChain.)
  p.steep_step_ratio = 0.5;
  EXPECT_NE(p.validate().find("steep_step_ratio"), std::string::npos) << p.validate();
}

TEST(Segmentation, RejectsBadMergeRatioAndFloor) {
  SegmentParams p;
  p.merge_rms_ratio = 0.5;
  EXPECT_NE(p.validate().find("merge_rms_ratio"), std::string::npos);
  p = SegmentParams{};
  p.merge_rms_floor_mm = -1.0;
  EXPECT_NE(p.validate().find("merge_rms_floor_mm"), std::string::npos);
  p = SegmentParams{};
  p.merge_rms_ratio = std::nan("");
  EXPECT_FALSE(p.validate().empty());
}

// ---- a reflection's run in a dark stretch (mark_reflection_runs) ----
// A synthetic 8-bit frame: a stripe (row 80 + 0.2 c, sigma 1.5 px, peak
// 200) whose columns kDropFirst..kDropLast a dropout darkens, and, when
// `twin`, a reflection of it: a line kGhostOffsetPx rows below, a quarter
// as bright and 1.6 times as wide, drawn through the dropout too (a
// reflection is not darkened by its own column's dropout). The profile as
// the extractor gives it: the stripe in the lit columns, in the dropout the
// only light there is (the reflection's, or with `twin` false a dim line
// at the same rows that no second line beside the stripe continues).
constexpr int kDropFirst = 50, kDropLast = 61;
constexpr double kGhostOffsetPx = 12.0;

struct ReflectionFrame {
  cv::Mat image;
  Profile profile;
};

ReflectionFrame reflection_frame(bool twin) {
  constexpr int kCols = 120, kRows = 200;
  constexpr double kSigma = 1.5, kGhostSigma = 2.4, kPeak = 200.0, kGhostPeak = 50.0, kBg = 10.0;
  ReflectionFrame f{cv::Mat(kRows, kCols, CV_8UC1), Profile(kCols)};
  const auto stripe_row = [](int c) { return 80.0 + 0.2 * c; };
  for (int c = 0; c < kCols; ++c) {
    const bool dark = c >= kDropFirst && c <= kDropLast;
    const double r0 = stripe_row(c), rg = r0 + kGhostOffsetPx;
    for (int r = 0; r < kRows; ++r) {
      double v = kBg;
      if (!dark) v += kPeak * std::exp(-0.5 * std::pow((r - r0) / kSigma, 2));
      if (twin || dark) v += kGhostPeak * std::exp(-0.5 * std::pow((r - rg) / kGhostSigma, 2));
      f.image.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(std::lround(std::min(v, 255.0)));
    }
    const auto k = static_cast<std::size_t>(c);
    const double row = dark ? rg : r0;
    f.profile.column[k] = static_cast<float>(c);
    f.profile.row_px[k] = static_cast<float>(row);
    f.profile.peak[k] = static_cast<float>(dark ? kGhostPeak : kPeak);
    f.profile.width_px[k] = static_cast<float>(2.355 * (dark ? kGhostSigma : kSigma));
    f.profile.x_mm[k] = 0.0;
    f.profile.y_mm[k] = 0.025 * c;
    f.profile.z_mm[k] = 0.04 * row;
  }
  f.profile.count = kCols;
  f.profile.detect_peak = 0.1 * 255.0;
  return f;
}

TEST(ReflectionRuns, LightInADropoutThatContinuesASecondLineIsMarked) {
  ReflectionFrame f = reflection_frame(true);
  const Roi roi{0, 0, f.image.cols, f.image.rows};
  EXPECT_EQ(mark_reflection_runs(f.profile, f.image, roi), kDropLast - kDropFirst + 1);
  for (int i = 0; i < f.profile.count; ++i)
    EXPECT_EQ(f.profile.reflection[static_cast<std::size_t>(i)],
              i >= kDropFirst && i <= kDropLast ? 1 : 0)
        << "column " << i;
}

TEST(ReflectionRuns, A16BitFrameMarksTheSameRunAsItsEightBitCopy) {
  // The same frame as 12-bit data (every pixel, peak and the weakest
  // contrast times 16): the 3-row sums scale exactly, and so every test the
  // marks make; the 16-bit path marks what the 8-bit one does.
  ReflectionFrame f = reflection_frame(true);
  cv::Mat wide;
  f.image.convertTo(wide, CV_16UC1, 16.0);
  for (int i = 0; i < f.profile.count; ++i) f.profile.peak[static_cast<std::size_t>(i)] *= 16.0f;
  f.profile.detect_peak *= 16.0;
  const Roi roi{0, 0, wide.cols, wide.rows};
  EXPECT_EQ(mark_reflection_runs(f.profile, wide, roi), kDropLast - kDropFirst + 1);
  for (int i = 0; i < f.profile.count; ++i)
    EXPECT_EQ(f.profile.reflection[static_cast<std::size_t>(i)],
              i >= kDropFirst && i <= kDropLast ? 1 : 0)
        << "column " << i;
  // As a view inside a larger ROI image (its rows 3 and its columns 5 on):
  // the same run, its columns and rows read through the ROI's offset.
  cv::Mat big(wide.rows + 6, wide.cols + 10, CV_16UC1, cv::Scalar(0));
  wide.copyTo(big(cv::Rect(5, 3, wide.cols, wide.rows)));
  const cv::Mat view = big(cv::Rect(5, 3, wide.cols, wide.rows));
  const Roi shifted{40, 30, wide.cols, wide.rows};
  for (int i = 0; i < f.profile.count; ++i) {
    f.profile.column[static_cast<std::size_t>(i)] += 40.0f;
    f.profile.row_px[static_cast<std::size_t>(i)] += 30.0f;
  }
  EXPECT_EQ(mark_reflection_runs(f.profile, view, shifted), kDropLast - kDropFirst + 1);
}

TEST(ReflectionRuns, TheRunsMedianPeakDecidesWhetherItIsDimmerThanTheStripe) {
  // The run's points in the dropout (12 of them) with some peaks above
  // kDimmer (0.7) of the stripe's 200: the twin relation asks the run's
  // median peak (its 7th smallest of 12) to be that dim. Five bright
  // points leave the median dim (marked), six make it bright (kept).
  const int run = kDropLast - kDropFirst + 1;
  for (const int bright : {5, 6}) {
    ReflectionFrame f = reflection_frame(true);
    for (int k = 0; k < bright; ++k)
      f.profile.peak[static_cast<std::size_t>(kDropFirst + 2 * k)] = 150.0f;
    const Roi roi{0, 0, f.image.cols, f.image.rows};
    EXPECT_EQ(mark_reflection_runs(f.profile, f.image, roi), bright < run / 2 ? run : 0)
        << bright << " bright points";
  }
}
TEST(ReflectionRuns, LightInADropoutWithoutASecondLineBesideTheStripeIsKept) {
  ReflectionFrame f = reflection_frame(false);
  const Roi roi{0, 0, f.image.cols, f.image.rows};
  EXPECT_EQ(mark_reflection_runs(f.profile, f.image, roi), 0);
}

TEST(ReflectionRuns, ARunWhoseColumnsAlsoHoldTheStripeIsKept) {
  // The stripe lit in the run's columns too (no dropout): the run is light
  // beside the section, which the rules see.
  ReflectionFrame f = reflection_frame(true);
  for (int c = kDropFirst; c <= kDropLast; ++c)
    for (int r = 0; r < f.image.rows; ++r) {
      const double v = f.image.at<std::uint8_t>(r, c) +
                       200.0 * std::exp(-0.5 * std::pow((r - (80.0 + 0.2 * c)) / 1.5, 2));
      f.image.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(std::lround(std::min(v, 255.0)));
    }
  const Roi roi{0, 0, f.image.cols, f.image.rows};
  EXPECT_EQ(mark_reflection_runs(f.profile, f.image, roi), 0);
}

// ---- a reflection's geometric twin (mark_twin_runs) ----
// A synthetic 8-bit frame of a clipped (saturated) shiny plate: the stripe
// (row 80 + 0.2 c, sigma 1.5 px, peak 600: clipped to 255) and its
// reflection off the other plate, mirrored about column kMirrorColumn and
// kTwinOffsetPx rows below it (rows 80 + 0.2 (2 c0 - c) + offset), as
// bright (clipped too) and 1.6 times as wide, within 60 columns of the
// mirror. Columns kTwinDropFirst..kTwinDropLast a dropout darkens (the
// stripe only: a reflection is not darkened by its own column's dropout).
// The profile as the extractor gives it: the stripe in the lit columns, the
// copy's light in the dropout. `copy_slope` (rows per column) replaces the
// mirrored copy by a line of that slope through the same dropout rows;
// `run_slope`, when given, puts the dropout's light (and the profile's
// points there) on a line of that slope from the copy's row at the
// dropout's first column instead.
constexpr int kTwinDropFirst = 62, kTwinDropLast = 72;
constexpr double kMirrorColumn = 100.0, kTwinOffsetPx = 14.0;

ReflectionFrame twin_frame(bool copy_beside, double copy_slope = -0.2,
                           std::optional<double> run_slope = std::nullopt) {
  constexpr int kCols = 200, kRows = 200;
  constexpr double kSigma = 1.5, kCopySigma = 2.4, kPeak = 600.0, kBg = 10.0;
  ReflectionFrame f{cv::Mat(kRows, kCols, CV_8UC1), Profile(kCols)};
  const auto stripe_row = [](double c) { return 80.0 + 0.2 * c; };
  const double mid = 0.5 * (kTwinDropFirst + kTwinDropLast);
  const double mid_row = stripe_row(2.0 * kMirrorColumn - mid) + kTwinOffsetPx;
  const auto copy_row = [&](double c) { return mid_row + copy_slope * (c - mid); };
  for (int c = 0; c < kCols; ++c) {
    const bool dark = c >= kTwinDropFirst && c <= kTwinDropLast;
    const bool copy = std::abs(c - kMirrorColumn) <= 60.0 && (copy_beside || dark);
    const double r0 = stripe_row(c);
    const double rg = dark && run_slope
                          ? copy_row(kTwinDropFirst) + *run_slope * (c - kTwinDropFirst)
                          : copy_row(c);
    for (int r = 0; r < kRows; ++r) {
      double v = kBg;
      if (!dark) v += kPeak * std::exp(-0.5 * std::pow((r - r0) / kSigma, 2));
      if (copy) v += kPeak * std::exp(-0.5 * std::pow((r - rg) / kCopySigma, 2));
      f.image.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(std::lround(std::min(v, 255.0)));
    }
    const auto k = static_cast<std::size_t>(c);
    const double row = dark ? rg : r0;
    f.profile.column[k] = static_cast<float>(c);
    f.profile.row_px[k] = static_cast<float>(row);
    f.profile.peak[k] = 245.0f;  // clipped: the copy as bright as the stripe
    f.profile.width_px[k] = static_cast<float>(2.355 * (dark ? kCopySigma : kSigma) * 1.5);
    f.profile.x_mm[k] = 0.0;
    f.profile.y_mm[k] = 0.025 * c;
    f.profile.z_mm[k] = 0.04 * row;
  }
  f.profile.count = kCols;
  f.profile.detect_peak = 0.1 * 255.0;
  return f;
}

TEST(TwinRuns, ABrightMirroredCopyInADropoutIsMarked) {
  ReflectionFrame f = twin_frame(true);
  const Roi roi{0, 0, f.image.cols, f.image.rows};
  // As bright as the stripe and clipped: the photometric tests pass it.
  EXPECT_EQ(mark_reflection_runs(f.profile, f.image, roi), 0);
  std::vector<std::uint8_t> marks(static_cast<std::size_t>(f.profile.count), 0);
  EXPECT_EQ(mark_twin_runs(f.profile, f.image, roi, marks.data()),
            kTwinDropLast - kTwinDropFirst + 1);
  for (int i = 0; i < f.profile.count; ++i)
    EXPECT_EQ(marks[static_cast<std::size_t>(i)], i >= kTwinDropFirst && i <= kTwinDropLast ? 1 : 0)
        << "column " << i;
  // Removed, the rest keeps its order.
  EXPECT_EQ(drop_marked_points(f.profile, marks.data()), kTwinDropLast - kTwinDropFirst + 1);
  EXPECT_EQ(f.profile.column[static_cast<std::size_t>(kTwinDropFirst)], kTwinDropLast + 1.0f);
}

TEST(TwinRuns, LightInADropoutWithoutACopyBesideTheStripeIsKept) {
  ReflectionFrame f = twin_frame(false);
  const Roi roi{0, 0, f.image.cols, f.image.rows};
  std::vector<std::uint8_t> marks(static_cast<std::size_t>(f.profile.count), 0);
  EXPECT_EQ(mark_twin_runs(f.profile, f.image, roi, marks.data()), 0);
}

TEST(TwinRuns, ASecondLineThatIsNoCopyOfTheStripeIsKept) {
  // A straight second line beside the stripe running on into the dropout,
  // flat where the stripe climbs 0.2 rows a column: no copy of it, mirrored
  // or translated (spatter's streak, another surface).
  ReflectionFrame f = twin_frame(true, 0.0);
  const Roi roi{0, 0, f.image.cols, f.image.rows};
  std::vector<std::uint8_t> marks(static_cast<std::size_t>(f.profile.count), 0);
  EXPECT_EQ(mark_twin_runs(f.profile, f.image, roi, marks.data()), 0);
  // The same line at the mirrored slope is one.
  ReflectionFrame g = twin_frame(true, -0.2);
  EXPECT_GT(mark_twin_runs(g.profile, g.image, roi, marks.data()), 0);
}

TEST(TwinRuns, TheSectionsLongRunBesideColumnsTheCopyTookIsKept) {
  // No dropout: the stripe lit in every column, the copy only up to the
  // dropout's last column, and there (kTwinDropFirst..kTwinDropLast) the
  // profile holds the copy's light (the extractor took it). The stripe's
  // run after those columns, walked back into them, finds its own line
  // beside the profile's copy: over 11 columns, fewer than its 127 points.
  ReflectionFrame f = twin_frame(true);
  for (int c = 0; c < f.image.cols; ++c) {
    const double r0 = 80.0 + 0.2 * c;
    for (int r = 0; r < f.image.rows; ++r) {
      if (c <= kTwinDropLast && (c < kTwinDropFirst)) break;
      double v = 10.0 + 600.0 * std::exp(-0.5 * std::pow((r - r0) / 1.5, 2));
      if (c <= kTwinDropLast) v += f.image.at<std::uint8_t>(r, c) - 10.0;  // the copy kept
      f.image.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(std::lround(std::min(v, 255.0)));
    }
  }
  const Roi roi{0, 0, f.image.cols, f.image.rows};
  std::vector<std::uint8_t> marks(static_cast<std::size_t>(f.profile.count), 0);
  EXPECT_EQ(mark_twin_runs(f.profile, f.image, roi, marks.data()), 0);
}

TEST(TwinRuns, ARunThatOnlyStartsOnACopysCourseIsKept) {
  // The dropout's light starts at the copy's row but climbs 0.6 rows a
  // column (another surface's, or the section's): the walk from its first
  // point finds the copy beside the stripe, but the run does not continue
  // it at its slope.
  ReflectionFrame f = twin_frame(true, -0.2, 0.6);
  const Roi roi{0, 0, f.image.cols, f.image.rows};
  std::vector<std::uint8_t> marks(static_cast<std::size_t>(f.profile.count), 0);
  EXPECT_EQ(mark_twin_runs(f.profile, f.image, roi, marks.data()), 0);
}

// A twin run whose first kTwinLitColumns columns hold the stripe too (the
// section's light beside its copy, which the extractor passed over): still a
// dark stretch (8 of its 11 columns dark), marked, and those columns read
// again from the stripe (reread_twin_columns).
constexpr int kTwinLitColumns = 3;

ReflectionFrame twin_frame_lit_start() {
  ReflectionFrame f = twin_frame(true);
  for (int c = kTwinDropFirst; c < kTwinDropFirst + kTwinLitColumns; ++c)
    for (int r = 0; r < f.image.rows; ++r) {
      const double v = f.image.at<std::uint8_t>(r, c) +
                       600.0 * std::exp(-0.5 * std::pow((r - (80.0 + 0.2 * c)) / 1.5, 2));
      f.image.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(std::lround(std::min(v, 255.0)));
    }
  return f;
}

// The marks and the points after reread_twin_columns.
struct TwinOutcome {
  int marked = 0, reread = 0;
  std::vector<std::uint8_t> marks;
  Profile profile{1};
};
TwinOutcome twin_outcome(Profile profile, const cv::Mat& image, const Roi& roi) {
  static const SensorModel model = test::default_sensor();
  static const TriangulationTable table(model, Roi{0, 0, model.image.width, model.image.height});
  TwinOutcome o;
  o.marks.assign(static_cast<std::size_t>(profile.count), 0);
  o.marked = mark_twin_runs(profile, image, roi, o.marks.data());
  o.reread = reread_twin_columns(profile, image, roi, table, o.marks.data());
  o.profile = std::move(profile);
  return o;
}

TEST(TwinRuns, ColumnsThatAlsoHoldTheStripeAreReadAgainFromIt) {
  const ReflectionFrame f = twin_frame_lit_start();
  const Roi roi{0, 0, f.image.cols, f.image.rows};
  const TwinOutcome o = twin_outcome(f.profile, f.image, roi);
  EXPECT_EQ(o.marked, kTwinDropLast - kTwinDropFirst + 1);
  EXPECT_EQ(o.reread, kTwinLitColumns);
  for (int i = kTwinDropFirst; i <= kTwinDropLast; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const bool lit = i < kTwinDropFirst + kTwinLitColumns;
    EXPECT_EQ(o.marks[k], lit ? 0 : 1) << "column " << i;
    if (lit) {
      EXPECT_NEAR(o.profile.row_px[k], 80.0 + 0.2 * i, 0.3) << "column " << i;
    }
  }
}

TEST(TwinRuns, SixteenBitROIOffsetEdgeAndTallFramesGiveTheEightBitOutcome) {
  // The 3-row sums are read from blocks of 16 columns where the image fits
  // one and column by column elsewhere: every way gives the same marks and
  // the same points read again (rows, widths; peaks times the scale).
  const ReflectionFrame f = twin_frame_lit_start();
  const Roi roi{0, 0, f.image.cols, f.image.rows};
  const TwinOutcome ref = twin_outcome(f.profile, f.image, roi);
  ASSERT_EQ(ref.reread, kTwinLitColumns);
  const auto same = [&](const TwinOutcome& o, float peak_scale, float row_shift, const char* what) {
    EXPECT_EQ(o.marked, ref.marked) << what;
    EXPECT_EQ(o.reread, ref.reread) << what;
    EXPECT_EQ(o.marks, ref.marks) << what;
    for (int i = 0; i < ref.profile.count; ++i) {
      const auto k = static_cast<std::size_t>(i);
      EXPECT_EQ(o.profile.row_px[k], ref.profile.row_px[k] + row_shift) << what << " " << i;
      EXPECT_EQ(o.profile.width_px[k], ref.profile.width_px[k]) << what << " " << i;
      EXPECT_EQ(o.profile.peak[k], ref.profile.peak[k] * peak_scale) << what << " " << i;
    }
  };
  // 12-bit data (every pixel, peak and the weakest contrast times 16).
  {
    cv::Mat wide;
    f.image.convertTo(wide, CV_16UC1, 16.0);
    Profile p = f.profile;
    for (int i = 0; i < p.count; ++i) p.peak[static_cast<std::size_t>(i)] *= 16.0f;
    p.detect_peak *= 16.0;
    same(twin_outcome(p, wide, roi), 16.0f, 0.0f, "16 bit");
  }
  // A view inside a larger image (its rows 3 and its columns 5 on), the ROI
  // at (40, 30) of the frame.
  {
    cv::Mat big(f.image.rows + 6, f.image.cols + 10, CV_8UC1, cv::Scalar(0));
    f.image.copyTo(big(cv::Rect(5, 3, f.image.cols, f.image.rows)));
    const cv::Mat view = big(cv::Rect(5, 3, f.image.cols, f.image.rows));
    Profile p = f.profile;
    for (int i = 0; i < p.count; ++i) {
      p.column[static_cast<std::size_t>(i)] += 40.0f;
      p.row_px[static_cast<std::size_t>(i)] += 30.0f;
    }
    same(twin_outcome(p, view, Roi{40, 30, f.image.cols, f.image.rows}), 1.0f, 30.0f, "offset");
  }
  // The image ending 3 columns after the run (its blocks end at the image's
  // last column: they start 2 columns before the run): the walk back into
  // the lit columns before the run finds the copy as before.
  {
    const int cols = kTwinDropLast + 4;
    const cv::Mat cut = f.image(cv::Rect(0, 0, cols, f.image.rows));
    Profile p = f.profile;
    p.count = cols;
    const TwinOutcome o = twin_outcome(p, cut, Roi{0, 0, cols, f.image.rows});
    EXPECT_EQ(o.marked, ref.marked);
    EXPECT_EQ(o.reread, ref.reread);
    for (int i = 0; i < cols; ++i) {
      const auto k = static_cast<std::size_t>(i);
      EXPECT_EQ(o.marks[k], ref.marks[k]) << "edge " << i;
      EXPECT_EQ(o.profile.row_px[k], ref.profile.row_px[k]) << "edge " << i;
    }
  }
  // Taller than a block holds (600 rows: the background's rows below): the
  // columns read one by one.
  {
    cv::Mat tall(600, f.image.cols, CV_8UC1, cv::Scalar(10));
    f.image.copyTo(tall(cv::Rect(0, 0, f.image.cols, f.image.rows)));
    same(twin_outcome(f.profile, tall, Roi{0, 0, f.image.cols, 600}), 1.0f, 0.0f, "tall");
  }
}

}  // namespace
}  // namespace seamtrack::vision
