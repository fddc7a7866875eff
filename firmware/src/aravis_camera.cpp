#include "seamtrack/firmware/aravis_camera.hpp"

#include <arv.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <stdexcept>
#include <string_view>
#include <thread>
#include <vector>

#include "seamtrack/firmware/realtime.hpp"
#include "seamtrack/firmware/spsc_queue.hpp"
#include "seamtrack/net/udp.hpp"
#include "seamtrack/sim/render.hpp"

namespace seamtrack::firmware {

namespace {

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

// One open connection to the camera: the ArvCamera, its stream with the
// backend's buffers, and (software trigger) the thread that sends the
// trigger commands. A link that failed is never used again: the supervisor
// retires it and opens a new one.
struct Link {
  ArvCamera* cam = nullptr;
  ArvStream* stream = nullptr;
  std::shared_ptr<FakeFill> fill;  // an in-process fake camera's renderer (per camera object)
  BufferTag tag;  // user data of every stream buffer (outlives them: they go with the stream)

  // Software trigger: start() asks, the sender thread sends. A GVCP write
  // to a camera that is gone blocks for Aravis's retries (5 x 500 ms), so it
  // never runs on the daemon's trigger thread.
  std::thread sender;
  Doorbell bell;
  std::atomic<bool> stop{false};
  std::atomic<std::uint32_t> triggers_requested{0};
  std::atomic<std::uint32_t> triggers_sent{0};
  std::atomic<std::uint32_t> triggers_stamped{0};  // the trigger last_trigger_ns belongs to
  std::atomic<Nanos> last_trigger_ns{0};           // the clock just before the last trigger command
  std::atomic<bool> have_model{false};             // the trigger thread to copy scheduling from
  pthread_t model_thread{};

  // Set once, by whoever sees the failure first; the reason is written
  // before the flag (read only after it).
  std::atomic<bool> failed{false};
  std::atomic<bool> claimed{false};
  char reason[160] = {};

  void fail(std::string_view why) {
    bool expected = false;
    if (!claimed.compare_exchange_strong(expected, true)) return;
    const std::size_t n = std::min(why.size(), sizeof(reason) - 1);
    std::memcpy(reason, why.data(), n);
    reason[n] = '\0';
    failed.store(true, std::memory_order_release);
  }
  // A trigger command asked for and not yet returned.
  bool writing() const {
    return triggers_sent.load(std::memory_order_acquire) !=
           triggers_requested.load(std::memory_order_acquire);
  }
};

// The sender thread of a link: same scheduling and CPU as the daemon's
// trigger thread (copied at the first trigger), so that the command leaves as
// soon as the trigger thread asks for it.
void sender_loop(Link* l) {
  set_thread_name("st-cam-trigger");
  bool scheduled = false;
  for (;;) {
    const std::uint32_t seen = l->bell.armed();
    if (l->stop.load(std::memory_order_acquire)) return;
    if (!scheduled && l->have_model.load(std::memory_order_acquire)) {
      scheduled = true;
      int policy = 0;
      sched_param sp{};
      if (pthread_getschedparam(l->model_thread, &policy, &sp) == 0) {
        pthread_setschedparam(pthread_self(), policy, &sp);
      }
      cpu_set_t cpus;
      CPU_ZERO(&cpus);
      if (pthread_getaffinity_np(l->model_thread, sizeof(cpus), &cpus) == 0) {
        pthread_setaffinity_np(pthread_self(), sizeof(cpus), &cpus);
      }
    }
    const std::uint32_t sent = l->triggers_sent.load(std::memory_order_relaxed);
    if (sent != l->triggers_requested.load(std::memory_order_acquire)) {
      // The stamp first: the frame can arrive before the command returns.
      l->last_trigger_ns.store(net::clock_now_ns(CLOCK_MONOTONIC), std::memory_order_release);
      l->triggers_stamped.store(sent + 1, std::memory_order_release);
      GError* err = nullptr;
      arv_camera_software_trigger(l->cam, &err);
      if (err != nullptr) l->fail(take_error(err, "TriggerSoftware"));
      l->triggers_sent.store(sent + 1, std::memory_order_release);
      continue;
    }
    l->bell.wait(seen);
  }
}

// Stops a link's sender, its acquisition and its stream, and drops the
// camera. With the camera gone this blocks for Aravis's GVCP retries (the
// stop command, leaving control): the supervisor then runs it on a thread
// of its own.
void close_link(Link* l) {
  if (l->sender.joinable()) {
    l->stop.store(true, std::memory_order_release);
    l->bell.ring();
    l->sender.join();
  }
  if (l->cam != nullptr && l->stream != nullptr) arv_camera_stop_acquisition(l->cam, nullptr);
  if (l->stream != nullptr) g_object_unref(l->stream);  // drops its buffers
  if (l->cam != nullptr) g_object_unref(l->cam);
  l->stream = nullptr;
  l->cam = nullptr;
}

// GigE Vision presence: a GVCP READREG of the Version register (0x0000),
// sent from a socket of our own to the camera's control port, answered by a
// camera whether or not we control it. Costs one datagram and at most
// kPresenceTimeoutMs; Aravis's own open of an absent camera waits 2.5 s.
constexpr int kPresenceTimeoutMs = 30;
bool gvcp_answers(const sockaddr_in& addr) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  bool ok = false;
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) == 0) {
    // Header: key 0x42, flags 0x01 (acknowledge), command 0x0080 READREG,
    // length 4, request id; then the register address, all big-endian.
    const std::uint16_t req_id = 0x5354;
    const std::uint8_t cmd[12] = {0x42,
                                  0x01,
                                  0x00,
                                  0x80,
                                  0x00,
                                  0x04,
                                  static_cast<std::uint8_t>(req_id >> 8),
                                  static_cast<std::uint8_t>(req_id & 0xff),
                                  0x00,
                                  0x00,
                                  0x00,
                                  0x00};
    if (::send(fd, cmd, sizeof(cmd), 0) == static_cast<ssize_t>(sizeof(cmd))) {
      pollfd p{fd, POLLIN, 0};
      std::uint8_t ack[64];
      // A closed port answers with ICMP: recv fails at once (ECONNREFUSED).
      if (::poll(&p, 1, kPresenceTimeoutMs) == 1) {
        const ssize_t n = ::recv(fd, ack, sizeof(ack), 0);
        // Acknowledge header: status (2), answer 0x0081 READREG_ACK, length, id.
        ok = n >= 8 && ack[2] == 0x00 && ack[3] == 0x81 &&
             ack[6] == static_cast<std::uint8_t>(req_id >> 8) &&
             ack[7] == static_cast<std::uint8_t>(req_id & 0xff);
      }
    }
  }
  ::close(fd);
  return ok;
}

// Back-off between attempts to reopen a camera that is gone: doubling from
// the first to the longest. The longest bounds the time from the camera's
// return to the next attempt, and so (with the open itself, tens of ms on
// loopback) the recovery, whose target is 1 s.
constexpr Nanos kFirstReopenDelayNs = 10 * kNanosPerMilli;
constexpr Nanos kLongestReopenDelayNs = 200 * kNanosPerMilli;
// How often the supervisor looks at a healthy link without being woken (a
// wake-up it missed costs at most this).
constexpr Nanos kSupervisorPeriodNs = 50 * kNanosPerMilli;

class AravisCamera final : public Camera {
 public:
  explicit AravisCamera(const DaemonConfig& c)
      : cfg_(c.aravis), settings_(c.camera), sensor_(c.sensor), scenario_(c.sim.scenario) {
    if (cfg_.enable_fake_interface) arv_enable_interface("Fake");
    software_trigger_ = cfg_.trigger_source == "Software";
    std::string why;
    Link* l = open_link(&why, /*first=*/true);
    if (l == nullptr) throw std::runtime_error("aravis: " + why);
    link_.store(l, std::memory_order_release);
    supervisor_ = std::thread([this] { supervise(); });
  }

  ~AravisCamera() override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_one();
    if (supervisor_.joinable()) supervisor_.join();
    if (Link* l = link_.exchange(nullptr)) {
      close_link(l);
      delete l;
    }
    for (auto& r : reapers_) r->thread.join();
    if (stats_.losses > 0) {
      std::fprintf(stderr,
                   "aravis camera: lost %llu time(s), reopened %llu time(s), longest outage "
                   "%.0f ms\n",
                   static_cast<unsigned long long>(stats_.losses),
                   static_cast<unsigned long long>(stats_.reopens),
                   static_cast<double>(stats_.longest_outage_ns) / 1e6);
    }
  }

  const CameraInfo& info() const override { return info_; }
  const CameraSettings& settings() const override { return settings_; }

  std::string configure(const CameraSettings& s) override {
    if (std::string why = check_roi(s.roi, info_); !why.empty()) return why;
    Use use(*this);
    if (use.link == nullptr) return "camera not connected (it is being reopened)";
    const CameraSettings old = settings_;
    std::string why = apply(*use.link, s);
    if (!why.empty()) {
      // Back to a working state; a camera that fails that is reopened.
      if (const std::string again = apply(*use.link, old); !again.empty()) {
        use.link->fail("configure: " + why);
        wake_.notify_one();
      }
      return why;
    }
    return {};
  }

  CameraStatus start(std::uint64_t, Nanos t_rx_ns, Nanos* t_start_ns) override {
    Use use(*this);
    started_on_ = use.link;
    Link* l = use.link;
    if (l == nullptr) return CameraStatus::kError;  // gone: being reopened
    // A frame already waiting predates this trigger (a frame the camera made
    // before its trigger mode took hold, or one that came after a timeout):
    // it must not be taken for this trigger's.
    while (ArvBuffer* stale = arv_stream_try_pop_buffer(l->stream)) {
      arv_stream_push_buffer(l->stream, stale);
      ++stale_frames_;
    }
    Nanos t0 = t_rx_ns;
    if (software_trigger_) {
      if (!l->have_model.load(std::memory_order_relaxed)) {
        l->model_thread = pthread_self();
        l->have_model.store(true, std::memory_order_release);
      }
      t0 = net::clock_now_ns(CLOCK_MONOTONIC);
      l->triggers_requested.fetch_add(1, std::memory_order_acq_rel);
      l->bell.ring();
    }
    *t_start_ns = t0 + cfg_.start_latency_ns + settings_.exposure_ns / 2;
    return CameraStatus::kOk;
  }

  CameraStatus wait_frame(cv::Mat& image, Nanos* t_ready_ns) override {
    Use use(*this);
    Link* l = use.link;
    if (l == nullptr || l != started_on_) return CameraStatus::kError;
    const guint64 timeout_us = static_cast<guint64>(cfg_.frame_timeout_ns / kNanosPerMicro);
    ArvBuffer* b = arv_stream_timeout_pop_buffer(l->stream, timeout_us);
    if (b == nullptr) {
      // The camera is gone, or a late frame would be taken for the next
      // trigger's: the link is reopened afresh.
      l->fail("no frame within frame_timeout_ms");
      wake_.notify_one();
      return CameraStatus::kTimeout;
    }
    *t_ready_ns = net::clock_now_ns(CLOCK_MONOTONIC);
    // The stamp of this frame's trigger command (0: not yet stamped, the
    // estimate stands).
    frame_trigger_ns_ = 0;
    if (software_trigger_ && l->triggers_stamped.load(std::memory_order_acquire) ==
                                 l->triggers_requested.load(std::memory_order_acquire)) {
      frame_trigger_ns_ = l->last_trigger_ns.load(std::memory_order_acquire);
    }
    // An incomplete buffer (missing packets, size mismatch, ...) has no image
    // part to ask about: look at its status first.
    if (arv_buffer_get_status(b) != ARV_BUFFER_STATUS_SUCCESS || arv_buffer_get_n_parts(b) == 0) {
      arv_stream_push_buffer(l->stream, b);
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
    arv_stream_push_buffer(l->stream, b);
    return status;
  }

  // Software trigger: t_start from the clock read just before the command
  // went out (the sender thread's stamp), not from start()'s estimate.
  Nanos frame_start_ns(Nanos estimate_ns) const override {
    if (!software_trigger_ || frame_trigger_ns_ == 0) return estimate_ns;
    return frame_trigger_ns_ + cfg_.start_latency_ns + settings_.exposure_ns / 2;
  }

  AravisStats stats() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return stats_;
  }

 private:
  // The daemon's use of the current link (start, wait_frame, configure: one
  // at a time, the daemon's camera state serialises them). The supervisor
  // retires a link by clearing link_ and then waiting until no use is in
  // progress (both sides sequentially consistent: one of them sees the other).
  struct Use {
    explicit Use(AravisCamera& c) : cam(c) {
      cam.users_.fetch_add(1, std::memory_order_seq_cst);
      Link* l = cam.link_.load(std::memory_order_seq_cst);
      link = l != nullptr && !l->failed.load(std::memory_order_acquire) ? l : nullptr;
    }
    ~Use() { cam.users_.fetch_sub(1, std::memory_order_seq_cst); }
    Use(const Use&) = delete;
    Use& operator=(const Use&) = delete;
    AravisCamera& cam;
    Link* link = nullptr;
  };

  // Opens the camera, sets it up with the current settings and starts its
  // stream (and sender). nullptr with the reason when any step fails.
  Link* open_link(std::string* why, bool first) {
    auto l = std::make_unique<Link>();
    auto fail = [&](std::string msg) {
      *why = std::move(msg);
      close_link(l.get());
      return nullptr;
    };
    GError* err = nullptr;
    l->cam = arv_camera_new(cfg_.device.c_str(), &err);
    if (err != nullptr || l->cam == nullptr) {
      return fail(take_error(err, ("open device '" + cfg_.device + "'").c_str()));
    }
    ArvDevice* dev = arv_camera_get_device(l->cam);
    if (ARV_IS_FAKE_DEVICE(dev)) {
      ArvFakeCamera* fake = arv_fake_device_get_fake_camera(ARV_FAKE_DEVICE(dev));
      if (fake != nullptr) {
        if (cfg_.fake_trigger_frequency_hz > 0.0) {
          arv_fake_camera_set_trigger_frequency(fake, cfg_.fake_trigger_frequency_hz);
        }
        if (cfg_.fake_fill_render) l->fill = install_render_fill(fake, sensor_, scenario_);
      }
    }
    if (ARV_IS_GV_DEVICE(dev)) remember_address(ARV_GV_DEVICE(dev));
    gint sw = 0, sh = 0;
    arv_camera_get_sensor_size(l->cam, &sw, &sh, &err);
    if (err != nullptr) return fail(take_error(err, "SensorWidth/SensorHeight"));
    if (sw < sensor_.image.width || sh < sensor_.image.height) {
      return fail("camera sensor " + std::to_string(sw) + " x " + std::to_string(sh) +
                  " is smaller than the sensor model's image " +
                  std::to_string(sensor_.image.width) + " x " +
                  std::to_string(sensor_.image.height));
    }
    if (first) {
      info_.backend = net::CameraBackend::kAravis;
      const char* vendor = arv_camera_get_vendor_name(l->cam, nullptr);
      const char* model = arv_camera_get_model_name(l->cam, nullptr);
      info_.id = std::string(vendor != nullptr ? vendor : "") + " " +
                 (model != nullptr ? model : "") + " (" + cfg_.device + ")";
      info_.image = sensor_.image;
      info_.cv_type = CV_8UC1;
      double emin = 0, emax = 0;
      arv_camera_get_exposure_time_bounds(l->cam, &emin, &emax, &err);
      if (err == nullptr) {
        info_.exposure_min_ns = static_cast<Nanos>(emin * 1e3);
        info_.exposure_max_ns = static_cast<Nanos>(emax * 1e3);
      } else {
        g_clear_error(&err);
      }
    }
    arv_camera_set_pixel_format(l->cam, ARV_PIXEL_FORMAT_MONO_8, &err);
    if (err != nullptr) return fail(take_error(err, "PixelFormat Mono8"));
    arv_camera_set_acquisition_mode(l->cam, ARV_ACQUISITION_MODE_CONTINUOUS, &err);
    if (err != nullptr) return fail(take_error(err, "AcquisitionMode Continuous"));
    arv_camera_set_trigger(l->cam, cfg_.trigger_source.c_str(), &err);
    if (err != nullptr) {
      return fail(
          take_error(err, ("TriggerMode On, TriggerSource " + cfg_.trigger_source).c_str()));
    }
    if (first) {
      if (const std::string bad = check_roi(settings_.roi, info_); !bad.empty()) {
        *why = "camera: " + bad;
        close_link(l.get());
        return nullptr;
      }
    }
    if (std::string bad = apply(*l, settings_); !bad.empty()) return fail(std::move(bad));
    if (software_trigger_) {
      Link* raw = l.get();
      l->sender = std::thread([raw] { sender_loop(raw); });
    }
    return l.release();
  }

  void remember_address(ArvGvDevice* gv) {
    GSocketAddress* a = arv_gv_device_get_device_address(gv);
    if (a == nullptr || !G_IS_INET_SOCKET_ADDRESS(a)) return;
    sockaddr_in sin{};
    if (g_socket_address_to_native(a, &sin, sizeof(sin), nullptr) && sin.sin_family == AF_INET) {
      gv_address_ = sin;
      have_gv_address_ = true;
    }
  }

  // Region and exposure, then a stream with buffers of the new payload.
  std::string apply(Link& l, const CameraSettings& s) {
    stop_stream(l);
    GError* err = nullptr;
    arv_camera_set_region(l.cam, s.roi.x, s.roi.y, s.roi.width, s.roi.height, &err);
    if (err != nullptr) return take_error(err, "region");
    arv_camera_set_exposure_time(l.cam, static_cast<double>(s.exposure_ns) * 1e-3, &err);
    if (err != nullptr) return take_error(err, "ExposureTime");
    if (&s != &settings_) settings_ = s;  // a reopen applies settings_ itself
    return start_stream(l);
  }

  std::string start_stream(Link& l) {
    GError* err = nullptr;
    l.stream = arv_camera_create_stream(l.cam, nullptr, nullptr, &err);
    if (err != nullptr || l.stream == nullptr) return take_error(err, "create stream");
    const guint payload = arv_camera_get_payload(l.cam, &err);
    if (err != nullptr) return take_error(err, "PayloadSize");
    l.tag.capacity = payload;
    for (int i = 0; i < cfg_.stream_buffers; ++i) {
      arv_stream_push_buffer(l.stream, arv_buffer_new_full(payload, nullptr, &l.tag, nullptr));
    }
    arv_camera_start_acquisition(l.cam, &err);
    if (err != nullptr) return take_error(err, "AcquisitionStart");
    return {};
  }

  static void stop_stream(Link& l) {
    if (l.stream == nullptr) return;
    arv_camera_stop_acquisition(l.cam, nullptr);
    g_object_unref(l.stream);
    l.stream = nullptr;
  }

  bool camera_present() const { return !have_gv_address_ || gvcp_answers(gv_address_); }

  // The supervisor thread: retires a failed link (its close on a thread of
  // its own when the camera does not answer or a command is still on its
  // way), then reopens the camera with a bounded back-off. Never touches the
  // daemon's threads: they see no link (camera_error at once) until a new
  // one is in place.
  void supervise() {
    set_thread_name("st-cam-reopen");
    Nanos delay = kFirstReopenDelayNs;
    Nanos lost_at = 0;
    bool first_attempt = true;
    for (;;) {
      Link* l = link_.load(std::memory_order_acquire);
      const Nanos wait = l == nullptr ? (first_attempt ? 0 : delay) : kSupervisorPeriodNs;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        if (wait > 0) {
          wake_.wait_for(lock, std::chrono::nanoseconds(wait), [&] {
            const Link* now_link = link_.load(std::memory_order_acquire);
            return stopping_ ||
                   (now_link != nullptr && now_link->failed.load(std::memory_order_acquire));
          });
        }
        if (stopping_) return;
      }
      reap_finished();
      if (l != nullptr) {
        if (!l->failed.load(std::memory_order_acquire)) continue;
        retire(l);
        lost_at = net::clock_now_ns(CLOCK_MONOTONIC);
        delay = kFirstReopenDelayNs;
        first_attempt = true;
        continue;
      }
      first_attempt = false;
      std::string why;
      Link* fresh = camera_present() ? open_link(&why, false) : nullptr;
      if (fresh == nullptr) {
        delay = std::min(2 * delay, kLongestReopenDelayNs);
        continue;
      }
      link_.store(fresh, std::memory_order_seq_cst);
      const Nanos outage = net::clock_now_ns(CLOCK_MONOTONIC) - lost_at;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.reopens;
        stats_.longest_outage_ns = std::max(stats_.longest_outage_ns, outage);
        stats_.last_outage_ns = outage;
      }
      std::fprintf(stderr, "aravis camera: reopened '%s' after %.0f ms\n", cfg_.device.c_str(),
                   static_cast<double>(outage) / 1e6);
    }
  }

  void retire(Link* l) {
    link_.store(nullptr, std::memory_order_seq_cst);
    // A use in progress ends within the frame timeout (wait_frame) or one
    // configure: then nobody holds the link.
    while (users_.load(std::memory_order_seq_cst) != 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++stats_.losses;
    }
    std::fprintf(stderr, "aravis camera: lost '%s' (%s); reopening\n", cfg_.device.c_str(),
                 l->reason);
    if (!l->writing() && camera_present()) {
      close_link(l);  // the camera answers: its commands return at once
      delete l;
      return;
    }
    auto r = std::make_unique<Reaper>();
    Reaper* raw = r.get();
    r->thread = std::thread([l, raw] {
      set_thread_name("st-cam-close");
      close_link(l);
      delete l;
      raw->done.store(true, std::memory_order_release);
    });
    reapers_.push_back(std::move(r));
  }

  void reap_finished() {
    for (auto it = reapers_.begin(); it != reapers_.end();) {
      if ((*it)->done.load(std::memory_order_acquire)) {
        (*it)->thread.join();
        it = reapers_.erase(it);
      } else {
        ++it;
      }
    }
  }

  struct Reaper {
    std::thread thread;
    std::atomic<bool> done{false};
  };

  AravisConfig cfg_;
  CameraSettings settings_;  // written by configure (readout thread) and by the supervisor's
                             // opens, never at once (Use / retire)
  SensorModel sensor_;
  sim::Scenario scenario_;
  CameraInfo info_;
  bool software_trigger_ = true;
  sockaddr_in gv_address_{};  // a GigE Vision camera's control address (presence probe)
  bool have_gv_address_ = false;

  std::atomic<Link*> link_{nullptr};
  std::atomic<int> users_{0};
  Link* started_on_ = nullptr;      // the link start() used, for wait_frame
  Nanos frame_trigger_ns_ = 0;      // the last frame's trigger stamp (readout thread)
  std::uint64_t stale_frames_ = 0;  // frames dropped because they predate their trigger
  std::uint64_t last_frame_id_ = 0;

  std::thread supervisor_;
  std::vector<std::unique_ptr<Reaper>> reapers_;  // supervisor thread only (and the destructor)
  mutable std::mutex mutex_;  // stopping_, stats_; never taken on the frame path
  std::condition_variable wake_;
  bool stopping_ = false;
  AravisStats stats_;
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

bool aravis_stats(const Camera& camera, AravisStats* stats) {
  const auto* a = dynamic_cast<const AravisCamera*>(&camera);
  if (a == nullptr) return false;
  *stats = a->stats();
  return true;
}

}  // namespace seamtrack::firmware
