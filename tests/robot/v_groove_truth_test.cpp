// The simulator's ground truth is the seam point of docs/conventions.md, "The seam point and its
// angle" for every joint type: for a V-groove the root (depth_mm below the plate surface, the
// middle of the root gap), not the plate surface the path is drawn on. Checked three ways: the true
// seam against the path, the robot side's seam point against the renderer's definition of the same
// cross-section (sim::seam_feature_W), and a rendered frame's ground
// truth against the robot side's exact seam hit; plus the V scenario's ROI
// holding the whole profile, root and plate surface.
#include <gtest/gtest.h>

#include <cmath>

#include "seamtrack/cli/demo_scene.hpp"
#include "seamtrack/robot/sim.hpp"
#include "seamtrack/sim/render.hpp"

namespace seamtrack::robot {
namespace {

// Pure geometry (a translation of the path): exact up to rounding.
constexpr double kGeometryTolMm = 1e-9;
// The renderer's and the robot side's seam point in S for the same static
// pose: two root finders on the same geometry (1e-9 px and 1e-12 mm).
constexpr double kRenderTruthTolMm = 1e-6;
// Rows of the ROI kept free above and below the profile (the stripe is a few
// pixels wide; the tracking window needs the plate on both sides).
constexpr double kRowMarginPx = 8.0;
// The profile's width across the seam that must lie in the ROI: the plate
// surface on both sides of the groove (the V is ~3 mm wide at the top).
constexpr double kProfileHalfWidthMm = 5.0;

SimScenario v_scenario() {
  return load_sim_scenario(scenario_dir() / "teach_v_groove.yaml");
}

TEST(VGrooveTruth, TheTrueSeamIsTheRootDepthBelowThePlateSurface) {
  const SimScenario sc = v_scenario();
  ASSERT_EQ(sc.joint, JointType::kVGroove);
  ASSERT_GT(sc.depth_mm, 0.5);  // a real V: a surface truth would be far off
  const SeamCurve truth = true_seam(sc);
  const Eigen::Vector3d z_P = sc.seam.T_B_P().linear().col(2);  // into the material
  for (double s = 0.0; s <= sc.seam.length_mm(); s += 1.0) {
    const Eigen::Vector3d d = truth.point_B(s) - sc.seam.point_B(s);
    EXPECT_NEAR(d.dot(z_P), sc.depth_mm, kGeometryTolMm) << "s = " << s;
    EXPECT_NEAR((d - d.dot(z_P) * z_P).norm(), 0.0, kGeometryTolMm) << "s = " << s;
    EXPECT_NEAR(truth.tangent_B(s).dot(sc.seam.tangent_B(s)), 1.0, kGeometryTolMm);
  }
  // The taught line L1 -> L2 passes through the root, not over the surface.
  const TeachMotion motion(sc);
  EXPECT_NEAR((motion.L1() - sc.seam.T_B_P().translation()).dot(z_P), sc.depth_mm, kGeometryTolMm);
}

TEST(VGrooveTruth, EveryJointsSeamPointIsTheRenderersSeamPoint) {
  // docs/conventions.md, "The seam point and its angle", the renderer's cross-sections
  // (sim/workpiece.hpp): butt midpoint of the top edges, lap inner corner, fillet face lines'
  // intersection, V-groove root; with and without a root gap.
  for (const JointType j :
       {JointType::kButt, JointType::kLap, JointType::kFillet, JointType::kVGroove}) {
    for (const double gap : {0.0, 0.3}) {
      SimScenario sc = v_scenario();
      sc.joint = j;
      sc.gap_mm = j == JointType::kButt || j == JointType::kVGroove ? gap : 0.0;
      const sim::SeamFeature2 f = sim::seam_feature_W(cli::demo_workpiece(sc));
      const Eigen::Vector2d p = seam_point_W(sc);
      EXPECT_NEAR(p.x(), f.point_yz.x(), kGeometryTolMm) << to_string(j) << " gap " << gap;
      EXPECT_NEAR(p.y(), f.point_yz.y(), kGeometryTolMm) << to_string(j) << " gap " << gap;
    }
  }
}

TEST(VGrooveTruth, ARenderedFramesTruthIsTheRobotsTrueSeamAndTheROIHoldsTheProfile) {
  const SimScenario sc = v_scenario();
  SensorModel sensor = load_sensor_model(sc.sensor_model);
  ASSERT_TRUE(sc.roi.has_value());
  sensor.roi = *sc.roi;
  const TeachMotion motion(sc);
  // Half way along L1 -> L2: a static pose over the seam.
  const Transform T_B_S = motion.T_B_S(motion.duration_ns() / 2);
  const sim::RenderResult r = sim::render(sensor, cli::demo_scene(sc, T_B_S, sensor.roi));
  ASSERT_TRUE(r.truth.seam.visible);

  const auto hit = find_seam_hit(
      sensor, true_seam(sc), [&](double) { return T_B_S; }, 0.5 * sc.seam.length_mm());
  ASSERT_TRUE(hit.has_value());
  EXPECT_NEAR((hit->p_S - r.truth.seam.p_S_mm).norm(), 0.0, kRenderTruthTolMm)
      << "robot " << hit->p_S.transpose() << ", renderer " << r.truth.seam.p_S_mm.transpose();
  // The surface-path point at the same place lies depth_mm nearer the sensor:
  // what the truth was before (a constant 2.5 mm offset for this scenario).
  // (Found in the full frame: with a ROI that does not hold the plate surface
  // the ROI check below says so.)
  SensorModel full = sensor;
  full.roi = Roi{0, 0, sensor.image.width, sensor.image.height};
  const auto surface = find_seam_hit(
      full, sc.seam, [&](double) { return T_B_S; }, 0.5 * sc.seam.length_mm());
  ASSERT_TRUE(surface.has_value());
  EXPECT_NEAR(hit->p_S.z() - surface->p_S.z(), sc.depth_mm, 1e-6);

  // The profile's points within kProfileHalfWidthMm of the seam (the plate
  // surface on both sides, the faces, the root) project into the ROI's rows
  // with kRowMarginPx to spare.
  const double row_lo = sensor.roi.y - 0.5 + kRowMarginPx;
  const double row_hi = sensor.roi.y + sensor.roi.height - 0.5 - kRowMarginPx;
  int checked = 0;
  for (const auto& chain : r.truth.profile_S_mm) {
    for (std::size_t i = 0; i + 1 < chain.size(); ++i) {
      for (double u = 0.0; u <= 1.0; u += 0.05) {
        const Eigen::Vector3d p = chain[i] + u * (chain[i + 1] - chain[i]);
        if (std::abs(p.y() - hit->p_S.y()) > kProfileHalfWidthMm) continue;
        if (p.z() > hit->p_S.z() + 1e-9) continue;  // the root faces below the root: not lit
        const auto uv = sensor.project_S(p);
        ASSERT_TRUE(uv.has_value());
        EXPECT_GE(uv->y(), row_lo) << p.transpose();
        EXPECT_LE(uv->y(), row_hi) << p.transpose();
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 20);
}

}  // namespace
}  // namespace seamtrack::robot
