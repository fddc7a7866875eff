// The pipeline's accuracy figures, per joint type and per set (clean, noisy,
// hard), measured against the renderer's exact ground truth: the committed
// testdata/images/<joint>_<set>/ images plus frames rendered here on the fly
// with the same artefact presets (more frames, other seeds and geometries);
// and (AccuracyRandom) scenes drawn at random from the documented ranges of
// tests/vision/synthetic.hpp (tilt up to +-25 deg for every joint, butt
// joints under tilt with diffuse or shiny walls, pure steps), in sample and
// out of sample side by side. Every figure is printed ([accuracy] and
// [accuracy-random] lines) so it can be quoted.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "butt_census.hpp"
#include "seamtrack/sim/render.hpp"
#include "seamtrack/vision/pipeline.hpp"
#include "synthetic.hpp"
#include "vgroove_census.hpp"

namespace seamtrack::vision {
namespace {

namespace fs = std::filesystem;
using sim::ArtefactPreset;
using sim::Artefacts;
using sim::GroundTruth;
using sim::load_ground_truth_json;
using sim::place_seam_T_S_W;
using sim::render;
using sim::RenderResult;
using sim::Scenario;
using sim::Workpiece;
using test::kSceneRanges;
using test::random_scene;
using test::RandomScene;
using test::SceneFamily;

// The product's accuracy targets (vision/README.md; printed next to every
// figure).
constexpr double kStripeMaxTolPx = 0.5;  // "no valid column farther off"
constexpr double kWrongMm = 0.1;         // "wrong": seam point farther off than this
// Seam targets: 10 um RMS on clean and noisy, 25 um on hard.
constexpr double kSeamTargetMm[3] = {0.010, 0.010, 0.025};
// What the pipeline measurably holds today, per joint (butt, lap, fillet,
// v_groove) and set (clean, noisy, hard). Where an entry is looser than the
// target above (stripe 0.05 px RMS on clean and noisy; 10 um seam RMS) the
// README says so and why (speckle; column quantisation of plate edges and
// of the root-gap depth on steep V-groove faces under speckle); these guard against
// regressions, they do not claim the target. Entries equal to the target
// mean the target is met and held.
constexpr double kStripeRmsTolPx[3] = {0.10, 0.60, 1e9};  // hard: not specified
// Seam RMS (y and z) over the frames reported ok whose seam is measurable
// (ground truth not flagged), per joint (butt, lap, fillet, v_groove) and
// set, gaussian (default) and steger. Hard butt: no frame is reported ok
// (0 measured, the entry guards nothing but is kept at the target).
// Noisy V-groove single frames: the root-gap depth on steep faces under
// speckle puts z above the 10 um target (gaussian 11.1 um, steger 13.8 um
// in sample; out of sample, frames 400/600/800, 12.6-16.8 and 13.7-15.6
// um), from one frame alone: each face end's covered column fraction is
// known to about 0.1 of a column under speckle; the entries guard that.
// With the track's root height ([accuracy-track]) the target is met and
// asserted.
constexpr double kSeamRmsTolMm[4][3] = {{kSeamTargetMm[0], kSeamTargetMm[1], kSeamTargetMm[2]},
                                        {kSeamTargetMm[0], kSeamTargetMm[1], kSeamTargetMm[2]},
                                        {kSeamTargetMm[0], kSeamTargetMm[1], kSeamTargetMm[2]},
                                        {kSeamTargetMm[0], 0.0120, kSeamTargetMm[2]}};
constexpr double kSeamRmsTolMmSteger[4][3] = {
    {kSeamTargetMm[0], kSeamTargetMm[1], kSeamTargetMm[2]},
    {kSeamTargetMm[0], kSeamTargetMm[1], kSeamTargetMm[2]},
    {kSeamTargetMm[0], kSeamTargetMm[1], kSeamTargetMm[2]},
    {kSeamTargetMm[0], 0.0140, kSeamTargetMm[2]}};
// The same over every frame reported ok within kWrongMm, flagged ones
// included (a dropout at the seam that still gave an answer within 0.1 mm).
// No flagged frame is reported ok on the hard set, so its entry is the hard
// target.
constexpr double kSeamRmsAllOkTolMm[3] = {0.012, 0.015, kSeamTargetMm[2]};
// alpha RMS: 0.1 deg (clean, noisy) and 0.3 deg (hard), met
// and held for every joint.
constexpr double kAlphaTargetDeg[3] = {0.1, 0.1, 0.3};
// No silent wrong answer, on every set.
constexpr int kWrongTol[3] = {0, 0, 0};
constexpr double kMinOkFraction[3] = {0.65, 0.6, 0.0};  // gaussian (default)
constexpr double kMinOkFractionSteger[3] = {0.65, 0.5,
                                            0.0};  // steger: noisier lines, more low_quality
// Hard set: measurable frames reported ok (and right), a floor per joint
// one below the count measured on x86-64, so that a regression in recovery
// fails (gaussian: butt 0, lap 9, fillet 9, v_groove 2 of 13-15; steger: 0,
// 7, 10, 3). Under qemu-aarch64 the hard frames render a little differently:
// steger lap 6 and fillet 9, at the floor. V-groove: a frame that lost
// columns in a top plate and sees nothing in its root gap may hide its root
// (vision/doc/seam-features.md, "What one hard V-groove frame can decide");
// without the track's root height such frames are refused.
constexpr int kMinHardOk[4] = {0, 8, 8, 1};
constexpr int kMinHardOkSteger[4] = {0, 6, 9, 2};
// Trust with a margin: every frame that must not be trusted (ground truth
// flags it, or its seam point is more than kWrongMm off) has a quality at
// most this, well below SeamParams::quality_threshold (0.5), so that last-bit
// differences between platforms cannot lift one over it (measured: at most
// about 0.1 on x86-64 and under qemu-aarch64).
constexpr double kMaxUntrustedQuality = 0.3;
// The joints' specification, as an integrator sets it (SeamParams::max_gap_mm):
// the widest gap the test data's joints have (testdata/README.md: butt gap
// 0..0.4 mm, v_groove root gap 0..0.6 mm) plus two columns (0.05 mm).
constexpr double kMaxGapSpecMm[4] = {0.45, 1.0, 1.0, 0.65};
// With a search window (what tracking passes): centred on the truth's y_S
// plus a deterministic per-frame offset of up to +-kWindowOffsetMm (the
// frame-to-frame motion tracking leaves), half width kWindowHalfWidthMm.
constexpr double kWindowOffsetMm = 0.3;
constexpr double kWindowHalfWidthMm = 1.0;
// Measurable frames reported ok (and right) with the window, per joint
// (butt, lap, fillet, v_groove) and set, gaussian and steger: floors one
// below the counts measured on x86-64 (gaussian butt 20/18/0, lap 20/20/9, fillet 20/20/9, v_groove
// 19/18/2; steger 20/18/1, 20/20/9, 20/20/10, 19/15/3), so that a regression in what the window
// recovers fails. Hard butt: a window alone does not tell a dropout beside the gap from a wider
// gap (vision/doc/seam-features.md, "Butt joints under tilt"); the track's prior does.
constexpr int kMinWindowOk[4][3] = {{19, 17, 0}, {19, 19, 8}, {19, 19, 8}, {18, 17, 1}};
constexpr int kMinWindowOkSteger[4][3] = {{19, 17, 0}, {19, 19, 8}, {19, 19, 9}, {18, 14, 2}};
// No silent wrong answer with the window either (testdata hard/001.png,
// whose seam is inside one fitted line, gave one per method: gaussian a
// kink 1.0 mm off unless a windowed candidate's lines are disjoint, steger
// a hole of dropped bright columns 0.47 mm off unless such holes are
// bridged).
// Hard butt seam RMS with the window (the frames it recovers; a gap
// widened by a dropout beside it is refused, vision/doc/seam-features.md):
// measured in sample gaussian none, steger one frame at 11.8 um; out of
// sample (seed 21, frames 400-471) 29.5 um: the 25 um hard target is missed
// with a window alone, this guards the measured state.
constexpr double kWindowHardButtRmsTolMm = 0.035;
// With a tracker's prior as well (SeamWindow::expected_gap_mm and
// center_sigma_mm: what the daemon's track knows after a few ok frames):
// the window centred within +-kTrackOffsetMm of the truth's y_S (a
// deterministic per-frame offset), its sigma kTrackSigmaMm, and the track's
// gap within +-kTrackGapErr of the truth's (relative).
constexpr double kTrackOffsetMm = 0.02;
constexpr double kTrackSigmaMm = 0.03;
constexpr double kTrackGapErr = 0.05;
// V-groove: the track's root height (SeamWindow::expected_root_height_mm),
// as the daemon's track gives it: single frames scatter by
// kFrameRootSigmaMm[set] (about what they do: clean 3 um, noisy 10 um RMS of
// z), its exponential mean (weight 0.2) has a sigma a third of that, and the
// prior is off the truth by a deterministic amount of that RMS (uniform
// within +-sqrt(3) sigma).
constexpr double kFrameRootSigmaMm[3] = {0.003, 0.010, 0.010};
constexpr double kTrackRootSigmaRatio = 1.0 / 3.0;
// Hard butt with the prior: measurable frames reported ok (and right), a
// floor one below the count measured on x86-64 (gaussian 5, steger 8 of 15, at 6.5 / 7.6 um RMS y;
// without the prior 0 and 1).
constexpr int kMinTrackHardButtOk = 4;
constexpr int kMinTrackHardButtOkSteger = 7;
constexpr int kOnTheFlyFrames = 12;  // rendered per joint and set, besides testdata
constexpr int kFirstFrame = 40;      // their frame indices: 40..51
// Diagnosis: SEAMTRACK_VISION_FRAMES=N and SEAMTRACK_VISION_FIRST_FRAME=K
// render N frames from index K instead (other seeds and geometries: an
// out-of-sample check; the asserted tolerances belong to the default frames).
int env_int(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v ? std::atoi(v) : fallback;
}

const char* kSets[] = {"clean", "noisy", "hard"};

void apply_preset(Scenario& sc, int set) {
  constexpr ArtefactPreset kPresets[] = {ArtefactPreset::kClean, ArtefactPreset::kNoisy,
                                         ArtefactPreset::kHard};
  sim::apply_preset(sc.options.artefacts, kPresets[set]);
}

double frac(double x) {
  return x - std::floor(x);
}
double seq(int k, double a, double b, double lo, double hi) {
  return lo + (hi - lo) * frac(k * a + b);
}

// A frame like testdata/generate.sh makes, for index k (other k than the files use).
enum class Variant { kPreset, kNoSpeckle, kSpeckleOnly };

RenderResult render_frame(const SensorModel& sensor, JointType joint, int set, int k,
                          Variant variant = Variant::kPreset, std::uint64_t seed_offset = 0) {
  Scenario sc;
  sc.name = "accuracy";
  Workpiece& w = sc.workpiece;
  w.joint = joint;
  double zlo = -1.0, zhi = 3.0;
  switch (joint) {
    case JointType::kButt:
      w.gap_mm = seq(k, 0.3027756377, 0.05, 0.0, 0.4);
      w.mismatch_mm = seq(k, 0.1622776602, 0.43, -0.3, 0.3);
      zlo = -3.0, zhi = 3.5;
      break;
    case JointType::kLap:
      w.step_mm = seq(k, 0.3027756377, 0.21, 1.0, 2.5);
      zlo = -1.5, zhi = 3.5;
      break;
    case JointType::kFillet:
      w.opening_angle_rad = seq(k, 0.3027756377, 0.29, 75.0, 110.0) * M_PI / 180.0;
      zlo = -1.0, zhi = 3.5;
      break;
    case JointType::kVGroove:
      w.opening_angle_rad = seq(k, 0.3027756377, 0.33, 50.0, 90.0) * M_PI / 180.0;
      w.gap_mm = seq(k, 0.1622776602, 0.71, 0.0, 0.6);
      w.depth_mm = seq(k, 0.6457513111, 0.17, 1.5, 2.5);
      w.plate_thickness_mm = w.depth_mm + 1.0;
      zlo = -0.5, zhi = 3.8;
      break;
  }
  const Eigen::Vector3d p_S(0.0, seq(k, 0.6180339887, 0.11, -4.5, 4.5),
                            seq(k, 0.4142135624, 0.37, zlo, zhi));
  const double alpha = seq(k, 0.7320508076, 0.53, -15.0, 15.0) * M_PI / 180.0;
  sc.placement.T_B_W = place_seam_T_S_W(w, p_S, alpha);
  sc.options.stripe.sigma_px = seq(k, 0.2360679775, 0.19, 1.0, 2.0);
  sc.options.stripe.peak_fs = seq(k, 0.8284271247, 0.61, 0.60, 0.95);
  apply_preset(sc, set);
  Artefacts& a = sc.options.artefacts;
  if (variant == Variant::kNoSpeckle) a.speckle.enabled = false;
  if (variant == Variant::kSpeckleOnly) {
    a.read_noise.enabled = false;
    a.shot_noise.enabled = false;
    a.background.enabled = false;
  }
  const std::uint64_t seed = 50000u + 1000u * static_cast<unsigned>(joint) +
                             100u * static_cast<unsigned>(set) + static_cast<unsigned>(k) +
                             seed_offset;
  a.read_noise.seed = seed * 16 + 1;
  a.shot_noise.seed = seed * 16 + 2;
  a.speckle.seed = seed * 16 + 3;
  a.background.seed = seed * 16 + 4;
  a.ghost.seed = seed * 16 + 5;
  a.spatter.seed = seed * 16 + 6;
  a.dropouts.seed = seed * 16 + 7;
  if (set == 2 && k % 4 == 2) {
    a.dropouts.enabled = true;
    a.dropouts.at_seam = true;
  }
  return render(sensor, sc);
}

RenderResult render_frame_no_speckle(const SensorModel& sensor, JointType joint, int k) {
  return render_frame(sensor, joint, 1, k, Variant::kNoSpeckle);
}

struct Stats {
  int frames = 0, measurable = 0, ok = 0, missed = 0, wrong = 0, flagged_ok = 0, expect_flag = 0;
  int measurable_ok = 0;         // ok, right, and not flagged
  double max_untrusted_q = 0.0;  // highest quality of a flagged frame or one > kWrongMm off
  double s2_y = 0, s2_z = 0, s2_alpha = 0;  // measurable frames reported ok (within kWrongMm)
  int n_seam = 0;
  double all_s2_y = 0, all_s2_z = 0;  // every frame reported ok within kWrongMm, flagged included
  int all_n = 0;
  double stripe_s2 = 0, stripe_max = 0;
  long stripe_n = 0, stripe_far = 0;
  test::Census census;  // butt: the measurable frames by class (butt_census.hpp)
  double rms_y() const { return n_seam ? std::sqrt(s2_y / n_seam) : 0.0; }
  double all_rms() const { return all_n ? std::sqrt(std::max(all_s2_y, all_s2_z) / all_n) : 0.0; }
  double rms_z() const { return n_seam ? std::sqrt(s2_z / n_seam) : 0.0; }
  double rms_alpha_deg() const {
    return n_seam ? std::sqrt(s2_alpha / n_seam) * 180.0 / M_PI : 0.0;
  }
  double stripe_rms() const {
    return stripe_n ? std::sqrt(stripe_s2 / static_cast<double>(stripe_n)) : 0.0;
  }
};

// A V-groove's true root height above its faces' intersection, along the
// groove's normal (SeamFeatures::root_height_mm); negative if the truth has
// no such two faces.
double true_root_height_mm(const GroundTruth& gt) {
  const auto& P = gt.profile_S_mm;
  if (gt.joint != JointType::kVGroove || P.size() != 2 || P[0].size() < 3 || P[1].size() < 3)
    return -1.0;
  const auto yz = [](const Eigen::Vector3d& q) { return Eigen::Vector2d(q.y(), q.z()); };
  const Eigen::Vector2d a0 = yz(P[0][1]), a1 = yz(P[0][2]), b0 = yz(P[1][1]), b1 = yz(P[1][2]);
  const Eigen::Vector2d da = (a1 - a0).normalized(), db = (b1 - b0).normalized();
  // The faces' normals towards the sensor (-z_S), summed: the groove's normal.
  const auto to_sensor = [](const Eigen::Vector2d& d) {
    const Eigen::Vector2d n(-d.y(), d.x());
    return n.y() < 0.0 ? n : Eigen::Vector2d(-n);
  };
  const Eigen::Vector2d n = (to_sensor(da) + to_sensor(db)).normalized();
  // a0 + s da = b0 + t db
  Eigen::Matrix2d m;
  m << da, -db;
  if (std::abs(m.determinant()) < 1e-12) return -1.0;
  const Eigen::Vector2d st = m.inverse() * (b0 - a0);
  const Eigen::Vector2d x = a0 + st.x() * da;
  return std::max(0.0, n.dot(0.5 * (a1 + b0) - x));
}

void evaluate(Pipeline& pipeline, const cv::Mat& image, const GroundTruth& gt, Stats& st,
              bool verbose, const std::string& name, const SeamWindow* window = nullptr,
              test::VGrooveCensus* census = nullptr) {
  PipelineDetail d(pipeline);
  const SeamMeasurement m = pipeline.process(image, gt.roi, &d, window);
  ++st.frames;
  if (census) census->add(m, d, gt, name);
  // Stripe centres (valid columns against the exact centre line, where the
  // column shows one lit point only).
  std::vector<bool> multi(static_cast<std::size_t>(gt.image.width), false);
  for (const auto& e : gt.extra_hits) multi[static_cast<std::size_t>(e.column)] = true;
  for (int i = 0; i < d.stripe.count; ++i) {
    const int c = d.stripe.full_column(i);
    if (!d.stripe.valid[static_cast<std::size_t>(i)] || !gt.row[static_cast<std::size_t>(c)] ||
        multi[static_cast<std::size_t>(c)])
      continue;
    const double e =
        d.stripe.row_px[static_cast<std::size_t>(i)] - *gt.row[static_cast<std::size_t>(c)];
    st.stripe_s2 += e * e;
    st.stripe_max = std::max(st.stripe_max, std::abs(e));
    ++st.stripe_n;
    if (std::abs(e) > kStripeMaxTolPx) {
      ++st.stripe_far;
      if (std::getenv("SEAMTRACK_VISION_STRIPE_FAR") != nullptr) {
        std::printf(
            "[stripe-far] column %d error %+.3f px truth row %.2f coverage %.3f peak %.3f\n", c, e,
            *gt.row[static_cast<std::size_t>(c)],
            gt.coverage.empty() ? 1.0 : gt.coverage[static_cast<std::size_t>(c)],
            gt.peak_fs[static_cast<std::size_t>(c)]);
      }
    }
  }
  const bool trusted = m.status == SeamStatus::kOk;
  if (gt.expect_flag) {
    ++st.expect_flag;
    if (trusted) {
      const double err = (m.p_S - gt.seam.p_S_mm).norm();
      if (!gt.seam.visible || err > kWrongMm) ++st.flagged_ok;
    }
  }
  const double err = (m.p_S - gt.seam.p_S_mm).norm();
  if (gt.expect_flag || !gt.seam.visible || err > kWrongMm)
    st.max_untrusted_q = std::max(st.max_untrusted_q, m.quality);
  if (!gt.seam.visible) return;
  if (!gt.expect_flag) {
    ++st.measurable;
    if (!trusted) ++st.missed;
    if (gt.joint == JointType::kButt)
      test::census_add(st.census, m, d, gt, kWrongMm,
                       kMaxGapSpecMm[static_cast<int>(JointType::kButt)]);
  }
  if (trusted && err > kWrongMm) ++st.wrong;
  if (trusted) {
    ++st.ok;
    if (err <= kWrongMm) {
      st.all_s2_y += std::pow(m.p_S.y() - gt.seam.p_S_mm.y(), 2);
      st.all_s2_z += std::pow(m.p_S.z() - gt.seam.p_S_mm.z(), 2);
      ++st.all_n;
      if (!gt.expect_flag) {
        st.s2_y += std::pow(m.p_S.y() - gt.seam.p_S_mm.y(), 2);
        st.s2_z += std::pow(m.p_S.z() - gt.seam.p_S_mm.z(), 2);
        st.s2_alpha += std::pow(m.alpha_rad - gt.seam.alpha_rad, 2);
        ++st.n_seam;
        ++st.measurable_ok;
      }
    }
  }
  if (verbose) {
    std::printf(
        "[frame] %s %s q %.3f dy %+.4f dz %+.4f dalpha %+.3f deg gap %.3f/%.3f mis %.3f/%.3f "
        "(fit %.2f support %.2f geometry %.2f unique %.2f coverage %.2f) rms %.4f scatter %.4f "
        "misfit %.4f miss %.1f clutter %.2f sigma_alpha %.3f deg runner-up %.3f inner %.3f%s%s\n",
        name.c_str(), std::string(to_string(m.status)).c_str(), m.quality,
        m.p_S.y() - gt.seam.p_S_mm.y(), m.p_S.z() - gt.seam.p_S_mm.z(),
        (m.alpha_rad - gt.seam.alpha_rad) * 180 / M_PI, m.gap_mm, gt.seam.gap_mm, m.mismatch_mm,
        gt.seam.mismatch_mm, d.features.q_fit, d.features.q_support, d.features.q_geometry,
        d.features.q_unique, d.features.q_coverage, d.features.rms_mm, d.features.scatter_mm,
        d.features.misfit_mm, d.features.edge_missing_columns,
        static_cast<double>(d.features.gap_clutter_points), d.features.alpha_sigma_deg,
        d.features.runner_up_ratio, d.features.inner_step_mm,
        gt.expect_flag ? " (expect flag)" : "",
        trusted && (!gt.seam.visible || (m.p_S - gt.seam.p_S_mm).norm() > kWrongMm) ? " WRONG"
                                                                                    : "");
    // Diagnosis: the segments of the frames whose name contains this.
    const char* seg_filter = std::getenv("SEAMTRACK_VISION_SEGMENTS");
    if (seg_filter && name.find(seg_filter) != std::string::npos) {
      std::printf("  truth p_S (%.4f %.4f) features %d %d %d %d coverage %.3f\n",
                  gt.seam.p_S_mm.y(), gt.seam.p_S_mm.z(), d.features.seg[0], d.features.seg[1],
                  d.features.seg[2], d.features.seg[3], d.features.coverage);
      for (int s = 0; s < d.segments.count; ++s) {
        const Segment& g = d.segments.seg[static_cast<std::size_t>(s)];
        std::printf(
            "  seg %2d chain %d idx %3d..%3d col %6.1f..%6.1f start (%.4f %.4f) end (%.4f %.4f) "
            "len %.3f rms %.4f dir (%.4f %.4f)\n",
            s, g.chain, g.first, g.last, d.profile.column[static_cast<std::size_t>(g.first)],
            d.profile.column[static_cast<std::size_t>(g.last)], g.start.x(), g.start.y(), g.end.x(),
            g.end.y(), g.length_mm(), g.rms_mm, g.dir.x(), g.dir.y());
      }
      std::printf("  profile points %d\n", d.profile.count);
      // SEAMTRACK_VISION_AROUND=N: the profile points within N columns of the
      // truth's seam column, beside the rendered truth of their columns.
      if (const char* around = std::getenv("SEAMTRACK_VISION_AROUND")) {
        const double half = std::atof(around);
        for (int i = 0; i < d.profile.count; ++i) {
          const auto k = static_cast<std::size_t>(i);
          const double c = d.profile.column[k];
          if (std::abs(c - gt.seam.column) > half) continue;
          const auto cc = static_cast<std::size_t>(std::lround(c));
          const auto& tp = cc < gt.p_S_mm.size() ? gt.p_S_mm[cc] : std::nullopt;
          std::printf(
              "  at %3d col %5.1f yz (%.4f %.4f) peak %6.1f width %5.2f truth %s%.4f %.4f\n", i, c,
              d.profile.y_mm[k], d.profile.z_mm[k], d.profile.peak[k], d.profile.width_px[k],
              tp ? "" : "none ", tp ? tp->y() : 0.0, tp ? tp->z() : 0.0);
        }
      }
      if (d.features.seg_count >= 2) {
        // The points around the seam: the first line's last 5, the second's first 5.
        const Segment& fa = d.segments.seg[static_cast<std::size_t>(d.features.seg[0])];
        const Segment& fb = d.segments.seg[static_cast<std::size_t>(d.features.seg[1])];
        for (int i = std::max(0, fa.last - 4); i <= std::min(d.profile.count - 1, fb.first + 4);
             ++i) {
          const auto k = static_cast<std::size_t>(i);
          std::printf(
              "  pt %3d col %5.1f yz (%.4f %.4f) peak %6.1f width %5.2f da %+.4f db %+.4f\n", i,
              d.profile.column[k], d.profile.y_mm[k], d.profile.z_mm[k], d.profile.peak[k],
              d.profile.width_px[k], fa.distance(d.profile.yz(i)), fb.distance(d.profile.yz(i)));
        }
      }
    }
  }
}

class Accuracy : public ::testing::TestWithParam<std::tuple<JointType, StripeMethod>> {};

TEST_P(Accuracy, MeetsTheTargets) {
  const auto [joint, method] = GetParam();
  const SensorModel sensor = test::default_sensor();
  PipelineConfig cfg;
  cfg.sensor = sensor;
  cfg.stripe.method = method;
  cfg.stripe.full_scale_16 = 4095.0;
  cfg.seam.joint = joint;
  cfg.seam.max_gap_mm = kMaxGapSpecMm[static_cast<int>(joint)];
  // SEAMTRACK_VISION_STEEP=0 / 1: the steep-face pass off / on (diagnosis runs).
  if (const char* v = std::getenv("SEAMTRACK_VISION_STEEP")) cfg.steep.enabled = *v != '0';
  Pipeline pipeline(cfg);
  const bool verbose = std::getenv("SEAMTRACK_VISION_VERBOSE") != nullptr;
  for (int set = 0; set < 3; ++set) {
    Stats st, stw, stt;  // without / with the search window / with the track's prior too
    Stats noisy_rendered, speckle_floor;  // noisy set: its rendered frames, speckle only
    Stats no_speckle;            // noisy V-groove: the same rendered frames without speckle
    test::VGrooveCensus census;  // V-groove: the frames without a window, by class
    test::VGrooveCensus* const census_of =
        joint == JointType::kVGroove && set > 0 ? &census : nullptr;
    int files = 0;
    int index = 0;  // frame index in this set: the window's offset
    const auto both = [&](const cv::Mat& img, const GroundTruth& gt, const std::string& name) {
      evaluate(pipeline, img, gt, st, verbose, name, nullptr, census_of);
      const SeamWindow w{
          gt.seam.p_S_mm.y() + seq(index++, 0.5772156649, 0.25, -kWindowOffsetMm, kWindowOffsetMm),
          kWindowHalfWidthMm};
      evaluate(pipeline, img, gt, stw, verbose, "window/" + name, &w);
      SeamWindow tw{
          gt.seam.p_S_mm.y() + seq(index, 0.3819660113, 0.41, -kTrackOffsetMm, kTrackOffsetMm),
          kWindowHalfWidthMm};
      tw.expected_gap_mm =
          gt.seam.gap_mm * (1.0 + seq(index, 0.1415926536, 0.29, -kTrackGapErr, kTrackGapErr));
      tw.center_sigma_mm = kTrackSigmaMm;
      if (const double h = true_root_height_mm(gt); h >= 0.0) {
        const double sp = kTrackRootSigmaRatio * kFrameRootSigmaMm[set];
        const double err = std::sqrt(3.0) * sp;
        tw.expected_root_height_mm = std::max(0.0, h + seq(index, 0.2679491924, 0.37, -err, err));
        tw.root_height_sigma_mm = sp;
        tw.frame_root_sigma_mm = kFrameRootSigmaMm[set];
      }
      evaluate(pipeline, img, gt, stt, verbose, "track/" + name, &tw);
    };
    const fs::path dir = fs::path(SEAMTRACK_SOURCE_DIR) / "testdata/images" /
                         (std::string(to_string(joint)) + "_" + kSets[set]);
    std::error_code ec;
    if (fs::is_directory(dir, ec)) {
      std::vector<fs::path> pngs;
      for (const auto& e : fs::directory_iterator(dir)) {
        if (e.path().extension() == ".png") pngs.push_back(e.path());
      }
      std::sort(pngs.begin(), pngs.end());
      for (const auto& png : pngs) {
        fs::path json = png;
        json.replace_extension(".json");
        const GroundTruth gt = load_ground_truth_json(json);
        const cv::Mat img = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
        ASSERT_FALSE(img.empty()) << png;
        both(img, gt, std::string(kSets[set]) + "/" + png.filename().string());
        ++files;
      }
    }
    const int frames = env_int("SEAMTRACK_VISION_FRAMES", kOnTheFlyFrames);
    const int first_frame = env_int("SEAMTRACK_VISION_FIRST_FRAME", kFirstFrame);
    for (int k = 0; k < frames; ++k) {
      const RenderResult r = render_frame(sensor, joint, set, first_frame + k);
      if (const char* dump = std::getenv("SEAMTRACK_VISION_DUMP")) {
        // Diagnosis: the rendered frames as files `seamtrack process` reads.
        const fs::path base = fs::path(dump) / (std::string(to_string(joint)) + "_" + kSets[set] +
                                                "_rendered-" + std::to_string(k));
        fs::create_directories(base.parent_path());
        cv::imwrite(base.string() + ".png", r.image);
        save_ground_truth_json(r.truth, base.string() + ".json");
      }
      both(r.image, r.truth, std::string(kSets[set]) + "/rendered-" + std::to_string(k));
      if (set == 1) {
        // The noisy frame's stripe beside its speckle-only floor: the same
        // frame (geometry, speckle seed) with speckle alone.
        evaluate(pipeline, r.image, r.truth, noisy_rendered, false, "noisy-rendered");
        const RenderResult f =
            render_frame(sensor, joint, set, first_frame + k, Variant::kSpeckleOnly);
        evaluate(pipeline, f.image, f.truth, speckle_floor, false, "speckle-floor");
        if (joint == JointType::kVGroove) {
          const RenderResult g =
              render_frame(sensor, joint, set, first_frame + k, Variant::kNoSpeckle);
          evaluate(pipeline, g.image, g.truth, no_speckle, false, "no-speckle");
        }
      }
    }
    if (set == 1) {
      // The noisy preset's per-column stripe figure is bounded by its
      // speckle: reported beside the speckle-only floor, not against the
      // clean 0.05 px target.
      std::printf(
          "[accuracy-stripe-floor] %-8s noisy %-8s rendered frames %2d | stripe rms %.4f px | "
          "speckle only, same frames: %.4f px | ratio %.2f\n",
          std::string(to_string(joint)).c_str(), std::string(to_string(method)).c_str(),
          noisy_rendered.frames, noisy_rendered.stripe_rms(), speckle_floor.stripe_rms(),
          noisy_rendered.stripe_rms() / speckle_floor.stripe_rms());
      // The speckle bounds it: measured 0.99-1.02 of the floor for both
      // methods; read and shot noise and ambient light may add at most this.
      constexpr double kMaxOverSpeckleFloor = 1.10;
      EXPECT_LE(noisy_rendered.stripe_rms(), kMaxOverSpeckleFloor * speckle_floor.stripe_rms());
      if (joint == JointType::kVGroove) {
        // The noisy V-groove's root depth beside the same frames without
        // speckle (read and shot noise, ambient light kept): what speckle
        // adds to the seam z RMS. Measured z 9.8-15.6 um with speckle, 3.8-7.9
        // um without (in sample and frames 400, 600, both methods): without
        // speckle the frames meet the 10 um target, which bounds them here.
        std::printf(
            "[accuracy-vgroove-speckle] noisy %-8s rendered frames %2d | seam rms y %.2f z %.2f um "
            "(ok %d) | without speckle, same frames: y %.2f z %.2f um (ok %d)\n",
            std::string(to_string(method)).c_str(), noisy_rendered.frames,
            noisy_rendered.rms_y() * 1e3, noisy_rendered.rms_z() * 1e3,
            noisy_rendered.measurable_ok, no_speckle.rms_y() * 1e3, no_speckle.rms_z() * 1e3,
            no_speckle.measurable_ok);
        constexpr double kVGrooveZTargetMm = 0.010;  // issue 20: noisy V-groove seam z RMS
        EXPECT_LE(no_speckle.rms_z(), kVGrooveZTargetMm) << "noisy V-groove without speckle";
      }
    }
    std::printf(
        "[accuracy] %-8s %-5s %-8s frames %2d (files %d) | stripe rms %.4f px max %.3f px >0.5px "
        "%ld | seam rms y %.2f z %.2f um alpha %.3f deg (measurable ok) | ok %d/%d missed %d "
        "wrong %d | flag-expected %d reported ok %d (worse of y/z rms over all ok %.2f um) | "
        "untrusted max q %.3f\n",
        std::string(to_string(joint)).c_str(), kSets[set], std::string(to_string(method)).c_str(),
        st.frames, files, st.stripe_rms(), st.stripe_max, st.stripe_far, st.rms_y() * 1e3,
        st.rms_z() * 1e3, st.rms_alpha_deg(), st.measurable_ok, st.measurable, st.missed, st.wrong,
        st.expect_flag, st.ok - st.measurable_ok, st.all_rms() * 1e3, st.max_untrusted_q);
    if (census_of) {
      const std::string census_name =
          std::string("Accuracy v_groove ") + kSets[set] + " " + std::string(to_string(method)) +
          " files " + std::to_string(files) + " + frames " + std::to_string(first_frame) + ".." +
          std::to_string(first_frame + frames - 1);
      census.print(census_name.c_str());
    }
    std::printf(
        "[accuracy-window] %-8s %-5s %-8s frames %2d | window truth %+.1f..%+.1f mm, half width "
        "%.1f mm | seam rms y %.2f z %.2f um alpha %.3f deg (measurable ok) | ok %d/%d missed %d "
        "wrong %d | flag-expected %d reported ok %d | untrusted max q %.3f\n",
        std::string(to_string(joint)).c_str(), kSets[set], std::string(to_string(method)).c_str(),
        stw.frames, -kWindowOffsetMm, kWindowOffsetMm, kWindowHalfWidthMm, stw.rms_y() * 1e3,
        stw.rms_z() * 1e3, stw.rms_alpha_deg(), stw.measurable_ok, stw.measurable, stw.missed,
        stw.wrong, stw.expect_flag, stw.ok - stw.measurable_ok, stw.max_untrusted_q);
    std::printf(
        "[accuracy-track] %-8s %-5s %-8s frames %2d | window truth %+.2f..%+.2f mm, sigma %.2f "
        "mm, gap +-%.0f %% | seam rms y %.2f z %.2f um alpha %.3f deg (measurable ok) | ok %d/%d "
        "missed %d wrong %d | flag-expected %d reported ok %d | untrusted max q %.3f\n",
        std::string(to_string(joint)).c_str(), kSets[set], std::string(to_string(method)).c_str(),
        stt.frames, -kTrackOffsetMm, kTrackOffsetMm, kTrackSigmaMm, 100.0 * kTrackGapErr,
        stt.rms_y() * 1e3, stt.rms_z() * 1e3, stt.rms_alpha_deg(), stt.measurable_ok,
        stt.measurable, stt.missed, stt.wrong, stt.expect_flag, stt.ok - stt.measurable_ok,
        stt.max_untrusted_q);
    if (joint == JointType::kButt && set == 2) {
      // What one hard frame can decide (vision/doc/census.md).
      for (const auto& [what, c] : {std::pair<const char*, const test::Census&>{"", st.census},
                                    {", the track's prior,", stt.census}})
        std::printf("[accuracy-butt-census] Accuracy %s%s hard frames %d..%d + files: %s\n",
                    std::string(to_string(method)).c_str(), what, first_frame,
                    first_frame + frames - 1, test::census_text(c).c_str());
    }
    if (set < 2) {
      EXPECT_LT(st.stripe_rms(), kStripeRmsTolPx[set]) << kSets[set];
    }
    // No valid column more than 0.5 px off, held on the clean set (Steger
    // needs its wide-line row for that on steep V-groove faces). Under the
    // noisy preset's speckle thousands are.
    if (set == 0) {
      EXPECT_EQ(st.stripe_far, 0) << "clean: valid columns more than " << kStripeMaxTolPx
                                  << " px off (SEAMTRACK_VISION_STRIPE_FAR=1 lists them)";
    }
    const int j = static_cast<int>(joint);
    const bool steger = method == StripeMethod::kSteger;
    const double seam_tol = steger ? kSeamRmsTolMmSteger[j][set] : kSeamRmsTolMm[j][set];
    EXPECT_LE(st.rms_y(), seam_tol) << kSets[set];
    EXPECT_LE(st.rms_z(), seam_tol) << kSets[set];
    EXPECT_LE(st.all_rms(), kSeamRmsAllOkTolMm[set]) << kSets[set];
    EXPECT_LT(st.rms_alpha_deg(), kAlphaTargetDeg[set]) << kSets[set];
    EXPECT_LE(st.wrong, kWrongTol[set]) << kSets[set] << ": silent wrong answers";
    EXPECT_LE(st.max_untrusted_q, kMaxUntrustedQuality)
        << kSets[set] << ": a frame that must not be trusted sits near the threshold";
    const double min_ok = steger ? kMinOkFractionSteger[set] : kMinOkFraction[set];
    EXPECT_GE(st.measurable_ok, min_ok * st.measurable) << kSets[set];
    if (set == 2) {
      EXPECT_GE(st.measurable_ok, steger ? kMinHardOkSteger[j] : kMinHardOk[j])
          << "hard set: fewer measurable frames reported ok than the floor";
    }
    // With the window: no silent wrong answer,
    // the seam targets, and at least as many frames ok as measured.
    EXPECT_EQ(stw.wrong, 0) << kSets[set] << ": silent wrong answers with the window";
    const double window_tol =
        joint == JointType::kButt && set == 2 ? kWindowHardButtRmsTolMm : seam_tol;
    EXPECT_LE(stw.rms_y(), window_tol) << kSets[set] << " with the window";
    EXPECT_LE(stw.rms_z(), window_tol) << kSets[set] << " with the window";
    EXPECT_LT(stw.rms_alpha_deg(), kAlphaTargetDeg[set]) << kSets[set] << " with the window";
    EXPECT_GE(stw.measurable_ok, steger ? kMinWindowOkSteger[j][set] : kMinWindowOk[j][set])
        << kSets[set] << ": fewer measurable frames ok with the window than measured";
    EXPECT_GE(stw.measurable_ok, st.measurable_ok)
        << kSets[set] << ": the window lost frames the whole-profile search had";
    // With the track's prior as well: no silent wrong answer, no untrusted
    // frame near the threshold, and the hard butt frames it recovers within
    // the hard target.
    EXPECT_EQ(stt.wrong, 0) << kSets[set] << ": silent wrong answers with the track's prior";
    EXPECT_LE(stt.max_untrusted_q, kMaxUntrustedQuality) << kSets[set] << " with the prior";
    const double track_tol = (joint == JointType::kButt && set == 2) || joint == JointType::kVGroove
                                 ? kSeamTargetMm[set]
                                 : seam_tol;
    EXPECT_LE(stt.rms_y(), track_tol) << kSets[set] << " with the track's prior";
    EXPECT_LE(stt.rms_z(), track_tol) << kSets[set] << " with the track's prior";
    EXPECT_LT(stt.rms_alpha_deg(), kAlphaTargetDeg[set]) << kSets[set] << " with the prior";
    // The root prior flags frames that contradict it: the V-groove sets keep
    // the floor of frames ok that holds without it.
    if (joint == JointType::kVGroove) {
      EXPECT_GE(stt.measurable_ok, min_ok * stt.measurable) << kSets[set] << " with the prior";
    }
    if (joint == JointType::kButt && set == 2) {
      EXPECT_GE(stt.measurable_ok, steger ? kMinTrackHardButtOkSteger : kMinTrackHardButtOk)
          << "hard butt: fewer frames ok with the track's prior than measured";
    }
  }
}

// The clean V-groove of the VGrooveRoot tests: 60 deg, 2 mm deep, 3 mm
// plates, root gap `gap_mm`, its root at kVRootS in S (facing the sensor).
const Eigen::Vector3d kVRootS(0.0, 0.3, 1.0);
Scenario v_groove_scene(const std::string& name, double gap_mm) {
  Scenario sc;
  sc.name = name;
  sc.workpiece.joint = JointType::kVGroove;
  sc.workpiece.gap_mm = gap_mm;
  sc.workpiece.depth_mm = 2.0;
  sc.workpiece.plate_thickness_mm = 3.0;
  sc.workpiece.opening_angle_rad = 60.0 * M_PI / 180.0;
  sc.placement.T_B_W = place_seam_T_S_W(sc.workpiece, kVRootS, 0.0);
  return sc;
}

// The V-groove root prior rests on this (SeamWindow): the root's height
// above the faces' intersection is a property of the seam, not of the angle
// at which the laser line crosses it, while the gap seen along the line
// grows as 1 / cos of that angle. A clean 60 deg V with a 0.3 mm root gap,
// turned about the sensor's z axis through its root by 0, 15 and 30 deg.
TEST(VGrooveRoot, ItsHeightDoesNotChangeWithTheAngleAtWhichTheLaserCrossesIt) {
  constexpr double kGapMm = 0.3;
  constexpr double kHeightTolMm = 0.001;  // measured: 0.2606, 0.2605, 0.2603 mm
  constexpr double kGapTolMm = 0.003;     // measured: 0.3009, 0.3115, 0.3471 mm
  const SensorModel sensor = test::default_sensor();
  PipelineConfig cfg;
  cfg.sensor = sensor;
  cfg.seam.joint = JointType::kVGroove;
  Pipeline pipeline(cfg);
  PipelineDetail d(pipeline);
  double h0 = -1.0;
  for (const double yaw_deg : {0.0, 15.0, 30.0}) {
    Scenario sc = v_groove_scene("v_yaw", kGapMm);
    Transform turn = Transform::Identity();
    turn.translate(kVRootS);
    turn.rotate(Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()));
    turn.translate(-kVRootS);
    sc.placement.T_B_W = turn * sc.placement.T_B_W;
    const RenderResult r = render(sensor, sc);
    const SeamMeasurement m = pipeline.process(r.image, sensor.roi, &d);
    ASSERT_EQ(m.status, SeamStatus::kOk) << "yaw " << yaw_deg;
    EXPECT_NEAR(m.gap_mm, kGapMm / std::cos(yaw_deg * M_PI / 180.0), kGapTolMm) << yaw_deg;
    if (h0 < 0.0) h0 = d.features.root_height_mm;
    EXPECT_NEAR(d.features.root_height_mm, h0, kHeightTolMm) << "yaw " << yaw_deg;
  }
  EXPECT_GT(h0, 0.2);  // 0.15 mm / tan(30 deg) = 0.26 mm
}

// Below root_gap_min_mm (0.03 mm) a root gap is not reported, but its root
// still lies above the faces' intersection, by half the gap over tan(half
// the opening): 17 um for 0.02 mm on a 60 deg V. Taking the intersection
// as the root there puts it up to 37 um deep (a 0.036 mm gap read as 0.025).
// Clean 60 deg V-grooves with small root gaps.
TEST(VGrooveRoot, ASmallRootGapsRootLiesAboveTheFacesIntersection) {
  constexpr double kRootTolMm = 0.005;  // measured 1.0-1.3 um; 17-24 um as the intersection
  const SensorModel sensor = test::default_sensor();
  PipelineConfig cfg;
  cfg.sensor = sensor;
  cfg.seam.joint = JointType::kVGroove;
  Pipeline pipeline(cfg);
  for (const double gap : {0.02, 0.025, 0.028}) {
    const Scenario sc = v_groove_scene("v_small_gap", gap);
    const RenderResult r = render(sensor, sc);
    const SeamMeasurement m = pipeline.process(r.image, sensor.roi);
    ASSERT_EQ(m.status, SeamStatus::kOk) << "gap " << gap;
    const Eigen::Vector3d e = m.p_S - r.truth.seam.p_S_mm;
    std::printf("[small-gap] gap %.3f mm: root off y %+.4f z %+.4f mm, gap read %.3f\n", gap, e.y(),
                e.z(), m.gap_mm);
    EXPECT_NEAR(e.y(), 0.0, kRootTolMm) << "gap " << gap;
    EXPECT_NEAR(e.z(), 0.0, kRootTolMm) << "gap " << gap;
  }
}

// A V-groove whose root lies near the ROI's first or last row: the faces'
// last columns there are cut by the ROI's edge (the extractor drops lines
// within edge_margin_fwhm of it), and where the faces stop is the ROI's
// edge, not the root: with the root 2 rows inside the last row, reading the
// cut as the root would put it 0.12 mm high in every frame.
// No frame may be ok farther than kSeamTargetMm[0] off.
TEST(VGrooveRoot, AFaceEndCutByTheRoiEdgeIsNotTheRoot) {
  constexpr double kOkTolMm = kSeamTargetMm[0];
  constexpr int kClearRows = 6;  // a root this far above the last row is seen whole
  constexpr int kCutRows = 2;    // ... this close is not
  SensorModel sensor = test::default_sensor();
  const Scenario sc = v_groove_scene("v_roi_edge", 0.3);
  const Roi full = sensor.roi;
  const double root_row = render(sensor, sc).truth.seam.row;
  for (const int below : {12, 8, 6, 5, 4, 3, 2, 1, 0}) {
    // The ROI's last row `below` rows under the root's row.
    const int last = static_cast<int>(std::lround(root_row)) + below;
    const int first = std::max(full.y, last - 127);
    sensor.roi = Roi{full.x, first, full.width, last - first + 1};
    PipelineConfig cfg;
    cfg.sensor = sensor;
    cfg.seam.joint = JointType::kVGroove;
    Pipeline pipeline(cfg);
    const RenderResult r = render(sensor, sc);
    const SeamMeasurement m = pipeline.process(r.image, sensor.roi);
    const double err = m.status == SeamStatus::kOk ? (m.p_S - r.truth.seam.p_S_mm).norm() : -1.0;
    std::printf("[roi-edge] last row %+d from the root: %s q %.3f error %.4f mm\n", below,
                std::string(to_string(m.status)).c_str(), m.quality, err);
    if (m.status == SeamStatus::kOk) {
      EXPECT_LE(err, kOkTolMm) << "last row " << below << " below the root";
    }
    // Measured: ok and within 1 um from 5 rows on; low_quality from 4
    // (edge_margin_fwhm cuts the faces' last columns).
    if (below >= kClearRows) {
      EXPECT_EQ(m.status, SeamStatus::kOk) << "last row " << below << " below the root";
    } else if (below <= kCutRows) {
      EXPECT_NE(m.status, SeamStatus::kOk) << "last row " << below << " below the root";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    JointsAndMethods, Accuracy,
    ::testing::Combine(::testing::Values(JointType::kButt, JointType::kLap, JointType::kFillet,
                                         JointType::kVGroove),
                       ::testing::Values(StripeMethod::kGaussian, StripeMethod::kSteger)),
    [](const ::testing::TestParamInfo<std::tuple<JointType, StripeMethod>>& pinfo) {
      return std::string(to_string(std::get<0>(pinfo.param))) + "_" +
             std::string(to_string(std::get<1>(pinfo.param)));
    });

// A hard butt frame (the on-the-fly frame 429: JointsAndMethods' hard
// rendered-29 with SEAMTRACK_VISION_FIRST_FRAME=400, out of sample): a
// spatter blob lies in a 0.38 mm gap within 35 um of the far plate's line,
// and the segmentation took its 10 columns (its light rising from 0.12 of
// the plate's to clipping and fading again before a lost column) as that
// plate's first ones: the gap read 0.13 mm, the seam 0.13 mm off, ok at q
// 0.61 (gaussian) and 0.65 (steger). The plate's edge lies at either end of
// such a run (faded_end_run_mm): the end's doubt refuses it.
TEST(ButtPlateEnd, ASpotOfLightOnAPlatesLineBeforeALostColumnIsNoEdge) {
  const SensorModel sensor = test::default_sensor();
  const RenderResult r = render_frame(sensor, JointType::kButt, 2, 429);
  ASSERT_TRUE(r.truth.seam.visible);
  for (const StripeMethod method : {StripeMethod::kGaussian, StripeMethod::kSteger}) {
    PipelineConfig cfg;
    cfg.sensor = sensor;
    cfg.stripe.method = method;
    cfg.stripe.full_scale_16 = 4095.0;
    cfg.seam.joint = JointType::kButt;
    cfg.seam.max_gap_mm = kMaxGapSpecMm[static_cast<int>(JointType::kButt)];
    Pipeline pipeline(cfg);
    PipelineDetail d(pipeline);
    const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
    const double err = (m.p_S - r.truth.seam.p_S_mm).norm();
    EXPECT_EQ(d.features.butt_geometry.end_doubt, 0.0) << to_string(method);
    EXPECT_TRUE(m.status != SeamStatus::kOk || err <= kWrongMm)
        << to_string(method) << " q " << m.quality << " err " << err;
  }
}

}  // namespace
}  // namespace seamtrack::vision

namespace seamtrack::vision {
namespace {

// The noisy preset without its laser speckle (read and shot noise, ambient
// light kept): the per-column centre error the methods reach when speckle,
// which moves the apparent centre itself, is absent.
TEST(AccuracyNoSpeckle, StripeCentreMeetsTheTarget) {
  // The target is 0.05 px (met thanks to the ROI edge margin: lines the
  // first or last row cut would be the largest errors); measured gaussian
  // about 0.025, steger 0.029 px.
  constexpr double kGaussianRmsTolPx = 0.05;
  constexpr double kStegerRmsTolPx = 0.05;
  const SensorModel sensor = test::default_sensor();
  for (StripeMethod method : {StripeMethod::kGaussian, StripeMethod::kSteger}) {
    Stats st;
    for (int j = 0; j < kJointTypeCount; ++j) {
      PipelineConfig cfg;
      cfg.sensor = sensor;
      cfg.stripe.method = method;
      cfg.seam.joint = static_cast<JointType>(j);
      Pipeline pipeline(cfg);
      for (int k = 0; k < 4; ++k) {
        RenderResult r = render_frame_no_speckle(sensor, static_cast<JointType>(j), 60 + k);
        evaluate(pipeline, r.image, r.truth, st, false, "no-speckle");
      }
    }
    std::printf(
        "[accuracy] noisy without speckle, %s: stripe rms %.4f px max %.3f px >0.5px %ld (%ld "
        "columns)\n",
        std::string(to_string(method)).c_str(), st.stripe_rms(), st.stripe_max, st.stripe_far,
        st.stripe_n);
    EXPECT_LT(st.stripe_rms(),
              method == StripeMethod::kGaussian ? kGaussianRmsTolPx : kStegerRmsTolPx)
        << to_string(method);
  }
}

}  // namespace
}  // namespace seamtrack::vision

namespace seamtrack::vision {
namespace {

// What the noisy preset's laser speckle alone does to the stripe centre: the
// same geometry rendered with speckle only (no read or shot noise, no
// ambient light) under several speckle seeds. The per-column error is then
// the speckle's own shift of the apparent centre (the exact centre line is
// the truth); no per-column estimator can remove it. Along the stripe the
// speckle decorrelates within a few columns while the true line is smooth,
// so a local line fit over neighbouring columns (profile-level smoothing, as
// the segment fits do) averages it down: both figures are printed.
TEST(AccuracySpeckleOnly, SpeckleAloneMovesTheCentreBeyondThePerColumnTarget) {
  constexpr double kStripeTargetPx = 0.05;  // the per-column stripe target
  constexpr double kSpeckleFactor = 5.0;    // speckle alone: more than 5x the target
  constexpr double kSmoothedTolPx = 0.06;   // after +-40 columns: about the target
  constexpr int kSeeds = 4;
  constexpr int kSpans = 2;
  constexpr int kHalfSpan[kSpans] = {8, 40};  // means along the stripe over +-8 and +-40 columns
  constexpr double kStraightTruthPx = 0.02;   // truth locally straight to this (second difference)
  const SensorModel sensor = test::default_sensor();
  for (StripeMethod method : {StripeMethod::kGaussian, StripeMethod::kSteger}) {
    double s2 = 0.0, s2_smooth[kSpans] = {0.0, 0.0};
    long n = 0, n_smooth[kSpans] = {0, 0};
    for (int j = 0; j < kJointTypeCount; ++j) {
      PipelineConfig cfg;
      cfg.sensor = sensor;
      cfg.stripe.method = method;
      cfg.seam.joint = static_cast<JointType>(j);
      Pipeline pipeline(cfg);
      PipelineDetail d(pipeline);
      for (int k = 0; k < 2; ++k) {
        for (int seed = 0; seed < kSeeds; ++seed) {
          const RenderResult r = render_frame(sensor, static_cast<JointType>(j), 1, 60 + k,
                                              Variant::kSpeckleOnly, 7919u * (seed + 1));
          pipeline.process(r.image, r.truth.roi, &d);
          const auto& gt = r.truth;
          std::vector<bool> multi(static_cast<std::size_t>(gt.image.width), false);
          for (const auto& e : gt.extra_hits) multi[static_cast<std::size_t>(e.column)] = true;
          auto usable = [&](int i) {
            if (i < 0 || i >= d.stripe.count || !d.stripe.valid[static_cast<std::size_t>(i)])
              return false;
            const auto c = static_cast<std::size_t>(d.stripe.full_column(i));
            return gt.row[c].has_value() && !multi[c];
          };
          for (int i = 0; i < d.stripe.count; ++i) {
            if (!usable(i)) continue;
            const auto c = static_cast<std::size_t>(d.stripe.full_column(i));
            const double e = d.stripe.row_px[static_cast<std::size_t>(i)] - *gt.row[c];
            s2 += e * e;
            ++n;
            // Local line through the measured rows of +-h columns, where all
            // are usable and the truth is straight there (on a straight truth
            // and a symmetric window the line's value at the centre is the
            // mean of the rows).
            for (int sp = 0; sp < kSpans; ++sp) {
              const int hs = kHalfSpan[sp];
              bool ok = true;
              for (int o = -hs; o <= hs && ok; ++o) ok = usable(i + o);
              if (!ok) continue;
              const double t0 = *gt.row[c - hs], t1 = *gt.row[c], t2 = *gt.row[c + hs];
              if (std::abs(t0 - 2.0 * t1 + t2) > kStraightTruthPx) continue;
              double sy = 0.0;
              for (int o = -hs; o <= hs; ++o)
                sy += d.stripe.row_px[static_cast<std::size_t>(i + o)];
              const double es = sy / (2 * hs + 1) - t1;
              s2_smooth[sp] += es * es;
              ++n_smooth[sp];
            }
          }
        }
      }
    }
    const double rms = std::sqrt(s2 / static_cast<double>(n));
    double rms_smooth[kSpans];
    for (int sp = 0; sp < kSpans; ++sp)
      rms_smooth[sp] = std::sqrt(s2_smooth[sp] / static_cast<double>(std::max(n_smooth[sp], 1L)));
    std::printf(
        "[accuracy] speckle only (noisy preset's speckle, %d seeds), %s: per-column rms %.4f px "
        "(%ld columns); mean along the stripe over +-%d columns %.4f px (%ld), over +-%d "
        "columns %.4f px (%ld)\n",
        kSeeds, std::string(to_string(method)).c_str(), rms, n, kHalfSpan[0], rms_smooth[0],
        n_smooth[0], kHalfSpan[1], rms_smooth[1], n_smooth[1]);
    // The claims README makes: speckle alone puts the per-column centre
    // far beyond the 0.05 px target; averaging along the stripe falls
    // about as 1 / sqrt(columns / 3) and reaches the target's order only
    // over about 80 columns (what a segment fit spans).
    EXPECT_GT(rms, kSpeckleFactor * kStripeTargetPx) << to_string(method);
    EXPECT_GT(n_smooth[1], 1000) << to_string(method);
    EXPECT_LT(rms_smooth[1], kSmoothedTolPx) << to_string(method);
  }
}

}  // namespace
}  // namespace seamtrack::vision

namespace seamtrack::vision {
namespace {

// ---- random scenes: tilt up to +-25 deg for every joint, butt joints under
// tilt with gaps 0..1 mm and diffuse or shiny walls, pure steps ----
// Frames drawn from the ranges of tests/vision/synthetic.hpp (SceneRanges,
// documented in sim/README.md "Random test scenes") with the committed seed
// kRandomSeed (in sample: the assertions hold for these) and with the seed
// SEAMTRACK_VISION_SEED (default kRandomSeed + 1; out of sample: reported
// beside, never asserted), plus the committed testdata/images/<family>_<set>/
// files drawn from the same ranges (reported with the in-sample frames).
constexpr std::uint64_t kRandomSeed = 20;
constexpr int kRandomFrames = 48;  // per case, set and seed
// The targets for scenes drawn at random (vision/README.md), printed beside
// the figures; asserted where met.
constexpr double kTargetOkFraction[3] = {0.95, 0.95, 0.60};  // butt under tilt
constexpr double kTargetRmsMm[3] = {0.010, 0.010, 0.025};    // butt under tilt, pure steps
constexpr double kTargetMaxMm = 0.030;                       // butt under tilt, clean and noisy
constexpr double kTargetStepGapMm = 0.02;                    // pure steps: reported gap

// What the pipeline holds today on the in-sample frames (seed kRandomSeed,
// kRandomFrames per set, and the committed files), per case (butt-tilt,
// pure-step, tilted lap, fillet, v_groove) and set (clean, noisy, hard):
// regression guards, not the targets. Measured on x86-64 (ok %, worse of
// y/z RMS um, silent wrong answers): butt-tilt 96.2/98.1/5.4 %, 9.7/7.8/5.0 um;
// pure-step 84.6/73.1/7.7 %, 4.2/11.3/7.2 um; lap
// 100/91.8/42.1 %, 4.4/7.4/14.3 um; fillet 100/98.0/54.1 %, 0.03/2.3/7.4 um;
// v_groove 83.7/81.6/29.7 %, 6.1/18.4/29.3 um; no wrong answer on the rest.
// Floors of ok frames about 10 points below the measured fraction (one
// frame's worth of platform difference and more); RMS ceilings at the
// target where it is met, else about 1.4 times the measured figure.
constexpr double kRandomMinOk[5][3] = {{0.55, 0.45, 0.0},
                                       {0.75, 0.65, 0.0},
                                       {0.95, 0.85, 0.30},
                                       {0.95, 0.90, 0.40},
                                       {0.75, 0.70, 0.20}};
constexpr double kRandomRmsTolMm[5][3] = {{0.015, 0.018, 0.025},
                                          {0.010, 0.016, 0.025},
                                          {0.010, 0.010, 0.025},
                                          {0.010, 0.010, 0.025},
                                          {0.010, 0.026, 0.042}};
// Silent wrong answers (ok but > kWrongMm off): none, on every set.
constexpr int kRandomMaxWrong[5][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {0, 0, 0}};

struct RandomCase {
  SceneFamily family;
  JointType joint;
};
const RandomCase kRandomCases[] = {{SceneFamily::kButtTilt, JointType::kButt},
                                   {SceneFamily::kPureStep, JointType::kButt},
                                   {SceneFamily::kTilted, JointType::kLap},
                                   {SceneFamily::kTilted, JointType::kFillet},
                                   {SceneFamily::kTilted, JointType::kVGroove}};

std::string case_name(const RandomCase& c) {
  return c.family == SceneFamily::kTilted ? "tilted-" + std::string(to_string(c.joint))
                                          : std::string(to_string(c.family));
}

struct RandomStats {
  int frames = 0, files = 0, measurable = 0, ok = 0, wrong = 0;
  int shiny_measurable = 0, shiny_ok = 0;
  double s2_y = 0.0, s2_z = 0.0, max_err = 0.0;  // measurable frames ok within kWrongMm
  double gap_s2 = 0.0, gap_max = 0.0;            // measured - true gap, same frames
  double reported_gap_sum = 0.0, reported_gap_max = 0.0;
  void add(const SeamMeasurement& m, const GroundTruth& gt, bool shiny) {
    ++frames;
    const bool trusted = m.status == SeamStatus::kOk;
    const double err = (m.p_S - gt.seam.p_S_mm).norm();
    if (trusted && (!gt.seam.visible || err > kWrongMm)) ++wrong;
    if (!gt.seam.visible || gt.expect_flag) return;
    ++measurable;
    if (shiny) ++shiny_measurable;
    if (!trusted || err > kWrongMm) return;
    ++ok;
    if (shiny) ++shiny_ok;
    const double dy = m.p_S.y() - gt.seam.p_S_mm.y(), dz = m.p_S.z() - gt.seam.p_S_mm.z();
    s2_y += dy * dy;
    s2_z += dz * dz;
    max_err = std::max({max_err, std::abs(dy), std::abs(dz)});
    const double dg = m.gap_mm - gt.seam.gap_mm;
    gap_s2 += dg * dg;
    gap_max = std::max(gap_max, std::abs(dg));
    reported_gap_sum += m.gap_mm;
    reported_gap_max = std::max(reported_gap_max, m.gap_mm);
  }
  double ok_fraction() const { return measurable ? static_cast<double>(ok) / measurable : 0.0; }
  // Seam RMS, the worse of y and z.
  double rms() const { return ok ? std::sqrt(std::max(s2_y, s2_z) / ok) : 0.0; }
  double gap_rms() const { return ok ? std::sqrt(gap_s2 / ok) : 0.0; }
  double reported_gap_mean() const { return ok ? reported_gap_sum / ok : 0.0; }
  std::string line(bool step) const {
    char b[320];
    std::snprintf(b, sizeof b,
                  "ok %5.1f %% (%d/%d; shiny walls %d/%d) rms %6.2f um max %6.2f um wrong %d "
                  "gap err rms %6.2f max %6.2f um",
                  100.0 * ok_fraction(), ok, measurable, shiny_ok, shiny_measurable, rms() * 1e3,
                  max_err * 1e3, wrong, gap_rms() * 1e3, gap_max * 1e3);
    std::string s = b;
    if (step) {
      std::snprintf(b, sizeof b, " reported gap mean %.3f max %.3f mm", reported_gap_mean(),
                    reported_gap_max);
      s += b;
    }
    return s;
  }
};

// Butt under tilt, the drawn frames (not the committed files): the ok
// frames within kWrongMm split by the nearer plate's shadow
// (test::shadow_truth, as ButtTilt's [accuracy-butt-shadow]): those that
// cannot tell the gap from a step (0 < gap <= the stretch the nearer
// plate's corner hides), their largest error and bound (gap / 2), and the
// seam RMS and max (worse of y, z) over the decidable ones; those within a
// column of the shadow (its farther edge in the one column after the
// shadow's end: ShadowTruth::within_column) and those beyond it. A frame
// beyond a column over the max target is listed by index.
struct RandomShadow {
  int ok = 0, undecidable = 0, within = 0, decidable = 0;
  double und_max = 0.0, und_bound = 0.0, s2_y = 0.0, s2_z = 0.0, dec_max = 0.0;
  double within_max = 0.0, within_bound = 0.0;
  int beyond = 0;  // decidable and beyond a column of the shadow
  double b2_y = 0.0, b2_z = 0.0, beyond_max = 0.0;
  std::string unexplained;
  void add(const SeamMeasurement& m, const GroundTruth& gt, const test::ShadowTruth& sh, int k) {
    if (m.status != SeamStatus::kOk || !gt.seam.visible || gt.expect_flag) return;
    const double dy = m.p_S.y() - gt.seam.p_S_mm.y(), dz = m.p_S.z() - gt.seam.p_S_mm.z();
    if (std::hypot(dy, dz) > kWrongMm) return;
    ++ok;
    const double err = std::max(std::abs(dy), std::abs(dz));
    if (sh.undecidable) {
      ++undecidable;
      und_max = std::max(und_max, err);
      und_bound = std::max(und_bound, sh.bound_mm);
    } else {
      if (sh.within_column) {
        ++within;
        within_max = std::max(within_max, err);
        within_bound = std::max(within_bound, sh.bound_mm);
      } else {
        ++beyond;
        b2_y += dy * dy;
        b2_z += dz * dz;
        beyond_max = std::max(beyond_max, err);
      }
      ++decidable;
      s2_y += dy * dy;
      s2_z += dz * dz;
      dec_max = std::max(dec_max, err);
    }
    if (err > kTargetMaxMm && !sh.undecidable && !sh.within_column)
      unexplained += (unexplained.empty() ? " (frame " : ", ") + std::to_string(k);
  }
  void print(const char* set, std::uint64_t seed) const {
    const double rms = decidable ? std::sqrt(std::max(s2_y, s2_z) / decidable) : 0.0;
    const double rms_beyond = beyond ? std::sqrt(std::max(b2_y, b2_z) / beyond) : 0.0;
    std::printf(
        "[accuracy-random-shadow] butt-tilt %s seed %llu: ok %d; undecidable by the shadow %d "
        "(max %.2f um, bound up to %.2f um); decidable %d: seam RMS %.2f um, max %.2f um, of "
        "which within a column of the shadow %d (max %.2f um, bound up to %.2f um); beyond a "
        "column %d: seam RMS %.2f um, max %.2f um; over %.0f um beyond a column%s\n",
        set, static_cast<unsigned long long>(seed), ok, undecidable, 1e3 * und_max, 1e3 * und_bound,
        decidable, 1e3 * rms, 1e3 * dec_max, within, 1e3 * within_max, 1e3 * within_bound, beyond,
        1e3 * rms_beyond, 1e3 * beyond_max, 1e3 * kTargetMaxMm,
        unexplained.empty() ? ": none" : (unexplained + ")").c_str());
  }
};

std::uint64_t out_of_sample_seed() {
  const char* v = std::getenv("SEAMTRACK_VISION_SEED");
  return v ? std::strtoull(v, nullptr, 10) : kRandomSeed + 1;
}

class AccuracyRandom : public ::testing::TestWithParam<RandomCase> {};

TEST_P(AccuracyRandom, ReportsInAndOutOfSampleFigures) {
  const RandomCase rc = GetParam();
  int ci = 0;  // index into kRandomCases (the tolerance tables' row)
  while (kRandomCases[ci].family != rc.family || kRandomCases[ci].joint != rc.joint) ++ci;
  const SensorModel sensor = test::default_sensor();
  PipelineConfig cfg;
  cfg.sensor = sensor;
  cfg.stripe.full_scale_16 = 4095.0;
  cfg.seam.joint = rc.joint;
  // The joints' specification (SeamParams::max_gap_mm): the widest gap the
  // ranges have plus two columns (0.05 mm).
  cfg.seam.max_gap_mm = rc.joint == JointType::kButt      ? kSceneRanges.butt_gap_mm[1] + 0.05
                        : rc.joint == JointType::kVGroove ? kSceneRanges.v_root_gap_mm[1] + 0.05
                                                          : 1.0;
  if (const char* v = std::getenv("SEAMTRACK_VISION_STEEP")) cfg.steep.enabled = *v != '0';
  Pipeline pipeline(cfg);
  const bool verbose = std::getenv("SEAMTRACK_VISION_VERBOSE") != nullptr;
  const std::uint64_t oos_seed = out_of_sample_seed();
  const int frames = env_int("SEAMTRACK_VISION_FRAMES", kRandomFrames);
  const std::string name = case_name(rc);
  const bool step = rc.family == SceneFamily::kPureStep;
  for (int set = 0; set < 3; ++set) {
    RandomStats in, out;
    // The committed files of this case and set.
    const fs::path dir = fs::path(SEAMTRACK_SOURCE_DIR) / "testdata/images" /
                         ((rc.family == SceneFamily::kTilted ? std::string("tilted")
                                                             : std::string(to_string(rc.family))) +
                          "_" + kSets[set]);
    std::error_code ec;
    if (fs::is_directory(dir, ec)) {
      std::vector<fs::path> pngs;
      for (const auto& e : fs::directory_iterator(dir)) {
        if (e.path().extension() == ".png") pngs.push_back(e.path());
      }
      std::sort(pngs.begin(), pngs.end());
      for (const auto& png : pngs) {
        fs::path json = png;
        json.replace_extension(".json");
        const GroundTruth gt = load_ground_truth_json(json);
        if (gt.joint != rc.joint) continue;
        const cv::Mat img = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
        ASSERT_FALSE(img.empty()) << png;
        const bool shiny = gt.scenario_json.find("\"shiny\":true") != std::string::npos;
        const SeamMeasurement m = pipeline.process(img, gt.roi);
        in.add(m, gt, shiny);
        ++in.files;
        if (verbose) {
          Stats st;
          evaluate(pipeline, img, gt, st, true,
                   name + "/" + kSets[set] + "/" + png.filename().string());
        }
      }
    }
    for (const std::uint64_t seed : {kRandomSeed, oos_seed}) {
      RandomStats& st = seed == kRandomSeed ? in : out;
      test::VGrooveCensus vcensus;  // V-groove: each frame's class, each wrong answer named
      RandomShadow shadow;          // butt under tilt, clean and noisy: the shadow's split
      for (int k = 0; k < frames; ++k) {
        const RandomScene s = random_scene(rc.family, rc.joint, set, seed, k);
        const RenderResult r = render(sensor, s.scenario);
        PipelineDetail detail(pipeline);
        const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &detail);
        st.add(m, r.truth, s.shiny_walls);
        if (rc.family == SceneFamily::kButtTilt && set < 2)
          shadow.add(m, r.truth, test::shadow_truth(sensor, s.scenario), k);
        if (rc.joint == JointType::kVGroove) {
          const std::string frame_name = std::string(kSets[set]) + " seed " + std::to_string(seed) +
                                         " frame " + std::to_string(k);
          const std::string cls = vcensus.add(m, detail, r.truth, frame_name);
          const double err = (m.p_S - r.truth.seam.p_S_mm).norm();
          if (m.status == SeamStatus::kOk &&
              (!r.truth.seam.visible || err > kWrongMm || r.truth.expect_flag))
            std::printf("[accuracy-random] %s wrong: %s off %.3f mm q %.3f: %s\n", name.c_str(),
                        frame_name.c_str(), err, m.quality,
                        cls.empty() ? "flagged by the truth" : cls.c_str());
        }
        if (verbose) {
          Stats dummy;
          evaluate(pipeline, r.image, r.truth, dummy, true,
                   name + "/" + kSets[set] + "/seed" + std::to_string(seed) + "-" +
                       std::to_string(k) + (s.shiny_walls ? "-shiny" : "-diffuse"));
        }
      }
      if (rc.family == SceneFamily::kButtTilt && set < 2) shadow.print(kSets[set], seed);
      if (rc.joint == JointType::kVGroove) {
        const std::string census_name =
            "AccuracyRandom " + name + " " + kSets[set] + " seed " + std::to_string(seed);
        vcensus.print(census_name.c_str());
      }
    }
    std::printf(
        "[accuracy-random] %-15s %-5s gaussian | in sample (seed %llu, %d frames + %d files): %s | "
        "out of sample (seed %llu, %d frames): %s\n",
        name.c_str(), kSets[set], static_cast<unsigned long long>(kRandomSeed),
        in.frames - in.files, in.files, in.line(step).c_str(),
        static_cast<unsigned long long>(oos_seed), out.frames, out.line(step).c_str());
    if (rc.joint == JointType::kButt) {
      if (step) {
        std::printf(
            "[accuracy-random] %-15s %-5s targets: reported gap <= %.2f mm, rms <= %.0f um, no "
            "wrong answer\n",
            name.c_str(), kSets[set], kTargetStepGapMm, kTargetRmsMm[0] * 1e3);
      } else {
        std::printf(
            "[accuracy-random] %-15s %-5s targets: ok >= %.0f %%, rms <= %.0f um, max <= %.0f "
            "um (clean, noisy), no wrong answer\n",
            name.c_str(), kSets[set], 100.0 * kTargetOkFraction[set], kTargetRmsMm[set] * 1e3,
            kTargetMaxMm * 1e3);
      }
    }
    // Assertions: what the pipeline holds today on the in-sample frames
    // (the default frame count only: another count is a diagnosis run).
    if (frames == kRandomFrames) {
      EXPECT_LE(in.wrong, kRandomMaxWrong[ci][set]) << name << " " << kSets[set];
      EXPECT_GE(in.ok_fraction(), kRandomMinOk[ci][set]) << name << " " << kSets[set];
      EXPECT_LE(in.rms(), kRandomRmsTolMm[ci][set]) << name << " " << kSets[set];
    }
  }
}

// One AccuracyRandom frame (joint; family; set 0/1/2: clean, noisy, hard;
// seed, frame k) through the suite's pipeline (its configuration: the
// joint's widest gap plus two columns, as ReportsInAndOutOfSampleFigures).
struct RandomFrameResult {
  SeamMeasurement m;
  SeamFeatures f;
  GroundTruth gt;
  double err_mm = 0.0;
};
RandomFrameResult measure_random(JointType joint, SceneFamily family, int set, std::uint64_t seed,
                                 int k) {
  const SensorModel sensor = test::default_sensor();
  PipelineConfig cfg;
  cfg.sensor = sensor;
  cfg.stripe.full_scale_16 = 4095.0;
  cfg.seam.joint = joint;
  cfg.seam.max_gap_mm = joint == JointType::kButt      ? kSceneRanges.butt_gap_mm[1] + 0.05
                        : joint == JointType::kVGroove ? kSceneRanges.v_root_gap_mm[1] + 0.05
                                                       : 1.0;
  Pipeline pipeline(cfg);
  const RandomScene s = random_scene(family, joint, set, seed, k);
  const RenderResult r = render(sensor, s.scenario);
  PipelineDetail d(pipeline);
  RandomFrameResult out;
  out.m = pipeline.process(r.image, r.truth.roi, &d);
  out.f = d.features;
  out.gt = r.truth;
  out.err_mm = (out.m.p_S - r.truth.seam.p_S_mm).norm();
  return out;
}
RandomFrameResult measure_random_butt(int set, std::uint64_t seed, int k,
                                      SceneFamily family = SceneFamily::kButtTilt) {
  return measure_random(JointType::kButt, family, set, seed, k);
}
RandomFrameResult measure_random_vgroove(int set, std::uint64_t seed, int k) {
  return measure_random(JointType::kVGroove, SceneFamily::kTilted, set, seed, k);
}

// A rule's frames (AccuracyRandom tilted-v_groove, one set): each refused
// (status not ok) or kept (ok, within right_mm of the truth). check(r,
// refused) asserts what the rule itself reads on the frame first; failures
// name the frame's seed and index.
struct RuleFrame {
  std::uint64_t seed;
  int k;
  bool refused;
};
template <class Check>
void expect_refused_or_kept(int set, std::initializer_list<RuleFrame> frames, double right_mm,
                            Check check) {
  for (const RuleFrame& fr : frames) {
    SCOPED_TRACE("seed " + std::to_string(fr.seed) + " frame " + std::to_string(fr.k));
    const RandomFrameResult r = measure_random_vgroove(set, fr.seed, fr.k);
    check(r, fr.refused);
    if (fr.refused) {
      EXPECT_NE(r.m.status, SeamStatus::kOk) << "q " << r.m.quality << " off " << r.err_mm;
    } else {
      EXPECT_EQ(r.m.status, SeamStatus::kOk);
      EXPECT_LT(r.err_mm, right_mm);
    }
  }
}

// Light at a V-groove root edge on its face's own course in the image
// (seam_features.cpp, v_groove_edge_light_on_face_course): AccuracyRandom
// tilted-v_groove hard, seed 30 frame 104, a shiny groove whose -y face's
// last columns hold another surface's reflection: the stripe there is wider
// (FWHM up to 2x the face's), its centres up to 0.08 mm deeper than the
// face's line, and the face stopped 8 columns short of its edge (its light
// runs on along its course 11 columns past that end). Four of those points
// lie below the root the short end gives, in that edge's band, and read as
// a land wall; the root stood at the ends, 0.17 mm too shallow (gap 0.35 mm
// for 0.15) at q 1.0. Each lies within half the face's FWHM of its
// stripe's course and is as bright as its end: the face's own light, no
// wall, and with a dropout seen elsewhere the hidden root refuses the
// frame. Seed 23 frame 91 likewise (2 points, the root 0.10 mm too
// shallow). Seed 20 frame 105, whose wall at the -y edge is dim (0.2-0.35
// of the face's peak) and leaves the course, keeps its ok answer within
// 25 um.
TEST(VGrooveWallOnFaceCourse, AFacesOwnLightPastItsEndIsNoLandWall) {
  constexpr int kHard = 2;
  constexpr double kRightMm = 0.025;
  expect_refused_or_kept(kHard, {{30, 104, true}, {23, 91, true}, {20, 105, false}}, kRightMm,
                         [](const RandomFrameResult& r, bool refused) {
                           ASSERT_TRUE(r.gt.seam.visible);
                           if (!refused) return;
                           EXPECT_GT(r.err_mm, kWrongMm);
                           EXPECT_EQ(r.f.v_groove_geometry.hidden_root, 0.0);
                         });
}

// Light at a V-groove root edge narrower than the laser line
// (seam_features.cpp, v_groove_edge_light_streak): AccuracyRandom
// tilted-v_groove hard, seed 20 frame 83, flagged by the truth: a dropout
// over the root cut both faces at one depth, and a spatter streak (15
// columns of FWHM 2.1-2.5 px beside faces of 5-11 px) crossing the -y edge's
// band 1.7 mm below the root read as that land's wall: both edges "seen",
// the 9.5 clutter points between the ends set aside, and the root stood at
// the faces' ends, 0.30 mm too shallow, at q 1.0. The streak is no wall:
// no edge is seen, and the frame is refused. Seed 38 frame 77, whose +y
// wall is the narrowest of the hard frames' walls that decide an ok answer
// (0.63 of its face's FWHM on average), keeps its answer within 25 um.
TEST(VGrooveWallStreak, LightNarrowerThanTheLaserLineIsNoLandWall) {
  constexpr int kHard = 2;
  constexpr double kRightMm = 0.025;
  expect_refused_or_kept(kHard, {{20, 83, true}, {38, 77, false}}, kRightMm,
                         [](const RandomFrameResult& r, bool refused) {
                           ASSERT_TRUE(r.gt.seam.visible);
                           if (!refused) return;
                           EXPECT_GT(r.err_mm, kWrongMm);
                           EXPECT_FALSE(r.f.v_groove_edges_seen);
                         });
}

// A reflection's points at a V-groove root edge show no edge
// (seam_features.cpp, v_groove_edge_reflection_points): AccuracyRandom
// tilted-v_groove hard, seed 60 frame 94, flagged by the truth: a dropout
// over the root, its reflection's run (5 points marked by
// mark_reflection_runs) in the +y edge's band read as that land's wall:
// both edges "seen", the 5.5 clutter points between the ends set aside, the
// root 0.20 mm too shallow at q 0.95. Without them no edge is seen, the
// clutter counts and the frame is refused. Seed 24 frame 23, a 0.59 mm gap
// whose +y wall runs 13 points at its edge, 2 of them marked, keeps both
// edges seen (3.2 clutter points set aside) and its answer within 25 um.
TEST(VGrooveWallReflection, AReflectionsPointsAtAnEdgeShowNoEdge) {
  constexpr int kHard = 2;
  constexpr double kRightMm = 0.025;
  expect_refused_or_kept(kHard, {{60, 94, true}, {24, 23, false}}, kRightMm,
                         [](const RandomFrameResult& r, bool refused) {
                           ASSERT_TRUE(r.gt.seam.visible);
                           EXPECT_EQ(r.f.v_groove_edges_seen, !refused);
                           if (refused) {
                             EXPECT_GT(r.err_mm, kWrongMm);
                           }
                         });
}

// A V-groove land wall seen beyond the root edge the faces' ends give
// (seam_features.cpp, v_groove_wall_beyond_edge_mm): AccuracyRandom
// tilted-v_groove noisy, seed 44 frame 66, a 0.21 mm root gap whose -y
// face's steep last columns hold the +y land wall's light: the face grew
// onto it, its end set the root 0.18 mm too deep (gap 0.06 mm) at q 0.92,
// and the wall's 4 points below the root lie 0.09 mm beyond the other edge.
// Refused by that check. Seed 29 frame 63, a 0.15 mm root gap read as none
// (both faces grown onto the walls' light, the root at their intersection
// 0.12 mm too deep at q 0.69) with a wall of 2 points below that closed
// root: refused (v_groove_wall_under_closed_root). Seed 20 frame 10 (a 0.20
// mm gap, its wall of 6 points at the deeper end's edge) keeps its ok answer
// within 25 um.
TEST(VGrooveWallBeyondEdge, AFaceGrownOntoTheGapsWallLightIsRefused) {
  constexpr int kNoisy = 1;
  constexpr double kRightMm = 0.025;
  expect_refused_or_kept(kNoisy, {{44, 66, true}, {29, 63, true}, {20, 10, false}}, kRightMm,
                         [](const RandomFrameResult& r, bool refused) {
                           EXPECT_EQ(r.f.v_groove_geometry.edge_wall, refused ? 0.0 : 1.0);
                         });
}

// A V-groove root read without a gap below which a land wall's run lies
// (seam_features.cpp, v_groove_wall_edge_height_mm): AccuracyRandom
// tilted-v_groove noisy, seed 42 frame 124, a 0.22 mm root gap whose +y
// face grew onto the -y land's wall, lit and seen through the gap below the
// faces' intersection: the root read there, 0.20 mm off at q 0.62; seed 51
// frame 112 (a 0.16 mm gap, 0.13 mm off at q 0.77) and seed 42 frame 118
// (a 0.13 mm gap, 0.12 mm off at q 0.75) alike. The walls' runs lie across
// the groove where their edges are, 0.12-0.21 mm up the faces: refused
// (hidden_root 0). Seed 46 frame 8, a 0.05 mm gap read as none with a wall's
// run whose edge lies 0.025 mm up the face, keeps its ok answer, within 0.05
// mm (where the hidden root's ramp starts).
TEST(VGrooveWallEdgeHeight, AWallUnderARootReadWithoutAGapPlacesTheRoot) {
  constexpr int kNoisy = 1;
  constexpr double kHiddenRootRampStartMm = 0.05;  // hidden_root_depth_factor: 1 up to here
  expect_refused_or_kept(kNoisy,
                         {{42, 124, true}, {51, 112, true}, {42, 118, true}, {46, 8, false}},
                         kHiddenRootRampStartMm, [](const RandomFrameResult& r, bool refused) {
                           EXPECT_EQ(r.m.gap_mm, 0.0);
                           EXPECT_EQ(r.f.v_groove_geometry.hidden_root, refused ? 0.0 : 1.0);
                         });
}

// A V-groove root set below the higher face's end where that face's light
// stops in the image (seam_features.cpp, v_groove_course_light):
// AccuracyRandom tilted-v_groove noisy, seed 27 frame 116, a 0.55 mm root
// gap read 0.36 mm: the -y face grew past its edge onto its land's wall,
// its deeper end set the root, 0.21 mm off at q 0.55, while the +y face's
// course from its end down to that root holds 0.01 of its own light; seed 50
// frame 134 (a 0.32 mm gap read 0.16 mm, 0.13 mm off at q 0.93) alike:
// refused (hidden_root 0). Seed 20 frame 10, whose higher face lost its
// last columns (its course there 0.86 of its light), keeps its ok answer
// within 25 um.
TEST(VGrooveCourseLight, AFaceWhoseLightStopsAboveTheRootEndsAtTheRootsEdge) {
  constexpr int kNoisy = 1;
  constexpr double kRightMm = 0.025;
  expect_refused_or_kept(kNoisy, {{27, 116, true}, {50, 134, true}, {20, 10, false}}, kRightMm,
                         [](const RandomFrameResult& r, bool refused) {
                           EXPECT_EQ(r.f.v_groove_geometry.hidden_root, refused ? 0.0 : 1.0);
                         });
}

// A dark course where the frame's dropout lies elsewhere is evidence the
// root is hidden (seam_features.cpp, v_groove_course_dropout): AccuracyRandom
// tilted-v_groove hard, seed 53 frame 84 (out of sample), a dropout seen at
// a top plate or top edge (0.88 mm), a 0.23 mm gap read closed, the root
// 0.14 mm too deep at q 0.54: the higher face's course to that root holds
// 0.19 of its light while both its columns hold the gap wall's light (255)
// below it, no dropout there; seed 29 frame 94 (in sample) alike, a 0.25 mm
// gap read 0.16 mm, 0.13 mm off at q 0.95, one of its two course columns
// dark (a dropout darkens 0.1 mm, four columns or more): both refused
// (hidden_root 0).
TEST(VGrooveCourseLight, ADropoutElsewhereLeavesADarkCourseEvidence) {
  constexpr int kHard = 2;
  struct Frame {
    std::uint64_t seed;
    int k;
  };
  for (const Frame fr : {Frame{53, 84}, Frame{29, 94}}) {
    const RandomFrameResult r = measure_random_vgroove(kHard, fr.seed, fr.k);
    ASSERT_TRUE(r.gt.seam.visible) << "seed " << fr.seed << " frame " << fr.k;
    ASSERT_FALSE(r.gt.expect_flag) << "seed " << fr.seed << " frame " << fr.k;
    EXPECT_GT(r.err_mm, kWrongMm) << "seed " << fr.seed << " frame " << fr.k;
    EXPECT_EQ(r.f.v_groove_geometry.hidden_root, 0.0) << "seed " << fr.seed << " frame " << fr.k;
    EXPECT_NE(r.m.status, SeamStatus::kOk)
        << "seed " << fr.seed << " frame " << fr.k << " q " << r.m.quality << " off " << r.err_mm;
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, AccuracyRandom, ::testing::ValuesIn(kRandomCases),
                         [](const ::testing::TestParamInfo<RandomCase>& pinfo) {
                           std::string n = case_name(pinfo.param);
                           for (char& ch : n)
                             if (ch == '-') ch = '_';
                           return n;
                         });

// Hard butt-tilt frames (seed 20 frame 68, in sample; seed 29 frame 56)
// whose seam was read on a dropout: a plate lost 11-12 columns (0.28-0.33
// mm) without a step, the plates tilted 12-18 deg, and no light in those
// columns (the real gap, 0.03 mm, elsewhere; or at the view's end). A gap
// there would show its lit side face through the opening; the dark stretch
// is a dropout's, and the seam may lie anywhere in it (unlit_hole: the
// dropout-room gate). Without the rule: ok at q 0.82 and 0.73, 3.3 and 3.0
// mm off. Real gaps under such a tilt with a diffuse (dim) wall keep their
// answer: clean seed 41 frame 43 (0.92 mm, 13 deg), noisy seed 37 frame 16
// (0.33 mm, 13 deg), clean seed 44 frame 17 (0.13 mm, 13 deg).
TEST(AccuracyRandomButt, ADarkHoleWhereATiltedGapWouldShowItsWallIsADropout) {
  for (const auto& [seed, k] : {std::pair<std::uint64_t, int>{20, 68}, {29, 56}}) {
    const RandomFrameResult r = measure_random_butt(2, seed, k);
    ASSERT_TRUE(r.gt.seam.visible);
    EXPECT_TRUE(r.f.unlit_hole) << "seed " << seed << " frame " << k;
    EXPECT_NE(r.m.status, SeamStatus::kOk)
        << "seed " << seed << " frame " << k << " q " << r.m.quality << " err " << r.err_mm;
  }
  for (const auto& [set, seed, k] :
       {std::tuple<int, std::uint64_t, int>{0, 41, 43}, {1, 37, 16}, {0, 44, 17}}) {
    const RandomFrameResult r = measure_random_butt(set, seed, k);
    EXPECT_FALSE(r.f.unlit_hole) << "set " << set << " seed " << seed << " frame " << k;
    EXPECT_EQ(r.m.status, SeamStatus::kOk) << "set " << set << " seed " << seed << " frame " << k;
    EXPECT_LE(r.err_mm, kWrongMm) << "set " << set << " seed " << seed << " frame " << k;
  }
}

// Hard pure steps (shiny walls, gap 0) read with a gap: the lower plate's
// first columns beside the step hold its light with other light over it
// (wide points pulled up to 0.11 mm beyond its line), read off its line, so
// its edge was placed past them: seed 21 frame 101 with a 0.21 mm gap
// (0.10 mm off at q 0.85) and seed 45 frame 127 with 0.20 mm (0.11 mm off at
// q 0.63). Light in every column between the edges, none deeper beyond the
// lower plate than the step: gap 0 is not excluded (lit_stretch_gap_mm, the
// hidden-gap ramp). A real 0.76 mm gap whose columns show its wall running
// 1.7 mm down into it (noisy butt-tilt seed 24 frame 56) keeps its answer.
TEST(AccuracyRandomButt, LightInEveryColumnBesideAStepLeavesGapZeroOpen) {
  for (const auto& [seed, k] : {std::pair<std::uint64_t, int>{21, 101}, {45, 127}}) {
    const RandomFrameResult r = measure_random_butt(2, seed, k, SceneFamily::kPureStep);
    ASSERT_TRUE(r.gt.seam.visible);
    // The doubt is the gap read (the two computed along differently rounded paths).
    constexpr double kSameGapTolMm = 1e-6;
    EXPECT_NEAR(r.f.hidden_gap_mm, r.m.gap_mm, kSameGapTolMm) << "seed " << seed << " frame " << k;
    EXPECT_NE(r.m.status, SeamStatus::kOk)
        << "seed " << seed << " frame " << k << " q " << r.m.quality << " err " << r.err_mm;
  }
  const RandomFrameResult r = measure_random_butt(1, 24, 56);
  EXPECT_EQ(r.m.status, SeamStatus::kOk) << "q " << r.m.quality;
  EXPECT_LE(r.err_mm, kWrongMm);
}

// A junction read with gap 0 and a step within the plates' scatter shows no
// joint (no_joint_seen): hard butt-tilt seed 49 frame 2, a ghost widening
// 10 columns of one plate's stripe, split at a lost column, read as a 3 um
// step at 24 um RMS (the real 0.06 mm gap 0.88 mm away): ok at q 0.66
// without the rule. Pure steps whose step is smallest against their RMS
// among the right ok frames (3.8 times it: noisy seed 43 frame 131, 0.055
// mm; hard seed 42 frame 81, 0.085 mm) keep their answer.
TEST(AccuracyRandomButt, GapZeroAndAStepWithinTheLinesScatterIsNoJoint) {
  const RandomFrameResult r = measure_random_butt(2, 49, 2);
  ASSERT_TRUE(r.gt.seam.visible);
  EXPECT_EQ(r.f.butt_geometry.end_doubt, 0.0)
      << "gap " << r.m.gap_mm << " mismatch " << r.m.mismatch_mm;
  EXPECT_NE(r.m.status, SeamStatus::kOk) << "q " << r.m.quality << " err " << r.err_mm;
  for (const auto& [set, seed, k] :
       {std::tuple<int, std::uint64_t, int>{1, 43, 131}, {2, 42, 81}}) {
    const RandomFrameResult step = measure_random_butt(set, seed, k, SceneFamily::kPureStep);
    EXPECT_EQ(step.m.status, SeamStatus::kOk)
        << "set " << set << " seed " << seed << " frame " << k << " q " << step.m.quality;
    EXPECT_EQ(step.m.gap_mm, 0.0) << "set " << set << " seed " << seed << " frame " << k;
    EXPECT_LE(step.err_mm, kWrongMm) << "set " << set << " seed " << seed << " frame " << k;
  }
}

// The two plates' ranges, grown back to abut, are handed over again: hard
// pure step seed 31 frame 80, a smeared point between the segmentation's
// ranges kept hand_over_split off them, trim_outliers took three of the
// upper plate's four points off the lower plate's start and left the
// fourth: the step's column read as the lower plate's, the seam 0.106 mm
// off at q 0.59. Handed over, the step lies in its column.
TEST(AccuracyRandomButt, PlateRangesGrownBackToAbutAreHandedOverAgain) {
  const RandomFrameResult r = measure_random_butt(2, 31, 80, SceneFamily::kPureStep);
  ASSERT_TRUE(r.gt.seam.visible);
  constexpr double kStepPlacedMm = 0.03;  // about one column
  EXPECT_LE(r.err_mm, kStepPlacedMm) << "status " << to_string(r.m.status) << " q " << r.m.quality;
}

}  // namespace
}  // namespace seamtrack::vision
