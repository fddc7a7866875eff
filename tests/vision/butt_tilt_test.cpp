// Butt joints under tilt: scenes drawn at random from documented
// ranges with a fixed seed (SEAMTRACK_VISION_SEED=N draws another sample:
// an out-of-sample check; the asserted figures belong to the default seed),
// rendered with the renderer's exact ground truth, measured by the pipeline.
//
// Ranges: seam normal tilted by |alpha| <= 25 deg (the laser then lights one
// gap wall, which the camera sees), gap 0..1 mm, mismatch -0.5..+0.5 mm,
// seam point y_S -4..4 mm, z_S -2.5..3 mm, stripe sigma 1.0..2.0 px, peak
// 0.6..0.95 of full scale; the walls diffuse (Lambert: a wall lit at
// grazing incidence is dim) or bright (every surface 1/sin|alpha| times
// brighter, capped at 3: the wall about as bright as the plate, the plates'
// stripe clipped); artefact presets clean, noisy, hard. Pure steps: gap 0,
// |mismatch| 0.05..0.5 mm, the same other ranges.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <initializer_list>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "butt_census.hpp"
#include "seamtrack/sim/render.hpp"
#include "seamtrack/vision/pipeline.hpp"
#include "synthetic.hpp"

namespace seamtrack::vision {
namespace {

using sim::apply_preset;
using sim::ArtefactPreset;
using sim::Artefacts;
using sim::GroundTruth;
using sim::place_seam_T_S_W;
using sim::render;
using sim::RenderResult;
using sim::Scenario;
using sim::Workpiece;
using test::Census;
using test::census_add;
using test::census_text;
using test::CensusClass;
using test::kClassCount;
using test::kClassNames;
using test::kClassWrong;

constexpr double kDeg = M_PI / 180.0;
constexpr std::uint64_t kDefaultSeed = 20;  // committed: what CI asserts
constexpr double kMaxAlphaDeg = 25.0;
constexpr double kMaxGapMm = 1.0;
constexpr double kMaxMismatchMm = 0.5;
// The joint's specification (SeamParams::max_gap_mm): the widest gap drawn
// plus two columns (2 x 25.4 um).
constexpr double kGapSpecMm = kMaxGapMm + 0.05;
constexpr double kWrongMm = 0.1;  // "silent wrong answer": ok but farther off than this

std::uint64_t seed_from_env() {
  const char* v = std::getenv("SEAMTRACK_VISION_SEED");
  return v ? std::strtoull(v, nullptr, 10) : kDefaultSeed;
}
int frames_from_env(int fallback) {
  const char* v = std::getenv("SEAMTRACK_VISION_BUTT_FRAMES");
  return v ? std::atoi(v) : fallback;
}

enum class Kind { kTilted, kStep };

struct Scene {
  Scenario sc;
  bool bright = false;
};

Scene draw(std::mt19937_64& rng, Kind kind, int set) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const auto in = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  Scene s;
  Scenario& sc = s.sc;
  sc.name = "butt_tilt";
  Workpiece& w = sc.workpiece;
  w.joint = JointType::kButt;
  if (kind == Kind::kTilted) {
    w.gap_mm = in(0.0, kMaxGapMm);
    w.mismatch_mm = in(-kMaxMismatchMm, kMaxMismatchMm);
  } else {
    w.gap_mm = 0.0;
    w.mismatch_mm = (u(rng) < 0.5 ? -1.0 : 1.0) * in(0.05, kMaxMismatchMm);
  }
  const double alpha = in(-kMaxAlphaDeg, kMaxAlphaDeg) * kDeg;
  s.bright = u(rng) < 0.5;
  if (s.bright) w.optics.diffuse = std::min(3.0, 1.0 / std::max(std::sin(std::abs(alpha)), 1e-3));
  const Eigen::Vector3d p_S(0.0, in(-4.0, 4.0), in(-2.5, 3.0));
  sc.placement.T_B_W = place_seam_T_S_W(w, p_S, alpha);
  sc.options.stripe.sigma_px = in(1.0, 2.0);
  sc.options.stripe.peak_fs = in(0.6, 0.95);
  constexpr ArtefactPreset kPresets[] = {ArtefactPreset::kClean, ArtefactPreset::kNoisy,
                                         ArtefactPreset::kHard};
  Artefacts& a = sc.options.artefacts;
  apply_preset(a, kPresets[set]);
  std::uniform_int_distribution<std::uint64_t> seeds;
  a.read_noise.seed = seeds(rng);
  a.shot_noise.seed = seeds(rng);
  a.speckle.seed = seeds(rng);
  a.background.seed = seeds(rng);
  a.ghost.seed = seeds(rng);
  a.spatter.seed = seeds(rng);
  a.dropouts.seed = seeds(rng);
  return s;
}

// The nearer plate's shadow: test::shadow_truth (butt_census.hpp).
using test::kColumnAlongPlateMm;
using test::shadow_truth;
using test::ShadowTruth;

// What one hard frame can decide ([butt-hard-bound], vision/doc/census.md,
// "What one hard frame can decide"), from the truth and the generator's ranges,
// not from the pipeline. The hard preset's random dropouts (render.cpp:
// length_px x U(0.5, 1.5), factor 0, anywhere in the ROI; 2 a frame) blacken
// 7 to 23 whole columns; the gap is drawn from 0..kMaxGapMm. A dark stretch
// between the two plates' light (the gap, the nearer plate's shadow and any
// dropout beside them) holding room for a dropout is, from the stripe alone,
// the gap at either end (down to 0, the rest a dropout or two) as well as the
// whole stretch: the hypotheses' seams span the stretch, and no answer lies
// within kWrongMm of all of them once it is wider than 2 kWrongMm (beyond what
// the nearer plate's shadow explains). A gap the nearer plate's corner hides,
// over 2 kWrongMm, is undecidable too (ShadowTruth). Evidence that separates them:
// - the stretch: fewer dark columns than the shortest dropout, or no wider
//   than 2 kWrongMm plus the shadow;
// - a lit wall seen (light in the stretch on neither plate, in a column no
//   dropout darkens): it places its plate's edge, and where the laser's and
//   camera's rays past the other plate's corner cut it above its foot (the
//   shallower of the two cuts, each growing with the gap: one edge fits),
//   its seen end places that corner; seen to its foot, the corner lies at
//   least as far as the rays through the foot put it, at most at the
//   stretch's end: decided where those lie within 2 kWrongMm. Counted
//   decidable whatever else the frame holds (optimistic: an upper bound);
// - the ghost (render.cpp: the stripe of the mirror column about the seam,
//   14 x U(0.8, 1.2) rows below, within 60 columns of the seam, drawn without
//   the dropout factor): over a dropout it shows the mirrored plate, over the
//   gap nothing, so it tells the gap's columns from a dropout's where its rows
//   lie in the ROI over the whole stretch. This is the simulator's model of a
//   reflection, not a property of real ones: counted apart;
// - the count: the preset draws random_count dropouts a frame; as many dark
//   runs away from the stretch (lit columns between) leave none for it. A
//   property of the test data, not of a sensor: counted apart, before the
//   ghost.
constexpr double kBrightWallFs = 0.2;
enum BoundClass { kBoundStretch, kBoundWall, kBoundCount_, kBoundGhost, kBoundNone, kBoundCount };
constexpr const char* kBoundNames[kBoundCount] = {"stretch", "wall", "count only", "ghost only",
                                                  "none"};
struct BoundTruth {
  BoundClass cls = kBoundNone;
  int dark_columns = 0;
  double stretch_mm = 0.0;
  double wall_peak_fs = 0.0;  // the brightest seen wall column's peak (truth)
  // Wall frames: how deep below its top the rays past the other plate's
  // corner end the wall's seen light (the laser's or the camera's, the
  // shallower; infinite: neither cuts it).
  double wall_cut_mm = std::numeric_limits<double>::quiet_NaN();
};
BoundTruth hard_bound(const SensorModel& sensor, const GroundTruth& gt, const Scene& s,
                      const ShadowTruth& shadow) {
  BoundTruth out;
  const sim::Workpiece& w = s.sc.workpiece;
  const Artefacts& a = s.sc.options.artefacts;
  const Transform T_W_S = s.sc.placement.T_B_W.inverse();
  const double g2 = 0.5 * w.gap_mm;
  const int n = static_cast<int>(gt.p_S_mm.size());
  // 0 dark (no light, or a dropout's column), 1 a plate's light, 2 other light (a wall).
  const auto kind = [&](int c, double* y_W) {
    const auto uc = static_cast<std::size_t>(c);
    if (gt.dropout[uc] || !gt.p_S_mm[uc]) return 0;
    const Eigen::Vector3d x = T_W_S * *gt.p_S_mm[uc];
    if (y_W) *y_W = x.y();
    const double z_plate = (x.y() < 0.0 ? -0.5 : 0.5) * w.mismatch_mm;
    constexpr double kOnMm = 1e-3;
    return std::abs(x.y()) >= g2 - kOnMm && std::abs(x.z() - z_plate) < kOnMm ? 1 : 2;
  };
  const int cs = static_cast<int>(std::lround(gt.seam.column));
  if (cs < 0 || cs >= n) return out;
  // A gap the nearer plate's corner hides (ShadowTruth::undecidable) reads as
  // a step, the seam gap/2 off: beyond kWrongMm nothing in the frame tells it.
  if (shadow.undecidable && 0.5 * w.gap_mm > kWrongMm) return out;
  double y_l = 0.0, y_r = 0.0;
  if (kind(cs, nullptr) == 1) {
    out.cls = kBoundStretch;
    return out;
  }
  int cl = cs, cr = cs;
  while (cl >= 0 && kind(cl, &y_l) != 1) --cl;
  while (cr < n && kind(cr, &y_r) != 1) ++cr;
  if (cl < 0 || cr >= n) return out;  // a plate not in view
  out.dark_columns = cr - cl - 1;
  out.stretch_mm = out.dark_columns * std::abs(y_r - y_l) / (cr - cl);
  const int shortest_dropout = static_cast<int>(std::floor(0.5 * a.dropouts.length_px));
  const bool random_dropouts = a.dropouts.enabled && a.dropouts.random_count > 0;
  if (!random_dropouts || out.dark_columns < shortest_dropout ||
      out.stretch_mm - shadow.hidden_mm <= 2.0 * kWrongMm) {
    out.cls = kBoundStretch;
    return out;
  }
  // The wall's deepest sampled column: a dropout within 2 columns of it may
  // hide the wall's continuation (its seen end then places nothing).
  constexpr double kWallSeenSigmas = 5.0;
  int c_deep = -1;
  double depth = -1.0;
  for (int c = cl + 1; c < cr; ++c) {
    double y = 0.0;
    // Seen: its peak kWallSeenSigmas of the read noise above the dark (the
    // gap's rows hold no other laser light).
    if (kind(c, &y) != 2 ||
        gt.peak_fs[static_cast<std::size_t>(c)] < kWallSeenSigmas * a.read_noise.sigma_fs)
      continue;
    const Eigen::Vector3d x = T_W_S * *gt.p_S_mm[static_cast<std::size_t>(c)];
    const double d = x.z() - (x.y() < 0.0 ? -0.5 : 0.5) * w.mismatch_mm;
    if (d > depth) depth = d, c_deep = c;
    out.wall_peak_fs = std::max(out.wall_peak_fs, gt.peak_fs[static_cast<std::size_t>(c)]);
  }
  constexpr double kFootMm = 0.05;
  bool foot_decides = false;
  constexpr int kHiddenContinuationColumns = 2;
  // Where the rays past the other plate's top corner meet the wall (from
  // the scene's geometry: each column's truth samples the steep wall at one
  // row only): lit from the laser's origin and seen from the camera's down
  // to the shallower cut, below its top.
  if (c_deep >= 0) {
    const Eigen::Vector3d x = T_W_S * *gt.p_S_mm[static_cast<std::size_t>(c_deep)];
    const double side = x.y() < 0.0 ? -1.0 : 1.0;  // the wall's plate
    const double y_wall = side * g2, z_top = side * 0.5 * w.mismatch_mm;
    const double y_corner = -side * g2, z_corner = -z_top;
    const LaserPlane& lp = sensor.laser_plane_S;
    const Eigen::Vector3d o = s.sc.options.stripe.laser_origin_S_mm;
    out.wall_cut_mm = std::numeric_limits<double>::infinity();
    const double z_foot = z_top + w.plate_thickness_mm;
    double reach_foot = 0.0;  // the other corner's least distance from the wall with the foot seen
    for (const Eigen::Vector3d& o_S :
         {Eigen::Vector3d(o - (lp.n_S.dot(o) - lp.d_mm) * lp.n_S), sensor.camera_centre_S()}) {
      const Eigen::Vector3d q = T_W_S * o_S;
      const double u = (y_wall - q.y()) / (y_corner - q.y());
      if (!(u > 1.0)) continue;  // the corner does not lie between the origin and the wall
      out.wall_cut_mm = std::min(out.wall_cut_mm, q.z() + u * (z_corner - q.z()) - z_top);
      const double u_f = (z_corner - q.z()) / (z_foot - q.z());
      reach_foot = std::max(reach_foot, std::abs(q.y() + u_f * (y_wall - q.y()) - y_wall));
    }
    depth = out.wall_cut_mm;
    // Seen to its foot, the wall says only that the other corner lies at
    // least reach_foot from it; the stretch's end on that side, at most its
    // distance: that interval's half within kWrongMm decides.
    const double end_dist = std::abs((side < 0.0 ? y_r : y_l) - y_wall);
    foot_decides = std::isfinite(out.wall_cut_mm) &&
                   out.wall_cut_mm >= w.plate_thickness_mm - kFootMm &&
                   0.5 * (end_dist - reach_foot) <= kWrongMm;
  }
  if (c_deep >= 0 && (depth < w.plate_thickness_mm - kFootMm || foot_decides)) {
    bool hidden = false;
    for (int c = std::max(0, c_deep - kHiddenContinuationColumns);
         c <= std::min(n - 1, c_deep + kHiddenContinuationColumns); ++c)
      hidden = hidden || gt.dropout[static_cast<std::size_t>(c)];
    if (!hidden) {
      out.cls = kBoundWall;
      return out;
    }
  }
  // The dropouts' dark runs away from the stretch (truth): all the preset
  // draws seen there, none can lie in it.
  int runs_away = 0;
  for (int c = 0; c < n; ++c) {
    const bool dark_start = gt.dropout[static_cast<std::size_t>(c)] &&
                            (c == 0 || !gt.dropout[static_cast<std::size_t>(c - 1)]);
    if (!dark_start) continue;
    int e = c;
    while (e + 1 < n && gt.dropout[static_cast<std::size_t>(e + 1)]) ++e;
    if (e < cl || c > cr) ++runs_away;
  }
  if (runs_away >= a.dropouts.random_count) {
    out.cls = kBoundCount_;
    return out;
  }
  // The ghost over the stretch: within its span of the seam, its rows (the
  // plates' rows at the stretch's ends, the largest offset drawn, 3 of its
  // widest sigma) inside the ROI.
  const double span = a.ghost.half_span_px;
  const double reach = 1.2 * a.ghost.offset_px + 3.0 * a.ghost.sigma_scale * 2.0;
  const double row_max =
      std::max(*gt.row[static_cast<std::size_t>(cl)], *gt.row[static_cast<std::size_t>(cr)]);
  const bool in_span =
      std::abs(cl - gt.seam.column) <= span && std::abs(cr - gt.seam.column) <= span;
  if (a.ghost.enabled && in_span && row_max + reach <= gt.roi.y + gt.roi.height - 0.5)
    out.cls = kBoundGhost;
  return out;
}

// One ok frame (within kWrongMm) with its shadow truth.
struct OkFrame {
  int k = 0;
  double ey = 0.0, ez = 0.0;  // seam point error, mm
  ShadowTruth shadow;
};

struct Figures {
  Census census;
  test::Ledger ledger;
  std::vector<OkFrame> ok_frames;  // for [accuracy-butt-shadow]
  int frames = 0, measurable = 0, ok = 0, wrong = 0, no_seam = 0, low_q = 0;
  // Measurable frames with a dropout (ground truth) within kDropoutNearColumns
  // of the gap's edges, and with one elsewhere in the view only.
  int dropout_at_gap = 0, dropout_elsewhere = 0;
  // The hard set's frames by what one frame can decide (hard_bound), each
  // by its census class.
  int bound[kBoundCount][kClassCount] = {};
  int bound_gate[kBoundCount][test::kGateCount] = {};  // refused within 25 um: by gate
  // Wall frames whose wall peaks under kBrightWallFs (the extractor finds
  // walls from about there on): their count, ok and refused within 25 um.
  int dim_wall[3] = {};
  double s2_y = 0, s2_z = 0, max_err = 0, s2_gap = 0, max_gap_err = 0;
  int n = 0;
  double ok_fraction() const { return measurable ? static_cast<double>(ok) / measurable : 0.0; }
  double rms_mm() const { return n ? std::sqrt(std::max(s2_y, s2_z) / n) : 0.0; }
  double gap_rms_mm() const { return n ? std::sqrt(s2_gap / n) : 0.0; }
};

// One measurable frame into the figures and the census.
CensusClass account(Figures& f, const SeamMeasurement& m, const PipelineDetail& d,
                    const GroundTruth& gt, int k = 0, const ShadowTruth& shadow = {}) {
  const double ey = m.p_S.y() - gt.seam.p_S_mm.y(), ez = m.p_S.z() - gt.seam.p_S_mm.z();
  const double err = std::hypot(ey, ez);
  if (m.status == SeamStatus::kNoSeam) ++f.no_seam;
  if (m.status == SeamStatus::kLowQuality) ++f.low_q;
  if (m.status == SeamStatus::kOk) {
    ++f.ok;
    if (err > kWrongMm) {
      ++f.wrong;
    } else {
      f.s2_y += ey * ey;
      f.s2_z += ez * ez;
      f.max_err = std::max({f.max_err, std::abs(ey), std::abs(ez)});
      const double eg = m.gap_mm - gt.seam.gap_mm;
      f.s2_gap += eg * eg;
      f.max_gap_err = std::max(f.max_gap_err, std::abs(eg));
      ++f.n;
      f.ok_frames.push_back({k, ey, ez, shadow});
    }
  }
  test::ledger_add(f.ledger, m, d.features, err, kWrongMm, SeamParams{}.quality_threshold);
  return census_add(f.census, m, d, gt, kWrongMm, kGapSpecMm);
}

// The track's prior (SeamWindow::expected_gap_mm, center_sigma_mm), as
// accuracy_test.cpp's [accuracy-track] gives it: the window centred within
// +-kTrackOffsetMm of the truth's y_S, sigma kTrackSigmaMm, the track's gap
// within +-kTrackGapErr (relative) of the truth's; deterministic per frame.
constexpr double kTrackOffsetMm = 0.02;
constexpr double kTrackSigmaMm = 0.03;
constexpr double kTrackGapErr = 0.05;
constexpr double kTrackHalfWidthMm = 1.0;
double frac(double x) {
  return x - std::floor(x);
}
SeamWindow track_prior(const GroundTruth& gt, int k) {
  SeamWindow w{gt.seam.p_S_mm.y() + kTrackOffsetMm * (2.0 * frac(k * 0.3819660113 + 0.41) - 1.0),
               kTrackHalfWidthMm};
  w.expected_gap_mm =
      gt.seam.gap_mm * (1.0 + kTrackGapErr * (2.0 * frac(k * 0.1415926536 + 0.29) - 1.0));
  w.center_sigma_mm = kTrackSigmaMm;
  return w;
}

struct SetFigures {
  Figures plain, track;  // without and with the track's prior (track: hard set only)
};

// The butt pipeline the sets are measured with.
PipelineConfig butt_config(const SensorModel& sensor) {
  PipelineConfig cfg;
  cfg.sensor = sensor;
  cfg.seam.joint = JointType::kButt;
  cfg.seam.max_gap_mm = kGapSpecMm;
  return cfg;
}

// A set's draws: one stream per seed, kind and set (run_set and measure_kth
// replay the same scenes).
std::mt19937_64 set_rng(std::uint64_t seed, Kind kind, int set) {
  return std::mt19937_64(seed * 1000003u + static_cast<unsigned>(kind) * 101u +
                         static_cast<unsigned>(set));
}

// without_speckle: the same scenes (the same draws) rendered without laser
// speckle, every other artefact kept: the figures' floor without it.
SetFigures run_set(Kind kind, int set, int frames, std::uint64_t seed,
                   bool without_speckle = false) {
  const SensorModel sensor = test::default_sensor();
  Pipeline pipeline(butt_config(sensor));
  PipelineDetail d(pipeline);
  std::mt19937_64 rng = set_rng(seed, kind, set);
  const bool verbose = std::getenv("SEAMTRACK_VISION_VERBOSE") != nullptr;
  SetFigures out;
  Figures& f = out.plain;
  for (int k = 0; k < frames;) {
    Scene s = draw(rng, kind, set);
    if (without_speckle) s.sc.options.artefacts.speckle.enabled = false;
    RenderResult r;
    try {
      r = render(sensor, s.sc);
    } catch (const ConfigError&) {
      continue;  // seam outside the field of view: draw again
    }
    ++k;
    const GroundTruth& gt = r.truth;
    const SeamMeasurement m = pipeline.process(r.image, gt.roi, &d);
    ++f.frames;
    if (!gt.seam.visible || gt.expect_flag) continue;
    ++f.measurable;
    {
      // Where the dropouts lie (ground truth): beside or on the gap's dark
      // stretch (the gap's columns at the sensor's pitch, plus a margin for
      // the nearer plate's shadow), or elsewhere.
      constexpr double kPitchMm = 0.0254;  // testdata/sensor.yaml: about 25 um per column
      constexpr double kDropoutNearColumns = 4.0;
      const double half = 0.5 * gt.seam.gap_mm / kPitchMm + kDropoutNearColumns;
      bool near = false, any = false;
      for (std::size_t c = 0; c < gt.dropout.size(); ++c) {
        if (!gt.dropout[c]) continue;
        any = true;
        near = near || std::abs(static_cast<double>(c) - gt.seam.column) <= half;
      }
      if (near) ++f.dropout_at_gap;
      if (any && !near) ++f.dropout_elsewhere;
    }
    const double ey = m.p_S.y() - gt.seam.p_S_mm.y(), ez = m.p_S.z() - gt.seam.p_S_mm.z();
    const double err = std::hypot(ey, ez);
    const ShadowTruth shadow = shadow_truth(sensor, s.sc);
    const CensusClass cls = account(f, m, d, gt, k, shadow);
    if (set == 2) {
      const BoundTruth bt = hard_bound(sensor, gt, s, shadow);
      ++f.bound[bt.cls][cls];
      if (bt.cls == kBoundWall && bt.wall_peak_fs < kBrightWallFs) {
        ++f.dim_wall[0];
        if (cls == test::kClassOk) ++f.dim_wall[1];
        if (cls == test::kClassRefusedNear) ++f.dim_wall[2];
      }
      if (cls == test::kClassRefusedNear) ++f.bound_gate[bt.cls][test::refusing_gate(d.features)];
      if (std::getenv("SEAMTRACK_VISION_BOUND"))
        std::printf(
            "[butt-hard-bound] k %d gap %.3f mis %+.3f alpha %+.1f: %s, %d dark columns, "
            "%.3f mm, shadow %.3f, wall peak %.3f cut %.3f | %s err %.4f\n",
            k, gt.seam.gap_mm, gt.seam.mismatch_mm, gt.seam.alpha_rad / kDeg, kBoundNames[bt.cls],
            bt.dark_columns, bt.stretch_mm, shadow.hidden_mm, bt.wall_peak_fs, bt.wall_cut_mm,
            kClassNames[cls], err);
    }
    if (std::getenv("SEAMTRACK_VISION_LEDGER") && m.status == SeamStatus::kLowQuality &&
        d.features.seg_count >= 2) {
      // One refused frame: its error, class, factors and the gates that
      // refuse it alone or only they.
      double v[test::kLedgerCount];
      test::ledger_factors(d.features, v);
      const test::LedgerMasks mk = test::ledger_masks(d.features, SeamParams{}.quality_threshold);
      // Each edge's error along the plates (t, +y), positive where it lies
      // outside the truth's (the gap read wider on that side).
      Eigen::Vector2d t = d.segments.seg[static_cast<std::size_t>(d.features.seg[0])].dir;
      if (t.x() < 0.0) t = -t;
      const Eigen::Vector2d truth(gt.seam.p_S_mm.y(), gt.seam.p_S_mm.z());
      const double st = t.dot(truth), g2 = 0.5 * gt.seam.gap_mm;
      const double sa = t.dot(d.features.edge_a), sb = t.dot(d.features.edge_b);
      const double edge_out_a = (st - g2) - std::min(sa, sb),
                   edge_out_b = std::max(sa, sb) - (st + g2);
      const bool upper_a = gt.seam.mismatch_mm > 0.0;  // the +y plate farther from the sensor
      std::string text;
      for (int g = 0; g < test::kLedgerCount; ++g) {
        if (v[g] >= 1.0) continue;
        char one[64];
        std::snprintf(
            one, sizeof one, " %s %.2f%s", test::kLedgerNames[g], v[g],
            (mk.only & (1u << g)) ? " (only)" : ((mk.alone & (1u << g)) ? " (alone)" : ""));
        text += one;
      }
      std::printf(
          "[butt-ledger] seed %llu set %d k %d %s alpha %+.1f gap %.3f mis %+.3f: %s err %.4f gap "
          "%.3f q %.3f:%s | wall %d ray %.3f hole %.3f hidden %.3f ey %+.4f | edge out a %+.3f b "
          "%+.3f (%s upper)\n",
          static_cast<unsigned long long>(seed), set, k, s.bright ? "bright" : "diffuse",
          gt.seam.alpha_rad / kDeg, gt.seam.gap_mm, gt.seam.mismatch_mm, kClassNames[cls], err,
          m.gap_mm, m.quality, text.c_str(),
          d.features.gap_wall ? (d.features.gap_wall_reread ? 3 : 1)
                              : (d.features.gap_wall_image ? 2 : 0),
          d.features.wall_ray_edge_mm, d.features.dropout_evidence_mm, d.features.hidden_gap_mm, ey,
          edge_out_a, edge_out_b, upper_a ? "a" : "b");
    }
    if (set == 2) {
      const SeamWindow w = track_prior(gt, k);
      PipelineDetail dt(pipeline);
      const SeamMeasurement mt = pipeline.process(r.image, gt.roi, &dt, &w);
      ++out.track.measurable;
      const CensusClass cls_t = account(out.track, mt, dt, gt);
      if (std::getenv("SEAMTRACK_VISION_CENSUS"))
        std::printf(
            "[butt-census] set %d k %d alpha %+.1f gap %.3f mis %+.3f: %s err %.4f gap %.3f q %.2f "
            "| prior: %s err %.4f gap %.3f q %.2f (geometry %.2f clutter %.2f from track %d "
            "dropout %.3f support %.2f unique %.2f)\n",
            set, k, gt.seam.alpha_rad / kDeg, gt.seam.gap_mm, gt.seam.mismatch_mm, kClassNames[cls],
            err, m.gap_mm, m.quality, kClassNames[cls_t],
            std::hypot(mt.p_S.y() - gt.seam.p_S_mm.y(), mt.p_S.z() - gt.seam.p_S_mm.z()), mt.gap_mm,
            mt.quality, dt.features.q_geometry, dt.features.gap_clutter_points,
            dt.features.gap_from_track ? 1 : 0, dt.features.dropout_evidence_mm,
            dt.features.q_support, dt.features.q_unique);
    }
    if (verbose &&
        (m.status != SeamStatus::kOk || err > 0.02 || std::abs(m.gap_mm - gt.seam.gap_mm) > 0.02)) {
      const double alpha_deg = gt.seam.alpha_rad / kDeg;
      std::printf(
          "[butt-frame] set %d k %d %s alpha %+.1f gap %.3f mis %+.3f y %+.3f z %+.3f: %s q %.3f "
          "err y %+.4f z %+.4f gap %.3f mis %+.3f segs %d hidden %.3f dropout %.3f wall %d ray "
          "%+.3f (fit %.2f support "
          "%.2f "
          "geometry %.2f unique %.2f coverage %.2f direction %.2f clutter %.2f) shadow hides "
          "%.3f%s\n",
          set, k, s.bright ? "bright" : "diffuse", alpha_deg, gt.seam.gap_mm, gt.seam.mismatch_mm,
          gt.seam.p_S_mm.y(), gt.seam.p_S_mm.z(), std::string(to_string(m.status)).c_str(),
          m.quality, ey, ez, m.gap_mm, m.mismatch_mm, d.segments.count, d.features.hidden_gap_mm,
          d.features.dropout_evidence_mm,
          d.features.gap_wall ? (d.features.gap_wall_reread ? 3 : 1)
                              : (d.features.gap_wall_image ? 2 : 0),
          d.features.wall_ray_edge_mm, d.features.q_fit, d.features.q_support,
          d.features.q_geometry, d.features.q_unique, d.features.q_coverage, d.features.q_direction,
          d.features.gap_clutter_points, shadow.hidden_mm,
          shadow.undecidable ? " (undecidable)"
                             : (shadow.within_column ? " (within a column)" : ""));
      for (int i = 0; i < d.segments.count; ++i) {
        const Segment& g = d.segments.seg[static_cast<std::size_t>(i)];
        const auto pf = [&](int j) {
          return std::string("(") + std::to_string(d.profile.column[j]) + " " +
                 std::to_string(d.profile.y_mm[j]) + " " + std::to_string(d.profile.z_mm[j]) +
                 " pk " + std::to_string(d.profile.peak[j]) + " w " +
                 std::to_string(d.profile.width_px[j]) + ")";
        };
        std::printf("   seg %d [%d..%d] dir %+.3f %+.3f rms %.4f len %.3f %s .. %s\n", i, g.first,
                    g.last, g.dir.x(), g.dir.y(), g.rms_mm, g.length_mm(), pf(g.first).c_str(),
                    pf(g.last).c_str());
      }
      if (std::getenv("SEAMTRACK_VISION_POINTS")) {
        // The profile points around the seam's column beside the rendered
        // truth of their columns (where a surface is lit and seen there).
        // SEAMTRACK_VISION_POINTS=N: N columns either side (8 if not a number).
        const double kAroundColumns =
            std::max(1.0, std::atof(std::getenv("SEAMTRACK_VISION_POINTS")) > 0.0
                              ? std::atof(std::getenv("SEAMTRACK_VISION_POINTS"))
                              : 8.0);
        for (int i = 0; i < d.profile.count; ++i) {
          const auto ui = static_cast<std::size_t>(i);
          const double c = d.profile.column[ui];
          if (std::abs(c - gt.seam.column) > kAroundColumns) continue;
          const auto cc = static_cast<std::size_t>(std::lround(c));
          const auto& tp = cc < gt.p_S_mm.size() ? gt.p_S_mm[cc] : std::nullopt;
          std::printf("   pt col %.0f row %.2f y %+.4f z %+.4f pk %.0f w %.2f | truth %s", c,
                      d.profile.row_px[ui], d.profile.y_mm[ui], d.profile.z_mm[ui],
                      d.profile.peak[ui], d.profile.width_px[ui], tp ? "" : "none");
          if (tp && cc < gt.row.size() && gt.row[cc])
            std::printf("row %.2f y %+.4f z %+.4f cov %.2f", *gt.row[cc], tp->y(), tp->z(),
                        gt.coverage[cc]);
          std::printf("\n");
        }
      }
      if (const char* dump = std::getenv("SEAMTRACK_VISION_DUMP")) {
        // Diagnosis: the frame as rendered, as `seamtrack process` reads it.
        const std::string name = std::string(dump) + "/butt_tilt_seed" + std::to_string(seed) +
                                 "_set" + std::to_string(set) + "_k" + std::to_string(k) + ".png";
        cv::imwrite(name, r.image);
        // Beside it, the seam's neighbourhood enlarged (kCropHalf columns
        // and rows either side of the seam's truth, kCropScale pixels each).
        constexpr int kCropHalf = 20, kCropScale = 8;
        const int c0 = static_cast<int>(std::lround(gt.seam.column));
        const auto c_at = static_cast<std::size_t>(std::clamp(c0, 0, r.image.cols - 1));
        const int r0 =
            gt.row[c_at] ? static_cast<int>(std::lround(*gt.row[c_at])) : r.image.rows / 2;
        const cv::Rect box =
            cv::Rect(c0 - kCropHalf, r0 - kCropHalf, 2 * kCropHalf, 2 * kCropHalf) &
            cv::Rect(0, 0, r.image.cols, r.image.rows);
        if (box.area() > 0) {
          cv::Mat big;
          cv::resize(r.image(box), big, cv::Size(), kCropScale, kCropScale, cv::INTER_NEAREST);
          cv::imwrite(name.substr(0, name.size() - 4) + "_seam.png", big);
        }
      }
      if (std::getenv("SEAMTRACK_VISION_TRUTH")) {
        for (const auto& ch : gt.profile_S_mm) {
          std::printf("   truth chain:");
          for (const auto& q : ch) std::printf(" (%.3f %.3f)", q.y(), q.z());
          std::printf("\n");
        }
      }
    }
  }
  return out;
}

void print(const char* what, int set, std::uint64_t seed, const Figures& f) {
  static const char* kSets[] = {"clean", "noisy", "hard"};
  if (f.dropout_at_gap + f.dropout_elsewhere > 0) {
    std::printf(
        "[accuracy-butt] %s %s seed %llu: of %d measurable frames, a dropout beside or on the "
        "gap in %d, elsewhere only in %d\n",
        what, kSets[set], static_cast<unsigned long long>(seed), f.measurable, f.dropout_at_gap,
        f.dropout_elsewhere);
  }
  std::printf(
      "[accuracy-butt] %s %s seed %llu: ok %d/%d (%.1f %%; no_seam %d, low_quality %d), "
      "wrong %d, seam RMS %.2f um (worse of y, z), max %.2f um, gap RMS %.2f um, max %.2f um\n",
      what, kSets[set], static_cast<unsigned long long>(seed), f.ok, f.measurable,
      100.0 * f.ok_fraction(), f.no_seam, f.low_q, f.wrong, 1e3 * f.rms_mm(), 1e3 * f.max_err,
      1e3 * f.gap_rms_mm(), 1e3 * f.max_gap_err);
}

// The census line: each class's count, the refused-near frames by gate.
// What one frame's answer had right (ok + refused-near) bounds from above
// what one frame can decide; a gap widened by a dropout beside it (no lit
// wall tells it) is what it cannot.
void print_census(const char* what, int set, std::uint64_t seed, const Figures& f) {
  static const char* kSets[] = {"clean", "noisy", "hard"};
  std::printf("[accuracy-butt-census] %s %s seed %llu: %s\n", what, kSets[set],
              static_cast<unsigned long long>(seed), census_text(f.census).c_str());
  std::printf("[accuracy-butt-ledger] %s %s seed %llu: %s\n", what, kSets[set],
              static_cast<unsigned long long>(seed), test::ledger_text(f.ledger).c_str());
}

// The hard set's bound (hard_bound): the measurable frames by what one frame
// can decide, the bound without the ghost (stretch + wall) and with it, and
// per class the frames ok and refused within 25 um (census classes).
void print_bound(std::uint64_t seed, const Figures& f) {
  int n[kBoundCount] = {}, all = 0;
  for (int b = 0; b < kBoundCount; ++b) {
    for (int c = 0; c < kClassCount; ++c) n[b] += f.bound[b][c];
    all += n[b];
  }
  const auto pct = [&](int x) { return all ? 100.0 * x / all : 0.0; };
  std::string per;
  for (int b = 0; b < kBoundCount; ++b) {
    char one[128];
    std::snprintf(one, sizeof one, "%s%s %d (ok %d, wrong %d, refused-near %d", b ? ", " : "",
                  kBoundNames[b], n[b], f.bound[b][test::kClassOk], f.bound[b][test::kClassWrong],
                  f.bound[b][test::kClassRefusedNear]);
    per += one;
    for (int g = 0; g < test::kGateCount; ++g) {
      if (!f.bound_gate[b][g]) continue;
      std::snprintf(one, sizeof one, " %s %d", test::kGateNames[g], f.bound_gate[b][g]);
      per += one;
    }
    std::snprintf(one, sizeof one, "; wide-dropout %d, wide-other %d, elsewhere %d)",
                  f.bound[b][test::kClassWideDropout], f.bound[b][test::kClassWideOther],
                  f.bound[b][test::kClassHoleElsewhere]);
    per += one;
  }
  std::printf(
      "[butt-hard-bound] seed %llu: of %d measurable, decided by %s | bound (stretch, wall) %.1f "
      "%%, with the count %.1f %%, with the ghost too %.1f %%; ok %.1f %% | walls under %.1f fs "
      "%d (ok %d, refused-near %d)\n",
      static_cast<unsigned long long>(seed), all, per.c_str(),
      pct(n[kBoundStretch] + n[kBoundWall]),
      pct(n[kBoundStretch] + n[kBoundWall] + n[kBoundCount_]),
      pct(n[kBoundStretch] + n[kBoundWall] + n[kBoundCount_] + n[kBoundGhost]), pct(f.ok),
      kBrightWallFs, f.dim_wall[0], f.dim_wall[1], f.dim_wall[2]);
}

// The targets (vision/README.md), per set (clean, noisy, hard): fraction of measurable
// frames reported ok, seam RMS (worse of y, z) and max over the ok frames.
constexpr double kTargetOk[3] = {0.95, 0.95, 0.60};
constexpr double kTargetRmsMm[3] = {0.010, 0.010, 0.025};
constexpr double kTargetMaxMm = 0.030;  // clean and noisy
// What the pipeline holds on the committed seed (60 frames a set), asserted
// so that a regression fails; where an entry is looser than the target,
// vision/doc/seam-features.md ("Butt joints under tilt") says so and why.
// Measured (seed 20): tilted clean ok 98.3 %, RMS 2.2 um, max 5.5 um; noisy
// 96.7 %, 6.5 um, 28.0 um; hard 15.8 % (9 of 57), 4.7 um; pure steps clean
// ok 83.3 %, seam RMS 5.4 um, reported gap 0; noisy 70.0 %, 7.3 um, gap 0
// (the same frames without speckle: 4.8 um; a frame that cannot tell a step
// from a gap of up to SeamFeatures::hidden_gap_mm is refused).
// The hard floor one frame below the measured count (8 of 57): the target
// (60 %) is missed, see vision/doc/seam-features.md.
constexpr double kMinOkTilted[3] = {kTargetOk[0], kTargetOk[1], 0.14};
// Hard, with the track's prior (track_prior): measured (seed 20) ok 26 of 57
// (45.6 %), seam RMS 8.8 um; the floor one frame below (25 of 57).
constexpr double kMinOkTrackHard = 0.43;
constexpr double kMaxRmsTiltedMm[3] = {kTargetRmsMm[0], kTargetRmsMm[1], kTargetRmsMm[2]};
constexpr double kMaxErrTiltedMm[2] = {kTargetMaxMm, kTargetMaxMm};
// An undecidable frame read as a step puts its seam point at the nearer
// plate's edge as its end column's light gives it: to about half a column
// (13 um) under speckle, as the wall rule's frames below.
constexpr double kShadowBoundTolMm = 0.015;

// The ok frames (within kWrongMm) split by the shadow truth (ShadowTruth):
// the undecidable ones and those within a column of the shadow, each with
// its largest error and bound; the seam RMS and max (worse of y, z) over the
// decidable ones and over those beyond a column of the shadow; the ok frames
// that would remain if every undecidable frame (and every one within a
// column) with a bound over kTargetMaxMm were refused; the ok frames over
// kTargetMaxMm off that the shadow does not explain (off by more than their
// bound plus kShadowBoundTolMm, or decidable; or beyond a column of it).
struct ShadowClass {
  int n = 0, over_target = 0;
  double max_err = 0.0, max_bound = 0.0;
  void add(double err, double bound) {
    ++n;
    max_err = std::max(max_err, err);
    max_bound = std::max(max_bound, bound);
    if (bound > kTargetMaxMm) ++over_target;
  }
};
struct ErrorSum {
  int n = 0;
  double s2_y = 0.0, s2_z = 0.0, max = 0.0;
  void add(double ey, double ez) {
    ++n;
    s2_y += ey * ey;
    s2_z += ez * ez;
    max = std::max({max, std::abs(ey), std::abs(ez)});
  }
  double rms_mm() const { return n ? std::sqrt(std::max(s2_y, s2_z) / n) : 0.0; }
};
struct ShadowFigures {
  int ok = 0;
  ShadowClass undecidable, within_column;
  ErrorSum decidable, beyond_column;
  std::vector<int> unexplained_k, unexplained_beyond_k;
};
ShadowFigures shadow_figures(const Figures& f) {
  ShadowFigures s;
  for (const OkFrame& o : f.ok_frames) {
    ++s.ok;
    const double err = std::max(std::abs(o.ey), std::abs(o.ez));
    if (o.shadow.undecidable) s.undecidable.add(err, o.shadow.bound_mm);
    if (o.shadow.within_column) s.within_column.add(err, o.shadow.bound_mm);
    if (!o.shadow.undecidable) s.decidable.add(o.ey, o.ez);
    if (!o.shadow.undecidable && !o.shadow.within_column) s.beyond_column.add(o.ey, o.ez);
    if (err <= kTargetMaxMm) continue;
    const bool in_bound = std::hypot(o.ey, o.ez) <= o.shadow.bound_mm + kShadowBoundTolMm;
    if (!(o.shadow.undecidable && in_bound)) s.unexplained_k.push_back(o.k);
    if (!((o.shadow.undecidable || o.shadow.within_column) && in_bound))
      s.unexplained_beyond_k.push_back(o.k);
  }
  return s;
}
std::string k_list(const std::vector<int>& ks) {
  std::string out;
  for (const int k : ks) out += (out.empty() ? " (k " : ", ") + std::to_string(k);
  return out.empty() ? out : out + ")";
}
void print_shadow(int set, std::uint64_t seed, const Figures& f, const ShadowFigures& s) {
  static const char* kSets[] = {"clean", "noisy", "hard"};
  const auto pct = [&](int ok) { return f.measurable ? 100.0 * ok / f.measurable : 0.0; };
  std::printf(
      "[accuracy-butt-shadow] tilted %s seed %llu: ok %d; undecidable by the shadow %d (max %.2f "
      "um, bound up to %.2f um), within a column of it %d (max %.2f um, bound up to %.2f um); "
      "decidable %d: seam RMS %.2f um, max %.2f um; beyond a column %d: RMS %.2f um, max %.2f "
      "um; ok %.1f %% if the undecidable with a bound over %.0f um were refused, %.1f %% with "
      "those within a column; over %.0f um off: %zu decidable or beyond the bound%s, %zu beyond "
      "a column%s\n",
      kSets[set], static_cast<unsigned long long>(seed), s.ok, s.undecidable.n,
      1e3 * s.undecidable.max_err, 1e3 * s.undecidable.max_bound, s.within_column.n,
      1e3 * s.within_column.max_err, 1e3 * s.within_column.max_bound, s.decidable.n,
      1e3 * s.decidable.rms_mm(), 1e3 * s.decidable.max, s.beyond_column.n,
      1e3 * s.beyond_column.rms_mm(), 1e3 * s.beyond_column.max,
      pct(f.ok - s.undecidable.over_target), 1e3 * kTargetMaxMm,
      pct(f.ok - s.undecidable.over_target - s.within_column.over_target), 1e3 * kTargetMaxMm,
      s.unexplained_k.size(), k_list(s.unexplained_k).c_str(), s.unexplained_beyond_k.size(),
      k_list(s.unexplained_beyond_k).c_str());
}

constexpr double kMinOkStep[2] = {0.80, 0.55};
constexpr double kMaxRmsStepMm[2] = {kTargetRmsMm[0], kTargetRmsMm[1]};
// A pure step's reported gap (the pure-step target, as accuracy_test.cpp's kTargetStepGapMm): at
// most this, on the ok frames of either set.
constexpr double kMaxStepGapMm = 0.020;
// Silent wrong answers (ok but more than kWrongMm off): none (the
// target on every set).
constexpr int kMaxWrongTilted[3] = {0, 0, 0};
constexpr int kMaxWrongStep[2] = {0, 0};

TEST(ButtTilt, Sets) {
  const std::uint64_t seed = seed_from_env();
  const int frames = frames_from_env(60);
  for (int set = 0; set < 3; ++set) {
    const SetFigures sf = run_set(Kind::kTilted, set, frames, seed);
    const Figures& f = sf.plain;
    print("tilted", set, seed, f);
    print_census("tilted", set, seed, f);
    const ShadowFigures shadow = set < 2 ? shadow_figures(f) : ShadowFigures{};
    if (set < 2) print_shadow(set, seed, f, shadow);
    if (set == 2) {
      print("tilted, the track's prior,", set, seed, sf.track);
      print_census("tilted, the track's prior,", set, seed, sf.track);
      print_bound(seed, f);
    }
    if (seed != kDefaultSeed) continue;  // another seed: figures only
    EXPECT_GE(f.ok_fraction(), kMinOkTilted[set]) << set;
    EXPECT_LE(f.wrong, kMaxWrongTilted[set]) << set;
    // Every measurable frame in exactly one class.
    int classed = 0;
    for (int c = 0; c < kClassCount; ++c) classed += f.census.n[c];
    EXPECT_EQ(classed, f.measurable) << set;
    EXPECT_EQ(f.census.n[kClassWrong], f.wrong) << set;
    if (set == 2) {
      // Every measurable frame in one bound class; none ok that no frame can decide.
      int bounded = 0;
      for (int b = 0; b < kBoundCount; ++b)
        for (int c = 0; c < kClassCount; ++c) bounded += f.bound[b][c];
      EXPECT_EQ(bounded, f.measurable);
      EXPECT_EQ(f.bound[kBoundNone][test::kClassOk], 0);
      EXPECT_LE(sf.track.wrong, kMaxWrongTilted[set]) << "with the track's prior";
      EXPECT_GE(sf.track.ok_fraction(), kMinOkTrackHard) << "with the track's prior";
      if (sf.track.n > 0) {
        EXPECT_LE(sf.track.rms_mm(), kMaxRmsTiltedMm[set]) << "with the track's prior";
      }
    }
    if (f.n > 0) {
      EXPECT_LE(f.rms_mm(), kMaxRmsTiltedMm[set]) << set;
    }
    if (set < 2) {
      EXPECT_LE(f.max_err, kMaxErrTiltedMm[set]) << set;
      // The decidable frames meet the max target: every ok frame farther off
      // is undecidable by the shadow, off by no more than its bound.
      EXPECT_TRUE(shadow.unexplained_k.empty()) << set << k_list(shadow.unexplained_k);
      EXPECT_LE(shadow.decidable.max, kTargetMaxMm) << set;
    }
  }
}

// Frame k (1-based, as the verbose lines number them) of a set as run_set
// draws it for a seed, measured alone.
struct OneResult {
  SeamMeasurement m;
  GroundTruth gt;
  double err_mm = 0.0;  // the seam point's distance from the truth's
};
OneResult measure_kth(std::uint64_t seed, Kind kind, int set, int k) {
  const SensorModel sensor = test::default_sensor();
  Pipeline pipeline(butt_config(sensor));
  std::mt19937_64 rng = set_rng(seed, kind, set);
  RenderResult r;
  for (int n = 0; n < k;) {
    const Scene s = draw(rng, kind, set);
    try {
      r = render(sensor, s.sc);
    } catch (const ConfigError&) {
      continue;  // as run_set: drawn again
    }
    ++n;
  }
  OneResult out;
  out.gt = r.truth;
  out.m = pipeline.process(r.image, r.truth.roi);
  out.err_mm =
      std::hypot(out.m.p_S.y() - r.truth.seam.p_S_mm.y(), out.m.p_S.z() - r.truth.seam.p_S_mm.z());
  return out;
}

// A frame of a ButtTilt set, by seed and index (SEAMTRACK_VISION_VERBOSE
// numbering).
struct KthFrame {
  std::uint64_t seed;
  int k;
};

// Each frame of `frames` (tilted set `set`) is ok, its seam within
// seam_tol_mm of the truth's and its gap within gap_tol_mm.
void expect_measured(std::initializer_list<KthFrame> frames, int set, double seam_tol_mm,
                     double gap_tol_mm) {
  for (const KthFrame& fr : frames) {
    const OneResult r = measure_kth(fr.seed, Kind::kTilted, set, fr.k);
    ASSERT_TRUE(r.gt.seam.visible && !r.gt.expect_flag) << fr.seed << " frame " << fr.k;
    EXPECT_EQ(r.m.status, SeamStatus::kOk) << fr.seed << " frame " << fr.k << " q " << r.m.quality;
    EXPECT_LE(r.err_mm, seam_tol_mm) << fr.seed << " frame " << fr.k;
    EXPECT_NEAR(r.m.gap_mm, r.gt.seam.gap_mm, gap_tol_mm) << fr.seed << " frame " << fr.k;
  }
}

// Noisy tilted butt frames (out of sample) with a narrow gap, a mismatch
// and the lower plate's edge in the upper plate's shadow: a lit wall, seen
// in the one column between the two plates' stripes, spreads its light
// there over many rows, as much at the plates' rows as a step's column
// holds. Light deeper than the lower plate, beyond what spreads as far past
// the upper plate's row, is a gap wall's: the gap is measured (read as a
// pure step, gap 0, these frames are 33-61 um off).
TEST(ButtTilt, AWallLitBelowTheLowerPlateIsAGapNotAStep) {
  // The seam from the two edges, each from its end column's light to about
  // half a column (13 um) under speckle.
  constexpr double kSeamTolMm = 0.015;
  // The gap: the two edges' spreads added (to about a column each).
  constexpr double kGapTolMm = 0.05;
  // Seed, frame of the noisy set.
  expect_measured({{21, 18}, {30, 1}, {34, 59}}, 1, kSeamTolMm, kGapTolMm);
}

// Hard tilted butt frames (seeds 21-38, in and out of sample) with a lit
// gap wall and dropouts elsewhere in the view: the wall, steep in the image,
// spreads its deeper columns' light over many rows and the extractor drops
// them (its profile points reach 0.2-0.4 mm less deep than the rays past the
// other edge light it). Followed in the image along its course, it reaches
// where those rays cut it off: no room is left for a dropout beside the gap
// on that side, and the seam is measured (without the trace each is refused,
// q 0, its answer 3-6 um off).
TEST(ButtTilt, AWallFollowedInTheImageLeavesNoRoomForADropout) {
  // The seam from the two edges, each to about half a column (13 um) under
  // speckle, as the wall rule's frames above.
  constexpr double kSeamTolMm = 0.015;
  constexpr double kGapTolMm = 0.05;  // the two edges' spreads added (about a column each)
  // Seed, frame of the hard set.
  expect_measured({{21, 59}, {26, 12}, {27, 29}, {38, 21}}, 2, kSeamTolMm, kGapTolMm);
}

// Hard tilted butt frames (seeds 20-45, in and out of sample) whose lit gap
// wall left the profile no line: steep in the image, its columns' light is
// spread over many rows, and the extractor kept none of it (short isolated
// runs, or columns the ROI's edge rows cut where the wall reaches them).
// Followed in the image from its plate's end (image_wall_deepest), it reaches
// where the rays past the other plate's corner cut it off: no room for a
// dropout beside the gap on that side, the seam measured (without it each is
// refused by the dropout room, q 0, its answer 0.3-12 um off).
TEST(ButtTilt, AWallThatLeftNoLineIsFollowedFromItsPlatesEnd) {
  // The seam from the two edges, each to about half a column (13 um) under
  // speckle, as the wall rules' frames above.
  constexpr double kSeamTolMm = 0.015;
  constexpr double kGapTolMm = 0.05;  // the two edges' spreads added (about a column each)
  // Seed, frame of the hard set.
  expect_measured({{20, 21}, {23, 7}, {25, 23}, {31, 29}, {41, 14}, {45, 39}}, 2, kSeamTolMm,
                  kGapTolMm);
}

// Hard frames whose lit wall, followed in the image, passes a ghost or
// spatter lying beside its course in the trace's window (brighter, a dip
// between): the wall's own peak on its course carries the trace on to where
// the rays past the other plate's corner cut the wall (the window's brightest
// row, off the course, stopped it there and left room for a dropout: each
// refused, within 16 um). Seeds 20-33 and two out of sample (34, 40).
TEST(ButtTilt, AWallTracedPastLightBesideItsCourseLeavesNoRoomForADropout) {
  // The seam from the two edges, each to about half a column (13 um) under
  // speckle: added in quadrature, 18 um.
  constexpr double kSeamTolMm = 0.02;
  constexpr double kGapTolMm = 0.05;  // the two edges' spreads added (about a column each)
  expect_measured({{20, 36}, {22, 10}, {23, 59}, {27, 40}, {27, 55}, {31, 14}, {34, 44}, {40, 19}},
                  2, kSeamTolMm, kGapTolMm);
}

// Hard frames (seeds 20-45, in and out of sample) whose lit wall piece
// steepens in the image as it runs deeper: its columns' light spreads over
// more rows than the plates' FWHM (a line of FWHM w at s rows per column
// spans w sqrt(1 + s^2) of them), and the trace's window of the plates' FWHM
// loses its course there while the light runs on. The rays through the
// trace's end left 0.07-0.4 mm of the other plate's first columns as room for
// a dropout: each refused by the dropout room, its answer 1.5-9 um off. Read
// again along its course with the line's span at its slope
// (wall_reread_deepest), the wall reaches where the rays past the other
// plate's corner cut it: the seam is measured.
TEST(ButtTilt, AWallReadAgainAtItsSlopesSpanLeavesNoRoomForADropout) {
  // The seam from the two edges, each to about half a column (13 um) under
  // speckle, as the wall rules' frames above.
  constexpr double kSeamTolMm = 0.015;
  constexpr double kGapTolMm = 0.05;  // the two edges' spreads added (about a column each)
  // Seed, frame of the hard set.
  expect_measured({{20, 27}, {24, 15}, {25, 25}, {28, 26}, {31, 55}, {36, 31}, {39, 1}, {40, 43}},
                  2, kSeamTolMm, kGapTolMm);
}

// Hard frames (seeds 20-45, in and out of sample) whose lit wall places both
// edges (its own plate's where its line meets the plate, the other's where
// the rays past that plate's corner cut it, no room for a dropout left) and
// whose gap columns also hold light in front of both plates: counted as gap
// clutter, each was refused (q 0, its answer 2-13 um off). That light lies
// in the air between the sensor and the work, in front of the wall and the
// corner, and neither makes nor hides an edge (wall_fixes_edges): the seam
// is measured.
TEST(ButtTilt, LightInFrontOfBothPlatesIsNoClutterWhereAWallPlacesBothEdges) {
  // The seam from the two edges, each to about half a column (13 um) under
  // speckle: added in quadrature, 18 um.
  constexpr double kSeamTolMm = 0.02;
  constexpr double kGapTolMm = 0.05;  // the two edges' spreads added (about a column each)
  // Seed, frame of the hard set.
  expect_measured({{21, 35}, {22, 30}, {30, 19}, {38, 5}, {42, 17}, {44, 36}}, 2, kSeamTolMm,
                  kGapTolMm);
}

// A hard frame (seed 45, out of sample) whose wall's deep end meets a flat
// ghost line in the columns where the lower plate's first columns were read
// from the ghost (their stripe lost): the ghost's light lies in the window
// about the wall's course for a few columns, but off its line. The trace
// stops where the light leaves the wall's course (its centre off the line,
// the course no longer as steep); followed along the ghost to the other
// plate's end it left no room for the lost columns, and the frame was
// reported ok 70 um off, its gap 0.17 mm too wide.
TEST(ButtTilt, AWallTraceStopsWhereTheLightLeavesTheWallsCourse) {
  const OneResult r = measure_kth(45, Kind::kTilted, 2, 41);
  ASSERT_TRUE(r.gt.seam.visible && !r.gt.expect_flag);
  // The reading (the gap too wide, the seam 70 um off) is not reported ok.
  EXPECT_GT(r.err_mm, kWrongMm / 2.0);
  EXPECT_NE(r.m.status, SeamStatus::kOk) << "q " << r.m.quality;
}

// Noisy tilted butt frames (out of sample) whose shiny edge face, lit and
// seen, hangs from a plate's edge: that plate's last columns hold the wall's
// top light just deeper than the plate's row, their centres move off its line
// (deeper) and the plate lost them (its edge read 2-3 columns short, the gap
// 0.04-0.07 mm too wide, the seam 32-34 um off). The plate's own light stays
// whole on the sensor's side of its row there: those columns rejoin it
// (grow_under_own_wall).
TEST(ButtTilt, APlatesColumnsUnderItsOwnLitWallStayThePlates) {
  constexpr double kSeamTolMm = kTargetMaxMm;  // the noisy set's max target
  // The two edges' spreads added: about a column.
  constexpr double kGapTolMm = 0.025;
  // Seed, frame of the noisy set.
  expect_measured({{34, 49}, {44, 26}}, 1, kSeamTolMm, kGapTolMm);
}

// A hard butt scene as tests/firmware/tracking_hard_test.cpp's
// SEAMTRACK_VISION_POINTS listing prints it: the workpiece, the placement,
// the stripe and the hard preset's artefact seeds.
struct ListedHardButt {
  double gap_mm, mismatch_mm;
  Eigen::Vector3d p_S_mm;
  double alpha_deg;
  double sigma_px, peak_fs;
  int frame_index;
  std::uint64_t read, shot, speckle, background, ghost, spatter, dropouts;
};
Scenario listed_hard_butt(const ListedHardButt& l) {
  Scenario sc;
  sc.name = "tracking_hard";
  Workpiece& w = sc.workpiece;
  w.joint = JointType::kButt;
  w.gap_mm = l.gap_mm;
  w.mismatch_mm = l.mismatch_mm;
  w.optics.diffuse = 1.0;
  sc.placement.T_B_W = place_seam_T_S_W(w, l.p_S_mm, l.alpha_deg * kDeg);
  sc.options.stripe.sigma_px = l.sigma_px;
  sc.options.stripe.peak_fs = l.peak_fs;
  sc.options.frame_index = l.frame_index;
  Artefacts& a = sc.options.artefacts;
  apply_preset(a, ArtefactPreset::kHard);
  a.read_noise.seed = l.read;
  a.shot_noise.seed = l.shot;
  a.speckle.seed = l.speckle;
  a.background.seed = l.background;
  a.ghost.seed = l.ghost;
  a.spatter.seed = l.spatter;
  a.dropouts.seed = l.dropouts;
  return sc;
}

// A frame of tests/firmware/tracking_hard_test.cpp's hard sequences, as its
// SEAMTRACK_VISION_POINTS listing prints the scene (seed 35, sequence 3,
// frame 55: out of sample): a tilted butt joint (gap 0.43 mm, 19 deg), a
// dropout over the -y plate's last 10 columns, and in those columns a ghost
// line 3.3 mm under the plates. The +y plate's lit wall gives its edge; the
// ghost, so deep, projects along the plates past that edge, where the +y
// plate's lost columns would lie and light says nothing of the gap. In the
// image it lies before the wall, in the gap, under the +y plate's material:
// no gap shows it. Read as the gap's, the gap was 0.26 mm too wide and the
// frame ok at q 0.72, 0.127 mm off.
TEST(ButtTilt, LightBeforeTheWallDeepUnderTheOtherPlateIsClutter) {
  const Scenario sc = listed_hard_butt(
      {0.42794805906282035, -0.0057022403759908052,
       Eigen::Vector3d(0.0, -2.291853984653518, -1.3335559299970847), 19.175149020427263,
       1.6125390421680224, 0.69973923307924701, 235, 12825757084813814725u, 6666342604440742366u,
       14329156073557287944u, 3808387672085758163u, 15677307514605271055u, 3522971999950076334u,
       9864266355853536540u});
  const SensorModel sensor = test::default_sensor();
  const RenderResult r = render(sensor, sc);
  ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag);
  Pipeline pipeline(butt_config(sensor));
  PipelineDetail d(pipeline);
  const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
  const double err =
      std::hypot(m.p_S.y() - r.truth.seam.p_S_mm.y(), m.p_S.z() - r.truth.seam.p_S_mm.z());
  // The reading (the gap too wide by the dropout, the seam over kWrongMm
  // off) stands, but it is not reported ok: the ghost counts as clutter.
  EXPECT_GT(err, kWrongMm);
  EXPECT_NE(m.status, SeamStatus::kOk) << "q " << m.quality;
  EXPECT_GT(d.features.gap_clutter_points,
            static_cast<double>(SeamParams{}.max_gap_clutter_points));
}

// A frame of tests/firmware/tracking_hard_test.cpp's hard sequences, as its
// SEAMTRACK_VISION_POINTS listing prints the scene (seed 43, sequence 3,
// frame 11: out of sample): a butt joint (gap 0.41 mm, -4 deg) whose -y
// plate's lit wall the extractor lost to a ghost in front of the plates,
// and 1.1 mm farther along the -y plate a speckle-dark stretch of four
// columns where it took a ghost band 0.06-0.3 mm under the plate for the
// stripe. Read as a gap with its wall (0.11 mm), the frame was ok at q
// 0.65, 1.09 mm off. In the image the plate's own light runs on across the
// "wall's" deep columns at the plate's row: material, no gap.
TEST(ButtTilt, APlatesLightAcrossAWallsDeepColumnsIsNoGap) {
  const Scenario sc = listed_hard_butt(
      {0.41286898921992404, 0.0048597255982494062,
       Eigen::Vector3d(0.0, -1.1979139827161496, -1.3850946033936589), -4.1314524136366169,
       1.1937684463278977, 0.74762363403393173, 191, 10245385710192554042u, 17884671666860757226u,
       4792282400272767156u, 3026898679974695150u, 7830553518936178971u, 13568667679648875393u,
       2314187929625598027u});
  const SensorModel sensor = test::default_sensor();
  const RenderResult r = render(sensor, sc);
  ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag);
  if (const char* dir = std::getenv("SEAMTRACK_VISION_DUMP"))
    cv::imwrite(std::string(dir) + "/tracking_hard_43_3_11.png", r.image);
  Pipeline pipeline(butt_config(sensor));
  PipelineDetail d(pipeline);
  const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
  const double err =
      std::hypot(m.p_S.y() - r.truth.seam.p_S_mm.y(), m.p_S.z() - r.truth.seam.p_S_mm.z());
  // Either the seam is found (within kWrongMm) or the frame is refused.
  EXPECT_TRUE(m.status != SeamStatus::kOk || err <= kWrongMm)
      << "ok at q " << m.quality << ", " << err << " mm off";
  // The reading of the false gap refused by the plate's light: its column
  // 2 from the -y plate's end holds a full point of clutter (the point 8
  // rows, 2.5 FWHM, under the plate's row, the plate's light 6x the
  // extractor's weakest contrast).
  if (err > kWrongMm) {
    EXPECT_GE(d.features.gap_clutter_points, 1.0);
  }
}

// A corner of ButtTilt's ranges, drawn on its own seed stream: scenes from
// draw() (clean), then gap, |mismatch| and |alpha| redrawn within the
// corner's ranges, the walls shiny on `bright_share` of them.
struct Corner {
  std::uint64_t seed;
  double gap_lo, gap_hi, mis_lo, mis_hi, alpha_lo_deg, alpha_hi_deg, bright_share;
};
struct CornerFigures {
  int measurable = 0, ok = 0, decidable = 0;
  double worst_mm = 0.0;  // the decidable ok frames' seam error (worse of y, z)
  std::string over;       // those more than the limit off
};
CornerFigures measure_corner(const Corner& cn, int frames, double limit_mm) {
  const SensorModel sensor = test::default_sensor();
  Pipeline pipeline(butt_config(sensor));
  std::mt19937_64 rng(cn.seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const auto in = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  const auto sign = [&] { return u(rng) < 0.5 ? -1.0 : 1.0; };
  CornerFigures f;
  for (int k = 0; k < frames;) {
    Scene s = draw(rng, Kind::kTilted, 0);
    Workpiece& w = s.sc.workpiece;
    w.gap_mm = in(cn.gap_lo, cn.gap_hi);
    w.mismatch_mm = sign() * in(cn.mis_lo, cn.mis_hi);
    const double alpha = sign() * in(cn.alpha_lo_deg, cn.alpha_hi_deg) * kDeg;
    s.bright = u(rng) < cn.bright_share;
    w.optics.diffuse =
        s.bright ? std::min(3.0, 1.0 / std::max(std::sin(std::abs(alpha)), 1e-3)) : 1.0;
    s.sc.placement.T_B_W =
        place_seam_T_S_W(w, Eigen::Vector3d(0.0, in(-3.0, 3.0), in(-2.0, 2.5)), alpha);
    RenderResult r;
    try {
      r = render(sensor, s.sc);
    } catch (const ConfigError&) {
      continue;
    }
    ++k;
    if (!r.truth.seam.visible || r.truth.expect_flag) continue;
    ++f.measurable;
    PipelineDetail d(pipeline);
    const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
    if (m.status != SeamStatus::kOk) continue;
    ++f.ok;
    const ShadowTruth sh = shadow_truth(sensor, s.sc);
    if (sh.undecidable || sh.within_column) continue;
    ++f.decidable;
    const double err = std::max(std::abs(m.p_S.y() - r.truth.seam.p_S_mm.y()),
                                std::abs(m.p_S.z() - r.truth.seam.p_S_mm.z()));
    f.worst_mm = std::max(f.worst_mm, err);
    if (err > limit_mm) {
      char one[160];
      std::snprintf(
          one, sizeof one,
          " [frame %d: gap %.3f mismatch %+.3f alpha %+.1f %s: read gap %.3f, %.1f um off, q %.2f]",
          k, w.gap_mm, w.mismatch_mm, alpha / kDeg, s.bright ? "shiny" : "diffuse", m.gap_mm,
          1e3 * err, m.quality);
      f.over += one;
      if (const char* around = std::getenv("SEAMTRACK_VISION_POINTS")) {
        // The frame's profile points around the seam's column (N either
        // side) beside the rendered truth of their columns.
        const double half = std::max(1.0, std::atof(around));
        for (int i = 0; i < d.profile.count; ++i) {
          const auto ui = static_cast<std::size_t>(i);
          const double c = d.profile.column[ui];
          const auto cc = static_cast<std::size_t>(std::lround(c));
          if (std::abs(c - r.truth.seam.column) > half || cc >= r.truth.row.size()) continue;
          std::printf(
              "   frame %d pt %d col %.0f row %.2f pk %.0f w %.2f | truth row %.2f cov %.2f\n", k,
              i, c, d.profile.row_px[ui], d.profile.peak[ui], d.profile.width_px[ui],
              r.truth.row[cc] ? *r.truth.row[cc] : -1.0, r.truth.coverage[cc]);
        }
      }
    }
  }
  return f;
}

// Where the edges are decidable (the gap wider than a column beyond what
// the nearer plate's corner hides: the shadow bound), the ok frames' seam
// error stays within the clean maximum, and most frames are ok (the
// corner is the hardest stretch of the sets' ranges: its own floor).
constexpr int kCornerFrames = 48;
constexpr double kCornerMaxErrMm = 0.030;  // issue 20: clean max 30 um
constexpr double kCornerMinOkFraction = 0.85;

// Narrow gaps under tilt whose lit wall the camera sees (2-5 columns): a
// wall that the segmentation keeps at a plate's end is neither that plate
// nor a pure step's face (end_past_wall_run).
TEST(ButtTilt, ANarrowGapsLitWallIsNeitherAPlateNorAStepsFace) {
  const CornerFigures f =
      measure_corner({0x6e61727277616c6cu, 0.04, 0.12, 0.05, 0.25, 12.0, 25.0, 0.5}, kCornerFrames,
                     kCornerMaxErrMm);
  std::printf(
      "[butt-corner] narrow gaps, lit walls: %d measurable, ok %d, decidable ok %d, worst %.1f "
      "um\n",
      f.measurable, f.ok, f.decidable, 1e3 * f.worst_mm);
  EXPECT_LE(f.worst_mm, kCornerMaxErrMm) << f.over;
  EXPECT_GE(f.ok, kCornerMinOkFraction * f.measurable);
  EXPECT_GT(f.decidable, f.measurable / 2);
}

// The shadow truth against the renderer's: on the frames of the clean and
// noisy sets (seeds 20-23), no lit and seen surface point (every column's and
// every extra hit) lies on the farther plate's top inside the stretch
// shadow_truth() says is hidden, the first one there lies within a column of
// where that stretch ends (or of the farther plate's edge), and where the
// gap is undecidable none lies in the gap deeper than the farther plate.
TEST(ButtTilt, TheShadowTruthAgreesWithTheRenderedTruth) {
  // On a face to rounding (the renderer's root finding, 1e-9 px).
  constexpr double kOnFaceMm = 1e-6;
  const SensorModel sensor = test::default_sensor();
  int hidden_frames = 0, undecidable_frames = 0;
  // The committed seed and the three after it (the seeds of bench/RESULTS.md).
  constexpr std::uint64_t kSeedCount = 4;
  for (std::uint64_t seed = kDefaultSeed; seed < kDefaultSeed + kSeedCount; ++seed)
    for (int set = 0; set < 2; ++set) {
      std::mt19937_64 rng(seed * 1000003u + static_cast<unsigned>(Kind::kTilted) * 101u +
                          static_cast<unsigned>(set));
      for (int k = 0; k < 60;) {
        const Scene s = draw(rng, Kind::kTilted, set);
        RenderResult r;
        try {
          r = render(sensor, s.sc);
        } catch (const ConfigError&) {
          continue;
        }
        ++k;
        const Workpiece& w = s.sc.workpiece;
        const ShadowTruth sh = shadow_truth(sensor, s.sc);
        if (w.mismatch_mm == 0.0 || !r.truth.seam.visible) continue;
        const double mirror = w.mismatch_mm > 0.0 ? 1.0 : -1.0;
        const double g2 = 0.5 * w.gap_mm, z_far = 0.5 * std::abs(w.mismatch_mm);
        const double start = std::max(g2, -g2 + sh.hidden_mm);  // the farther plate's first seen y
        const Transform T_W_S = s.sc.placement.T_B_W.inverse();
        std::vector<Eigen::Vector3d> lit;
        for (const auto& p : r.truth.p_S_mm)
          if (p) lit.push_back(*p);
        for (const auto& h : r.truth.extra_hits) lit.push_back(h.p_S);
        double first = 1e9;
        bool in_gap_deeper = false;
        for (const Eigen::Vector3d& p_S : lit) {
          const Eigen::Vector3d p = T_W_S * p_S;
          const double y = mirror * p.y(), z = p.z();
          if (std::abs(z - z_far) < kOnFaceMm && y >= g2 - kOnFaceMm) first = std::min(first, y);
          if (z > z_far + kOnFaceMm && std::abs(y) <= g2 + kOnFaceMm) in_gap_deeper = true;
        }
        if (first > 1e8) continue;  // the farther plate out of the view
        if (sh.hidden_mm > 0.0) ++hidden_frames;
        EXPECT_GE(first, start - kOnFaceMm) << seed << " set " << set << " k " << k;
        EXPECT_LE(first, start + kColumnAlongPlateMm) << seed << " set " << set << " k " << k;
        if (sh.undecidable) {
          ++undecidable_frames;
          EXPECT_FALSE(in_gap_deeper) << seed << " set " << set << " k " << k;
        }
      }
    }
  // The sets hold both (else the check above checks nothing).
  EXPECT_GT(hidden_frames, 0);
  EXPECT_GT(undecidable_frames, 0);
}

// The bound's classes (hard_bound) on frames built to hold one piece of
// evidence each: the hard preset at y_S = 0 untilted (the laser's rays run
// down the gap's walls: none lit), its 2 random dropouts away from the seam
// (checked): in one run (their seed chosen so: one of them may still lie in
// the stretch) or, for the count, in two; a span of the preset's shortest
// dropout (7 columns) beside the gap where named. A 0.10 mm gap: the
// stretch decides; 0.50 mm without the ghost: nothing (the stripe alone is
// also a narrower gap beside a dropout); both dropouts seen apart: the
// count; with the ghost: only it; tilted by 15 deg (one wall lit, the rays
// cut it above its foot): the wall.
TEST(ButtTilt, TheHardBoundClassesFramesByTheirEvidence) {
  const SensorModel sensor = test::default_sensor();
  struct Case {
    double gap_mm, alpha_deg;
    bool ghost, dropout_beside;
    std::uint64_t dropout_seed;
    BoundClass expect;
  };
  constexpr std::uint64_t kOneRun = 10, kTwoRuns = 11;
  const Case cases[] = {{0.10, 0.0, false, false, kOneRun, kBoundStretch},
                        {0.50, 0.0, false, false, kOneRun, kBoundNone},
                        {0.50, 0.0, false, true, kOneRun, kBoundNone},
                        {0.50, 0.0, false, false, kTwoRuns, kBoundCount_},
                        {0.50, 0.0, true, true, kOneRun, kBoundGhost},
                        {0.50, 15.0, false, true, kOneRun, kBoundWall}};
  constexpr int kAwayColumns = 60;
  for (const Case& c : cases) {
    Scene s;
    Workpiece& w = s.sc.workpiece;
    w.joint = JointType::kButt;
    w.gap_mm = c.gap_mm;
    s.sc.placement.T_B_W = place_seam_T_S_W(w, Eigen::Vector3d(0.0, 0.0, 0.0), c.alpha_deg * kDeg);
    s.sc.options.stripe.sigma_px = 1.5;
    s.sc.options.stripe.peak_fs = 0.8;
    Artefacts& a = s.sc.options.artefacts;
    apply_preset(a, ArtefactPreset::kHard);
    a.ghost.enabled = c.ghost;
    a.dropouts.seed = c.dropout_seed;
    RenderResult r = render(sensor, s.sc);
    const double cs = r.truth.seam.column;
    for (std::size_t i = 0; i < r.truth.dropout.size(); ++i)
      ASSERT_FALSE(r.truth.dropout[i] && std::abs(static_cast<double>(i) - cs) < kAwayColumns)
          << "the random dropouts must lie away from the seam: another dropout_seed";
    if (c.dropout_beside) {
      // Beside the +y plate's edge: from the gap's end column on, the shortest dropout.
      const double edge = cs + 0.5 * c.gap_mm / kColumnAlongPlateMm;
      const int first = static_cast<int>(std::ceil(edge));
      a.dropouts.spans.push_back({first, first + 6, 0.0});
      r = render(sensor, s.sc);
    }
    const BoundTruth b = hard_bound(sensor, r.truth, s, shadow_truth(sensor, s.sc));
    EXPECT_EQ(b.cls, c.expect) << "gap " << c.gap_mm << " alpha " << c.alpha_deg << " ghost "
                               << c.ghost << " dropout " << c.dropout_beside << ": "
                               << kBoundNames[b.cls] << ", " << b.dark_columns << " columns, "
                               << b.stretch_mm << " mm";
  }
}

TEST(ButtTilt, PureSteps) {
  const std::uint64_t seed = seed_from_env();
  const int frames = frames_from_env(60);
  for (int set = 0; set < 2; ++set) {
    const Figures f = run_set(Kind::kStep, set, frames, seed).plain;
    print("step", set, seed, f);
    if (seed != kDefaultSeed) continue;
    EXPECT_GE(f.ok_fraction(), kMinOkStep[set]) << set;
    EXPECT_LE(f.wrong, kMaxWrongStep[set]) << set;
    EXPECT_LE(f.rms_mm(), kMaxRmsStepMm[set]) << set;
    EXPECT_LE(f.max_gap_err, kMaxStepGapMm) << set;
  }
  // The noisy set's floor: its frames without speckle (figures only).
  print("step without speckle", 1, seed, run_set(Kind::kStep, 1, frames, seed, true).plain);
}

// A frame of tests/firmware/tracking_hard_test.cpp's hard sequences, as its
// SEAMTRACK_VISION_POINTS listing prints the scene (seed 41, sequence 2,
// frame 42: out of sample): a tilted butt joint (gap 0.15 mm, 17 deg) on a
// shiny plate (diffuse 3: the stripe clipped), a dropout over the -y
// plate's columns before the gap and in them a ghost as bright as the
// stripe: the +y plate's mirror image, a line beside the -y plate's stripe
// that runs on into the dropout and over the plate's last two lit columns,
// where the extractor took it for the stripe. Read from it the -y plate
// ended 10 columns early, its gap 0.41 mm, and the frame was ok at q 0.56,
// 0.136 mm off. The copy is recognised by its geometry
// (PipelineConfig::drop_twin_runs): removed, the plate's last columns read
// again from the stripe beside it.
TEST(ButtTilt, ABrightGhostInADropoutIsRecognisedByItsGeometry) {
  Scenario sc = listed_hard_butt({0.14589735392684364, 0.070789734984721159,
                                  Eigen::Vector3d(0.0, -2.383190818627456, -0.83918647481249553),
                                  17.370212486102989, 1.5490126131385593, 0.79821014993631478, 162,
                                  13252373622751092580u, 6418083041899057327u, 8362437040347615704u,
                                  11486037725200956908u, 10083720947601364619u,
                                  3277758962631390390u, 1973775952915442489u});
  sc.workpiece.optics.diffuse = 3.0;
  const SensorModel sensor = test::default_sensor();
  const RenderResult r = render(sensor, sc);
  ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag);
  const auto measure = [&](bool drop) {
    PipelineConfig cfg = butt_config(sensor);
    cfg.drop_twin_runs = drop;
    Pipeline pipeline(cfg);
    PipelineDetail d(pipeline);
    const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
    const double err =
        std::hypot(m.p_S.y() - r.truth.seam.p_S_mm.y(), m.p_S.z() - r.truth.seam.p_S_mm.z());
    return std::make_tuple(m, err, d.features.twin_points);
  };
  const auto [m0, err0, twin0] = measure(false);
  EXPECT_EQ(twin0, 0);
  EXPECT_EQ(m0.status, SeamStatus::kOk);  // the silent wrong answer without the rule
  EXPECT_GT(err0, kWrongMm);
  const auto [m1, err1, twin1] = measure(true);
  EXPECT_GT(twin1, 0);
  EXPECT_TRUE(m1.status != SeamStatus::kOk || err1 <= kWrongMm)
      << "q " << m1.quality << " err " << err1;
}

// A frame of tests/firmware/tracking_hard_test.cpp's hard sequences, as its
// SEAMTRACK_VISION_POINTS listing prints the scene (seed 22, sequence 1,
// frame 58: in sample): a butt joint (gap 0.48 mm, -2 deg) on a shiny plate,
// a dropout over the -y plate's last 9 columns and in it a ghost as bright
// as the stripe. Removed as the stripe's twin, the dropout's columns and the
// gap form one dark stretch; no other hole shows a dropout, and read as the
// gap it was 0.72 mm, ok at q 0.92, 0.12 mm off. The twin's run is the
// dropout's evidence (Profile::twin_dark_mm): the stretch may hold one.
TEST(ButtTilt, ARemovedTwinsRunIsADropoutsEvidence) {
  Scenario sc = listed_hard_butt({0.48258091412188064, -0.019154622997128848,
                                  Eigen::Vector3d(0.0, 2.55990821927809, -1.9483237355866017),
                                  -2.0583984774835682, 1.6199568410280503, 0.83575428579404942, 118,
                                  2250823802868836544u, 827211833996295891u, 9804802374749771476u,
                                  3530058405488769420u, 3569240357773405015u, 14908863634256390687u,
                                  17708401990213325184u});
  sc.workpiece.optics.diffuse = 3.0;
  const SensorModel sensor = test::default_sensor();
  const RenderResult r = render(sensor, sc);
  ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag);
  Pipeline pipeline(butt_config(sensor));
  PipelineDetail d(pipeline);
  const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
  const double err =
      std::hypot(m.p_S.y() - r.truth.seam.p_S_mm.y(), m.p_S.z() - r.truth.seam.p_S_mm.z());
  EXPECT_GT(d.features.twin_points, 0);
  EXPECT_GT(d.profile.twin_dark_mm, 0.1);
  EXPECT_GT(d.features.dropout_evidence_mm, 0.0);
  EXPECT_TRUE(m.status != SeamStatus::kOk || err <= kWrongMm)
      << "q " << m.quality << " err " << err;
}

}  // namespace
}  // namespace seamtrack::vision
