// The dissector against net's own encoder: every message type with known
// values (a different value in every field, reserved fields included, so a
// field read at the wrong offset or width shows a wrong value), each
// validation failure of PROTOCOL.md's table, a newer minor version's longer
// header and payload, and the request/response links. Every seamtrack field
// of every packet is compared with the encoded value, and no other field may
// be shown: the dissector and net/ cannot drift apart unnoticed.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "capture_check.hpp"

namespace seamtrack::wireshark::test {
namespace {

constexpr std::uint16_t kSensorPort = 41000;  // not the dissector's port: found by the magic
constexpr std::uint16_t kRobotPort = 42000;
constexpr std::uint16_t kDissectorPort = 50200;          // the dissector's default sensor port
constexpr std::int64_t kT0 = 1'790'000'000'123'456'789;  // capture time of the first datagram

Datagram to_sensor(std::int64_t t, std::vector<std::uint8_t> b, std::uint16_t port = kSensorPort) {
  return Datagram{t, kLoopback, kRobotPort, kLoopback, port, std::move(b)};
}
Datagram to_robot(std::int64_t t, std::vector<std::uint8_t> b) {
  return Datagram{t, kLoopback, kSensorPort, kLoopback, kRobotPort, std::move(b)};
}

net::Result a_result(net::ResultStatus status) {
  net::Result r;
  r.t_send_ns = -1'234'567'890'123;  // the robot's clock may be anything
  r.t_rx_ns = 5'000'000'001'000;
  r.t_tx_ns = 5'000'000'734'567;
  r.frame = 0x0102030405060708ull;
  r.start_offset_ns = 45'678;
  r.seam_offset_ns = 123'456;
  r.missed_triggers = 0x0A0B0C0D;
  r.status = static_cast<std::uint8_t>(status);
  r.joint = 3;
  r.clock_state = 2;
  r.timestamp_source = 1;
  r.p_S_mm = {0.125, -1.0 / 3.0, 7.000000000000001};
  r.alpha_rad = -0.7853981633974483;
  r.gap_mm = 0.2;
  r.mismatch_mm = -0.0625;
  r.width_mm = 4.5;
  r.quality = 0.875;
  r.column_px = 255.5;
  r.roi_x = 11;
  r.roi_y = 112;
  r.roi_width = 480;
  r.roi_height = 32;
  r.preset_id = 3;
  r.reserved0 = 0xBEEF;
  r.reserved1 = 0xDEADBEEF;
  return r;
}

TEST(Dissector, EveryFieldOfEveryMessageFromNetsEncoder) {
  const auto tshark = find_tshark();
  if (!tshark) {
    if (in_ci())
      FAIL() << "tshark is not installed (CI=true): toolchain/install-deps.sh installs it";
    GTEST_SKIP() << "tshark is not installed (apt-get install tshark); skipped outside CI";
  }
  Capture cap;
  std::int64_t t = kT0;
  const auto step = [&t](std::int64_t dt) { return t += dt; };

  // HELLO -> CAPABILITIES, seq near the wrap
  net::Hello hello;
  hello.t_send_ns = 9'000'000'000'000'000'001;
  hello.client_major = 1;
  hello.client_minor = 7;
  hello.reserved0 = 0x1234;
  hello.reserved1 = 0x56789ABC;
  const std::size_t f_hello = cap.add(to_sensor(t, encoded(0xFFFFFFF0u, hello)),
                                      valid_message("HELLO", 0xFFFFFFF0u, hello));
  net::Capabilities caps;
  caps.t_send_ns = hello.t_send_ns;
  caps.readout_full_frame_ns = 3'500'000;
  caps.firmware_major = 2;
  caps.firmware_minor = 3;
  caps.firmware_patch = 4;
  caps.camera_backend = 2;
  caps.timestamp_source = 1;
  caps.clock_state = 1;
  caps.image_width = 512;
  caps.image_height = 256;
  caps.roi_x = 5;
  caps.roi_y = 6;
  caps.roi_width = 500;
  caps.roi_height = 64;
  caps.min_roi_width = 16;
  caps.min_roi_height = 8;
  caps.joint_mask = 0x0D;
  caps.method_mask = 0x06;
  caps.reserved0 = 0x4242;
  caps.reserved2 = 0x43434343;
  caps.exposure_min_ns = 10'000;
  caps.exposure_max_ns = 50'000'000;
  caps.exposure_ns = 100'000;
  caps.max_trigger_rate_hz = 2285;
  caps.reserved1 = 0x44444444;
  net::set_text(caps.sensor_id, "sensor-0042 cell 7");
  const std::size_t f_caps = cap.add(to_robot(step(211'000), encoded(0xFFFFFFF0u, caps)),
                                     valid_message("CAPABILITIES", 0xFFFFFFF0u, caps));
  cap.link(f_hello, f_caps, std::nullopt);

  // STATUS_REQUEST -> STATUS_REPLY
  net::StatusRequest sreq;
  sreq.t_send_ns = 77;
  const std::size_t f_sreq = cap.add(to_sensor(step(1'000'000), encoded(7u, sreq)),
                                     valid_message("STATUS_REQUEST", 7u, sreq));
  net::StatusReply srep;
  srep.t_send_ns = 77;
  srep.uptime_ns = 86'400'000'000'123;
  srep.frames = 4'000'000'000'001ull;
  srep.firmware_major = 9;
  srep.firmware_minor = 8;
  srep.firmware_patch = 7;
  srep.clock_state = 2;
  srep.timestamp_source = 2;
  srep.camera_backend = 1;
  for (std::size_t i = 0; i < net::kCounterSlots; ++i) srep.counters[i] = 1000 + 17 * i;
  srep.rx_to_start_p50_ns = 21'000;
  srep.rx_to_start_p99_ns = 35'000;
  srep.rx_to_start_max_ns = 61'000;
  srep.rx_to_tx_p50_ns = 700'000;
  srep.rx_to_tx_p99_ns = 900'000;
  srep.rx_to_tx_max_ns = 1'200'000;
  srep.latency_window = 1024;
  srep.reserved0 = 0x99;
  const std::size_t f_srep =
      cap.add(to_robot(step(95'000), encoded(7u, srep)), valid_message("STATUS_REPLY", 7u, srep));
  cap.link(f_sreq, f_srep, std::nullopt);

  // CONFIG -> CONFIG_ACK (applied), and a refused one
  net::Config cfg;
  cfg.mask = net::kConfigRoi | net::kConfigJoint | net::kConfigStripeMethod;
  cfg.reserved0 = 0x11;
  cfg.exposure_ns = 250'000;
  cfg.roi_x = 1;
  cfg.roi_y = 2;
  cfg.roi_width = 300;
  cfg.roi_height = 40;
  cfg.joint = 2;
  cfg.stripe_method = 3;
  cfg.reserved1 = 0x22;
  cfg.reserved2 = 0x33;
  const std::size_t f_cfg =
      cap.add(to_sensor(step(1'000'000), encoded(8u, cfg)), valid_message("CONFIG", 8u, cfg));
  net::ConfigAck ack;
  ack.first_frame = 1234;
  ack.applied_mask = cfg.mask;
  ack.reserved0 = 0x55;
  ack.reserved1 = 0x6666;
  const std::size_t f_ack = cap.add(to_robot(step(40'000), encoded(8u, ack)),
                                    valid_message("CONFIG_ACK applied", 8u, ack));
  cap.link(f_cfg, f_ack, std::nullopt);
  net::Config bad_cfg;
  bad_cfg.mask = 0x30;  // unknown bits
  bad_cfg.exposure_ns = -5;
  const std::size_t f_bad_cfg = cap.add(to_sensor(step(1'000'000), encoded(0x80000000u, bad_cfg)),
                                        valid_message("CONFIG unknown bits", 0x80000000u, bad_cfg));
  net::ConfigAck refused;
  refused.status = static_cast<std::uint8_t>(net::ConfigStatus::kUnsupported);
  net::set_text(refused.reason, "mask: unknown bits 0x30");
  const std::size_t f_refused =
      cap.add(to_robot(step(30'000), encoded(0x80000000u, refused)),
              valid_message("CONFIG_ACK unsupported", 0x80000000u, refused));
  cap.link(f_bad_cfg, f_refused, std::nullopt);

  // TRIGGER -> RESULT ok; TRIGGER -> RESULT busy (nothing acquired)
  net::Trigger trig;
  trig.t_send_ns = -1'234'567'890'123;
  trig.preset_id = 3;
  trig.reserved0 = 0x0102;
  trig.reserved1 = 0x03040506;
  const std::size_t f_trig =
      cap.add(to_sensor(step(1'000'000), encoded(9u, trig)), valid_message("TRIGGER", 9u, trig));
  const net::Result ok = a_result(net::ResultStatus::kOk);
  const std::size_t f_ok =
      cap.add(to_robot(step(812'345), encoded(9u, ok)), valid_message("RESULT ok", 9u, ok));
  cap.link(f_trig, f_ok, ok.t_tx_ns - ok.t_rx_ns);
  // Units and durations as shown (the labels are the dissector's).
  cap.at(f_ok).names.insert(
      cap.at(f_ok).names.end(),
      {"t_rx (sensor clock, trigger received): 5000000001000 ns",
       "[t_rx (sensor clock, trigger received) as a duration: "
       "5000.000001000 seconds]",
       "start offset (t_start - t_rx): 45678 ns", "p_S x [mm]: 0.125",
       "alpha [rad]: -0.785398163397448", "column [px]: 255.5", "roi_width: 480 px",
       "Header length: 16 bytes", "Payload length: 144 bytes"});
  cap.at(f_srep).names.insert(
      cap.at(f_srep).names.end(),
      {"[3] results_ok: 1051", "[25] queue_overflow: 1425", "[31] unused slot: 1527",
       "latency_window: 1024 frames", "uptime: 86400000000123 ns"});
  cap.at(f_caps).names.insert(cap.at(f_caps).names.end(),
                              {"max trigger rate: 2285 Hz", "image_width: 512 px",
                               "joint_mask: 0x0d", "sensor_id: sensor-0042 cell 7"});
  net::Trigger trig2;
  trig2.t_send_ns = 42;
  const std::size_t f_trig2 = cap.add(to_sensor(step(100'000), encoded(10u, trig2)),
                                      valid_message("TRIGGER 2", 10u, trig2));
  net::Result busy;
  busy.t_send_ns = 42;
  busy.t_rx_ns = 7'000'000'000;
  busy.t_tx_ns = 7'000'004'000;
  busy.missed_triggers = 1;
  busy.status = static_cast<std::uint8_t>(net::ResultStatus::kBusy);
  busy.p_S_mm = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN(),
                 std::numeric_limits<double>::quiet_NaN()};
  busy.alpha_rad = std::numeric_limits<double>::quiet_NaN();
  busy.gap_mm = std::numeric_limits<double>::quiet_NaN();
  const std::size_t f_busy =
      cap.add(to_robot(step(9'000), encoded(10u, busy)), valid_message("RESULT busy", 10u, busy));
  cap.link(f_trig2, f_busy, busy.t_tx_ns - busy.t_rx_ns);

  // A datagram of major version 2 and its VERSION_REFUSED: not malformed;
  // only the frozen header bytes are shown.
  {
    std::vector<std::uint8_t> v2 = encoded(11u, trig);
    v2[4] = 2;
    v2[5] = 5;
    net::Header h = header_of<net::Trigger>(11u);
    Expectation e;
    e.what = "TRIGGER of major version 2";
    e.fields = {{"seamtrack", ""},
                {"seamtrack.magic", expected_header(h)["seamtrack.magic"]},
                {"seamtrack.version_major", "2"},
                {"seamtrack.version_minor", "5"},
                {"seamtrack.other_major.type", "1"},
                {"seamtrack.seq", "11"},
                {"seamtrack.payload", bytes_text(v2, net::kHeaderSize, v2.size())}};
    e.drop = "drop_bad_major";
    const std::size_t f_v2 = cap.add(to_sensor(step(1'000'000), v2), e);
    net::VersionRefused vr;
    vr.received_major = 2;
    vr.received_minor = 5;
    vr.received_type = 1;
    vr.reserved0 = 0x77;
    vr.reserved1 = 0x8888;
    const std::size_t f_vr = cap.add(to_robot(step(20'000), encoded(11u, vr)),
                                     valid_message("VERSION_REFUSED", 11u, vr));
    cap.link(f_v2, f_vr, std::nullopt);
  }

  // A sensor of major version 2 refusing a 1.0 HELLO: its VERSION_REFUSED
  // (type and layout frozen across major versions) is decoded and linked.
  {
    const std::size_t f_h = cap.add(to_sensor(step(1'000'000), encoded(0x12345678u, hello)),
                                    valid_message("HELLO to a 2.x sensor", 0x12345678u, hello));
    net::VersionRefused vr;
    vr.received_major = 1;
    vr.received_minor = 0;
    vr.received_type = 7;
    vr.sensor_major = 2;
    vr.sensor_minor = 4;
    std::vector<std::uint8_t> b = encoded(0x12345678u, vr);
    b[4] = 2;
    b[5] = 4;
    Expectation e;
    e.what = "VERSION_REFUSED of a 2.4 sensor";
    e.fields = expected_payload(vr);
    e.fields.merge(Expected{{"seamtrack", ""},
                            {"seamtrack.magic", bytes_text(b, 0, 4)},
                            {"seamtrack.version_major", "2"},
                            {"seamtrack.version_minor", "4"},
                            {"seamtrack.other_major.type", "9"},
                            {"seamtrack.seq", std::to_string(0x12345678u)}});
    e.drop = "drop_bad_major";
    const std::size_t f_vr = cap.add(to_robot(step(25'000), b), e);
    cap.link(f_h, f_vr, std::nullopt);
  }

  // A newer minor version: a longer header and payload are read by their
  // 1.0 prefix, the rest shown as bytes; not an error.
  {
    const std::vector<std::uint8_t> t10 = encoded(12u, trig);
    net::Header h = header_of<net::Trigger>(12u);
    h.version_minor = 3;
    h.header_len = 20;
    h.payload_len = 24;
    std::vector<std::uint8_t> b(net::kHeaderSize);
    net::encode_header(h, std::span<std::uint8_t, net::kHeaderSize>(b.data(), net::kHeaderSize));
    for (std::uint8_t x : {0xA1, 0xA2, 0xA3, 0xA4}) b.push_back(x);
    b.insert(b.end(), t10.begin() + net::kHeaderSize, t10.end());
    for (std::uint8_t x = 0xB0; x < 0xB8; ++x) b.push_back(x);
    Expectation e;
    e.what = "TRIGGER of version 1.3";
    e.fields = expected_header(h);
    e.fields.merge(expected_payload(trig));
    e.fields["seamtrack.header_extension"] = "a1:a2:a3:a4";
    e.fields["seamtrack.payload_extension"] = bytes_text(b, 36, 44);
    cap.add(to_sensor(step(1'000'000), b), e);
  }

  // Each check of the validation table; a malformed datagram shows its
  // header and its payload as bytes, never a decoded value.
  const auto malformed = [&](const std::string& what, const std::vector<std::uint8_t>& b,
                             const std::string& drop, std::uint16_t port = kSensorPort) {
    cap.add(to_sensor(step(1'000'000), b, port), malformed_datagram(what, b, drop));
  };
  const std::vector<std::uint8_t> good = encoded(13u, trig);
  {
    std::vector<std::uint8_t> b = good;
    b.resize(net::kMaxDatagramSize + 1, 0xEE);
    const auto n = static_cast<std::uint16_t>(b.size() - net::kHeaderSize);
    b[10] = static_cast<std::uint8_t>(n & 0xFF);
    b[11] = static_cast<std::uint8_t>(n >> 8);
    malformed("1473 bytes", b, "drop_oversized");
  }
  malformed("10 bytes", std::vector<std::uint8_t>(good.begin(), good.begin() + 10),
            "drop_truncated");
  malformed("payload_len 16, 8 bytes of payload",
            std::vector<std::uint8_t>(good.begin(), good.begin() + 24), "drop_truncated");
  {
    std::vector<std::uint8_t> b = good;
    b[0] = 'X';
    malformed("magic XTRK, on the dissector's port", b, "drop_bad_magic", kDissectorPort);
  }
  {
    std::vector<std::uint8_t> b = good;
    b[6] = 10;
    malformed("type 10", b, "drop_unknown_type");
  }
  {
    std::vector<std::uint8_t> b = good;
    b[8] = 12;  // header_len 12, payload_len 20: the same 32 bytes
    b[10] = 20;
    malformed("header_len 12", b, "drop_bad_length");
  }
  {
    std::vector<std::uint8_t> b = good;
    b.insert(b.end(), {1, 2, 3});
    malformed("3 trailing bytes", b, "drop_bad_length");
  }
  {
    std::vector<std::uint8_t> b(good.begin(), good.begin() + 24);
    b[10] = 8;
    malformed("TRIGGER payload of 8 bytes", b, "drop_bad_length");
  }
  {
    // A RESULT with status 5 (not a status): every field shown as it is, the
    // status without a name, and marked malformed.
    net::Result r = a_result(net::ResultStatus::kOk);
    r.status = 5;
    Expectation e = valid_message("RESULT status 5", 14u, r);
    drop_generated_result_fields(e.fields);
    e.names = {"status: Unknown (5)"};
    e.drop = "drop_bad_field";
    e.malformed = true;
    cap.add(to_robot(step(1'000'000), encoded(14u, r)), e);
  }
  {
    // A RESULT sent to the sensor (its endpoint is known from the requests).
    const net::Result r = a_result(net::ResultStatus::kNoSeam);
    Expectation e = valid_message("RESULT sent to the sensor", 15u, r);
    e.drop = "drop_wrong_direction";
    cap.add(to_sensor(step(1'000'000), encoded(15u, r)), e);
  }
  cap.check(*tshark, temp_path("encoder.pcap"));
}

}  // namespace
}  // namespace seamtrack::wireshark::test
