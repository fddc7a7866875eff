// Tests of the synthetic stripe renderer: exact ground truth,
// image/truth agreement, determinism, rolling readout, refusal of bad input.
#include "seamtrack/sim/render.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>

#include "seamtrack/core/config.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/sim/ground_truth.hpp"
#include "seamtrack/sim/workpiece.hpp"

namespace seamtrack::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kRowTolPx = 1e-3;       // GT row vs analytic projection (sim/README.md)
constexpr double kPointTolMm = 1e-6;     // seam point vs analytic (sim/README.md)
constexpr double kAlphaTolRad = 1e-6;    // alpha vs analytic (sim/README.md)
constexpr double kCentroidTolPx = 0.02;  // intensity centroid vs GT row (sim/README.md)
constexpr double kOnPlaneTolMm = 1e-7;   // triangulated GT row lies on the surface
constexpr double kJsonTolPx = 1e-6;      // after the JSON round trip (rounded to 1e-7)
constexpr double kMinPeak8BitFs = 0.5;   // centroid check: well exposed at 8 bit
constexpr double kMinPeak12BitFs = 0.1;  // centroid check: dim stripes too at 12 bit

const std::string kSensorFile = std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml";

SensorModel sensor() {
  return load_sensor_model(kSensorFile);
}

Transform pose(const Eigen::Vector3d& t, double rot_x_rad, double rot_z_rad = 0.0) {
  Transform T = Transform::Identity();
  T.linear() = (Eigen::AngleAxisd(rot_x_rad, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(rot_z_rad, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();
  T.translation() = t;
  return T;
}

Scenario static_scenario(const Workpiece& w, const Transform& T_S_W) {
  Scenario sc;
  sc.name = "test";
  sc.workpiece = w;
  sc.placement.T_B_W = T_S_W;
  return sc;
}

// Independent analytic projection: the column-c point of the 3D line
// q + t d, by bisection on t using only SensorModel::project_S.
std::optional<double> analytic_row(const SensorModel& m, const Eigen::Vector3d& q,
                                   const Eigen::Vector3d& d, double c) {
  double lo = -30.0, hi = 30.0;
  auto u = [&](double t) { return m.project_S(q + t * d)->x() - c; };
  double f_lo = u(lo);
  if ((f_lo < 0) == (u(hi) < 0)) return std::nullopt;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    const double f = u(mid);
    if ((f < 0) == (f_lo < 0)) {
      lo = mid;
      f_lo = f;
    } else {
      hi = mid;
    }
  }
  return m.project_S(q + 0.5 * (lo + hi) * d)->y();
}

// ------------------------------------------------------------ geometry ---

// Given a flat plate (butt joint with no gap and no mismatch) at a known
// tilted and yawed pose, when rendered, then every column's row equals the
// analytic projection of the plate-plane / laser-plane line.
TEST(RenderGeometry, FlatPlateRowsEqualAnalyticProjection) {
  const SensorModel m = sensor();
  Workpiece w;
  w.joint = JointType::kButt;
  const Transform T_S_W = pose({0.0, 0.4, 0.8}, 12.0 * kDeg, 7.0 * kDeg);
  const RenderResult r = render(m, static_scenario(w, T_S_W));
  // Plate plane: through T_S_W's origin with normal z_W; laser plane x_S = 0.
  const Eigen::Vector3d n_plate = T_S_W.linear().col(2);
  const Eigen::Vector3d n_laser = m.laser_plane_S.n_S;
  const Eigen::Vector3d d = n_plate.cross(n_laser).normalized();
  // A point on both planes: solve in the y-z plane (x = 0).
  const Eigen::Vector3d p0 = T_S_W.translation();
  const double t = n_plate.dot(p0) / n_plate.z();
  const Eigen::Vector3d q(0.0, 0.0, t);
  int checked = 0;
  for (int c = 0; c < m.image.width; ++c) {
    const auto& row = r.truth.row[static_cast<std::size_t>(c)];
    ASSERT_TRUE(row.has_value()) << "column " << c;
    const auto expected = analytic_row(m, q, d, c);
    ASSERT_TRUE(expected.has_value());
    EXPECT_NEAR(*row, *expected, kRowTolPx) << "column " << c;
    // Second, independent path: triangulating the GT pixel lands on the plate.
    const auto p = m.triangulate({static_cast<double>(c), *row});
    ASSERT_TRUE(p.has_value());
    EXPECT_NEAR(n_plate.dot(*p - p0), 0.0, kOnPlaneTolMm) << "column " << c;
    ++checked;
  }
  EXPECT_EQ(checked, m.image.width);
}

struct JointCase {
  const char* name;
  Workpiece w;
  Eigen::Vector2d seam_yz;  // analytic seam point in W
  double alpha_offset_rad;  // alpha at zero rotation
  double gap, mismatch, width;
};

std::vector<JointCase> joint_cases() {
  std::vector<JointCase> cases;
  {
    Workpiece w;
    w.joint = JointType::kButt;
    w.gap_mm = 0.3;
    w.mismatch_mm = 0.25;
    cases.push_back({"butt", w, {0.0, 0.0}, 0.0, 0.3, 0.25, 0.0});
  }
  {
    Workpiece w;
    w.joint = JointType::kLap;
    w.step_mm = 1.5;
    cases.push_back({"lap", w, {0.0, 0.0}, 0.0, 0.0, 1.5, 0.0});
  }
  {
    Workpiece w;
    w.joint = JointType::kFillet;
    w.opening_angle_rad = 90.0 * kDeg;
    cases.push_back({"fillet", w, {0.0, 0.0}, 45.0 * kDeg, 0.0, 0.0, 0.0});
  }
  {
    Workpiece w;
    w.joint = JointType::kVGroove;
    w.opening_angle_rad = 60.0 * kDeg;
    w.depth_mm = 2.0;
    w.plate_thickness_mm = 3.0;
    w.gap_mm = 0.4;
    // width = gap + 2 depth tan(30 deg)
    cases.push_back({"v_groove", w, {0.0, 2.0}, 0.0, 0.4, 0.0, 0.4 + 4.0 * std::tan(30.0 * kDeg)});
  }
  return cases;
}

// Given each joint type rotated about x_S by a known angle, then p_S and
// alpha equal the analytic values (the seam's W point mapped into S).
TEST(RenderGeometry, SeamPointAndAlphaEqualAnalytic) {
  const SensorModel m = sensor();
  for (const JointCase& jc : joint_cases()) {
    for (double rot_deg : {-12.0, 0.0, 9.0}) {
      const double rot = rot_deg * kDeg;
      const double extra =
          jc.w.joint == JointType::kFillet ? -45.0 * kDeg : 0.0;  // face the sensor
      const Transform T_S_W = pose({0.0, 1.1, -0.6}, rot + extra);
      const RenderResult r = render(m, static_scenario(jc.w, T_S_W));
      const Eigen::Vector3d expected = T_S_W * Eigen::Vector3d(0.0, jc.seam_yz.x(), jc.seam_yz.y());
      const SeamTruth& s = r.truth.seam;
      EXPECT_LT((s.p_S_mm - expected).norm(), kPointTolMm) << jc.name << " rot " << rot_deg;
      EXPECT_NEAR(s.alpha_rad, rot + extra + jc.alpha_offset_rad, kAlphaTolRad)
          << jc.name << " rot " << rot_deg;
      EXPECT_NEAR(s.gap_mm, jc.gap, kPointTolMm) << jc.name;
      EXPECT_NEAR(s.mismatch_mm, jc.mismatch, kPointTolMm) << jc.name;
      EXPECT_NEAR(s.width_mm, jc.width, kPointTolMm) << jc.name;
      EXPECT_TRUE(s.visible) << jc.name << " rot " << rot_deg;
      const auto uv = m.project_S(expected);
      EXPECT_NEAR(s.column, uv->x(), kRowTolPx) << jc.name;
      EXPECT_EQ(r.truth.joint, jc.w.joint);
    }
  }
}

// Given a yawed butt joint (seam not along x_S), then the seam point is
// where the seam line crosses the laser plane.
TEST(RenderGeometry, YawedSeamPointIsTheLinePlaneCrossing) {
  const SensorModel m = sensor();
  Workpiece w;
  w.joint = JointType::kButt;
  w.gap_mm = 0.2;
  const Transform T_S_W = pose({1.5, -0.7, 0.3}, 5.0 * kDeg, 20.0 * kDeg);
  const RenderResult r = render(m, static_scenario(w, T_S_W));
  const Eigen::Vector3d o = T_S_W.translation(), x = T_S_W.linear().col(0);
  const Eigen::Vector3d expected = o - (o.x() / x.x()) * x;
  EXPECT_LT((r.truth.seam.p_S_mm - expected).norm(), kPointTolMm);
  EXPECT_NEAR(r.truth.seam.p_S_mm.x(), 0.0, kPointTolMm);
}

// place_seam_T_S_W puts the seam exactly where asked.
TEST(RenderGeometry, PlacementPutsTheSeamWhereAsked) {
  const SensorModel m = sensor();
  for (const JointCase& jc : joint_cases()) {
    const Eigen::Vector3d p(0.0, -2.0, 1.2);
    const double alpha = -8.0 * kDeg;
    const RenderResult r = render(m, static_scenario(jc.w, place_seam_T_S_W(jc.w, p, alpha)));
    EXPECT_LT((r.truth.seam.p_S_mm - p).norm(), kPointTolMm) << jc.name;
    EXPECT_NEAR(r.truth.seam.alpha_rad, alpha, kAlphaTolRad) << jc.name;
  }
}

// The laser plane need not be x_S = 0: with a tilted plane the GT pixels
// still triangulate onto the surface.
TEST(RenderGeometry, TiltedLaserPlane) {
  SensorModel m = sensor();
  m.laser_plane_S.n_S = Eigen::Vector3d(std::cos(3.0 * kDeg), 0.0, std::sin(3.0 * kDeg));
  m.laser_plane_S.d_mm = 0.2;
  Workpiece w;
  w.joint = JointType::kVGroove;
  const Transform T_S_W = pose({0.0, 0.3, -1.0}, 4.0 * kDeg);
  const RenderResult r = render(m, static_scenario(w, T_S_W));
  int n = 0;
  const CrossSection xs = cross_section(w);
  for (int c = 0; c < m.image.width; ++c) {
    const auto& row = r.truth.row[static_cast<std::size_t>(c)];
    // A column that a face covers in part shows that part's centre row: not
    // on the surface at the column's centre.
    if (!row || r.truth.coverage[static_cast<std::size_t>(c)] < 1.0) continue;
    const Eigen::Vector3d p = *m.triangulate({static_cast<double>(c), *row});
    const Eigen::Vector3d p_W = T_S_W.inverse() * p;
    // Distance to the nearest cross-section segment in W's y-z plane.
    double best = 1e9;
    for (const auto& ch : xs.chains) {
      for (std::size_t i = 0; i + 1 < ch.points_yz.size(); ++i) {
        const Eigen::Vector2d a = ch.points_yz[i], b = ch.points_yz[i + 1], q = p_W.tail<2>();
        const double t = std::clamp((q - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
        best = std::min(best, (q - (a + t * (b - a))).norm());
      }
    }
    EXPECT_LT(best, kOnPlaneTolMm) << "column " << c;
    ++n;
  }
  EXPECT_GT(n, m.image.width / 2);
  EXPECT_NEAR(m.laser_plane_S.n_S.dot(r.truth.seam.p_S_mm), 0.2, kPointTolMm);
}

// ------------------------------------------------------------- image ---

// Column centroid of the rendered intensity around the GT row.
std::optional<double> centroid(const cv::Mat& im, int c, double row, double half_window) {
  double s = 0.0, sr = 0.0;
  const int r0 = std::max(0, static_cast<int>(std::floor(row - half_window)));
  const int r1 = std::min(im.rows - 1, static_cast<int>(std::ceil(row + half_window)));
  for (int r = r0; r <= r1; ++r) {
    const double v = im.type() == CV_8UC1 ? im.at<std::uint8_t>(r, c) : im.at<std::uint16_t>(r, c);
    s += v;
    sr += v * r;
  }
  if (s <= 0.0) return std::nullopt;
  return sr / s;
}

// Given noise-free, unsaturated images of every joint type, then each
// column's intensity centroid is within 0.02 px of the GT row.
TEST(RenderImage, CentroidAgreesWithTruth) {
  const SensorModel m = sensor();
  for (int bits : {8, 12}) {
    for (const JointCase& jc : joint_cases()) {
      const double extra = jc.w.joint == JointType::kFillet ? -45.0 * kDeg : 0.0;
      Scenario sc = static_scenario(jc.w, pose({0.0, 0.6, 0.4}, 6.0 * kDeg + extra));
      sc.options.bit_depth = bits;
      sc.options.stripe.sigma_px = 1.2;
      sc.options.stripe.peak_fs = 0.8;
      const RenderResult r = render(m, sc);
      // The window: 6 sigma of the stripe along the column (sigma_px is across
      // the stripe; along a column of slope s it is sigma_px sqrt(1 + s^2)).
      const double half_flat = 6.0 * sc.options.stripe.sigma_px;
      int checked = 0;
      double worst = 0.0;
      for (int c = 0; c < m.image.width; ++c) {
        const auto& row = r.truth.row[static_cast<std::size_t>(c)];
        if (!row || c == 0 || c + 1 == m.image.width) continue;
        // Skip columns with a second stripe in the window (e.g. at steps).
        bool crowded = false;
        for (const ExtraHit& e : r.truth.extra_hits) {
          if (std::abs(e.column - c) <= 1 && std::abs(e.row - *row) < 4 * half_flat) crowded = true;
        }
        for (int dc : {-1, 1}) {
          const auto& nb = r.truth.row[static_cast<std::size_t>(c + dc)];
          if (!nb || std::abs(*nb - *row) > 8.0) crowded = true;  // stripe ends or jumps
        }
        // 8-bit rounding of a dim, wide stripe (a wall lit at a grazing
        // angle) moves its centroid by up to ~0.03 px: 8-bit columns are
        // checked where the stripe is well exposed; 12-bit ones down to dim.
        const double min_peak = bits == 8 ? kMinPeak8BitFs : kMinPeak12BitFs;
        if (crowded || r.truth.peak_fs[static_cast<std::size_t>(c)] < min_peak) continue;
        const double slope = 0.5 * (*r.truth.row[static_cast<std::size_t>(c + 1)] -
                                    *r.truth.row[static_cast<std::size_t>(c - 1)]);
        const double half = half_flat * std::sqrt(1.0 + slope * slope);
        if (*row - half < -0.5 || *row + half > m.image.height - 0.5) continue;
        const auto cen = centroid(r.image, c, *row, half);
        ASSERT_TRUE(cen.has_value());
        worst = std::max(worst, std::abs(*cen - *row));
        EXPECT_NEAR(*cen, *row, kCentroidTolPx) << jc.name << " " << bits << " bit, column " << c;
        ++checked;
      }
      EXPECT_GT(checked, m.image.width / 2) << jc.name;
      RecordProperty(std::string(jc.name) + "_" + std::to_string(bits) + "bit_worst_px",
                     std::to_string(worst));
    }
  }
}

// Given a flat butt joint with a gap, seen square, when rendered, then each
// gap edge's column shows the covered part of its width only: its truth
// coverage is the part of the column on the plate's side of the edge
// (the edges at the analytic gap width, through the coverages) and its
// noise-free peak is the coverage times the full column's beside it.
TEST(RenderImage, EdgeColumnsIntegrateTheCoveredPartOfThePixel) {
  constexpr double kPeakRatioTol = 0.01;  // brightness varies little over a column
  constexpr double kGapTolMm = 0.002;     // a tenth of a column
  const SensorModel m = sensor();
  for (const double gap_mm : {0.1, 0.137, 0.21, 0.3}) {
    for (const double y_mm : {-0.4, 0.013, 0.52}) {
      Workpiece w;
      w.joint = JointType::kButt;
      w.gap_mm = gap_mm;
      w.mismatch_mm = 0.0;
      const RenderResult r = render(m, static_scenario(w, pose({0.0, y_mm, 0.0}, 0.0)));
      const GroundTruth& gt = r.truth;
      const int c_seam = static_cast<int>(std::lround(gt.seam.column));
      // The last full column left of the gap and the first right of it.
      int cl = c_seam, cr = c_seam;
      while (cl > 0 && !(gt.row[static_cast<std::size_t>(cl)] &&
                         gt.coverage[static_cast<std::size_t>(cl)] == 1.0))
        --cl;
      while (cr + 1 < m.image.width && !(gt.row[static_cast<std::size_t>(cr)] &&
                                         gt.coverage[static_cast<std::size_t>(cr)] == 1.0))
        ++cr;
      const auto partial = [&](int c) {
        return gt.row[static_cast<std::size_t>(c)] ? gt.coverage[static_cast<std::size_t>(c)] : 0.0;
      };
      const double fl = partial(cl + 1), fr = partial(cr - 1);
      for (const auto& [c, full] : {std::pair{cl + 1, cl}, std::pair{cr - 1, cr}}) {
        const double f = partial(c);
        if (f <= 0.0) continue;
        EXPECT_NEAR(
            gt.peak_fs[static_cast<std::size_t>(c)] / gt.peak_fs[static_cast<std::size_t>(full)], f,
            kPeakRatioTol)
            << "gap " << gap_mm << " y " << y_mm << " column " << c;
      }
      // Edges at cl + 0.5 + fl and cr - 0.5 - fr (columns); mm per column
      // from the two full columns' points.
      const double pitch_mm = (gt.p_S_mm[static_cast<std::size_t>(cr)]->y() -
                               gt.p_S_mm[static_cast<std::size_t>(cl)]->y()) /
                              (cr - cl);
      const double gap_cols = (cr - 0.5 - fr) - (cl + 0.5 + fl);
      EXPECT_NEAR(gap_cols * pitch_mm, gap_mm, kGapTolMm) << "gap " << gap_mm << " y " << y_mm;
    }
  }
}

Scenario noisy_scenario() {
  Workpiece w;
  w.joint = JointType::kVGroove;
  Scenario sc = static_scenario(w, pose({0.0, 0.5, 0.0}, 3.0 * kDeg));
  Artefacts& a = sc.options.artefacts;
  a.read_noise.enabled = a.shot_noise.enabled = a.speckle.enabled = a.background.enabled = true;
  a.background.glow_fs = 0.05;
  a.saturation.enabled = a.ghost.enabled = a.spatter.enabled = a.dropouts.enabled = true;
  a.dropouts.random_count = 2;
  return sc;
}

// Given the same scenario and seeds, then the images are byte-identical;
// a different frame index gives different noise, the same truth rows.
TEST(RenderImage, DeterministicBytes) {
  const SensorModel m = sensor();
  Scenario sc = noisy_scenario();
  const RenderResult a = render(m, sc);
  const RenderResult b = render(m, sc);
  ASSERT_EQ(a.image.size(), b.image.size());
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0.0);
  EXPECT_EQ(ground_truth_to_json(a.truth), ground_truth_to_json(b.truth));
  sc.options.frame_index = 1;
  const RenderResult c = render(m, sc);
  EXPECT_GT(cv::norm(a.image, c.image, cv::NORM_L1), 0.0);
  // A Renderer reused for several frames gives the same bytes as fresh ones.
  Renderer rr(m, noisy_scenario());
  cv::Mat im;
  rr.render_into(im);
  rr.set_frame_index(1);
  rr.render_into(im);
  EXPECT_EQ(cv::norm(im, c.image, cv::NORM_INF), 0.0);
}

// Noise is indexed by the full-frame pixel: an ROI image is the same region
// of the full image (read noise, background; no randomly placed artefacts).
TEST(RenderImage, RoiIsACutOfTheFullFrame) {
  const SensorModel m = sensor();
  Scenario sc = noisy_scenario();
  Artefacts& a = sc.options.artefacts;
  a.spatter.enabled = a.dropouts.enabled = a.ghost.enabled = false;
  a.background.glow_fs = 0.0;
  const RenderResult full = render(m, sc);
  sc.options.roi = Roi{96, 40, 256, 160};
  const RenderResult part = render(m, sc);
  ASSERT_EQ(part.image.cols, 256);
  ASSERT_EQ(part.image.rows, 160);
  EXPECT_EQ(cv::norm(part.image, full.image(cv::Rect(96, 40, 256, 160)), cv::NORM_INF), 0.0);
  // Truth stays full-frame: columns outside the ROI have no row.
  EXPECT_FALSE(part.truth.row[10].has_value());
  EXPECT_TRUE(part.truth.row[200].has_value());
  EXPECT_NEAR(*part.truth.row[200], *full.truth.row[200], 1e-12);
  // The same through set_roi on a full-frame renderer (a simulated camera).
  Renderer rr(m, [&] {
    Scenario s2 = sc;
    s2.options.roi.reset();
    return s2;
  }());
  cv::Mat im;
  rr.set_roi(Roi{96, 40, 256, 160});
  rr.render_into(im);
  EXPECT_EQ(cv::norm(im, part.image, cv::NORM_INF), 0.0);
  EXPECT_THROW(rr.set_roi(Roi{400, 0, 200, 10}), std::invalid_argument);
}

TEST(RenderImage, BitDepths) {
  const SensorModel m = sensor();
  for (int bits : {8, 10, 12}) {
    Scenario sc = noisy_scenario();
    sc.options.bit_depth = bits;
    const RenderResult r = render(m, sc);
    EXPECT_EQ(r.image.type(), bits == 8 ? CV_8UC1 : CV_16UC1);
    double lo = 0, hi = 0;
    cv::minMaxLoc(r.image, &lo, &hi);
    EXPECT_EQ(hi, (1 << bits) - 1) << "saturated core reaches full scale at " << bits << " bit";
  }
}

// Given a clean frame, then the stripe peak is what was asked and the
// background is dark (a real sensor's look: peak 150-250 of 255).
TEST(RenderImage, CleanStripeLevels) {
  const SensorModel m = sensor();
  Workpiece w;
  Scenario sc = static_scenario(w, pose({0.0, 0.0, 0.0}, 0.0));
  sc.options.stripe.peak_fs = 0.8;
  const RenderResult r = render(m, sc);
  double lo = 0, hi = 0;
  cv::minMaxLoc(r.image, &lo, &hi);
  EXPECT_EQ(lo, 0.0);
  EXPECT_GE(hi, 150.0);
  EXPECT_LE(hi, 0.8 * 255 + 1);
}

// A dropout at the seam makes the truth ask for a flag.
// Given a butt joint tilted so that the laser lights one wall of its 0.8 mm
// gap, rendered with diffuse walls and with shiny walls (the plates the
// same), when the truth's columns on the lit wall are compared, then the
// camera sees that wall in both (one of them, not both), the diffuse wall
// at the plates' peak times cos(incidence) and the shiny one at the peak
// of a face square to the laser whatever its incidence, and the plates'
// columns are the same in both images.
TEST(RenderImage, ALitGapWallIsDimWhereDiffuseAndBrightWhereShiny) {
  constexpr double kGapMm = 0.8;
  constexpr double kAlphaDeg = 20.0;
  constexpr double kPeakFs = 0.7;
  constexpr double kOnWallTolMm = 1e-6;  // truth point on the wall plane (exact geometry)
  constexpr double kPeakTolRel = 1e-9;   // noise-free peak: exact arithmetic
  constexpr int kMinWallColumns = 10;    // 3 mm of wall at 20 deg: ~40 columns
  const SensorModel m = sensor();
  Workpiece w;
  w.joint = JointType::kButt;
  w.gap_mm = kGapMm;
  Scenario diffuse;
  diffuse.name = "wall_diffuse";
  diffuse.workpiece = w;
  diffuse.placement.T_B_W = place_seam_T_S_W(w, Eigen::Vector3d(0.0, 0.0, 0.5), kAlphaDeg * kDeg);
  diffuse.options.stripe.peak_fs = kPeakFs;
  Scenario shiny = diffuse;
  shiny.name = "wall_shiny";
  SurfaceOptics o;
  o.shiny = true;
  shiny.workpiece.wall_optics = o;
  const RenderResult rd = render(m, diffuse);
  const RenderResult rs = render(m, shiny);
  const Transform T_W_S = diffuse.placement.T_B_W.inverse();
  const Eigen::Vector3d laser_S = diffuse.options.stripe.laser_origin_S_mm;
  int wall_columns = 0, plate_columns = 0;
  int wall_side = 0;  // -1: the -y plate's wall, +1: the +y plate's
  for (int c = 0; c < m.image.width; ++c) {
    const auto uc = static_cast<std::size_t>(c);
    ASSERT_EQ(rd.truth.p_S_mm[uc].has_value(), rs.truth.p_S_mm[uc].has_value()) << c;
    if (!rd.truth.p_S_mm[uc] || rd.truth.coverage[uc] < 1.0) continue;
    const Eigen::Vector3d p_S = *rd.truth.p_S_mm[uc];
    const Eigen::Vector3d p_W = T_W_S * p_S;
    if (std::abs(std::abs(p_W.y()) - 0.5 * kGapMm) < kOnWallTolMm) {
      // On a wall: its outward normal in W is -+y_W (it faces the gap).
      const int side = p_W.y() < 0.0 ? -1 : 1;
      if (wall_side == 0) wall_side = side;
      EXPECT_EQ(side, wall_side) << "column " << c << ": both walls lit";
      const Eigen::Vector3d n_S =
          diffuse.placement.T_B_W.linear() * Eigen::Vector3d(0.0, -side, 0.0);
      const double cos_i = n_S.dot((laser_S - p_S).normalized());
      ASSERT_GT(cos_i, 0.0) << c;
      EXPECT_NEAR(rd.truth.peak_fs[uc], kPeakFs * cos_i, kPeakTolRel) << "diffuse, column " << c;
      EXPECT_NEAR(rs.truth.peak_fs[uc], kPeakFs, kPeakTolRel) << "shiny, column " << c;
      EXPECT_LT(rd.truth.peak_fs[uc], 0.5 * kPeakFs) << "a wall lit at 20 deg is dim";
      ++wall_columns;
    } else {
      EXPECT_DOUBLE_EQ(rd.truth.peak_fs[uc], rs.truth.peak_fs[uc]) << "plate column " << c;
      ++plate_columns;
    }
  }
  EXPECT_GE(wall_columns, kMinWallColumns);
  EXPECT_GT(plate_columns, m.image.width / 2);
}

TEST(RenderImage, DropoutAtSeamIsFlagged) {
  const SensorModel m = sensor();
  Workpiece w;
  Scenario sc = static_scenario(w, pose({0.0, 0.0, 0.0}, 0.0));
  sc.options.artefacts.dropouts.enabled = true;
  sc.options.artefacts.dropouts.at_seam = true;
  const RenderResult r = render(m, sc);
  EXPECT_TRUE(r.truth.expect_flag);
  const int cs = static_cast<int>(std::lround(r.truth.seam.column));
  EXPECT_TRUE(r.truth.dropout[static_cast<std::size_t>(cs)]);
  EXPECT_EQ(r.truth.peak_fs[static_cast<std::size_t>(cs)], 0.0);
  double mx = 0;
  cv::minMaxLoc(r.image.col(cs), nullptr, &mx);
  EXPECT_EQ(mx, 0.0);
}

// ---------------------------------------------------------- artefacts ---

constexpr double kNoiseSigmaRelTol = 0.05;  // measured vs asked read-noise sigma

// Given read noise of a known sigma on a uniform background, then the
// measured standard deviation away from the stripe is that sigma.
TEST(RenderArtefacts, ReadNoiseHasTheAskedSigma) {
  const SensorModel m = sensor();
  Workpiece w;
  Scenario sc = static_scenario(w, pose({0.0, 0.0, 0.0}, 0.0));
  sc.options.bit_depth = 12;
  Artefacts& a = sc.options.artefacts;
  a.background.enabled = true;
  a.background.level_fs = 0.2;
  a.background.gradient_u_fs = a.background.gradient_v_fs = 0.0;
  a.read_noise.enabled = true;
  a.read_noise.sigma_fs = 0.01;
  const RenderResult r = render(m, sc);
  double s = 0, s2 = 0;
  int n = 0;
  for (int c = 0; c < r.image.cols; ++c) {
    const double row = r.truth.row[static_cast<std::size_t>(c)].value_or(-1000.0);
    for (int y = 0; y < r.image.rows; ++y) {
      if (std::abs(y - row) < 15) continue;
      const double v = r.image.at<std::uint16_t>(y, c) / 4095.0;
      s += v;
      s2 += v * v;
      ++n;
    }
  }
  const double mean = s / n, sd = std::sqrt(s2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.2, 1e-3);
  EXPECT_NEAR(sd, 0.01, 0.01 * kNoiseSigmaRelTol);
}

// Each artefact switch changes the image; a disabled artefact's seed does not.
TEST(RenderArtefacts, EachSwitchActsAlone) {
  const SensorModel m = sensor();
  Workpiece w;
  w.joint = JointType::kVGroove;
  const Scenario base = static_scenario(w, pose({0.0, 0.3, 0.5}, 4.0 * kDeg));
  const RenderResult clean = render(m, base);
  const std::vector<std::pair<const char*, void (*)(Artefacts&)>> switches = {
      {"read_noise", [](Artefacts& a) { a.read_noise.enabled = true; }},
      {"shot_noise", [](Artefacts& a) { a.shot_noise.enabled = true; }},
      {"speckle", [](Artefacts& a) { a.speckle.enabled = true; }},
      {"background", [](Artefacts& a) { a.background.enabled = true; }},
      {"saturation", [](Artefacts& a) { a.saturation.enabled = true; }},
      {"ghost", [](Artefacts& a) { a.ghost.enabled = true; }},
      {"spatter", [](Artefacts& a) { a.spatter.enabled = true; }},
      {"dropouts",
       [](Artefacts& a) {
         a.dropouts.enabled = true;
         a.dropouts.random_count = 2;
       }},
  };
  for (const auto& [name, on] : switches) {
    Scenario sc = base;
    on(sc.options.artefacts);
    const RenderResult r = render(m, sc);
    EXPECT_GT(cv::norm(r.image, clean.image, cv::NORM_L1), 0.0) << name;
  }
  Scenario other = base;
  other.options.artefacts.spatter.seed = 999;  // spatter off: its seed changes nothing
  EXPECT_EQ(cv::norm(render(m, other).image, clean.image, cv::NORM_INF), 0.0);
}

// ------------------------------------------------------ rolling readout ---

// Given a sensor moving across the seam at constant speed, then each
// column's truth equals a static render at that column's sample-time pose,
// the times follow docs/conventions.md, "Time", and the seam column is self-consistent.
TEST(RenderRolling, EachColumnUsesItsOwnPose) {
  const SensorModel m = sensor();
  Workpiece w;
  w.joint = JointType::kVGroove;
  Scenario sc = static_scenario(w, pose({0.0, 0.0, 0.0}, 0.0));
  constexpr double kSpeedMmPerNs = 200.0 * 1e-9;  // 200 mm/s across the seam, in y_S
  const SensorPoseFn fn = [&](double t_ns) {
    return pose({0.0, kSpeedMmPerNs * t_ns - 0.2, 0.1 * std::sin(t_ns * 1e-6)}, 0.0);
  };
  const RenderResult moving = render(m, sc, fn);
  ASSERT_EQ(moving.truth.t_offset_ns.size(), static_cast<std::size_t>(m.image.width));
  const Roi roi = m.roi;
  for (int c : {0, 77, 255, 256, 400, 511}) {
    const double t = m.readout.column_offset_ns(c, roi);
    EXPECT_NEAR(moving.truth.t_offset_ns[static_cast<std::size_t>(c)], t, 1e-6);
    EXPECT_NEAR(t, (c + 0.5) * 3.5e6 / 512, 1e-3);
    Scenario st = sc;
    st.T_B_S = fn(t);
    const RenderResult still = render(m, st);
    ASSERT_TRUE(moving.truth.row[static_cast<std::size_t>(c)].has_value());
    EXPECT_NEAR(*moving.truth.row[static_cast<std::size_t>(c)],
                *still.truth.row[static_cast<std::size_t>(c)], 1e-9);
    EXPECT_TRUE(moving.truth.T_B_S[static_cast<std::size_t>(c)].isApprox(fn(t), 1e-12));
  }
  const SeamTruth& s = moving.truth.seam;
  ASSERT_TRUE(s.t_offset_ns.has_value());
  EXPECT_NEAR(*s.t_offset_ns, m.readout.column_offset_ns(s.column, roi), 1e-3);
  // p_S is the seam at the pose of its own sample time.
  const Eigen::Vector3d expected =
      fn(*s.t_offset_ns).inverse() * Eigen::Vector3d(0.0, 0.0, w.depth_mm);
  EXPECT_LT((s.p_S_mm - expected).norm(), kPointTolMm);
  // The moving seam is not where the frame-centre pose would put it.
  const Eigen::Vector3d centre = fn(1.75e6).inverse() * Eigen::Vector3d(0.0, 0.0, w.depth_mm);
  EXPECT_GT((s.p_S_mm - centre).norm(), 1e-3);
}

// ---------------------------------------------------------- curved seam ---

// Given a V-groove swept along an arc in B, then the seam point lies on the
// laser plane and on the arc's root line (at the arc radius from its centre).
TEST(RenderCurved, ArcSeamPointOnThePath) {
  const SensorModel m = sensor();
  Workpiece w;
  w.joint = JointType::kVGroove;
  w.depth_mm = 2.0;
  constexpr double kRadiusMm = 40.0;
  Scenario sc;
  sc.workpiece = w;
  // Path frame P: the arc starts 20 mm behind the sensor, heading along x_S;
  // z_P = z_S (into the material).
  sc.placement.path = SeamPath::arc(pose({-20.0, 0.5, -2.0}, 0.0), kRadiusMm, 1.2);
  sc.check_field_of_view = false;
  const RenderResult r = render(m, sc);
  const Eigen::Vector3d p = r.truth.seam.p_S_mm;
  EXPECT_NEAR(m.laser_plane_S.n_S.dot(p), m.laser_plane_S.d_mm, kPointTolMm);
  // Arc centre in S: start + R * y_P; root line at height z = depth.
  const Eigen::Vector3d centre(-20.0, 0.5 + kRadiusMm, -2.0 + w.depth_mm);
  EXPECT_NEAR(std::hypot(p.x() - centre.x(), p.y() - centre.y()), kRadiusMm, kPointTolMm);
  EXPECT_NEAR(p.z(), centre.z(), kPointTolMm);
  int rows = 0;
  for (const auto& row : r.truth.row) rows += row.has_value();
  EXPECT_GT(rows, m.image.width / 2);
}

// Given a sensor moving at 250 mm/s along a seam with a 5 mm bend (rolling
// readout on a curved path: sections solved every few columns and
// interpolated in time), then every column's stripe row equals a static
// render at that column's own pose, between the solved columns too.
TEST(RenderCurved, RollingReadoutOnABendMatchesPerColumnStaticRenders) {
  constexpr double kInterpolatedRowTolPx = 0.01;  // measured 3.4e-3 px (0.3 px unsolved)
  const SensorModel m = sensor();
  Workpiece w;
  w.joint = JointType::kVGroove;  // sloped faces: the row moves with the seam
  w.depth_mm = 2.0;
  Scenario sc;
  sc.workpiece = w;
  // The bend starts 1 mm ahead of the laser line and turns across it.
  sc.placement.path = SeamPath(pose({-10.0, 0.0, 0.0}, 0.0),
                               {PathPiece{11.0, 0.0}, PathPiece{5.0, 5.0}, PathPiece{10.0, 0.0}});
  sc.check_field_of_view = false;
  constexpr double kSpeedMmPerNs = 250.0 * 1e-9;  // along x_S
  const SensorPoseFn fn = [&](double t_ns) {
    return pose({kSpeedMmPerNs * t_ns + 1.6, 0.0, 0.0}, 0.0);
  };
  const RenderResult moving = render(m, sc, fn);
  int compared = 0;
  for (int c = 0; c < m.image.width; c += 7) {
    const auto& row = moving.truth.row[static_cast<std::size_t>(c)];
    if (!row) continue;
    Scenario st = sc;
    st.T_B_S = fn(m.readout.column_offset_ns(c, m.roi));
    const RenderResult still = render(m, st);
    ASSERT_TRUE(still.truth.row[static_cast<std::size_t>(c)].has_value()) << c;
    EXPECT_NEAR(*row, *still.truth.row[static_cast<std::size_t>(c)], kInterpolatedRowTolPx) << c;
    ++compared;
  }
  EXPECT_GT(compared, m.image.width / 7 / 2);
}

// ------------------------------------------------------------- files ---

TEST(RenderFiles, GroundTruthJsonRoundTrip) {
  const SensorModel m = sensor();
  const RenderResult r = render(m, noisy_scenario());
  const GroundTruth back = ground_truth_from_json(ground_truth_to_json(r.truth), "mem");
  EXPECT_EQ(back.joint, r.truth.joint);
  EXPECT_NEAR(back.seam.column, r.truth.seam.column, kJsonTolPx);
  EXPECT_LT((back.seam.p_S_mm - r.truth.seam.p_S_mm).norm(), 1e-7);
  ASSERT_EQ(back.row.size(), r.truth.row.size());
  for (std::size_t c = 0; c < back.row.size(); ++c) {
    ASSERT_EQ(back.row[c].has_value(), r.truth.row[c].has_value());
    if (back.row[c]) {
      EXPECT_NEAR(*back.row[c], *r.truth.row[c], kJsonTolPx);
    }
  }
  EXPECT_EQ(back.expect_flag, r.truth.expect_flag);
  EXPECT_THROW(ground_truth_from_json("{\"format\": \"other\"}", "mem"), std::runtime_error);
}

// ---------------------------------------------------------- bad input ---

std::string key_of_error(const std::string& yaml) {
  try {
    const Scenario sc = parse_scenario(ConfigNode::parse(yaml, "s.yaml"));
    validate_scenario(sensor(), sc, "s.yaml");
  } catch (const ConfigError& e) {
    return e.key();
  }
  return "<accepted>";
}

TEST(RenderScenario, BadInputIsRefusedNamingTheKey) {
  const std::string ok = "workpiece: {joint: butt, gap_mm: 0.2}\nplacement: {p_S_mm: [0, 0, 0]}\n";
  EXPECT_EQ(key_of_error(ok), "<accepted>");
  EXPECT_EQ(key_of_error("workpiece: {joint: tee}\nplacement: {p_S_mm: [0, 0, 0]}\n"),
            "workpiece.joint");
  EXPECT_EQ(key_of_error("workpiece: {joint: butt, gap_mm: -1}\nplacement: {p_S_mm: [0, 0, 0]}\n"),
            "workpiece.gap_mm");
  EXPECT_EQ(key_of_error(ok + "stripe: {sigma_px: -1}\n"), "stripe.sigma_px");
  EXPECT_EQ(key_of_error(ok + "stripe: {laser_sigma_mm: -0.1}\n"), "stripe.laser_sigma_mm");
  EXPECT_EQ(key_of_error("workpiece: {joint: butt}\nplacement: {p_S_mm: [0, 25, 0]}\n"),
            "placement");
  EXPECT_EQ(key_of_error("workpiece: {joint: butt}\nplacement: {p_S_mm: [0, 0, 30]}\n"),
            "placement");
  EXPECT_EQ(key_of_error(ok + "image: {bit_depth: 9}\n"), "image.bit_depth");
  EXPECT_EQ(key_of_error(ok + "image: {roi: {x: 400, y: 0, width: 200, height: 256}}\n"),
            "image.roi");
  EXPECT_EQ(key_of_error(ok + "artefacts: {read_noise: {sigma_fs: -0.1}}\n"),
            "artefacts.read_noise.sigma_fs");
  EXPECT_EQ(key_of_error(ok + "artefacts: {spatter: {colour: red}}\n"), "artefacts.spatter.colour");
  EXPECT_EQ(key_of_error(ok + "stripe: {width: 3}\n"), "stripe.width");
  EXPECT_EQ(
      key_of_error(
          "workpiece: {joint: v_groove, opening_angle_deg: 200}\nplacement: {p_S_mm: [0, 0, 0]}\n"),
      "workpiece.opening_angle_deg");
  const std::string wall = "placement: {p_S_mm: [0, 0, 0]}\nworkpiece: {joint: butt, wall: ";
  EXPECT_EQ(key_of_error(wall + "{shiny: true}}\n"), "<accepted>");
  EXPECT_EQ(key_of_error(wall + "{diffuse: -1}}\n"), "workpiece.wall.diffuse");
  EXPECT_EQ(key_of_error(wall + "{glossy: true}}\n"), "workpiece.wall.glossy");
  EXPECT_EQ(key_of_error("workpiece: {joint: butt}\n"), "(top level)");  // no placement
  // The message names the file and the key.
  try {
    parse_scenario(
        ConfigNode::parse("workpiece: {joint: tee}\nplacement: {p_S_mm: [0, 0, 0]}\n", "s.yaml"));
    FAIL() << "accepted an unknown joint type";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("s.yaml"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("workpiece.joint"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("tee"), std::string::npos);
  }
}

TEST(RenderScenario, ANameThatIsNotUtf8IsWrittenToJsonWithReplacements) {
  // fuzz_render_scenario's finding: scenario_to_json threw
  // nlohmann::json's type_error 316 on a name with the byte 0xFF.
  const Scenario sc = parse_scenario(
      ConfigNode::parse("name: a\xFF"
                        "b\nworkpiece: {joint: butt}\nplacement: {p_S_mm: [0, 0, 0]}\n",
                        "s.yaml"));
  ASSERT_EQ(sc.name,
            "a\xFF"
            "b");
  std::string text;
  ASSERT_NO_THROW(text = scenario_to_json(sc));
  EXPECT_NE(text.find("\"a\xEF\xBF\xBD"
                      "b\""),
            std::string::npos)
      << text;  // U+FFFD
}

TEST(RenderScenario, PlacementFromYamlMatchesTruth) {
  const SensorModel m = sensor();
  const Scenario sc =
      parse_scenario(ConfigNode::parse("workpiece: {joint: fillet, opening_angle_deg: 100}\n"
                                       "placement: {p_S_mm: [0, 1.5, -0.5], alpha_deg: 7}\n"
                                       "artefacts: {read_noise: {sigma_fs: 0.01}}\n",
                                       "s.yaml"));
  EXPECT_TRUE(sc.options.artefacts.read_noise.enabled);
  const RenderResult r = render(m, sc);
  EXPECT_LT((r.truth.seam.p_S_mm - Eigen::Vector3d(0, 1.5, -0.5)).norm(), kPointTolMm);
  EXPECT_NEAR(r.truth.seam.alpha_rad, 7.0 * kDeg, kAlphaTolRad);
}

}  // namespace
}  // namespace seamtrack::sim
