// seamtrackd: the threads, their hand-offs and the per-datagram logic.
#include "seamtrack/firmware/daemon.hpp"

#include <pthread.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <future>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string_view>
#include <thread>

#include "seamtrack/firmware/realtime.hpp"
#include "seamtrack/firmware/recorder.hpp"
#include "seamtrack/firmware/seam_track.hpp"
#include "seamtrack/firmware/spsc_queue.hpp"
#include "seamtrack/vision/pipeline.hpp"

#ifdef SEAMTRACK_HAVE_ARAVIS
#include "seamtrack/firmware/aravis_camera.hpp"
#endif

namespace seamtrack::firmware {

using net::Counter;
using net::DecodeStatus;
using net::ResultStatus;

namespace {

constexpr std::size_t kQueueSize = 16;  // >= the largest frame_buffers
constexpr std::size_t kPipelineCount =  // one per joint type and stripe method
    static_cast<std::size_t>(kJointTypeCount) * vision::kStripeMethodCount;
constexpr std::size_t kConfigQueueSize = 16;  // CONFIGs waiting for the next gap between frames
constexpr std::size_t kServiceQueueSize = 64;
constexpr std::size_t kLatencyWindow = 1024;  // frames in the STATUS latency summary
constexpr int kVisionPriorityBelow = 10;      // vision thread: worker_priority - 10
constexpr std::size_t kSlowLogSize = 64;      // slow RESULTs waiting for their log line
// The libraries the frame path runs in (besides the executable, which holds
// all of seamtrack): the C and C++ runtimes, OpenCV's core (cv::Mat), Aravis
// and the GLib it runs on (the aravis backend's stream), the sanitizer
// runtimes of a sanitized build. Their file mappings are locked whole.
constexpr std::array<std::string_view, 15> kHotLibraries = {
    "ld-linux",          "libc.so",    "libm.so",       "libstdc++.so", "libgcc_s.so",
    "libopencv_core.so", "libaravis-", "libglib-",      "libgobject-",  "libgio-",
    "libgmodule-",       "libusb-",    "libpthread.so", "libasan.so",   "libubsan.so"};
constexpr std::uint8_t kCamIdle = 0;
constexpr std::uint8_t kCamBusy = 1;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Job {
  std::uint32_t seq = 0;
  std::int64_t t_send_ns = 0;
  Nanos t_rx_ns = 0;
  net::TimestampSource ts_source = net::TimestampSource::kUser;
  net::SocketAddress reply_to;
  std::uint64_t frame = 0;
  Nanos t_start_ns = 0;
  CameraStatus start_status = CameraStatus::kOk;
  std::uint8_t slot = 0;
  std::int16_t apply_preset = -1;  // index into the presets, applied before the start
};

struct ConfigJob {
  std::uint32_t seq = 0;
  net::SocketAddress reply_to;
  net::Config config;
  bool from_http = false;  // the live view's settings: the outcome goes to http_acks
};

// The readout thread's outcome of a live-view settings change.
struct HttpAck {
  std::uint32_t seq = 0;
  net::ConfigStatus status = net::ConfigStatus::kApplied;
  std::uint64_t first_frame = 0;
  std::array<char, net::kReasonSize> reason{};
};
constexpr std::size_t kHttpConfigQueueSize = 4;  // the live view sends one at a time

struct ServiceJob {
  net::MsgType type = net::MsgType::kStatusRequest;
  std::uint32_t seq = 0;
  std::int64_t t_send_ns = 0;
  net::SocketAddress reply_to;
};

struct FrameSlot {
  std::vector<std::uint8_t> storage;  // full-frame capacity, allocated once
  cv::Mat image;                      // ROI-sized header over storage
  Job job;
  CameraStatus status = CameraStatus::kOk;
  Nanos t_ready_ns = 0;
  // Stage stamps on the sensor clock: the frame was in memory (the readout
  // thread's wait returned), the vision thread began and finished it.
  Nanos t_acquired_ns = 0;
  Nanos t_vision_start_ns = 0;
  Nanos t_vision_end_ns = 0;
  Roi roi;
  JointType joint = JointType::kButt;
  vision::StripeMethod method = vision::StripeMethod::kGaussian;
  std::uint16_t preset_id = 0;
};

// The stages of one frame, ns: receive -> acquisition start, start ->
// frame in memory, -> vision start (queue), vision, -> RESULT sent, and the
// whole acquisition start -> RESULT sent.
enum Stage : std::size_t {
  kStageRxStart,
  kStageAcquire,
  kStageQueue,
  kStageVision,
  kStageSend,
  kStageTotal,
  kStageCount
};
constexpr std::array<const char*, kStageCount> kStageNames = {
    "rx->start", "start->acquired", "acquired->vision", "vision", "vision->sent", "start->sent"};

struct SlowRecord {
  std::uint64_t frame = 0;
  std::uint32_t seq = 0;
  std::array<std::int64_t, kStageCount> stages{};
};

Counter drop_counter(DecodeStatus s) {
  switch (s) {
    case DecodeStatus::kTruncated:
      return Counter::kDropTruncated;
    case DecodeStatus::kOversized:
      return Counter::kDropOversized;
    case DecodeStatus::kBadMagic:
      return Counter::kDropBadMagic;
    case DecodeStatus::kBadMajor:
      return Counter::kDropBadMajor;
    case DecodeStatus::kUnknownType:
      return Counter::kDropUnknownType;
    case DecodeStatus::kBadLength:
      return Counter::kDropBadLength;
    case DecodeStatus::kWrongDirection:
      return Counter::kDropWrongDirection;
    case DecodeStatus::kBadField:
    case DecodeStatus::kWrongType:
    case DecodeStatus::kOk:
      break;
  }
  return Counter::kDropBadField;
}

Counter result_counter(ResultStatus s) {
  switch (s) {
    case ResultStatus::kOk:
      return Counter::kResultsOk;
    case ResultStatus::kNoLine:
    case ResultStatus::kNoSeam:
    case ResultStatus::kLowQuality:
      return Counter::kResultsNoMeasurement;
    case ResultStatus::kBusy:
      return Counter::kResultsBusy;
    default:
      break;
  }
  return Counter::kResultsError;
}

int pipeline_index(JointType j, vision::StripeMethod m) {
  return static_cast<int>(j) * vision::kStripeMethodCount + static_cast<int>(m);
}

}  // namespace

std::unique_ptr<Camera> make_camera(const DaemonConfig& c) {
  switch (c.backend) {
    case net::CameraBackend::kSim:
      return make_sim_camera(c.sensor, c.sim);
    case net::CameraBackend::kReplay:
      return make_replay_camera(c.sensor, c.replay);
    case net::CameraBackend::kAravis:
#ifdef SEAMTRACK_HAVE_ARAVIS
      return make_aravis_camera(c);
#else
      throw std::runtime_error("camera.backend: aravis is not built in");
#endif
  }
  throw std::runtime_error("camera.backend: unknown");
}

struct Daemon::Impl {
  DaemonConfig cfg;
  std::unique_ptr<Camera> camera;
  std::unique_ptr<net::UdpEndpoint> ep;
  ReadoutModel readout;  // for t_seam (zero in zero-readout mode)
  int clock_id = CLOCK_MONOTONIC;
  Nanos t_boot_ns = 0;
  bool zero_readout = false;  // sim / replay without modelled latency, exposure, readout

  std::vector<FrameSlot> slots;
  std::vector<std::unique_ptr<vision::Pipeline>> pipelines;

  // Hand-offs.
  SpscQueue<std::uint8_t, kQueueSize> free_slots;         // vision -> trigger
  SpscQueue<Job, kQueueSize> jobs;                        // trigger -> readout
  SpscQueue<std::uint8_t, kQueueSize> frames;             // readout -> vision
  SpscQueue<ConfigJob, kConfigQueueSize> configs;         // trigger -> readout
  SpscQueue<ServiceJob, kServiceQueueSize> service_jobs;  // trigger -> service
  Doorbell readout_bell, vision_bell, service_bell;

  std::atomic<std::uint8_t> cam_state{kCamIdle};
  std::atomic<std::uint64_t> frames_started{0};
  std::array<std::atomic<std::uint64_t>, net::kCounterSlots> counters{};
  std::atomic<bool> stop_readout{false}, stop_vision{false}, stop_service{false};
  std::atomic<bool> running{false};
  std::atomic<std::uint8_t> last_ts_source{0};

  // Latency ring (vision thread writes, service thread reads).
  std::array<std::atomic<std::int64_t>, kLatencyWindow> lat_start{};
  std::array<std::atomic<std::int64_t>, kLatencyWindow> lat_tx{};
  std::atomic<std::uint64_t> lat_count{0};
  // Per-stage durations of the same frames (vision thread writes), and the
  // time the camera was held per frame, receive -> free for the next trigger
  // (readout thread writes): what the highest trigger rate is made of.
  std::array<std::array<std::atomic<std::int64_t>, kStageCount>, kLatencyWindow> stage_ring{};
  std::array<std::atomic<std::int64_t>, kLatencyWindow> busy_ring{};
  std::atomic<std::uint64_t> busy_count{0};
  // The vision pipeline's time per frame since the ROI last changed (vision
  // thread writes).
  std::array<std::atomic<std::int64_t>, kLatencyWindow> vision_ring{};
  std::atomic<std::uint64_t> vision_count{0};
  Roi vision_ring_roi;  // vision thread
  // The same ROI packed (pack_roi), for the service thread: the ring counts
  // only while it is the ROI in force, so that after a CONFIG the old ROI's
  // times are not taken for the new one's before its first frame.
  std::atomic<std::uint64_t> vision_ring_roi_packed{~std::uint64_t{0}};
  // Slow RESULTs (realtime.slow_result_ms): vision -> service, which logs them.
  SpscQueue<SlowRecord, kSlowLogSize> slow_log;
  std::atomic<std::uint64_t> slow_log_lost{0};
  Nanos slow_logged_ns = 0;           // service thread: the last slow line
  std::uint64_t slow_suppressed = 0;  // service thread: slow results not logged
  // The camera's settings as the readout thread last applied them (read by
  // the service thread for CAPABILITIES): ROI packed x, y, width, height.
  std::atomic<std::uint64_t> current_roi{0};
  std::atomic<std::int64_t> current_exposure_ns{0};
  // The camera's modelled time per frame beyond exposure and readout
  // (trigger latency and its jitter), ns.
  Nanos camera_overhead_ns = 0;

  // Live view: the vision thread's latest frame (null unless cfg.http.enabled)
  // and the latency histograms (vision thread writes).
  std::unique_ptr<TripleBuffer<LiveSnapshot>> live;
  LatencyHistogram hist_rx_start, hist_start_sent;
  std::array<std::atomic<std::uint64_t>, 32> results_by_status{};  // RESULTs sent, per status
  // The recorder (null unless cfg.recorder.frames > 0; the vision thread
  // records), and the live view's settings: live view -> readout thread and
  // back, and the trigger thread told to forget the preset it applied (as
  // a CONFIG datagram makes it).
  std::unique_ptr<Recorder> recorder;
  SpscQueue<ConfigJob, kHttpConfigQueueSize> http_configs;
  SpscQueue<HttpAck, kHttpConfigQueueSize> http_acks;
  std::atomic<bool> forget_preset{false};
  void count_status(std::uint8_t st) {
    results_by_status[st % results_by_status.size()].fetch_add(1, std::memory_order_relaxed);
  }

  // Trigger-thread state.
  bool have_seq = false;
  std::uint32_t last_seq = 0;
  std::uint16_t requested_preset = 0;
  std::vector<net::RxDatagram> rx_batch;

  // Readout-thread state (what the next frame uses).
  JointType joint;
  vision::StripeMethod method;
  std::uint16_t preset_in_force = 0;
  struct PendingAck {
    std::uint32_t seq = 0;
    net::SocketAddress reply_to;
    net::ConfigStatus status = net::ConfigStatus::kApplied;
    std::uint64_t first_frame = 0;
    std::uint32_t mask = 0;
    std::array<char, net::kReasonSize> reason{};
  };
  std::array<PendingAck, kConfigQueueSize> pending_acks{};
  std::size_t pending_ack_count = 0;

  // Vision-thread state: tracking (config vision.tracking), per pipeline
  // (firmware/include/seamtrack/firmware/seam_track.hpp).
  std::array<SeamTrack, kPipelineCount> tracks{};

  std::thread trigger_thread, readout_thread, vision_thread, service_thread;
  mutable std::mutex warn_mutex;  // start-up and stop only
  std::vector<std::string> warns;

  void count(Counter c, std::uint64_t n = 1) {
    counters[static_cast<std::size_t>(c)].fetch_add(n, std::memory_order_relaxed);
  }
  std::uint64_t counter(Counter c) const {
    return counters[static_cast<std::size_t>(c)].load(std::memory_order_relaxed);
  }
  Nanos now() const { return net::clock_now_ns(clock_id); }

  // Readout thread (and the constructor): what CAPABILITIES reports.
  // A change restarts the measured camera times (they belong to the old ROI).
  static std::uint64_t pack_roi(const Roi& r) {
    const auto u = [](int v) { return static_cast<std::uint64_t>(static_cast<std::uint16_t>(v)); };
    return u(r.x) | u(r.y) << 16 | u(r.width) << 32 | u(r.height) << 48;
  }
  void publish_settings() {
    const CameraSettings& cs = camera->settings();
    const std::uint64_t packed = pack_roi(cs.roi);
    if (packed == current_roi.load(std::memory_order_relaxed) &&
        cs.exposure_ns == current_exposure_ns.load(std::memory_order_relaxed)) {
      return;
    }
    current_roi.store(packed, std::memory_order_relaxed);
    current_exposure_ns.store(cs.exposure_ns, std::memory_order_relaxed);
    busy_count.store(0, std::memory_order_release);
  }
  Roi published_roi() const {
    const std::uint64_t v = current_roi.load(std::memory_order_relaxed);
    const auto f = [v](int shift) { return static_cast<int>((v >> shift) & 0xFFFF); };
    return Roi{f(0), f(16), f(32), f(48)};
  }
  // The camera's modelled busy time per frame at these settings: trigger
  // latency and jitter, exposure, readout of the ROI (0 in zero-readout mode).
  Nanos model_frame_ns(const Roi& roi, Nanos exposure_ns) const {
    if (zero_readout) return 0;
    return camera_overhead_ns + exposure_ns + readout.readout_ns(roi);
  }
  std::uint32_t missed() const {
    return static_cast<std::uint32_t>(counter(Counter::kResultsBusy) + counter(Counter::kSeqGaps));
  }
  void warn(std::string w) {
    std::lock_guard<std::mutex> lock(warn_mutex);
    warns.push_back(std::move(w));
  }

  // ---- set-up ----

  explicit Impl(const DaemonConfig& c, std::unique_ptr<Camera> cam)
      : cfg(c), camera(std::move(cam)), joint(c.vision.joint), method(c.vision.method) {
    if (!camera) camera = make_camera(cfg);
    clock_id = cfg.udp.sensor_clock;
    readout = cfg.sensor.readout;
    const bool zero =
        (cfg.backend == net::CameraBackend::kSim && cfg.sim.timing.zero_readout) ||
        (cfg.backend == net::CameraBackend::kReplay && cfg.replay.timing.zero_readout);
    if (zero) readout.full_frame_ms = 0.0;
    if (!zero) {
      if (cfg.backend == net::CameraBackend::kSim) {
        camera_overhead_ns = cfg.sim.timing.start_latency_ns + cfg.sim.timing.start_jitter_ns;
      } else if (cfg.backend == net::CameraBackend::kReplay) {
        camera_overhead_ns = cfg.replay.timing.start_latency_ns + cfg.replay.timing.start_jitter_ns;
      } else {
        camera_overhead_ns = cfg.aravis.start_latency_ns;
      }
    }
    zero_readout = zero;
    publish_settings();

    std::string err;
    ep = net::UdpEndpoint::open(cfg.udp, &err);
    if (!ep) throw std::runtime_error("network: " + err);
    for (const std::string& w : ep->warnings()) warns.push_back("network: " + w);
    rx_batch.resize(net::kMaxBatch);

    // Frame buffers at full-frame capacity.
    const CameraInfo& info = camera->info();
    const std::size_t bytes = static_cast<std::size_t>(info.image.width) *
                              static_cast<std::size_t>(info.image.height) *
                              (info.cv_type == CV_16UC1 ? 2u : 1u);
    slots.resize(static_cast<std::size_t>(cfg.frame_buffers));
    for (std::size_t i = 0; i < slots.size(); ++i) {
      slots[i].storage.assign(bytes, 0);
      free_slots.try_push(static_cast<std::uint8_t>(i));
    }
    if (cfg.http.enabled)
      live = std::make_unique<TripleBuffer<LiveSnapshot>>(LiveSnapshot(info.image));
    if (cfg.recorder.frames > 0)
      recorder = std::make_unique<Recorder>(cfg.recorder, info.image, info.cv_type);

    // One pipeline per joint type and stripe method, so that CONFIG never
    // allocates on the frame path. They share one triangulation table (same
    // sensor, same largest ROI): building it is most of the start-up (133,120
    // exact triangulations; one per pipeline, 12, took 0.5 s natively and
    // 32 s under ASan).
    const Roi full_frame{0, 0, info.image.width, info.image.height};
    std::shared_ptr<const vision::TriangulationTable> table;
    try {
      table = std::make_shared<const vision::TriangulationTable>(cfg.sensor, full_frame);
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("vision pipeline: ") + e.what());
    }
    pipelines.resize(kPipelineCount);
    for (int j = 0; j < kJointTypeCount; ++j) {
      for (int m = 0; m < vision::kStripeMethodCount; ++m) {
        vision::PipelineConfig pc;
        pc.sensor = cfg.sensor;
        pc.largest_roi = full_frame;
        pc.stripe.method = static_cast<vision::StripeMethod>(m);
        if (info.cv_type == CV_16UC1) pc.stripe.full_scale_16 = 65535.0;
        pc.seam.joint = static_cast<JointType>(j);
        pc.seam.quality_threshold = cfg.vision.quality_threshold;
        pc.seam.max_gap_mm = cfg.vision.max_gap_mm;
        try {
          pipelines[static_cast<std::size_t>(pipeline_index(pc.seam.joint, pc.stripe.method))] =
              std::make_unique<vision::Pipeline>(pc, table);
        } catch (const std::exception& e) {
          throw std::runtime_error(std::string("vision pipeline: ") + e.what());
        }
      }
    }
    // Every pipeline once over a blank full frame, so that its buffers are
    // touched (and, with lock_memory, locked) before the first trigger.
    {
      FrameSlot& w = slots.front();
      const cv::Mat blank(info.image.height, info.image.width, info.cv_type, w.storage.data());
      for (auto& p : pipelines) p->process(blank, full_frame, nullptr, nullptr);
    }
    t_boot_ns = now();
  }

  // Applies the real-time settings to the calling thread; returns the
  // failures (empty when all applied).
  std::string realtime_setup(const char* name, int priority, int cpu) {
    set_thread_name(name);
    if (cfg.realtime.policy == RealtimePolicy::kOff) return {};
    std::string out, err;
    if (!set_thread_fifo(priority, &err)) out += std::string(name) + ": " + err + "; ";
    if (!set_thread_cpu(cpu, &err)) out += std::string(name) + ": " + err + "; ";
    if (cfg.realtime.lock_memory && !lock_thread_stack(&err))
      out += std::string(name) + ": " + err + "; ";
    return out;
  }

  // ---- results ----

  net::Result base_result(std::uint32_t, std::int64_t t_send, Nanos t_rx,
                          net::TimestampSource src) const {
    net::Result r;
    r.t_send_ns = t_send;
    r.t_rx_ns = t_rx;
    r.clock_state = static_cast<std::uint8_t>(cfg.clock);
    r.timestamp_source = static_cast<std::uint8_t>(src);
    r.p_S_mm = {kNaN, kNaN, kNaN};
    r.alpha_rad = kNaN;
    r.gap_mm = kNaN;
    r.mismatch_mm = kNaN;
    r.width_mm = kNaN;
    r.quality = 0.0;
    r.column_px = kNaN;
    return r;
  }

  void send_result(std::uint32_t seq, net::Result& r, const net::SocketAddress& to) {
    std::array<std::uint8_t, net::kHeaderSize + net::Result::kWireSize> buf;
    r.missed_triggers = missed();
    r.t_tx_ns = now();
    const std::size_t n = net::encode(seq, r, buf);
    if (ep->send_to(to, std::span<const std::uint8_t>(buf.data(), n))) {
      count(Counter::kResultsTx);
      count(result_counter(static_cast<ResultStatus>(r.status)));
      count_status(r.status);
    } else {
      count(Counter::kTxErrors);
    }
  }

  void answer_now(std::uint32_t seq, const net::Trigger& t, const net::RxDatagram& d,
                  ResultStatus s) {
    net::Result r = base_result(seq, t.t_send_ns, d.t_rx_ns, d.t_rx_source);
    r.status = static_cast<std::uint8_t>(s);
    r.preset_id = t.preset_id;
    if (s == ResultStatus::kBusy) count(Counter::kResultsBusy);  // counted before missed() is read
    std::array<std::uint8_t, net::kHeaderSize + net::Result::kWireSize> buf;
    r.missed_triggers = missed();
    r.t_tx_ns = now();
    const std::size_t n = net::encode(seq, r, buf);
    if (ep->send_to(d.source, std::span<const std::uint8_t>(buf.data(), n))) {
      count(Counter::kResultsTx);
      if (s != ResultStatus::kBusy) count(result_counter(s));
      count_status(r.status);
    } else {
      count(Counter::kTxErrors);
    }
  }

  void send_ack(std::uint32_t seq, const net::SocketAddress& to, net::ConfigStatus status,
                std::uint64_t first_frame, std::uint32_t mask, std::string_view reason) {
    net::ConfigAck a;
    a.status = static_cast<std::uint8_t>(status);
    a.first_frame = first_frame;
    a.applied_mask = mask;
    net::set_text(a.reason, reason);
    std::array<std::uint8_t, net::kHeaderSize + net::ConfigAck::kWireSize> buf;
    const std::size_t n = net::encode(seq, a, buf);
    if (status != net::ConfigStatus::kApplied) count(Counter::kConfigRefused);
    if (!ep->send_to(to, std::span<const std::uint8_t>(buf.data(), n))) count(Counter::kTxErrors);
  }

  // ---- trigger thread ----

  void trigger_loop() {
    for (;;) {
      const int n = ep->receive(rx_batch);
      if (n <= 0) {
        if (ep->is_shut_down()) return;
        continue;  // socket error: counted by the kernel; go on
      }
      for (int i = 0; i < n; ++i) handle_datagram(rx_batch[static_cast<std::size_t>(i)]);
    }
  }

  void handle_datagram(const net::RxDatagram& d) {
    count(Counter::kDatagramsRx);
    if (!d.allowed) return count(Counter::kDropNotAllowed);
    if (!d.on_interface) return count(Counter::kDropWrongInterface);
    if (d.truncated) return count(Counter::kDropOversized);
    net::Packet p;  // the rest of PROTOCOL.md's validation order: net::parse_request
    const DecodeStatus s = net::parse_request(d.bytes(), &p);
    if (s == DecodeStatus::kBadMajor) return refuse_version(d);
    if (s != DecodeStatus::kOk) return count(drop_counter(s));
    switch (p.type()) {
      case net::MsgType::kTrigger: {
        net::Trigger t;
        const DecodeStatus ds = net::decode_payload(p, &t);
        if (ds != DecodeStatus::kOk) return count(drop_counter(ds));
        return handle_trigger(p.header.seq, t, d);
      }
      case net::MsgType::kConfig: {
        net::Config c;
        const DecodeStatus ds = net::decode_payload(p, &c);
        if (ds != DecodeStatus::kOk) return count(drop_counter(ds));
        return handle_config(p.header.seq, c, d);
      }
      case net::MsgType::kStatusRequest:
      case net::MsgType::kHello: {
        ServiceJob j;
        j.type = p.type();
        j.seq = p.header.seq;
        j.reply_to = d.source;
        if (p.type() == net::MsgType::kHello) {
          net::Hello h;
          const DecodeStatus ds = net::decode_payload(p, &h);
          if (ds != DecodeStatus::kOk) return count(drop_counter(ds));
          j.t_send_ns = h.t_send_ns;
          count(Counter::kHelloRx);
        } else {
          net::StatusRequest r;
          const DecodeStatus ds = net::decode_payload(p, &r);
          if (ds != DecodeStatus::kOk) return count(drop_counter(ds));
          j.t_send_ns = r.t_send_ns;
          count(Counter::kStatusRx);
        }
        if (!service_jobs.try_push(j)) return count(Counter::kQueueOverflow);
        service_bell.ring();
        return;
      }
      default:
        return count(Counter::kDropWrongDirection);
    }
  }

  // A datagram of another major version is not served, but answered with
  // VERSION_REFUSED (no larger than what it answers, to allowlisted sources
  // only), so that a client of another version learns why at once.
  void refuse_version(const net::RxDatagram& d) {
    count(Counter::kDropBadMajor);
    std::uint32_t seq = 0;
    net::VersionRefused v;
    if (!net::version_refusal_for(d.bytes(), &seq, &v)) return;
    std::array<std::uint8_t, net::kHeaderSize + net::VersionRefused::kWireSize> buf;
    const std::size_t n = net::encode(seq, v, buf);
    if (!ep->send_to(d.source, std::span<const std::uint8_t>(buf.data(), n)))
      count(Counter::kTxErrors);
  }

  int find_preset(std::uint16_t id) const {
    for (std::size_t i = 0; i < cfg.presets.size(); ++i) {
      if (cfg.presets[i].id == id) return static_cast<int>(i);
    }
    return -1;
  }

  void handle_trigger(std::uint32_t seq, const net::Trigger& t, const net::RxDatagram& d) {
    count(Counter::kTriggersRx);
    last_ts_source.store(static_cast<std::uint8_t>(d.t_rx_source), std::memory_order_relaxed);
    if (d.t_rx_source == net::TimestampSource::kUser) count(Counter::kNoKernelTimestamp);
    if (have_seq) {
      const std::int32_t dist = net::seq_distance(seq, last_seq);
      if (dist > 1) count(Counter::kSeqGaps, static_cast<std::uint64_t>(dist - 1));
      if (dist <= 0) count(Counter::kSeqStale);
      if (dist > 0) last_seq = seq;
    } else {
      have_seq = true;
      last_seq = seq;
    }
    if (forget_preset.load(std::memory_order_relaxed) &&
        forget_preset.exchange(false, std::memory_order_acq_rel)) {
      requested_preset = 0;  // the live view applied settings: as after a CONFIG
    }
    int preset = -1;
    if (t.preset_id != 0) {
      preset = find_preset(t.preset_id);
      if (preset < 0) return answer_now(seq, t, d, ResultStatus::kBadPreset);
    }
    std::uint8_t expected = kCamIdle;
    if (!cam_state.compare_exchange_strong(expected, kCamBusy, std::memory_order_acq_rel)) {
      return answer_now(seq, t, d, ResultStatus::kBusy);
    }
    std::uint8_t slot = 0;
    if (!free_slots.try_pop(&slot)) {  // the vision thread is behind
      count(Counter::kQueueOverflow);
      cam_state.store(kCamIdle, std::memory_order_release);
      return answer_now(seq, t, d, ResultStatus::kBusy);
    }
    Job j;
    j.seq = seq;
    j.t_send_ns = t.t_send_ns;
    j.t_rx_ns = d.t_rx_ns;
    j.ts_source = d.t_rx_source;
    j.reply_to = d.source;
    j.slot = slot;
    j.frame = frames_started.load(std::memory_order_relaxed) + 1;
    frames_started.store(j.frame, std::memory_order_release);
    if (preset >= 0 && t.preset_id != requested_preset) {
      j.apply_preset =
          static_cast<std::int16_t>(preset);  // the readout thread configures, then starts
      requested_preset = t.preset_id;
    } else {
      j.start_status = camera->start(j.frame, d.t_rx_ns, &j.t_start_ns);
    }
    if (!jobs.try_push(j)) {  // cannot happen while cam_state guards it; counted if it does
      count(Counter::kQueueOverflow);
      free_slots.try_push(slot);
      cam_state.store(kCamIdle, std::memory_order_release);
      return answer_now(seq, t, d, ResultStatus::kBusy);
    }
    readout_bell.ring();
  }

  // Why a CONFIG is refused before it is queued (kApplied: it is not), as
  // PROTOCOL.md's CONFIG_ACK says it; the trigger thread and the live view.
  // The reason goes into `why` as CONFIG_ACK carries it (no allocation).
  net::ConfigStatus config_refusal(const net::Config& c,
                                   std::array<char, net::kReasonSize>* why) const {
    using net::ConfigStatus;
    const CameraInfo& info = camera->info();
    const auto refuse = [why](ConfigStatus s, std::string_view text) {
      net::set_text(*why, text);
      return s;
    };
    if (c.mask == 0) return refuse(ConfigStatus::kEmpty, "mask is 0: nothing to change");
    if ((c.mask & ~net::kConfigKnownMask) != 0)
      return refuse(ConfigStatus::kUnsupported, "unknown mask bits");
    if ((c.mask & net::kConfigRoi) != 0) {
      const Roi r{c.roi_x, c.roi_y, c.roi_width, c.roi_height};
      // check_roi builds its message only on failure (start-up style, rare).
      const std::string bad = check_roi(r, info);
      if (!bad.empty()) return refuse(ConfigStatus::kBadRoi, bad);
    }
    if ((c.mask & net::kConfigExposure) != 0 &&
        (c.exposure_ns < info.exposure_min_ns || c.exposure_ns > info.exposure_max_ns)) {
      return refuse(ConfigStatus::kBadExposure, "exposure_ns outside the camera's range");
    }
    if ((c.mask & net::kConfigJoint) != 0 && c.joint >= kJointTypeCount) {
      return refuse(ConfigStatus::kBadJoint, "joint must be 0..3");
    }
    if ((c.mask & net::kConfigStripeMethod) != 0 &&
        !stripe_method_from_wire(c.stripe_method, cfg.vision.method)) {
      return refuse(ConfigStatus::kBadStripeMethod, "stripe_method must be 0..3");
    }
    return ConfigStatus::kApplied;
  }

  void handle_config(std::uint32_t seq, const net::Config& c, const net::RxDatagram& d) {
    count(Counter::kConfigRx);
    using net::ConfigStatus;
    auto refuse = [&](ConfigStatus s, std::string_view why) {
      send_ack(seq, d.source, s, 0, 0, why);
    };
    std::array<char, net::kReasonSize> why{};
    const ConfigStatus refused = config_refusal(c, &why);
    if (refused != ConfigStatus::kApplied) return refuse(refused, net::get_text(why));
    ConfigJob j;
    j.seq = seq;
    j.reply_to = d.source;
    j.config = c;
    if (!configs.try_push(j)) {
      count(Counter::kQueueOverflow);
      return refuse(ConfigStatus::kCameraError, "too many CONFIGs pending");
    }
    requested_preset = 0;  // a CONFIG overrides the preset in force
    readout_bell.ring();
  }

  // ---- readout thread ----

  void readout_loop() {
    for (;;) {
      const std::uint32_t seen = readout_bell.armed();
      Job j;
      if (jobs.try_pop(&j)) {
        run_job(j);
        continue;
      }
      if (!configs.empty() || !http_configs.empty()) {
        std::uint8_t expected = kCamIdle;
        if (cam_state.compare_exchange_strong(expected, kCamBusy, std::memory_order_acq_rel)) {
          apply_configs();
          cam_state.store(kCamIdle, std::memory_order_release);
          send_acks();
        }
        continue;  // else a frame was just started: its job is on its way
      }
      if (stop_readout.load(std::memory_order_acquire)) return;
      readout_bell.wait(seen);
    }
  }

  void run_job(const Job& j) {
    FrameSlot& s = slots[j.slot];
    s.job = j;
    s.status = j.start_status;
    if (j.apply_preset >= 0) {
      const Preset& p = cfg.presets[static_cast<std::size_t>(j.apply_preset)];
      CameraSettings ns = camera->settings();
      if (p.roi) ns.roi = *p.roi;
      if (p.exposure_ns) ns.exposure_ns = *p.exposure_ns;
      const bool ok = ns == camera->settings() || camera->configure(ns).empty();
      publish_settings();
      if (p.joint) joint = *p.joint;
      if (p.method) method = *p.method;
      preset_in_force = p.id;
      s.status = ok ? camera->start(j.frame, j.t_rx_ns, &s.job.t_start_ns) : CameraStatus::kError;
    }
    const Roi roi = camera->settings().roi;
    s.roi = roi;
    s.joint = joint;
    s.method = method;
    s.preset_id = preset_in_force;
    s.t_ready_ns = 0;
    if (s.status == CameraStatus::kOk) {
      s.image = cv::Mat(roi.height, roi.width, camera->info().cv_type, s.storage.data());
      s.status = camera->wait_frame(s.image, &s.t_ready_ns);
      if (s.status == CameraStatus::kOk)
        s.job.t_start_ns = camera->frame_start_ns(s.job.t_start_ns);
    }
    s.t_acquired_ns = now();
    // The camera is free once the frame is read out: CONFIGs waiting for a
    // gap between frames are applied now (no frame can start while the
    // camera is marked busy), then the next trigger may start, and only then
    // does the frame go to vision, so that its RESULT can never reach the
    // robot before the camera is ready for the next trigger.
    apply_configs();
    const std::uint64_t b = busy_count.load(std::memory_order_relaxed);
    busy_ring[b % kLatencyWindow].store(now() - j.t_rx_ns, std::memory_order_relaxed);
    busy_count.store(b + 1, std::memory_order_release);
    cam_state.store(kCamIdle, std::memory_order_release);
    frames.try_push(j.slot);  // capacity >= frame buffers: never full
    vision_bell.ring();
    send_acks();
  }

  // CONFIG_ACKs go out after the camera is free again, so that a robot that
  // triggers as soon as it has the ACK never meets a busy camera.
  void send_acks() {
    for (std::size_t i = 0; i < pending_ack_count; ++i) {
      const PendingAck& a = pending_acks[i];
      send_ack(a.seq, a.reply_to, a.status, a.first_frame, a.mask, net::get_text(a.reason));
    }
    pending_ack_count = 0;
  }

  void apply_configs() {
    ConfigJob cj;
    while (pending_ack_count < pending_acks.size() &&
           (configs.try_pop(&cj) || http_configs.try_pop(&cj))) {
      const net::Config& c = cj.config;
      CameraSettings ns = camera->settings();
      if ((c.mask & net::kConfigRoi) != 0)
        ns.roi = Roi{c.roi_x, c.roi_y, c.roi_width, c.roi_height};
      if ((c.mask & net::kConfigExposure) != 0) ns.exposure_ns = c.exposure_ns;
      if (!(ns == camera->settings())) {
        const std::string why = camera->configure(ns);
        if (!why.empty()) {
          queue_ack(cj, net::ConfigStatus::kCameraError, 0, 0, why);
          continue;
        }
        publish_settings();
      }
      if ((c.mask & net::kConfigJoint) != 0) joint = static_cast<JointType>(c.joint);
      if ((c.mask & net::kConfigStripeMethod) != 0) {
        method = *stripe_method_from_wire(c.stripe_method, cfg.vision.method);
      }
      preset_in_force = 0;
      // No frame starts while the camera is marked busy, so the next one is
      // the first with the new values.
      const std::uint64_t first = frames_started.load(std::memory_order_acquire) + 1;
      queue_ack(cj, net::ConfigStatus::kApplied, first, c.mask, "");
    }
  }

  void queue_ack(const ConfigJob& cj, net::ConfigStatus st, std::uint64_t first, std::uint32_t mask,
                 std::string_view why) {
    if (cj.from_http) {  // not a datagram: the protocol's counters do not count it
      HttpAck a;
      a.seq = cj.seq;
      a.status = st;
      a.first_frame = first;
      net::set_text(a.reason, why);
      http_acks.try_push(a);  // room for every queued job; the live view polls it
      return;
    }
    PendingAck& a = pending_acks[pending_ack_count++];  // at most one per queued CONFIG
    a.seq = cj.seq;
    a.reply_to = cj.reply_to;
    a.status = st;
    a.first_frame = first;
    a.mask = mask;
    net::set_text(a.reason, why);
  }

  // ---- vision thread ----

  void vision_loop() {
    for (;;) {
      const std::uint32_t seen = vision_bell.armed();
      std::uint8_t idx = 0;
      if (frames.try_pop(&idx)) {
        process_slot(slots[idx]);
        free_slots.try_push(idx);
        continue;
      }
      if (stop_vision.load(std::memory_order_acquire)) return;
      vision_bell.wait(seen);
    }
  }

  void process_slot(FrameSlot& s) {
    s.t_vision_start_ns = now();
    const Job& j = s.job;
    net::Result r = base_result(j.seq, j.t_send_ns, j.t_rx_ns, j.ts_source);
    r.frame = j.frame;
    r.joint = static_cast<std::uint8_t>(s.joint);
    r.roi_x = static_cast<std::uint16_t>(s.roi.x);
    r.roi_y = static_cast<std::uint16_t>(s.roi.y);
    r.roi_width = static_cast<std::uint16_t>(s.roi.width);
    r.roi_height = static_cast<std::uint16_t>(s.roi.height);
    r.preset_id = s.preset_id;
    if (s.status != CameraStatus::kOk) {
      const bool timeout = s.status == CameraStatus::kTimeout;
      count(timeout ? Counter::kCameraTimeouts : Counter::kCameraErrors);
      r.status = static_cast<std::uint8_t>(timeout ? ResultStatus::kCameraTimeout
                                                   : ResultStatus::kCameraError);
      send_result(j.seq, r, j.reply_to);
      record_frame(s, r, false);
      publish_live(s, r, nullptr, nullptr);
      return;
    }
    r.start_offset_ns = j.t_start_ns - j.t_rx_ns;
    const auto pi = static_cast<std::size_t>(pipeline_index(s.joint, s.method));
    vision::Pipeline& p = *pipelines[pi];
    SeamTrack& track = tracks[pi];
    const TrackFrame tf{s.job.frame, s.job.t_start_ns, s.preset_id,
                        s.roi,       s.joint,          cfg.vision.max_gap_mm};
    vision::SeamWindow window;
    const SeamMeasurement measured =
        p.process(s.image, s.roi, nullptr, track.window(cfg.vision.tracking, tf, &window));
    s.t_vision_end_ns = now();
    // The answer as the track judges it (an ok one it contradicts: low_quality).
    const SeamMeasurement m = track.observe(cfg.vision.tracking, tf, measured, p.last_features());
    r.status = static_cast<std::uint8_t>(m.status);
    r.quality = m.quality;
    if (m.status == SeamStatus::kOk) {
      r.p_S_mm = {m.p_S.x(), m.p_S.y(), m.p_S.z()};
      r.alpha_rad = m.alpha_rad;
      r.gap_mm = m.gap_mm;
      r.mismatch_mm = m.mismatch_mm;
      r.width_mm = m.width_mm;
      r.column_px = m.column;
      // t_seam: the seam's own column (full-frame -> ROI-relative).
      const double off = readout.column_offset_ns(m.column - s.roi.x, s.roi);
      r.seam_offset_ns = r.start_offset_ns + static_cast<std::int64_t>(std::llround(off));
    }
    send_result(j.seq, r, j.reply_to);
    record_stages(s, r.t_tx_ns);
    record_frame(s, r, true);
    publish_live(s, r, &p, &track.ok_track());
  }

  // After the RESULT is sent: the frame into the recorder's ring (a copy
  // into a preallocated slot, or skipped while a dump holds it).
  void record_frame(const FrameSlot& s, const net::Result& r, bool has_image) {
    if (!recorder) return;
    RecordedFrame m;
    m.result = r;
    m.roi = s.roi;
    m.joint = s.joint;
    m.method = s.method;
    m.has_image = has_image;
    recorder->record(s.image, m);
  }

  // After the RESULT is sent: the frame into the live view's back slot (copies
  // into preallocated buffers only), published with one atomic exchange.
  void publish_live(const FrameSlot& s, const net::Result& r, const vision::Pipeline* p,
                    const OkTrack* t) {
    if (!live) return;
    LiveSnapshot& ls = live->back();
    ls.sequence = live->published() + 1;
    ls.result = r;
    ls.roi = s.roi;
    ls.camera_status = static_cast<std::uint8_t>(s.status);
    ls.image_width = ls.image_height = ls.stripe_count = ls.profile_count = 0;
    ls.track_valid = t != nullptr && t->valid();
    ls.track_ok_frames = t != nullptr ? t->ok_count() : 0;
    if (p != nullptr && s.image.data != nullptr &&
        static_cast<std::size_t>(s.image.cols) * static_cast<std::size_t>(s.image.rows) <=
            ls.image.size()) {
      const int w = s.image.cols;
      ls.image_16bit = s.image.depth() == CV_16U;
      for (int y = 0; y < s.image.rows; ++y) {
        std::uint8_t* out = ls.image.data() + static_cast<std::size_t>(y) * w;
        if (ls.image_16bit) {
          const auto* in = s.image.ptr<std::uint16_t>(y);
          for (int x = 0; x < w; ++x) out[x] = static_cast<std::uint8_t>(in[x] >> 8);
        } else {
          std::memcpy(out, s.image.ptr<std::uint8_t>(y), static_cast<std::size_t>(w));
        }
      }
      ls.image_width = w;
      ls.image_height = s.image.rows;
      const vision::StripeColumns& sc = p->last_stripe();
      const int ns = std::min(sc.count, static_cast<int>(ls.stripe_row_px.size()));
      for (int i = 0; i < ns; ++i) {
        ls.stripe_row_px[static_cast<std::size_t>(i)] =
            sc.valid[static_cast<std::size_t>(i)] != 0 ? sc.row_px[static_cast<std::size_t>(i)]
                                                       : std::numeric_limits<float>::quiet_NaN();
      }
      ls.stripe_count = ns;
      const vision::Profile& pr = p->last_profile();
      const int np = std::min(pr.count, static_cast<int>(ls.profile_y_mm.size()));
      for (int i = 0; i < np; ++i) {
        ls.profile_y_mm[static_cast<std::size_t>(i)] =
            static_cast<float>(pr.y_mm[static_cast<std::size_t>(i)]);
        ls.profile_z_mm[static_cast<std::size_t>(i)] =
            static_cast<float>(pr.z_mm[static_cast<std::size_t>(i)]);
      }
      ls.profile_count = np;
    }
    live->publish();
  }

  // The frame's stage durations into the rings; a slow one is counted and
  // handed to the service thread for its log line (never logged here).
  void record_stages(const FrameSlot& s, Nanos t_tx_ns) {
    const Job& j = s.job;
    std::array<std::int64_t, kStageCount> st{};
    st[kStageRxStart] = j.t_start_ns - j.t_rx_ns;
    st[kStageAcquire] = s.t_acquired_ns - j.t_start_ns;
    st[kStageQueue] = s.t_vision_start_ns - s.t_acquired_ns;
    st[kStageVision] = s.t_vision_end_ns - s.t_vision_start_ns;
    st[kStageSend] = t_tx_ns - s.t_vision_end_ns;
    st[kStageTotal] = t_tx_ns - j.t_start_ns;
    const std::uint64_t k = lat_count.load(std::memory_order_relaxed);
    lat_start[k % kLatencyWindow].store(st[kStageRxStart], std::memory_order_relaxed);
    lat_tx[k % kLatencyWindow].store(t_tx_ns - j.t_rx_ns, std::memory_order_relaxed);
    for (std::size_t i = 0; i < kStageCount; ++i)
      stage_ring[k % kLatencyWindow][i].store(st[i], std::memory_order_relaxed);
    lat_count.store(k + 1, std::memory_order_release);
    hist_rx_start.record(st[kStageRxStart]);
    hist_start_sent.record(st[kStageTotal]);
    if (!(s.roi == vision_ring_roi)) {
      vision_ring_roi = s.roi;
      vision_count.store(0, std::memory_order_release);
      vision_ring_roi_packed.store(pack_roi(s.roi), std::memory_order_release);
    }
    const std::uint64_t v = vision_count.load(std::memory_order_relaxed);
    vision_ring[v % kLatencyWindow].store(st[kStageVision], std::memory_order_relaxed);
    vision_count.store(v + 1, std::memory_order_release);
    if (st[kStageTotal] > cfg.realtime.slow_result_ns) {
      count(Counter::kSlowResults);
      SlowRecord rec;
      rec.frame = j.frame;
      rec.seq = j.seq;
      rec.stages = st;
      if (slow_log.try_push(rec)) {
        service_bell.ring();
      } else {
        slow_log_lost.fetch_add(1, std::memory_order_relaxed);
      }
    }
  }

  // ---- service thread ----

  void service_loop() {
    std::vector<std::int64_t> a(kLatencyWindow), b(kLatencyWindow);
    for (;;) {
      const std::uint32_t seen = service_bell.armed();
      SlowRecord rec;
      if (slow_log.try_pop(&rec)) {
        log_slow(rec);
        continue;
      }
      ServiceJob j;
      if (service_jobs.try_pop(&j)) {
        if (j.type == net::MsgType::kHello) {
          send_capabilities(j, a, b);
        } else {
          send_status(j, a, b);
        }
        continue;
      }
      if (stop_service.load(std::memory_order_acquire)) return;
      service_bell.wait(seen);
    }
  }

  // At most one line a second; the ones in between are summed into the next.
  void log_slow(const SlowRecord& rec) {
    const Nanos t = now();
    if (slow_logged_ns != 0 && t - slow_logged_ns < kNanosPerSecond) {
      ++slow_suppressed;
      return;
    }
    slow_logged_ns = t;
    std::string line = "seamtrackd: slow result: frame " + std::to_string(rec.frame) + " seq " +
                       std::to_string(rec.seq) + ":";
    for (std::size_t i = 0; i < kStageCount; ++i) {
      char buf[64];
      std::snprintf(buf, sizeof buf, " %s %.1f us", kStageNames[i],
                    static_cast<double>(rec.stages[i]) * 1e-3);
      line += buf;
    }
    char tail[128];
    std::snprintf(tail, sizeof tail, " (bound %.1f ms; %llu slow so far, %llu not logged)\n",
                  static_cast<double>(cfg.realtime.slow_result_ns) * 1e-6,
                  static_cast<unsigned long long>(counter(Counter::kSlowResults)),
                  static_cast<unsigned long long>(slow_suppressed +
                                                  slow_log_lost.load(std::memory_order_relaxed)));
    line += tail;
    std::fputs(line.c_str(), stderr);
  }

  void send_status(const ServiceJob& j, std::vector<std::int64_t>& a,
                   std::vector<std::int64_t>& b) {
    net::StatusReply s;
    s.t_send_ns = j.t_send_ns;
    s.uptime_ns = now() - t_boot_ns;
    s.frames = frames_started.load();
    s.firmware_major = kFirmwareMajor;
    s.firmware_minor = kFirmwareMinor;
    s.firmware_patch = kFirmwarePatch;
    s.clock_state = static_cast<std::uint8_t>(cfg.clock);
    s.timestamp_source = last_ts_source.load();
    s.camera_backend = static_cast<std::uint8_t>(camera->info().backend);
    for (std::size_t i = 0; i < net::kCounterSlots; ++i) s.counters[i] = counters[i].load();
    const std::size_t n =
        static_cast<std::size_t>(std::min<std::uint64_t>(lat_count.load(), kLatencyWindow));
    for (std::size_t i = 0; i < n; ++i) {
      a[i] = lat_start[i].load(std::memory_order_relaxed);
      b[i] = lat_tx[i].load(std::memory_order_relaxed);
    }
    if (n > 0) {
      std::sort(a.begin(), a.begin() + static_cast<std::ptrdiff_t>(n));
      std::sort(b.begin(), b.begin() + static_cast<std::ptrdiff_t>(n));
      const std::size_t i50 = (n - 1) / 2;
      const std::size_t i99 =
          std::min(n - 1, static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(n))) - 1);
      s.rx_to_start_p50_ns = a[i50];
      s.rx_to_start_p99_ns = a[i99];
      s.rx_to_start_max_ns = a[n - 1];
      s.rx_to_tx_p50_ns = b[i50];
      s.rx_to_tx_p99_ns = b[i99];
      s.rx_to_tx_max_ns = b[n - 1];
    }
    s.latency_window = static_cast<std::uint32_t>(n);
    std::array<std::uint8_t, net::kHeaderSize + net::StatusReply::kWireSize> buf;
    const std::size_t len = net::encode(j.seq, s, buf);
    if (!ep->send_to(j.reply_to, std::span<const std::uint8_t>(buf.data(), len)))
      count(Counter::kTxErrors);
  }

  // The shortest trigger period the daemon serves without BUSY at these
  // settings: the longest of the camera's modelled frame time (latency,
  // jitter, exposure, readout), the measured time the camera was held per
  // frame (receive -> free for the next trigger; p99 of the last 1024 frames
  // since the settings changed) and the vision pipeline's measured time per
  // frame (p99 since the ROI changed; triggers faster than that fill the
  // frame buffers: BUSY with queue_overflow).
  Nanos frame_period_ns(const Roi& roi, Nanos exposure_ns, std::vector<std::int64_t>& a,
                        std::vector<std::int64_t>& b) const {
    Nanos period = model_frame_ns(roi, exposure_ns);
    const auto p99 = [](std::vector<std::int64_t>& v, std::size_t n) -> std::int64_t {
      if (n == 0) return 0;
      std::sort(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n));
      return v[std::min(n - 1,
                        static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(n))) - 1)];
    };
    const std::size_t nb =
        static_cast<std::size_t>(std::min<std::uint64_t>(busy_count.load(), kLatencyWindow));
    for (std::size_t i = 0; i < nb; ++i) a[i] = busy_ring[i].load(std::memory_order_relaxed);
    period = std::max(period, p99(a, nb));
    const bool same_roi = vision_ring_roi_packed.load(std::memory_order_acquire) == pack_roi(roi);
    const std::size_t nv =
        same_roi
            ? static_cast<std::size_t>(std::min<std::uint64_t>(vision_count.load(), kLatencyWindow))
            : 0;
    for (std::size_t i = 0; i < nv; ++i) b[i] = vision_ring[i].load(std::memory_order_relaxed);
    period = std::max(period, p99(b, nv));
    return period;
  }

  void send_capabilities(const ServiceJob& j, std::vector<std::int64_t>& a,
                         std::vector<std::int64_t>& b) {
    const CameraInfo& info = camera->info();
    net::Capabilities c;
    c.t_send_ns = j.t_send_ns;
    c.readout_full_frame_ns = static_cast<std::int64_t>(std::llround(readout.full_frame_ms * 1e6));
    c.firmware_major = kFirmwareMajor;
    c.firmware_minor = kFirmwareMinor;
    c.firmware_patch = kFirmwarePatch;
    c.camera_backend = static_cast<std::uint8_t>(info.backend);
    c.timestamp_source = static_cast<std::uint8_t>(ep->timestamp_source());
    c.clock_state = static_cast<std::uint8_t>(cfg.clock);
    c.image_width = static_cast<std::uint16_t>(info.image.width);
    c.image_height = static_cast<std::uint16_t>(info.image.height);
    // The settings the readout thread applied last (a CONFIG or a preset).
    const Roi roi = published_roi();
    const Nanos exposure = current_exposure_ns.load(std::memory_order_relaxed);
    c.roi_x = static_cast<std::uint16_t>(roi.x);
    c.roi_y = static_cast<std::uint16_t>(roi.y);
    c.roi_width = static_cast<std::uint16_t>(roi.width);
    c.roi_height = static_cast<std::uint16_t>(roi.height);
    c.min_roi_width = static_cast<std::uint16_t>(info.min_roi_width);
    c.min_roi_height = static_cast<std::uint16_t>(info.min_roi_height);
    c.joint_mask = 0x0F;
    c.method_mask = 0x0F;
    c.exposure_min_ns = info.exposure_min_ns;
    c.exposure_max_ns = info.exposure_max_ns;
    c.exposure_ns = exposure;
    const Nanos period = frame_period_ns(roi, exposure, a, b);
    c.max_trigger_rate_hz =
        period > 0 ? static_cast<std::uint32_t>(std::min<Nanos>(
                         kNanosPerSecond / period, std::numeric_limits<std::uint32_t>::max()))
                   : 0;
    net::set_text(c.sensor_id, cfg.sensor_id);
    std::array<std::uint8_t, net::kHeaderSize + net::Capabilities::kWireSize> buf;
    const std::size_t len = net::encode(j.seq, c, buf);
    if (!ep->send_to(j.reply_to, std::span<const std::uint8_t>(buf.data(), len)))
      count(Counter::kTxErrors);
  }
};

// ---- Daemon ----

Daemon::Daemon(const DaemonConfig& config, std::unique_ptr<Camera> camera)
    : impl_(std::make_unique<Impl>(config, std::move(camera))) {}

Daemon::~Daemon() {
  stop();
}

void Daemon::start() {
  Impl& d = *impl_;
  if (d.running.exchange(true)) return;
  const RealtimeConfig& rt = d.cfg.realtime;
  if (rt.policy != RealtimePolicy::kOff && rt.lock_memory) {
    // Every buffer exists now (constructor): lock them and the code of the
    // frame path, not every library loaded (firmware/README.md, "Memory").
    std::string err;
    if (!lock_hot_memory(kHotLibraries, &err)) {
      if (rt.policy == RealtimePolicy::kFatal) {
        d.running = false;
        throw std::runtime_error("realtime: " + err);
      }
      d.warn("realtime: " + err);
    }
  }
  // The threads get a bounded stack (kThreadStackBytes, locked by each
  // real-time thread) instead of the process default (8 MiB).
  pthread_attr_t saved_attr;
  const bool have_default = pthread_getattr_default_np(&saved_attr) == 0;
  if (have_default) {
    pthread_attr_t bounded;
    pthread_attr_init(&bounded);
    pthread_attr_setstacksize(&bounded, kThreadStackBytes);
    pthread_setattr_default_np(&bounded);
    pthread_attr_destroy(&bounded);
  }
  std::promise<std::string> p_trig, p_read, p_vis;
  auto f_trig = p_trig.get_future();
  auto f_read = p_read.get_future();
  auto f_vis = p_vis.get_future();
  d.readout_thread = std::thread([&d, p = std::move(p_read), &rt]() mutable {
    p.set_value(d.realtime_setup("st-readout", rt.worker_priority, rt.readout_cpu));
    d.readout_loop();
  });
  d.vision_thread = std::thread([&d, p = std::move(p_vis), &rt]() mutable {
    // Below the readout thread: with SCHED_FIFO at equal priority on one CPU
    // a long vision frame would keep the readout thread (and so the camera)
    // from the next trigger.
    p.set_value(d.realtime_setup(
        "st-vision", std::max(1, rt.worker_priority - kVisionPriorityBelow), rt.worker_cpu));
    d.vision_loop();
  });
  d.service_thread = std::thread([&d] {
    set_thread_name("st-service");
    d.service_loop();
  });
  d.trigger_thread = std::thread([&d, p = std::move(p_trig), &rt]() mutable {
    p.set_value(d.realtime_setup("st-trigger", rt.trigger_priority, rt.trigger_cpu));
    d.trigger_loop();
  });
  if (have_default) {
    pthread_setattr_default_np(&saved_attr);
    pthread_attr_destroy(&saved_attr);
  }
  std::string failures = f_trig.get() + f_read.get() + f_vis.get();
  if (!failures.empty()) {
    if (rt.policy == RealtimePolicy::kFatal) {
      stop();
      throw std::runtime_error("realtime: " + failures);
    }
    d.warn("realtime: " + failures + "running without it");
  }
  std::size_t locked = 0, resident = 0;
  if (memory_usage(&locked, &resident)) {
    d.counters[static_cast<std::size_t>(Counter::kMemoryLockedKib)].store(locked / 1024);
    d.counters[static_cast<std::size_t>(Counter::kMemoryResidentKib)].store(resident / 1024);
  }
}

std::string Daemon::memory_report() const {
  const auto kib = [this](Counter c) { return impl_->counter(c); };
  char buf[128];
  std::snprintf(buf, sizeof buf, "memory at start: locked %.1f MiB, resident %.1f MiB",
                static_cast<double>(kib(Counter::kMemoryLockedKib)) / 1024.0,
                static_cast<double>(kib(Counter::kMemoryResidentKib)) / 1024.0);
  return buf;
}

void Daemon::stop() {
  Impl& d = *impl_;
  if (!d.running.exchange(false)) return;
  d.ep->shutdown();
  if (d.trigger_thread.joinable()) d.trigger_thread.join();
  d.stop_readout = true;
  d.readout_bell.ring();
  if (d.readout_thread.joinable()) d.readout_thread.join();
  d.stop_vision = true;
  d.vision_bell.ring();
  if (d.vision_thread.joinable()) d.vision_thread.join();
  d.stop_service = true;
  d.service_bell.ring();
  if (d.service_thread.joinable()) d.service_thread.join();
  d.camera->abort();
}

net::SocketAddress Daemon::local_address() const {
  return impl_->ep->local_address();
}

CounterArray Daemon::counters() const {
  CounterArray out{};
  for (std::size_t i = 0; i < net::kCounterSlots; ++i) out[i] = impl_->counters[i].load();
  return out;
}

std::string Daemon::counters_report() const {
  const CounterArray c = counters();
  std::string out;
  for (std::size_t i = 0; i < static_cast<std::size_t>(Counter::kCount); ++i) {
    out += std::string(net::to_string(static_cast<Counter>(i))) + " " + std::to_string(c[i]) + "\n";
  }
  out += "frames " + std::to_string(impl_->frames_started.load()) + "\n";
  return out;
}

std::string Daemon::stage_report() const {
  const Impl& d = *impl_;
  const std::size_t n =
      static_cast<std::size_t>(std::min<std::uint64_t>(d.lat_count.load(), kLatencyWindow));
  std::string out;
  std::vector<std::int64_t> v(n);
  for (std::size_t st = 0; st < kStageCount; ++st) {
    for (std::size_t i = 0; i < n; ++i) v[i] = d.stage_ring[i][st].load(std::memory_order_relaxed);
    std::sort(v.begin(), v.end());
    char buf[160];
    if (n == 0) {
      std::snprintf(buf, sizeof buf, "%-17s no frames\n", kStageNames[st]);
    } else {
      const std::size_t i99 =
          std::min(n - 1, static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(n))) - 1);
      std::snprintf(buf, sizeof buf, "%-17s p50 %9.1f  p99 %9.1f  max %9.1f us (%zu frames)\n",
                    kStageNames[st], static_cast<double>(v[(n - 1) / 2]) * 1e-3,
                    static_cast<double>(v[i99]) * 1e-3, static_cast<double>(v[n - 1]) * 1e-3, n);
    }
    out += buf;
  }
  return out;
}

Recorder* Daemon::recorder() const {
  return impl_->recorder.get();
}

Daemon::SettingsOutcome Daemon::apply_settings(const net::Config& c, Nanos timeout_ns) {
  Impl& d = *impl_;
  SettingsOutcome out;
  std::array<char, net::kReasonSize> why{};
  out.status = d.config_refusal(c, &why);
  if (out.status != net::ConfigStatus::kApplied) {
    out.reason = net::get_text(why);
    return out;
  }
  static std::atomic<std::uint32_t> next_seq{1};
  ConfigJob j;
  j.seq = next_seq.fetch_add(1, std::memory_order_relaxed);
  j.config = c;
  j.from_http = true;
  if (!d.http_configs.try_push(j)) {
    return {net::ConfigStatus::kCameraError, 0, "too many settings changes pending"};
  }
  d.forget_preset.store(true, std::memory_order_release);
  d.readout_bell.ring();
  const Nanos deadline = d.now() + timeout_ns;
  for (;;) {
    HttpAck a;
    while (d.http_acks.try_pop(&a)) {
      if (a.seq == j.seq) return {a.status, a.first_frame, std::string(net::get_text(a.reason))};
    }
    if (d.now() > deadline) {
      return {net::ConfigStatus::kCameraError, 0,
              "not applied within " + std::to_string(static_cast<double>(timeout_ns) * 1e-9) +
                  " s (is the daemon running?)"};
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

TripleBuffer<LiveSnapshot>* Daemon::live_snapshots() const {
  return impl_->live.get();
}
const LatencyHistogram& Daemon::rx_start_histogram() const {
  return impl_->hist_rx_start;
}
const LatencyHistogram& Daemon::start_sent_histogram() const {
  return impl_->hist_start_sent;
}
std::uint64_t Daemon::results_with_status(net::ResultStatus s) const {
  const auto i = static_cast<std::size_t>(s) % impl_->results_by_status.size();
  return impl_->results_by_status[i].load(std::memory_order_relaxed);
}
bool Daemon::camera_busy() const {
  return impl_->cam_state.load(std::memory_order_relaxed) == kCamBusy;
}
std::uint64_t Daemon::frames_started() const {
  return impl_->frames_started.load(std::memory_order_relaxed);
}

Daemon::LatencySummary Daemon::latency_summary() const {
  const Impl& d = *impl_;
  const std::size_t n =
      static_cast<std::size_t>(std::min<std::uint64_t>(d.lat_count.load(), kLatencyWindow));
  std::vector<std::int64_t> a(n), b(n);
  for (std::size_t i = 0; i < n; ++i) {
    a[i] = d.lat_start[i].load(std::memory_order_relaxed);
    b[i] = d.lat_tx[i].load(std::memory_order_relaxed);
  }
  LatencySummary out;
  out.window = static_cast<std::uint32_t>(n);
  if (n == 0) return out;
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  const std::size_t i50 = (n - 1) / 2;
  const std::size_t i99 =
      std::min(n - 1, static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(n))) - 1);
  out.rx_to_start_p50 = a[i50];
  out.rx_to_start_p99 = a[i99];
  out.rx_to_start_max = a[n - 1];
  out.rx_to_tx_p50 = b[i50];
  out.rx_to_tx_p99 = b[i99];
  out.rx_to_tx_max = b[n - 1];
  return out;
}

std::vector<std::string> Daemon::warnings() const {
  std::lock_guard<std::mutex> lock(impl_->warn_mutex);
  return impl_->warns;
}

const DaemonConfig& Daemon::config() const {
  return impl_->cfg;
}

std::size_t Daemon::pipeline_count() const {
  return impl_->pipelines.size();
}

std::size_t Daemon::triangulation_table_count() const {
  std::vector<const vision::TriangulationTable*> seen;
  for (const auto& p : impl_->pipelines) {
    if (std::find(seen.begin(), seen.end(), &p->table()) == seen.end()) seen.push_back(&p->table());
  }
  return seen.size();
}

}  // namespace seamtrack::firmware
