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

inline CensusGate refusing_gate(const SeamMeasurement& m, const SeamFeatures& q,
                                double gap_spec_mm) {
  const double factors[] = {q.q_geometry, q.q_unique, q.q_support,
                            q.q_coverage, q.q_fit,    q.q_direction};
  const int low = static_cast<int>(std::min_element(std::begin(factors), std::end(factors)) -
                                   std::begin(factors));
  if (low > 0) return static_cast<CensusGate>(kGateGeometry + low);
  // q_geometry's checks, as seam_features.cpp ramps them: clutter 1 up to
  // max_gap_clutter_points (2), 0 from 3; a hidden edge 1 at 0.1 mm, 0 at 0.2 mm.
  const double clutter = std::clamp(1.0 - q.gap_clutter_points / 3.0, 0.0, 1.0);
  const double hidden = std::clamp((0.1 - 0.5 * q.hidden_gap_mm) / 0.05, 0.0, 1.0);
  if (q.end_cut_by_roi) return kGateRoi;
  if (m.gap_mm > gap_spec_mm) return kGateGapSpec;
  if (clutter < 0.5) return kGateClutter;
  if (hidden < 0.5) return kGateHidden;
  if (q.dropout_evidence_mm > 0.0) return kGateDropoutRoom;
  return kGateGeometry;
}

// One measurable frame (visible, not flagged) into the census; returns its class.
inline CensusClass census_add(Census& c, const SeamMeasurement& m, const PipelineDetail& d,
                              const sim::GroundTruth& gt, double wrong_mm, double gap_spec_mm) {
  const double err = std::hypot(m.p_S.y() - gt.seam.p_S_mm.y(), m.p_S.z() - gt.seam.p_S_mm.z());
  const SeamFeatures& q = d.features;
  CensusClass k = kClassOther;
  if (m.status == SeamStatus::kOk) {
    k = err > wrong_mm ? kClassWrong : kClassOk;
  } else if (m.status != SeamStatus::kLowQuality || q.seg_count < 2) {
    k = kClassNoSeam;
  } else if (err <= kCensusNearMm) {
    k = kClassRefusedNear;
    ++c.gate[refusing_gate(m, q, gap_spec_mm)];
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
