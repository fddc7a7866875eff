// Seam features per joint type (docs/conventions.md, "The seam point and its angle") from a
// segmented profile: the seam point p_S, alpha, gap, mismatch, width, a quality figure and a
// status; also the full-frame sub-pixel column of the seam point (the firmware turns it into the
// seam's sample time).
//
//  butt      two parallel plate lines; the seam is the joint between them with
//            the largest gap or step: midpoint of the two plate edges; gap =
//            edge distance along the plates, mismatch = z(+y plate) -
//            z(-y plate) at the seam; alpha from the mean plate direction.
//  lap       two parallel plate lines with a step; the inner corner where the
//            upper plate's edge (nearer the sensor) meets the lower plate
//            (edge projected along the plate normal onto the lower line);
//            mismatch = step height (positive).
//  fillet    two face lines meeting at a concave corner: their intersection;
//            alpha from the bisector of the face normals.
//  v_groove  a descending and an ascending face: their intersection (the
//            root), or the middle of the root gap where the faces stop short
//            of each other; gap = root gap, width = distance between the face
//            / top-plate intersections.
//
// quality (0..1) = q_fit * q_support * q_geometry * q_unique * q_coverage
//                  * q_direction:
//   q_fit      1 / (1 + (misfit / noise_ref)^2), misfit the worse feature
//              line's RMS residual beyond fit_scatter_factor times its
//              point-to-point scatter (speckle-level noise is not misfit);
//   q_support  (fraction of the columns within `support_columns` of the seam
//              that hold an inlier point, the expected gap excluded)^2;
//   q_geometry how well the lines match the joint's template (parallel
//              plates, face angles) times the joint checks: gap within
//              max_gap_mm (butt, v_groove), lap edge not beside missing
//              columns, butt gap and v_groove root free of points no gap can
//              show (counted continuously, see max_gap_clutter_points), no
//              room for a dropout in a butt seam's dark stretch where the
//              frame shows dropouts elsewhere, a fillet's corner seen;
//   q_unique   how clearly the chosen joint beats the runner-up candidate
//              (butt: any second candidate gap lowers it, squared, one gap
//              per joint; holes without a step do not compete with a
//              junction that shows one);
//   q_coverage how much of the profile the joint's lines explain (fraction
//              of points within 3 noise_ref of a feature line, mapped
//              linearly from min_coverage (0) to full_coverage (1));
//   q_direction how well the feature lines' directions fix alpha.
// Feature lines are fitted through the collinear pieces of their face or
// plate (a dropout or reflection cuts them); a symmetric V-groove's alpha
// also uses its top plates (each the longest plate line beyond its face,
// combined by their direction uncertainties). vision/README.md gives the measured basis.
// Below `quality_threshold` (default 0.5) the status is low_quality and the
// result must not be trusted.
// An optional SeamWindow (y_S, mm; the tracking prior) limits the candidates
// to those whose seam point lies inside it; competitors outside it do not
// lower q_unique. Without a window nothing changes.
//
// No allocation, no exceptions, no threads or clocks; thread safe (pure).
#pragma once

#include <cmath>
#include <limits>
#include <string>

#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/vision/profile.hpp"

namespace seamtrack::vision {

struct SeamParams {
  JointType joint = JointType::kButt;
  double min_length_mm = 0.25;       // feature lines shorter than this are ignored
  double parallel_tol_deg = 10.0;    // butt / lap plates may differ this much in angle
  double min_face_angle_deg = 15.0;  // fillet / v_groove faces differ at least this much
  double min_step_mm = 0.03;         // butt / lap: smallest gap or step that counts as a joint
  double root_gap_min_mm = 0.03;     // v_groove: face ends farther apart than this are a root gap
  double max_corner_reach_mm =
      1.5;                      // fillet / v_groove: corner at most this far beyond the face ends
  double noise_ref_mm = 0.015;  // q_fit = 0.5 at this misfit (RMS residual beyond the scatter)
  // q_fit: a line's RMS residual up to this many times its point-to-point
  // scatter is noise (speckle), not misfit; 0 counts the whole RMS.
  double fit_scatter_factor = 2.0;
  int support_columns = 40;           // q_support window, columns each side of the seam
  double end_depth_tol_mm = 0.1;      // v_groove: root-gap face ends this close in depth agree
  double max_end_asymmetry_mm = 1.0;  // ...beyond the tolerance by this much: q_geometry 0
  double min_coverage = 0.6;          // q_coverage 0 at or below this fraction of explained points
  double full_coverage = 0.85;        // q_coverage 1 at or above
  double quality_threshold = 0.5;     // below: status low_quality
  // lap: the laser fan's origin in the laser plane (y_S, z_S), mm; tells a
  // lit step face (the lower plate visible up to the inner corner) from one
  // in the laser's shadow. The simulated sensor's fan starts 100 mm before S.
  Eigen::Vector2d laser_origin_yz_mm{0.0, -100.0};
  // butt: the camera's projection centre in the laser plane (y_S, z_S), mm:
  // with the laser's origin it tells where the nearer plate's edge hides
  // the lower plate (a hidden lower edge). The pipeline sets it from the
  // sensor model's T_S_K; the default is the simulated sensor's.
  Eigen::Vector2d camera_yz_mm{0.0, -76.60444431189781};
  // lap: a line between two parallel plates, steeper than them and at most
  // this long, is the step face (lit and seen); the plates pair across it.
  double max_face_mm = 3.0;
  // butt gap / v_groove root gap: the widest the joint may have (its
  // specification, which the integrator sets for the part). A wider
  // measured gap is a dropout beside the gap, not the gap: q_geometry 0.
  double max_gap_mm = 1.0;
  // lap: columns missing between the upper plate's edge and where the lower
  // plate's light begins (the inner corner, or the shadow's end): q_geometry
  // 1 up to half this, 0 at this (a dropout at the edge hides where it is).
  double max_edge_missing_columns = 3.0;
  // butt, v_groove: profile points between the two lines' ends that no gap
  // can show (butt: in front of the plates, behind a plate's surface where
  // its material is, at the plates' level inside the gap; v_groove: in front
  // of both faces, behind a face beyond the gap, deep inside the root gap
  // away from its walls): a reflection in a dropout. Each point counts 0..1
  // by how far inside such a region it lies; q_geometry falls linearly to 0
  // at this many + 1.
  int max_gap_clutter_points = 2;
  // Pieces of one straight face or plate cut apart (dropout, ghost,
  // spatter) and nearly parallel within this: the feature line is fitted
  // through all of them (direction, corner); 0 disables.
  double collinear_tol_deg = 3.0;
  // q_direction = 1 / (1 + (sigma_alpha / this)^4), sigma_alpha the
  // uncertainty of alpha from the feature lines' lengths, points and RMS.
  double alpha_noise_ref_deg = 0.5;
  // v_groove: the groove is symmetric about its top plates' normal (a
  // standard V preparation): alpha combines the faces' bisector with the
  // plates' normal by their uncertainties where the two agree within 3
  // sigma. false: the faces' bisector alone.
  bool v_groove_symmetric = true;
  std::string validate() const;  // empty when valid, else the reason
};

// What the measurement was made from (for overlays, tests and diagnosis).
struct SeamFeatures {
  int seg[4] = {-1, -1, -1, -1};  // indices in the SegmentList: the feature lines used
  int seg_count = 0;
  Eigen::Vector2d point_yz = Eigen::Vector2d::Zero();  // seam point (y_S, z_S)
  Eigen::Vector2d edge_a = Eigen::Vector2d::Zero();    // edges / face ends that define it
  Eigen::Vector2d edge_b = Eigen::Vector2d::Zero();
  double q_fit = 0.0, q_support = 0.0, q_geometry = 0.0, q_unique = 0.0, q_coverage = 0.0;
  double q_direction = 0.0;
  // v_groove: profile points between the faces' root ends that continue a
  // reflection's line (Profile::reflection) with no unmarked point as
  // bright within max_gap_mm of them: any refuses the seam (quality 0).
  int reflection_points = 0;
  // v_groove: a land wall seen at one root edge and the other face's end
  // at that depth: both edges seen, the light between them no clutter
  // (vision/doc/seam-features.md, the joint checks).
  bool v_groove_edges_seen = false;
  // butt: profile points the pipeline removed before the segmenter, runs
  // that continue a reflection's geometric twin (mark_twin_runs;
  // PipelineConfig::drop_twin_runs). Set by Pipeline::process only.
  int twin_points = 0;
  double alpha_sigma_deg = 0.0;       // uncertainty of alpha from the feature lines' directions
  double coverage = 0.0;              // fraction of the profile's points on a feature line
  double rms_mm = 0.0;                // worst RMS residual of the two main feature lines
  double scatter_mm = 0.0;            // their worst point-to-point scatter
  double edge_missing_columns = 0.0;  // lap: columns missing between the edge and the lower plate
  // butt, v_groove: points between the two lines' ends that no gap can show,
  // each weighted 0..1 by how far inside an impossible region it lies.
  double gap_clutter_points = 0.0;
  double misfit_mm = 0.0;        // RMS residual beyond fit_scatter_factor * scatter (q_fit's input)
  double runner_up_ratio = 0.0;  // the runner-up candidate's score / the chosen one's (q_unique)
  // butt: the largest step inside a plate's line that the segmentation
  // did not cut, beyond its noise (a runner-up of the chosen junction); 0: none.
  double inner_step_mm = 0.0;
  // butt: the widest hole without a step on the plates (a dropout) when
  // the seam shows one; the seam's dark stretch may then hold a dropout
  // too (q_geometry). 0: none.
  double dropout_evidence_mm = 0.0;
  // butt: the seam's stretch is a hole without a step or a wall under a
  // tilt that would light and show its wall, and its columns are dark: a
  // dropout darkened it (the dropout-room gate weighs the stretch).
  bool unlit_hole = false;
  // butt: the dark stretch between the plates was wider than the track's
  // gap, and the track's prior told which edge is the gap's (SeamWindow).
  bool gap_from_track = false;
  // butt: the track's prior confirms the seam: the dark stretch as wide as
  // the track's gap and its midpoint within kPriorSigmas of the prediction.
  bool prior_confirms = false;
  // butt: a lit gap wall between the plates gave a plate's edge (where the
  // wall's line meets the plate's).
  bool gap_wall = false;
  // butt: no wall piece, but a lit wall followed in the image from one
  // plate's end gave wall_ray_edge_mm (vision/doc/seam-features.md, butt).
  bool gap_wall_image = false;
  // butt: the wall piece's course read again in the image (its trace left
  // room for a dropout) gave wall_ray_edge_mm (vision/doc/seam-features.md).
  bool gap_wall_reread = false;
  // butt, a lit gap wall on one plate: how far (mm, along the plates) the
  // other plate's edge lies from where the rays past it reach the wall's
  // deepest seen point (the wall is lit and seen down to there). Small:
  // that edge is the gap's, no dropout beside it; NaN: no wall.
  double wall_ray_edge_mm = std::numeric_limits<double>::quiet_NaN();
  // butt: the gap is taken as 0 (a pure step: the nearer plate's edge
  // hides the lower plate's edge from the laser or the camera, or the two
  // plates' ends cannot be told apart) and may be up to this (mm; 0: both
  // edges seen), the seam point off by half of it.
  double hidden_gap_mm = 0.0;
  // v_groove: the root's height above the faces' intersection, along the
  // groove's normal (mm; 0 without a root gap), from this frame's face ends
  // alone. A tracker averages it over frames
  // (SeamWindow::expected_root_height_mm).
  double root_height_mm = 0.0;
  // v_groove: the track's root height was combined with this frame's; or
  // the two disagreed (q_geometry 0: low_quality).
  bool root_from_track = false;
  bool root_against_track = false;
  // butt, lap, v_groove: a line that defines the seam ends where the ROI's
  // first or last rows cut the stripe (Profile::roi_cut), so its end is the
  // ROI's edge, not the workpiece's: q_geometry 0 (low_quality).
  bool end_cut_by_roi = false;
  // butt: q_geometry's factors, each 0..1 (q_geometry is their product, 0
  // where end_cut_by_roi): what each check gave this frame (the census's
  // ledger of what each gate refuses, tests/vision/butt_census.hpp).
  struct ButtGeometry {
    double parallel = 1.0;      // the plates' angle within parallel_tol_deg
    double end_doubt = 1.0;     // a plate end off its line, a split in doubt (contiguous; 0:
                                // gap 0 and no step beyond the lines' RMS, no_joint_seen)
    double track = 1.0;         // the track's prior: kPriorQuality (gap_from_track), 0 (no side)
    double spec = 1.0;          // 0: the gap wider than max_gap_mm
    double dropout_room = 1.0;  // room for a dropout in the dark stretch (dropout_evidence_mm)
    double hidden = 1.0;        // a hidden lower edge (hidden_gap_mm)
    double clutter = 1.0;       // gap_clutter_points
  } butt_geometry;
  // v_groove: q_geometry's factors, each 0..1 (q_geometry is their product,
  // 0 where end_cut_by_roi): what each check gave this frame (the census
  // names the lowest, tests/vision/vgroove_census.hpp).
  struct VGrooveGeometry {
    double symmetry = 1.0;     // the faces' tilts about their bisector (template)
    double end_depth = 1.0;    // the face ends' height difference beyond end_depth_tol_mm
    double spec = 1.0;         // 0: the root gap wider than max_gap_mm, or root_against_track
    double clutter = 1.0;      // gap_clutter_points
    double hidden_root = 1.0;  // a root the frame may hide (v_groove_hidden_root_factor, smear)
    double top = 1.0;          // a face line past its top plate's light
    double edge_wall = 1.0;    // 0: a land wall beyond a root edge or under a closed root
  } v_groove_geometry;
};

// An optional search window across the profile, in y_S (mm): while
// tracking, the seam is looked for only near where it was (the last ok
// frames, or the taught path). A candidate joint whose seam point (as the
// candidate search estimates it: butt the plate edges' midpoint, lap the
// upper plate's edge, fillet / v_groove the face lines' intersection) lies
// farther than half_width_mm from center_y_mm is not considered, neither as
// the seam nor as a competitor for q_unique; with no candidate inside the
// status is no_seam. Validate with valid() (no allocation) or validate()
// (the reason) before use.
//
// A tracker may also give its prior (butt joints use it): the gap the last
// ok frames measured and how well it predicts the seam's y_S (center_y_mm
// +- center_sigma_mm, 1 sigma). A dark stretch between the plates wider than
// that gap (beyond kPriorGapTolMm and a tenth of it) is the gap beside a
// dropout: if exactly one of its two ends, taken as a gap edge, puts the
// seam within kPriorSigmas sigma of the prediction, the seam is that edge
// plus half the track's gap, reported with that gap and q_geometry times
// kPriorQuality (SeamFeatures::gap_from_track). If the whole stretch's
// midpoint, or both ends, or neither fit the prediction, it cannot tell
// which side the dropout is on: q_geometry 0 (low_quality). A real change of
// the gap is measured again once the track ages out (the caller drops the
// prior after frames that are not ok).
//
// V-groove joints use a second prior: the root's height above the faces'
// intersection (SeamFeatures::root_height_mm), averaged by the track. The
// faces' lines are fitted to many points and move with the seam; the root's
// height is read from the two end columns alone, each known to a fraction
// of a column under speckle (about 10 um of depth per frame), but a root gap
// changes slowly along a seam and the height does not change with the angle
// at which the laser line crosses it. The track gives its mean height
// (expected_root_height_mm, sigma root_height_sigma_mm) and how far single
// frames scatter about it (frame_root_sigma_mm: its own measure of this
// frame's error; the end columns' light scatter understates it 3-5 times).
// Where the frame's height and the track's agree within kPriorSigmas of
// their combined sigma, the root lies at their mean weighted by inverse
// variance (SeamFeatures::root_from_track); where not (a face end read
// into the gap or short of it, or the gap changed: one frame cannot tell),
// the frame is low_quality (SeamFeatures::root_against_track); a real
// change is for the caller to measure anew (the daemon's track does after 3
// such frames in a row, firmware/README.md).
struct SeamWindow {
  static constexpr double kPriorGapTolMm = 0.075;
  static constexpr double kPriorSigmas = 3.0;
  static constexpr double kPriorQuality = 0.75;
  // butt, where the prior confirms the seam (SeamFeatures::prior_confirms):
  // q_support = fraction^kPriorSupportPower (alone: squared), and, for a
  // junction that shows a step or a lit wall, q_unique unsquared
  // (kPriorUniquePower). Censuses of TrackingHard seeds 20-27 (the truth's
  // prior and the daemon's track): power 1 for the support would add 96 right
  // answers of 800 confirmed frames, 0.5 adds 115, ignoring it 122, none of
  // them more than 0.1 mm off (12-14 of them 25-100 um); 0.5 keeps a frame
  // that lost three quarters of the columns beside the seam refused. The
  // unique's square (two holes, one a dropout: a coin flip) does not apply
  // where holes do not compete (a stepped junction): +6 more.
  static constexpr double kPriorSupportPower = 0.5;
  static constexpr double kPriorUniquePower = 1.0;
  double center_y_mm = 0.0;       // y_S of the window's centre
  double half_width_mm = 1.0;     // the window spans center +- this along y_S
  double expected_gap_mm = -1.0;  // the track's gap (mm); negative: no prior
  double center_sigma_mm = 0.0;   // the prediction's 1 sigma (mm); 0: no prior
  // v_groove: the track's root height (mm; negative: none), its 1 sigma and
  // a single frame's 1 sigma (mm; 0: none).
  double expected_root_height_mm = -1.0;
  double root_height_sigma_mm = 0.0;
  double frame_root_sigma_mm = 0.0;
  bool has_prior() const { return expected_gap_mm >= 0.0 && center_sigma_mm > 0.0; }
  bool has_root_prior() const {
    return expected_root_height_mm >= 0.0 && root_height_sigma_mm > 0.0 &&
           frame_root_sigma_mm > 0.0;
  }
  bool valid() const {
    return std::isfinite(center_y_mm) && std::isfinite(half_width_mm) && half_width_mm > 0.0 &&
           std::isfinite(expected_gap_mm) && std::isfinite(center_sigma_mm) &&
           center_sigma_mm >= 0.0 && std::isfinite(expected_root_height_mm) &&
           std::isfinite(root_height_sigma_mm) && root_height_sigma_mm >= 0.0 &&
           std::isfinite(frame_root_sigma_mm) && frame_root_sigma_mm >= 0.0;
  }
  bool contains(double y_mm) const { return std::abs(y_mm - center_y_mm) <= half_width_mm; }
  std::string validate() const;  // empty when valid, else the reason
};

// Full-frame column at which the profile passes y_S = y_mm (linear
// interpolation between the neighbouring profile points, clamped at the ends).
double column_at_y(const Profile& profile, double y_mm);

SeamMeasurement measure_seam(const Profile& profile, const SegmentList& segments,
                             const LaserPlane& plane, const SeamParams& params,
                             SeamFeatures* features = nullptr, const SeamWindow* window = nullptr);

}  // namespace seamtrack::vision
