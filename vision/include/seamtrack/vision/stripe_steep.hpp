// Steep-face recovery: a separate pass over a finished StripeColumns and its
// ROI image that fills the columns the stripe extractor left empty where a
// face steep in the image (2-5 rows per column, a V-groove face or a gap
// wall) spreads its light over a FWHM of many rows at a low peak.
//
// Method (vision/doc/stripe.md, "Steep-face pass"):
//  1. a quick check: runs of empty columns (valid 0, not cut) with a found
//     line piece of at least `min_piece_columns` columns on both sides; a
//     frame without such a run costs one pass over `valid`;
//  2. from the end of each neighbouring piece, the slope (rows per column,
//     min_slope_px .. max_slope_px, either sign, and max_offset_px /
//     search_columns beyond: the piece's end column, a corner, can hold a
//     centroid that far off the face) whose straight path into the
//     run collects the most light over its first `search_columns` columns
//     (a face is a straight line in the image over these few columns);
//  3. along that path, column by column, the ridge near the predicted row:
//     its peak above the local background (at least min_peak of full scale),
//     its FWHM (min_fwhm_px .. max_fwhm_px: a spread line, not a plate's
//     narrow line; across dark speckle grains of up to `bridge_rows`) and
//     the centroid of its light in a window of its FWHM (within
//     `max_offset_px` rows of the path or `max_offset_fwhm` of its FWHM,
//     else the face ends there);
//     the path follows the centroids at the slope they show;
//  4. a run of at least `min_run_columns` accepted columns is written: row,
//     peak above the background and FWHM (wide and dim: seam_features'
//     quality sees it as a spread line), valid 1;
//  5. a piece's end column beside a recovered face, much dimmer than the
//     piece, holds the two lines' light: its row is retaken on the face;
//  6. through_other_lines: where the next line after a piece's end starts
//     farther off than a searched face moves, the face is followed from the
//     end through that line's columns too, and takes those where the line
//     lies off its ridge (never with a clipped ridge).
// No allocation, no exceptions, no threads or clocks.
#pragma once

#include <opencv2/core/mat.hpp>
#include <string>

#include "seamtrack/core/seam.hpp"
#include "seamtrack/vision/stripe.hpp"

namespace seamtrack::vision {

struct SteepFaceParams {
  // enabled: the pipeline runs the pass on V-groove joints (all_joints:
  // on every joint). On by default: on the V-groove sets it recovers the
  // steep faces (noisy and clean frames ok) without a new wrong answer; the
  // noisy sets' depth RMS out of sample rises on two of three
  // (vision/doc/stripe.md, "Steep-face pass"). On butt, lap and fillet joints it finds gap walls
  // and edges the seam search does not need and moved a few frames of
  // their sets for the worse: all_joints is false.
  bool enabled = true;
  bool all_joints = false;
  bool applies_to(JointType joint) const {
    return enabled && (all_joints || joint == JointType::kVGroove);
  }
  int min_piece_columns = 3;    // a neighbouring piece at least this long
  int max_gap_columns = 120;    // longer runs of empty columns are left alone
  double min_slope_px = 1.5;    // rows per column: flatter lines the extractor finds
  double max_slope_px = 10.0;   // vision/doc/stripe.md, "Steep-face pass"
  double slope_step_px = 0.25;  // the slope search's step
  int search_columns = 4;       // columns the slope search integrates
  int search_half_px = 20;      // rows each side of the path examined per column
  // ... or this many rows per row-per-column of the path's slope where that
  // is more (up to 40; max_fwhm_px grows with it, in proportion): the
  // widest stripe (sigma 2 px) at s rows per column has an FWHM of about
  // 5.7 s rows, under 1.5 * 4 s. 0: search_half_px alone (vision/doc/
  // stripe.md, "Steep-face pass"; the segmenter's V-groove jump limits,
  // PipelineConfig::steep_face_jumps).
  double half_px_per_slope = 4.0;
  double min_peak = 0.05;    // the ridge's peak above the background, of full scale
  double min_fwhm_px = 4.0;  // a spread line's FWHM, rows
  double max_fwhm_px = 30.0;
  double max_offset_px = 2.0;  // the centroid's distance from the path, rows
  // ... or this fraction of the ridge's FWHM where that is more: speckle
  // moves a wide ridge's centroid further (noisy V-groove frames: 95 % of
  // the centroids within 1.2 rows of the true row at an FWHM of 4-8 rows,
  // 2.4 at 12-16, 3.0-4.5 at 16-30). 0: max_offset_px alone.
  double max_offset_fwhm = 0.25;
  // A ridge's extent goes on across up to this many 3-row sums below half
  // its peak where the light comes back above half beyond them: a dark
  // speckle grain inside a wide ridge (a grain of 2 dark rows takes 2 sums
  // below half). 0: the extent ends at the first.
  int bridge_rows = 2;
  int min_run_columns = 3;  // shorter recovered runs are dropped
  // A piece's end column beside a recovered face whose peak is below this
  // fraction of the piece's (its 3 columns before) holds the other line's
  // dim tail: its row is retaken on the face's ridge. 0: kept.
  double retake_dim_ratio = 0.5;
  // A face's columns held by another light: where the next line after a
  // piece lies farther from the piece's end than a face the search follows
  // steps (more than max_slope_px + max_offset_px rows per column), that
  // line does not continue the piece (a section is continuous at a corner;
  // on hard V-groove frames it is the other face's ghost, lying across the
  // dim steep face's columns the extractor found no candidate in). The face
  // is followed from the piece's end through that line's columns as through
  // empty ones, and takes each column where the line lies off its ridge
  // (vision/doc/stripe.md, "Steep-face pass"). false: such columns are left
  // alone.
  bool through_other_lines = true;

  // Empty string when valid, else the reason (names the field).
  std::string validate() const;
};

// Fills empty columns of `cols` (the result of StripeExtractor::extract on
// `roi_image`) that lie on a steep face; returns the number of columns
// filled and updates cols.valid_count. Full scale is 255 for 8-bit images,
// `full_scale_16` (StripeParams::full_scale_16) for 16-bit ones. An image
// whose size or type does not match cols.roi is left alone (returns 0).
int recover_steep_faces(const SteepFaceParams& params, const cv::Mat& roi_image,
                        double full_scale_16, StripeColumns& cols);

}  // namespace seamtrack::vision
