// seamtrackd's live view: cpp-httplib's server over the daemon's read side.
#include "seamtrack/firmware/live_view.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <stdexcept>
#include <thread>
#include <vector>

#include "seamtrack/firmware/recorder.hpp"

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

// Equal tokens, in time that depends on the lengths only (not on where
// they first differ).
bool same_token(std::string_view given, std::string_view expected) {
  if (expected.empty()) return false;
  unsigned diff = given.size() == expected.size() ? 0u : 1u;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const unsigned char g =
        i < given.size() ? static_cast<unsigned char>(given[i]) : static_cast<unsigned char>(0);
    diff |= g ^ static_cast<unsigned char>(expected[i]);
  }
  return diff == 0;
}

// The token a request carries: "Authorization: Bearer TOKEN".
std::string request_token(const httplib::Request& req) {
  const std::string h = req.get_header_value("Authorization");
  constexpr std::string_view kBearer = "Bearer ";
  return h.rfind(kBearer, 0) == 0 ? h.substr(kBearer.size()) : std::string();
}

void reply_json(httplib::Response& res, int code, const nlohmann::json& j) {
  res.status = code;
  res.set_header("Cache-Control", "no-store");
  res.set_content(j.dump(), "application/json");
}

// A refusal in the words of CONFIG_ACK (PROTOCOL.md): status and reason.
struct Refusal {
  std::string status;
  std::string reason;
};

// Settings JSON -> a CONFIG; nullopt with the refusal when a value cannot
// be put into one (the refusals CONFIG itself makes are the daemon's).
std::optional<net::Config> config_from_settings(const nlohmann::json& body, const DaemonConfig& cfg,
                                                Refusal* why) {
  const auto refuse = [why](std::string status, std::string reason) {
    *why = {std::move(status), std::move(reason)};
    return std::nullopt;
  };
  if (!body.is_object()) return refuse("bad_request", "the body must be a JSON object");
  net::Config c;
  const auto u16 = [](const nlohmann::json& v, std::uint16_t* out) {
    if (!v.is_number_integer()) return false;
    const auto x = v.get<std::int64_t>();
    if (x < 0 || x > 65535) return false;
    *out = static_cast<std::uint16_t>(x);
    return true;
  };
  for (const auto& [key, v] : body.items()) {
    if (key == "preset") {
      if (!v.is_number_integer()) return refuse("bad_preset", "preset must be a preset id");
      const auto id = v.get<std::int64_t>();
      const Preset* p = nullptr;
      for (const Preset& q : cfg.presets)
        if (q.id == id) p = &q;
      if (p == nullptr) {
        std::string ids;
        for (const Preset& q : cfg.presets) ids += (ids.empty() ? "" : ", ") + std::to_string(q.id);
        return refuse("bad_preset", "no preset " + std::to_string(id) + " in the config (" +
                                        (ids.empty() ? std::string("none") : ids) + ")");
      }
      if (p->roi) {
        c.mask |= net::kConfigRoi;
        c.roi_x = static_cast<std::uint16_t>(p->roi->x);
        c.roi_y = static_cast<std::uint16_t>(p->roi->y);
        c.roi_width = static_cast<std::uint16_t>(p->roi->width);
        c.roi_height = static_cast<std::uint16_t>(p->roi->height);
      }
      if (p->exposure_ns) {
        c.mask |= net::kConfigExposure;
        c.exposure_ns = *p->exposure_ns;
      }
      if (p->joint) {
        c.mask |= net::kConfigJoint;
        c.joint = static_cast<std::uint8_t>(*p->joint);
      }
      if (p->method) {
        c.mask |= net::kConfigStripeMethod;
        switch (*p->method) {
          case vision::StripeMethod::kCentroid:
            c.stripe_method = static_cast<std::uint8_t>(net::StripeMethod::kCentroid);
            break;
          case vision::StripeMethod::kGaussian:
            c.stripe_method = static_cast<std::uint8_t>(net::StripeMethod::kGaussian);
            break;
          case vision::StripeMethod::kSteger:
            c.stripe_method = static_cast<std::uint8_t>(net::StripeMethod::kSteger);
            break;
        }
      }
    }
  }
  for (const auto& [key, v] : body.items()) {
    if (key == "preset") continue;
    if (key == "roi") {
      if (!v.is_object() || v.size() != 4 || !v.contains("x") || !v.contains("y") ||
          !v.contains("width") || !v.contains("height") || !u16(v["x"], &c.roi_x) ||
          !u16(v["y"], &c.roi_y) || !u16(v["width"], &c.roi_width) ||
          !u16(v["height"], &c.roi_height)) {
        return refuse("bad_roi", "roi must be {x, y, width, height}, integers 0..65535");
      }
      c.mask |= net::kConfigRoi;
    } else if (key == "exposure_us") {
      if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() <= 0.0 ||
          v.get<double>() > 1e9) {
        return refuse("bad_exposure", "exposure_us must be a number of microseconds > 0");
      }
      c.exposure_ns = static_cast<std::int64_t>(std::llround(v.get<double>() * 1e3));
      c.mask |= net::kConfigExposure;
    } else if (key == "joint") {
      const auto j = v.is_string() ? joint_type_from_string(v.get<std::string>()) : std::nullopt;
      if (!j) return refuse("bad_joint", "joint must be butt, lap, fillet or v_groove");
      c.joint = static_cast<std::uint8_t>(*j);
      c.mask |= net::kConfigJoint;
    } else if (key == "stripe_method") {
      const std::string m = v.is_string() ? v.get<std::string>() : std::string();
      net::StripeMethod w = net::StripeMethod::kDefault;
      if (m == "steger") {
        w = net::StripeMethod::kSteger;
      } else if (m == "gaussian") {
        w = net::StripeMethod::kGaussian;
      } else if (m == "centroid") {
        w = net::StripeMethod::kCentroid;
      } else if (m != "default") {
        return refuse("bad_stripe_method",
                      "stripe_method must be centroid, gaussian, steger or default");
      }
      c.stripe_method = static_cast<std::uint8_t>(w);
      c.mask |= net::kConfigStripeMethod;
    } else {
      return refuse("unsupported", "unknown setting '" + key +
                                       "' (roi, exposure_us, joint, stripe_method, preset)");
    }
  }
  return c;
}

}  // namespace

struct LiveView::Impl {
  Daemon& daemon;
  HttpConfig http;
  httplib::Server server;
  std::thread thread;
  int bound_port = -1;
  bool running = false;

  // Settings changes one at a time (Daemon::apply_settings()).
  std::mutex settings_mutex;
  static constexpr Nanos kSettingsTimeoutNs = 2 * kNanosPerSecond;  // a frame is ms, a camera
                                                                    // timeout at most 1 s
  static constexpr Nanos kDumpTimeoutNs = 120 * kNanosPerSecond;    // 4096 PNGs on an SD card

  // The reader side of the daemon's triple buffer, one request at a time;
  // `latest` is the copy the requests read (the writer never sees this lock).
  mutable std::mutex read_mutex;
  mutable LiveSnapshot latest;

  Impl(Daemon& d, const HttpConfig& h) : daemon(d), http(h) {}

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
          {"settings", http.token.empty() ? "read-only" : "token"}}},
        {"recorder", recorder_json()},
        {"snapshot", s.sequence},
        {"result", s.sequence == 0 ? nlohmann::json(nullptr) : result_to_json(s.result)}};
    return j.dump();
  }

  nlohmann::json recorder_json() const {
    const Recorder* rec = daemon.recorder();
    if (rec == nullptr) return nullptr;
    const DumpOutcome last = rec->last_dump();
    return {{"frames", rec->capacity()},
            {"recorded", rec->recorded()},
            {"skipped", rec->skipped()},
            {"dumps", rec->dumps()},
            {"dumping", rec->dumping()},
            {"folder", rec->folder().string()},
            {"last_dump", rec->dumps() == 0 ? nlohmann::json(nullptr)
                                            : nlohmann::json{{"ok", last.ok},
                                                             {"folder", last.folder.string()},
                                                             {"frames", last.frames},
                                                             {"images", last.images},
                                                             {"error", last.error}}}};
  }

  // True when the request may change something; else false, the refusal sent.
  bool authorised(const httplib::Request& req, httplib::Response& res) const {
    if (http.token.empty()) {
      reply_json(res, 403,
                 {{"status", "read_only"},
                  {"reason", "the live view is read-only (no http.token_file in the config)"}});
      return false;
    }
    if (!same_token(request_token(req), http.token)) {
      res.set_header("WWW-Authenticate", "Bearer");
      reply_json(res, 401,
                 {{"status", "bad_token"},
                  {"reason", "no token or a wrong one (Authorization: Bearer TOKEN)"}});
      return false;
    }
    return true;
  }

  void post_settings(const httplib::Request& req, httplib::Response& res) {
    if (!authorised(req, res)) return;
    nlohmann::json body;
    try {
      body = nlohmann::json::parse(req.body);
    } catch (const std::exception& e) {
      reply_json(res, 400,
                 {{"status", "bad_request"}, {"reason", std::string("not JSON: ") + e.what()}});
      return;
    }
    Refusal why;
    const std::optional<net::Config> c = config_from_settings(body, daemon.config(), &why);
    if (!c) {
      reply_json(res, why.status == "bad_request" ? 400 : 422,
                 {{"status", why.status}, {"reason", why.reason}});
      return;
    }
    Daemon::SettingsOutcome o;
    {
      std::lock_guard<std::mutex> lock(settings_mutex);
      o = daemon.apply_settings(*c, kSettingsTimeoutNs);
    }
    const bool ok = o.status == net::ConfigStatus::kApplied;
    reply_json(res, ok ? 200 : 422,
               {{"status", std::string(net::to_string(o.status))},
                {"reason", o.reason},
                {"first_frame", ok ? nlohmann::json(o.first_frame) : nlohmann::json(nullptr)},
                {"mask", c->mask}});
  }

  void post_dump(const httplib::Request& req, httplib::Response& res) {
    if (!authorised(req, res)) return;
    Recorder* rec = daemon.recorder();
    if (rec == nullptr) {
      reply_json(res, 404,
                 {{"status", "off"}, {"reason", "the recorder is off (recorder.frames is 0)"}});
      return;
    }
    const DumpOutcome o = rec->dump(kDumpTimeoutNs);
    reply_json(res, o.ok ? 200 : 500,
               {{"status", o.ok ? "written" : "failed"},
                {"folder", o.folder.string()},
                {"frames", o.frames},
                {"images", o.images},
                {"reason", o.error}});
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
                        {"result", s.sequence == 0 ? nlohmann::json(nullptr) : result_to_json(r)}};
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
    if (const Recorder* rec = daemon.recorder()) {
      out += "# HELP seamtrack_recorder_frames_total frames the recorder kept\n";
      out += "# TYPE seamtrack_recorder_frames_total counter\n";
      out += "seamtrack_recorder_frames_total " + std::to_string(rec->recorded()) + "\n";
      out += "# HELP seamtrack_recorder_skipped_total frames not kept: a dump held their slot\n";
      out += "# TYPE seamtrack_recorder_skipped_total counter\n";
      out += "seamtrack_recorder_skipped_total " + std::to_string(rec->skipped()) + "\n";
      out += "# HELP seamtrack_recorder_dumps_total dumps finished (written or failed)\n";
      out += "# TYPE seamtrack_recorder_dumps_total counter\n";
      out += "seamtrack_recorder_dumps_total " + std::to_string(rec->dumps()) + "\n";
    }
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
    server.Post("/api/settings", [this](const httplib::Request& req, httplib::Response& res) {
      post_settings(req, res);
    });
    server.Post("/api/recorder/dump", [this](const httplib::Request& req, httplib::Response& res) {
      post_dump(req, res);
    });
  }
};

LiveView::LiveView(Daemon& daemon, const HttpConfig& http)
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
