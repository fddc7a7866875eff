// The daemon's consensus track (firmware/README.md, "Tracking": the track
// from agreeing answers): the seam points and gaps of the last frames'
// answers, refused ones included, and the window and gap prior that three
// of them agreeing on a line give. Used by the vision thread
// (firmware/src/daemon.cpp) where vision.tracking.gap_prior is on; no
// threads, no clocks: the frames' numbers and acquisition starts come in.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include "seamtrack/firmware/daemon_config.hpp"
#include "seamtrack/vision/seam_features.hpp"

namespace seamtrack::firmware {

class ConsensusTrack {
 public:
  // One answer with a seam point: ok, or low_quality (the candidate the
  // gates refused). `accepted`: its geometry accepted its reading (ok, or
  // refused with q_geometry > 0); `gap_from_track`: its gap is the track's
  // (SeamFeatures::gap_from_track), not read. Frames must come in
  // increasing number.
  void add(std::uint64_t frame, std::int64_t t_start_ns, double y_mm, double gap_mm, bool accepted,
           bool gap_from_track) {
    if (!std::isfinite(y_mm) || !std::isfinite(gap_mm)) return;
    ring_[next_] = Candidate{frame, t_start_ns, y_mm, gap_mm, accepted, gap_from_track};
    next_ = (next_ + 1) % ring_.size();
    if (count_ < ring_.size()) ++count_;
  }

  // Forget everything (the preset or the ROI changed).
  void reset() { *this = ConsensusTrack{}; }

  // What the last window's set held: its answers, those whose geometry
  // accepted their reading, and those whose gap was the track's; and
  // whether it passed the gap prior (a held line passes none).
  struct SetInfo {
    int members = 0, accepted = 0, from_track = 0;
    bool prior = false;
  };
  SetInfo held_set() const {
    return {held_.members, held_.accepted, held_.from_track, held_.prior && found_};
  }

  // The window for the frame `frame` acquired at `t_start_ns`, or null: the
  // largest set of the candidates of the last kConsensusFrames frames that
  // lie within kConsensusAgreeMm of a line (y_S over acquisition start)
  // through two of them and whose gaps agree with those two's, when it has
  // kConsensusMinAgree or more, its line then fitted to all its answers
  // (fit_line); else the last such set's line, for up to max_age_frames
  // frames. Its gap prior (the set's mean gap and sigma) only
  // where the set's gap is evidenced (TrackingConfig::kConsensusTightGapMm):
  // an answer of it was accepted by its geometry, or kConsensusMinAgree of
  // its own gap readings (not the track's) agree within kConsensusTightGapMm,
  // and recent readings narrower at its gap do not withhold it
  // (narrower_at_the_gap); else the window alone.
  const vision::SeamWindow* window(const TrackingConfig& tc, std::uint64_t frame,
                                   std::int64_t t_start_ns, vision::SeamWindow* w) {
    const Candidate* recent[kSlots];
    std::size_t n_recent = 0;
    for (std::size_t i = 0; i < count_; ++i) {
      const Candidate& c = ring_[i];
      if (c.frame < frame && frame - c.frame <= TrackingConfig::kConsensusFrames &&
          c.t_start_ns < t_start_ns)
        recent[n_recent++] = &c;
    }
    int best = 0;
    Line best_line;
    const Candidate* best_members[kSlots];
    for (std::size_t i = 0; i < n_recent; ++i) {
      for (std::size_t j = i + 1; j < n_recent; ++j) {
        const Candidate &a = *recent[i], &b = *recent[j];
        if (a.t_start_ns == b.t_start_ns) continue;
        const double gap_ref = 0.5 * (a.gap_mm + b.gap_mm);
        const double gap_tol =
            vision::SeamWindow::kPriorGapTolMm + TrackingConfig::kConsensusGapRel * gap_ref;
        if (std::abs(a.gap_mm - b.gap_mm) > gap_tol) continue;
        const double v = (b.y_mm - a.y_mm) / static_cast<double>(b.t_start_ns - a.t_start_ns);
        if (std::abs(v) > TrackingConfig::kConsensusMaxSpeedMmPerNs) continue;
        int n = 0, n_accepted = 0, n_track = 0, n_read = 0;
        double s2 = 0.0, sg = 0.0;
        double read[kSlots];
        const Candidate* members[kSlots];
        for (std::size_t k = 0; k < n_recent; ++k) {
          const Candidate& x = *recent[k];
          const double r = x.y_mm - (a.y_mm + v * static_cast<double>(x.t_start_ns - a.t_start_ns));
          if (std::abs(r) > TrackingConfig::kConsensusAgreeMm ||
              std::abs(x.gap_mm - gap_ref) > gap_tol)
            continue;
          members[n++] = &x;
          n_accepted += x.accepted ? 1 : 0;
          n_track += x.gap_from_track ? 1 : 0;
          if (!x.gap_from_track) read[n_read++] = x.gap_mm;
          s2 += r * r;
          sg += x.gap_mm;
        }
        if (n > best) {
          best = n;
          const bool prior = n_accepted > 0 || tight_readings(read, n_read);
          best_line = Line{true, frame,      a.t_start_ns, a.y_mm, v, sg / n, std::sqrt(s2 / n),
                           n,    n_accepted, n_track,      prior};
          std::copy(members, members + n, best_members);
        }
      }
    }
    found_ = best >= TrackingConfig::kConsensusMinAgree;
    if (found_) {
      fit_line(best_members, best, &best_line);
      if (best_line.prior && narrower_at_the_gap(recent, n_recent, best_members, best, best_line))
        best_line.prior = false;
      held_ = best_line;
    } else if (!held_.valid || frame < held_.frame ||
               frame - held_.frame > static_cast<std::uint64_t>(tc.max_age_frames)) {
      held_.valid = false;
      return nullptr;
    }
    *w = vision::SeamWindow{
        held_.y_mm + held_.v_mm_per_ns * static_cast<double>(t_start_ns - held_.t_start_ns),
        tc.half_width_mm};
    // A held line gives the window alone, no gap prior. Why: no set of the
    // recent answers confirms it; its centre is carried along a velocity
    // fitted to a few answers whose acquisition starts carry the host's
    // scheduling, so its error grows with the time since (the velocity's
    // error times it), faster than a sigma grown per frame, and the prior's
    // 3-sigma acceptance about a drifting centre passes answers off the
    // seam (seamtrackd under load, TrackingHard seed 41, sequence 3, frame
    // 55: the held centre 0.08 mm off, sigma 0.04 mm, ok 0.16 mm off). Over
    // seeds 20-45 (even triggers and busy host) held lines' priors gave 6
    // ok answers.
    if (held_.prior && found_) {
      w->expected_gap_mm = held_.gap_mm;
      w->center_sigma_mm = std::max(TrackingConfig::kConsensusMinSigmaMm, held_.rms_mm);
    }
    return w;
  }

  // Whether the n own gap readings `gaps` (reordered) evidence the set's
  // gap: the narrowest kConsensusMinAgree of them lie within
  // kConsensusTightGapMm of each other. A dropout beside the gap widens a
  // reading, never narrows it: wider readings beyond them do not withhold
  // the prior, while readings widened alike above a narrower one do not
  // give it.
  static bool tight_readings(double* gaps, int n) {
    constexpr int k = TrackingConfig::kConsensusMinAgree;
    if (n < k) return false;
    for (int i = 1; i < n; ++i)  // insertion sort: at most kConsensusFrames readings
      for (int j = i; j > 0 && gaps[j - 1] > gaps[j]; --j) std::swap(gaps[j - 1], gaps[j]);
    return gaps[k - 1] - gaps[0] <= TrackingConfig::kConsensusTightGapMm;
  }

 private:
  static constexpr std::size_t kSlots = TrackingConfig::kConsensusFrames;
  struct Candidate {
    std::uint64_t frame = 0;
    std::int64_t t_start_ns = 0;
    double y_mm = 0.0, gap_mm = 0.0;
    bool accepted = false, gap_from_track = false;
  };
  // The line of the last agreeing set: found for frame `frame`, through
  // (t_start_ns, y_mm) with slope v_mm_per_ns; the set's mean gap and RMS
  // residual; its answers, accepted ones and ones with the track's gap;
  // whether its gap is evidenced (the gap prior).
  struct Line {
    bool valid = false;
    std::uint64_t frame = 0;
    std::int64_t t_start_ns = 0;
    double y_mm = 0.0, v_mm_per_ns = 0.0, gap_mm = 0.0, rms_mm = 0.0;
    int members = 0, accepted = 0, from_track = 0;
    bool prior = false;
  };
  // Whether recent answers outside the set (`members`) read their own gap
  // (not the track's) narrower than the set's mean gap beyond the set's gap
  // tolerance, centred inside the set's stretch (within half its gap of
  // where its line puts them): one such reading where none of the set's
  // answers was accepted by its geometry (the set's gap is evidenced by
  // its own readings alone, tight_readings), else two within
  // kConsensusTightGapMm of each other. Such readings withhold the gap
  // prior. Why: a dropout or a lit wall beside the gap widens the dark
  // stretch, never narrows it, and it can widen it alike frame after frame
  // (the same wall, a dropout that stays): the set's readings then agree,
  // wider than the gap, and an answer that saw the narrower stretch at the
  // same place is left out of the set by the gap tolerance, so it cannot
  // withhold the prior as a member's reading does (tight_readings takes the
  // narrowest). Where a set holds an accepted answer, one narrower reading
  // may be a ghost or spatter inside the gap; the same narrower stretch
  // read twice is the gap. A reading of no gap (0: a step seen, no dark
  // stretch) is a ghost taken for the other plate (contradicts_gap_prior),
  // not a narrower stretch. A prior that wide makes the seam search accept
  // a widened stretch and put the seam in its middle: TrackingHard, busy
  // host (triggers dropped: the narrower answers that would have joined or
  // led the set are missing), seeds 24, 25, 34 and 38, priors 0.2-0.37 mm
  // too wide, ok answers 0.11-0.19 mm off under them.
  static bool narrower_at_the_gap(const Candidate* const* recent, std::size_t n_recent,
                                  const Candidate* const* members, int n_members,
                                  const Line& line) {
    const double tol =
        vision::SeamWindow::kPriorGapTolMm + TrackingConfig::kConsensusGapRel * line.gap_mm;
    double narrower[kSlots];
    int n_narrower = 0;
    for (std::size_t i = 0; i < n_recent; ++i) {
      const Candidate& x = *recent[i];
      if (x.gap_from_track || !(x.gap_mm > 0.0) || !(x.gap_mm < line.gap_mm - tol)) continue;
      if (std::find(members, members + n_members, &x) != members + n_members) continue;
      const double centre =
          line.y_mm + line.v_mm_per_ns * static_cast<double>(x.t_start_ns - line.t_start_ns);
      if (std::abs(x.y_mm - centre) > 0.5 * line.gap_mm) continue;
      if (line.accepted == 0) return true;
      for (int j = 0; j < n_narrower; ++j)
        if (std::abs(narrower[j] - x.gap_mm) <= TrackingConfig::kConsensusTightGapMm) return true;
      narrower[n_narrower++] = x.gap_mm;
    }
    return false;
  }

  // The least-squares line through a set's n answers (y_S over
  // acquisition start) in place of the line through two of them, where it
  // moves no faster than kConsensusMaxSpeedMmPerNs: every answer's scatter
  // averages out of the centre it predicts (the line through two answers
  // carries both their errors forward). TrackingHard on even triggers,
  // with all of a set's own readings evidencing its gap: seeds 20-33 979
  // ok / 0 wrong -> 982 / 0, 34-45 824 / 1 -> 829 / 1, ok on frames the
  // truth flags at most 74.5 -> 56.6 um off (34-45).
  static void fit_line(const Candidate* const* members, int n, Line* line) {
    const std::int64_t t0 = members[0]->t_start_ns;
    double st = 0.0, sy = 0.0;
    for (int i = 0; i < n; ++i) {
      st += static_cast<double>(members[i]->t_start_ns - t0);
      sy += members[i]->y_mm;
    }
    const double tm = st / n, ym = sy / n;
    double stt = 0.0, sty = 0.0;
    for (int i = 0; i < n; ++i) {
      const double dt = static_cast<double>(members[i]->t_start_ns - t0) - tm;
      stt += dt * dt;
      sty += dt * (members[i]->y_mm - ym);
    }
    if (!(stt > 0.0)) return;
    const double v = sty / stt;
    if (std::abs(v) > TrackingConfig::kConsensusMaxSpeedMmPerNs) return;
    double s2 = 0.0;
    for (int i = 0; i < n; ++i) {
      const double r =
          members[i]->y_mm - (ym + v * (static_cast<double>(members[i]->t_start_ns - t0) - tm));
      s2 += r * r;
    }
    line->t_start_ns = t0;
    line->y_mm = ym - v * tm;
    line->v_mm_per_ns = v;
    line->rms_mm = std::sqrt(s2 / n);
  }

  std::array<Candidate, kSlots> ring_{};
  std::size_t next_ = 0, count_ = 0;
  Line held_;
  bool found_ = false;  // the last window's set was found on its frame (else held)
};

}  // namespace seamtrack::firmware
