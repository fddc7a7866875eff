// seamtrackd's live view: cpp-httplib's server over the daemon's read side.
#include "seamtrack/firmware/live_view.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <thread>
#include <vector>

// Last: <resolv.h>, which httplib.h includes, defines _res, a name Eigen uses.
#include <httplib.h>

namespace seamtrack::firmware {

namespace {

constexpr std::size_t kHttpWorkers = 2;  // besides the listener: the page polls a few endpoints

// The page, embedded at build time from firmware/web/index.html.
const unsigned char kPage[] = {
#include "live_view_page.inc"
};

constexpr std::array<net::ResultStatus, 10> kResultStatuses = {
    net::ResultStatus::kOk,          net::ResultStatus::kNoLine,
    net::ResultStatus::kNoSeam,      net::ResultStatus::kLowQuality,
    net::ResultStatus::kError,       net::ResultStatus::kBusy,
    net::ResultStatus::kCameraError, net::ResultStatus::kCameraTimeout,
    net::ResultStatus::kBadPreset,   net::ResultStatus::kShuttingDown};

bool is_gauge(net::Counter c) {
  return c == net::Counter::kMemoryLockedKib || c == net::Counter::kMemoryResidentKib;
}

std::string_view camera_status_name(std::uint8_t s) {
  switch (static_cast<CameraStatus>(s)) {
    case CameraStatus::kOk:
      return "ok";
    case CameraStatus::kError:
      return "error";
    case CameraStatus::kTimeout:
      return "timeout";
    case CameraStatus::kAborted:
      return "aborted";
  }
  return "unknown";
}

// NaN and infinities as JSON null.
nlohmann::json num(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

nlohmann::json result_json(const net::Result& r) {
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

std::string prom_seconds(std::int64_t ns) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", static_cast<double>(ns) * 1e-9);
  return buf;
}

void prom_histogram(std::string& out, const std::string& name, const std::string& help,
                    const LatencyHistogram& h) {
  out += "# HELP " + name + " " + help + "\n# TYPE " + name + " histogram\n";
  for (std::size_t b = 0; b < LatencyHistogram::kBoundsNs.size(); ++b) {
    out += name + "_bucket{le=\"" + prom_seconds(LatencyHistogram::kBoundsNs[b]) + "\"} " +
           std::to_string(h.cumulative(b)) + "\n";
  }
  // +Inf and _count from one read, so that they agree.
  const std::uint64_t all = h.cumulative(LatencyHistogram::kBoundsNs.size());
  out += name + "_bucket{le=\"+Inf\"} " + std::to_string(all) + "\n";
  out += name + "_sum " + prom_seconds(static_cast<std::int64_t>(h.sum_ns())) + "\n";
  out += name + "_count " + std::to_string(all) + "\n";
}

}  // namespace

struct LiveView::Impl {
  const Daemon& daemon;
  HttpConfig http;
  httplib::Server server;
  std::thread thread;
  int bound_port = -1;
  bool running = false;

  // The reader side of the daemon's triple buffer, one request at a time;
  // `latest` is the copy the requests read (the writer never sees this lock).
  mutable std::mutex read_mutex;
  mutable LiveSnapshot latest;

  Impl(const Daemon& d, const HttpConfig& h) : daemon(d), http(h) {}

  // The newest frame (sequence 0: none yet), copied out under the read lock.
  LiveSnapshot snapshot() const {
    std::lock_guard<std::mutex> lock(read_mutex);
    TripleBuffer<LiveSnapshot>* tb = daemon.live_snapshots();
    if (tb != nullptr && tb->update()) latest = tb->front();
    return latest;
  }

  std::string status_json() const {
    const LiveSnapshot s = snapshot();
    const CounterArray c = daemon.counters();
    nlohmann::json counters = nlohmann::json::object();
    for (std::size_t i = 0; i < static_cast<std::size_t>(net::Counter::kCount); ++i)
      counters[std::string(net::to_string(static_cast<net::Counter>(i)))] = c[i];
    nlohmann::json by_status = nlohmann::json::object();
    for (net::ResultStatus st : kResultStatuses)
      by_status[std::string(net::to_string(st))] = daemon.results_with_status(st);
    const Daemon::LatencySummary l = daemon.latency_summary();
    const DaemonConfig& cfg = daemon.config();
    nlohmann::json hist = nlohmann::json::array();
    const LatencyHistogram& h = daemon.rx_start_histogram();
    const LatencyHistogram& h2 = daemon.start_sent_histogram();
    std::uint64_t prev = 0, prev2 = 0;
    for (std::size_t b = 0; b <= LatencyHistogram::kBoundsNs.size(); ++b) {
      const std::uint64_t n = h.cumulative(b), n2 = h2.cumulative(b);
      hist.push_back({{"le_us", b < LatencyHistogram::kBoundsNs.size()
                                    ? nlohmann::json(LatencyHistogram::kBoundsNs[b] / 1000)
                                    : nlohmann::json(nullptr)},
                      {"rx_to_start", n - std::min(n, prev)},
                      {"start_to_result", n2 - std::min(n2, prev2)}});
      prev = n;
      prev2 = n2;
    }
    nlohmann::json j = {
        {"sensor_id", cfg.sensor_id},
        {"frames", daemon.frames_started()},
        {"counters", counters},
        {"results_by_status", by_status},
        {"latency_ns",
         {{"window", l.window},
          {"rx_to_start",
           {{"p50", l.rx_to_start_p50}, {"p99", l.rx_to_start_p99}, {"max", l.rx_to_start_max}}},
          {"rx_to_result",
           {{"p50", l.rx_to_tx_p50}, {"p99", l.rx_to_tx_p99}, {"max", l.rx_to_tx_max}}}}},
        {"latency_histogram", hist},
        {"camera",
         {{"backend", std::string(net::to_string(cfg.backend))},
          {"busy", daemon.camera_busy()},
          {"last_frame", s.sequence == 0 ? std::string("none")
                                         : std::string(camera_status_name(s.camera_status))}}},
        {"track", {{"valid", s.track_valid}, {"ok_frames", s.track_ok_frames}}},
        {"configuration",
         {{"source", cfg.source},
          {"udp", cfg.udp.bind_address + ":" + std::to_string(daemon.local_address().port)},
          {"interface", cfg.udp.interface},
          {"roi",
           {cfg.camera.roi.x, cfg.camera.roi.y, cfg.camera.roi.width, cfg.camera.roi.height}},
          {"exposure_us", static_cast<double>(cfg.camera.exposure_ns) * 1e-3},
          {"joint", std::string(to_string(cfg.vision.joint))},
          {"stripe_method", std::string(vision::to_string(cfg.vision.method))},
          {"quality_threshold", cfg.vision.quality_threshold},
          {"tracking_half_width_mm", cfg.vision.tracking.half_width_mm},
          {"settings", "read-only"}}},
        {"snapshot", s.sequence},
        {"result", s.sequence == 0 ? nlohmann::json(nullptr) : result_json(s.result)}};
    return j.dump();
  }

  std::string profile_json() const {
    const LiveSnapshot s = snapshot();
    nlohmann::json cols = nlohmann::json::array(), rows = nlohmann::json::array();
    for (int i = 0; i < s.stripe_count; ++i) {
      const float r = s.stripe_row_px[static_cast<std::size_t>(i)];
      if (!std::isfinite(r)) continue;
      cols.push_back(s.roi.x + i);
      rows.push_back(r);
    }
    nlohmann::json y = nlohmann::json::array(), z = nlohmann::json::array();
    for (int i = 0; i < s.profile_count; ++i) {
      y.push_back(s.profile_y_mm[static_cast<std::size_t>(i)]);
      z.push_back(s.profile_z_mm[static_cast<std::size_t>(i)]);
    }
    const net::Result& r = s.result;
    const bool ok =
        s.sequence != 0 && r.status == static_cast<std::uint8_t>(net::ResultStatus::kOk);
    // The seam normal in S: n = (0, sin alpha, -cos alpha) (core/seam.hpp).
    const nlohmann::json normal =
        ok ? nlohmann::json{0.0, std::sin(r.alpha_rad), -std::cos(r.alpha_rad)}
           : nlohmann::json(nullptr);
    nlohmann::json j = {{"snapshot", s.sequence},
                        {"frame", r.frame},
                        {"roi", {s.roi.x, s.roi.y, s.roi.width, s.roi.height}},
                        {"stripe", {{"column_px", cols}, {"row_px", rows}}},
                        {"profile", {{"y_mm", y}, {"z_mm", z}}},
                        {"seam", ok ? nlohmann::json{{"y_mm", r.p_S_mm[1]},
                                                     {"z_mm", r.p_S_mm[2]},
                                                     {"column_px", r.column_px},
                                                     {"row_px", num(seam_row(s))},
                                                     {"normal_S", normal}}
                                    : nlohmann::json(nullptr)},
                        {"result", s.sequence == 0 ? nlohmann::json(nullptr) : result_json(r)}};
    return j.dump();
  }

  // The stripe's full-frame row at the seam's column: the mean of the
  // nearest stripe rows either side (the seam often lies in a gap of the
  // stripe); NaN when neither side has one within kSeamRowSearch columns.
  static double seam_row(const LiveSnapshot& s) {
    constexpr long kSeamRowSearch = 64;  // columns, each side
    const double c = s.result.column_px - s.roi.x;
    if (!std::isfinite(c)) return std::nan("");
    const long i = std::lround(c);
    const auto row = [&s](long k) {
      return k >= 0 && k < s.stripe_count ? s.stripe_row_px[static_cast<std::size_t>(k)]
                                          : std::numeric_limits<float>::quiet_NaN();
    };
    double sum = 0.0;
    int n = 0;
    for (int dir = -1; dir <= 1; dir += 2) {
      for (long d = (dir < 0 ? 0 : 1); d <= kSeamRowSearch; ++d) {
        const float r = row(i + dir * d);
        if (std::isfinite(r)) {
          sum += r;
          ++n;
          break;
        }
      }
    }
    return n > 0 ? sum / n : std::nan("");
  }

  // PNG of the ROI; with the overlay the stripe (red) and the seam point
  // (green cross). Empty when there is no image yet.
  std::string frame_png(bool overlay) const {
    const LiveSnapshot s = snapshot();
    if (s.image_width <= 0 || s.image_height <= 0) return {};
    const cv::Mat gray(s.image_height, s.image_width, CV_8UC1,
                       const_cast<std::uint8_t*>(s.image.data()));
    cv::Mat out;
    if (overlay) {
      cv::cvtColor(gray, out, cv::COLOR_GRAY2BGR);
      for (int i = 0; i < s.stripe_count && i < s.image_width; ++i) {
        const float r = s.stripe_row_px[static_cast<std::size_t>(i)];
        if (!std::isfinite(r)) continue;
        const int y = static_cast<int>(std::lround(r)) - s.roi.y;
        if (y >= 0 && y < s.image_height) out.at<cv::Vec3b>(y, i) = cv::Vec3b(0, 0, 255);
      }
      const double row = seam_row(s);
      if (s.result.status == static_cast<std::uint8_t>(net::ResultStatus::kOk) &&
          std::isfinite(row)) {
        const cv::Point p(static_cast<int>(std::lround(s.result.column_px - s.roi.x)),
                          static_cast<int>(std::lround(row - s.roi.y)));
        cv::drawMarker(out, p, cv::Scalar(0, 255, 0), cv::MARKER_CROSS, 15, 1);
      }
    } else {
      out = gray;
    }
    std::vector<std::uint8_t> png;
    cv::imencode(".png", out, png);
    return std::string(png.begin(), png.end());
  }

  std::string metrics_text() const {
    const LiveSnapshot s = snapshot();
    const CounterArray c = daemon.counters();
    std::string out;
    for (std::size_t i = 0; i < static_cast<std::size_t>(net::Counter::kCount); ++i) {
      const auto ctr = static_cast<net::Counter>(i);
      const std::string base = "seamtrack_" + std::string(net::to_string(ctr));
      if (is_gauge(ctr)) {
        out += "# HELP " + base + " protocol STATUS slot " + std::to_string(i) +
               " (memory at start, KiB)\n# TYPE " + base + " gauge\n" + base + " " +
               std::to_string(c[i]) + "\n";
      } else {
        out += "# HELP " + base + "_total protocol counter " + std::string(net::to_string(ctr)) +
               " (STATUS slot " + std::to_string(i) + ")\n# TYPE " + base + "_total counter\n" +
               base + "_total " + std::to_string(c[i]) + "\n";
      }
    }
    out += "# HELP seamtrack_results_by_status_total RESULTs sent, by status\n";
    out += "# TYPE seamtrack_results_by_status_total counter\n";
    for (net::ResultStatus st : kResultStatuses) {
      out += "seamtrack_results_by_status_total{status=\"" + std::string(net::to_string(st)) +
             "\"} " + std::to_string(daemon.results_with_status(st)) + "\n";
    }
    out += "# HELP seamtrack_frames_total camera acquisitions started\n";
    out += "# TYPE seamtrack_frames_total counter\n";
    out += "seamtrack_frames_total " + std::to_string(daemon.frames_started()) + "\n";
    prom_histogram(out, "seamtrack_rx_to_start_seconds", "trigger receive to acquisition start",
                   daemon.rx_start_histogram());
    prom_histogram(out, "seamtrack_acquisition_to_result_seconds",
                   "acquisition start to RESULT sent", daemon.start_sent_histogram());
    const std::string backend(net::to_string(daemon.config().backend));
    out += "# HELP seamtrack_camera_busy 1 while the camera acquires a frame\n";
    out += "# TYPE seamtrack_camera_busy gauge\n";
    out += "seamtrack_camera_busy{backend=\"" + backend + "\"} " +
           std::string(daemon.camera_busy() ? "1" : "0") + "\n";
    out += "# HELP seamtrack_camera_last_frame the last frame's camera status (1 for it)\n";
    out += "# TYPE seamtrack_camera_last_frame gauge\n";
    for (std::uint8_t k = 0; k <= static_cast<std::uint8_t>(CameraStatus::kAborted); ++k) {
      out += "seamtrack_camera_last_frame{status=\"" + std::string(camera_status_name(k)) + "\"} " +
             std::string(s.sequence != 0 && s.camera_status == k ? "1" : "0") + "\n";
    }
    out += "# HELP seamtrack_track_valid 1 while the last frame's pipeline has a seam track\n";
    out += "# TYPE seamtrack_track_valid gauge\n";
    out += "seamtrack_track_valid " + std::string(s.track_valid ? "1" : "0") + "\n";
    out += "# HELP seamtrack_track_ok_frames ok results in the current seam track\n";
    out += "# TYPE seamtrack_track_ok_frames gauge\n";
    out += "seamtrack_track_ok_frames " + std::to_string(s.track_ok_frames) + "\n";
    return out;
  }

  void routes() {
    server.new_task_queue = [] { return new httplib::ThreadPool(kHttpWorkers); };
    server.Get("/", [](const httplib::Request&, httplib::Response& res) {
      res.set_content(reinterpret_cast<const char*>(kPage), sizeof kPage,
                      "text/html; charset=utf-8");
    });
    server.Get("/api/status", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(status_json(), "application/json");
    });
    server.Get("/api/profile.json", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(profile_json(), "application/json");
    });
    server.Get("/api/frame.png", [this](const httplib::Request& req, httplib::Response& res) {
      const bool overlay = req.has_param("overlay") && req.get_param_value("overlay") != "0";
      std::string png = frame_png(overlay);
      if (png.empty()) {
        res.status = 404;
        res.set_content("no frame yet\n", "text/plain");
        return;
      }
      res.set_header("Cache-Control", "no-store");
      res.set_content(std::move(png), "image/png");
    });
    server.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(metrics_text(), "text/plain; version=0.0.4");
    });
  }
};

LiveView::LiveView(const Daemon& daemon, const HttpConfig& http)
    : impl_(std::make_unique<Impl>(daemon, http)) {
  if (daemon.live_snapshots() == nullptr)
    throw std::runtime_error("live view: the daemon was built without http (config http.address)");
  impl_->routes();
  const std::string& a = http.address;
  impl_->bound_port = http.port == 0 ? impl_->server.bind_to_any_port(a)
                                     : (impl_->server.bind_to_port(a, http.port) ? http.port : -1);
  if (impl_->bound_port < 0) {
    throw std::runtime_error("live view: cannot listen on " + a + ":" + std::to_string(http.port));
  }
}

LiveView::~LiveView() {
  stop();
}

void LiveView::start() {
  if (impl_->running) return;
  impl_->running = true;
  impl_->thread = std::thread([this] { impl_->server.listen_after_bind(); });
}

void LiveView::stop() {
  if (!impl_->running) return;
  impl_->running = false;
  impl_->server.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

int LiveView::port() const {
  return impl_->bound_port;
}

std::string LiveView::status_json() const {
  return impl_->status_json();
}
std::string LiveView::profile_json() const {
  return impl_->profile_json();
}
std::string LiveView::metrics_text() const {
  return impl_->metrics_text();
}

}  // namespace seamtrack::firmware
