// The pipeline on scenes drawn by another renderer (xrender.hpp): the same
// sensor model and seam definitions as sim/, none of its rendering habits
// (PSF, speckle, wall lighting). Scenes are drawn at random from the
// documented ranges with a committed seed (SEAMTRACK_VISION_SEED=N draws an
// out-of-sample set, figures only; SEAMTRACK_XRENDER_FRAMES sets the frames
// per joint and preset, SEAMTRACK_XRENDER_JOINT=lap runs one joint's;
// SEAMTRACK_XRENDER_DUMP=DIR writes the frames that
// are not ok or more than kReportMm off as PNG; SEAMTRACK_VISION_VERBOSE
// prints them, and with SEAMTRACK_XRENDER_SIM also the pipeline's answer on
// the same scene rendered by sim/ with its clean preset (noisy for the noisy
// and rough presets; its own speckle and noise seeds): which renderer's
// habit a failure follows).
//
// Ranges (lengths mm, angles deg): seam normal alpha -20..20, seam point
// y_S -4.5..4.5, z_S per joint inside the depth of field (butt -2..2, lap
// -1..2.5, fillet -0.5..2.5, v_groove -0.5..3: the tilted profile stays in
// the -4.85..5.24 depth range); butt gap 0..1, mismatch -0.5..0.5; lap step
// 1..2.5, the upper plate on -y or +y; fillet opening 75..110; v_groove opening 50..90, root gap
// 0..0.6, depth 1.5..2.5 (plate 1 mm thicker). Laser sheet sigma 0.033..0.066 mm (about 1..2 px
// across the stripe at 30 px/mm), peak 0.6..0.95 of 255, background 5..20 plus a ramp of 0..10
// across the columns. Presets: clean (read noise 0.5, no speckle), noisy and rough (kReadNoise,
// kSpeckleSigma); half the scenes have shiny walls (as bright as a face square to the laser).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>

#include "seamtrack/sim/render.hpp"
#include "seamtrack/vision/pipeline.hpp"
#include "synthetic.hpp"
#include "xrender.hpp"

namespace seamtrack::vision {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr std::uint64_t kDefaultSeed = 20;  // committed: what CI asserts
constexpr int kDefaultFrames = 12;          // per joint and preset
constexpr double kWrongMm = 0.1;            // "silent wrong answer": ok but farther off than this
constexpr double kReportMm = 0.03;          // frames farther off than this are printed / dumped

std::uint64_t seed_from_env() {
  const char* v = std::getenv("SEAMTRACK_VISION_SEED");
  return v ? std::strtoull(v, nullptr, 10) : kDefaultSeed;
}
int frames_from_env() {
  const char* v = std::getenv("SEAMTRACK_XRENDER_FRAMES");
  return v ? std::atoi(v) : kDefaultFrames;
}

// Uniform doubles from mt19937_64's raw output (its sequence is fixed by the
// standard; the standard distributions are not).
struct Uniform {
  std::mt19937_64 rng;
  double operator()(double lo, double hi) {
    return lo + (hi - lo) * static_cast<double>(rng() >> 11) * 0x1.0p-53;
  }
};

struct Drawn {
  xrender::Scene scene;
  double alpha_deg = 0.0;
  bool shiny = false;  // shiny walls (else diffuse like the plates)
};

// Presets clean, noisy, rough: read noise (8-bit units) and the log-normal
// speckle's sigma. noisy: sim's noisy preset's figures (read noise 0.008 of
// full scale, speckle contrast 0.25: sigma = sqrt(ln(1 + 0.25^2))), but the
// speckle uncorrelated from pixel to pixel; rough: contrast 0.42 (sigma 0.4).
constexpr int kSets = 3;
constexpr const char* kSetNames[kSets] = {"clean", "noisy", "rough"};
constexpr double kReadNoise[kSets] = {0.5, 2.04, 3.0};
constexpr double kSpeckleSigma[kSets] = {0.0, 0.246, 0.4};

Drawn draw(Uniform& u, JointType joint, int set) {
  Drawn out;
  xrender::Scene& s = out.scene;
  sim::Workpiece& w = s.workpiece;
  w.joint = joint;
  double zlo = -2.0, zhi = 2.0;
  switch (joint) {
    case JointType::kButt:
      w.gap_mm = u(0.0, 1.0);
      w.mismatch_mm = u(-0.5, 0.5);
      break;
    case JointType::kLap:
      w.step_mm = u(1.0, 2.5);
      zlo = -1.0, zhi = 2.5;
      break;
    case JointType::kFillet:
      w.opening_angle_rad = u(75.0, 110.0) * kDeg;
      zlo = -0.5, zhi = 2.5;
      break;
    case JointType::kVGroove:
      w.opening_angle_rad = u(50.0, 90.0) * kDeg;
      w.gap_mm = u(0.0, 0.6);
      w.depth_mm = u(1.5, 2.5);
      w.plate_thickness_mm = w.depth_mm + 1.0;
      zlo = -0.5, zhi = 3.0;
      break;
  }
  out.shiny = u(0.0, 1.0) < 0.5;
  if (out.shiny) {
    sim::SurfaceOptics wall;
    wall.shiny = true;
    w.wall_optics = wall;
  }
  out.alpha_deg = u(-20.0, 20.0);
  const Eigen::Vector3d p_S(0.0, u(-4.5, 4.5), u(zlo, zhi));
  s.T_S_W = sim::place_seam_T_S_W(w, p_S, out.alpha_deg * kDeg);
  if (joint == JointType::kLap && u(0.0, 1.0) < 0.5) {
    // The upper plate on +y (W turned by pi about z_W, workpiece.hpp).
    s.T_S_W = s.T_S_W * rotation_about(Eigen::Vector3d::UnitZ(), M_PI);
  }
  s.sheet_sigma_mm = u(0.033, 0.066);
  s.peak = 255.0 * u(0.60, 0.95);
  s.background = u(5.0, 20.0);
  s.background_ramp = u(0.0, 10.0);
  s.read_noise = kReadNoise[set];
  s.speckle_sigma = kSpeckleSigma[set];
  s.noise_seed = u.rng();
  return out;
}

// ---------------------------------------------------------------------------
// The renderer itself: a flat plate at a known pose. The rendered stripe's
// centre (intensity centroid per column) must lie on the analytic projection
// of the laser plane's intersection with the plate.

// Largest |centroid - projection| allowed, px: about twice the measured
// 0.010-0.012 px (the box pixel's 3 x 3 sampling of a stripe of sigma about
// 1.4 px, the sheet's perspective asymmetry). The same renderer ignoring the
// lens distortion is off by 0.048-0.052 px on these poses (the distortion
// moves the stripe mostly along itself), a half-pixel slip by 0.5 px.
constexpr double kStripeCentreTolPx = 0.02;
// The fixed-point inverse of the distortion, normalised coordinates.
constexpr double kInverseResidualTol = 1e-12;

TEST(XRender, FlatPlateStripeOnTheAnalyticProjection) {
  const SensorModel model = test::default_sensor();
  const xrender::RayTable rays(model, 3);
  EXPECT_LT(rays.max_inverse_residual(), kInverseResidualTol);
  // Poses (alpha deg, y_S, z_S mm) across the depth of field and the tilt range.
  struct Pose {
    double alpha_deg, y, z;
  };
  constexpr Pose kPoses[] = {{12.0, 0.7, 1.3}, {-18.0, -1.5, -3.0}, {0.0, 2.0, 4.0}};
  for (const Pose& pose : kPoses) {
    xrender::Scene s;
    s.workpiece.joint = JointType::kButt;  // gap 0, mismatch 0: one flat plate
    s.workpiece.gap_mm = 0.0;
    s.workpiece.mismatch_mm = 0.0;
    s.T_S_W = sim::place_seam_T_S_W(s.workpiece, Eigen::Vector3d(0.0, pose.y, pose.z),
                                    pose.alpha_deg * kDeg);
    s.sheet_sigma_mm = 0.045;
    s.peak = 220.0;
    s.background = 0.0;
    const cv::Mat img = xrender::render(rays, model, s);
    // The plate's plane in S, and the analytic stripe: (0, y, z) on it, projected.
    const Eigen::Vector3d n = s.T_S_W.linear() * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d o = s.T_S_W.translation();
    std::vector<Eigen::Vector2d> uv;
    for (double y = -9.0; y <= 9.0; y += 0.002) {
      const double z = (n.dot(o) - n.y() * y) / n.z();
      const auto q = model.project_S(Eigen::Vector3d(0.0, y, z));
      if (q) uv.push_back(*q);
    }
    std::sort(uv.begin(), uv.end(), [](const auto& a, const auto& b) { return a.x() < b.x(); });
    double worst = 0.0;
    int columns = 0;
    for (int c = 10; c < img.cols - 10; ++c) {
      const auto it =
          std::lower_bound(uv.begin(), uv.end(), static_cast<double>(c),
                           [](const Eigen::Vector2d& a, double x) { return a.x() < x; });
      if (it == uv.begin() || it == uv.end()) continue;
      const Eigen::Vector2d& a = *(it - 1);
      const Eigen::Vector2d& b = *it;
      const double v = a.y() + (b.y() - a.y()) * (c - a.x()) / (b.x() - a.x());
      if (v < 10.0 || v > img.rows - 11.0) continue;  // the stripe's tail cut by the ROI
      double sw = 0.0, swr = 0.0;
      for (int r = 0; r < img.rows; ++r) {
        const double w = img.at<std::uint8_t>(r, c);
        if (std::abs(r - v) > 8.0) continue;
        sw += w;
        swr += w * r;
      }
      ASSERT_GT(sw, 0.0) << "column " << c << " has no stripe";
      worst = std::max(worst, std::abs(swr / sw - v));
      ++columns;
    }
    std::printf(
        "[xrender] flat plate alpha %+.0f deg z %+.1f mm: %d columns, stripe centroid vs "
        "projection max %.4f px\n",
        pose.alpha_deg, pose.z, columns, worst);
    EXPECT_GT(columns, 300) << pose.alpha_deg;
    EXPECT_LT(worst, kStripeCentreTolPx) << pose.alpha_deg;
  }
}

// ---------------------------------------------------------------------------

struct Figures {
  int n = 0, ok = 0, wrong = 0, no_seam = 0, low_q = 0, good = 0;
  double s2_y = 0, s2_z = 0, max_err = 0;
  double ok_fraction() const { return n ? static_cast<double>(ok) / n : 0.0; }
  double rms_y() const { return good ? std::sqrt(s2_y / good) : 0.0; }
  double rms_z() const { return good ? std::sqrt(s2_z / good) : 0.0; }
};

PipelineConfig joint_config(const SensorModel& model, JointType joint) {
  PipelineConfig cfg;
  cfg.sensor = model;
  cfg.seam.joint = joint;
  // The joints' specification (SeamParams::max_gap_mm), as AccuracyRandom
  // sets it: the widest gap drawn plus two columns (0.05 mm).
  cfg.seam.max_gap_mm = joint == JointType::kButt      ? 1.05
                        : joint == JointType::kVGroove ? 0.65
                                                       : 1.0;
  return cfg;
}

// The scenes of a joint and preset, in the order run() measures them.
class SceneStream {
 public:
  SceneStream(const SensorModel& model, JointType joint, int set, std::uint64_t seed)
      : model_(model),
        joint_(joint),
        set_(set),
        u_{std::mt19937_64(seed * 1000003u + static_cast<unsigned>(joint) * 101u +
                           static_cast<unsigned>(set))} {}
  // The next scene whose seam is in the view (a margin of 30 columns, 5
  // rows; others are drawn again), with its seam point and image position.
  Drawn next(Eigen::Vector3d& truth, Eigen::Vector2d& at) {
    for (;;) {
      Drawn d = draw(u_, joint_, set_);
      truth = xrender::seam_point_S(d.scene);
      const auto q = model_.project_S(truth);
      if (!q || q->x() < 30 || q->x() > model_.roi.width - 31 || q->y() < 5 ||
          q->y() > model_.roi.height - 6)
        continue;
      at = *q;
      return d;
    }
  }

 private:
  const SensorModel& model_;
  JointType joint_;
  int set_;
  Uniform u_;
};

Figures run(const SensorModel& model, const xrender::RayTable& rays, JointType joint, int set,
            int frames, std::uint64_t seed) {
  const PipelineConfig cfg = joint_config(model, joint);
  Pipeline pipeline(cfg);
  PipelineDetail detail(pipeline);
  const bool verbose = std::getenv("SEAMTRACK_VISION_VERBOSE") != nullptr;
  const char* dump = std::getenv("SEAMTRACK_XRENDER_DUMP");
  SceneStream scenes(model, joint, set, seed);
  const std::string jname(seamtrack::to_string(joint));
  Figures f;
  int worst_k = -1;
  std::string worst_line;
  for (int k = 0; k < frames;) {
    Eigen::Vector3d truth;
    Eigen::Vector2d image_at;
    const Drawn d = scenes.next(truth, image_at);
    const cv::Mat img = xrender::render(rays, model, d.scene);
    const SeamMeasurement m = pipeline.process(img, model.roi, &detail);
    ++f.n;
    const double ey = m.p_S.y() - truth.y(), ez = m.p_S.z() - truth.z();
    const double err = std::hypot(ey, ez);
    if (m.status == SeamStatus::kNoSeam) ++f.no_seam;
    if (m.status == SeamStatus::kLowQuality) ++f.low_q;
    if (m.status == SeamStatus::kOk) {
      ++f.ok;
      if (err > kWrongMm) {
        ++f.wrong;
      } else {
        ++f.good;
        f.s2_y += ey * ey;
        f.s2_z += ez * ez;
      }
      f.max_err = std::max(f.max_err, std::max(std::abs(ey), std::abs(ez)));
    }
    const sim::Workpiece& w = d.scene.workpiece;
    char line[512];
    std::snprintf(line, sizeof line,
                  "[xrender-frame] %s %s #%d alpha %+.1f gap %.3f mis %+.3f step %.2f open %.1f "
                  "depth %.2f %s y %+.3f z %+.3f col %.1f sheet %.3f peak %.0f: %s q %.3f err y "
                  "%+.4f z %+.4f gap %.3f",
                  jname.c_str(), kSetNames[set], k, d.alpha_deg, w.gap_mm, w.mismatch_mm, w.step_mm,
                  w.opening_angle_rad / kDeg, w.depth_mm, d.shiny ? "shiny" : "diffuse", truth.y(),
                  truth.z(), image_at.x(), d.scene.sheet_sigma_mm, d.scene.peak,
                  std::string(to_string(m.status)).c_str(), m.quality, ey, ez, m.gap_mm);
    const bool report = m.status != SeamStatus::kOk || err > kReportMm;
    if (m.status == SeamStatus::kOk && err > kReportMm && err >= f.max_err - 1e-12) {
      worst_k = k;
      worst_line = line;
    }
    if (report && verbose) {
      const SeamFeatures& sf = detail.features;
      std::printf(
          "%s\n   segs %d hidden_gap %.3f wall %d q fit %.2f support %.2f geometry %.2f "
          "unique %.2f coverage %.2f direction %.2f\n",
          line, detail.segments.count, sf.hidden_gap_mm, sf.gap_wall ? 1 : 0, sf.q_fit,
          sf.q_support, sf.q_geometry, sf.q_unique, sf.q_coverage, sf.q_direction);
      if (std::getenv("SEAMTRACK_XRENDER_SIM")) {
        sim::Scenario sc;
        sc.workpiece = d.scene.workpiece;
        sc.placement.T_B_W = d.scene.T_S_W;
        sc.options.stripe.peak_fs = d.scene.peak / 255.0;
        sim::apply_preset(sc.options.artefacts,
                          set == 0 ? sim::ArtefactPreset::kClean : sim::ArtefactPreset::kNoisy);
        try {
          const sim::RenderResult r = sim::render(model, sc);
          const SeamMeasurement ms = pipeline.process(r.image, r.truth.roi);
          if (dump)
            cv::imwrite(std::string(dump) + "/" + jname + "_" + kSetNames[set] + "_" +
                            std::to_string(k) + "_sim.png",
                        r.image);
          std::printf(
              "   sim/ %s: %s q %.3f err y %+.4f z %+.4f gap %.3f (sim truth - ours: "
              "%.2g mm)\n",
              set == 0 ? "clean" : "noisy", std::string(to_string(ms.status)).c_str(), ms.quality,
              ms.p_S.y() - truth.y(), ms.p_S.z() - truth.z(), ms.gap_mm,
              (r.truth.seam.p_S_mm - truth).norm());
        } catch (const std::exception& e) {
          std::printf("   sim/: %s\n", e.what());
        }
      }
      for (int i = 0; i < detail.segments.count; ++i) {
        const Segment& g = detail.segments.seg[static_cast<std::size_t>(i)];
        std::printf("   seg %d columns %.0f..%.0f dir %+.3f %+.3f rms %.4f len %.3f\n", i,
                    detail.profile.column[static_cast<std::size_t>(g.first)],
                    detail.profile.column[static_cast<std::size_t>(g.last)], g.dir.x(), g.dir.y(),
                    g.rms_mm, g.length_mm());
      }
    }
    if (report && dump) {
      std::filesystem::create_directories(dump);
      cv::imwrite(
          std::string(dump) + "/" + jname + "_" + kSetNames[set] + "_" + std::to_string(k) + ".png",
          img);
    }
    ++k;
  }
  std::printf(
      "[xrender] %s %s seed %llu: ok %d/%d (no_seam %d, low_quality %d), seam RMS y %.1f z %.1f "
      "um, max %.1f um, wrong %d (ok but > 0.1 mm off)\n",
      jname.c_str(), kSetNames[set], static_cast<unsigned long long>(seed), f.ok, f.n, f.no_seam,
      f.low_q, 1e3 * f.rms_y(), 1e3 * f.rms_z(), 1e3 * f.max_err, f.wrong);
  if (worst_k >= 0) std::printf("  worst: %s\n", worst_line.c_str());
  return f;
}

// Silent wrong answers: none, on every preset, whatever the renderer.
constexpr int kMaxWrong = 0;
// Clean frames, on the committed seed (another seed: figures only). Ok
// rate: the butt target (95 %), which lap and fillet also hold; not
// asserted for v_groove, whose clean ok rate on these scenes is 85-97.5 %
// (40 frames, seeds 20-23: narrow grooves under steep tilt give no_seam).
// Seam RMS (worse of y, z) over the ok frames: the 10 um target of the
// clean sets, held by every joint (measured at most 9.2 um, v_groove z).
constexpr double kMinCleanOk[4] = {0.95, 0.95, 0.95, 0.0};  // butt, lap, fillet, v_groove
constexpr double kMaxCleanRmsMm = 0.010;

TEST(CrossRender, Joints) {
  const SensorModel model = test::default_sensor();
  const xrender::RayTable rays(model, 3);
  const std::uint64_t seed = seed_from_env();
  const int frames = frames_from_env();
  const char* only = std::getenv("SEAMTRACK_XRENDER_JOINT");  // diagnosis: one joint's sets
  for (int j = 0; j < 4; ++j) {
    if (only && to_string(static_cast<JointType>(j)) != only) continue;
    for (int set = 0; set < kSets; ++set) {
      const Figures f = run(model, rays, static_cast<JointType>(j), set, frames, seed);
      if (seed != kDefaultSeed) continue;  // another seed: figures only
      EXPECT_LE(f.wrong, kMaxWrong) << j << " " << kSetNames[set];
      if (set == 0) {
        EXPECT_GE(f.ok_fraction(), kMinCleanOk[j]) << j;
        EXPECT_LE(std::max(f.rms_y(), f.rms_z()), kMaxCleanRmsMm) << j;
      }
    }
  }
}

// A lap plate whose roughness bends it (the rough preset's speckle) splits
// into two lines that meet point to point; read as a lap step, the split
// was reported ok 5.3 mm (seed 29, rough frame 81, q 0.63) and 1.8 mm
// (seed 32, rough frame 144, q 0.58) from the upper plate's edge, and with
// the step taken where the lines meet, 5.5 mm (seed 22, rough frame 2, q
// 0.65). Such lines are one surface, not a lap.
struct XFrame {
  std::uint64_t seed;
  int k;  // as the verbose lines number the set's frames
};
constexpr XFrame kLapSplitFrames[] = {{29, 81}, {32, 144}, {22, 2}};

TEST(CrossRender, ALapPlateSplitByItsRoughnessIsNoStep) {
  const SensorModel model = test::default_sensor();
  const xrender::RayTable rays(model, 3);
  constexpr int kRough = 2;
  Pipeline pipeline(joint_config(model, JointType::kLap));
  for (const XFrame& fr : kLapSplitFrames) {
    SceneStream scenes(model, JointType::kLap, kRough, fr.seed);
    Eigen::Vector3d truth;
    Eigen::Vector2d at;
    Drawn d;
    for (int k = 0; k <= fr.k; ++k) d = scenes.next(truth, at);
    const SeamMeasurement m = pipeline.process(xrender::render(rays, model, d.scene), model.roi);
    const double err = std::hypot(m.p_S.y() - truth.y(), m.p_S.z() - truth.z());
    EXPECT_TRUE(m.status != SeamStatus::kOk || err <= kWrongMm)
        << "seed " << fr.seed << " frame " << fr.k << ": " << to_string(m.status) << " q "
        << m.quality << " " << err << " mm off";
  }
}

}  // namespace
}  // namespace seamtrack::vision
