// The vision pipeline of one sensor: stripe extraction -> triangulation ->
// segmentation -> seam features, one frame at a time.
//
// Configure once (sensor model, largest ROI, method, joint type, thresholds):
// the constructor validates everything, allocates every buffer and builds the
// triangulation tables, and throws std::invalid_argument with the reason if
// the configuration is bad. process() then runs a frame with no heap
// allocation, no exceptions, no threads and no clocks (tests/vision proves the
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
// caller-owned PipelineDetail must not be shared while process() runs.
#pragma once

#include <string>
#include <string_view>

#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/vision/profile.hpp"
#include "seamtrack/vision/seam_features.hpp"
#include "seamtrack/vision/stripe.hpp"
#include "seamtrack/vision/triangulation.hpp"

namespace seamtrack::vision {

struct PipelineConfig {
  SensorModel sensor;
  Roi largest_roi{0, 0, 0, 0};  // full-frame; width 0 means the whole sensor image
  StripeParams stripe;
  SegmentParams segments;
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
  explicit Pipeline(const PipelineConfig& config);
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  SeamMeasurement process(const cv::Mat& roi_image, const Roi& roi,
                          PipelineDetail* detail = nullptr, const SeamWindow* window = nullptr);

  const PipelineConfig& config() const { return config_; }
  const Roi& largest_roi() const { return config_.largest_roi; }
  const TriangulationTable& table() const { return table_; }

 private:
  PipelineConfig config_;
  TriangulationTable table_;
  StripeExtractor extractor_;
  Segmenter segmenter_;
  // Used when the caller gives no detail.
  StripeColumns stripe_;
  Profile profile_;
  SegmentList segments_;
};

}  // namespace seamtrack::vision
