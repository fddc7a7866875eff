// vision_stages: the stages after the stripe extractor, each timed on its
// own, on the vision benchmark's frames cycling as a camera delivers them.
//
// The frames are the cycling runner's of vision_bench (tests/vision
// synthetic random scenes, every joint, clean / noisy / hard, kFramesPerCase
// per joint and set, seed kSeed, a fixed shuffle). Every frame's stripe is
// extracted once up front (gaussian, 512 x 256); then, round after round,
// every frame in turn goes through the stages as Pipeline::process runs
// them, each stage timed on its own (steady clock around it):
//   steep     recover_steep_faces (the frames it applies to: V-groove)
//   profile   build_profile (triangulation through the table)
//   segment   Segmenter::segment
//   seam      measure_seam (+ the seam column's exact projection)
//   down      the four together, timed as one
// and, in the same rounds (each its own pass over the frames, as
// vision_bench's methods take turns), Pipeline::process whole and the
// extraction alone (StripeExtractor::extract), and per frame the whole less
// the extraction less the stages (what the pipeline spends in neither:
// its checks, copies and cache misses of its own buffers). The table prints
// the median, p90 and p99 per frame of each.
//
// bench/stage-instructions.sh counts the instructions each stage executes
// per call (callgrind, one round): a figure the machine's load does not move.
//
// vision_stages --frames [N] prints, after the table, the N slowest frames
// (default all) by their median Pipeline::process time over the rounds: each
// frame's place in the cycle, joint, set, scene, what the stages met (the
// extractor's columns, the columns the steep-face pass filled, profile
// points, segments, status) and its median time per stage
// (stage-instructions.sh --frames counts their instructions).
//
// vision_stages --digest FILE writes, instead, one line per frame and
// configuration (the frames above and more of other seeds, every stripe
// method, with and without a seam window) holding the profile, the
// segments, the seam features and the measurement bit for bit (hexadecimal floating point): two
// builds compute the same downstream results exactly when their files are equal (diff).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "cycle_frames.hpp"
#include "seamtrack/sim/render.hpp"
#include "seamtrack/vision/pipeline.hpp"
#include "synthetic.hpp"

namespace seamtrack::vision {
namespace {

constexpr int kFramesPerCase = bench::kCycleFramesPerCase;  // vision_bench's cycling frames
constexpr std::uint64_t kSeed = bench::kCycleSeed;
constexpr int kRounds = 200;              // rounds (SEAMTRACK_BENCH_STAGE_ROUNDS)
constexpr int kDigestFramesPerCase = 30;  // --digest: frames per joint, set and seed
constexpr std::uint64_t kDigestSeeds[] = {7, 20, 21};

using Frame = bench::CycleFrame;

const SensorModel& sensor() {
  static const SensorModel m = test::default_sensor();
  return m;
}

std::vector<Frame> frames(std::uint64_t seed, int per_case, bool shuffle) {
  return bench::cycle_frames(sensor(), seed, per_case, shuffle);
}

// One sensor's pipelines (one per joint over one table) and the stages'
// own objects, configured as the pipeline configures them.
struct Stages {
  explicit Stages(StripeMethod method) {
    for (int j = 0; j < kJointTypeCount; ++j) {
      PipelineConfig cfg;
      cfg.sensor = sensor();
      cfg.stripe.method = method;
      cfg.seam.joint = static_cast<JointType>(j);
      pipes.push_back(table ? std::make_unique<Pipeline>(cfg, table)
                            : std::make_unique<Pipeline>(cfg));
      if (!table) table = pipes.back()->shared_table();
    }
    const PipelineConfig& c = pipes[0]->config();
    extractor =
        std::make_unique<StripeExtractor>(c.stripe, c.largest_roi.width, c.largest_roi.height);
    segmenter = std::make_unique<Segmenter>(c.segments, c.largest_roi.width);
  }
  const PipelineConfig& config(JointType j) const {
    return pipes[static_cast<std::size_t>(j)]->config();
  }
  std::shared_ptr<const TriangulationTable> table;
  std::vector<std::unique_ptr<Pipeline>> pipes;
  std::unique_ptr<StripeExtractor> extractor;
  std::unique_ptr<Segmenter> segmenter;
};

double detect_peak(const PipelineConfig& c, const cv::Mat& image) {
  const double full_scale = image.depth() == CV_8U ? 255.0 : c.stripe.full_scale_16;
  return std::max(c.stripe.min_peak, c.stripe.min_contrast) * full_scale;
}

double now_us() {
  return 1e-3 * static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                        std::chrono::steady_clock::now().time_since_epoch())
                                        .count());
}

double pct(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const auto k = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(v.size())));
  return v[std::min(v.size() - 1, k == 0 ? 0 : k - 1)];
}

// Where each cycling frame comes from: its set (0 clean, 1 noisy, 2 hard)
// and scene index, found by its image among the frames in their unshuffled
// order (joint, set, index).
struct FrameLabel {
  int set = -1;
  int index = -1;
};

std::vector<FrameLabel> frame_labels(const std::vector<Frame>& fr) {
  const std::vector<Frame> plain = frames(kSeed, kFramesPerCase, false);
  std::vector<FrameLabel> out(fr.size());
  for (std::size_t i = 0; i < fr.size(); ++i) {
    for (std::size_t k = 0; k < plain.size(); ++k) {
      const cv::Mat& a = fr[i].image;
      const cv::Mat& b = plain[k].image;
      if (fr[i].joint != plain[k].joint || a.size() != b.size() || a.type() != b.type() ||
          !a.isContinuous() || !b.isContinuous() ||
          std::memcmp(a.data, b.data, a.total() * a.elemSize()) != 0)
        continue;
      out[i].set = static_cast<int>(k / kFramesPerCase) % 3;
      out[i].index = static_cast<int>(k % kFramesPerCase);
      break;
    }
  }
  return out;
}

int run_timing(int list_frames) {
  const char* env = std::getenv("SEAMTRACK_BENCH_STAGE_ROUNDS");
  const int rounds = env ? std::atoi(env) : kRounds;
  const std::vector<Frame> fr = frames(kSeed, kFramesPerCase, true);
  Stages st(StripeMethod::kGaussian);
  const int width = st.pipes[0]->largest_roi().width;
  std::vector<StripeColumns> stripes;
  for (const Frame& f : fr) {
    stripes.emplace_back(width);
    if (st.extractor->extract(f.image, f.roi, stripes.back()) != FrameError::kNone) {
      std::fprintf(stderr, "vision_stages: a frame's extraction failed\n");
      return 1;
    }
  }
  Profile profile(width);
  SegmentList segments;
  SeamFeatures features;
  StripeColumns scratch(width);
  StripeColumns work(width);
  enum { kSteep, kProfile, kSegment, kSeam, kDown, kWhole, kExtract, kRest, kStages };
  const char* names[kStages] = {"steep-face pass (V only)",
                                "profile (triangulation)",
                                "segmentation",
                                "seam features",
                                "steep+profile+segm.+seam",
                                "Pipeline::process whole",
                                "extraction alone",
                                "whole - extraction - down"};
  std::vector<double> whole(fr.size()), extract(fr.size());
  std::vector<double> t[kStages];
  // Per frame and stage, every round's time (--frames), and what the
  // stages met in the frame.
  std::vector<std::vector<double>> per[kStages];
  for (auto& v : per) v.resize(fr.size());
  struct Met {
    int extracted = 0, filled = 0, points = 0, segments = 0;
    SeamStatus status = SeamStatus::kNoLine;
  };
  std::vector<Met> met(fr.size());
  double sink = 0.0;
  int measured = 0;
  for (int round = 0; round < rounds; ++round) {
    for (std::size_t i = 0; i < fr.size(); ++i) {
      const Frame& f = fr[i];
      const double t0 = now_us();
      const SeamMeasurement m =
          st.pipes[static_cast<std::size_t>(f.joint)]->process(f.image, f.roi);
      whole[i] = now_us() - t0;
      sink += m.p_S.y();
    }
    for (std::size_t i = 0; i < fr.size(); ++i) {
      const Frame& f = fr[i];
      const double t0 = now_us();
      sink += st.extractor->extract(f.image, f.roi, scratch) == FrameError::kNone ? 1.0 : 0.0;
      extract[i] = now_us() - t0;
    }
    for (std::size_t i = 0; i < fr.size(); ++i) {
      const Frame& f = fr[i];
      t[kWhole].push_back(whole[i]);
      t[kExtract].push_back(extract[i]);
      per[kWhole][i].push_back(whole[i]);
      per[kExtract][i].push_back(extract[i]);
      const PipelineConfig& c = st.config(f.joint);
      const bool steep = c.steep.applies_to(f.joint);
      // Stage by stage, then the four as one (the same work again).
      for (int pass = 0; pass < 2; ++pass) {
        work = stripes[i];  // the extractor's result, before the steep-face pass
        const double t0 = now_us();
        const int filled =
            steep ? recover_steep_faces(c.steep, f.image, c.stripe.full_scale_16, work) : 0;
        const double t1 = now_us();
        if (round == 0 && pass == 0) met[i] = {stripes[i].valid_count, filled, 0, 0, met[i].status};
        if (work.valid_count < c.min_valid_columns) break;  // the pipeline stops there
        build_profile(work, *st.table, profile);
        profile.detect_peak = detect_peak(c, f.image);
        const double t2 = now_us();
        st.segmenter->segment(profile, segments);
        const double t3 = now_us();
        profile.image = &f.image;
        SeamMeasurement m =
            measure_seam(profile, segments, c.sensor.laser_plane_S, c.seam, &features, nullptr);
        profile.image = nullptr;
        if (m.status == SeamStatus::kOk || m.status == SeamStatus::kLowQuality) {
          if (const auto uv = c.sensor.project_S(m.p_S)) m.column = uv->x();
        }
        const double t4 = now_us();
        sink += m.p_S.y() + m.column;
        if (pass == 0) {
          if (steep) t[kSteep].push_back((t1 - t0));
          t[kProfile].push_back((t2 - t1));
          t[kSegment].push_back((t3 - t2));
          t[kSeam].push_back((t4 - t3));
          if (steep) per[kSteep][i].push_back(t1 - t0);
          per[kProfile][i].push_back(t2 - t1);
          per[kSegment][i].push_back(t3 - t2);
          per[kSeam][i].push_back(t4 - t3);
          if (round == 0) {
            ++measured;
            met[i].points = profile.count;
            met[i].segments = segments.count;
            met[i].status = m.status;
          }
        } else {
          t[kDown].push_back((t4 - t0));
          t[kRest].push_back(whole[i] - extract[i] - (t4 - t0));
          per[kDown][i].push_back(t4 - t0);
          per[kRest][i].push_back(whole[i] - extract[i] - (t4 - t0));
        }
      }
    }
  }
  std::printf(
      "%zu frames (4 joints x clean/noisy/hard x %d, seed %llu; %d with a line), gaussian, "
      "512x256, cycling, %d rounds; per frame, us (steady clock)\n",
      fr.size(), kFramesPerCase, static_cast<unsigned long long>(kSeed), measured, rounds);
  std::printf("%-26s %9s %9s %9s %9s %9s\n", "stage", "p50", "p90", "p99", "max", "mean");
  for (int s = 0; s < kStages; ++s) {
    double sum = 0.0;
    for (const double v : t[s]) sum += v;
    const double mean = t[s].empty() ? std::nan("") : sum / static_cast<double>(t[s].size());
    std::printf("%-26s %9.2f %9.2f %9.2f %9.2f %9.2f\n", names[s], pct(t[s], 50), pct(t[s], 90),
                pct(t[s], 99), pct(t[s], 100), mean);
  }
  if (list_frames > 0) {
    const std::vector<FrameLabel> label = frame_labels(fr);
    std::vector<std::size_t> order(fr.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::vector<double> key(fr.size());
    for (std::size_t i = 0; i < fr.size(); ++i) key[i] = pct(per[kWhole][i], 50);
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return key[a] > key[b]; });
    static const char* const kSet[] = {"clean", "noisy", "hard"};
    std::printf("\nslowest frames by median Pipeline::process time (us, median over %d rounds)\n",
                rounds);
    std::printf("%5s %-9s %-5s %3s %6s %6s %6s %4s %-12s %8s %8s %8s %8s %8s %8s %8s\n", "frame",
                "joint", "set", "#", "cols", "filled", "points", "segs", "status", "whole",
                "extract", "steep", "profile", "segment", "seam", "rest");
    const int n = std::min(list_frames, static_cast<int>(fr.size()));
    for (int k = 0; k < n; ++k) {
      const std::size_t i = order[static_cast<std::size_t>(k)];
      const FrameLabel& l = label[i];
      const Met& mt = met[i];
      std::printf("%5zu %-9s %-5s %3d %6d %6d %6d %4d %-12s", i,
                  std::string(to_string(fr[i].joint)).c_str(), l.set >= 0 ? kSet[l.set] : "?",
                  l.index, mt.extracted, mt.filled, mt.points, mt.segments,
                  std::string(to_string(mt.status)).c_str());
      for (const int s : {kWhole, kExtract, kSteep, kProfile, kSegment, kSeam, kRest})
        std::printf(" %8.2f", pct(per[s][i], 50));
      std::printf("\n");
    }
  }
  std::printf("(checksum %.6f)\n", sink);
  return 0;
}

// --digest: everything downstream of the stripe, bit for bit.
void put(std::FILE* out, double v) {
  std::fprintf(out, " %a", v);
}
void put(std::FILE* out, const Eigen::Vector2d& v) {
  put(out, v.x());
  put(out, v.y());
}

int run_digest(const char* path) {
  std::FILE* out = std::fopen(path, "w");
  if (!out) {
    std::fprintf(stderr, "vision_stages: cannot write %s\n", path);
    return 1;
  }
  std::vector<Frame> all;
  for (const std::uint64_t seed : kDigestSeeds) {
    std::vector<Frame> f = frames(seed, kDigestFramesPerCase, false);
    all.insert(all.end(), f.begin(), f.end());
  }
  for (int mi = 0; mi < kStripeMethodCount; ++mi) {
    Stages st(static_cast<StripeMethod>(mi));
    for (std::size_t i = 0; i < all.size(); ++i) {
      const Frame& f = all[i];
      Pipeline& p = *st.pipes[static_cast<std::size_t>(f.joint)];
      PipelineDetail d(p);
      for (int w = 0; w < 2; ++w) {
        // With a window: centred 0.3 mm beside the windowless seam, with a
        // gap prior (butt) and a root prior (v_groove).
        SeamWindow win;
        const SeamMeasurement free = p.process(f.image, f.roi);
        win.center_y_mm = free.p_S.y() + 0.3;
        win.half_width_mm = 1.5;
        win.expected_gap_mm = std::max(free.gap_mm, 0.0);
        win.center_sigma_mm = 0.05;
        win.expected_root_height_mm = 0.2;
        win.root_height_sigma_mm = 0.05;
        win.frame_root_sigma_mm = 0.03;
        const SeamMeasurement m = p.process(f.image, f.roi, &d, w ? &win : nullptr);
        std::fprintf(out, "%d %zu %d status %d", mi, i, w, static_cast<int>(m.status));
        put(out, m.p_S.x());
        put(out, m.p_S.y());
        put(out, m.p_S.z());
        put(out, m.alpha_rad);
        put(out, m.gap_mm);
        put(out, m.mismatch_mm);
        put(out, m.width_mm);
        put(out, m.quality);
        put(out, m.column);
        const Profile& pr = d.profile;
        std::fprintf(out, " profile %d", pr.count);
        std::uint64_t h = 1469598103934665603ULL;  // FNV-1a over the profile's values
        const auto mix = [&](const void* data, std::size_t bytes) {
          const auto* b = static_cast<const unsigned char*>(data);
          for (std::size_t k = 0; k < bytes; ++k) h = (h ^ b[k]) * 1099511628211ULL;
        };
        const auto n = static_cast<std::size_t>(pr.count);
        mix(pr.x_mm.data(), n * sizeof(double));
        mix(pr.y_mm.data(), n * sizeof(double));
        mix(pr.z_mm.data(), n * sizeof(double));
        mix(pr.column.data(), n * sizeof(float));
        mix(pr.row_px.data(), n * sizeof(float));
        mix(pr.peak.data(), n * sizeof(float));
        mix(pr.width_px.data(), n * sizeof(float));
        mix(pr.roi_cut.data(), n);
        std::fprintf(out, " %016llx", static_cast<unsigned long long>(h));
        h = 1469598103934665603ULL;  // the reflection marks (mark_reflection_runs), apart
        mix(pr.reflection.data(), n);
        std::fprintf(out, " reflection %016llx", static_cast<unsigned long long>(h));
        const SegmentList& sl = d.segments;
        std::fprintf(out, " segments %d", sl.count);
        for (int s = 0; s < sl.count; ++s) {
          const Segment& g = sl.seg[static_cast<std::size_t>(s)];
          std::fprintf(out, " [%d %d %d", g.first, g.last, g.chain);
          put(out, g.centroid);
          put(out, g.dir);
          put(out, g.rms_mm);
          put(out, g.max_dev_mm);
          put(out, g.start);
          put(out, g.end);
          std::fprintf(out, "]");
        }
        const SeamFeatures& sf = d.features;
        std::fprintf(out, " features %d %d %d %d %d", sf.seg_count, sf.seg[0], sf.seg[1], sf.seg[2],
                     sf.seg[3]);
        put(out, sf.point_yz);
        put(out, sf.edge_a);
        put(out, sf.edge_b);
        for (const double v :
             {sf.q_fit, sf.q_support, sf.q_geometry, sf.q_unique, sf.q_coverage, sf.q_direction,
              sf.alpha_sigma_deg, sf.coverage, sf.rms_mm, sf.scatter_mm, sf.edge_missing_columns,
              sf.gap_clutter_points, sf.misfit_mm, sf.runner_up_ratio, sf.hidden_gap_mm,
              sf.root_height_mm})
          put(out, v);
        std::fprintf(out, " %d%d%d%d%d\n", sf.gap_from_track, sf.gap_wall, sf.root_from_track,
                     sf.root_against_track, sf.end_cut_by_roi);
      }
    }
  }
  std::fclose(out);
  std::printf("digest of %zu frames x %d methods x 2 written to %s\n", all.size(),
              kStripeMethodCount, path);
  return 0;
}

}  // namespace
}  // namespace seamtrack::vision

int main(int argc, char** argv) {
  if (argc == 3 && std::strcmp(argv[1], "--digest") == 0)
    return seamtrack::vision::run_digest(argv[2]);
  if (argc >= 2 && argc <= 3 && std::strcmp(argv[1], "--frames") == 0) {
    const int n = argc == 3 ? std::atoi(argv[2]) : 1 << 30;
    if (n <= 0) {
      std::fprintf(stderr, "vision_stages: --frames takes a positive count\n");
      return 2;
    }
    return seamtrack::vision::run_timing(n);
  }
  if (argc != 1) {
    std::fprintf(stderr, "usage: vision_stages [--digest FILE | --frames [N]]\n");
    return 2;
  }
  return seamtrack::vision::run_timing(0);
}
