#include "seamtrack/firmware/daemon_config.hpp"

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <string_view>

#include "seamtrack/sim/workpiece.hpp"

namespace seamtrack::firmware {

namespace {

constexpr double kMaxTrackingHalfWidthMm = 10.0;         // vision.tracking.half_width_mm
constexpr std::int64_t kMaxTrackingAgeFrames = 100'000;  // vision.tracking.max_age_frames
constexpr double kMaxTrackingMinSigmaMm = 1.0;           // vision.tracking.min_sigma_mm

// The keys the parser accepts, per map (known_config_keys() lists them all;
// a test checks that firmware/README.md describes each one).
const std::initializer_list<std::string_view> kRootKeys = {
    "sensor_id", "sensor_model", "network",       "clock", "realtime", "camera",
    "vision",    "presets",      "frame_buffers", "http",  "recorder"};
const std::initializer_list<std::string_view> kHttpKeys = {"address", "token_file"};
const std::initializer_list<std::string_view> kRecorderKeys = {"frames", "folder"};
const std::initializer_list<std::string_view> kNetworkKeys = {
    "interface",           "bind_address", "port",
    "allowlist",           "timestamps",   "receive_buffer_bytes",
    "allow_unbound_device"};
const std::initializer_list<std::string_view> kRealtimeKeys = {
    "policy",     "trigger_priority", "worker_priority", "trigger_cpu",
    "worker_cpu", "readout_cpu",      "lock_memory",     "slow_result_ms"};
const std::initializer_list<std::string_view> kVisionKeys = {
    "joint", "stripe_method", "quality_threshold", "max_gap_mm", "tracking"};
const std::initializer_list<std::string_view> kTrackingKeys = {
    "half_width_mm", "max_age_frames", "gap_prior", "min_sigma_mm", "root_prior"};
const std::initializer_list<std::string_view> kCameraKeys = {"backend", "roi",    "exposure_us",
                                                             "sim",     "replay", "aravis"};
const std::initializer_list<std::string_view> kRoiKeys = {"x", "y", "width", "height"};
const std::initializer_list<std::string_view> kSimKeys = {
    "scenario",     "pace",         "start_latency_us", "start_jitter_us",
    "zero_readout", "seed",         "static_content",   "motion",
    "pose_channel", "pose_wait_ms", "spatter_fraction", "faults"};
const std::initializer_list<std::string_view> kFaultKeys = {
    "missing_every",    "late_every",    "late_ms",     "corrupt_every",
    "wrong_size_every", "gone_at_frame", "gone_for_ms", "frame_timeout_ms"};
const std::initializer_list<std::string_view> kMotionKeys = {"speed_mm_s", "weave_amplitude_mm",
                                                             "weave_period_s"};
const std::initializer_list<std::string_view> kReplayKeys = {
    "folder", "loop", "pace", "start_latency_us", "start_jitter_us", "zero_readout", "seed"};
const std::initializer_list<std::string_view> kAravisKeys = {"device",
                                                             "enable_fake_interface",
                                                             "trigger_source",
                                                             "frame_timeout_ms",
                                                             "start_latency_us",
                                                             "stream_buffers",
                                                             "fake_trigger_frequency_hz",
                                                             "fake_fill_render"};
const std::initializer_list<std::string_view> kPresetKeys = {"id", "roi", "exposure_us", "joint",
                                                             "stripe_method"};

// Maps within maps: their own keys are listed under their path.
struct KeySection {
  std::string_view path;  // "" for the file's top level; "[]" marks a list's element
  std::initializer_list<std::string_view> keys;
};
const std::array<KeySection, 16> kKeySections = {{
    {"", kRootKeys},
    {"network", kNetworkKeys},
    {"realtime", kRealtimeKeys},
    {"vision", kVisionKeys},
    {"vision.tracking", kTrackingKeys},
    {"camera", kCameraKeys},
    {"camera.roi", kRoiKeys},
    {"camera.sim", kSimKeys},
    {"camera.sim.motion", kMotionKeys},
    {"camera.sim.faults", kFaultKeys},
    {"camera.replay", kReplayKeys},
    {"camera.aravis", kAravisKeys},
    {"presets[]", kPresetKeys},
    {"presets[].roi", kRoiKeys},
    {"http", kHttpKeys},
    {"recorder", kRecorderKeys},
}};

Roi parse_roi(const ConfigNode& n) {
  n.reject_unknown_keys(kRoiKeys);
  return read_roi(n, /*origin_optional=*/true);
}

void check_roi_in(const ConfigNode& n, const Roi& r, const SensorModel& sensor) {
  if (r.width <= 0 || r.height <= 0 || r.x < 0 || r.y < 0)
    n.fail("x, y must be >= 0 and width, height > 0");
  if (!r.inside(sensor.image)) {
    n.fail("ROI " + std::to_string(r.width) + " x " + std::to_string(r.height) + " at (" +
           std::to_string(r.x) + ", " + std::to_string(r.y) + ") is not inside the " +
           std::to_string(sensor.image.width) + " x " + std::to_string(sensor.image.height) +
           " image");
  }
}

Nanos exposure_from(const ConfigNode& n) {
  const double us = n.as_double();
  if (!(us > 0.0) || us > 1e6) n.fail("exposure must be in (0, 1e6] us");
  return static_cast<Nanos>(std::llround(us * 1e3));
}

JointType joint_from(const ConfigNode& n) {
  const auto j = joint_type_from_string(n.as_string());
  if (!j) n.fail("unknown joint type '" + n.as_string() + "' (butt, lap, fillet, v_groove)");
  return *j;
}

vision::StripeMethod method_from(const ConfigNode& n) {
  const auto m = vision::stripe_method_from_string(n.as_string());
  if (!m) n.fail("unknown stripe method '" + n.as_string() + "' (centroid, gaussian, steger)");
  return *m;
}

// False also for a name the file system refuses (too long, ...), which the
// throwing std::filesystem::exists reports as filesystem_error (found by
// fuzz_daemon_config).
bool path_exists(const std::filesystem::path& p) {
  std::error_code ec;
  return std::filesystem::exists(p, ec);
}

std::filesystem::path path_from(const ConfigNode& n, const std::filesystem::path& base) {
  std::filesystem::path p = n.as_string();
  if (p.is_relative()) p = base / p;
  return p;
}

Nanos us_from(const ConfigNode& parent, const std::string& key, Nanos fallback, double max_us) {
  const auto n = parent.find(key);
  if (!n) return fallback;
  const double us = n->as_double();
  if (us < 0.0 || us > max_us) n->fail("must be in [0, " + std::to_string(max_us) + "] us");
  return static_cast<Nanos>(std::llround(us * 1e3));
}

TimingModel parse_timing(const ConfigNode& n, const SensorModel& sensor) {
  TimingModel t;
  t.readout = sensor.readout;
  const std::string pace = n.get_string("pace", "real");
  if (pace == "real") {
    t.pace = Pace::kRealTime;
  } else if (pace == "virtual") {
    t.pace = Pace::kVirtual;
  } else {
    n.at("pace").fail("expected real or virtual, got '" + pace + "'");
  }
  t.start_latency_ns = us_from(n, "start_latency_us", t.start_latency_ns, 1e6);
  t.start_jitter_ns = us_from(n, "start_jitter_us", t.start_jitter_ns, 1e6);
  t.zero_readout = n.get_bool("zero_readout", false);
  const std::int64_t seed = n.get_int("seed", 1);
  t.seed = static_cast<std::uint64_t>(seed);
  return t;
}

// A butt joint with a small gap at the centre of the field of view: the
// default content of the sim camera when no scenario file is given.
sim::Scenario default_scenario(JointType joint) {
  sim::Scenario sc;
  sc.name = "default_" + std::string(to_string(joint));
  sc.workpiece.joint = joint;
  if (joint == JointType::kButt) sc.workpiece.gap_mm = 0.2;
  if (joint == JointType::kVGroove) sc.workpiece.gap_mm = 0.3;
  const double alpha = joint == JointType::kFillet ? 0.7853981633974483 : 0.0;
  sc.placement.T_B_W = sim::place_seam_T_S_W(sc.workpiece, Eigen::Vector3d::Zero(), alpha);
  return sc;
}

}  // namespace

std::string read_token_file(const std::filesystem::path& file, const std::string& source,
                            const std::string& key) {
  const std::string problem = input_file_problem(file);
  if (!problem.empty()) throw ConfigError(source, key, file.string() + ": " + problem);
  std::ifstream in(file);
  std::string line;
  if (!in || !std::getline(in, line)) {
    throw ConfigError(source, key, file.string() + ": cannot be read");
  }
  while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.pop_back();
  if (line.empty())
    throw ConfigError(source, key, file.string() + ": the token (first line) is empty");
  return line;
}

bool parse_http_address(const std::string& text, HttpConfig* out) {
  const std::size_t colon = text.rfind(':');
  if (colon == std::string::npos || colon + 1 >= text.size()) return false;
  const std::string ip = text.substr(0, colon);
  const std::string port = text.substr(colon + 1);
  if (!net::parse_ipv4(ip)) return false;
  if (port.size() > 5 ||
      !std::all_of(port.begin(), port.end(), [](char ch) { return ch >= '0' && ch <= '9'; })) {
    return false;
  }
  const long v = std::stol(port);
  if (v > 65535) return false;
  out->enabled = true;
  out->address = ip;
  out->port = static_cast<std::uint16_t>(v);
  return true;
}

std::string check_http_address(const HttpConfig& http, const net::UdpOptions& udp) {
  const auto ip = net::parse_ipv4(http.address);
  if (!ip) return "'" + http.address + "' is not an IPv4 address";
  const bool robot_all = udp.bind_address == "0.0.0.0";
  if (http.address == "0.0.0.0" && (!udp.interface.empty() || !robot_all)) {
    return "0.0.0.0 would listen on the robot's dedicated " +
           (udp.interface.empty() ? "address " + udp.bind_address : "interface " + udp.interface) +
           " too: give one address of another interface";
  }
  if (!robot_all && http.address == udp.bind_address && (*ip >> 24) != 127) {
    return http.address +
           " is the robot's address (network.bind_address): the live view "
           "never shares the trigger interface";
  }
  if (!udp.interface.empty()) {
    ifaddrs* list = nullptr;
    if (getifaddrs(&list) == 0) {
      std::string why;
      for (const ifaddrs* i = list; i != nullptr; i = i->ifa_next) {
        if (i->ifa_addr == nullptr || i->ifa_addr->sa_family != AF_INET) continue;
        const auto* sin = reinterpret_cast<const sockaddr_in*>(i->ifa_addr);
        if (ntohl(sin->sin_addr.s_addr) == *ip && udp.interface == i->ifa_name) {
          why = http.address + " is on " + udp.interface +
                ", the robot's interface (network.interface): the live view never shares it";
        }
      }
      freeifaddrs(list);
      if (!why.empty()) return why;
    }
  }
  return "";
}

std::vector<std::string> known_config_keys() {
  std::vector<std::string> out;
  for (const KeySection& sec : kKeySections) {
    for (std::string_view k : sec.keys) {
      const std::string full =
          sec.path.empty() ? std::string(k) : std::string(sec.path) + "." + std::string(k);
      // A key whose value is a map of its own is listed through its keys.
      const bool is_section =
          std::any_of(kKeySections.begin(), kKeySections.end(),
                      [&](const KeySection& other) { return other.path == full; });
      if (!is_section) out.push_back(full);
    }
  }
  return out;
}

std::optional<vision::StripeMethod> stripe_method_from_wire(std::uint8_t code,
                                                            vision::StripeMethod fallback) {
  switch (static_cast<net::StripeMethod>(code)) {
    case net::StripeMethod::kDefault:
      return fallback;
    case net::StripeMethod::kSteger:
      return vision::StripeMethod::kSteger;
    case net::StripeMethod::kGaussian:
      return vision::StripeMethod::kGaussian;
    case net::StripeMethod::kCentroid:
      return vision::StripeMethod::kCentroid;
  }
  return std::nullopt;
}

DaemonConfig load_daemon_config(const std::filesystem::path& file) {
  const ConfigNode root = ConfigNode::load_file(file);
  return parse_daemon_config(root, file.parent_path());
}

DaemonConfig parse_daemon_config(const ConfigNode& root, const std::filesystem::path& base) {
  if (!root.is_map()) root.fail("expected a map of sections");
  root.reject_unknown_keys(kRootKeys);
  DaemonConfig c;
  c.source = root.source();
  c.sensor_id = root.get_string("sensor_id", c.sensor_id);
  if (c.sensor_id.size() >= net::kSensorIdSize) {
    root.at("sensor_id").fail("at most " + std::to_string(net::kSensorIdSize - 1) + " characters");
  }
  {
    const ConfigNode n = root.at("sensor_model");
    const std::filesystem::path p = path_from(n, base);
    if (!path_exists(p)) n.fail("file '" + p.string() + "' does not exist");
    c.sensor = load_sensor_model(p);
  }

  // ---- network ----
  const ConfigNode net_node = root.at("network");
  net_node.reject_unknown_keys(kNetworkKeys);
  c.udp.interface = net_node.get_string("interface", "");
  c.udp.bind_address = net_node.get_string("bind_address", "0.0.0.0");
  if (!net::parse_ipv4(c.udp.bind_address)) net_node.at("bind_address").fail("not an IPv4 address");
  const std::int64_t port = net_node.get_int("port");
  if (port < 0 || port > 65535) net_node.at("port").fail("must be in 0..65535");
  c.udp.port = static_cast<std::uint16_t>(port);
  if (const auto al = net_node.find("allowlist")) {
    if (!al->is_sequence()) al->fail("expected a list of IPv4 addresses");
    for (const ConfigNode& e : al->elements()) {
      const auto ip = net::parse_ipv4(e.as_string());
      if (!ip) e.fail("'" + e.as_string() + "' is not an IPv4 address");
      c.udp.allowlist.push_back(*ip);
    }
  }
  const std::string ts = net_node.get_string("timestamps", "software");
  if (ts == "none") {
    c.udp.timestamps = net::TimestampMode::kNone;
  } else if (ts == "software") {
    c.udp.timestamps = net::TimestampMode::kSoftware;
  } else if (ts == "hardware") {
    c.udp.timestamps = net::TimestampMode::kHardware;
  } else {
    net_node.at("timestamps").fail("expected none, software or hardware, got '" + ts + "'");
  }
  const std::int64_t rcvbuf = net_node.get_int("receive_buffer_bytes", 0);
  if (rcvbuf < 0 || rcvbuf > (64 << 20))
    net_node.at("receive_buffer_bytes").fail("must be in 0..64 MiB");
  c.udp.receive_buffer_bytes = static_cast<int>(rcvbuf);
  c.udp.allow_unbound_device = net_node.get_bool("allow_unbound_device", false);

  // ---- clock ----
  const std::string clock = root.get_string("clock", "monotonic");
  if (clock == "monotonic") {
    c.clock = net::ClockState::kMonotonic;
    c.udp.sensor_clock = CLOCK_MONOTONIC;
  } else if (clock == "ptp") {
    c.clock = net::ClockState::kPtpLocked;
    c.udp.sensor_clock = CLOCK_TAI;
  } else {
    root.at("clock").fail("expected monotonic or ptp, got '" + clock + "'");
  }
  if (c.udp.timestamps == net::TimestampMode::kHardware && clock != "ptp") {
    net_node.at("timestamps")
        .fail("hardware stamps are in the NIC's PTP time base: set clock: ptp");
  }

  // ---- realtime ----
  if (const auto rt = root.find("realtime")) {
    rt->reject_unknown_keys(kRealtimeKeys);
    const std::string pol = rt->get_string("policy", "warn");
    if (pol == "off") {
      c.realtime.policy = RealtimePolicy::kOff;
    } else if (pol == "warn") {
      c.realtime.policy = RealtimePolicy::kWarn;
    } else if (pol == "fatal") {
      c.realtime.policy = RealtimePolicy::kFatal;
    } else {
      rt->at("policy").fail("expected off, warn or fatal, got '" + pol + "'");
    }
    auto prio = [&](const char* key, int fallback) {
      const std::int64_t v = rt->get_int(key, fallback);
      if (v < 1 || v > 99) rt->at(key).fail("SCHED_FIFO priority must be in 1..99");
      return static_cast<int>(v);
    };
    c.realtime.trigger_priority = prio("trigger_priority", c.realtime.trigger_priority);
    c.realtime.worker_priority = prio("worker_priority", c.realtime.worker_priority);
    auto cpu = [&](const char* key) {
      const std::int64_t v = rt->get_int(key, -1);
      if (v < -1 || v > 1023) rt->at(key).fail("CPU must be -1 (not pinned) or 0..1023");
      return static_cast<int>(v);
    };
    c.realtime.trigger_cpu = cpu("trigger_cpu");
    c.realtime.worker_cpu = cpu("worker_cpu");
    c.realtime.readout_cpu = rt->find("readout_cpu") ? cpu("readout_cpu") : c.realtime.worker_cpu;
    c.realtime.lock_memory = rt->get_bool("lock_memory", true);
    if (const auto sr = rt->find("slow_result_ms")) {
      const double ms = sr->as_double();
      if (!(ms > 0.0) || ms > 10000.0) sr->fail("must be in (0, 10000] ms");
      c.realtime.slow_result_ns = static_cast<Nanos>(std::llround(ms * 1e6));
    }
  }

  // ---- vision ----
  if (const auto v = root.find("vision")) {
    v->reject_unknown_keys(kVisionKeys);
    if (const auto j = v->find("joint")) c.vision.joint = joint_from(*j);
    if (const auto m = v->find("stripe_method")) c.vision.method = method_from(*m);
    c.vision.quality_threshold = v->get_double("quality_threshold", c.vision.quality_threshold);
    if (c.vision.quality_threshold < 0.0 || c.vision.quality_threshold > 1.0) {
      v->at("quality_threshold").fail("must be in 0..1");
    }
    c.vision.max_gap_mm = v->get_double("max_gap_mm", c.vision.max_gap_mm);
    if (!(c.vision.max_gap_mm > 0.0 && c.vision.max_gap_mm <= 50.0)) {
      v->at("max_gap_mm").fail("must be in (0, 50] mm (the joint's widest gap)");
    }
    if (const auto t = v->find("tracking")) {
      if (!t->is_map())
        t->fail(
            "expected a map {half_width_mm, max_age_frames, gap_prior, min_sigma_mm, "
            "root_prior}");
      t->reject_unknown_keys(kTrackingKeys);
      TrackingConfig& tr = c.vision.tracking;
      tr.half_width_mm = t->get_double("half_width_mm", tr.half_width_mm);
      if (!(std::isfinite(tr.half_width_mm) && tr.half_width_mm >= 0.0 &&
            tr.half_width_mm <= kMaxTrackingHalfWidthMm)) {
        t->at("half_width_mm")
            .fail("must be in [0, 10] mm (0: tracking off; the field of view is 13 mm wide)");
      }
      const std::int64_t age = t->get_int("max_age_frames", tr.max_age_frames);
      if (age < 1 || age > kMaxTrackingAgeFrames) {
        t->at("max_age_frames").fail("must be in 1..100000 frames");
      }
      tr.max_age_frames = static_cast<int>(age);
      tr.gap_prior = t->get_bool("gap_prior", tr.gap_prior);
      tr.root_prior = t->get_bool("root_prior", tr.root_prior);
      tr.min_sigma_mm = t->get_double("min_sigma_mm", tr.min_sigma_mm);
      if (!(std::isfinite(tr.min_sigma_mm) && tr.min_sigma_mm > 0.0 &&
            tr.min_sigma_mm <= kMaxTrackingMinSigmaMm)) {
        t->at("min_sigma_mm").fail("must be in (0, 1] mm (the track's smallest prediction sigma)");
      }
    }
  }

  // ---- camera ----
  const ConfigNode cam = root.at("camera");
  cam.reject_unknown_keys(kCameraKeys);
  const std::string backend = cam.get_string("backend");
  c.camera.roi = c.sensor.roi;
  if (const auto r = cam.find("roi")) {
    c.camera.roi = parse_roi(*r);
    check_roi_in(*r, c.camera.roi, c.sensor);
  }
  if (const auto e = cam.find("exposure_us")) c.camera.exposure_ns = exposure_from(*e);

  c.sim.initial = c.camera;
  c.sim.timing.readout = c.sensor.readout;
  c.sim.scenario = default_scenario(c.vision.joint);
  if (const auto s = cam.find("sim")) {
    s->reject_unknown_keys(kSimKeys);
    c.sim.timing = parse_timing(*s, c.sensor);
    if (const auto sc = s->find("scenario")) {
      const std::filesystem::path p = path_from(*sc, base);
      if (!path_exists(p)) sc->fail("file '" + p.string() + "' does not exist");
      c.sim.scenario = sim::load_scenario(p);
    }
    c.sim.static_content = s->get_bool("static_content", false);
    if (const auto m = s->find("motion")) {
      m->reject_unknown_keys(kMotionKeys);
      c.sim.motion.speed_mm_s = m->get_double("speed_mm_s", 0.0);
      c.sim.motion.weave_amplitude_mm = m->get_double("weave_amplitude_mm", 0.0);
      c.sim.motion.weave_period_s = m->get_double("weave_period_s", 1.0);
      if (!(c.sim.motion.weave_period_s > 0.0)) m->at("weave_period_s").fail("must be > 0");
      if (std::abs(c.sim.motion.weave_amplitude_mm) > 6.0) {
        m->at("weave_amplitude_mm").fail("the seam would leave the 13 mm field of view");
      }
    }
    // Simulation of a closed loop: the robot simulator's true poses
    // (sim_pose_channel.hpp) instead of the motion formula.
    if (const auto pc = s->find("pose_channel")) {
      if (s->find("motion")) pc->fail("give either motion or pose_channel, not both");
      if (c.sim.static_content) pc->fail("static_content renders one pose; drop one of the two");
      c.sim.pose_channel = path_from(*pc, base);
      std::error_code ec;  // a name the file system refuses (too long, ...): not a file
      if (!std::filesystem::is_regular_file(c.sim.pose_channel, ec)) {
        pc->fail("file '" + c.sim.pose_channel.string() +
                 "' does not exist (the robot simulator creates it before starting seamtrackd)");
      }
    }
    if (const auto pw = s->find("pose_wait_ms")) {
      const double ms = pw->as_double();
      if (!(ms > 0.0) || ms > 1000.0) pw->fail("must be in (0, 1000] ms");
      c.sim.pose_wait_ns = static_cast<Nanos>(ms * 1e6);
    }
    if (const auto f = s->find("faults")) {
      f->reject_unknown_keys(kFaultKeys);
      SimFaults& sf = c.sim.faults;
      auto every = [&](const char* key) {
        const std::int64_t v = f->get_int(key, 0);
        if (v < 0) f->at(key).fail("must be >= 0 (0: never)");
        return static_cast<std::uint64_t>(v);
      };
      auto ms = [&](const char* key, Nanos fallback) {
        const auto n = f->find(key);
        if (!n) return fallback;
        const double v = n->as_double();
        if (!(v >= 0.0) || v > 60000.0) n->fail("must be in [0, 60000] ms");
        return static_cast<Nanos>(std::llround(v * 1e6));
      };
      sf.missing_every = every("missing_every");
      sf.late_every = every("late_every");
      sf.late_ns = ms("late_ms", 0);
      sf.corrupt_every = every("corrupt_every");
      sf.wrong_size_every = every("wrong_size_every");
      sf.gone_at_frame = every("gone_at_frame");
      sf.gone_for_ns = ms("gone_for_ms", 0);
      sf.frame_timeout_ns = ms("frame_timeout_ms", sf.frame_timeout_ns);
    }
    c.sim.spatter_fraction = s->get_double("spatter_fraction", 0.0);
    if (c.sim.spatter_fraction < 0.0 || c.sim.spatter_fraction > 1.0)
      s->at("spatter_fraction").fail("must be in 0..1");
  }
  c.replay.initial = c.camera;
  c.replay.timing = c.sim.timing;
  if (const auto r = cam.find("replay")) {
    r->reject_unknown_keys(kReplayKeys);
    c.replay.timing = parse_timing(*r, c.sensor);
    c.replay.folder = path_from(r->at("folder"), base);
    std::error_code ec;  // a name the file system refuses (too long, ...): not a folder
    if (!std::filesystem::is_directory(c.replay.folder, ec)) {
      r->at("folder").fail("'" + c.replay.folder.string() + "' is not a folder");
    }
    c.replay.loop = r->get_bool("loop", true);
  }
  if (const auto a = cam.find("aravis")) {
    a->reject_unknown_keys(kAravisKeys);
    c.aravis.device = a->get_string("device");
    c.aravis.enable_fake_interface = a->get_bool("enable_fake_interface", false);
    c.aravis.trigger_source = a->get_string("trigger_source", "Software");
    const double to_ms = a->get_double("frame_timeout_ms", 200.0);
    if (!(to_ms > 0.0) || to_ms > 10000.0)
      a->at("frame_timeout_ms").fail("must be in (0, 10000] ms");
    c.aravis.frame_timeout_ns = static_cast<Nanos>(to_ms * 1e6);
    c.aravis.start_latency_ns = us_from(*a, "start_latency_us", 0, 1e6);
    const std::int64_t nb = a->get_int("stream_buffers", 4);
    if (nb < 2 || nb > 64) a->at("stream_buffers").fail("must be in 2..64");
    c.aravis.stream_buffers = static_cast<int>(nb);
    c.aravis.fake_trigger_frequency_hz = a->get_double("fake_trigger_frequency_hz", 0.0);
    c.aravis.fake_fill_render = a->get_bool("fake_fill_render", true);
  }
  if (backend == "sim") {
    c.backend = net::CameraBackend::kSim;
  } else if (backend == "replay") {
    c.backend = net::CameraBackend::kReplay;
    if (!cam.find("replay")) cam.fail("backend replay needs a replay: {folder: ...} section");
  } else if (backend == "aravis") {
    c.backend = net::CameraBackend::kAravis;
    if (!cam.find("aravis")) cam.fail("backend aravis needs an aravis: {device: ...} section");
#ifndef SEAMTRACK_HAVE_ARAVIS
    cam.at("backend").fail("this build has no Aravis support (SEAMTRACK_WITH_ARAVIS=OFF)");
#endif
  } else {
    cam.at("backend").fail("expected sim, replay or aravis, got '" + backend + "'");
  }

  // ---- presets ----
  if (const auto ps = root.find("presets")) {
    if (!ps->is_sequence()) ps->fail("expected a list of presets");
    for (const ConfigNode& p : ps->elements()) {
      p.reject_unknown_keys(kPresetKeys);
      Preset pr;
      const std::int64_t id = p.get_int("id");
      if (id < 1 || id > 65535) p.at("id").fail("preset ids are 1..65535 (0 means none)");
      pr.id = static_cast<std::uint16_t>(id);
      for (const Preset& other : c.presets) {
        if (other.id == pr.id) p.at("id").fail("preset id " + std::to_string(id) + " given twice");
      }
      if (const auto r = p.find("roi")) {
        pr.roi = parse_roi(*r);
        check_roi_in(*r, *pr.roi, c.sensor);
      }
      if (const auto e = p.find("exposure_us")) pr.exposure_ns = exposure_from(*e);
      if (const auto j = p.find("joint")) pr.joint = joint_from(*j);
      if (const auto m = p.find("stripe_method")) pr.method = method_from(*m);
      c.presets.push_back(pr);
    }
  }
  const std::int64_t fb = root.get_int("frame_buffers", 4);
  if (fb < 2 || fb > 16) root.at("frame_buffers").fail("must be in 2..16");
  c.frame_buffers = static_cast<int>(fb);
  if (const auto h = root.find("http")) {
    if (!h->is_map()) h->fail("expected a map (address, token_file)");
    h->reject_unknown_keys(kHttpKeys);
    const ConfigNode a = h->at("address");
    if (!parse_http_address(a.as_string(), &c.http))
      a.fail("'" + a.as_string() + "' is not IPv4:PORT (port 0..65535)");
    if (const std::string why = check_http_address(c.http, c.udp); !why.empty()) a.fail(why);
    if (const auto t = h->find("token_file")) {
      c.http.token_file = path_from(*t, base);
      c.http.token = read_token_file(c.http.token_file, t->source(), t->path());
    }
  }
  if (const auto r = root.find("recorder")) {
    if (!r->is_map()) r->fail("expected a map (frames, folder)");
    r->reject_unknown_keys(kRecorderKeys);
    const std::int64_t n = r->get_int("frames", 0);
    if (n < 0 || n > kMaxRecorderFrames) {
      r->at("frames").fail("must be in 0.." + std::to_string(kMaxRecorderFrames) + " (0: off)");
    }
    c.recorder.frames = static_cast<int>(n);
    if (n > 0) {
      const ConfigNode f = r->at("folder");
      if (f.as_string().empty()) f.fail("must name a folder for the dumps");
      c.recorder.folder = path_from(f, base);
    }
  }
  return c;
}

}  // namespace seamtrack::firmware
