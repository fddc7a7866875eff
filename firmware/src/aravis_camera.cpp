#include "seamtrack/firmware/aravis_camera.hpp"

#include <arv.h>
#include <time.h>

#include <cstring>
#include <mutex>
#include <stdexcept>
#include <vector>

#include "seamtrack/net/udp.hpp"
#include "seamtrack/sim/render.hpp"

namespace seamtrack::firmware {

namespace {

void check(GError* err, const char* what) {
  if (err != nullptr) {
    std::string msg = std::string("aravis: ") + what + ": " + err->message;
    g_clear_error(&err);
    throw std::runtime_error(msg);
  }
}

std::string take_error(GError*& err, const char* what) {
  std::string msg = std::string(what) + ": " + (err != nullptr ? err->message : "failed");
  g_clear_error(&err);
  return msg;
}

// The capacity of the stream buffers this backend allocates, attached to
// each as its user data. Aravis 0.8.26's in-process fake stream reports a
// size of 0 for its buffers (arv_buffer_get_data and the image part alike),
// both to the fill pattern and to the consumer; the tag says how much the
// buffer really holds. The magic keeps a foreign user data pointer (the GigE
// fake camera's own buffers) from being read as a tag.
struct BufferTag {
  static constexpr std::uint32_t kMagic = 0x53544247;  // "GBTS"
  std::uint32_t magic = kMagic;
  std::size_t capacity = 0;
};

// The usable size of a buffer: what Aravis says, or the tag's capacity
// when Aravis says 0.
std::size_t buffer_size(ArvBuffer* buffer, std::size_t reported) {
  if (reported != 0) return reported;
  const auto* tag = static_cast<const BufferTag*>(arv_buffer_get_user_data(buffer));
  return tag != nullptr && tag->magic == BufferTag::kMagic ? tag->capacity : 0;
}

}  // namespace

class FakeFill {
 public:
  FakeFill(ArvFakeCamera* fake, const SensorModel& sensor, const sim::Scenario& scenario)
      : fake_(fake), sensor_(sensor), scenario_(scenario) {}

  // Runs in the fake camera's own thread.
  void fill(ArvBuffer* buffer) {
    std::lock_guard<std::mutex> lock(mutex_);
    // The region comes from the fake camera's registers: the buffer's image
    // parts are described only after the fill.
    guint32 x = 0, y = 0, w = 0, h = 0;
    arv_fake_camera_read_register(fake_, ARV_FAKE_CAMERA_REGISTER_X_OFFSET, &x);
    arv_fake_camera_read_register(fake_, ARV_FAKE_CAMERA_REGISTER_Y_OFFSET, &y);
    arv_fake_camera_read_register(fake_, ARV_FAKE_CAMERA_REGISTER_WIDTH, &w);
    arv_fake_camera_read_register(fake_, ARV_FAKE_CAMERA_REGISTER_HEIGHT, &h);
    const Roi roi{static_cast<int>(x), static_cast<int>(y), static_cast<int>(w),
                  static_cast<int>(h)};
    size_t size = 0;
    auto* data = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, &size)));
    if (data == nullptr) return;
    size = buffer_size(buffer, size);
    // A buffer of the GigE Vision fake camera itself (no tag): it allocates
    // them with the fake camera's payload size.
    if (size == 0) size = arv_fake_camera_get_payload(fake_);
    const std::size_t need =
        static_cast<std::size_t>(roi.width) * static_cast<std::size_t>(roi.height);
    if (roi.width <= 0 || roi.height <= 0 || size < need) return;
    if (!renderer_ || !(roi == roi_)) {
      roi_ = roi;
      renderer_.reset();
      image_.release();
      if (roi.inside(sensor_.image)) {
        try {
          sim::Scenario sc = scenario_;
          sc.options.roi = roi;
          renderer_ = std::make_unique<sim::Renderer>(sensor_, sc);
          renderer_->render_into(image_);
        } catch (const std::exception&) {
          renderer_.reset();
        }
      }
    }
    if (!renderer_ || image_.type() != CV_8UC1) {
      std::memset(data, 0, need);  // outside the modelled sensor: dark
      return;
    }
    for (int r = 0; r < roi.height; ++r) {
      std::memcpy(data + static_cast<std::size_t>(r) * static_cast<std::size_t>(roi.width),
                  image_.ptr(r), static_cast<std::size_t>(roi.width));
    }
    ++filled_;
  }
  std::uint64_t filled() const { return filled_; }

 private:
  std::mutex mutex_;  // the fake camera's thread only; never on the daemon's path
  ArvFakeCamera* fake_;
  SensorModel sensor_;
  sim::Scenario scenario_;
  std::unique_ptr<sim::Renderer> renderer_;
  Roi roi_;
  cv::Mat image_;
  std::uint64_t filled_ = 0;
};

namespace {

void fill_trampoline(ArvBuffer* buffer, void* data, guint32, guint32, ArvPixelFormat) {
  static_cast<FakeFill*>(data)->fill(buffer);
}

class AravisCamera final : public Camera {
 public:
  explicit AravisCamera(const DaemonConfig& c) : cfg_(c.aravis), settings_(c.camera) {
    GError* err = nullptr;
    if (cfg_.enable_fake_interface) arv_enable_interface("Fake");
    cam_ = arv_camera_new(cfg_.device.c_str(), &err);
    check(err, ("open device '" + cfg_.device + "'").c_str());
    ArvDevice* dev = arv_camera_get_device(cam_);
    if (ARV_IS_FAKE_DEVICE(dev)) fake_ = arv_fake_device_get_fake_camera(ARV_FAKE_DEVICE(dev));
    if (fake_ != nullptr) {
      if (cfg_.fake_trigger_frequency_hz > 0.0) {
        arv_fake_camera_set_trigger_frequency(fake_, cfg_.fake_trigger_frequency_hz);
      }
      if (cfg_.fake_fill_render) fill_ = install_render_fill(fake_, c.sensor, c.sim.scenario);
    }
    gint sw = 0, sh = 0;
    arv_camera_get_sensor_size(cam_, &sw, &sh, &err);
    check(err, "SensorWidth/SensorHeight");
    if (sw < c.sensor.image.width || sh < c.sensor.image.height) {
      throw std::runtime_error("aravis: camera sensor " + std::to_string(sw) + " x " +
                               std::to_string(sh) + " is smaller than the sensor model's image " +
                               std::to_string(c.sensor.image.width) + " x " +
                               std::to_string(c.sensor.image.height));
    }
    info_.backend = net::CameraBackend::kAravis;
    info_.id =
        std::string(arv_camera_get_vendor_name(cam_, nullptr)
                        ? arv_camera_get_vendor_name(cam_, nullptr)
                        : "") +
        " " +
        (arv_camera_get_model_name(cam_, nullptr) ? arv_camera_get_model_name(cam_, nullptr) : "") +
        " (" + cfg_.device + ")";
    info_.image = c.sensor.image;
    info_.cv_type = CV_8UC1;
    double emin = 0, emax = 0;
    arv_camera_get_exposure_time_bounds(cam_, &emin, &emax, &err);
    if (err == nullptr) {
      info_.exposure_min_ns = static_cast<Nanos>(emin * 1e3);
      info_.exposure_max_ns = static_cast<Nanos>(emax * 1e3);
    } else {
      g_clear_error(&err);
    }
    arv_camera_set_pixel_format(cam_, ARV_PIXEL_FORMAT_MONO_8, &err);
    check(err, "PixelFormat Mono8");
    arv_camera_set_acquisition_mode(cam_, ARV_ACQUISITION_MODE_CONTINUOUS, &err);
    check(err, "AcquisitionMode Continuous");
    arv_camera_set_trigger(cam_, cfg_.trigger_source.c_str(), &err);
    check(err, ("TriggerMode On, TriggerSource " + cfg_.trigger_source).c_str());
    software_trigger_ = cfg_.trigger_source == "Software";
    if (const std::string why = check_roi(settings_.roi, info_); !why.empty()) {
      throw std::runtime_error("camera: " + why);
    }
    const std::string why = apply(settings_);
    if (!why.empty()) throw std::runtime_error("aravis: " + why);
  }

  ~AravisCamera() override {
    stop_stream();
    if (cam_ != nullptr) g_object_unref(cam_);
  }

  const CameraInfo& info() const override { return info_; }
  const CameraSettings& settings() const override { return settings_; }

  std::string configure(const CameraSettings& s) override {
    if (std::string why = check_roi(s.roi, info_); !why.empty()) return why;
    const CameraSettings old = settings_;
    std::string why = apply(s);
    if (!why.empty()) {
      apply(old);  // back to a working state
      return why;
    }
    return {};
  }

  CameraStatus start(std::uint64_t, Nanos t_rx_ns, Nanos* t_start_ns) override {
    // A frame already waiting predates this trigger (a frame the camera made
    // before its trigger mode took hold, or one that came after a timeout):
    // it must not be taken for this trigger's.
    if (stream_ == nullptr) return CameraStatus::kError;  // a restart failed: no stream
    while (ArvBuffer* stale = arv_stream_try_pop_buffer(stream_)) {
      arv_stream_push_buffer(stream_, stale);
      ++stale_frames_;
    }
    Nanos t0 = t_rx_ns;
    if (software_trigger_) {
      t0 = net::clock_now_ns(CLOCK_MONOTONIC);
      GError* err = nullptr;
      arv_camera_software_trigger(cam_, &err);
      if (err != nullptr) {
        g_clear_error(&err);
        return CameraStatus::kError;
      }
    }
    *t_start_ns = t0 + cfg_.start_latency_ns + settings_.exposure_ns / 2;
    return CameraStatus::kOk;
  }

  CameraStatus wait_frame(cv::Mat& image, Nanos* t_ready_ns) override {
    const guint64 timeout_us = static_cast<guint64>(cfg_.frame_timeout_ns / kNanosPerMicro);
    if (stream_ == nullptr) return CameraStatus::kError;
    ArvBuffer* b = arv_stream_timeout_pop_buffer(stream_, timeout_us);
    if (b == nullptr) {
      // A late frame would be taken for the next trigger's: start afresh.
      restart();
      return CameraStatus::kTimeout;
    }
    *t_ready_ns = net::clock_now_ns(CLOCK_MONOTONIC);
    // An incomplete buffer (missing packets, size mismatch, ...) has no image
    // part to ask about: look at its status first.
    if (arv_buffer_get_status(b) != ARV_BUFFER_STATUS_SUCCESS || arv_buffer_get_n_parts(b) == 0) {
      arv_stream_push_buffer(stream_, b);
      return CameraStatus::kError;
    }
    CameraStatus status = CameraStatus::kOk;
    size_t size = 0;
    const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_image_data(b, &size));
    size = buffer_size(b, size);
    const int w = arv_buffer_get_image_width(b);
    const int h = arv_buffer_get_image_height(b);
    if (data == nullptr || w != settings_.roi.width || h != settings_.roi.height ||
        size < static_cast<size_t>(w) * static_cast<size_t>(h) || image.rows != h ||
        image.cols != w) {
      status = CameraStatus::kError;
    } else {
      for (int r = 0; r < h; ++r) {
        std::memcpy(image.ptr(r), data + static_cast<size_t>(r) * static_cast<size_t>(w),
                    static_cast<size_t>(w));
      }
      last_frame_id_ = arv_buffer_get_frame_id(b);
    }
    arv_stream_push_buffer(stream_, b);
    return status;
  }

  std::uint64_t last_frame_id() const { return last_frame_id_; }

 private:
  std::string apply(const CameraSettings& s) {
    stop_stream();
    GError* err = nullptr;
    arv_camera_set_region(cam_, s.roi.x, s.roi.y, s.roi.width, s.roi.height, &err);
    if (err != nullptr) return take_error(err, "region");
    arv_camera_set_exposure_time(cam_, static_cast<double>(s.exposure_ns) * 1e-3, &err);
    if (err != nullptr) return take_error(err, "ExposureTime");
    settings_ = s;
    return start_stream();
  }

  std::string start_stream() {
    GError* err = nullptr;
    stream_ = arv_camera_create_stream(cam_, nullptr, nullptr, &err);
    if (err != nullptr || stream_ == nullptr) return take_error(err, "create stream");
    const guint payload = arv_camera_get_payload(cam_, &err);
    if (err != nullptr) return take_error(err, "PayloadSize");
    tag_.capacity = payload;
    for (int i = 0; i < cfg_.stream_buffers; ++i) {
      arv_stream_push_buffer(stream_, arv_buffer_new_full(payload, nullptr, &tag_, nullptr));
    }
    arv_camera_start_acquisition(cam_, &err);
    if (err != nullptr) return take_error(err, "AcquisitionStart");
    return {};
  }

  void stop_stream() {
    if (stream_ == nullptr) return;
    arv_camera_stop_acquisition(cam_, nullptr);
    g_object_unref(stream_);  // drops its buffers
    stream_ = nullptr;
  }

  void restart() {
    stop_stream();
    start_stream();
  }

  AravisConfig cfg_;
  CameraSettings settings_;
  CameraInfo info_;
  ArvCamera* cam_ = nullptr;
  ArvStream* stream_ = nullptr;
  ArvFakeCamera* fake_ = nullptr;
  std::shared_ptr<FakeFill> fill_;
  BufferTag tag_;  // user data of every stream buffer (outlives them: they go with the stream)
  bool software_trigger_ = true;
  std::uint64_t stale_frames_ = 0;  // frames dropped because they predate their trigger
  std::uint64_t last_frame_id_ = 0;
};

}  // namespace

std::shared_ptr<FakeFill> install_render_fill(_ArvFakeCamera* fake, const SensorModel& sensor,
                                              const sim::Scenario& scenario) {
  auto fill = std::make_shared<FakeFill>(fake, sensor, scenario);
  arv_fake_camera_set_fill_pattern(fake, &fill_trampoline, fill.get());
  return fill;
}

std::unique_ptr<Camera> make_aravis_camera(const DaemonConfig& config) {
  return std::make_unique<AravisCamera>(config);
}

}  // namespace seamtrack::firmware
