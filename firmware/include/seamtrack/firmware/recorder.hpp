// The recorder (firmware/doc/live-view.md, "The recorder"): the last N frames
// with their RESULTs in a ring preallocated by the constructor, written out on
// request to a folder that the `replay` camera and `seamtrack process` read
// back.
//
// record() runs on the daemon's vision thread, after the RESULT is sent: it
// copies the frame's ROI pixels and its RESULT into the oldest slot (each slot
// holds a full frame; one block for all, allocated and touched by the
// constructor, so that the daemon's start() locks it), and never
// allocates, locks or waits. Each slot has an atomic state (free, being
// written, held by a dump): record() takes its slot with one compare-exchange
// and, when a dump holds it, skips the frame (counted in skipped()) instead of
// waiting.
//
// A dump runs on the recorder's own thread (created by the first dump
// request, at the requester's scheduling, so that its stack is not among
// the memory the daemon locks at start): it
// holds every slot (waiting, on its own thread, only for a record() in
// progress to finish its copy), writes the frames oldest first and releases
// each slot once written; the oldest slot is the one record() fills next, so
// recording resumes after the first frame is on disk.
//
// A dump folder (DumpOutcome::folder, under RecorderConfig::folder):
//  - frame-NNNNNNNNNN.png: each frame with an image, full frame (the ROI's
//    pixels at their place, zero elsewhere), 8 or 16 bit as the camera gave it;
//    the replay camera plays them in name order;
//  - frame-NNNNNNNNNN.json beside it: {"roi": {x, y, width, height},
//    "bit_depth", "joint", "stripe_method", "preset_id", "result"} (the sidecar
//    `seamtrack process` reads the ROI and bit depth from);
//  - results.jsonl: one line per recorded frame, oldest first: the RESULT as
//    /api/status shows it (result_to_json) with "image" (the PNG's name, or
//    null when the camera gave none), "joint" and "stripe_method".
// It is written under NAME.partial and renamed to NAME when complete.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <thread>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/core/time.hpp"
#include "seamtrack/firmware/daemon_config.hpp"
#include "seamtrack/net/protocol.hpp"
#include "seamtrack/vision/stripe.hpp"

namespace seamtrack::firmware {

// A RESULT as JSON (the live view's /api/status and the recorder's files):
// NaN as null, every field of PROTOCOL.md's RESULT that the user reads.
nlohmann::json result_to_json(const net::Result& r);

// What record() keeps of a frame besides its pixels.
struct RecordedFrame {
  net::Result result;  // exactly the RESULT sent
  Roi roi;
  JointType joint = JointType::kButt;
  vision::StripeMethod method = vision::StripeMethod::kGaussian;
  bool has_image = false;  // false: the camera gave none (camera_error, camera_timeout)
};

struct DumpOutcome {
  bool ok = false;
  std::filesystem::path folder;  // the complete dump (ok)
  std::size_t frames = 0;        // lines in results.jsonl
  std::size_t images = 0;        // PNGs written
  std::string error;             // !ok: what failed (the path and the reason)
};

class Recorder {
 public:
  // `config.frames` > 0 slots of `full_frame` pixels of `cv_type` (CV_8UC1 or
  // CV_16UC1). Throws std::runtime_error naming recorder.folder when it
  // cannot be created.
  Recorder(const RecorderConfig& config, ImageSize full_frame, int cv_type);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // Vision thread only. `image`: the ROI's pixels (meta.roi's size, cv_type),
  // ignored unless meta.has_image.
  void record(const cv::Mat& image, const RecordedFrame& meta) noexcept;

  // Any thread. Asks the recorder's thread for a dump of the ring as it is
  // now; false when a dump is already queued or running (that one will
  // cover the frames).
  bool request_dump();
  // Any thread: a dump, waited for up to `timeout_ns`; the outcome of this
  // dump or of the one in progress when it was called. !ok with the reason
  // on a write failure or a timeout.
  DumpOutcome dump(Nanos timeout_ns);

  std::size_t capacity() const { return slots_.size(); }
  std::size_t bytes_per_slot() const { return slot_bytes_; }
  std::uint64_t recorded() const { return recorded_.load(std::memory_order_relaxed); }
  std::uint64_t skipped() const { return skipped_.load(std::memory_order_relaxed); }
  std::uint64_t dumps() const;
  bool dumping() const;
  DumpOutcome last_dump() const;
  const std::filesystem::path& folder() const { return config_.folder; }

 private:
  static constexpr std::uint8_t kFree = 0;
  static constexpr std::uint8_t kWriting = 1;
  static constexpr std::uint8_t kHeld = 2;
  struct Slot {
    std::atomic<std::uint8_t> state{kFree};
    std::uint64_t order = 0;  // 1, 2, ... per recorded frame; 0: empty
    RecordedFrame meta;
    std::uint8_t* pixels = nullptr;  // full-frame capacity in pool_, ROI rows packed
  };

  void run();
  void start_thread_locked();  // mutex_ held
  DumpOutcome write_dump();

  RecorderConfig config_;
  ImageSize full_;
  int cv_type_;
  std::size_t slot_bytes_;
  std::vector<std::uint8_t> pool_;
  std::vector<Slot> slots_;
  std::size_t head_ = 0;  // vision thread: the slot record() fills next (the oldest)
  std::uint64_t next_order_ = 1;
  std::atomic<std::uint64_t> recorded_{0};
  std::atomic<std::uint64_t> skipped_{0};

  // The recorder thread's side; the vision thread never touches these.
  mutable std::mutex mutex_;
  std::condition_variable wake_, done_;
  bool stop_ = false;
  std::uint64_t requested_ = 0;  // dumps asked for
  std::uint64_t completed_ = 0;  // dumps finished (ok or not)
  bool busy_ = false;
  DumpOutcome last_;
  std::thread thread_;
};

}  // namespace seamtrack::firmware
