// The daemon's seam tracks (firmware/README.md, "Tracking"), one per
// pipeline: the ok results' track (the window's centre predicted along the
// last ok seams' lateral velocity, and the gap, centre and root priors) and,
// with gap_prior, the track from agreeing answers (ConsensusTrack). Used by
// the vision thread (firmware/src/daemon.cpp) and by tests that replay a
// run in process; no threads, no clocks: each frame's number, acquisition
// start, preset, ROI and joint come in.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/core/time.hpp"
#include "seamtrack/firmware/consensus_track.hpp"
#include "seamtrack/firmware/daemon_config.hpp"
#include "seamtrack/vision/seam_features.hpp"

namespace seamtrack::firmware {

// What the tracks need to know of a frame.
struct TrackFrame {
  std::uint64_t frame = 0;
  Nanos t_start_ns = 0;  // acquisition start, sensor clock
  std::uint16_t preset_id = 0;
  Roi roi;
  JointType joint = JointType::kButt;
  // The joint's widest gap (vision.max_gap_mm): a refused answer wider
  // than this does not feed the agreeing answers.
  double max_gap_mm = std::numeric_limits<double>::infinity();
};

// The ok results' track: the last ok seam's y_S, the frame it came from,
// its acquisition start and the preset and ROI it was measured with; its
// lateral velocity from the ok result before it (when both belong to the
// same track): the window's centre is predicted along it, so a seam that
// curves across the field of view is followed. The velocity is per time,
// not per frame: triggers answered busy start no frame, so frames are not
// evenly spaced (under load 90 busy of 187 left 55 frames no_seam with a
// per-frame velocity). The priors (TrackingConfig, gap_prior and
// root_prior): the ok results' gap, the prediction's residuals, and
// (V-groove) the ok results' root height with the scatter of single frames
// about it.
class OkTrack {
 public:
  bool valid() const { return valid_; }
  int ok_count() const { return ok_count_; }

  // The search window for a frame, or null (no track, tracking off, or the
  // track dropped: preset or ROI changed, or older than max_age_frames:
  // re-acquire over the whole ROI).
  const vision::SeamWindow* window(const TrackingConfig& tc, const TrackFrame& f,
                                   vision::SeamWindow* w) {
    if (!tc.enabled() || !valid_) return nullptr;
    if (preset_id_ != f.preset_id || !(roi_ == f.roi) || f.frame < frame_ ||
        f.frame - frame_ > static_cast<std::uint64_t>(tc.max_age_frames)) {
      valid_ = false;
      return nullptr;
    }
    const auto dt_ns = static_cast<double>(f.t_start_ns - t_start_ns_);
    // After a frame since the last ok one that was not ok, the prediction
    // failed once: the window spans from the last ok position to the
    // prediction, and each such frame widens it by its half width. A seam
    // that accelerated out of it (a bend entered between sparse frames), or
    // stopped where the velocity would have carried it on (a bend left), is
    // found again at the next frames, not after max_age_frames.
    const double predicted = y_mm_ + v_mm_per_ns_ * dt_ns;
    const auto misses = static_cast<double>(f.frame > frame_ ? f.frame - frame_ - 1 : 0);
    if (misses == 0.0) {
      *w = vision::SeamWindow{predicted, tc.half_width_mm};
    } else {
      *w = vision::SeamWindow{0.5 * (predicted + y_mm_),
                              0.5 * std::abs(predicted - y_mm_) +
                                  tc.half_width_mm * (1.0 + TrackingConfig::kMissGrowth * misses)};
    }
    if (tc.gap_prior && residuals_ >= TrackingConfig::kMinResiduals) {
      const double since_ok = static_cast<double>(std::max<std::uint64_t>(1, f.frame - frame_));
      w->expected_gap_mm = gap_mm_;
      w->center_sigma_mm = std::max(tc.min_sigma_mm, std::sqrt(residual2_)) * std::sqrt(since_ok);
    }
    if (tc.root_prior && f.joint == JointType::kVGroove &&
        root_count_ >= TrackingConfig::kMinRootFrames) {
      const double frame_sigma = std::max(TrackingConfig::kMinRootSigmaMm, std::sqrt(root_dev2_));
      if (frame_sigma <= TrackingConfig::kMaxRootSigmaMm) {
        w->expected_root_height_mm = root_mm_;
        w->frame_root_sigma_mm = frame_sigma;
        w->root_height_sigma_mm = frame_sigma * std::sqrt(TrackingConfig::kGapWeight /
                                                          (2.0 - TrackingConfig::kGapWeight));
      }
    }
    return w;
  }

  // An ok result feeds the track (only ok results do).
  void feed(const TrackFrame& f, double y_mm, double gap_mm, double root_mm) {
    // Not dropped for this frame, and later on the sensor clock.
    const bool same = valid_ && f.frame > frame_ && f.t_start_ns > t_start_ns_;
    const auto dt_ns = static_cast<double>(f.t_start_ns - t_start_ns_);
    OkTrack n;
    n.valid_ = true;
    n.y_mm_ = y_mm;
    n.v_mm_per_ns_ = same ? (y_mm - y_mm_) / dt_ns : 0.0;
    n.frame_ = f.frame;
    n.t_start_ns_ = f.t_start_ns;
    n.preset_id_ = f.preset_id;
    n.roi_ = f.roi;
    n.ok_count_ = same ? ok_count_ + 1 : 1;
    n.gap_mm_ = same ? gap_mm_ + TrackingConfig::kGapWeight * (gap_mm - gap_mm_) : gap_mm;
    if (same && root_count_ > 0) {
      // The deviation from the mean before this frame: the frames' scatter
      // (slightly more: the mean's own error adds a ninth).
      const double d = root_mm - root_mm_;
      n.root_count_ = root_count_ + 1;
      n.root_mm_ = root_mm_ + TrackingConfig::kGapWeight * d;
      n.root_dev2_ =
          root_count_ == 1 ? d * d : root_dev2_ + TrackingConfig::kGapWeight * (d * d - root_dev2_);
    } else {
      n.root_count_ = 1;
      n.root_mm_ = root_mm;
    }
    if (same && ok_count_ >= 2) {  // the prediction had a velocity
      const double r = y_mm - (y_mm_ + v_mm_per_ns_ * dt_ns);
      n.residuals_ = residuals_ + 1;
      n.residual2_ = residuals_ == 0
                         ? r * r
                         : residual2_ + TrackingConfig::kResidualWeight * (r * r - residual2_);
    } else if (same) {
      n.residuals_ = residuals_;
      n.residual2_ = residual2_;
    }
    *this = n;
  }

  // A frame that was not ok and whose root height contradicted the track's
  // (SeamFeatures::root_against_track): after kMaxRootMismatches of them
  // since the last ok one, the root height changed for good (a step in the
  // root gap): it is measured anew, without the prior, from the next frame.
  void root_contradicted() {
    if (++root_mismatches_ >= TrackingConfig::kMaxRootMismatches) {
      root_count_ = 0;
      root_mismatches_ = 0;
    }
  }

 private:
  bool valid_ = false;
  double y_mm_ = 0.0;
  double v_mm_per_ns_ = 0.0;  // 0 until two ok results of one track
  std::uint64_t frame_ = 0;
  Nanos t_start_ns_ = 0;  // sensor clock
  std::uint16_t preset_id_ = 0;
  Roi roi_;
  int ok_count_ = 0;        // ok results in this track
  double gap_mm_ = 0.0;     // their gap, exponential mean
  int residuals_ = 0;       // ok results that had a prediction with a velocity
  double residual2_ = 0.0;  // exponential mean of the squared prediction residual, mm^2
  // V-groove: the ok results' root height above the faces' intersection
  // (exponential mean) since root_count_ results ago, and the exponential
  // mean of a frame's squared deviation from it (mm^2); frames since the
  // last ok one that contradicted it.
  int root_count_ = 0;
  double root_mm_ = 0.0;
  double root_dev2_ = 0.0;
  int root_mismatches_ = 0;
};

// One pipeline's tracks: the window each frame is measured in, what the
// track refuses of the frame's answer, and what the answer teaches them.
class SeamTrack {
 public:
  // An ok butt answer measured under a gap prior (SeamWindow::has_prior;
  // observe() judges by one that accepted answers evidence, window())
  // whose gap reads narrower than the prior's by more than the prior's own
  // tolerance (SeamWindow::kPriorGapTolMm plus a tenth of the prior's gap:
  // what the seam search allows a wider stretch) contradicts the track,
  // which refuses it (low_quality, quality 0). Why: a gap does not close
  // within the frames behind a prior (a real change is followed: the
  // answers keep joining the agreeing answers with their own gap), while a
  // ghost line or a plate's split-off columns taken for the other plate
  // read a step, or a narrow stretch, where the gap is: a pure step read
  // under a right prior of a 0.41 mm gap was ok 0.21 mm off (TrackingHard
  // seed 43, sequence 3, frame 57, even triggers). A wider stretch is the
  // seam search's to read (a dropout beside the gap).
  static bool contradicts_gap_prior(const vision::SeamWindow* w, JointType joint,
                                    const SeamMeasurement& m) {
    if (w == nullptr || !w->has_prior() || joint != JointType::kButt ||
        m.status != SeamStatus::kOk || !std::isfinite(m.gap_mm))
      return false;
    const double g = w->expected_gap_mm;
    return m.gap_mm < g - (vision::SeamWindow::kPriorGapTolMm + 0.1 * g);
  }

  // A refused answer counts as one its geometry accepted (it evidences
  // its agreeing set's gap: ConsensusTrack) only with q_geometry > 0 and
  // q_support at least this (the quality threshold's default: the support
  // alone would not refuse it). Why: with most columns beside the seam
  // lost, an edge may be a dropout's. On TrackingHard's even triggers,
  // seeds 20-33, such readings had the gap within tolerance and the point
  // within 0.1 mm 17 times of 66, the others 376 of 426; the rule leaves
  // seeds 20-33 at 975 ok, 0 wrong, and takes out seed 34's wrong answer
  // (sequence 2, frame 19: a wide misread set evidenced by frame 15,
  // q_support 0.36), 34-45 824 / 2 -> 821 / 1.
  static constexpr double kMinAcceptedSupport = 0.5;

  const OkTrack& ok_track() const { return ok_; }
  const ConsensusTrack& agreeing() const { return agreeing_; }
  // The last window came from the agreeing answers (else the ok results').
  bool window_from_agreeing() const { return from_agreeing_; }

  // The window for a frame: with gap_prior, the agreeing answers' window
  // where they give one (fed by refused answers too, so it starts where
  // single frames are rarely ok), else the ok results' track's; null for
  // none (measure over the whole ROI). observe() judges the frame's answer
  // against it.
  const vision::SeamWindow* window(const TrackingConfig& tc, const TrackFrame& f,
                                   vision::SeamWindow* w) {
    const vision::SeamWindow* got = choose_window(tc, f, w);
    // The answer is judged against a gap prior that answers accepted by
    // their geometry evidence: the ok results', or an agreeing set holding
    // one (not one of refused readings that agree alone).
    judge_ = got != nullptr && (!from_agreeing_ || agreeing_.held_set().accepted > 0);
    if (judge_) window_ = *got;
    unevidenced_ = got != nullptr && from_agreeing_ && agreeing_.held_set().accepted == 0 &&
                   !agreeing_.held_set().prior;
    return got;
  }

  // The frame's answer `m`, measured in the window window() gave for this
  // frame: what the track refuses of it (contradicts_gap_prior), then what
  // it teaches the tracks: ok and low_quality answers feed the agreeing
  // answers (gap_prior), ok ones the ok results' track; a refused V-groove
  // frame whose root contradicted the track counts against its root
  // height. Returns the answer as the daemon sends it.
  [[nodiscard]] SeamMeasurement observe(const TrackingConfig& tc, const TrackFrame& f,
                                        SeamMeasurement m, const vision::SeamFeatures& features) {
    const bool refused =
        tc.enabled() && (contradicts_gap_prior(judge_ ? &window_ : nullptr, f.joint, m) ||
                         (unevidenced_ && m.status == SeamStatus::kOk));
    judge_ = false;
    unevidenced_ = false;
    if (refused) {
      m.status = SeamStatus::kLowQuality;
      m.quality = 0.0;
    }
    // A refused answer wider than the joint's widest gap is a dropout
    // beside the gap (the seam search's own reading), not the gap: it does
    // not join the agreeing answers. One the track refused, or one that
    // lost its support, was not accepted (kMinAcceptedSupport).
    const bool ok = m.status == SeamStatus::kOk;
    if ((ok || (m.status == SeamStatus::kLowQuality && !(m.gap_mm > f.max_gap_mm))) &&
        tc.enabled() && tc.gap_prior)
      agreeing_.add(f.frame, f.t_start_ns, m.p_S.y(), m.gap_mm,
                    ok || (features.q_geometry > 0.0 && features.q_support >= kMinAcceptedSupport &&
                           !refused),
                    features.gap_from_track);
    if (ok && tc.enabled()) {
      ok_.feed(f, m.p_S.y(), std::isfinite(m.gap_mm) ? m.gap_mm : 0.0, features.root_height_mm);
    } else if (features.root_against_track) {
      ok_.root_contradicted();
    }
    return m;
  }

 private:
  const vision::SeamWindow* choose_window(const TrackingConfig& tc, const TrackFrame& f,
                                          vision::SeamWindow* w) {
    vision::SeamWindow ok_window;
    const vision::SeamWindow* ok = ok_.window(tc, f, &ok_window);  // ages or drops it
    from_agreeing_ = false;
    if (tc.enabled() && tc.gap_prior) {
      if (agreeing_preset_ != f.preset_id || !(agreeing_roi_ == f.roi)) {
        agreeing_.reset();
        agreeing_preset_ = f.preset_id;
        agreeing_roi_ = f.roi;
      }
      if (const vision::SeamWindow* a = agreeing_.window(tc, f.frame, f.t_start_ns, w)) {
        from_agreeing_ = true;
        return a;
      }
    }
    if (ok == nullptr) return nullptr;
    *w = ok_window;
    return w;
  }

  OkTrack ok_;
  ConsensusTrack agreeing_;
  std::uint16_t agreeing_preset_ = 0;  // the preset and ROI its answers were measured with
  Roi agreeing_roi_;
  bool from_agreeing_ = false;
  // The window window() gave for the frame observe() is told of next, if
  // its gap prior judges the answer.
  bool judge_ = false;
  vision::SeamWindow window_;
  // The window window() gave came from an agreeing set that holds no
  // accepted answer and passes no gap prior: observe() refuses an ok
  // answer measured in it. Why: such a set is refused readings that agree
  // on a line, nothing more; a fixed junction off the seam (a dropout's
  // edge on a plate) that the search over the whole ROI finds as good as
  // the seam can line up three times while the seam drifts slowly, and the
  // window then settles the frame's ambiguity there (TrackingHard, busy
  // host, seed 43, sequence 0, frame 54: ok 3.7 mm off, the set's answers
  // 3.7-3.9 mm off). Its window still guides the search, and its answers
  // still join the agreeing answers (not as accepted). Over seeds 20-45
  // such windows gave 15 right ok answers and that wrong one.
  bool unevidenced_ = false;
};

}  // namespace seamtrack::firmware
