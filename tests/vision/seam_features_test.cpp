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

// z(y) of a V-groove of `depth` whose faces make `half_open` with the
// normal, with a root gap `gap` (no points there) centred on y = 0, between
// plates at z = 0.
std::function<std::optional<double>(double)> v_groove_z(double depth, double half_open,
                                                        double gap) {
  const double half_top = depth * std::tan(half_open);
  return [=](double y) -> std::optional<double> {
    if (std::abs(y) < gap / 2) return std::nullopt;
    if (std::abs(y) >= half_top + gap / 2) return 0.0;
    return depth - (std::abs(y) - gap / 2) / std::tan(half_open);
  };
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
  const SeamMeasurement m = measure(build(v_groove_z(depth, half_open, 0.0)), JointType::kVGroove);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  EXPECT_NEAR(m.p_S.y(), 0.0, kExactTolMm);
  EXPECT_NEAR(m.p_S.z(), depth, kExactTolMm);
  EXPECT_NEAR(m.width_mm, 2.0 * half_top, kExactTolMm);
  EXPECT_NEAR(m.gap_mm, 0.0, kExactTolMm);
  // With a 0.4 mm root gap the faces stop at z = depth - 0.2 / tan(30 deg)... the root is the gap's
  // middle.
  const double g = 0.4;
  const auto vg = v_groove_z(depth, half_open, g);
  const SeamMeasurement mg = measure(build(vg, 0.0, 1, -6.0 + 0.0125), JointType::kVGroove);
  ASSERT_EQ(mg.status, SeamStatus::kOk) << mg.quality;
  EXPECT_NEAR(mg.p_S.y(), 0.0, kPitchMm);
  EXPECT_NEAR(mg.p_S.z(), depth, kPitchMm / std::tan(half_open) + kExactTolMm);
  EXPECT_NEAR(mg.gap_mm, g, 2.0 * kPitchMm);
}

// The segmentation may leave a face's last columns at the start of the
// other face's range, as outliers its line does not fit (out of sample: a
// V root 48 um off, the face kept from growing to its end). They leave that
// range and join their own face again.
TEST(SeamFeatures, ATiltedPureStepWithTheLowerEdgeHiddenHasGapZero) {
  // Plates tilted by -20 deg, the +y plate 0.2 mm nearer the sensor, no
  // gap: the nearer plate's edge E (at y = 0) hides the lower plate's edge
  // F (E's foot on the lower plate, at y > 0) from the laser and the
  // camera (both near y = 0, 76-100 mm away: their rays are vertical
  // there), so the lower plate is seen up to y = 0 only. The seam is the
  // midpoint of E and F (gap 0); the lower plate's end would give a
  // phantom gap of its along-plate offset from F (0.07 mm).
  const double a = -20.0 * M_PI / 180.0, step = 0.2;
  const Eigen::Vector2d t(std::cos(a), std::sin(a));
  const Eigen::Vector2d n = Eigen::Vector2d(std::sin(a), -std::cos(a));  // towards the sensor
  const Eigen::Vector2d e(0.0, 0.0), foot = e - step * n;
  ASSERT_GT(foot.x(), 0.0);  // hidden under the nearer plate
  const auto z = [&](double y) -> std::optional<double> {
    if (y >= e.x()) return e.y() + (y - e.x()) * t.y() / t.x();
    return foot.y() + (y - foot.x()) * t.y() / t.x();
  };
  const SeamMeasurement m = measure(build(z, 0.0, 1, -6.0 + 0.0125), JointType::kButt);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  const Eigen::Vector2d seam = 0.5 * (e + foot);
  EXPECT_NEAR(m.p_S.y(), seam.x(), kExactTolMm);
  EXPECT_NEAR(m.p_S.z(), seam.y(), kExactTolMm);
  EXPECT_NEAR(m.gap_mm, 0.0, kExactTolMm);
  EXPECT_NEAR(m.mismatch_mm, -step, kExactTolMm);
}

TEST(SeamFeatures, AVGrooveWidthWithATopPlateOutOfViewIsUnknown) {
  // The groove's +y face runs to the profile's last point (y = 5.975): no
  // +y top plate, so no width; the root is still measured.
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0, centre = 5.2;
  const auto vg = v_groove_z(depth, half_open, 0.0);
  const SeamMeasurement m =
      measure(build([&](double y) { return vg(y - centre); }), JointType::kVGroove);
  ASSERT_TRUE(m.status == SeamStatus::kOk || m.status == SeamStatus::kLowQuality) << m.quality;
  EXPECT_NEAR(m.p_S.y(), centre, kExactTolMm);
  EXPECT_NEAR(m.p_S.z(), depth, kExactTolMm);
  EXPECT_TRUE(std::isnan(m.width_mm)) << m.width_mm;
}

TEST(SeamFeatures, AVFacesEndInTheOtherFacesRangeStillEndsTheFace) {
  constexpr int kMoved = 2;  // face a's last points put into face b's range
  constexpr double kSameRootTolMm = 0.001;
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0, g = 0.2;
  const auto vg = v_groove_z(depth, half_open, g);
  const Built b = build(vg, 0.0, 1, -6.0 + 0.0125);
  const SeamMeasurement ref = measure(b, JointType::kVGroove);
  ASSERT_EQ(ref.status, SeamStatus::kOk);
  // The faces: the steep segments, a descending before b ascending.
  int ia = -1, ib = -1;
  for (int i = 0; i < b.segments.count; ++i) {
    const Segment& s = b.segments.seg[static_cast<std::size_t>(i)];
    if (std::abs(s.dir.y()) < 0.5) continue;
    (ia < 0 ? ia : ib) = i;
  }
  ASSERT_GE(ia, 0);
  ASSERT_EQ(ib, ia + 1);
  SegmentList moved = b.segments;
  Segment& fa = moved.seg[static_cast<std::size_t>(ia)];
  Segment& fb = moved.seg[static_cast<std::size_t>(ib)];
  const int a_last = fa.last - kMoved;
  fa = fit_segment(b.profile, fa.first, a_last);
  const Segment fb_fit = fb;  // b's line, fitted to its own points only
  fb.first = a_last + 1;
  fb.start = fb_fit.project(b.profile.yz(fb.first));
  SeamParams p;
  p.joint = JointType::kVGroove;
  const SeamMeasurement m = measure_seam(b.profile, moved, LaserPlane{}, p);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  EXPECT_NEAR(m.p_S.y(), ref.p_S.y(), kSameRootTolMm);
  EXPECT_NEAR(m.p_S.z(), ref.p_S.z(), kSameRootTolMm);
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
// not explain the profile's other plate (q_coverage), and the plates
// pair across the clutter (the real seam is a candidate).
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
  // The plates still meet across the clutter (lines that are no plates):
  // the joint taken is the real seam, not the dropout's hole.
  EXPECT_NEAR(m.p_S.y(), -1.0, 0.1);
}

}  // namespace
}  // namespace seamtrack::vision

namespace seamtrack::vision {
namespace {

// The quality terms and the joint specification, each against a profile
// it must tell apart, and with its parameter set so that it no longer acts
// (so each test fails without the term).

// Noise correlated over about 3 columns (as laser speckle moves the stripe
// centre), RMS `rms_mm`, one value per sample of build().
std::vector<double> correlated_noise(double rms_mm, unsigned seed) {
  constexpr int kSamples = 480;
  constexpr int kHalfWindow = 1;  // 3-point moving sum of white noise
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<double> white(kSamples + 2 * kHalfWindow), out(kSamples);
  for (double& w : white) w = n(rng);
  for (int i = 0; i < kSamples; ++i) {
    double sum = 0.0;
    for (int k = -kHalfWindow; k <= kHalfWindow; ++k) sum += white[i + kHalfWindow + k];
    out[static_cast<std::size_t>(i)] = rms_mm * sum / std::sqrt(2.0 * kHalfWindow + 1.0);
  }
  return out;
}

int sample_index(double y, double y0 = -6.0) {
  return static_cast<int>(std::lround((y - y0) / kPitchMm));
}

SeamMeasurement measure_with(const Built& b, const SeamParams& p, SeamFeatures* f = nullptr) {
  return measure_seam(b.profile, b.segments, LaserPlane{}, p, f);
}

// A V-groove of z(y) sampled half a pitch off the grid's origin,
// measured with the default V-groove parameters.
SeamMeasurement measure_v_groove_off_grid(const std::function<std::optional<double>(double)>& z,
                                          SeamFeatures* f) {
  SeamParams p;
  p.joint = JointType::kVGroove;
  return measure_with(build(z, 0.0, 1, -6.0 + 0.0125), p, f);
}

// A hole without a step elsewhere (a 0.3 mm dropout on the -y plate) is
// evidence that the frame loses columns: the stepped seam's dark stretch
// may hold one too, the seam off by up to half the stretch. A 0.1 mm gap
// (at most 0.0625 mm off from that cause, under the 0.075 mm bound) is ok,
// its q_geometry lowered; a 0.25 mm one (up to 0.14 mm off) is refused.
TEST(SeamQuality, ADropoutElsewhereLeavesANarrowStretchOkAndAWideOneRefused) {
  constexpr double kSeamYMm = 0.4, kMismatchMm = 0.1;
  constexpr double kHoleYMm = -3.0, kHoleMm = 0.3;
  const auto measure_gap = [&](double gap_mm, SeamFeatures* f) {
    const auto z = [&](double y) -> std::optional<double> {
      const double d = y - kSeamYMm;
      if (std::abs(d) < 0.5 * gap_mm) return std::nullopt;
      if (std::abs(y - kHoleYMm) < 0.5 * kHoleMm) return std::nullopt;
      return d > 0.0 ? kMismatchMm : 0.0;
    };
    SeamParams p;
    p.joint = JointType::kButt;
    return measure_with(build(z), p, f);
  };
  SeamFeatures f;
  const SeamMeasurement narrow = measure_gap(0.1, &f);
  EXPECT_GT(f.dropout_evidence_mm, 0.2);
  EXPECT_LT(f.butt_geometry.dropout_room, 1.0);
  ASSERT_EQ(narrow.status, SeamStatus::kOk)
      << narrow.quality << " dropout room " << f.butt_geometry.dropout_room;
  EXPECT_NEAR(narrow.p_S.y(), kSeamYMm, kPitchMm);
  const SeamMeasurement wide = measure_gap(0.25, &f);
  EXPECT_GT(f.dropout_evidence_mm, 0.2);
  EXPECT_EQ(wide.status, SeamStatus::kLowQuality) << wide.quality;
  EXPECT_EQ(f.butt_geometry.dropout_room, 0.0);
}

TEST(SeamQuality, SpeckleLevelLineNoiseIsNotAMisfit) {
  // A butt joint under speckle-like noise of 0.02 mm RMS (the hard preset's
  // line RMS): the lines fit as well as the noise allows.
  constexpr double kSpeckleRmsMm = 0.02;
  constexpr double kGapMm = 0.3;
  const std::vector<double> noise = correlated_noise(kSpeckleRmsMm, 7);
  auto z = [&](double y) -> std::optional<double> {
    if (std::abs(y) < kGapMm / 2) return std::nullopt;
    return noise[static_cast<std::size_t>(sample_index(y))];
  };
  const Built b = build(z);
  SeamParams p;
  p.joint = JointType::kButt;
  SeamFeatures f;
  const SeamMeasurement m = measure_with(b, p, &f);
  EXPECT_GT(f.rms_mm, 0.8 * kSpeckleRmsMm);
  EXPECT_GT(f.q_fit, 0.9) << "rms " << f.rms_mm << " scatter " << f.scatter_mm;
  EXPECT_EQ(m.status, SeamStatus::kOk);
  EXPECT_NEAR(m.p_S.y(), 0.0, kPitchMm);
  // Counting the whole RMS as misfit (a q_fit of the whole RMS) refuses it.
  p.fit_scatter_factor = 0.0;
  SeamFeatures f0;
  const SeamMeasurement m0 = measure_with(b, p, &f0);
  EXPECT_LT(f0.q_fit, 0.5);
  EXPECT_EQ(m0.status, SeamStatus::kLowQuality);
}

TEST(SeamQuality, ASmoothMisfitStillLowersQFit) {
  // One plate bowed by 0.05 mm over its length (within the 0.06 mm split
  // tolerance: one line), noise-free: its residuals are smooth, so the
  // point-to-point scatter explains none of them.
  constexpr double kBowMm = 0.05;
  auto z = [&](double y) -> std::optional<double> {
    if (std::abs(y) < 0.15) return std::nullopt;
    if (y < 0.0) return 0.0;
    const double u = (y - 0.15) / (6.0 - 0.15);  // 0..1 along the +y plate
    return 4.0 * kBowMm * u * (1.0 - u);
  };
  const Built b = build(z);
  SeamParams p;
  p.joint = JointType::kButt;
  SeamFeatures f;
  measure_with(b, p, &f);
  EXPECT_GT(f.misfit_mm, 0.9 * f.rms_mm);
  EXPECT_LT(f.q_fit, 0.6);
}

TEST(SeamQuality, AGapWiderThanTheJointSpecificationIsNotOk) {
  // A butt gap of 0.6 mm: fine for the default specification (1 mm), not
  // for a joint specified up to 0.4 mm (a dropout beside the gap widens it).
  constexpr double kGapMm = 0.6;
  auto z = [&](double y) -> std::optional<double> {
    if (std::abs(y) < kGapMm / 2) return std::nullopt;
    return 0.0;
  };
  const Built b = build(z);
  SeamParams p;
  p.joint = JointType::kButt;
  EXPECT_EQ(measure_with(b, p).status, SeamStatus::kOk);
  p.max_gap_mm = 0.4;
  const SeamMeasurement m = measure_with(b, p);
  EXPECT_EQ(m.status, SeamStatus::kLowQuality);
  EXPECT_NEAR(m.gap_mm, kGapMm, 2.0 * kPitchMm) << "the values stay reported";
  // The same for a V-groove's root gap.
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0, g = 0.5;
  const auto vg = v_groove_z(depth, half_open, g);
  const Built v = build(vg, 0.0, 1, -6.0 + 0.0125);
  SeamParams pv;
  pv.joint = JointType::kVGroove;
  EXPECT_EQ(measure_with(v, pv).status, SeamStatus::kOk);
  pv.max_gap_mm = 0.4;
  EXPECT_EQ(measure_with(v, pv).status, SeamStatus::kLowQuality);
}

TEST(SeamQuality, ALapEdgeInADropoutIsNotOk) {
  // Lap, upper plate on -y (z = -1), lit step face at y = 0: the lower plate
  // is seen up to the inner corner. A dropout of 10 columns hides the upper
  // plate's last columns: its edge seems 0.25 mm early, the corner with it.
  constexpr double kStepMm = 1.0;
  constexpr int kDropoutColumns = 10;
  auto lap = [&](double dropout_mm) {
    return [=](double y) -> std::optional<double> {
      if (y < 0.0) {
        if (y > -dropout_mm) return std::nullopt;
        return -kStepMm;
      }
      return 0.0;
    };
  };
  SeamParams p;
  p.joint = JointType::kLap;
  SeamFeatures f;
  const SeamMeasurement clean = measure_with(build(lap(0.0), 0.0, 1, -6.0 + 0.0125), p, &f);
  ASSERT_EQ(clean.status, SeamStatus::kOk) << clean.quality;
  EXPECT_LT(f.edge_missing_columns, 1.0);
  const Built d = build(lap(kDropoutColumns * kPitchMm), 0.0, 1, -6.0 + 0.0125);
  const SeamMeasurement m = measure_with(d, p, &f);
  EXPECT_GT(f.edge_missing_columns, kDropoutColumns - 2.0);
  EXPECT_EQ(m.status, SeamStatus::kLowQuality);
  EXPECT_GT(std::abs(m.p_S.y()), 0.1) << "the edge it would report is wrong";
  p.max_edge_missing_columns = 4.0 * kDropoutColumns;  // term off: a silent wrong answer
  EXPECT_EQ(measure_with(d, p).status, SeamStatus::kOk);
}

TEST(SeamQuality, PlatePointsInsideAButtGapMeanItIsNoGap) {
  // A straight plate that lost two stretches of columns with a short piece
  // of plate between them (speckle, a dropout): "plates" on both sides and
  // a 0.5 mm "gap" that has the plate's own surface in its middle.
  auto z = [](double y) -> std::optional<double> {
    if (y > -0.25 && y < -0.1) return std::nullopt;
    if (y > 0.05 && y < 0.25) return std::nullopt;
    return 0.0;
  };
  const Built b = build(z);
  SeamParams p;
  p.joint = JointType::kButt;
  SeamFeatures f;
  const SeamMeasurement m = measure_with(b, p, &f);
  EXPECT_GT(f.gap_clutter_points, p.max_gap_clutter_points);
  EXPECT_EQ(m.status, SeamStatus::kLowQuality);
  p.max_gap_clutter_points = 1000;  // term off
  EXPECT_EQ(measure_with(b, p).status, SeamStatus::kOk);
  // A real gap whose lit side face shows points below the plates is fine.
  auto gap = [](double y) -> std::optional<double> {
    if (y > -0.2 && y < 0.2)
      return y < -0.12 ? std::optional<double>(0.4 * (y + 0.2) / 0.08 + 0.1) : std::nullopt;
    return 0.0;
  };
  SeamFeatures fg;
  p.max_gap_clutter_points = SeamParams{}.max_gap_clutter_points;
  measure_with(build(gap), p, &fg);
  EXPECT_LE(fg.gap_clutter_points, p.max_gap_clutter_points);
}

// The clutter count is continuous in the points' positions: a piece of
// plate inside a butt gap (impossible: the plate's surface where the gap
// is) sinking below the plates' level (possible: a backing or side face
// seen through the gap) must not flip the quality from 0 to 1 between two
// positions a few micrometres apart (the hard count did: x86-64 and
// aarch64 differ in the last bits of the rendered pixels).
TEST(SeamQuality, GapClutterChangesTheQualityContinuously) {
  constexpr double kStepMm = 0.005;        // the piece sinks in steps of 5 um
  constexpr double kMaxQualityStep = 0.3;  // the most quality may change per step
  constexpr int kSteps = 24;               // 0 .. 0.12 mm below the plates
  SeamParams p;
  p.joint = JointType::kButt;
  double prev_q = -1.0, max_jump = 0.0;
  SeamStatus first = SeamStatus::kOk, last = SeamStatus::kOk;
  for (int k = 0; k <= kSteps; ++k) {
    const double depth = k * kStepMm;
    auto z = [&](double y) -> std::optional<double> {
      if (y > -0.2 && y < 0.2) {
        if (y > -0.075 && y < 0.075) return depth;  // 6 points inside the gap
        return std::nullopt;
      }
      return 0.0;
    };
    // The piece is shorter than a segment (dropped as an outlier), so it is
    // a gap between two plates whatever its depth.
    const SeamMeasurement m = measure_with(build(z), p);
    if (k == 0) first = m.status;
    if (k == kSteps) last = m.status;
    if (prev_q >= 0.0) max_jump = std::max(max_jump, std::abs(m.quality - prev_q));
    prev_q = m.quality;
  }
  EXPECT_EQ(first, SeamStatus::kLowQuality) << "plate surface inside the gap";
  EXPECT_EQ(last, SeamStatus::kLowQuality) << "light inside the gap away from its walls";
  EXPECT_LE(max_jump, kMaxQualityStep);
  // The same piece at a backing strip's depth (a plate's thickness below),
  // or standing at an edge (a wall's), is what a gap shows.
  constexpr double kBackingDepthMm = 1.5;
  const auto piece = [](double lo, double hi, double depth) {
    return [=](double y) -> std::optional<double> {
      if (y > -0.2 && y < 0.2) {
        if (y > lo && y < hi) return depth;
        return std::nullopt;
      }
      return 0.0;
    };
  };
  EXPECT_EQ(measure_with(build(piece(-0.075, 0.075, kBackingDepthMm)), p).status, SeamStatus::kOk)
      << "a backing seen through the gap";
  EXPECT_EQ(measure_with(build(piece(0.15, 0.2, 0.1)), p).status, SeamStatus::kOk)
      << "a wall's light at an edge";
}

// Light in a butt gap far off both plates' surfaces (a reflection 2 mm in
// front of them, or a ghost 2 mm deep, under a plate: hard tilted frames,
// where a ghost brighter than a dim wall takes its columns) says nothing
// about a gap the track's prior confirms (as wide as the track's gap, where
// it predicts the seam): not gap clutter. Without the prior it still is,
// though the plates' lines step: a dropout beside the gap may hold it (a
// ghost in such a dropout was the only cue on a tilted hard frame, seed 24:
// 0.17 mm off at q 0.53 when stepped lines sufficed), and so is light at a
// plate's level inside the gap.
TEST(SeamQuality, ReflectionsFarOffThePlatesAreNoClutterInAGapTheTrackConfirms) {
  constexpr double kGapMm = 0.6;
  constexpr double kStepMm = 0.2;  // mismatch: many sigma of exact lines
  // The plates tilted by 20 deg: light 2 mm deep in the gap's columns lies
  // under a plate's material, not in the gap's slot (a backing's place).
  const double kSlope = std::tan(20.0 * M_PI / 180.0);
  const auto butt = [&](std::optional<double> piece_z, double piece_y) {
    return [=](double y) -> std::optional<double> {
      if (std::abs(y) < kGapMm / 2) {
        // Six points (shorter than a segment) inside the gap.
        if (piece_z && std::abs(y - piece_y) < 0.075) return kSlope * y + *piece_z;
        return std::nullopt;
      }
      return kSlope * y + (y < 0.0 ? 0.0 : kStepMm);
    };
  };
  SeamParams p;
  p.joint = JointType::kButt;
  SeamWindow track{0.0, 1.0};
  track.expected_gap_mm = kGapMm;
  track.center_sigma_mm = 0.03;
  SeamFeatures f;
  const auto with_track = [&](const Built& b) {
    return measure_seam(b.profile, b.segments, LaserPlane{}, p, &f, &track);
  };
  // In front (z points away from the sensor: -2 mm is 2 mm in front).
  EXPECT_EQ(with_track(build(butt(-2.0, 0.0))).status, SeamStatus::kOk);
  EXPECT_NEAR(f.gap_clutter_points, 0.0, 1e-9) << "a reflection in front of the plates";
  // Deep, under the +y plate's material.
  EXPECT_EQ(with_track(build(butt(2.0, -0.2))).status, SeamStatus::kOk);
  EXPECT_NEAR(f.gap_clutter_points, 0.0, 1e-9) << "a ghost deep under a plate";
  // At the -y plate's level inside the gap: plate, not gap.
  with_track(build(butt(0.0, 0.0)));
  EXPECT_GT(f.gap_clutter_points, p.max_gap_clutter_points + 1.0) << "plate level inside the gap";
  // The same reflection without the prior, the lines stepped: clutter.
  EXPECT_EQ(measure_with(build(butt(-2.0, 0.0)), p, &f).status, SeamStatus::kLowQuality);
  EXPECT_GT(f.gap_clutter_points, p.max_gap_clutter_points + 1.0) << "without the track's prior";
}

// A dropout over a V-groove's root (hard set, rendered frame 6: 24 columns
// dark around the seam) cuts both faces short at one depth: alone it looks
// like a wider root gap higher up (the test data's specification is the
// only cue then). The ghost reflection that shows in the dropout is the
// cue: points in the groove's open space (in front of both faces), or
// behind a face beyond the gap, cannot be there. The root it gave was
// 0.35 mm off, reported ok under qemu-aarch64.
// Speckle moves one column's point off a face's line: the face grown to
// the seam stops there, and the face's last columns beyond it (on its line
// again) were left between the faces, the face end read short by them and
// the root high by half their depth (noisy tilted grooves, 0.12-0.16 mm
// off at q 0.56-1.0). The face goes on through one point off its line
// where the next ones lie on it again.
TEST(SeamFeatures, AVFaceEndGoesOnPastOneSpeckledPoint) {
  const double depth = 1.5, half_open = 45.0 * M_PI / 180.0, g = 0.2;
  constexpr double kY0 = -6.0 + 0.0125;  // samples clear of the gap's edges
  constexpr int kShortBy = 3;            // the speckled point: 3 columns before the -y face's end
  constexpr double kSpeckleMm = 0.08;    // its offset: 2 rows, as on noisy seed 25 frame 12
  constexpr double kNoiseMm = 0.01;      // the noisy set's face line RMS
  const auto vg = v_groove_z(depth, half_open, g);
  const int last_a = sample_index(-g / 2 - kPitchMm / 2, kY0);
  ASSERT_LT(kY0 + last_a * kPitchMm, -g / 2);
  const int off = last_a - kShortBy;
  const auto z = [&](double y) -> std::optional<double> {
    const auto zz = vg(y);
    if (zz && sample_index(y, kY0) == off) return *zz + kSpeckleMm;
    return zz;
  };
  const SeamMeasurement m = measure(build(z, kNoiseMm, 1, kY0), JointType::kVGroove);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  // The faces end at the gap's edges: the root at their depth, in the gap's
  // middle (one column's sampling either side, as in VGrooveRootWidthAndRootGap;
  // without the rule 0.05 mm high).
  EXPECT_NEAR(m.p_S.y(), 0.0, kPitchMm);
  EXPECT_NEAR(m.p_S.z(), depth, kPitchMm / std::tan(half_open) + kExactTolMm);
  EXPECT_NEAR(m.gap_mm, g, 2.0 * kPitchMm);
}

TEST(SeamQuality, GhostPointsInAVGrooveRootMeanADropoutNotAGap) {
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0, g = 0.1;
  const double cut = 0.3;  // the dropout: both faces end 0.3 mm above the root
  const double half_top = depth * std::tan(half_open) + g / 2;
  const double y_cut = g / 2 + cut * std::tan(half_open);
  auto groove = [&](int clutter) {
    return [=](double y) -> std::optional<double> {
      const double ay = std::abs(y);
      if (ay < y_cut) {
        // In the dropout: nothing, or a ghost piece 8 columns long.
        if (clutter == 1 && y > -0.1 && y < 0.1) return depth - 0.9;  // in front of both faces
        if (clutter == 2 && y > -0.2 && y < 0.0)
          return depth + 0.5 - ay / std::tan(half_open);  // 0.5 mm behind the -y face
        return std::nullopt;
      }
      if (ay >= half_top) return 0.0;
      return depth - (ay - g / 2) / std::tan(half_open);
    };
  };
  SeamParams p;
  p.joint = JointType::kVGroove;
  SeamFeatures f0, f1, f2;
  const SeamMeasurement m0 = measure_with(build(groove(0)), p, &f0);
  EXPECT_NEAR(f0.gap_clutter_points, 0.0, 1e-9);
  const SeamMeasurement m1 = measure_with(build(groove(1)), p, &f1);
  const SeamMeasurement m2 = measure_with(build(groove(2)), p, &f2);
  EXPECT_GT(f1.gap_clutter_points, p.max_gap_clutter_points + 1.0);
  EXPECT_GT(f2.gap_clutter_points, p.max_gap_clutter_points + 1.0);
  EXPECT_EQ(m1.status, SeamStatus::kLowQuality);
  EXPECT_EQ(m2.status, SeamStatus::kLowQuality);
  // The breakdown of q_geometry (SeamFeatures::v_groove_geometry): the clutter check refused.
  EXPECT_EQ(f1.v_groove_geometry.clutter, 0.0);
  EXPECT_EQ(f2.v_groove_geometry.clutter, 0.0);
  EXPECT_EQ(f0.v_groove_geometry.clutter, 1.0);
  // Without the clutter term the ghost frames come out as the clean one:
  // ok, the root 0.3 mm too high (what the check stops).
  p.max_gap_clutter_points = 1000;
  for (int c : {1, 2}) {
    const SeamMeasurement m = measure_with(build(groove(c)), p);
    EXPECT_EQ(m.status, SeamStatus::kOk) << c;
    EXPECT_GT(std::abs(m.p_S.z() - depth), 0.2) << c;
  }
  EXPECT_EQ(m0.status, SeamStatus::kOk);
}

// A face's own light that speckle moved off its line: on a hard frame the
// last columns before a root edge are wide and dim, and speckle moves their
// centres 1-2 of the face's 3-RMS tolerance off the line; the grown face
// stops before them. Their light still holds the face's stripe (the face's
// line crosses each column within half the point's FWHM of its centre): it
// is the face's, not clutter (where the widths are the points' own bands,
// Profile::own_fwhm; spread_lines' are not). Same groove as above, 0.3 mm root gap,
// the image a linear camera (kMmPerRow of depth per row, every point
// kFwhmPx wide): the -y face's last kMovedColumns points kMovedMm nearer the
// sensor (3.75 rows, within the 5-row half band; 0.075 mm off the line
// across it) leave the frame ok, its clutter 0 (without the rule 4 points,
// refused); moved twice as far (7.5 rows: off the band) they are clutter,
// and so they are when twice as wide as the face there (light widened
// towards the open groove holds other light, spatter on the face: its band
// is the face's; hard seed 20 frame 37 was 0.26 mm off at q 0.58 by its own
// band).
TEST(SeamQuality, AVGrooveFacesOwnLightMovedBySpeckleWithinItsBandIsNoClutter) {
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0, gap = 0.3;
  constexpr double kMmPerRow = 0.04;
  constexpr float kFwhmPx = 10.0f;
  constexpr int kMovedColumns = 4;
  constexpr double kMovedMm = 0.15;
  struct Case {
    double moved_mm;
    float width_px;  // the moved points' FWHM
    bool ok;
    bool own_fwhm;  // Profile::own_fwhm (false: spread_lines' widths)
  };
  const Case cases[] = {{kMovedMm, kFwhmPx, true, true},
                        {2 * kMovedMm, kFwhmPx, false, true},
                        {2 * kMovedMm, 2 * kFwhmPx, false, true},
                        {kMovedMm, kFwhmPx, false, false}};
  for (const Case& c : cases) {
    const auto vg = v_groove_z(depth, half_open, gap);
    const double y0 = -6.0 + 0.0125;
    const int last_a = static_cast<int>(std::floor((-gap / 2 - y0) / kPitchMm));
    const auto moved = [&](double y) {
      const int i = static_cast<int>(std::lround((y - y0) / kPitchMm));
      return i > last_a - kMovedColumns && i <= last_a;
    };
    const auto z = [&](double y) -> std::optional<double> {
      const auto zz = vg(y);
      if (zz && moved(y)) return *zz - c.moved_mm;
      return zz;
    };
    Built b = build(z, 0.0, 1, y0);
    b.profile.own_fwhm = c.own_fwhm;
    for (int i = 0; i < b.profile.count; ++i) {
      const auto k = static_cast<std::size_t>(i);
      b.profile.row_px[k] = static_cast<float>(b.profile.z_mm[k] / kMmPerRow);
      b.profile.width_px[k] = moved(b.profile.y_mm[k]) ? c.width_px : kFwhmPx;
    }
    SeamParams p;
    p.joint = JointType::kVGroove;
    SeamFeatures f;
    const SeamMeasurement m = measure_with(b, p, &f);
    EXPECT_EQ(m.status == SeamStatus::kOk, c.ok)
        << "moved " << c.moved_mm << " width " << c.width_px << " own " << c.own_fwhm << " q "
        << m.quality << " clutter " << f.gap_clutter_points;
    if (c.ok) {
      EXPECT_NEAR(f.gap_clutter_points, 0.0, 1e-9);
      EXPECT_NEAR(m.p_S.z(), depth, kPitchMm / std::tan(half_open) + kExactTolMm);
    } else {
      EXPECT_GT(f.gap_clutter_points, p.max_gap_clutter_points + 1.0) << c.moved_mm;
    }
  }
}

// A V-groove whose faces both stop short of the root with nothing between
// them: a root gap, or a dropout over a narrower gap's root. Where the frame
// shows that it lost columns elsewhere (a hole in a top plate), the root may
// be hidden too: the seam point may lie as deep as the faces' intersection,
// and q_geometry falls with that remaining depth (1 up to 0.05 mm, 0 from
// 0.1 mm). Without such a hole, or with a land wall seen below an edge, the
// root gap is taken as seen.
TEST(SeamQuality, AVGrooveRootMayBeHiddenWhereTheFrameLostColumnsElsewhere) {
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0;
  // The faces' ends lie at z = depth, the gap's edges (v_groove_z); a gap of
  // 0.6 mm puts them 0.52 mm above the faces' intersection, one of 0.04 mm
  // 0.035 mm above it (within half the bound).
  struct Case {
    double gap_mm;
    bool plate_hole, wall;
    bool ok;
  };
  const Case cases[] = {{0.6, false, false, true},
                        {0.6, true, false, false},
                        {0.6, true, true, true},
                        {0.04, true, false, true}};
  constexpr double kHole[2] = {-4.5, -4.2};  // a dropout in the -y top plate (12 columns)
  constexpr double kWallDepthMm = 0.6;       // a land wall seen 0.6 mm below the +y edge
  for (const Case& c : cases) {
    const auto vg = v_groove_z(depth, half_open, c.gap_mm);
    const auto z = [&](double y) -> std::optional<double> {
      if (c.plate_hole && y > kHole[0] && y < kHole[1]) return std::nullopt;
      if (c.wall && y > c.gap_mm / 2 - 0.06 && y < c.gap_mm / 2 - 0.01)
        return depth + kWallDepthMm + 20.0 * (y - (c.gap_mm / 2 - 0.06));
      return vg(y);
    };
    SeamFeatures f;
    const SeamMeasurement m = measure_v_groove_off_grid(z, &f);
    EXPECT_EQ(m.status == SeamStatus::kOk, c.ok)
        << "gap " << c.gap_mm << " hole " << c.plate_hole << " wall " << c.wall << " q "
        << m.quality << " geometry " << f.q_geometry << " clutter " << f.gap_clutter_points;
    // q_geometry's breakdown names the check: the hidden root alone refuses.
    EXPECT_EQ(f.v_groove_geometry.hidden_root < 0.5, !c.ok) << f.v_groove_geometry.hidden_root;
    EXPECT_EQ(f.v_groove_geometry.clutter, 1.0);
    // The root where the faces' ends put it, refused or not.
    EXPECT_NEAR(m.p_S.z(), depth, kPitchMm / std::tan(half_open) + kExactTolMm);
  }
}

// Only a land wall at a root edge shows where the root is: light below the
// root that lies off both edges across the groove (a face's ghost in the
// dropout's columns, 0.05-0.13 mm inside the gap: hard seeds 35 frame 6 and
// 37 frame 22, 0.15-0.17 mm off at q 0.75-0.83), or a single point at an
// edge (a wall is a run; hard seed 26 frame 2: a ghost's last point at the
// edge, 0.22 mm off at q 0.87), leaves the root as hidden as no light at
// all. Same groove as above, a 0.6 mm root gap, a dropout in the -y top
// plate, light 0.6 mm below the +y edge: over kLightWidthMm at the edge (a
// wall) the frame is ok; the same light kGhostInsideMm inside the gap (ok at
// q 0.67 without the rule), or one column of it at the edge, is refused.
TEST(SeamQuality, AVGrooveRootIsShownOnlyByAWallAtItsEdge) {
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0, gap = 0.6;
  constexpr double kHole[2] = {-4.5, -4.2};  // a dropout in the -y top plate (12 columns)
  constexpr double kLightDepthMm = 0.6;      // the light's depth below the +y edge
  constexpr double kLightWidthMm = 0.05;     // two columns
  constexpr double kGhostInsideMm = 0.07;    // beyond kWallAtEdgeRefs noise_ref (0.045 mm)
  struct Case {
    double inside_mm, width_mm;
    bool ok;
  };
  const Case cases[] = {
      {0.0, kLightWidthMm, true}, {kGhostInsideMm, kLightWidthMm, false}, {0.0, kPitchMm, false}};
  for (const Case& c : cases) {
    const double y1 = gap / 2 - c.inside_mm, y0 = y1 - c.width_mm;
    const auto vg = v_groove_z(depth, half_open, gap);
    const auto z = [&](double y) -> std::optional<double> {
      if (y > kHole[0] && y < kHole[1]) return std::nullopt;
      if (y > y0 && y < y1) return depth + kLightDepthMm + 20.0 * (y - y0);
      return vg(y);
    };
    SeamFeatures f;
    const SeamMeasurement m = measure_v_groove_off_grid(z, &f);
    EXPECT_EQ(m.status == SeamStatus::kOk, c.ok)
        << "inside " << c.inside_mm << " width " << c.width_mm << " q " << m.quality << " geometry "
        << f.q_geometry << " clutter " << f.gap_clutter_points;
    EXPECT_NEAR(m.p_S.z(), depth, kPitchMm / std::tan(half_open) + kExactTolMm);
  }
}

// A V root read without a gap whose faces' last columns are smeared (a lit
// gap wall seen through a narrow root gap spreads their light over many
// rows, and the faces' light runs on across the gap: hard seed 26 frame 44,
// a 0.17 mm gap read as none, 0.12 mm off at q 0.90) may lie up to the
// smeared run's top: a sharp V whose -y face's last 4 columns (the root's
// included) are twice as wide as the rest is refused (the run's top 0.13 mm
// above the intersection); two such columns (fewer than kRootSmearRun) keep
// it ok.
TEST(SeamQuality, AVGrooveRootWithoutAGapUnderSmearedFaceEndsMayBeAGap) {
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0;
  constexpr float kStripeFwhmRows = 4.4f;  // a face's stripe FWHM of the noisy set
  constexpr float kSmearFwhmRows = 9.0f;   // a smeared column's (the frame above: 8-12)
  for (const int smeared : {2, 4}) {
    Built b = build(v_groove_z(depth, half_open, 0.0), 0.0, 1, -6.0 + 0.0125);
    int vertex = 0;  // the deepest point: the root
    for (int i = 0; i < b.profile.count; ++i) {
      b.profile.width_px[static_cast<std::size_t>(i)] = kStripeFwhmRows;
      if (b.profile.z_mm[static_cast<std::size_t>(i)] >
          b.profile.z_mm[static_cast<std::size_t>(vertex)])
        vertex = i;
    }
    for (int i = vertex - smeared + 1; i <= vertex; ++i)
      b.profile.width_px[static_cast<std::size_t>(i)] = kSmearFwhmRows;
    SeamParams p;
    p.joint = JointType::kVGroove;
    SeamFeatures f;
    const SeamMeasurement m = measure_with(b, p, &f);
    EXPECT_EQ(m.status == SeamStatus::kOk, smeared < 3)
        << smeared << " smeared columns, q " << m.quality << " geometry " << f.q_geometry;
    EXPECT_NEAR(m.p_S.z(), depth, kExactTolMm + kPitchMm / std::tan(half_open));
  }
}

// The hidden-root rule's evidence is columns a top plate lost (none of its
// light between two of its points), not columns whose peak speckle moved
// off the plate's line: a moved peak stays inside the stripe's own light
// (within half its FWHM of the plate's row; on the noisy set up to 0.6 of
// that), a ghost in a dropout's columns lies far beyond it. Same groove as
// above, a 0.6 mm root gap with nothing between the faces' ends, rows and
// stripe widths as the sensor gives them (about 22 rows a mm, FWHM 4.4
// rows): five columns of the -y plate moved +-0.06 mm (beyond the 0.045 mm
// line tolerance, 1.3 rows) keep it ok; the same five columns dark, or
// holding a ghost 1 mm off, refuse it; two dark columns (0.075 mm, below
// kDropoutEvidenceMm) keep it ok.
TEST(SeamQuality, AVGrooveTopPlatesSpeckleMovedColumnsAreNoDropout) {
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0, gap = 0.6;
  constexpr double kFirstY = -4.5;          // the stretch's first column in the -y plate
  constexpr double kSpeckleShiftMm = 0.06;  // beyond the line tolerance, inside the stripe
  constexpr double kGhostShiftMm = 1.0;     // a ghost's light, far outside the stripe
  constexpr double kRowsPerMm = 22.0;       // the default sensor's rows per mm of z
  constexpr float kStripeFwhmRows = 4.4f;   // a plate stripe FWHM of the noisy set (4-7 rows)
  enum class Stretch { kSpeckle, kDark, kGhost };
  struct Case {
    int columns;
    Stretch stretch;
    bool ok;
  };
  const Case cases[] = {{5, Stretch::kSpeckle, true},
                        {5, Stretch::kDark, false},
                        {5, Stretch::kGhost, false},
                        {2, Stretch::kDark, true}};
  for (const Case& c : cases) {
    const auto vg = v_groove_z(depth, half_open, gap);
    const auto z = [&](double y) -> std::optional<double> {
      const long k = std::lround((y - kFirstY) / kPitchMm + 0.5);  // the stretch's column
      if (k < 0 || k >= c.columns) return vg(y);
      switch (c.stretch) {
        case Stretch::kDark:
          return std::nullopt;
        case Stretch::kGhost:
          return *vg(y) - kGhostShiftMm;
        case Stretch::kSpeckle:
          break;
      }
      return *vg(y) + (k % 2 == 0 ? kSpeckleShiftMm : -kSpeckleShiftMm);
    };
    Built b = build(z, 0.0, 1, -6.0 + 0.0125);
    for (int i = 0; i < b.profile.count; ++i) {
      const auto u = static_cast<std::size_t>(i);
      b.profile.row_px[u] = static_cast<float>(100.0 + kRowsPerMm * b.profile.z_mm[u]);
      b.profile.width_px[u] = kStripeFwhmRows;
    }
    SeamParams p;
    p.joint = JointType::kVGroove;
    SeamFeatures f;
    const SeamMeasurement m = measure_with(b, p, &f);
    EXPECT_EQ(m.status == SeamStatus::kOk, c.ok)
        << c.columns << " columns, stretch " << static_cast<int>(c.stretch) << " q " << m.quality
        << " geometry " << f.q_geometry;
    EXPECT_NEAR(m.p_S.z(), depth, kPitchMm / std::tan(half_open) + kExactTolMm);
  }
}

// The hidden-root rule's evidence is read along the top plate from the
// groove's side: a dropout beside the face's top can leave the plate's first
// columns a piece too short to be a line (under min_length_mm), and the
// columns it took lie before the plate's line's first point (hard seed 32
// frame 28: 8 columns dark between a 7-column piece and the plate, the root
// read 0.33 mm high on a dropout at q 0.93). Same groove as above, a 0.6 mm
// root gap with nothing between the faces' ends: the -y plate's light from
// the groove's top edge over kPieceColumns, then kDarkColumns dark, then the
// plate refuses the frame; the same piece and the plate without the dark
// stretch keep it ok.
TEST(SeamQuality, AVGrooveTopPlatesDropoutBesideTheFaceIsEvidence) {
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0, gap = 0.6;
  constexpr int kPieceColumns = 6;  // 0.15 mm of plate light: no line of its own
  constexpr int kDarkColumns = 8;   // 0.2 mm dark: a dropout (kDropoutEvidenceMm 0.1 mm)
  const double edge_y = -(depth * std::tan(half_open) + gap / 2);  // the -y plate's groove edge
  for (const bool dark : {false, true}) {
    const auto vg = v_groove_z(depth, half_open, gap);
    const auto z = [&](double y) -> std::optional<double> {
      const double from_edge = (edge_y - y) / kPitchMm;  // columns beyond the edge, on the plate
      if (dark && from_edge > kPieceColumns && from_edge < kPieceColumns + kDarkColumns)
        return std::nullopt;
      return vg(y);
    };
    SeamFeatures f;
    const SeamMeasurement m = measure_v_groove_off_grid(z, &f);
    EXPECT_EQ(m.status == SeamStatus::kOk, !dark)
        << "dark " << dark << " q " << m.quality << " geometry " << f.q_geometry;
    EXPECT_NEAR(m.p_S.z(), depth, kPitchMm / std::tan(half_open) + kExactTolMm);
  }
}

// A V-groove's top plate is the long plate beyond the face, not a short
// piece (a ghost) nearer the face: with the piece taken, the plate's
// points were unexplained (q_coverage 0) on one platform and not on the
// other, depending on whether the piece was long enough to count.
TEST(SeamQuality, VGrooveTopPlatesAreTheLongPlatesNotAPieceBesideTheFace) {
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0, g = 0.3;
  const double w2 = depth * std::tan(half_open) + g / 2;
  auto z = [&](double y) -> std::optional<double> {
    const double ay = std::abs(y);
    if (ay < g / 2) return std::nullopt;
    if (y > w2 && y < w2 + 0.6) {
      // The +y plate's first 0.6 mm: a piece 0.3 mm in front of it, 27 deg
      // off, then a hole.
      if (y < w2 + 0.1 || y > w2 + 0.5) return std::nullopt;
      return -0.3 - 0.5 * (y - w2 - 0.1);
    }
    if (ay >= w2) return 0.0;
    return depth - (ay - g / 2) / std::tan(half_open);
  };
  const Built b = build(z);
  SeamParams p;
  p.joint = JointType::kVGroove;
  SeamFeatures f;
  const SeamMeasurement m = measure_with(b, p, &f);
  ASSERT_EQ(f.seg_count, 4);
  const Segment& plate = b.segments.seg[static_cast<std::size_t>(f.seg[3])];
  EXPECT_GT(plate.length_mm(), 4.0) << "the long +y plate";
  EXPECT_GT(f.coverage, 0.95);
  EXPECT_EQ(m.status, SeamStatus::kOk) << m.quality;
  EXPECT_NEAR(m.p_S.z(), depth, 0.05);
}

// Two holes between collinear plate pieces: the seam's 0.18 mm gap and a
// dropout's 0.36 mm hole on a plate (out-of-sample hard butt frame 216:
// the hole was taken for the seam, 1.65 mm off at q 0.96). One image does
// not tell them apart: a butt joint with a second junction that could be
// the seam is ambiguous, not ok.
TEST(SeamQuality, AButtWithASecondCandidateGapIsAmbiguous) {
  constexpr double kSeamGapMm = 0.18, kHoleMm = 0.36;
  auto two_holes = [](double y) -> std::optional<double> {
    if (std::abs(y - 1.0) < 0.5 * kSeamGapMm) return std::nullopt;  // the seam
    if (std::abs(y + 1.5) < 0.5 * kHoleMm) return std::nullopt;     // a dropout
    return 0.0;
  };
  auto one_gap = [](double y) -> std::optional<double> {
    if (std::abs(y - 1.0) < 0.5 * kSeamGapMm) return std::nullopt;
    return 0.0;
  };
  SeamParams p;
  p.joint = JointType::kButt;
  SeamFeatures f;
  const SeamMeasurement m = measure_with(build(two_holes), p, &f);
  EXPECT_NEAR(f.runner_up_ratio, kSeamGapMm / kHoleMm, 0.1);
  EXPECT_EQ(m.status, SeamStatus::kLowQuality) << m.quality;
  const SeamMeasurement m1 = measure_with(build(one_gap), p);
  EXPECT_EQ(m1.status, SeamStatus::kOk) << m1.quality;
  EXPECT_NEAR(m1.p_S.y(), 1.0, kPitchMm);
}

// A butt junction without a step is a stretch without plate surface; a
// stretch as wide inside a plate's line (columns lost where the
// segmentation did not cut) is the same evidence. Here one plate, no
// mismatch: a speckle kink the segmentation cuts out (8 points at the
// plate's level, rising by less than 3 noise_ref, then one point in the
// gap's depth) and, 2.5 mm away, two columns lost inside the plate's line.
// Either could be the seam: not ok. Without the lost columns the kink alone
// stands (ok, at the kink): the rule is what refuses the pair.
TEST(SeamQuality, AButtHoleWithoutAStepCompetesWithColumnsLostInsideAPlate) {
  constexpr double kKinkY = -1.5, kLostY = 1.0;
  constexpr double kSpeckleMm = 0.012;  // the noisy sets' line scatter (about 0.8 noise_ref)
  constexpr unsigned kSeed = 1;         // a draw whose segmentation cuts the kink out
  // The seam point lies within the kink's 9 columns (0.225 mm) of its start.
  constexpr double kKinkTolMm = 9 * kPitchMm;
  const auto plate = [&](bool lost) {
    return [=](double y) -> std::optional<double> {
      const double k = (y - kKinkY) / kPitchMm;  // columns into the kink
      if (k > -0.5 && k < 7.5) return 0.005 * std::round(k);
      if (k > 7.5 && k < 8.5) return 0.09;
      if (lost && std::abs(y - kLostY) < kPitchMm) return std::nullopt;
      return 0.0;
    };
  };
  SeamParams p;
  p.joint = JointType::kButt;
  SeamFeatures f;
  const SeamMeasurement alone = measure_with(build(plate(false), kSpeckleMm, kSeed), p, &f);
  ASSERT_EQ(alone.status, SeamStatus::kOk) << alone.quality;
  EXPECT_NEAR(alone.p_S.y(), kKinkY + 0.5 * kKinkTolMm, kKinkTolMm);
  EXPECT_EQ(f.runner_up_ratio, 0.0);
  const SeamMeasurement both = measure_with(build(plate(true), kSpeckleMm, kSeed), p, &f);
  EXPECT_EQ(both.status, SeamStatus::kLowQuality) << both.quality;
  EXPECT_GE(f.runner_up_ratio, 0.5);  // q_unique is 0 from half the chosen junction's width on
}

// A butt plate whose range begins with points off its own line (more than
// trim_outliers gives up: the segmentation's split seven columns early) has
// an uncertain end: the seam may lie anywhere along them. A pure step of
// 0.2 mm; the lower plate's range also holds the upper plate's last 7
// columns, which the upper plate's range leaves out (as on a rough
// cross-render frame), here read midway between the plates' levels (a
// smeared corner: on neither line, so resolve_overlap keeps them where
// they are). Split at the edge, the step is ok there.
TEST(SeamQuality, AButtPlateEndOffItsOwnLineIsUncertain) {
  constexpr double kStepMm = 0.2;
  constexpr int kEarly = 7;  // columns of the upper plate in the lower plate's range only
  constexpr int kOverlap = 3;
  constexpr double kSpeckleMm = 0.018;  // the rough frame's segment RMS
  constexpr unsigned kSeed = 1;
  const auto measure_split = [&](int early, int overlap) {
    const double mid_from = -(early + overlap) * kPitchMm;
    auto step = [&](double y) -> std::optional<double> {
      return y < mid_from ? 0.0 : y < 0.0 ? 0.5 * kStepMm : kStepMm;
    };
    const Built b = build(step, kSpeckleMm, kSeed, -6.0 + 0.0125);
    int edge = 0;  // the lower plate's first point
    while (b.profile.y_mm[static_cast<std::size_t>(edge)] < 0.0) ++edge;
    SegmentList sl;
    sl.count = 2;
    // The ranges overlap by `overlap` points (trim_outliers takes them off
    // the lower plate), the upper plate's ending `early` points short.
    sl.seg[0] = fit_segment(b.profile, 0, edge - 1 - early);
    // The lower plate's line from its own points (the segmentation's
    // refit leaves outliers out), its range from the early start.
    Segment& lower = sl.seg[1];
    lower = fit_segment(b.profile, edge, b.profile.count - 1);
    lower.first = edge - early - overlap;
    lower.start = lower.project(b.profile.yz(lower.first));
    SeamParams p;
    p.joint = JointType::kButt;
    return measure_seam(b.profile, sl, LaserPlane{}, p);
  };
  const SeamMeasurement clean = measure_split(0, 0);
  ASSERT_EQ(clean.status, SeamStatus::kOk) << clean.quality;
  EXPECT_NEAR(clean.p_S.y(), 0.0, kPitchMm);
  const SeamMeasurement early = measure_split(kEarly, kOverlap);
  EXPECT_EQ(early.status, SeamStatus::kLowQuality) << early.quality << " at y " << early.p_S.y();
}

// A pure step whose plates the stripe runs on between (no column lost: a
// lit step face's column kept) is located only by the plates' offset. A
// 0.05 mm step under speckle of 0.017 mm RMS (the noisy sets' worst line
// RMS): split 15 columns past the step (as the segmentation did out of
// sample: 0.38 mm off at q 0.79), the plates' fit cannot tell the split from
// the step within the 4 columns (0.1 mm) a seam may be off, and the frame is
// refused (split_doubt_mm); a 0.2 mm step split there is located within a column.
TEST(SeamQuality, AContiguousSplitFarFromASmallStepCannotPlaceTheSeam) {
  constexpr double kSpeckleMm = 0.017;
  constexpr int kLate = 15;                      // columns of the +y plate in the -y plate's range
  constexpr double kY0 = -6.0 + 0.5 * kPitchMm;  // samples between columns' centres: no point at 0
  const auto measure_split = [&](double step_mm, int late, SeamFeatures* f) {
    const std::vector<double> noise = correlated_noise(kSpeckleMm, 3);
    auto z = [&](double y) -> std::optional<double> {
      return (y < 0.0 ? 0.0 : step_mm) + noise[static_cast<std::size_t>(sample_index(y, kY0))];
    };
    const Built b = build(z, 0.0, 1, kY0);
    int edge = 0;  // the +y plate's first point
    while (b.profile.y_mm[static_cast<std::size_t>(edge)] < 0.0) ++edge;
    SegmentList sl;
    sl.count = 2;
    sl.seg[0] = fit_segment(b.profile, 0, edge - 1 + late);
    sl.seg[1] = fit_segment(b.profile, edge + late, b.profile.count - 1);
    SeamParams p;
    p.joint = JointType::kButt;
    return measure_seam(b.profile, sl, LaserPlane{}, p, f);
  };
  SeamFeatures f;
  const SeamMeasurement late = measure_split(0.05, kLate, &f);
  EXPECT_EQ(late.status, SeamStatus::kLowQuality)
      << late.quality << " at y " << late.p_S.y() << " geometry " << f.q_geometry;
  const SeamMeasurement placed = measure_split(0.2, 0, &f);
  ASSERT_EQ(placed.status, SeamStatus::kOk)
      << placed.quality << " geometry " << f.q_geometry << " fit " << f.q_fit << " support "
      << f.q_support << " unique " << f.q_unique << " coverage " << f.q_coverage << " direction "
      << f.q_direction;
  EXPECT_NEAR(placed.p_S.y(), 0.0, kPitchMm);
}

// A butt frame with a hole without a step (a 0.5 mm dropout on a flat
// plate) and, inside one plate's line 4.5 mm away, a 0.04 mm step across one
// lost column that the segmentation does not cut (below its merge RMS) and
// 24-point means cannot tell from speckle: the step is the seam's signature
// the hole lacks, the two are equal candidates and the frame is refused
// (inner_step_long_mm; a tilted hard frame out of sample took the hole,
// 6.4 mm off at q 0.63). Without the step the hole is the only candidate.
TEST(SeamQuality, AButtHoleCompetesWithASmallStepInsideAPlate) {
  constexpr double kHoleY = 3.0, kHoleMm = 0.5, kStepY = -1.5, kStepMm = 0.04;
  constexpr double kSpeckleMm = 0.012;  // the noisy sets' line scatter
  const auto frame = [&](double step_mm) {
    const std::vector<double> noise = correlated_noise(kSpeckleMm, 5);
    return [=](double y) -> std::optional<double> {
      if (std::abs(y - kHoleY) < kHoleMm / 2) return std::nullopt;
      if (std::abs(y - kStepY) < 0.5 * kPitchMm) return std::nullopt;
      return (y > kStepY ? step_mm : 0.0) + noise[static_cast<std::size_t>(sample_index(y))];
    };
  };
  SeamParams p;
  p.joint = JointType::kButt;
  SeamFeatures f;
  const SeamMeasurement hole = measure_with(build(frame(0.0)), p, &f);
  ASSERT_EQ(hole.status, SeamStatus::kOk) << hole.quality;
  EXPECT_NEAR(hole.p_S.y(), kHoleY, kPitchMm);
  const Built both = build(frame(kStepMm));
  const SeamMeasurement m = measure_with(both, p, &f);
  EXPECT_EQ(m.status, SeamStatus::kLowQuality)
      << m.quality << " at y " << m.p_S.y() << " segments " << both.segments.count;
  EXPECT_GE(f.runner_up_ratio, 0.5);  // q_unique is 0 from half the chosen junction's score on
  EXPECT_NEAR(f.inner_step_mm, kStepMm, 0.5 * kStepMm);
}

// Light deep in a butt gap beside an edge that lies flat (a ghost or
// spatter 0.8 mm under the plates over the +y plate's first 6 columns,
// which the plate then lacks: the gap read 0.15 mm too wide) is no wall: a
// wall runs down along the plates' normal, so its points reach farther down
// than across; a flat run scores as gap clutter and the frame is refused
// (WallRun; a tilted hard frame out of sample, 0.12 mm off at q 0.73). The
// same points running down (a wall: 0.5 mm down over 3 columns) are
// accepted.
TEST(SeamQuality, FlatLightDeepInAButtGapBesideAnEdgeIsNoWall) {
  constexpr double kHalfGapMm = 0.25, kMismatchMm = 0.3, kDepthMm = 0.8;
  constexpr int kRunColumns = 6;
  constexpr double kSpeckleMm = 0.005;
  const double run_end = kHalfGapMm + kRunColumns * kPitchMm;
  const auto frame = [&](bool flat) {
    const std::vector<double> noise = correlated_noise(kSpeckleMm, 9);
    return [=](double y) -> std::optional<double> {
      const double e = noise[static_cast<std::size_t>(sample_index(y))];
      if (y < -kHalfGapMm) return e;
      if (y < kHalfGapMm) return std::nullopt;
      if (flat && y < run_end) return kMismatchMm + kDepthMm + e;
      // The wall: down from the +y plate's edge, 0.25 mm a column.
      if (!flat && y < kHalfGapMm + 3 * kPitchMm)
        return kMismatchMm + 0.25 + 10.0 * (y - kHalfGapMm) + e;
      if (!flat && y < run_end) return std::nullopt;
      return kMismatchMm + e;
    };
  };
  SeamParams p;
  p.joint = JointType::kButt;
  SeamFeatures f;
  const SeamMeasurement flat = measure_with(build(frame(true)), p, &f);
  EXPECT_EQ(flat.status, SeamStatus::kLowQuality)
      << flat.quality << " at y " << flat.p_S.y() << " clutter " << f.gap_clutter_points;
  EXPECT_GT(f.gap_clutter_points, p.max_gap_clutter_points);
  const SeamMeasurement wall = measure_with(build(frame(false)), p, &f);
  EXPECT_LE(f.gap_clutter_points, 0.5) << wall.quality << " at y " << wall.p_S.y();
}

// Two plates' ranges that overlap by more points than trim_outliers gives
// up (the segmentation's refit began the nearer plate's range 4 points
// before the lower plate's ends, as on a tilted noisy pure step out of
// sample: 0.10 mm off at q 0.99) share none: the overlap's points go to the
// line they lie on (resolve_overlap). The pure step of
// ATiltedPureStepWithTheLowerEdgeHiddenHasGapZero at -16.6 deg (the +y
// plate 0.2 mm nearer) is then measured within a column of its seam.
TEST(SeamQuality, OverlappingButtPlateRangesShareNoPoint) {
  constexpr int kOverlap = 4;
  constexpr double kSpeckleMm = 0.008;  // a noisy frame's line RMS
  const double a = -16.6 * M_PI / 180.0, step = 0.2;
  const Eigen::Vector2d t(std::cos(a), std::sin(a));
  const Eigen::Vector2d n = Eigen::Vector2d(std::sin(a), -std::cos(a));  // towards the sensor
  const Eigen::Vector2d e(0.0, 0.0), foot = e - step * n;
  const auto z = [&](double y) -> std::optional<double> {
    if (y >= e.x()) return e.y() + (y - e.x()) * t.y() / t.x();
    return foot.y() + (y - foot.x()) * t.y() / t.x();
  };
  const Built b = build(z, kSpeckleMm, 2, -6.0 + 0.0125);
  int edge = 0;  // the nearer plate's first point
  while (b.profile.y_mm[static_cast<std::size_t>(edge)] < 0.0) ++edge;
  SegmentList sl;
  sl.count = 2;
  sl.seg[0] = fit_segment(b.profile, 0, edge - 1);
  Segment& upper = sl.seg[1];
  upper = fit_segment(b.profile, edge, b.profile.count - 1);
  upper.first = edge - kOverlap;
  upper.start = upper.project(b.profile.yz(upper.first));
  SeamParams p;
  p.joint = JointType::kButt;
  const SeamMeasurement m = measure_seam(b.profile, sl, LaserPlane{}, p);
  const Eigen::Vector2d seam = 0.5 * (e + foot);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality << " at y " << m.p_S.y();
  EXPECT_NEAR(m.p_S.y(), seam.x(), kPitchMm);
  EXPECT_NEAR(m.p_S.z(), seam.y(), kPitchMm);
}

// The same two holes under a search window (tracking's cue): centred near
// either one, the window takes that one as the seam, alone (the other is no
// competitor, q_unique 1); a window over neither finds no seam; a bad
// window is an error with a reason. Fails without the window (the first
// assertion: the pair is ambiguous there).
TEST(SeamWindow, PicksEachOfTwoButtJunctions) {
  constexpr double kSeamGapMm = 0.18, kHoleMm = 0.36;
  constexpr double kSeamYMm = 1.0, kHoleYMm = -1.5;
  constexpr double kHalfWidthMm = 1.0;
  constexpr double kCentreOffsetMm = 0.3;  // the window need not be centred on the junction
  auto two_holes = [](double y) -> std::optional<double> {
    if (std::abs(y - kSeamYMm) < 0.5 * kSeamGapMm) return std::nullopt;
    if (std::abs(y - kHoleYMm) < 0.5 * kHoleMm) return std::nullopt;
    return 0.0;
  };
  const Built b = build(two_holes);
  SeamParams p;
  p.joint = JointType::kButt;
  ASSERT_EQ(measure_with(b, p).status, SeamStatus::kLowQuality);
  for (const double y : {kSeamYMm, kHoleYMm}) {
    for (const double off : {-kCentreOffsetMm, kCentreOffsetMm}) {
      const SeamWindow w{y + off, kHalfWidthMm};
      SeamFeatures f;
      const SeamMeasurement m = measure_seam(b.profile, b.segments, LaserPlane{}, p, &f, &w);
      ASSERT_EQ(m.status, SeamStatus::kOk) << "window at " << w.center_y_mm << " q " << m.quality;
      EXPECT_NEAR(m.p_S.y(), y, kPitchMm);
      EXPECT_NEAR(m.gap_mm, y == kSeamYMm ? kSeamGapMm : kHoleMm, 2.0 * kPitchMm);
      EXPECT_EQ(f.q_unique, 1.0) << "the junction outside the window is no competitor";
    }
  }
  const SeamWindow empty{4.0, kHalfWidthMm};
  EXPECT_EQ(measure_seam(b.profile, b.segments, LaserPlane{}, p, nullptr, &empty).status,
            SeamStatus::kNoSeam);
  for (const SeamWindow bad : {SeamWindow{0.0, 0.0}, SeamWindow{0.0, -1.0},
                               SeamWindow{std::nan(""), 1.0}, SeamWindow{0.0, INFINITY}}) {
    EXPECT_FALSE(bad.valid());
    EXPECT_NE(bad.validate().find("search window"), std::string::npos);
    EXPECT_EQ(measure_seam(b.profile, b.segments, LaserPlane{}, p, nullptr, &bad).status,
              SeamStatus::kError);
  }
  EXPECT_TRUE(SeamWindow{}.validate().empty());
}

// A tracker's prior (SeamWindow::expected_gap_mm, center_sigma_mm): a
// dropout beside a butt gap widens the dark stretch; the prior tells which
// end is the gap's edge, on either side; a prediction that cannot tell, or
// a stretch whose midpoint fits, gives low_quality.
TEST(SeamWindow, TheTracksGapTellsTheGapFromADropoutBesideIt) {
  constexpr double kSeamYMm = 0.4, kGapMm = 0.2, kDropoutMm = 0.5;
  constexpr double kSigmaMm = 0.02;     // the track's prediction
  constexpr double kMismatchMm = 0.05;  // the +y plate lies deeper
  for (const int side : {-1, +1}) {
    // The dropout lies on the -y (side -1) or +y plate, next to the gap.
    auto z = [&](double y) -> std::optional<double> {
      const double d = y - kSeamYMm;
      if (std::abs(d) < 0.5 * kGapMm) return std::nullopt;
      const double near = side * d;  // > 0 on the dropout's side
      if (near >= 0.5 * kGapMm && near < 0.5 * kGapMm + kDropoutMm) return std::nullopt;
      return d > 0.0 ? kMismatchMm : 0.0;
    };
    const Built b = build(z);
    SeamParams p;
    p.joint = JointType::kButt;
    p.max_gap_mm = 1.0;
    // Without the prior the stretch's midpoint is the seam (within the
    // joint's specification): off by half the dropout.
    const SeamMeasurement plain = measure_with(b, p);
    ASSERT_EQ(plain.status, SeamStatus::kOk);
    EXPECT_NEAR(plain.p_S.y(), kSeamYMm + side * 0.5 * kDropoutMm, kPitchMm);
    // With it, the seam and its gap come back, the mismatch kept.
    SeamWindow w{kSeamYMm + 0.5 * kSigmaMm, 1.0};
    w.expected_gap_mm = kGapMm;
    w.center_sigma_mm = kSigmaMm;
    SeamFeatures f;
    const SeamMeasurement m = measure_seam(b.profile, b.segments, LaserPlane{}, p, &f, &w);
    ASSERT_EQ(m.status, SeamStatus::kOk) << "side " << side << " q " << m.quality;
    EXPECT_TRUE(f.gap_from_track);
    EXPECT_NEAR(m.p_S.y(), kSeamYMm, kPitchMm) << "side " << side;
    EXPECT_NEAR(m.p_S.z(), 0.5 * kMismatchMm, kExactTolMm) << "side " << side;
    EXPECT_DOUBLE_EQ(m.gap_mm, kGapMm);
    EXPECT_NEAR(m.mismatch_mm, kMismatchMm, kExactTolMm);
    EXPECT_NEAR(f.q_geometry, SeamWindow::kPriorQuality, 1e-9);
    // A prediction too loose to tell the readings apart: low_quality.
    SeamWindow loose = w;
    loose.center_sigma_mm = kDropoutMm;
    const SeamMeasurement l = measure_seam(b.profile, b.segments, LaserPlane{}, p, &f, &loose);
    EXPECT_EQ(l.status, SeamStatus::kLowQuality);
    EXPECT_FALSE(f.gap_from_track);
    // A prediction at the stretch's midpoint (the gap itself widened): the
    // stretch is not the track's gap either way: low_quality.
    SeamWindow mid = w;
    mid.center_y_mm = plain.p_S.y();
    EXPECT_EQ(measure_seam(b.profile, b.segments, LaserPlane{}, p, nullptr, &mid).status,
              SeamStatus::kLowQuality);
  }
  // The gap as the track knows it: measured as without the prior.
  auto plain_gap = [&](double y) -> std::optional<double> {
    if (std::abs(y - kSeamYMm) < 0.5 * kGapMm) return std::nullopt;
    return 0.0;
  };
  const Built g = build(plain_gap);
  SeamParams p;
  p.joint = JointType::kButt;
  SeamWindow w{kSeamYMm, 1.0};
  w.expected_gap_mm = kGapMm;
  w.center_sigma_mm = kSigmaMm;
  SeamFeatures f;
  const SeamMeasurement with = measure_seam(g.profile, g.segments, LaserPlane{}, p, &f, &w);
  const SeamMeasurement without = measure_with(g, p);
  EXPECT_FALSE(f.gap_from_track);
  EXPECT_EQ(with.status, SeamStatus::kOk);
  EXPECT_EQ(with.p_S, without.p_S);
  EXPECT_EQ(with.gap_mm, without.gap_mm);
  // Bad priors are errors that say which field.
  SeamWindow bad = w;
  bad.center_sigma_mm = -1.0;
  EXPECT_NE(bad.validate().find("sigma"), std::string::npos);
  EXPECT_EQ(measure_seam(g.profile, g.segments, LaserPlane{}, p, nullptr, &bad).status,
            SeamStatus::kError);
  bad = w;
  bad.expected_gap_mm = std::nan("");
  EXPECT_NE(bad.validate().find("expected gap"), std::string::npos);
  EXPECT_FALSE(bad.valid());
}

// A stretch narrower than the track's gap beyond its tolerance
// (SeamWindow::kPriorGapTolMm plus a tenth of the gap) is not the gap: a
// pure step read where the track measured a 0.4 mm gap (a ghost taken for
// the other plate) is low_quality with the prior, ok without it and with a
// prior of the step's own gap, or of a gap within the tolerance.
TEST(SeamWindow, AStepReadWhereTheTracksGapIsIsRefused) {
  constexpr double kSeamYMm = 0.4, kMismatchMm = 0.2, kTrackGapMm = 0.4;
  constexpr double kSigmaMm = 0.03;
  const auto z = [&](double y) -> std::optional<double> {
    const double d = y - kSeamYMm;
    if (std::abs(d) < 0.5 * kPitchMm) return std::nullopt;  // the step's column
    return d > 0.0 ? kMismatchMm : 0.0;
  };
  const Built b = build(z);
  SeamParams p;
  p.joint = JointType::kButt;
  const SeamMeasurement plain = measure_with(b, p);
  ASSERT_EQ(plain.status, SeamStatus::kOk) << plain.quality;
  EXPECT_LT(plain.gap_mm, kPitchMm);
  const auto with_gap = [&](double gap_mm, SeamFeatures* f) {
    SeamWindow w{kSeamYMm, 1.0};
    w.expected_gap_mm = gap_mm;
    w.center_sigma_mm = kSigmaMm;
    return measure_seam(b.profile, b.segments, LaserPlane{}, p, f, &w);
  };
  SeamFeatures f;
  const SeamMeasurement m = with_gap(kTrackGapMm, &f);
  EXPECT_EQ(m.status, SeamStatus::kLowQuality) << m.quality;
  EXPECT_EQ(f.butt_geometry.track, 0.0);
  EXPECT_NEAR(m.p_S.y(), plain.p_S.y(), kExactTolMm) << "the values stay for the user";
  for (const double g : {0.0, 0.5 * (SeamWindow::kPriorGapTolMm + 0.02)})
    EXPECT_EQ(with_gap(g, nullptr).status, SeamStatus::kOk) << "prior gap " << g;
}

// Where the track's prior confirms a butt seam (SeamFeatures::prior_confirms)
// the support is not squared and a stepped junction's uniqueness not either
// (SeamWindow::kPriorSupportPower, kPriorUniquePower): a stepped seam whose
// plates lost every other column beside it (a dropout's speckled edge) is
// refused alone and ok with the track's prior on it.
TEST(SeamWindow, ATrackThatConfirmsAButtSeamAcceptsItDespiteLostColumns) {
  constexpr double kSeamYMm = 0.4, kGapMm = 0.2, kMismatchMm = 0.08;
  constexpr double kLostMm = 0.75;  // every other column lost this far either side of the gap
  const auto z = [&](double y) -> std::optional<double> {
    const double d = y - kSeamYMm;
    if (std::abs(d) < 0.5 * kGapMm) return std::nullopt;
    if (std::abs(d) < 0.5 * kGapMm + kLostMm && (sample_index(y) % 2) != 0) return std::nullopt;
    return d > 0.0 ? kMismatchMm : 0.0;
  };
  const Built b = build(z);
  SeamParams p;
  p.joint = JointType::kButt;
  SeamFeatures f;
  const SeamMeasurement alone = measure_with(b, p, &f);
  EXPECT_EQ(alone.status, SeamStatus::kLowQuality) << alone.quality;
  EXPECT_FALSE(f.prior_confirms);
  SeamWindow w{kSeamYMm, 1.0};
  w.expected_gap_mm = kGapMm;
  w.center_sigma_mm = 0.03;
  const SeamMeasurement m = measure_seam(b.profile, b.segments, LaserPlane{}, p, &f, &w);
  EXPECT_TRUE(f.prior_confirms);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality << " support " << f.q_support;
  EXPECT_NEAR(m.p_S.y(), kSeamYMm, kPitchMm);
}

// A prior that is wrong must not make a wrong answer ok: the track's centre
// on a plausible false junction 0.4-0.9 mm off the seam (a scratch: a dark
// stretch as wide as the track's gap; a reflection: a stretch of the
// plate's light seen in front of it), on either side, beside a seam with and
// without a step. The answer with that prior is never ok farther than
// kWrongMm from the seam unless the same window without the prior gives
// that answer ok too (the frame's own evidence). Where the prior confirms
// the false junction (its stretch the track's gap, its midpoint the
// prediction), the seam still competes with it (a hole's q_unique keeps its
// square). Nearer, with less than a line's length (min_length_mm) of plate
// between the two dark stretches, the stretch holds both and the track's
// gap reads it (gap_from_track: the frame cannot tell a scratch from a
// dropout beside the gap, the prediction decides).
TEST(SeamWindow, APriorOnAFalseJunctionDoesNotMakeItOk) {
  constexpr double kSeamYMm = 0.4, kGapMm = 0.1;
  constexpr double kScratchMm = 0.11;    // as wide as the track's gap (within its tolerance)
  constexpr double kReflectionMm = 0.3;  // the stretch a reflection covers
  constexpr double kInFrontMm = 0.15;    // ...seen this much in front of the plate
  constexpr double kWrongMm = 0.1;       // the accuracy suites' silent-wrong bound
  constexpr double kSigmaMm = 0.03;      // the track's prediction (the [accuracy-track] lines')
  int confirmed = 0, cases = 0;
  for (const double mismatch : {0.0, 0.08}) {
    for (const bool reflection : {false, true}) {
      for (const double off : {0.4, 0.65, 0.9}) {
        for (const int side : {-1, +1}) {
          const double yf = kSeamYMm + side * off;  // the false junction's middle
          const auto z = [&](double y) -> std::optional<double> {
            const double d = y - kSeamYMm;
            if (std::abs(d) < 0.5 * kGapMm) return std::nullopt;
            const double plate = d > 0.0 ? mismatch : 0.0;
            if (!reflection && std::abs(y - yf) < 0.5 * kScratchMm) return std::nullopt;
            if (reflection && std::abs(y - yf) < 0.5 * kReflectionMm) return plate - kInFrontMm;
            return plate;
          };
          const Built b = build(z);
          SeamParams p;
          p.joint = JointType::kButt;
          const SeamWindow plain{yf, 1.0};
          SeamWindow wrong = plain;
          wrong.expected_gap_mm = reflection ? kGapMm : kScratchMm;
          wrong.center_sigma_mm = kSigmaMm;
          SeamFeatures f;
          const SeamMeasurement mp =
              measure_seam(b.profile, b.segments, LaserPlane{}, p, nullptr, &plain);
          const SeamMeasurement mw =
              measure_seam(b.profile, b.segments, LaserPlane{}, p, &f, &wrong);
          ++cases;
          if (f.prior_confirms) ++confirmed;
          if (mw.status == SeamStatus::kOk && std::abs(mw.p_S.y() - kSeamYMm) > kWrongMm) {
            const std::string what = "mismatch " + std::to_string(mismatch) + " reflection " +
                                     std::to_string(reflection) + " off " +
                                     std::to_string(side * off);
            EXPECT_EQ(mp.status, SeamStatus::kOk) << what << ": ok only with the wrong prior";
            EXPECT_NEAR(mp.p_S.y(), mw.p_S.y(), kPitchMm) << what;
          }
        }
      }
    }
  }
  EXPECT_GT(confirmed, 0) << "of " << cases << ": the prior never confirmed a false junction";
}

// Fillet: two concave corners (a W), the window picks each; the other
// corner would otherwise tie with it. (Two of the W's four faces explain
// half its points: q_coverage keeps either corner from being ok, so only
// the choice is checked here.)
TEST(SeamWindow, PicksEachOfTwoFilletCorners) {
  constexpr double kCornerYMm = 2.0, kCornerZMm = 1.0;
  constexpr double kHalfWidthMm = 1.0;
  auto w_shape = [](double y) -> std::optional<double> {
    return kCornerZMm - std::abs(std::abs(y) - kCornerYMm);
  };
  const Built b = build(w_shape);
  SeamParams p;
  p.joint = JointType::kFillet;
  for (const double y : {-kCornerYMm, kCornerYMm}) {
    const SeamWindow w{y + 0.2, kHalfWidthMm};
    SeamFeatures f;
    const SeamMeasurement m = measure_seam(b.profile, b.segments, LaserPlane{}, p, &f, &w);
    ASSERT_TRUE(m.status == SeamStatus::kOk || m.status == SeamStatus::kLowQuality)
        << "window at " << w.center_y_mm << ": " << to_string(m.status);
    EXPECT_NEAR(m.p_S.y(), y, kExactTolMm);
    EXPECT_NEAR(m.p_S.z(), kCornerZMm, kExactTolMm);
    EXPECT_EQ(f.runner_up_ratio, 0.0) << "no competitor inside the window";
  }
  // Without the window the two corners compete (equal scores, but for the
  // faces' sampled lengths: a column or two).
  constexpr double kTieTol = 0.05;
  SeamFeatures f;
  measure_with(b, p, &f);
  EXPECT_NEAR(f.runner_up_ratio, 1.0, kTieTol);
}

TEST(SeamFeatures, FilletRefusesAFaceBehindTheOther) {
  // A fillet whose steep wall (slope -3 from the corner at y 0) is dark; in
  // its place a mirror image of the stripe in the shiny wall: a line from
  // 0.54 mm behind the corner, sloping down at 0.56, which crosses face a's
  // line 0.5 mm past the corner. Its points lie behind face a (the camera
  // cannot see them through the plate): it is no face, and the corner is
  // not reported ok there (paired, 0.5 mm and about 20 deg off).
  constexpr double kSlopeA = 0.55, kGhostDepthMm = 0.54, kGhostSlope = -0.56;
  auto z = [&](double y) -> std::optional<double> {
    if (y <= 0.0) return 1.0 + kSlopeA * y;                              // face a
    if (y < 0.09) return std::nullopt;                                   // the dark wall
    if (y < 1.6) return 1.0 + kGhostDepthMm + kGhostSlope * (y - 0.09);  // the image
    return std::nullopt;
  };
  const Built b = build(z);
  SeamParams p;
  p.joint = JointType::kFillet;
  const SeamMeasurement m = measure_with(b, p);
  EXPECT_NE(m.status, SeamStatus::kOk)
      << "the wall is not seen: the corner is not confirmed; at " << m.p_S.y() << " " << m.p_S.z();
}

TEST(SeamQuality, CollinearPiecesOfAFaceGiveItsDirection) {
  // Fillet faces at +-45 deg; the -y face is cut 0.5 mm before the corner by
  // a reflection 0.3 mm off the face (12 columns): the piece at the corner
  // alone is short. With noise, alpha from that piece alone is worse.
  constexpr double kNoiseMm = 0.01;
  constexpr int kTrials = 16;
  auto z = [](double y) -> std::optional<double> {
    const double face = 0.5 - std::abs(y - 0.3);
    if (y > -0.5 && y < -0.2) return face + 0.3;  // the reflection
    return face;
  };
  SeamParams p;
  p.joint = JointType::kFillet;
  double s2 = 0.0, s2_off = 0.0;
  for (int k = 0; k < kTrials; ++k) {
    const Built b = build(z, kNoiseMm, 300 + k);
    p.collinear_tol_deg = SeamParams{}.collinear_tol_deg;
    s2 += std::pow(measure_with(b, p).alpha_rad, 2);
    p.collinear_tol_deg = 0.0;
    s2_off += std::pow(measure_with(b, p).alpha_rad, 2);
  }
  const double rms_deg = std::sqrt(s2 / kTrials) * 180.0 / M_PI;
  const double rms_off_deg = std::sqrt(s2_off / kTrials) * 180.0 / M_PI;
  EXPECT_LT(rms_deg, 0.6 * rms_off_deg) << rms_deg << " vs " << rms_off_deg;
}

TEST(SeamQuality, AShortFaceGivesAnUncertainAlpha) {
  // A fillet whose +y face shows only 8 columns (the rest in a dropout),
  // under noise: alpha is uncertain (q_direction), the point is not.
  constexpr double kNoiseMm = 0.012;
  auto z = [](double y) -> std::optional<double> {
    if (y > 0.3 + 8 * kPitchMm) return std::nullopt;
    return 0.5 - std::abs(y - 0.3);
  };
  const Built b = build(z, kNoiseMm, 11);
  SeamParams p;
  p.joint = JointType::kFillet;
  SeamFeatures f;
  const SeamMeasurement m = measure_with(b, p, &f);
  EXPECT_GT(f.alpha_sigma_deg, 2.0 * p.alpha_noise_ref_deg);
  EXPECT_LT(f.q_direction, 0.1);
  EXPECT_EQ(m.status, SeamStatus::kLowQuality);
  // Both faces long: certain.
  const Built full = build(
      [](double y) -> std::optional<double> { return 0.5 - std::abs(y - 0.3); }, kNoiseMm, 11);
  SeamFeatures ff;
  EXPECT_EQ(measure_with(full, p, &ff).status, SeamStatus::kOk);
  EXPECT_GT(ff.q_direction, 0.9);
  p.alpha_noise_ref_deg = 10.0;  // term off
  EXPECT_EQ(measure_with(b, p).status, SeamStatus::kOk);
}

TEST(SeamFeatures, SymmetricVGrooveAlphaUsesItsTopPlates) {
  // A symmetric V (60 deg opening, 0.3 mm root gap) under noise: the steep
  // faces' directions are noisier than the long top plates'; with the
  // symmetry the plates carry alpha.
  constexpr double kNoiseMm = 0.012;
  constexpr int kTrials = 16;
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0, g = 0.3;
  auto groove = [&](double asym_deg) {
    const double ha = half_open + asym_deg * M_PI / 180.0, hb = half_open;
    return [=](double y) -> std::optional<double> {
      if (std::abs(y) < g / 2) return std::nullopt;
      const double h = y < 0 ? ha : hb;
      if (std::abs(y) >= depth * std::tan(h) + g / 2) return 0.0;
      return depth - (std::abs(y) - g / 2) / std::tan(h);
    };
  };
  SeamParams p;
  p.joint = JointType::kVGroove;
  double s2_on = 0.0, s2_off = 0.0;
  const Built clean = build(groove(0.0));
  p.v_groove_symmetric = false;
  const double alpha_true = measure_with(clean, p).alpha_rad;
  for (int k = 0; k < kTrials; ++k) {
    const Built b = build(groove(0.0), kNoiseMm, 500 + k);
    p.v_groove_symmetric = true;
    s2_on += std::pow(measure_with(b, p).alpha_rad - alpha_true, 2);
    p.v_groove_symmetric = false;
    s2_off += std::pow(measure_with(b, p).alpha_rad - alpha_true, 2);
  }
  EXPECT_LT(std::sqrt(s2_on / kTrials), 0.6 * std::sqrt(s2_off / kTrials));
  // An asymmetric groove (one face 6 deg steeper): plates and faces
  // disagree beyond their uncertainty, the faces' bisector stands.
  const Built asym = build(groove(6.0));
  p.v_groove_symmetric = false;
  const double bisector = measure_with(asym, p).alpha_rad;
  p.v_groove_symmetric = true;
  EXPECT_NEAR(measure_with(asym, p).alpha_rad, bisector, 1e-9);
  EXPECT_GT(std::abs(bisector - alpha_true), 1.0 * M_PI / 180.0);
}

TEST(SeamQuality, NewParametersAreValidatedByName) {
  const auto reason = [](auto set) {
    SeamParams p;
    set(p);
    return p.validate();
  };
  EXPECT_NE(reason([](SeamParams& p) { p.max_gap_mm = 0.0; }).find("max_gap_mm"),
            std::string::npos);
  EXPECT_NE(reason([](SeamParams& p) {
              p.max_edge_missing_columns = -1.0;
            }).find("max_edge_missing_columns"),
            std::string::npos);
  EXPECT_NE(
      reason([](SeamParams& p) { p.max_gap_clutter_points = -1; }).find("max_gap_clutter_points"),
      std::string::npos);
  EXPECT_NE(reason([](SeamParams& p) { p.fit_scatter_factor = -0.5; }).find("fit_scatter_factor"),
            std::string::npos);
  EXPECT_NE(reason([](SeamParams& p) { p.collinear_tol_deg = 60.0; }).find("collinear_tol_deg"),
            std::string::npos);
  EXPECT_NE(reason([](SeamParams& p) { p.alpha_noise_ref_deg = 0.0; }).find("alpha_noise_ref_deg"),
            std::string::npos);
  EXPECT_TRUE(SeamParams{}.validate().empty());
}

TEST(SeamWindow, TheTracksRootHeightSetsTheVGroovesRootDepth) {
  // A 60 deg V with a 0.21 mm root gap whose edges lie between two samples:
  // the faces' last points stop 0.0025 mm short of the edges, and with no
  // light to read (peak and width unknown) the ends are taken half a column
  // beyond them: the root 0.0075 mm too far out on each side, too high.
  const double depth = 1.5, half_open = 30.0 * M_PI / 180.0, g = 0.21;
  const auto vg = v_groove_z(depth, half_open, g);
  const Built b = build(vg);
  SeamParams p;
  p.joint = JointType::kVGroove;
  // The root's true height above the faces' intersection.
  const double h_true = 0.5 * g / std::tan(half_open);
  SeamFeatures f;
  const SeamMeasurement plain = measure_with(b, p, &f);
  ASSERT_EQ(plain.status, SeamStatus::kOk);
  const double plain_err = std::abs(plain.p_S.z() - depth);
  EXPECT_GT(plain_err, 0.008);  // the half column's bias along the face
  EXPECT_NEAR(f.root_height_mm, h_true + plain_err, kExactTolMm);
  EXPECT_FALSE(f.root_from_track);
  // The track's height (its sigma a third of a frame's): the root comes back
  // to within its error.
  constexpr double kFrameSigmaMm = 0.010, kTrackSigmaMm = 0.0033;
  SeamWindow w{0.0, 1.0};
  w.expected_root_height_mm = h_true;
  w.root_height_sigma_mm = kTrackSigmaMm;
  w.frame_root_sigma_mm = kFrameSigmaMm;
  ASSERT_TRUE(w.validate().empty());
  const SeamMeasurement m = measure_seam(b.profile, b.segments, LaserPlane{}, p, &f, &w);
  ASSERT_EQ(m.status, SeamStatus::kOk);
  EXPECT_TRUE(f.root_from_track);
  EXPECT_NEAR(f.root_height_mm, h_true + plain_err, kExactTolMm);  // the frame's own, reported
  const double weight = 1.0 / (1.0 + std::pow(kFrameSigmaMm / kTrackSigmaMm, 2));
  EXPECT_NEAR(std::abs(m.p_S.z() - depth), weight * plain_err, kExactTolMm);
  EXPECT_LT(std::abs(m.p_S.z() - depth), 0.15 * plain_err);
  EXPECT_NEAR(m.p_S.y(), 0.0, kExactTolMm);
  // A track whose root lies farther than kPriorSigmas of the combined sigma
  // from the frame's: one frame cannot tell which is right: low_quality.
  SeamWindow off = w;
  off.expected_root_height_mm =
      f.root_height_mm - 1.2 * SeamWindow::kPriorSigmas * std::hypot(kFrameSigmaMm, kTrackSigmaMm);
  const SeamMeasurement o = measure_seam(b.profile, b.segments, LaserPlane{}, p, &f, &off);
  EXPECT_EQ(o.status, SeamStatus::kLowQuality);
  EXPECT_TRUE(f.root_against_track);
  EXPECT_FALSE(f.root_from_track);
  EXPECT_DOUBLE_EQ(f.q_geometry, 0.0);
  // Bad priors are refused by name.
  SeamWindow bad = w;
  bad.frame_root_sigma_mm = -0.01;
  EXPECT_NE(bad.validate().find("frame root height sigma"), std::string::npos) << bad.validate();
  bad = w;
  bad.expected_root_height_mm = std::nan("");
  EXPECT_FALSE(bad.valid());
  EXPECT_NE(bad.validate().find("expected root height"), std::string::npos) << bad.validate();
}

}  // namespace
}  // namespace seamtrack::vision
