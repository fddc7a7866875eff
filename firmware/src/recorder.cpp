// seamtrackd's recorder: the ring the vision thread fills, the thread that
// writes dumps.
#include "seamtrack/firmware/recorder.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <system_error>

namespace seamtrack::firmware {

namespace {

nlohmann::json num(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

// "frame-0000000042": ten digits, so that name order (the replay camera's
// natural order, `seamtrack process`'s plain sort) is frame order.
std::string frame_name(std::uint64_t frame) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "frame-%010llu", static_cast<unsigned long long>(frame));
  return buf;
}

// "dump-20270101T120000Z-f0000000042" (UTC wall time, the newest frame).
std::string dump_name(std::uint64_t newest_frame) {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::snprintf(buf, sizeof buf, "dump-%04d%02d%02dT%02d%02d%02dZ-f%010llu", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<unsigned long long>(newest_frame));
  return buf;
}

}  // namespace

nlohmann::json result_to_json(const net::Result& r) {
  return {{"frame", r.frame},
          {"status", std::string(net::to_string(static_cast<net::ResultStatus>(r.status)))},
          {"status_code", r.status},
          {"joint", std::string(to_string(static_cast<JointType>(r.joint)))},
          {"p_S_mm", {num(r.p_S_mm[0]), num(r.p_S_mm[1]), num(r.p_S_mm[2])}},
          {"alpha_rad", num(r.alpha_rad)},
          {"gap_mm", num(r.gap_mm)},
          {"mismatch_mm", num(r.mismatch_mm)},
          {"width_mm", num(r.width_mm)},
          {"quality", num(r.quality)},
          {"column_px", num(r.column_px)},
          {"roi", {r.roi_x, r.roi_y, r.roi_width, r.roi_height}},
          {"preset_id", r.preset_id},
          {"missed_triggers", r.missed_triggers},
          {"t_rx_ns", r.t_rx_ns},
          {"t_tx_ns", r.t_tx_ns},
          {"start_offset_ns", r.start_offset_ns},
          {"seam_offset_ns", r.seam_offset_ns}};
}

Recorder::Recorder(const RecorderConfig& config, ImageSize full_frame, int cv_type)
    : config_(config),
      full_(full_frame),
      cv_type_(cv_type),
      slot_bytes_(static_cast<std::size_t>(full_frame.width) *
                  static_cast<std::size_t>(full_frame.height) * (cv_type == CV_16UC1 ? 2u : 1u)),
      slots_(static_cast<std::size_t>(std::max(config.frames, 1))) {
  if (cv_type != CV_8UC1 && cv_type != CV_16UC1)
    throw std::runtime_error("recorder: the camera's pixels are neither 8 nor 16 bit grey");
  std::error_code ec;
  std::filesystem::create_directories(config_.folder, ec);
  if (ec || !std::filesystem::is_directory(config_.folder, ec)) {
    throw std::runtime_error("recorder.folder: cannot create '" + config_.folder.string() +
                             "': " + (ec ? ec.message() : std::string("not a folder")));
  }
  // Every slot allocated and touched now (locked with the rest at start()).
  pool_.assign(slot_bytes_ * slots_.size(), 0);
  for (std::size_t i = 0; i < slots_.size(); ++i) slots_[i].pixels = pool_.data() + i * slot_bytes_;
}

void Recorder::start_thread_locked() {
  if (!thread_.joinable()) thread_ = std::thread([this] { run(); });
}

Recorder::~Recorder() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void Recorder::record(const cv::Mat& image, const RecordedFrame& meta) noexcept {
  Slot& s = slots_[head_];
  std::uint8_t expected = kFree;
  if (!s.state.compare_exchange_strong(expected, kWriting, std::memory_order_acquire,
                                       std::memory_order_relaxed)) {
    // A dump holds the oldest slot: this frame is not recorded.
    skipped_.store(skipped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    return;
  }
  s.meta = meta;
  const std::size_t px = cv_type_ == CV_16UC1 ? 2u : 1u;
  const std::size_t row_bytes = static_cast<std::size_t>(meta.roi.width) * px;
  const bool fits = meta.has_image && image.data != nullptr && image.type() == cv_type_ &&
                    image.cols == meta.roi.width && image.rows == meta.roi.height &&
                    row_bytes * static_cast<std::size_t>(image.rows) <= slot_bytes_;
  s.meta.has_image = fits;
  if (fits) {
    for (int y = 0; y < image.rows; ++y) {
      std::memcpy(s.pixels + static_cast<std::size_t>(y) * row_bytes, image.ptr(y), row_bytes);
    }
  }
  s.order = next_order_++;
  s.state.store(kFree, std::memory_order_release);
  head_ = head_ + 1 == slots_.size() ? 0 : head_ + 1;
  recorded_.store(recorded_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
}

bool Recorder::request_dump() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (requested_ > completed_) return false;
    ++requested_;
    start_thread_locked();
  }
  wake_.notify_all();
  return true;
}

DumpOutcome Recorder::dump(Nanos timeout_ns) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (requested_ == completed_) {
    ++requested_;
    start_thread_locked();
    wake_.notify_all();
  }
  const std::uint64_t want = requested_;
  const bool done = done_.wait_for(lock, std::chrono::nanoseconds(timeout_ns),
                                   [&] { return completed_ >= want; });
  if (!done) {
    DumpOutcome o;
    o.error = "the dump did not finish within " +
              std::to_string(static_cast<double>(timeout_ns) * 1e-9) + " s";
    return o;
  }
  return last_;
}

std::uint64_t Recorder::dumps() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return completed_;
}

bool Recorder::dumping() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return requested_ > completed_;
}

DumpOutcome Recorder::last_dump() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_;
}

void Recorder::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return stop_ || requested_ > completed_; });
    if (stop_) return;
    busy_ = true;
    lock.unlock();
    DumpOutcome o = write_dump();
    if (o.ok) {
      std::fprintf(stderr, "seamtrackd: recorder: %zu frames (%zu images) in %s\n", o.frames,
                   o.images, o.folder.c_str());
    } else {
      std::fprintf(stderr, "seamtrackd: recorder: dump failed: %s\n", o.error.c_str());
    }
    lock.lock();
    busy_ = false;
    last_ = std::move(o);
    completed_ = requested_;  // requests that came during this dump are covered by it
    done_.notify_all();
  }
}

DumpOutcome Recorder::write_dump() {
  namespace fs = std::filesystem;
  // Hold every slot; a record() in progress finishes its copy first.
  for (Slot& s : slots_) {
    for (;;) {
      std::uint8_t expected = kFree;
      if (s.state.compare_exchange_weak(expected, kHeld, std::memory_order_acquire,
                                        std::memory_order_relaxed))
        break;
      std::this_thread::yield();
    }
  }
  std::vector<Slot*> order;
  for (Slot& s : slots_) {
    if (s.order != 0) {
      order.push_back(&s);
    } else {
      s.state.store(kFree, std::memory_order_release);
    }
  }
  std::sort(order.begin(), order.end(),
            [](const Slot* a, const Slot* b) { return a->order < b->order; });
  std::size_t next = 0;  // slots before `next` are released
  const auto release_rest = [&] {
    for (; next < order.size(); ++next) order[next]->state.store(kFree, std::memory_order_release);
  };

  DumpOutcome o;
  const std::uint64_t newest = order.empty() ? 0 : order.back()->meta.result.frame;
  fs::path final_dir = config_.folder / dump_name(newest);
  for (int k = 2; fs::exists(final_dir) || fs::exists(final_dir.string() + ".partial"); ++k)
    final_dir = config_.folder / (dump_name(newest) + "-" + std::to_string(k));
  const fs::path dir = final_dir.string() + ".partial";
  std::error_code ec;
  if (!fs::create_directory(dir, ec)) {
    release_rest();
    o.error = dir.string() + ": cannot create: " + (ec ? ec.message() : "exists");
    return o;
  }
  std::ofstream lines(dir / "results.jsonl");
  cv::Mat full(full_.height, full_.width, cv_type_);
  const std::size_t px = cv_type_ == CV_16UC1 ? 2u : 1u;
  for (; next < order.size(); ++next) {
    Slot& s = *order[next];
    const RecordedFrame& m = s.meta;
    const std::string name = frame_name(m.result.frame);
    nlohmann::json line = result_to_json(m.result);
    line["joint"] = std::string(to_string(m.joint));
    line["stripe_method"] = std::string(vision::to_string(m.method));
    line["image"] = nullptr;
    if (m.has_image) {
      full.setTo(0);
      const std::size_t row_bytes = static_cast<std::size_t>(m.roi.width) * px;
      for (int y = 0; y < m.roi.height; ++y) {
        std::memcpy(full.ptr(m.roi.y + y) + static_cast<std::size_t>(m.roi.x) * px,
                    s.pixels + static_cast<std::size_t>(y) * row_bytes, row_bytes);
      }
      const fs::path png = dir / (name + ".png");
      bool written = false;
      try {
        written = cv::imwrite(png.string(), full);
      } catch (const cv::Exception& e) {
        o.error = png.string() + ": " + e.what();
      }
      if (!written) {
        release_rest();
        if (o.error.empty()) o.error = png.string() + ": cannot be written";
        return o;
      }
      nlohmann::json side = {
          {"roi",
           {{"x", m.roi.x}, {"y", m.roi.y}, {"width", m.roi.width}, {"height", m.roi.height}}},
          {"bit_depth", cv_type_ == CV_16UC1 ? 16 : 8},
          {"joint", std::string(to_string(m.joint))},
          {"stripe_method", std::string(vision::to_string(m.method))},
          {"preset_id", m.result.preset_id},
          {"result", result_to_json(m.result)}};
      std::ofstream sj(dir / (name + ".json"));
      sj << side.dump() << "\n";
      if (!sj) {
        release_rest();
        o.error = (dir / (name + ".json")).string() + ": cannot be written";
        return o;
      }
      line["image"] = name + ".png";
      ++o.images;
    }
    s.state.store(kFree, std::memory_order_release);  // record() may fill it again
    lines << line.dump() << "\n";
    ++o.frames;
  }
  lines.close();
  if (!lines) {
    o.error = (dir / "results.jsonl").string() + ": cannot be written";
    return o;
  }
  fs::rename(dir, final_dir, ec);
  if (ec) {
    o.error = final_dir.string() + ": cannot rename " + dir.string() + ": " + ec.message();
    return o;
  }
  o.ok = true;
  o.folder = final_dir;
  return o;
}

}  // namespace seamtrack::firmware
