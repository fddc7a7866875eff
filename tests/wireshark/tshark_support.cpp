#include "tshark_support.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "seamtrack/core/seam.hpp"

namespace seamtrack::wireshark::test {
namespace {

void put16be(std::vector<std::uint8_t>& b, std::uint16_t v) {
  b.push_back(static_cast<std::uint8_t>(v >> 8));
  b.push_back(static_cast<std::uint8_t>(v & 0xFF));
}
void put32be(std::vector<std::uint8_t>& b, std::uint32_t v) {
  put16be(b, static_cast<std::uint16_t>(v >> 16));
  put16be(b, static_cast<std::uint16_t>(v & 0xFFFF));
}
void put32le(std::vector<std::uint8_t>& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF));
}
void put16le(std::vector<std::uint8_t>& b, std::uint16_t v) {
  b.push_back(static_cast<std::uint8_t>(v & 0xFF));
  b.push_back(static_cast<std::uint8_t>(v >> 8));
}

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string dissector_path() {
  return std::string(SEAMTRACK_SOURCE_DIR) + "/net/wireshark/seamtrack.lua";
}

// Runs a shell command; its stdout, and its stderr in *err.
std::string run(const std::string& cmd, std::string* err) {
  const std::string err_file = temp_path("tshark_stderr.txt");
  FILE* p = popen((cmd + " 2>" + shell_quote(err_file)).c_str(), "r");
  if (p == nullptr) throw std::runtime_error("popen failed: " + cmd);
  std::string out;
  char buf[65536];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  std::ifstream e(err_file);
  std::stringstream ss;
  ss << e.rdbuf();
  *err = ss.str();
  e.close();
  std::remove(err_file.c_str());
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw std::runtime_error("'" + cmd + "' failed (status " + std::to_string(status) +
                             "): " + *err);
  }
  return out;
}

std::string tshark_command(const std::string& tshark, const std::string& pcap) {
  // -2: two passes, so that a request also shows the frame of its reply.
  return shell_quote(tshark) + " -n -2 -X lua_script:" + shell_quote(dissector_path()) + " -r " +
         shell_quote(pcap);
}

void collect(const std::string& key, const nlohmann::json& v, FieldList* out) {
  if (key.size() > 4 && key.compare(key.size() - 4, 4, "_raw") == 0) return;
  if (v.is_array()) {
    for (const auto& e : v) collect(key, e, out);  // a repeated name (--no-duplicate-keys)
    return;
  }
  const bool tree = key.size() > 5 && key.compare(key.size() - 5, 5, "_tree") == 0;
  if (v.is_object()) {
    // An item with children: "name": {children} (a field with no value) or
    // "name": "value" beside "name_tree": {children}.
    if (!tree && key != "_ws.expert") out->emplace(key, "");
    for (const auto& [k, c] : v.items()) collect(k, c, out);
    return;
  }
  out->emplace(key, v.is_string() ? v.get<std::string>() : v.dump());
}

std::string u(std::uint64_t v) {
  return std::to_string(v);
}

void add_time(Expected& e, const std::string& name, std::int64_t ns) {
  e[name] = std::to_string(ns);
  e[name + ".duration"] = ns_as_seconds(ns);
}

std::string hex(std::uint64_t v, int digits) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "0x%0*" PRIx64, digits, v);
  return buf;
}

void add_bits(Expected& e, const std::string& name, std::uint32_t v,
              const std::vector<std::pair<std::string, std::uint32_t>>& bits) {
  for (const auto& [bit, m] : bits) e[name + "." + bit] = (v & m) != 0 ? "1" : "0";
}

const std::vector<std::pair<std::string, std::uint32_t>> kConfigBits = {
    {"roi", net::kConfigRoi},
    {"exposure", net::kConfigExposure},
    {"joint", net::kConfigJoint},
    {"stripe_method", net::kConfigStripeMethod},
    {"unknown", ~net::kConfigKnownMask}};

// A char[N] field as Wireshark shows an ASCII string: up to the first NUL, a
// byte that is not ASCII as U+FFFD (the replacement character, in UTF-8).
template <std::size_t N>
std::string text_of(const std::array<char, N>& a) {
  std::string s;
  for (char c : net::get_text(a)) {
    if (static_cast<unsigned char>(c) < 0x80) {
      s += c;
    } else {
      s += "\xEF\xBF\xBD";
    }
  }
  return s;
}

std::string named(const std::string& label, std::string_view name, unsigned v) {
  return label + ": " + std::string(name) + " (" + std::to_string(v) + ")";
}

}  // namespace

void write_pcap(const std::string& path, const std::vector<Datagram>& datagrams) {
  std::vector<std::uint8_t> f;
  put32le(f, 0xA1B23C4D);  // pcap, nanosecond time stamps
  put16le(f, 2);
  put16le(f, 4);
  put32le(f, 0);      // thiszone
  put32le(f, 0);      // sigfigs
  put32le(f, 65535);  // snaplen
  put32le(f, 101);    // LINKTYPE_RAW: IPv4 packets
  for (const Datagram& d : datagrams) {
    std::vector<std::uint8_t> ip;
    const std::size_t udp_len = 8 + d.bytes.size();
    const std::size_t ip_len = 20 + udp_len;
    ip.push_back(0x45);
    ip.push_back(0);
    put16be(ip, static_cast<std::uint16_t>(ip_len));
    put16be(ip, 0);  // id
    put16be(ip, 0);  // flags, fragment offset
    ip.push_back(64);
    ip.push_back(17);  // UDP
    put16be(ip, 0);    // checksum, below
    put32be(ip, d.src_ip);
    put32be(ip, d.dst_ip);
    std::uint32_t sum = 0;
    for (std::size_t i = 0; i < 20; i += 2) sum += (ip[i] << 8) | ip[i + 1];
    while (sum > 0xFFFF) sum = (sum & 0xFFFF) + (sum >> 16);
    const auto check = static_cast<std::uint16_t>(~sum & 0xFFFF);
    ip[10] = static_cast<std::uint8_t>(check >> 8);
    ip[11] = static_cast<std::uint8_t>(check & 0xFF);
    put16be(ip, d.src_port);
    put16be(ip, d.dst_port);
    put16be(ip, static_cast<std::uint16_t>(udp_len));
    put16be(ip, 0);  // no UDP checksum (allowed over IPv4)
    ip.insert(ip.end(), d.bytes.begin(), d.bytes.end());
    put32le(f, static_cast<std::uint32_t>(d.t_ns / 1'000'000'000));
    put32le(f, static_cast<std::uint32_t>(d.t_ns % 1'000'000'000));
    put32le(f, static_cast<std::uint32_t>(ip.size()));
    put32le(f, static_cast<std::uint32_t>(ip.size()));
    f.insert(f.end(), ip.begin(), ip.end());
  }
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
  if (!out) throw std::runtime_error("cannot write " + path);
}

std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "/seamtrack_wireshark_" + std::to_string(getpid()) + "_" + name;
}

std::optional<std::string> find_tshark() {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path != nullptr ? path : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    const std::string candidate = (dir.empty() ? "." : dir) + "/tshark";
    if (access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return std::nullopt;
}

bool in_ci() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

nlohmann::json dissect(const std::string& tshark, const std::string& pcap,
                       const std::string& options) {
  std::string err;
  const std::string out =
      run(tshark_command(tshark, pcap) + " " + options + " -T json -x --no-duplicate-keys", &err);
  auto j = nlohmann::json::parse(out, nullptr, false);
  if (j.is_discarded() || !j.is_array()) {
    throw std::runtime_error("tshark printed no JSON array: " + out.substr(0, 400) + err);
  }
  if (err.find("Lua") != std::string::npos) throw std::runtime_error("tshark: " + err);
  return j;
}

std::vector<std::string> dissect_text(const std::string& tshark, const std::string& pcap,
                                      const std::string& options) {
  std::string err;
  const std::string out =
      run(tshark_command(tshark, pcap) + " " + options + " -V -O seamtrack", &err);
  std::vector<std::string> packets;
  std::stringstream lines(out);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.rfind("Frame ", 0) == 0) packets.emplace_back();
    if (!packets.empty()) packets.back() += line + "\n";
  }
  return packets;
}

FieldList seamtrack_fields(const nlohmann::json& packet) {
  FieldList f;
  const auto& layers = packet.at("_source").at("layers");
  if (layers.contains("seamtrack")) collect("seamtrack", layers.at("seamtrack"), &f);
  return f;
}

std::optional<std::string> single(const FieldList& f, const std::string& name) {
  if (f.count(name) != 1) return std::nullopt;
  return f.find(name)->second;
}

std::string ns_as_seconds(std::int64_t ns) {
  const bool negative = ns < 0;
  const std::uint64_t a =
      negative ? static_cast<std::uint64_t>(-(ns + 1)) + 1 : static_cast<std::uint64_t>(ns);
  char buf[48];
  std::snprintf(buf, sizeof buf, "%s%" PRIu64 ".%09" PRIu64, negative ? "-" : "", a / 1'000'000'000,
                a % 1'000'000'000);
  return buf;
}

std::string double_text(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.15g", v);
  return buf;
}

Expected expected_header(const net::Header& h) {
  Expected e;
  e["seamtrack"] = "";
  char magic[16];
  std::snprintf(magic, sizeof magic, "%02x:%02x:%02x:%02x", h.magic & 0xFF, (h.magic >> 8) & 0xFF,
                (h.magic >> 16) & 0xFF, h.magic >> 24);
  e["seamtrack.magic"] = magic;
  e["seamtrack.version_major"] = u(h.version_major);
  e["seamtrack.version_minor"] = u(h.version_minor);
  e["seamtrack.type"] = u(h.type);
  e["seamtrack.flags"] = hex(h.flags, 2);
  e["seamtrack.header_len"] = u(h.header_len);
  e["seamtrack.payload_len"] = u(h.payload_len);
  e["seamtrack.seq"] = u(h.seq);
  return e;
}

Expected expected_payload(const net::Trigger& m) {
  Expected e{{"seamtrack.trigger", ""}};
  add_time(e, "seamtrack.trigger.t_send_ns", m.t_send_ns);
  e["seamtrack.trigger.preset_id"] = u(m.preset_id);
  e["seamtrack.trigger.reserved_10"] = u(m.reserved0);
  e["seamtrack.trigger.reserved_12"] = u(m.reserved1);
  return e;
}

Expected expected_payload(const net::Result& m) {
  const std::string p = "seamtrack.result.";
  Expected e{{"seamtrack.result", ""}};
  add_time(e, p + "t_send_ns", m.t_send_ns);
  add_time(e, p + "t_rx_ns", m.t_rx_ns);
  add_time(e, p + "t_tx_ns", m.t_tx_ns);
  e[p + "frame"] = u(m.frame);
  add_time(e, p + "start_offset_ns", m.start_offset_ns);
  add_time(e, p + "seam_offset_ns", m.seam_offset_ns);
  e[p + "missed_triggers"] = u(m.missed_triggers);
  e[p + "status"] = u(m.status);
  e[p + "joint"] = u(m.joint);
  e[p + "clock_state"] = u(m.clock_state);
  e[p + "timestamp_source"] = u(m.timestamp_source);
  e[p + "p_S_x_mm"] = double_text(m.p_S_mm[0]);
  e[p + "p_S_y_mm"] = double_text(m.p_S_mm[1]);
  e[p + "p_S_z_mm"] = double_text(m.p_S_mm[2]);
  e[p + "alpha_rad"] = double_text(m.alpha_rad);
  e[p + "gap_mm"] = double_text(m.gap_mm);
  e[p + "mismatch_mm"] = double_text(m.mismatch_mm);
  e[p + "width_mm"] = double_text(m.width_mm);
  e[p + "quality"] = double_text(m.quality);
  e[p + "column_px"] = double_text(m.column_px);
  e[p + "roi_x"] = u(m.roi_x);
  e[p + "roi_y"] = u(m.roi_y);
  e[p + "roi_width"] = u(m.roi_width);
  e[p + "roi_height"] = u(m.roi_height);
  e[p + "preset_id"] = u(m.preset_id);
  e[p + "reserved_138"] = u(m.reserved0);
  e[p + "reserved_140"] = u(m.reserved1);
  // generated: the sensor-clock times from the t_rx-relative offsets
  e[p + "rx_to_tx_ns"] = std::to_string(m.t_tx_ns - m.t_rx_ns);
  e[p + "rx_to_tx_ns.duration"] = ns_as_seconds(m.t_tx_ns - m.t_rx_ns);
  if (m.frame != 0) e[p + "t_start_ns"] = std::to_string(m.t_rx_ns + m.start_offset_ns);
  if (m.status == static_cast<std::uint8_t>(net::ResultStatus::kOk)) {
    e[p + "t_seam_ns"] = std::to_string(m.t_rx_ns + m.seam_offset_ns);
  }
  return e;
}

Expected expected_payload(const net::Config& m) {
  const std::string p = "seamtrack.config.";
  Expected e{{"seamtrack.config", ""}};
  e[p + "mask"] = hex(m.mask, 8);
  add_bits(e, p + "mask", m.mask, kConfigBits);
  e[p + "reserved_4"] = u(m.reserved0);
  add_time(e, p + "exposure_ns", m.exposure_ns);
  e[p + "roi_x"] = u(m.roi_x);
  e[p + "roi_y"] = u(m.roi_y);
  e[p + "roi_width"] = u(m.roi_width);
  e[p + "roi_height"] = u(m.roi_height);
  e[p + "joint"] = u(m.joint);
  e[p + "stripe_method"] = u(m.stripe_method);
  e[p + "reserved_26"] = u(m.reserved1);
  e[p + "reserved_28"] = u(m.reserved2);
  return e;
}

Expected expected_payload(const net::ConfigAck& m) {
  const std::string p = "seamtrack.config_ack.";
  Expected e{{"seamtrack.config_ack", ""}};
  e[p + "first_frame"] = u(m.first_frame);
  e[p + "applied_mask"] = hex(m.applied_mask, 8);
  add_bits(e, p + "applied_mask", m.applied_mask, kConfigBits);
  e[p + "status"] = u(m.status);
  e[p + "reserved_13"] = u(m.reserved0);
  e[p + "reserved_14"] = u(m.reserved1);
  e[p + "reason"] = text_of(m.reason);
  return e;
}

Expected expected_payload(const net::StatusRequest& m) {
  Expected e{{"seamtrack.status_request", ""}};
  add_time(e, "seamtrack.status_request.t_send_ns", m.t_send_ns);
  return e;
}

Expected expected_payload(const net::StatusReply& m) {
  const std::string p = "seamtrack.status_reply.";
  Expected e{{"seamtrack.status_reply", ""}};
  add_time(e, p + "t_send_ns", m.t_send_ns);
  add_time(e, p + "uptime_ns", m.uptime_ns);
  e[p + "frames"] = u(m.frames);
  e[p + "protocol_major"] = u(m.protocol_major);
  e[p + "protocol_minor"] = u(m.protocol_minor);
  e[p + "firmware_major"] = u(m.firmware_major);
  e[p + "firmware_minor"] = u(m.firmware_minor);
  e[p + "firmware_patch"] = u(m.firmware_patch);
  e[p + "clock_state"] = u(m.clock_state);
  e[p + "timestamp_source"] = u(m.timestamp_source);
  e[p + "camera_backend"] = u(m.camera_backend);
  e[p + "counters"] = "";
  // The counter names are net's: a counter net adds must be added to the
  // dissector too.
  for (std::size_t i = 0; i < net::kCounterSlots; ++i) {
    const std::string name = i < static_cast<std::size_t>(net::Counter::kCount)
                                 ? std::string(net::to_string(static_cast<net::Counter>(i)))
                                 : "slot" + std::to_string(i);
    e[p + "counters." + name] = u(m.counters[i]);
  }
  add_time(e, p + "rx_to_start_p50_ns", m.rx_to_start_p50_ns);
  add_time(e, p + "rx_to_start_p99_ns", m.rx_to_start_p99_ns);
  add_time(e, p + "rx_to_start_max_ns", m.rx_to_start_max_ns);
  add_time(e, p + "rx_to_tx_p50_ns", m.rx_to_tx_p50_ns);
  add_time(e, p + "rx_to_tx_p99_ns", m.rx_to_tx_p99_ns);
  add_time(e, p + "rx_to_tx_max_ns", m.rx_to_tx_max_ns);
  e[p + "latency_window"] = u(m.latency_window);
  e[p + "reserved_340"] = u(m.reserved0);
  return e;
}

Expected expected_payload(const net::Hello& m) {
  const std::string p = "seamtrack.hello.";
  Expected e{{"seamtrack.hello", ""}};
  add_time(e, p + "t_send_ns", m.t_send_ns);
  e[p + "client_major"] = u(m.client_major);
  e[p + "client_minor"] = u(m.client_minor);
  e[p + "reserved_10"] = u(m.reserved0);
  e[p + "reserved_12"] = u(m.reserved1);
  return e;
}

Expected expected_payload(const net::Capabilities& m) {
  const std::string p = "seamtrack.capabilities.";
  Expected e{{"seamtrack.capabilities", ""}};
  add_time(e, p + "t_send_ns", m.t_send_ns);
  add_time(e, p + "readout_full_frame_ns", m.readout_full_frame_ns);
  e[p + "protocol_major"] = u(m.protocol_major);
  e[p + "protocol_minor"] = u(m.protocol_minor);
  e[p + "firmware_major"] = u(m.firmware_major);
  e[p + "firmware_minor"] = u(m.firmware_minor);
  e[p + "firmware_patch"] = u(m.firmware_patch);
  e[p + "camera_backend"] = u(m.camera_backend);
  e[p + "timestamp_source"] = u(m.timestamp_source);
  e[p + "clock_state"] = u(m.clock_state);
  e[p + "image_width"] = u(m.image_width);
  e[p + "image_height"] = u(m.image_height);
  e[p + "roi_x"] = u(m.roi_x);
  e[p + "roi_y"] = u(m.roi_y);
  e[p + "roi_width"] = u(m.roi_width);
  e[p + "roi_height"] = u(m.roi_height);
  e[p + "min_roi_width"] = u(m.min_roi_width);
  e[p + "min_roi_height"] = u(m.min_roi_height);
  e[p + "joint_mask"] = hex(m.joint_mask, 2);
  for (int j = 0; j < kJointTypeCount; ++j) {
    e[p + "joint_mask." + std::string(to_string(static_cast<JointType>(j)))] =
        (m.joint_mask >> j) & 1 ? "1" : "0";
  }
  e[p + "method_mask"] = hex(m.method_mask, 2);
  for (int s = 0; s < net::kStripeMethodCount; ++s) {
    e[p + "method_mask." + std::string(net::to_string(static_cast<net::StripeMethod>(s)))] =
        (m.method_mask >> s) & 1 ? "1" : "0";
  }
  e[p + "reserved_42"] = u(m.reserved0);
  e[p + "reserved_44"] = u(m.reserved2);
  add_time(e, p + "exposure_min_ns", m.exposure_min_ns);
  add_time(e, p + "exposure_max_ns", m.exposure_max_ns);
  add_time(e, p + "exposure_ns", m.exposure_ns);
  e[p + "max_trigger_rate_hz"] = u(m.max_trigger_rate_hz);
  e[p + "reserved_76"] = u(m.reserved1);
  e[p + "sensor_id"] = text_of(m.sensor_id);
  return e;
}

Expected expected_payload(const net::VersionRefused& m) {
  const std::string p = "seamtrack.version_refused.";
  Expected e{{"seamtrack.version_refused", ""}};
  e[p + "received_major"] = u(m.received_major);
  e[p + "received_minor"] = u(m.received_minor);
  e[p + "received_type"] = u(m.received_type);
  e[p + "sensor_major"] = u(m.sensor_major);
  e[p + "sensor_minor"] = u(m.sensor_minor);
  e[p + "reserved_5"] = u(m.reserved0);
  e[p + "reserved_6"] = u(m.reserved1);
  return e;
}

std::vector<std::string> expected_names(const net::Header& h) {
  return {named("Type", net::to_string(static_cast<net::MsgType>(h.type)), h.type)};
}

std::vector<std::string> expected_names(const net::Result& m) {
  return {named("status", net::to_string(static_cast<net::ResultStatus>(m.status)), m.status),
          named("joint", to_string(static_cast<JointType>(m.joint)), m.joint),
          named("clock_state", net::to_string(static_cast<net::ClockState>(m.clock_state)),
                m.clock_state),
          named("timestamp_source",
                net::to_string(static_cast<net::TimestampSource>(m.timestamp_source)),
                m.timestamp_source)};
}

std::vector<std::string> expected_names(const net::Config& m) {
  return {named("joint", to_string(static_cast<JointType>(m.joint)), m.joint),
          named("stripe_method", net::to_string(static_cast<net::StripeMethod>(m.stripe_method)),
                m.stripe_method)};
}

std::vector<std::string> expected_names(const net::ConfigAck& m) {
  return {named("status", net::to_string(static_cast<net::ConfigStatus>(m.status)), m.status)};
}

std::vector<std::string> expected_names(const net::StatusReply& m) {
  return {named("clock_state", net::to_string(static_cast<net::ClockState>(m.clock_state)),
                m.clock_state),
          named("timestamp_source",
                net::to_string(static_cast<net::TimestampSource>(m.timestamp_source)),
                m.timestamp_source),
          named("camera_backend", net::to_string(static_cast<net::CameraBackend>(m.camera_backend)),
                m.camera_backend)};
}

std::vector<std::string> expected_names(const net::Capabilities& m) {
  return {named("clock_state", net::to_string(static_cast<net::ClockState>(m.clock_state)),
                m.clock_state),
          named("timestamp_source",
                net::to_string(static_cast<net::TimestampSource>(m.timestamp_source)),
                m.timestamp_source),
          named("camera_backend", net::to_string(static_cast<net::CameraBackend>(m.camera_backend)),
                m.camera_backend)};
}

void expect_fields(const FieldList& found, const Expected& expected,
                   const std::vector<std::string>& prefixes, const std::string& what) {
  for (const auto& [name, value] : expected) {
    const auto n = found.count(name);
    EXPECT_EQ(n, 1u) << what << ": field " << name << " shown " << n << " times";
    if (n == 1) {
      EXPECT_EQ(found.find(name)->second, value) << what << ": field " << name;
    }
  }
  for (const auto& [name, value] : found) {
    for (const auto& prefix : prefixes) {
      if (name.rfind(prefix, 0) == 0 && expected.count(name) == 0) {
        ADD_FAILURE() << what << ": field " << name << " = '" << value
                      << "' shown but not expected";
      }
    }
  }
}

}  // namespace seamtrack::wireshark::test
