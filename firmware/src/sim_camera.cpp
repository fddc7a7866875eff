#include "seamtrack/firmware/sim_camera.hpp"

#include <time.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <vector>

#include "seamtrack/firmware/sim_pose_channel.hpp"
#include "seamtrack/net/udp.hpp"

namespace seamtrack::firmware {

Transform sim_T_B_S(const SimCameraOptions& o, double t_ns) {
  const double t_s = t_ns * 1e-9;
  const double x = o.motion.speed_mm_s * t_s;
  double y = 0.0;
  if (o.motion.weave_amplitude_mm != 0.0 && o.motion.weave_period_s > 0.0) {
    // fmod keeps the phase exact for the large t of CLOCK_MONOTONIC.
    const double phase = std::fmod(t_s, o.motion.weave_period_s) / o.motion.weave_period_s;
    y = o.motion.weave_amplitude_mm * std::sin(2.0 * std::numbers::pi * phase);
  }
  Transform move = Transform::Identity();
  move.translation() = Eigen::Vector3d(x, y, 0.0);
  return o.scenario.T_B_S * move;
}

namespace {

// How often the camera looks again while it waits for the simulator's poses.
constexpr Nanos kPosePollNs = 100 * kNanosPerMicro;

CameraInfo sim_info(const SensorModel& sensor, int cv_type, net::CameraBackend backend,
                    std::string id) {
  CameraInfo info;
  info.backend = backend;
  info.id = std::move(id);
  info.image = sensor.image;
  info.cv_type = cv_type;
  return info;
}

class SimCamera final : public Camera {
 public:
  SimCamera(const SensorModel& sensor, const SimCameraOptions& options)
      : sensor_(sensor),
        options_(options),
        timing_(options.timing),
        renderer_(make_renderer(options.initial.roi)),
        info_(sim_info(sensor, renderer_->image_type(), net::CameraBackend::kSim,
                       "sim:" + options.scenario.name)),
        settings_(options.initial) {
    if (const std::string why = check_roi(settings_.roi, info_); !why.empty()) {
      throw std::runtime_error("camera: " + why);
    }
    if (options_.spatter_fraction > 0.0) spatter_renderer_ = make_renderer(settings_.roi, true);
    if (!options_.pose_channel.empty()) {
      std::string why;
      poses_ = PoseChannelReader::open(options_.pose_channel, &why);
      if (!poses_) throw std::runtime_error("camera.sim.pose_channel: " + why);
    }
    refresh_static();
  }
  ~SimCamera() override {
    if (options_.faults.any()) {
      static constexpr std::array<const char*, kFaultKinds> kNames = {"missing", "late", "corrupt",
                                                                      "wrong_size", "camera_gone"};
      std::fprintf(stderr, "sim camera: injected faults:");
      for (std::size_t i = 0; i < kFaultKinds; ++i) {
        std::fprintf(stderr, " %s %llu", kNames[i],
                     static_cast<unsigned long long>(faults_[i].load(std::memory_order_relaxed)));
      }
      std::fprintf(stderr, "\n");
    }
    std::uint64_t total = 0;
    for (const auto& c : pose_failures_) total += c.load(std::memory_order_relaxed);
    if (total == 0) return;
    std::fprintf(stderr, "sim camera: %llu frames without the simulator's pose:",
                 static_cast<unsigned long long>(total));
    for (std::size_t i = 1; i < pose_failures_.size(); ++i) {
      const auto n = pose_failures_[i].load(std::memory_order_relaxed);
      if (n > 0) {
        std::fprintf(stderr, " %llu %s;", static_cast<unsigned long long>(n),
                     std::string(to_string(static_cast<PoseLookup>(i))).c_str());
      }
    }
    std::fprintf(stderr, "\n");
  }

  const CameraInfo& info() const override { return info_; }
  const CameraSettings& settings() const override { return settings_; }

  std::string configure(const CameraSettings& s) override {
    if (std::string why = check_roi(s.roi, info_); !why.empty()) return why;
    if (s.exposure_ns < info_.exposure_min_ns || s.exposure_ns > info_.exposure_max_ns) {
      return "exposure out of range";
    }
    if (!(s.roi == settings_.roi)) {
      try {
        renderer_ = make_renderer(s.roi);
        if (options_.spatter_fraction > 0.0) spatter_renderer_ = make_renderer(s.roi, true);
      } catch (const std::exception& e) {
        return e.what();
      }
    }
    settings_ = s;
    refresh_static();
    return {};
  }

  CameraStatus start(std::uint64_t frame, Nanos t_rx_ns, Nanos* t_start_ns) override {
    frame_ = frame;
    const SimFaults& f = options_.faults;
    if (f.gone_at_frame > 0) {
      const Nanos t =
          options_.timing.pace == Pace::kVirtual ? t_rx_ns : net::clock_now_ns(CLOCK_MONOTONIC);
      if (frame >= f.gone_at_frame && gone_since_ < 0) gone_since_ = t;
      if (gone_since_ >= 0 && t < gone_since_ + f.gone_for_ns) {
        count_fault(kFaultGone);
        *t_start_ns = 0;
        return CameraStatus::kError;
      }
    }
    t_start_ = timing_.start(t_rx_ns, settings_.exposure_ns);
    *t_start_ns = t_start_;
    return CameraStatus::kOk;
  }

  CameraStatus wait_frame(cv::Mat& image, Nanos* t_ready_ns) override {
    const SimFaults& f = options_.faults;
    const auto hit = [this](std::uint64_t every) { return every > 0 && frame_ % every == 0; };
    if (hit(f.missing_every) || (hit(f.late_every) && f.late_ns > f.frame_timeout_ns)) {
      count_fault(hit(f.missing_every) ? kFaultMissing : kFaultLate);
      const Nanos given_up = timing_.readout_end(t_start_, settings_.roi) + f.frame_timeout_ns;
      timing_.sleep_until(given_up);
      *t_ready_ns = given_up;
      return CameraStatus::kTimeout;
    }
    if (hit(f.wrong_size_every)) {
      count_fault(kFaultWrongSize);
      const Nanos t_ready = timing_.readout_end(t_start_, settings_.roi);
      timing_.sleep_until(t_ready);
      *t_ready_ns = t_ready;
      return CameraStatus::kError;
    }
    const CameraStatus st = deliver(image, t_ready_ns, hit(f.late_every) ? f.late_ns : 0);
    if (st == CameraStatus::kOk && hit(f.corrupt_every)) {
      count_fault(kFaultCorrupt);
      image.setTo(cv::Scalar(255));
      return CameraStatus::kError;
    }
    if (st == CameraStatus::kOk && hit(f.late_every)) count_fault(kFaultLate);
    return st;
  }

 private:
  enum Fault : std::size_t {
    kFaultMissing,
    kFaultLate,
    kFaultCorrupt,
    kFaultWrongSize,
    kFaultGone,
    kFaultKinds
  };
  void count_fault(Fault f) { faults_[f].fetch_add(1, std::memory_order_relaxed); }

  CameraStatus deliver(cv::Mat& image, Nanos* t_ready_ns, Nanos late_ns) {
    if (options_.static_content) {
      static_image_.copyTo(image);
    } else if (poses_) {
      const CameraStatus st = render_from_channel(image);
      if (st != CameraStatus::kOk) {
        *t_ready_ns = net::clock_now_ns(CLOCK_MONOTONIC);
        return st;
      }
    } else {
      sim::Renderer& r = frame_renderer();
      r.set_frame_index(frame_);
      const double t_start = static_cast<double>(t_start_);
      const bool zero = options_.timing.zero_readout;
      // The renderer passes each column's offset from t_start; in zero-readout
      // mode every column is sampled at t_start.
      r.render_into(
          [this, t_start, zero](double col_offset_ns) {
            return sim_T_B_S(options_, t_start + (zero ? 0.0 : col_offset_ns));
          },
          image);
    }
    const Nanos t_ready = timing_.readout_end(t_start_, settings_.roi) + late_ns;
    timing_.sleep_until(t_ready);
    *t_ready_ns = t_ready;
    return CameraStatus::kOk;
  }

  // The frame's poses from the simulator's channel: wait (bounded) until it
  // covers the last column, then every column's pose by interpolation.
  CameraStatus render_from_channel(cv::Mat& image) {
    const bool zero = options_.timing.zero_readout;
    const Nanos t_last = zero ? t_start_ : timing_.readout_end(t_start_, settings_.roi);
    const Nanos deadline = net::clock_now_ns(CLOCK_MONOTONIC) + options_.pose_wait_ns;
    for (;;) {
      Nanos t_newest = 0;
      const PoseLookup r = poses_->newest(&t_newest);
      if (r == PoseLookup::kOk && t_newest >= t_last) break;
      if (net::clock_now_ns(CLOCK_MONOTONIC) >= deadline) {
        const PoseLookup why = r == PoseLookup::kOk ? PoseLookup::kNotYet : r;
        pose_failures_[static_cast<std::size_t>(why)].fetch_add(1, std::memory_order_relaxed);
        return why == PoseLookup::kNotYet ? CameraStatus::kTimeout : CameraStatus::kError;
      }
      const timespec ts{0, static_cast<long>(kPosePollNs)};
      nanosleep(&ts, nullptr);
    }
    frame_lookup_ = PoseLookup::kOk;
    sim::Renderer& rend = frame_renderer();
    rend.set_frame_index(frame_);
    // Captures only `this` (fits std::function's local storage: no allocation).
    rend.render_into(
        [this](double col_offset_ns) {
          const double t =
              static_cast<double>(t_start_) + (options_.timing.zero_readout ? 0.0 : col_offset_ns);
          const PoseLookup r = poses_->at(t, &last_pose_);
          if (r != PoseLookup::kOk && frame_lookup_ == PoseLookup::kOk) frame_lookup_ = r;
          return last_pose_;
        },
        image);
    if (frame_lookup_ != PoseLookup::kOk) {
      pose_failures_[static_cast<std::size_t>(frame_lookup_)].fetch_add(1,
                                                                        std::memory_order_relaxed);
      return frame_lookup_ == PoseLookup::kNotYet ? CameraStatus::kTimeout : CameraStatus::kError;
    }
    return CameraStatus::kOk;
  }

  // spatter: the same scene with the renderer's weld spatter (the frames
  // chosen by spatter_fraction).
  // The renderer of this frame: with spatter for a seeded fraction of the
  // frames (a hash of the frame number, repeatable).
  sim::Renderer& frame_renderer() {
    if (!spatter_renderer_) return *renderer_;
    std::uint64_t x = (frame_ + 0x5BA77E5ull) * 0x9E3779B97F4A7C15ull;
    x ^= x >> 31;
    x *= 0xBF58476D1CE4E5B9ull;
    x ^= x >> 29;
    const double u = static_cast<double>(x >> 11) * 0x1.0p-53;
    return u < options_.spatter_fraction ? *spatter_renderer_ : *renderer_;
  }

  std::unique_ptr<sim::Renderer> make_renderer(const Roi& roi, bool spatter = false) const {
    sim::Scenario sc = options_.scenario;
    sc.options.roi = roi;
    if (spatter) sc.options.artefacts.spatter.enabled = true;
    return std::make_unique<sim::Renderer>(sensor_, sc);
  }

  void refresh_static() {
    if (!options_.static_content) return;
    renderer_->set_sensor_pose(options_.scenario.T_B_S);
    renderer_->render_into(static_image_);
  }

  SensorModel sensor_;
  SimCameraOptions options_;
  SimTiming timing_;
  std::unique_ptr<sim::Renderer> renderer_;
  std::unique_ptr<sim::Renderer> spatter_renderer_;  // spatter_fraction > 0 only
  CameraInfo info_;
  CameraSettings settings_;
  cv::Mat static_image_;
  std::uint64_t frame_ = 0;
  Nanos t_start_ = 0;
  std::unique_ptr<PoseChannelReader> poses_;
  Transform last_pose_ = Transform::Identity();
  PoseLookup frame_lookup_ = PoseLookup::kOk;
  std::array<std::atomic<std::uint64_t>, 5> pose_failures_{};  // per PoseLookup
  std::array<std::atomic<std::uint64_t>, kFaultKinds> faults_{};
  Nanos gone_since_ = -1;  // start of the camera's absence (faults.gone_at_frame)
};

// File names in natural order: runs of digits compare as numbers, so
// frame2.png plays before frame10.png (as `ls -v` lists them); equal numbers
// with more leading zeros, and then the plain character order, break ties.
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  const auto digit = [](char c) { return c >= '0' && c <= '9'; };
  while (i < a.size() && j < b.size()) {
    if (digit(a[i]) && digit(b[j])) {
      std::size_t i0 = i, j0 = j;
      while (i0 < a.size() && a[i0] == '0') ++i0;
      while (j0 < b.size() && b[j0] == '0') ++j0;
      std::size_t i1 = i0, j1 = j0;
      while (i1 < a.size() && digit(a[i1])) ++i1;
      while (j1 < b.size() && digit(b[j1])) ++j1;
      // The longer run of significant digits is the larger number.
      if (i1 - i0 != j1 - j0) return i1 - i0 < j1 - j0;
      const int c = a.compare(i0, i1 - i0, b, j0, j1 - j0);
      if (c != 0) return c < 0;
      if (i1 - i != j1 - j) return i1 - i < j1 - j;  // fewer leading zeros first
      i = i1;
      j = j1;
      continue;
    }
    if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
    ++i;
    ++j;
  }
  return a.size() - i < b.size() - j;
}

class ReplayCamera final : public Camera {
 public:
  ReplayCamera(const SensorModel& sensor, const ReplayCameraOptions& options)
      : options_(options), timing_(options.timing), settings_(options.initial) {
    std::vector<std::filesystem::path> files;
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(options.folder, ec)) {
      if (e.path().extension() == ".png") files.push_back(e.path());
    }
    if (ec) throw std::runtime_error(options.folder.string() + ": " + ec.message());
    if (files.empty()) throw std::runtime_error(options.folder.string() + ": no .png images");
    if (files.size() > kMaxReplayImages) {
      throw std::runtime_error(options.folder.string() + ": more than " +
                               std::to_string(kMaxReplayImages) + " images");
    }
    std::sort(files.begin(), files.end(),
              [](const std::filesystem::path& x, const std::filesystem::path& y) {
                return natural_less(x.filename().string(), y.filename().string());
              });
    int type = -1;
    for (const auto& f : files) {
      cv::Mat m = cv::imread(f.string(), cv::IMREAD_UNCHANGED);
      if (m.empty()) throw std::runtime_error(f.string() + ": cannot be read as an image");
      if (m.channels() != 1 || (m.depth() != CV_8U && m.depth() != CV_16U)) {
        throw std::runtime_error(f.string() + ": not an 8 or 16 bit grey image");
      }
      if (m.cols != sensor.image.width || m.rows != sensor.image.height) {
        throw std::runtime_error(f.string() + ": " + std::to_string(m.cols) + " x " +
                                 std::to_string(m.rows) + " px, the sensor is " +
                                 std::to_string(sensor.image.width) + " x " +
                                 std::to_string(sensor.image.height) + " (full frame expected)");
      }
      if (type >= 0 && m.type() != type) {
        throw std::runtime_error(f.string() + ": bit depth differs from the first image");
      }
      type = m.type();
      images_.push_back(std::move(m));
    }
    info_ = sim_info(sensor, type, net::CameraBackend::kReplay, options.folder.string());
    if (const std::string why = check_roi(settings_.roi, info_); !why.empty()) {
      throw std::runtime_error("camera: " + why);
    }
  }

  const CameraInfo& info() const override { return info_; }
  const CameraSettings& settings() const override { return settings_; }
  std::string configure(const CameraSettings& s) override {
    if (std::string why = check_roi(s.roi, info_); !why.empty()) return why;
    settings_ = s;
    return {};
  }
  CameraStatus start(std::uint64_t, Nanos t_rx_ns, Nanos* t_start_ns) override {
    t_start_ = timing_.start(t_rx_ns, settings_.exposure_ns);
    *t_start_ns = t_start_;
    return CameraStatus::kOk;
  }
  CameraStatus wait_frame(cv::Mat& image, Nanos* t_ready_ns) override {
    if (next_ >= images_.size()) {
      if (!options_.loop) return CameraStatus::kError;
      next_ = 0;
    }
    const Roi& r = settings_.roi;
    images_[next_++](cv::Rect(r.x, r.y, r.width, r.height)).copyTo(image);
    const Nanos t_ready = timing_.readout_end(t_start_, r);
    timing_.sleep_until(t_ready);
    *t_ready_ns = t_ready;
    return CameraStatus::kOk;
  }

 private:
  ReplayCameraOptions options_;
  SimTiming timing_;
  CameraInfo info_;
  CameraSettings settings_;
  std::vector<cv::Mat> images_;
  std::size_t next_ = 0;
  Nanos t_start_ = 0;
};

}  // namespace

std::unique_ptr<Camera> make_sim_camera(const SensorModel& sensor,
                                        const SimCameraOptions& options) {
  return std::make_unique<SimCamera>(sensor, options);
}

std::unique_ptr<Camera> make_replay_camera(const SensorModel& sensor,
                                           const ReplayCameraOptions& options) {
  return std::make_unique<ReplayCamera>(sensor, options);
}

}  // namespace seamtrack::firmware
