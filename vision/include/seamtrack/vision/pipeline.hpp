// The vision pipeline of one sensor: stripe extraction -> triangulation ->
// segmentation -> seam features, one frame at a time.
//
// Configure once (sensor model, largest ROI, method, joint type, thresholds):
// the constructor validates everything, allocates every buffer and builds the
// triangulation tables, and throws std::invalid_argument with the reason if
// the configuration is bad. Building the table is the slow part (133,120
// exact triangulations for 512 x 256): pipelines of one sensor may share one
// table, built once (the second constructor; the table is const). process() then runs a frame with
// no heap allocation, no exceptions, no threads and no clocks (tests/vision proves the
// no-allocation promise with a replaced global operator new).
//
// process() takes the ROI image (CV_8UC1 or CV_16UC1, exactly roi.width x
// roi.height) and the ROI it was read with (full-frame pixel coordinates,
// inside the configured largest ROI). It returns a SeamMeasurement whose
// `column` is the FULL-FRAME sub-pixel column of the seam point and whose
// status is ok / no_line / no_seam / low_quality, or error for bad input
// (with the reason in PipelineDetail::error when a detail is given).
// An optional SeamWindow (y_S, mm; caller-owned, read during the call only)
// restricts the seam search to candidates near where the seam is expected
// (seam_features.hpp); a non-finite window or one whose half width is not
// positive gives status error (FrameError::kBadWindow). Without a window
// the result is exactly the windowless search's.
//
// Thread safety: one Pipeline per thread (it owns scratch space); the
// caller-owned PipelineDetail must not be shared while process() runs. A
// shared TriangulationTable is only read (lookup() is const), so pipelines
// in different threads may share it.
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/vision/profile.hpp"
#include "seamtrack/vision/seam_features.hpp"
#include "seamtrack/vision/stripe.hpp"
#include "seamtrack/vision/stripe_steep.hpp"
#include "seamtrack/vision/triangulation.hpp"

namespace seamtrack::vision {

struct PipelineConfig {
  SensorModel sensor;
  Roi largest_roi{0, 0, 0, 0};  // full-frame; width 0 means the whole sensor image
  StripeParams stripe;
  SteepFaceParams steep;  // steep-face recovery after the extractor (stripe_steep.hpp)
  SegmentParams segments;
  // V-groove joints with the steep-face pass on: the segmenter's
  // max_jump_mm is raised to the largest step between consecutive columns
  // of a face at the pass's steepest slope (steep.max_slope_px plus
  // steep.max_offset_px rows, the centroid's tolerance) over the largest
  // ROI; config().segments holds the limit used. false: segments.max_jump_mm
  // as given.
  bool steep_face_jumps = true;
  // V-groove joints: runs of light in a dark stretch that continue a
  // reflection's second line beside the stripe are marked in the profile
  // (mark_reflection_runs); SeamFeatures::reflection_points says when one
  // refuses the seam. false: nothing is marked.
  bool mark_reflections = true;
  // Butt joints: runs of light in a dark stretch that continue a
  // reflection's geometric twin beside the stripe (mark_twin_runs: a
  // straight copy of the stripe, whatever its brightness) are not the
  // workpiece's section and are removed from the profile before the
  // segmenter; SeamFeatures::twin_points counts them. false: kept.
  bool drop_twin_runs = true;
  SeamParams seam;             // seam.joint selects the joint type
  int min_valid_columns = 24;  // fewer valid stripe columns: status no_line
};

// Optional per-frame detail, caller-owned and preallocated for the largest
// ROI: the stripe per column (full-frame rows), the profile in S and the
// segments. Construct it from the pipeline: PipelineDetail d(pipeline).
class Pipeline;
struct PipelineDetail {
  PipelineDetail() = default;
  explicit PipelineDetail(const Pipeline& pipeline);
  StripeColumns stripe;
  Profile profile;
  SegmentList segments;
  SeamFeatures features;
  FrameError error = FrameError::kNone;
};

class Pipeline {
 public:
  // Builds its own triangulation table for config.sensor over the largest ROI.
  explicit Pipeline(const PipelineConfig& config);
  // Uses `table` (shared ownership; not copied), which must have been built
  // from config.sensor and cover the largest ROI: checked at the ROI's
  // corners and centre against the exact SensorModel::triangulate (within
  // kSharedTableToleranceMm), std::invalid_argument naming the pixel if not.
  Pipeline(const PipelineConfig& config, std::shared_ptr<const TriangulationTable> table);
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  SeamMeasurement process(const cv::Mat& roi_image, const Roi& roi,
                          PipelineDetail* detail = nullptr, const SeamWindow* window = nullptr);

  // The features of the last process() call without a detail (with one,
  // they are in detail->features): a tracker reads
  // SeamFeatures::root_height_mm from here.
  const SeamFeatures& last_features() const { return features_; }
  // Likewise the stripe and the profile of the last call without a detail
  // (what a live view shows).
  const StripeColumns& last_stripe() const { return stripe_; }
  const Profile& last_profile() const { return profile_; }

  const PipelineConfig& config() const { return config_; }
  const Roi& largest_roi() const { return config_.largest_roi; }
  const TriangulationTable& table() const { return *table_; }
  const std::shared_ptr<const TriangulationTable>& shared_table() const { return table_; }

  // How far a shared table may be from the exact model at the pixels that
  // are checked (a node of the table: float rounding only, about 1 nm).
  static constexpr double kSharedTableToleranceMm = 1e-4;

 private:
  enum class TableSource { kOwn, kShared };
  Pipeline(const PipelineConfig& config, std::shared_ptr<const TriangulationTable> table,
           TableSource source);

  PipelineConfig config_;
  std::shared_ptr<const TriangulationTable> table_;  // never null
  StripeExtractor extractor_;
  Segmenter segmenter_;
  // Used when the caller gives no detail.
  StripeColumns stripe_;
  Profile profile_;
  SegmentList segments_;
  SeamFeatures features_;
  std::vector<std::uint8_t> twin_marks_;  // mark_twin_runs' marks, largest ROI's width
};

}  // namespace seamtrack::vision
