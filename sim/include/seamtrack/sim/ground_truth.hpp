// Exact ground truth of one rendered stripe image, and its JSON file form
// (NNN.json beside NNN.png in testdata/images/<joint>_<set>/).
//
// Everything is exact by construction (root finding on the true geometry to
// 1e-9 px), not measured from the image. Pixel coordinates are FULL-FRAME
// (docs/conventions.md, "Files"): column 0..width-1, row 0..height-1, pixel centres at
// integer coordinates (OpenCV convention), whatever the ROI. Units mm, rad,
// ns; points in S.
//
// Per full-frame column c: `row[c]` is the sub-pixel row of the stripe centre
// line (the row where the pixel ray of (c, row) meets the surface exactly on
// the laser plane), empty where the column shows no stripe: outside the ROI,
// off the workpiece, in shadow or occluded from the camera. Where a column
// shows more than one lit surface point, row[] holds the brightest and
// `extra_hits` lists the others. `peak_fs[c]` is the noise-free peak of the
// stripe in that column (0 in a dropout); `dropout[c]` marks dropout columns.
// A pixel integrates its whole width: where a face's lit and seen part ends
// inside column c (a plate edge, a shadow's end), the column shows the
// stripe of the part it covers, dimmed by `coverage[c]` (the covered
// fraction of the column's width, 0..1; 1 inside a face), and row[c] is that
// part's centre row (where two faces meet inside the column: the mean of
// both parts' rows weighted by their light), so (c, row[c]) lies on the surface only where
// coverage[c] is 1.
//
// The JSON file (keys; null for a missing value):
//   {"format": "seamtrack.ground_truth/1", "image": {width, height},
//    "roi": {x, y, width, height}, "bit_depth", "joint",
//    "seam": {"visible", "p_S_mm", "alpha_rad", "gap_mm", "mismatch_mm",
//             "mismatch_z_S_mm", "width_mm", "column", "row",
//             "t_offset_ns", "T_B_S"},
//    "expect": {"flag", "reason"},
//    "columns": {"row": [...], "p_S_mm": [[x,y,z]|null, ...], "peak_fs": [...],
//                "dropout": [...], "coverage": [...] (optional: 1),
//                "t_offset_ns": [...]|null,
//                "T_B_S": [{t_mm, q_wxyz}, ...]|null},
//    "extra_hits": [{"column", "row", "p_S_mm"}],
//    "profile_S_mm": [[[x,y,z], ...], ...],
//    "scenario": {...}}
// Plain value; not thread safe to modify from several threads.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/core/transform.hpp"

namespace seamtrack::sim {

struct ExtraHit {
  int column = 0;
  double row = 0.0;
  Eigen::Vector3d p_S = Eigen::Vector3d::Zero();
};

struct SeamTruth {
  bool visible = false;  // the seam point is in the image (ROI) and seen
  Eigen::Vector3d p_S_mm = Eigen::Vector3d::Zero();
  double alpha_rad = 0.0;
  double gap_mm = 0.0;
  double mismatch_mm =
      0.0;  // step along the seam normal (docs/conventions.md, "The seam point and its angle")
  double mismatch_z_S_mm = 0.0;  // z_S(+y edge) - z_S(-y edge): the literal step in S
  double width_mm = 0.0;         // v_groove
  double column = 0.0;           // full-frame sub-pixel column of p_S
  double row = 0.0;              // full-frame sub-pixel row of p_S
  // Moving sensor only: sample-time offset from t_start of the seam column
  // (docs/conventions.md, "Time") and the sensor pose then.
  std::optional<double> t_offset_ns;
  std::optional<Transform> T_B_S;
};

struct GroundTruth {
  ImageSize image;
  Roi roi;
  int bit_depth = 8;
  JointType joint = JointType::kButt;
  SeamTruth seam;
  // Whether a careful pipeline should refuse to report a seam for this image
  // (e.g. a dropout right at the seam, seam outside the ROI) and why.
  bool expect_flag = false;
  std::string expect_reason;

  // Per full-frame column (size image.width).
  std::vector<std::optional<double>> row;
  std::vector<std::optional<Eigen::Vector3d>> p_S_mm;
  std::vector<double> peak_fs;
  std::vector<bool> dropout;
  std::vector<double> coverage;  // 0..1, see above
  std::vector<ExtraHit> extra_hits;
  // Moving sensor only (empty otherwise): per full-frame column the sample
  // time offset from t_start (ns, extrapolated outside the ROI) and T_B_S.
  std::vector<double> t_offset_ns;
  std::vector<Transform> T_B_S;

  // The true section of the workpiece by the laser plane (every face chain,
  // lit or not), in S, at the static pose or the seam column's pose.
  std::vector<std::vector<Eigen::Vector3d>> profile_S_mm;

  // Free-form JSON text of the scenario that produced it (may be empty).
  std::string scenario_json;
};

// Writes / reads the JSON form above. save throws std::runtime_error if the
// file cannot be written; load throws std::runtime_error naming the file and
// the key on a malformed file.
void save_ground_truth_json(const GroundTruth& gt, const std::filesystem::path& file);
GroundTruth load_ground_truth_json(const std::filesystem::path& file);
std::string ground_truth_to_json(const GroundTruth& gt);
GroundTruth ground_truth_from_json(const std::string& text, const std::string& source);

}  // namespace seamtrack::sim
