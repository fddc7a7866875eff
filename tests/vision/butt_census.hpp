// Test helper of vision_tests: the census of a butt set's measurable frames
// ([accuracy-butt-census]): each frame in one class from the ground truth,
// what one frame could decide and what it could not
// (vision/doc/seam-features.md, "Butt joints under tilt").
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <iterator>
#include <string>
#include <utility>

#include "census.hpp"
#include "seamtrack/sim/render.hpp"
#include "seamtrack/vision/pipeline.hpp"

namespace seamtrack::vision::test {

enum CensusClass {
  kClassOk,             // ok and right
  kClassWrong,          // ok and farther off than the wrong-answer bound
  kClassRefusedNear,    // refused, the seam point within kCensusNearMm: by the gate that refused it
  kClassWideDropout,    // the gap read too wide, a dropout (truth) in the stretch read
  kClassWideOther,      // the gap read too wide, no dropout there (clutter, a ghost beside it)
  kClassHoleElsewhere,  // the chosen junction does not hold the seam (a hole elsewhere)
  kClassNoSeam,         // no_seam: no junction taken
  kClassOther,          // refused, off by more than kCensusNearMm, none of the above
  kClassCount
};
inline constexpr const char* kClassNames[kClassCount] = {
    "ok", "wrong", "refused-near", "wide-dropout", "wide-other", "elsewhere", "no_seam", "other"};
// The gate that refused a frame: the lowest quality factor, q_geometry split
// by its checks (vision/doc/seam-features.md), as the features show them.
enum CensusGate {
  kGateDropoutRoom,  // a hole elsewhere: the dark stretch may hold a dropout (dropout_evidence_mm)
  kGateClutter,      // points in the gap no gap can show
  kGateHidden,       // a hidden lower edge (hidden_gap_mm)
  kGateGapSpec,      // wider than the joint's specification
  kGateRoi,          // a line cut by the ROI
  kGateGeometry,     // q_geometry otherwise (parallelism, the track's prior)
  kGateUnique,
  kGateSupport,
  kGateCoverage,
  kGateFit,
  kGateDirection,
  kGateCount
};
inline constexpr const char* kGateNames[kGateCount] = {
    "dropout-room", "clutter", "hidden",   "gap-spec", "roi",      "geometry",
    "unique",       "support", "coverage", "fit",      "direction"};
// A gap read wider than the truth by more than this (two columns at the
// sensor's pitch of about 25 um: beyond what the ends' light gives) is too wide.
inline constexpr double kCensusGapWideMm = 0.05;
// testdata/sensor.yaml: about 25.4 um per column on the plates.
inline constexpr double kCensusPitchMm = 0.0254;

struct Census {
  int measurable = 0;
  int n[kClassCount] = {};
  int gate[kGateCount] = {};
};

inline CensusGate refusing_gate(const SeamFeatures& q) {
  const double factors[] = {q.q_geometry, q.q_unique, q.q_support,
                            q.q_coverage, q.q_fit,    q.q_direction};
  const int low = static_cast<int>(std::min_element(std::begin(factors), std::end(factors)) -
                                   std::begin(factors));
  if (low > 0) return static_cast<CensusGate>(kGateGeometry + low);
  // q_geometry: its lowest check (SeamFeatures::butt_geometry).
  if (q.end_cut_by_roi) return kGateRoi;
  const SeamFeatures::ButtGeometry& g = q.butt_geometry;
  const std::pair<double, CensusGate> checks[] = {{g.spec, kGateGapSpec},
                                                  {g.clutter, kGateClutter},
                                                  {g.hidden, kGateHidden},
                                                  {g.dropout_room, kGateDropoutRoom}};
  const auto* lowest = std::min_element(std::begin(checks), std::end(checks));
  // The parallelism, a plate end in doubt, the track's prior.
  const double rest = std::min({g.parallel, g.end_doubt, g.track});
  return lowest->first < rest ? lowest->second : kGateGeometry;
}

// The ledger of what each gate refuses: over the refused frames that chose
// a junction (low_quality), per gate (each quality factor, q_geometry by
// its checks), the frames it refuses alone (its factor below the
// threshold) and those only it refuses (every other factor's product at or
// above the threshold: with this gate passed the frame would be ok), each
// split by the refused answer's seam error: within kCensusNearMm (a right
// answer refused), beyond the wrong-answer bound (a wrong answer stopped),
// between.
enum LedgerGate {
  kLedgerFit,
  kLedgerSupport,
  kLedgerUnique,
  kLedgerCoverage,
  kLedgerDirection,
  kLedgerParallel,
  kLedgerEndDoubt,
  kLedgerTrack,
  kLedgerSpec,
  kLedgerRoi,
  kLedgerDropoutRoom,
  kLedgerHidden,
  kLedgerClutter,
  kLedgerCount
};
inline constexpr const char* kLedgerNames[kLedgerCount] = {
    "fit",   "support", "unique", "coverage",     "direction", "parallel", "end-doubt",
    "track", "spec",    "roi",    "dropout-room", "hidden",    "clutter"};
enum LedgerError { kErrNear, kErrBetween, kErrWrong, kErrCount };
struct Ledger {
  int refused = 0;
  int alone[kLedgerCount][kErrCount] = {};
  int only[kLedgerCount][kErrCount] = {};
  int inconsistent = 0;  // frames whose factors' product is not their quality (a gate not listed)
};
// The factors of one frame's quality, in LedgerGate order.
inline void ledger_factors(const SeamFeatures& q, double (&out)[kLedgerCount]) {
  const SeamFeatures::ButtGeometry& g = q.butt_geometry;
  const double v[kLedgerCount] = {
      q.q_fit,        q.q_support, q.q_unique, q.q_coverage, q.q_direction,
      g.parallel,     g.end_doubt, g.track,    g.spec,       q.end_cut_by_roi ? 0.0 : 1.0,
      g.dropout_room, g.hidden,    g.clutter};
  std::copy(std::begin(v), std::end(v), std::begin(out));
}
inline LedgerError ledger_error(double err_mm, double wrong_mm) {
  return err_mm <= kCensusNearMm ? kErrNear : err_mm > wrong_mm ? kErrWrong : kErrBetween;
}
// The gates that alone refuse the frame and those that only refuse it
// (bit masks over LedgerGate).
struct LedgerMasks {
  unsigned alone = 0, only = 0;
};
inline LedgerMasks ledger_masks(const SeamFeatures& q, double threshold) {
  double v[kLedgerCount];
  ledger_factors(q, v);
  LedgerMasks out;
  for (int gi = 0; gi < kLedgerCount; ++gi) {
    double rest = 1.0;
    for (int o = 0; o < kLedgerCount; ++o)
      if (o != gi) rest *= v[o];
    if (v[gi] < threshold) out.alone |= 1u << gi;
    if (v[gi] < threshold || v[gi] * rest < threshold)
      if (rest >= threshold) out.only |= 1u << gi;
  }
  return out;
}
inline void ledger_add(Ledger& l, const SeamMeasurement& m, const SeamFeatures& q, double err_mm,
                       double wrong_mm, double threshold) {
  if (m.status != SeamStatus::kLowQuality || q.seg_count < 2) return;
  ++l.refused;
  double v[kLedgerCount];
  ledger_factors(q, v);
  double product = 1.0;
  for (const double x : v) product *= x;
  constexpr double kProductTol = 1e-9;  // rounding of six products
  if (std::abs(product - m.quality) > kProductTol) ++l.inconsistent;
  const LedgerMasks mk = ledger_masks(q, threshold);
  const LedgerError e = ledger_error(err_mm, wrong_mm);
  for (int gi = 0; gi < kLedgerCount; ++gi) {
    if (mk.alone & (1u << gi)) ++l.alone[gi][e];
    if (mk.only & (1u << gi)) ++l.only[gi][e];
  }
}
// The ledger's line: per gate that refused anything, alone near/between/wrong
// and only near/between/wrong.
inline std::string ledger_text(const Ledger& l) {
  std::string line = "refused " + std::to_string(l.refused) + " (factors not their quality " +
                     std::to_string(l.inconsistent) + "); gate alone n/b/w, only n/b/w:";
  for (int gi = 0; gi < kLedgerCount; ++gi) {
    const int* a = l.alone[gi];
    const int* o = l.only[gi];
    if (a[0] + a[1] + a[2] + o[0] + o[1] + o[2] == 0) continue;
    line += std::string(" ") + kLedgerNames[gi] + " " + std::to_string(a[0]) + "/" +
            std::to_string(a[1]) + "/" + std::to_string(a[2]) + " " + std::to_string(o[0]) + "/" +
            std::to_string(o[1]) + "/" + std::to_string(o[2]) + ";";
  }
  return line;
}

// The nearer plate's shadow (ground truth and sensor geometry). In the
// workpiece's section (W's y, z; z away from the sensor) the nearer plate's
// top corner Q = (-g/2, -|m|/2) (mirrored so that the farther plate lies at
// +y) hides from a source X (the laser fan's origin, the camera's centre:
// both projected along x_W, the plates' extrusion) the farther plate's top
// z = +|m|/2 up to where the line X Q meets it. The stretch hidden (the
// larger of the two, from Q along y) is hidden_mm. A gap 0 < g <= hidden_mm
// puts the farther plate's edge and both walls' light in the gap out of
// sight (the walls face away from the source that hides the edge), so the
// frame is the image of a pure step at Q: it cannot tell the gap, and read
// as a step its seam point is g/2 off. A gap at most a column wider
// (kColumnAlongPlateMm) shows its farther edge in the one column after the
// shadow's end: its dark stretch is the step's to the column the frame
// samples it by (and the pipeline does not know the laser fan's origin
// that one end of the shadow follows from).
// One column along a plate: the sensor's pitch (kCensusPitchMm, 25.4 um) at
// the deepest seam drawn (3 % more) over cos 25 deg (the largest tilt).
inline constexpr double kColumnAlongPlateMm = 0.03;
struct ShadowTruth {
  double hidden_mm = 0.0;
  bool undecidable = false;    // 0 < g <= hidden_mm
  bool within_column = false;  // hidden_mm < g <= hidden_mm + kColumnAlongPlateMm
  double bound_mm = 0.0;       // g/2 where either
};
inline ShadowTruth shadow_truth(const SensorModel& sensor, const sim::Scenario& sc) {
  ShadowTruth out;
  const sim::Workpiece& w = sc.workpiece;
  if (w.mismatch_mm == 0.0) return out;
  // The suites place the workpiece in S (a static sensor: B = S).
  const Transform T_W_S = sc.placement.T_B_W.inverse();
  const LaserPlane& lp = sensor.laser_plane_S;
  const Eigen::Vector3d o = sc.options.stripe.laser_origin_S_mm;
  const Eigen::Vector3d laser_S = o - (lp.n_S.dot(o) - lp.d_mm) * lp.n_S;
  const double mirror = w.mismatch_mm > 0.0 ? 1.0 : -1.0;  // the farther plate at +y
  const double yq = -0.5 * w.gap_mm, zq = -0.5 * std::abs(w.mismatch_mm);
  const double z_far = 0.5 * std::abs(w.mismatch_mm);
  for (const Eigen::Vector3d& x_S : {laser_S, sensor.camera_centre_S()}) {
    const Eigen::Vector3d x_W = T_W_S * x_S;
    const double yx = mirror * x_W.y(), zx = x_W.z();
    if (zx >= zq) continue;  // not above the corner: it hides nothing of the farther plate
    const double t = (z_far - zx) / (zq - zx);
    out.hidden_mm = std::max(out.hidden_mm, yx + t * (yq - yx) - yq);
  }
  out.undecidable = w.gap_mm > 0.0 && w.gap_mm <= out.hidden_mm;
  out.within_column = w.gap_mm > out.hidden_mm && out.hidden_mm > 0.0 &&
                      w.gap_mm <= out.hidden_mm + kColumnAlongPlateMm;
  if (out.undecidable || out.within_column) out.bound_mm = 0.5 * w.gap_mm;
  return out;
}

// One measurable frame (visible, not flagged) into the census; returns its class.
inline CensusClass census_add(Census& c, const SeamMeasurement& m, const PipelineDetail& d,
                              const sim::GroundTruth& gt, double wrong_mm,
                              double /*gap_spec_mm: SeamFeatures::butt_geometry.spec*/) {
  const double err = std::hypot(m.p_S.y() - gt.seam.p_S_mm.y(), m.p_S.z() - gt.seam.p_S_mm.z());
  const SeamFeatures& q = d.features;
  CensusClass k = kClassOther;
  if (m.status == SeamStatus::kOk) {
    k = err > wrong_mm ? kClassWrong : kClassOk;
  } else if (m.status != SeamStatus::kLowQuality || q.seg_count < 2) {
    k = kClassNoSeam;
  } else if (err <= kCensusNearMm) {
    k = kClassRefusedNear;
    ++c.gate[refusing_gate(q)];
  } else {
    // Along the plates (+y): does the chosen junction's stretch, two
    // columns wider either side, hold the true seam?
    constexpr double kHoldMm = 2.0 * kCensusPitchMm;
    Eigen::Vector2d t = d.segments.seg[static_cast<std::size_t>(q.seg[0])].dir;
    if (t.x() < 0.0) t = -t;
    const Eigen::Vector2d truth(gt.seam.p_S_mm.y(), gt.seam.p_S_mm.z());
    const double sa = t.dot(q.edge_a), sb = t.dot(q.edge_b), st = t.dot(truth);
    const bool holds = st >= std::min(sa, sb) - kHoldMm && st <= std::max(sa, sb) + kHoldMm;
    if (!holds) {
      k = kClassHoleElsewhere;
    } else if (m.gap_mm > gt.seam.gap_mm + kCensusGapWideMm) {
      // A dropout (truth) in the columns of the stretch read, two columns
      // wider either side.
      constexpr double kBesideColumns = 2.0;
      const double ca = column_at_y(d.profile, q.edge_a.x()),
                   cb = column_at_y(d.profile, q.edge_b.x());
      bool dropout = false;
      for (std::size_t i = 0; i < gt.dropout.size(); ++i) {
        const double ci = static_cast<double>(i);
        dropout = dropout || (gt.dropout[i] && ci >= std::min(ca, cb) - kBesideColumns &&
                              ci <= std::max(ca, cb) + kBesideColumns);
      }
      k = dropout ? kClassWideDropout : kClassWideOther;
    }
  }
  ++c.measurable;
  ++c.n[k];
  return k;
}

// The census line's body: each class's count, the refused-near frames by
// gate, and what one frame's answer had right (ok + refused-near: an upper
// bound of what one frame can decide) beside the ok and wide-dropout (a gap
// widened by a dropout beside it: what it cannot) fractions.
inline std::string census_text(const Census& c) {
  std::string line = "of " + std::to_string(c.measurable) + " measurable:";
  for (int k = 0; k < kClassCount; ++k)
    line += std::string(k ? ", " : " ") + kClassNames[k] + " " + std::to_string(c.n[k]);
  std::string gates;
  for (int g = 0; g < kGateCount; ++g)
    if (c.gate[g] > 0)
      gates +=
          std::string(gates.empty() ? "" : ", ") + kGateNames[g] + " " + std::to_string(c.gate[g]);
  const double m = std::max(1, c.measurable);
  char tail[160];
  std::snprintf(
      tail, sizeof tail,
      " | right in one frame (ok + refused-near) %.1f %%, ok %.1f %%, wide-dropout %.1f %%",
      100.0 * (c.n[kClassOk] + c.n[kClassRefusedNear]) / m, 100.0 * c.n[kClassOk] / m,
      100.0 * c.n[kClassWideDropout] / m);
  return line + " (refused-near by gate: " + (gates.empty() ? "none" : gates) + ")" + tail;
}

}  // namespace seamtrack::vision::test
