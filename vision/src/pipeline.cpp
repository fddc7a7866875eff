#include "seamtrack/vision/pipeline.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <utility>

namespace seamtrack::vision {

namespace {

// The largest step (mm, in the laser plane) between consecutive columns of
// an image line at `rows_per_column` over the ROI: both signs, sampled on a
// grid of kSteps x kSteps pixels (the step varies smoothly with the pixel).
double face_column_step_mm(const SensorModel& sensor, const Roi& roi, double rows_per_column) {
  constexpr int kSteps = 9;
  double worst = 0.0;
  for (int i = 0; i < kSteps; ++i) {
    for (int j = 0; j < kSteps; ++j) {
      const double u = roi.x + (roi.width - 2) * i / (kSteps - 1.0);
      const double v = roi.y + (roi.height - 1) * j / (kSteps - 1.0);
      for (const double sign : {1.0, -1.0}) {
        const double v1 = v + sign * rows_per_column;
        if (v1 < roi.y || v1 > roi.y + roi.height - 1) continue;
        const auto a = sensor.triangulate(Eigen::Vector2d(u, v));
        const auto b = sensor.triangulate(Eigen::Vector2d(u + 1.0, v1));
        if (a && b) worst = std::max(worst, (*b - *a).tail<2>().norm());
      }
    }
  }
  return worst;
}

PipelineConfig checked(PipelineConfig c) {
  if (c.largest_roi.width == 0)
    c.largest_roi = Roi{0, 0, c.sensor.image.width, c.sensor.image.height};
  if (!c.largest_roi.inside(c.sensor.image)) {
    throw std::invalid_argument("pipeline: largest ROI (x " + std::to_string(c.largest_roi.x) +
                                ", y " + std::to_string(c.largest_roi.y) + ", " +
                                std::to_string(c.largest_roi.width) + " x " +
                                std::to_string(c.largest_roi.height) + ") is not inside the " +
                                std::to_string(c.sensor.image.width) + " x " +
                                std::to_string(c.sensor.image.height) + " sensor image");
  }
  if (std::string e = c.stripe.validate(); !e.empty())
    throw std::invalid_argument("stripe parameters: " + e);
  if (std::string e = c.steep.validate(); !e.empty())
    throw std::invalid_argument("steep-face parameters: " + e);
  if (std::string e = c.segments.validate(); !e.empty())
    throw std::invalid_argument("segment parameters: " + e);
  // A V-groove face the steep-face pass follows steps farther per column
  // than a flat line's max_jump_mm: its chain must not break at every point.
  // The pass predicts each column's row from the last centroid at the
  // path's slope (at most max_slope_px) and accepts a centroid up to
  // max_offset_px off it: consecutive columns of a face it follows lie up to
  // max_slope_px + max_offset_px rows apart.
  // Up to the slope the pass's base window serves (search_half_px rows;
  // beyond, half_px_per_slope grows it), faces the extractor also finds
  // itself (spread_lines): every chain may step that far. Beyond it, up to
  // max_slope_px, only along a chain running steep in the image
  // (SegmentParams::steep_jump_mm, steep_course_px: the pass's flattest
  // slope).
  if (c.steep_face_jumps && c.seam.joint == JointType::kVGroove &&
      c.steep.applies_to(c.seam.joint)) {
    const SteepFaceParams& sp = c.steep;
    const double base_slope =
        sp.half_px_per_slope > 0.0
            ? std::min(sp.max_slope_px, sp.search_half_px / sp.half_px_per_slope)
            : sp.max_slope_px;
    const double flat = c.segments.max_jump_mm;
    c.segments.max_jump_mm =
        std::max(flat, face_column_step_mm(c.sensor, c.largest_roi, base_slope + sp.max_offset_px));
    c.segments.steep_jump_mm =
        std::max(c.segments.max_jump_mm,
                 face_column_step_mm(c.sensor, c.largest_roi, sp.max_slope_px + sp.max_offset_px));
    c.segments.steep_course_px = sp.min_slope_px;
  }
  // The camera's centre in the laser plane (butt: where the nearer plate
  // hides the lower one) comes from the sensor model.
  const Eigen::Vector3d camera = c.sensor.camera_centre_S();
  c.seam.camera_yz_mm = Eigen::Vector2d(camera.y(), camera.z());
  if (std::string e = c.seam.validate(); !e.empty())
    throw std::invalid_argument("seam parameters: " + e);
  if (c.min_valid_columns < 2)
    throw std::invalid_argument("pipeline: min_valid_columns must be at least 2");
  return c;
}

// A table built elsewhere must cover the largest ROI and agree with the
// sensor model at the ROI's corners and centre (integer pixels: table nodes).
std::shared_ptr<const TriangulationTable> checked_table(
    std::shared_ptr<const TriangulationTable> table, const PipelineConfig& c) {
  if (!table) throw std::invalid_argument("pipeline: the shared triangulation table is null");
  const Roi& r = table->region();
  const Roi& big = c.largest_roi;
  if (big.x < r.x || big.y < r.y || big.x + big.width > r.x + r.width ||
      big.y + big.height > r.y + r.height) {
    throw std::invalid_argument("pipeline: the shared triangulation table (x " +
                                std::to_string(r.x) + ", y " + std::to_string(r.y) + ", " +
                                std::to_string(r.width) + " x " + std::to_string(r.height) +
                                ") does not cover the largest ROI");
  }
  const int u0 = big.x, u1 = big.x + big.width - 1, v0 = big.y, v1 = big.y + big.height - 1;
  const int at[5][2] = {{u0, v0}, {u1, v0}, {u0, v1}, {u1, v1}, {(u0 + u1) / 2, (v0 + v1) / 2}};
  for (const auto& uv : at) {
    const auto exact = c.sensor.triangulate(Eigen::Vector2d(uv[0], uv[1]));
    Eigen::Vector3d p_S;
    if (!exact || !table->lookup(uv[0], uv[1], &p_S) ||
        !((p_S - *exact).norm() <= Pipeline::kSharedTableToleranceMm)) {
      throw std::invalid_argument(
          "pipeline: the shared triangulation table disagrees with the "
          "sensor model at pixel (" +
          std::to_string(uv[0]) + ", " + std::to_string(uv[1]) + "): built for another sensor?");
    }
  }
  return table;
}

}  // namespace

PipelineDetail::PipelineDetail(const Pipeline& pipeline)
    : stripe(pipeline.largest_roi().width), profile(pipeline.largest_roi().width) {}

Pipeline::Pipeline(const PipelineConfig& config) : Pipeline(config, nullptr, TableSource::kOwn) {}

Pipeline::Pipeline(const PipelineConfig& config, std::shared_ptr<const TriangulationTable> table)
    : Pipeline(config, std::move(table), TableSource::kShared) {}

Pipeline::Pipeline(const PipelineConfig& config, std::shared_ptr<const TriangulationTable> table,
                   TableSource source)
    : config_(checked(config)),
      table_(source == TableSource::kOwn
                 ? std::make_shared<const TriangulationTable>(config_.sensor, config_.largest_roi)
                 : checked_table(std::move(table), config_)),
      extractor_(config_.stripe, config_.largest_roi.width, config_.largest_roi.height),
      segmenter_(config_.segments, config_.largest_roi.width),
      stripe_(config_.largest_roi.width),
      profile_(config_.largest_roi.width),
      twin_marks_(static_cast<std::size_t>(std::max(config_.largest_roi.width, 0)), 0) {}

SeamMeasurement Pipeline::process(const cv::Mat& image, const Roi& roi, PipelineDetail* detail,
                                  const SeamWindow* window) {
  SeamMeasurement m;
  m.joint = config_.seam.joint;
  m.status = SeamStatus::kError;
  StripeColumns& stripe = detail ? detail->stripe : stripe_;
  Profile& profile = detail ? detail->profile : profile_;
  SegmentList& segments = detail ? detail->segments : segments_;
  SeamFeatures& features = detail ? detail->features : features_;
  features = SeamFeatures{};
  if (detail) {
    detail->error = FrameError::kNone;
    segments.count = 0;
    profile.count = 0;
  }
  const Roi& big = config_.largest_roi;
  FrameError err = FrameError::kNone;
  if (window && !window->valid()) {
    err = FrameError::kBadWindow;
  } else if (roi.width <= 0 || roi.height <= 0 || roi.x < big.x || roi.y < big.y ||
             roi.x + roi.width > big.x + big.width || roi.y + roi.height > big.y + big.height) {
    err = FrameError::kRoiOutside;
  } else if (stripe.capacity() < roi.width || profile.capacity() < roi.width) {
    err = FrameError::kRoiTooLarge;  // a detail built for a smaller pipeline
  } else {
    err = extractor_.extract(image, roi, stripe);
    if (err == FrameError::kNone && config_.steep.applies_to(config_.seam.joint))
      recover_steep_faces(config_.steep, image, config_.stripe.full_scale_16, stripe);
  }
  if (err != FrameError::kNone) {
    if (detail) detail->error = err;
    stripe.count = 0;
    return m;
  }
  if (stripe.valid_count < config_.min_valid_columns) {
    m.status = SeamStatus::kNoLine;
    return m;
  }
  build_profile(stripe, *table_, profile);
  {
    const StripeParams& sp = config_.stripe;
    const double full_scale = image.depth() == CV_8U ? 255.0 : sp.full_scale_16;
    profile.detect_peak = std::max(sp.min_peak, sp.min_contrast) * full_scale;
    profile.own_fwhm = !sp.spread_lines;
  }
  if (config_.mark_reflections && config_.seam.joint == JointType::kVGroove)
    mark_reflection_runs(profile, image, roi);
  int twin_points = 0;
  profile.twin_dark_mm = 0.0;
  if (config_.drop_twin_runs && config_.seam.joint == JointType::kButt &&
      static_cast<int>(twin_marks_.size()) >= profile.count) {
    twin_points = mark_twin_runs(profile, image, roi, twin_marks_.data());
    if (twin_points > 0) {
      // Those read again lie where the stripe is lit: the dropped ones
      // are the lost columns.
      reread_twin_columns(profile, image, roi, *table_, twin_marks_.data());
      for (int a = 0; a < profile.count; ++a) {
        if (!twin_marks_[static_cast<std::size_t>(a)]) continue;
        int b = a;
        while (b + 1 < profile.count && twin_marks_[static_cast<std::size_t>(b + 1)]) ++b;
        profile.twin_dark_mm =
            std::max(profile.twin_dark_mm, (profile.yz(b) - profile.yz(a)).norm());
        a = b;
      }
      drop_marked_points(profile, twin_marks_.data());
    }
  }
  segmenter_.segment(profile, segments);
  profile.image = &image;
  profile.table = table_.get();
  SeamMeasurement seam = measure_seam(profile, segments, config_.sensor.laser_plane_S, config_.seam,
                                      &features, window);
  profile.image = nullptr;
  profile.table = nullptr;
  features.twin_points = twin_points;
  // The seam's column is where the camera sees p_S (exact projection): the
  // profile's own columns need not run monotonically in y_S near a step.
  if (seam.status == SeamStatus::kOk || seam.status == SeamStatus::kLowQuality) {
    if (const auto uv = config_.sensor.project_S(seam.p_S)) seam.column = uv->x();
  }
  return seam;
}

}  // namespace seamtrack::vision
