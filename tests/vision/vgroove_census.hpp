// The V-groove census: each measurable frame (seam visible, not flagged by
// the truth) of a set counted into one class from the ground truth, so that
// a set's losses say what one frame can decide and what it cannot:
// - ok: reported ok within kCensusWrongMm;
// - wrong: reported ok farther off (a silent wrong answer), with its cause;
// - refused near: not ok, the point within kCensusNearMm of the truth,
//   named by the quality factor that refused it (the lowest; q_geometry
//   also by its lowest check: roi, clutter, track, hidden root, end depth,
//   symmetry, top, spec);
// - dropout on the root: a truth dropout column within the root zone (the
//   root gap's columns and kRootZoneColumns either side: the face ends the
//   root is read from), the point farther off or none;
// - ghost or spatter as a face: a chosen face line with more than
//   kOffFaceFraction of its points farther than kOffTruthPx from the true
//   stripe row in their column (the ghost lies 14 rows off, speckle moves a
//   centre by under a row);
// - face lost: under kSeenFaceFraction of a true face's columns outside
//   dropouts hold a profile point on it (a steep, dim face the extractor
//   missed), so no pair or a short one;
// - face broken: under kHeldFaceFraction of them (holes that cut it into
//   pieces too short for a line);
//   lost and broken faces are named by the face's median slope in the
//   image: steeper than the steep-face pass searches (its max_slope_px)
//   or within it;
// - other: the profile holds both faces, the seam rules refused the frame
//   (no pair, or a point farther off).
// Flagged frames reported ok are counted apart (they are wrong answers too).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "census.hpp"
#include "seamtrack/sim/ground_truth.hpp"
#include "seamtrack/sim/render.hpp"
#include "seamtrack/vision/pipeline.hpp"
#include "seamtrack/vision/stripe_steep.hpp"

namespace seamtrack::vision::test {

inline constexpr double kCensusWrongMm = 0.1;  // the product's "wrong": ok but farther off
inline constexpr int kRootZoneColumns = 4;     // each face's last columns, where the root is read
inline constexpr double kOffTruthPx =
    3.0;  // a profile point this far from the true row: not the surface
inline constexpr double kOffFaceFraction =
    0.3;  // a face line this much off the surface: another light's
inline constexpr double kSeenFaceFraction = 0.5;  // a face with fewer of its columns seen: lost
// A face seen on fewer of its columns (and at least kSeenFaceFraction):
// broken, its pieces may be too short for a line (a face of 12 columns
// missing 4 in two holes: the seam search found no pair).
inline constexpr double kHeldFaceFraction = 0.8;
inline constexpr double kOnFaceMm = 0.02;  // a truth point this near a true face's line lies on it

struct VGrooveCensus {
  int measurable = 0, ok = 0, wrong = 0, flagged_ok = 0;
  int flagged_ok_far = 0;              // of flagged_ok: farther off than kCensusWrongMm
  std::map<std::string, int> classes;  // class -> frames (ok included)
  // One frame's class; counts it.
  // SEAMTRACK_VISION_CENSUS=1 prints each frame not ok with its class and
  // the profile points between its faces beside the truth (diagnosis).
  std::string add(const SeamMeasurement& m, const PipelineDetail& d, const sim::GroundTruth& gt,
                  const std::string& frame = "");
  // Frames one frame can decide: every class but "dropout on the root"
  // (its root's light is gone), as a fraction of the measurable ones; and
  // the seam search, which sees only the extracted profile: not "face lost"
  // either (a face the extractor did not find).
  int count_of(const std::string& c) const {
    const auto it = classes.find(c);
    return it == classes.end() ? 0 : it->second;
  }
  double decidable_fraction() const {
    return measurable ? 1.0 - static_cast<double>(count_of("dropout on the root")) / measurable
                      : 0.0;
  }
  // Frames of the classes whose name begins with `prefix`.
  int count_prefix(const std::string& prefix) const {
    int n = 0;
    for (const auto& [name, k] : classes)
      if (name.rfind(prefix, 0) == 0) n += k;
    return n;
  }
  double search_decidable_fraction() const {
    return measurable
               ? decidable_fraction() - static_cast<double>(count_prefix("face lost")) / measurable
               : 0.0;
  }
  std::string add_class(const SeamMeasurement& m, const PipelineDetail& d,
                        const sim::GroundTruth& gt);
  void print(const char* set_name) const {
    std::printf(
        "[accuracy-vgroove-census] %s | measurable %d: ok %d (%.1f %%), wrong %d, flagged "
        "reported ok %d (%d more than 0.1 mm off) | one frame can decide %.1f %%, from its profile "
        "%.1f %% |",
        set_name, measurable, ok, measurable ? 100.0 * ok / measurable : 0.0, wrong, flagged_ok,
        flagged_ok_far, 100.0 * decidable_fraction(), 100.0 * search_decidable_fraction());
    for (const auto& [name, n] : classes)
      if (name != "ok") std::printf(" %s %d;", name.c_str(), n);
    std::printf("\n");
  }
};

namespace census_detail {

inline Eigen::Vector2d yz(const Eigen::Vector3d& q) {
  return {q.y(), q.z()};
}

// Distance of q from the segment p0..p1 (mm).
inline double to_segment(const Eigen::Vector2d& q, const Eigen::Vector2d& p0,
                         const Eigen::Vector2d& p1) {
  const Eigen::Vector2d d = p1 - p0;
  const double t = std::clamp((q - p0).dot(d) / std::max(d.squaredNorm(), 1e-12), 0.0, 1.0);
  return (q - (p0 + t * d)).norm();
}

// The truth's two faces (the -y chain's second edge, the +y chain's
// second edge); false if the truth has no such section.
inline bool true_faces(const sim::GroundTruth& gt, Eigen::Vector2d face[2][2]) {
  const auto& P = gt.profile_S_mm;
  if (P.size() != 2 || P[0].size() < 3 || P[1].size() < 3) return false;
  face[0][0] = yz(P[0][1]);
  face[0][1] = yz(P[0][2]);
  face[1][0] = yz(P[1][1]);
  face[1][1] = yz(P[1][2]);
  return true;
}

inline double column_pitch_mm(const sim::GroundTruth& gt, int c0) {
  double sum = 0.0;
  int n = 0;
  for (int c = c0 - 20; c < c0 + 20; ++c) {
    if (c < 0 || c + 1 >= static_cast<int>(gt.p_S_mm.size())) continue;
    const auto& a = gt.p_S_mm[static_cast<std::size_t>(c)];
    const auto& b = gt.p_S_mm[static_cast<std::size_t>(c + 1)];
    if (!a || !b) continue;
    sum += std::abs(b->y() - a->y());
    ++n;
  }
  return n ? sum / n : 0.025;
}

}  // namespace census_detail

inline void census_print_frame(const std::string& frame, const std::string& cls,
                               const SeamMeasurement& m, const PipelineDetail& d,
                               const sim::GroundTruth& gt) {
  const SeamFeatures& f = d.features;
  std::printf(
      "[census-frame] %s: %s | q %.3f off %.3f mm (dy %+.4f dz %+.4f) fit %.2f support %.2f "
      "geometry %.2f unique %.2f coverage %.2f direction %.2f clutter %.2f gap %.3f/%.3f\n",
      frame.c_str(), cls.c_str(), m.quality, (m.p_S - gt.seam.p_S_mm).norm(),
      m.p_S.y() - gt.seam.p_S_mm.y(), m.p_S.z() - gt.seam.p_S_mm.z(), f.q_fit, f.q_support,
      f.q_geometry, f.q_unique, f.q_coverage, f.q_direction, f.gap_clutter_points, m.gap_mm,
      gt.seam.gap_mm);
  if (f.seg_count < 2 || std::getenv("SEAMTRACK_VISION_CENSUS_FACES")) {
    // Per true face column: seen (a profile point on the truth), truth row, slope, peak.
    Eigen::Vector2d face[2][2];
    if (census_detail::true_faces(gt, face)) {
      for (int side = 0; side < 2; ++side) {
        std::printf("[census-frame]   face %d:", side);
        for (int c = 1; c < static_cast<int>(gt.row.size()); ++c) {
          const auto& q = gt.p_S_mm[static_cast<std::size_t>(c)];
          if (!q || !gt.row[static_cast<std::size_t>(c)] ||
              !gt.row[static_cast<std::size_t>(c - 1)])
            continue;
          if (census_detail::to_segment(census_detail::yz(*q), face[side][0], face[side][1]) >
              kOnFaceMm)
            continue;
          int found = -1;
          for (int i = 0; i < d.profile.count; ++i)
            if (std::lround(d.profile.column[static_cast<std::size_t>(i)]) == c) found = i;
          const double slope =
              *gt.row[static_cast<std::size_t>(c)] - *gt.row[static_cast<std::size_t>(c - 1)];
          std::printf(" %d:%s%.1f/%.2f", c,
                      found < 0 ? "-"
                                : (std::abs(d.profile.row_px[static_cast<std::size_t>(found)] -
                                            *gt.row[static_cast<std::size_t>(c)]) <= kOffTruthPx
                                       ? "+"
                                       : "x"),
                      slope, gt.peak_fs[static_cast<std::size_t>(c)]);
        }
        std::printf("\n");
      }
    }
    if (f.seg_count < 2) return;
  }
  const Segment& a = d.segments.seg[static_cast<std::size_t>(f.seg[0])];
  const Segment& b = d.segments.seg[static_cast<std::size_t>(f.seg[1])];
  const int width = static_cast<int>(gt.row.size());
  for (int i = std::max(0, a.last - 3); i <= std::min(d.profile.count - 1, b.first + 3); ++i) {
    const auto k = static_cast<std::size_t>(i);
    const int c = static_cast<int>(std::lround(d.profile.column[k]));
    const bool in = c >= 0 && c < width;
    std::printf(
        "[census-frame]   pt %3d col %4d row %7.2f truth %7.2f dropout %d peak %6.1f width "
        "%5.2f yz (%.4f %.4f)%s\n",
        i, c, d.profile.row_px[k],
        in && gt.row[static_cast<std::size_t>(c)] ? *gt.row[static_cast<std::size_t>(c)] : -1.0,
        in && !gt.dropout.empty() ? static_cast<int>(gt.dropout[static_cast<std::size_t>(c)]) : 0,
        d.profile.peak[k], d.profile.width_px[k], d.profile.y_mm[k], d.profile.z_mm[k],
        i == a.last    ? " <- face a last"
        : i == b.first ? " <- face b first"
                       : "");
  }
}

// Diagnosis: writes `file` (PNG), the frame's columns around the seam
// (half_columns either side of the true seam column, rows around the
// stripe there), each pixel about 800 / (2 half_columns) output pixels wide, the image's light on a
// square-root scale; per column the true stripe row (red), ghost or
// spatter rows the truth lists (magenta), truth dropout columns (a blue
// bar at the top), the profile's points (green; the chosen faces' cyan and
// yellow, their seam-side ends white) and the reported seam point's
// column (white bar at the bottom). False if it cannot be written.
inline bool census_write_png(const std::string& file, const cv::Mat& image, const Roi& roi,
                             const PipelineDetail& d, const SeamMeasurement& m,
                             const sim::GroundTruth& gt, int half_columns = 40) {
  const int kPngHalfColumns = std::max(4, half_columns),
            kPngScale = std::max(4, 400 / kPngHalfColumns);
  const int cs = static_cast<int>(std::lround(gt.seam.column));
  const int c0 = std::max(roi.x, cs - kPngHalfColumns),
            c1 = std::min(roi.x + roi.width - 1, cs + kPngHalfColumns);
  if (c1 <= c0) return false;
  double r_lo = 1e9, r_hi = -1e9;
  for (int c = c0; c <= c1; ++c) {
    const auto& r = gt.row[static_cast<std::size_t>(c)];
    if (r) r_lo = std::min(r_lo, *r), r_hi = std::max(r_hi, *r);
  }
  if (!(r_hi >= r_lo)) r_lo = roi.y, r_hi = roi.y + roi.height - 1;
  const int y0 = std::max(roi.y, static_cast<int>(r_lo) - kPngHalfColumns / 2 - 10),
            y1 =
                std::min(roi.y + roi.height - 1, static_cast<int>(r_hi) + kPngHalfColumns / 2 + 10);
  double full = 0.0;
  cv::minMaxLoc(image, nullptr, &full);
  full = std::max(full, 1.0);
  const int w = (c1 - c0 + 1) * kPngScale, h = (y1 - y0 + 1) * kPngScale;
  cv::Mat out(h, w, CV_8UC3);
  for (int y = y0; y <= y1; ++y)
    for (int c = c0; c <= c1; ++c) {
      cv::Mat one;
      image(cv::Rect(c - roi.x, y - roi.y, 1, 1)).convertTo(one, CV_64F);
      const auto v = static_cast<unsigned char>(
          std::lround(255.0 * std::sqrt(std::clamp(one.at<double>(0, 0) / full, 0.0, 1.0))));
      out(cv::Rect((c - c0) * kPngScale, (y - y0) * kPngScale, kPngScale, kPngScale))
          .setTo(cv::Scalar(v, v, v));
    }
  const auto mark = [&](double c, double row, const cv::Scalar& colour, int radius) {
    const cv::Point at(static_cast<int>((c - c0 + 0.5) * kPngScale),
                       static_cast<int>((row - y0 + 0.5) * kPngScale));
    cv::circle(out, at, radius, colour, -1);
  };
  for (int c = c0; c <= c1; ++c) {
    const auto k = static_cast<std::size_t>(c);
    if (gt.row[k]) mark(c, *gt.row[k], cv::Scalar(0, 0, 255), 2);
    if (!gt.dropout.empty() && gt.dropout[k])
      out(cv::Rect((c - c0) * kPngScale, 0, kPngScale, kPngScale)).setTo(cv::Scalar(255, 0, 0));
  }
  for (const auto& e : gt.extra_hits)
    if (e.column >= c0 && e.column <= c1) mark(e.column, e.row, cv::Scalar(255, 0, 255), 2);
  const Segment* face[2] = {nullptr, nullptr};
  for (int k = 0; k < std::min(d.features.seg_count, 2); ++k)
    if (d.features.seg[k] >= 0 && d.features.seg[k] < d.segments.count)
      face[k] = &d.segments.seg[static_cast<std::size_t>(d.features.seg[k])];
  for (int i = 0; i < d.profile.count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    cv::Scalar colour(0, 255, 0);
    if (face[0] && i >= face[0]->first && i <= face[0]->last) colour = cv::Scalar(255, 255, 0);
    if (face[1] && i >= face[1]->first && i <= face[1]->last) colour = cv::Scalar(0, 255, 255);
    if ((face[0] && i == face[0]->last) || (face[1] && i == face[1]->first))
      colour = cv::Scalar(255, 255, 255);
    mark(d.profile.column[k], d.profile.row_px[k], colour, 1);
  }
  const double mc = m.column;
  if (mc >= c0 && mc <= c1)
    out(cv::Rect(static_cast<int>((mc - c0) * kPngScale), h - kPngScale, 2, kPngScale))
        .setTo(cv::Scalar(255, 255, 255));
  return cv::imwrite(file, out);
}

inline std::string VGrooveCensus::add(const SeamMeasurement& m, const PipelineDetail& d,
                                      const sim::GroundTruth& gt, const std::string& frame) {
  const std::string cls = add_class(m, d, gt);
  const bool trusted_flagged = cls.empty() && m.status == SeamStatus::kOk;

  if (std::getenv("SEAMTRACK_VISION_CENSUS") && ((!cls.empty() && cls != "ok") || trusted_flagged))
    census_print_frame(frame, trusted_flagged ? "flagged reported ok" : cls, m, d, gt);
  return cls;
}

inline std::string VGrooveCensus::add_class(const SeamMeasurement& m, const PipelineDetail& d,
                                            const sim::GroundTruth& gt) {
  using namespace census_detail;
  const bool trusted = m.status == SeamStatus::kOk;
  const double err = (m.p_S - gt.seam.p_S_mm).norm();
  if (!gt.seam.visible || gt.expect_flag) {
    if (trusted) ++flagged_ok;
    if (trusted && (!gt.seam.visible || err > kCensusWrongMm)) ++flagged_ok_far;
    return "";
  }
  ++measurable;
  const auto count = [&](const std::string& c) {
    ++classes[c];
    return c;
  };
  if (trusted && err <= kCensusWrongMm) {
    ++ok;
    return count("ok");
  }
  // The truth's causes.
  const int width = static_cast<int>(gt.row.size());
  const int cs = static_cast<int>(std::lround(gt.seam.column));
  const double pitch = column_pitch_mm(gt, cs);
  const int half = static_cast<int>(std::ceil(0.5 * gt.seam.gap_mm / pitch)) + kRootZoneColumns;
  bool dropout_on_root = false;
  for (int c = std::max(0, cs - half); c <= std::min(width - 1, cs + half); ++c)
    if (!gt.dropout.empty() && gt.dropout[static_cast<std::size_t>(c)]) dropout_on_root = true;
  // A chosen face line off the true surface (another light's: a ghost, spatter).
  bool ghost_face = false;
  for (int k = 0; k < std::min(d.features.seg_count, 2); ++k) {
    const int s = d.features.seg[k];
    if (s < 0 || s >= d.segments.count) continue;
    const Segment& g = d.segments.seg[static_cast<std::size_t>(s)];
    int off = 0, n = 0;
    for (int i = g.first; i <= g.last; ++i) {
      const int c = static_cast<int>(std::lround(d.profile.column[static_cast<std::size_t>(i)]));
      if (c < 0 || c >= width || !gt.row[static_cast<std::size_t>(c)]) {
        ++off, ++n;
        continue;
      }
      bool near = std::abs(d.profile.row_px[static_cast<std::size_t>(i)] -
                           *gt.row[static_cast<std::size_t>(c)]) <= kOffTruthPx;
      for (const auto& e : gt.extra_hits)
        if (e.column == c &&
            std::abs(d.profile.row_px[static_cast<std::size_t>(i)] - e.row) <= kOffTruthPx)
          near = true;
      off += near ? 0 : 1;
      ++n;
    }
    if (n > 0 && off > kOffFaceFraction * n) ghost_face = true;
  }
  // A true face seen on too few of its columns outside dropouts (lost), or
  // on most but not all (broken); the steeper such face's median slope in
  // the image (rows per column) says whether the steep-face pass searches it.
  bool face_lost = false, face_broken = false;
  double lost_slope = 0.0;
  Eigen::Vector2d face[2][2];
  if (true_faces(gt, face)) {
    std::vector<char> seen(static_cast<std::size_t>(width), 0);
    for (int i = 0; i < d.profile.count; ++i) {
      const int c = static_cast<int>(std::lround(d.profile.column[static_cast<std::size_t>(i)]));
      if (c >= 0 && c < width && gt.row[static_cast<std::size_t>(c)] &&
          std::abs(d.profile.row_px[static_cast<std::size_t>(i)] -
                   *gt.row[static_cast<std::size_t>(c)]) <= kOffTruthPx)
        seen[static_cast<std::size_t>(c)] = 1;
    }
    for (int side = 0; side < 2; ++side) {
      int on = 0, got = 0;
      std::vector<double> slopes;
      for (int c = 0; c < width; ++c) {
        const auto& q = gt.p_S_mm[static_cast<std::size_t>(c)];
        if (!q || !gt.row[static_cast<std::size_t>(c)]) continue;
        if (!gt.dropout.empty() && gt.dropout[static_cast<std::size_t>(c)]) continue;
        if (to_segment(yz(*q), face[side][0], face[side][1]) > kOnFaceMm) continue;
        ++on;
        got += seen[static_cast<std::size_t>(c)];
        if (c > 0 && gt.row[static_cast<std::size_t>(c - 1)])
          slopes.push_back(std::abs(*gt.row[static_cast<std::size_t>(c)] -
                                    *gt.row[static_cast<std::size_t>(c - 1)]));
      }
      const bool lost = on > 0 && got < kSeenFaceFraction * on;
      const bool broken = !lost && on > 0 && got < kHeldFaceFraction * on;
      if (!(lost || broken) || slopes.empty()) continue;
      std::nth_element(slopes.begin(), slopes.begin() + slopes.size() / 2, slopes.end());
      // The lost face first, then the steeper one.
      if ((lost && !face_lost) || (lost == face_lost && slopes[slopes.size() / 2] > lost_slope))
        lost_slope = slopes[slopes.size() / 2];
      face_lost = face_lost || lost;
      face_broken = face_broken || broken;
    }
  }
  const auto cause = [&]() -> std::string {
    if (dropout_on_root) return "dropout on the root";
    if (ghost_face) return "ghost or spatter as a face";
    const char* slope =
        lost_slope > SteepFaceParams{}.max_slope_px ? "steeper than the pass" : "within the pass";
    if (face_lost) return std::string("face lost (") + slope + ")";
    if (face_broken) return std::string("face broken (") + slope + ")";
    return "";
  };
  if (trusted) {
    ++wrong;
    const std::string c = cause();
    return count("wrong (" + (c.empty() ? std::string("other") : c) + ")");
  }
  if (m.status == SeamStatus::kLowQuality && err <= kCensusNearMm) {
    const SeamFeatures& f = d.features;
    const std::pair<double, const char*> q[] = {
        {f.q_fit, "q_fit"},       {f.q_support, "q_support"},   {f.q_geometry, "q_geometry"},
        {f.q_unique, "q_unique"}, {f.q_coverage, "q_coverage"}, {f.q_direction, "q_direction"}};
    const auto* low = &q[0];
    for (const auto& e : q)
      if (e.first < low->first) low = &e;
    std::string name = low->second;
    if (low == &q[2]) {
      if (f.end_cut_by_roi)
        name += " roi";
      else if (f.gap_clutter_points >= 1.0)
        name += " clutter";
      else if (f.root_against_track)
        name += " track";
      else {
        // The lowest of q_geometry's other checks (SeamFeatures::v_groove_geometry).
        const SeamFeatures::VGrooveGeometry& g = f.v_groove_geometry;
        const std::pair<double, const char*> checks[] = {
            {g.hidden_root, " hidden root"}, {g.clutter, " clutter"}, {g.end_depth, " end depth"},
            {g.symmetry, " symmetry"},       {g.top, " top"},         {g.spec, " spec"},
            {g.edge_wall, " edge wall"}};
        const auto* lowest = &checks[0];
        for (const auto& c : checks)
          if (c.first < lowest->first) lowest = &c;
        if (lowest->first < 1.0) name += lowest->second;
      }
    }
    return count("refused near by " + name);
  }
  const std::string c = cause();
  if (!c.empty()) return count(c);
  return count(m.status == SeamStatus::kNoSeam ? "other (no pair)" : "other (refused, far)");
}

// ---- What one hard frame can decide ([vgroove-hard-bound]) ----
// From the truth and the generator's ranges, not from the pipeline
// (vision/doc/census.md, "V-groove: the census"). The
// seam point is the root gap's middle at the root's level (workpiece.hpp);
// the faces' lines meet below it at X, (root gap / 2) / tan(opening / 2)
// deeper. Between the faces' last lit columns the stripe is dark: the root
// gap shows only its lands' side walls (no backing in these scenes), and a
// dropout darkens whole columns (render.cpp: length_px x U(0.5, 1.5), factor
// 0, random_count a frame, anywhere in the ROI). Any root gap g' from the
// widest the visible ends allow (twice the nearer end's distance from the
// axis) down to the narrowest whose faces' hidden ends dropouts can cover
// (one anchored at each end of the dark stretch; it may overlap the gap's
// dark columns) explains the same light once a dropout fits in the stretch.
// Those roots lie on the groove's axis from the ends' level down towards X:
// spread over more than 2 kCensusWrongMm, no answer lies within
// kCensusWrongMm of all of them. Evidence that separates them:
// - the stretch: fewer dark columns than the shortest dropout, or the
//   roots' spread within 2 kCensusWrongMm (the root column lit included);
// - a land wall seen: a column of the stretch whose light lies on a land's
//   side wall (peak over kWallSeenSigmas read-noise sigma), no dropout within
//   kWallHiddenColumns of it: the wall hangs from the root's edge and places
//   it (counted decidable whatever else the frame holds: an upper bound);
// - the count (the preset's random_count dropouts all seen away from the
//   stretch: none is left for it) and the ghost (the mirror column's stripe,
//   drawn without the dropout factor: it shows the faces over a dropout):
//   properties of the test data, not of a sensor, counted apart.
// Assumed: each column's light read exactly, the faces' lines known from
// their lit columns.
struct VGrooveBound {
  enum Class { kStretch, kWall, kCount, kGhost, kNone, kClasses };
  static constexpr const char* kNames[kClasses] = {"stretch", "wall", "count only", "ghost only",
                                                   "none"};
  static constexpr double kWallSeenSigmas = 5.0;
  static constexpr int kWallHiddenColumns = 2;
  int measurable = 0;
  int n[kClasses] = {}, ok[kClasses] = {}, near[kClasses] = {};

  static Class classify(const sim::GroundTruth& gt, const sim::Scenario& sc) {
    const sim::Workpiece& w = sc.workpiece;
    const sim::Artefacts& a = sc.options.artefacts;
    const Transform T_W_S = sc.placement.T_B_W.inverse();
    const double g2 = 0.5 * w.gap_mm, tan_h = std::tan(0.5 * w.opening_angle_rad);
    const double half_width = g2 + w.depth_mm * tan_h;
    const int n_col = static_cast<int>(gt.p_S_mm.size());
    const auto dark_at = [&](int c) {
      return !gt.dropout.empty() && gt.dropout[static_cast<std::size_t>(c)];
    };
    // 0 dark, 1 a face's or a top plate's light, 2 a land wall's, 3 other.
    constexpr double kOnMm = 1e-3;
    const auto kind = [&](int c, Eigen::Vector3d* x_W) {
      const auto uc = static_cast<std::size_t>(c);
      if (dark_at(c) || !gt.p_S_mm[uc]) return 0;
      const Eigen::Vector3d x = T_W_S * *gt.p_S_mm[uc];
      if (x_W) *x_W = x;
      const double ay = std::abs(x.y());
      if (ay >= half_width - kOnMm && std::abs(x.z()) < kOnMm) return 1;
      if (ay >= g2 - kOnMm && std::abs(x.z() - (w.depth_mm - (ay - g2) / tan_h)) < kOnMm) return 1;
      if (std::abs(ay - g2) < kOnMm && x.z() > w.depth_mm + kOnMm) return 2;
      return 3;
    };
    const int cs = static_cast<int>(std::lround(gt.seam.column));
    if (cs < 0 || cs >= n_col) return kNone;
    if (kind(cs, nullptr) == 1) return kStretch;  // the root's column lit
    Eigen::Vector3d xa, xb;
    int cl = cs, cr = cs;
    while (cl >= 0 && kind(cl, &xa) != 1) --cl;
    while (cr < n_col && kind(cr, &xb) != 1) ++cr;
    if (cl < 0 || cr >= n_col) return kNone;
    const double ya = std::abs(xa.y()), yb = std::abs(xb.y());
    // Both ends on a face, one each side of the axis: else a face's line is
    // not seen at all.
    if (xa.y() * xb.y() >= 0.0 || ya >= half_width - kOnMm || yb >= half_width - kOnMm)
      return kNone;
    const int dark = cr - cl - 1;
    const bool random = a.dropouts.enabled && a.dropouts.random_count > 0;
    const int shortest = static_cast<int>(std::floor(0.5 * a.dropouts.length_px));
    const int longest = static_cast<int>(std::floor(1.5 * a.dropouts.length_px)) + 1;
    const double pitch = std::abs(xb.y() - xa.y()) / (cr - cl);
    const double g_max = 2.0 * std::min(ya, yb);
    // A face's hidden end longer than a dropout cannot be a dropout's.
    const double g_min = std::max(0.0, 2.0 * (std::max(ya, yb) - longest * pitch));
    const double spread = std::max(0.0, g_max - g_min) / (2.0 * tan_h);
    if (!random || dark < shortest || spread <= 2.0 * kCensusWrongMm) return kStretch;
    for (int c = cl + 1; c < cr; ++c) {
      if (kind(c, nullptr) != 2 ||
          gt.peak_fs[static_cast<std::size_t>(c)] < kWallSeenSigmas * a.read_noise.sigma_fs)
        continue;
      bool hidden = false;
      for (int k = std::max(0, c - kWallHiddenColumns);
           k <= std::min(n_col - 1, c + kWallHiddenColumns); ++k)
        hidden = hidden || dark_at(k);
      if (!hidden) return kWall;
    }
    int runs_away = 0;
    for (int c = 0; c < n_col; ++c) {
      if (!dark_at(c) || (c > 0 && dark_at(c - 1))) continue;
      int e = c;
      while (e + 1 < n_col && dark_at(e + 1)) ++e;
      if (e < cl || c > cr) ++runs_away;
    }
    if (runs_away >= a.dropouts.random_count) return kCount;
    const double reach = 1.2 * a.ghost.offset_px + 3.0 * a.ghost.sigma_scale * 2.0;
    const double row_max =
        std::max(*gt.row[static_cast<std::size_t>(cl)], *gt.row[static_cast<std::size_t>(cr)]);
    const bool in_span = std::abs(cl - gt.seam.column) <= a.ghost.half_span_px &&
                         std::abs(cr - gt.seam.column) <= a.ghost.half_span_px;
    if (a.ghost.enabled && in_span && row_max + reach <= gt.roi.y + gt.roi.height - 0.5)
      return kGhost;
    return kNone;
  }

  // One frame with its census class (VGrooveCensus::add; "" not measurable).
  // SEAMTRACK_VISION_BOUND=1: each measurable frame's bound class.
  void add(const sim::GroundTruth& gt, const sim::Scenario& sc, const std::string& census_class,
           const std::string& frame = "") {
    if (census_class.empty()) return;
    ++measurable;
    const Class k = classify(gt, sc);
    ++n[k];
    if (census_class == "ok") ++ok[k];
    if (census_class.rfind("refused near", 0) == 0) ++near[k];
    if (std::getenv("SEAMTRACK_VISION_BOUND"))
      std::printf("[vgroove-bound-frame] %s: %s, %s\n", frame.c_str(), kNames[k],
                  census_class.c_str());
  }
  double fraction(int through) const {
    int d = 0;
    for (int k = 0; k <= through; ++k) d += n[k];
    return measurable ? 100.0 * d / measurable : 0.0;
  }
  void print(const char* name) const {
    std::printf("[vgroove-hard-bound] %s: of %d measurable, decided by", name, measurable);
    for (int k = 0; k < kClasses; ++k)
      std::printf("%s %s %d (ok %d, refused near %d)", k ? "," : "", kNames[k], n[k], ok[k],
                  near[k]);
    int all_ok = 0;
    for (int k = 0; k < kClasses; ++k) all_ok += ok[k];
    std::printf(
        " | bound (stretch, wall) %.1f %%, with the count %.1f %%, with the ghost too %.1f %%; "
        "ok %.1f %%\n",
        fraction(kWall), fraction(kCount), fraction(kGhost),
        measurable ? 100.0 * all_ok / measurable : 0.0);
  }
};

}  // namespace seamtrack::vision::test
