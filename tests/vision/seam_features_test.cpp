// Segmentation and per-joint seam features on exact profiles built from
// analytic geometry (no image involved).
#include "seamtrack/vision/seam_features.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "synthetic.hpp"

namespace seamtrack::vision {
namespace {

constexpr double kExactTolMm = 0.002;  // seam point from exact points (edge sampling included)
constexpr double kExactAlphaTolRad = 1e-3;
constexpr double kNoisyTolMm = 0.010;
constexpr double kPitchMm = 0.025;  // profile point spacing in y (one column)

struct Built {
  Profile profile;
  SegmentList segments;
};

// Samples z(y) every kPitchMm for y in [-6, 6]; nullopt leaves a hole.
Built build(const std::function<std::optional<double>(double)>& z, double noise = 0.0,
            unsigned seed = 1, double y0 = -6.0) {
  std::vector<Eigen::Vector2d> pts;
  std::vector<float> cols;
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise > 0.0 ? noise : 1.0);
  for (int i = 0; i < 480; ++i) {
    const double y = y0 + i * kPitchMm;
    const auto zz = z(y);
    if (!zz) continue;
    pts.emplace_back(y, *zz + (noise > 0.0 ? n(rng) : 0.0));
    cols.push_back(static_cast<float>(i + 16));
  }
  Built b{test::make_profile(pts, cols), {}};
  Segmenter seg(SegmentParams{}, 512);
  seg.segment(b.profile, b.segments);
  return b;
}

SeamMeasurement measure(const Built& b, JointType joint) {
  SeamParams p;
  p.joint = joint;
  return measure_seam(b.profile, b.segments, LaserPlane{}, p);
}

TEST(Segmentation, SplitsAVIntoItsLinesAndDropsOutliers) {
  auto v = [](double y) -> std::optional<double> {
    return std::abs(y) < 2.0 ? 2.0 - std::abs(y) : 0.0;
  };
  Built b = build(v);
  ASSERT_EQ(b.segments.count, 4);
  EXPECT_NEAR(b.segments.seg[1].dir.y() / b.segments.seg[1].dir.x(), 1.0, 1e-9);
  EXPECT_LT(b.segments.seg[0].rms_mm, 1e-9);
  // Spikes (spatter that got through extraction) do not break a line.
  auto spiky = [](double y) -> std::optional<double> {
    const int i = static_cast<int>(std::lround((y + 6.0) / kPitchMm));
    return (i % 97 == 50) ? std::optional<double>(-0.4) : std::optional<double>(0.0);
  };
  Built s = build(spiky);
  ASSERT_EQ(s.segments.count, 1);
  EXPECT_EQ(s.segments.seg[0].points(), 480);
  EXPECT_LT(s.segments.seg[0].rms_mm, 1e-9) << "the spikes are dropped from the fit";
  EXPECT_LT(std::abs(s.segments.seg[0].centroid.y()), 1e-9);
}

// A plate whose last points bend away within the split tolerance (the
// first points of a steep face merged into the plate): they leave the
// plate's line, so its end is the true edge.
TEST(Segmentation, SegmentEndsLeaveBentPoints) {
  constexpr double kEdgeY = 0.0;      // the plate ends here
  constexpr double kBendSlope = 0.5;  // the face's first points: 12.5 um per column
  auto bent = [&](double y) -> std::optional<double> {
    if (y <= kEdgeY) return 0.0;
    if (y <= kEdgeY + 2.5 * kPitchMm) return kBendSlope * (y - kEdgeY);  // 2 points, < 0.06 mm
    if (y < 1.0) return std::nullopt;                                    // the gap
    return 0.5;                                                          // the other plate
  };
  Built b = build(bent);
  ASSERT_GE(b.segments.count, 2);
  const Segment& plate = b.segments.seg[0];
  EXPECT_LT(plate.rms_mm, 1e-6) << "the bent points are not in the plate's fit";
  EXPECT_NEAR(plate.end.x(), kEdgeY, 1e-9);
}

TEST(SeamFeatures, ButtWithGapAndMismatch) {
  const double gap = 0.30, mis = 0.12;
  // Edges at the sample points so the exact answer is representable.
  auto z = [&](double y) -> std::optional<double> {
    if (y < -gap / 2 - 1e-9) return -mis / 2;
    if (y > gap / 2 + 1e-9) return mis / 2;
    return std::nullopt;
  };
  const SeamMeasurement m = measure(build(z, 0.0, 1, -6.0 + 0.0125), JointType::kButt);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  EXPECT_NEAR(m.p_S.y(), 0.0, kPitchMm / 2 + kExactTolMm);
  EXPECT_NEAR(m.p_S.z(), 0.0, kExactTolMm);
  EXPECT_NEAR(m.gap_mm, gap, kPitchMm + kExactTolMm);
  EXPECT_NEAR(m.mismatch_mm, mis, kExactTolMm);
  EXPECT_NEAR(m.alpha_rad, 0.0, kExactAlphaTolRad);
  EXPECT_GT(m.quality, 0.9);
}

TEST(SeamFeatures, TiltedLapGivesTheInnerCorner) {
  const double step = 1.0, tilt = 5.0 * M_PI / 180.0;
  // W: lower plate z=0, upper plate on -y with top at z=-step; rotate by tilt about x.
  const double c = std::cos(tilt), s = std::sin(tilt);
  auto z = [&](double y) -> std::optional<double> {
    // Invert the rotation numerically: the section line of each plate.
    // Lower plate: points (t c, t s); upper: (t c + step s, t s - step c).
    const double t_lower = y / c;
    const double t_upper = (y - step * s) / c;
    if (t_upper < 0.0) return t_upper * s - step * c;
    return t_lower * s;
  };
  Built b = build(z);
  const SeamMeasurement m = measure(b, JointType::kLap);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  // Corner at W (0,0) -> S (0, 0); the edge is known to one sample pitch.
  EXPECT_NEAR(m.p_S.y(), 0.0, kPitchMm);
  EXPECT_NEAR(m.p_S.z(), 0.0, kPitchMm * std::tan(tilt) + kExactTolMm);
  EXPECT_NEAR(m.mismatch_mm, step, kExactTolMm);
  EXPECT_NEAR(m.alpha_rad, tilt, kExactAlphaTolRad)
      << "n = (sin, -cos) of the plate turned by +tilt about x_S";
}

TEST(SeamFeatures, FilletCornerIsTheFaceIntersection) {
  // Faces at +-45 deg meeting at (0.3, 0.5), opening towards the sensor.
  auto z = [](double y) -> std::optional<double> { return 0.5 - std::abs(y - 0.3); };
  const SeamMeasurement m = measure(build(z), JointType::kFillet);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  EXPECT_NEAR(m.p_S.y(), 0.3, kExactTolMm);
  EXPECT_NEAR(m.p_S.z(), 0.5, kExactTolMm);
  EXPECT_NEAR(m.alpha_rad, 0.0, kExactAlphaTolRad);
}

TEST(SeamFeatures, VGrooveRootWidthAndRootGap) {
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0;
  const double half_top = depth * std::tan(half_open);
  auto v = [&](double y) -> std::optional<double> {
    if (std::abs(y) >= half_top) return 0.0;
    return depth - std::abs(y) / std::tan(half_open);
  };
  const SeamMeasurement m = measure(build(v), JointType::kVGroove);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  EXPECT_NEAR(m.p_S.y(), 0.0, kExactTolMm);
  EXPECT_NEAR(m.p_S.z(), depth, kExactTolMm);
  EXPECT_NEAR(m.width_mm, 2.0 * half_top, kExactTolMm);
  EXPECT_NEAR(m.gap_mm, 0.0, kExactTolMm);
  // With a 0.4 mm root gap the faces stop at z = depth - 0.2 / tan(30 deg)... the root is the gap's
  // middle.
  const double g = 0.4;
  auto vg = [&](double y) -> std::optional<double> {
    if (std::abs(y) < g / 2) return std::nullopt;
    if (std::abs(y) >= half_top + g / 2) return 0.0;
    return depth - (std::abs(y) - g / 2) / std::tan(half_open);
  };
  const SeamMeasurement mg = measure(build(vg, 0.0, 1, -6.0 + 0.0125), JointType::kVGroove);
  ASSERT_EQ(mg.status, SeamStatus::kOk) << mg.quality;
  EXPECT_NEAR(mg.p_S.y(), 0.0, kPitchMm);
  EXPECT_NEAR(mg.p_S.z(), depth, kPitchMm / std::tan(half_open) + kExactTolMm);
  EXPECT_NEAR(mg.gap_mm, g, 2.0 * kPitchMm);
}

TEST(SeamFeatures, NoisyFilletStaysWithinTenMicrometres) {
  auto z = [](double y) -> std::optional<double> { return 0.5 - std::abs(y - 0.3); };
  double s2 = 0.0;
  const int trials = 20;
  for (int k = 0; k < trials; ++k) {
    const SeamMeasurement m = measure(build(z, 0.002, 100 + k), JointType::kFillet);
    ASSERT_EQ(m.status, SeamStatus::kOk);
    s2 += std::pow(m.p_S.y() - 0.3, 2) + std::pow(m.p_S.z() - 0.5, 2);
  }
  EXPECT_LT(std::sqrt(s2 / trials), kNoisyTolMm);
}

TEST(SeamFeatures, FlatPlateHasNoButtSeamAndEmptyProfileNoSeam) {
  auto flat = [](double) -> std::optional<double> { return 0.2; };
  EXPECT_EQ(measure(build(flat), JointType::kButt).status, SeamStatus::kNoSeam);
  EXPECT_EQ(measure(build(flat), JointType::kFillet).status, SeamStatus::kNoSeam);
  EXPECT_EQ(measure(build(flat), JointType::kVGroove).status, SeamStatus::kNoSeam);
  Built empty = build([](double) -> std::optional<double> { return std::nullopt; });
  EXPECT_EQ(measure(empty, JointType::kLap).status, SeamStatus::kNoSeam);
}

}  // namespace
}  // namespace seamtrack::vision

namespace seamtrack::vision {
namespace {

// A dropout (missing columns on one straight plate) looks like a butt gap
// on its own. When the real seam elsewhere is broken up (here: a 0.12 mm
// step that the butt template would take, but with a stretch of clutter
// beside it), the dropout's "joint" must not come out ok: its two lines do
// not explain the profile's other plate (q_coverage).
TEST(SeamQuality, ADropoutGapThatLeavesHalfTheProfileUnexplainedIsNotOk) {
  constexpr double kStepMm = 0.12;  // the real seam's mismatch at y = -1
  auto z = [](double y) -> std::optional<double> {
    if (y > 2.6 && y < 3.0) return std::nullopt;                     // dropout on the +y plate
    if (y > -1.4 && y < -0.6) return 0.6 + 0.3 * std::sin(9.0 * y);  // clutter at the seam
    return y < -1.0 ? 0.0 : kStepMm;
  };
  const Built b = build(z);
  SeamFeatures f;
  SeamParams p;
  p.joint = JointType::kButt;
  const SeamMeasurement m = measure_seam(b.profile, b.segments, LaserPlane{}, p, &f);
  // Whichever joint it took, a result far from the real seam is not ok.
  if (m.status == SeamStatus::kOk) {
    EXPECT_NEAR(m.p_S.y(), -1.0, 0.1);
  } else {
    EXPECT_LT(m.quality, p.quality_threshold);
  }
  // The dropout alone on a clean straight plate is explained by its lines.
  auto plate = [](double y) -> std::optional<double> {
    if (y > 2.6 && y < 3.0) return std::nullopt;
    return 0.0;
  };
  const Built c = build(plate);
  SeamFeatures fc;
  measure_seam(c.profile, c.segments, LaserPlane{}, p, &fc);
  EXPECT_GT(fc.coverage, 0.99);
  EXPECT_LT(f.coverage, p.full_coverage);
}

}  // namespace
}  // namespace seamtrack::vision
