// The dissector's verdict against net's decoder on mutated datagrams: a
// valid datagram of each type with one fault (one byte of the header or the
// payload set to a random value, cut short, or trailing bytes), or none. net
// (parse_packet + decode_payload) is the reference: the dissector must name
// the same drop reason (its expert info seamtrack.drop_*), and where net
// accepts the datagram, show every field as net decodes it. One fault per
// datagram, so the verdict does not depend on the order of the checks.
//
// The cases are drawn with kSeed; SEAMTRACK_WIRESHARK_SEED=<n> draws another
// set (out of sample).
#include <gtest/gtest.h>

#include <cstdlib>
#include <map>
#include <random>

#include "capture_check.hpp"

namespace seamtrack::wireshark::test {
namespace {

constexpr std::uint32_t kSeed = 2323;
constexpr int kDatagrams = 1200;
constexpr std::uint16_t kDecodeAsPort = 43000;

// One valid datagram of each type, from net's encoder (default values but
// for a few fields, so that payload bytes are not all 0).
std::vector<std::vector<std::uint8_t>> bases() {
  net::Trigger t;
  t.t_send_ns = 123456789;
  t.preset_id = 2;
  net::Result r;
  r.t_rx_ns = 1000;
  r.t_tx_ns = 9000;
  r.frame = 5;
  r.status = 2;
  r.joint = 1;
  r.p_S_mm = {1.0, 2.0, 3.0};
  net::Config c;
  c.mask = 5;
  c.roi_width = 100;
  net::ConfigAck a;
  a.first_frame = 9;
  net::set_text(a.reason, "fine");
  net::StatusRequest sq;
  sq.t_send_ns = 8;
  net::StatusReply sr;
  sr.uptime_ns = 100;
  sr.counters[3] = 4;
  net::Hello h;
  h.t_send_ns = 7;
  net::Capabilities cp;
  cp.image_width = 512;
  net::set_text(cp.sensor_id, "s");
  net::VersionRefused v;
  v.received_major = 3;
  return {encoded(1, t),  encoded(2, r), encoded(3, c),  encoded(4, a), encoded(5, sq),
          encoded(6, sr), encoded(7, h), encoded(8, cp), encoded(9, v)};
}

std::string drop_name(net::DecodeStatus s) {
  switch (s) {
    case net::DecodeStatus::kTruncated:
      return "drop_truncated";
    case net::DecodeStatus::kOversized:
      return "drop_oversized";
    case net::DecodeStatus::kBadMagic:
      return "drop_bad_magic";
    case net::DecodeStatus::kBadMajor:
      return "drop_bad_major";
    case net::DecodeStatus::kUnknownType:
      return "drop_unknown_type";
    case net::DecodeStatus::kBadLength:
      return "drop_bad_length";
    case net::DecodeStatus::kBadField:
      return "drop_bad_field";
    default:
      return std::string(net::to_string(s));
  }
}

template <class Msg>
net::DecodeStatus decode_as(const net::Packet& p, Expectation* e) {
  Msg m;
  const net::DecodeStatus s = net::decode_payload(p, &m);
  if (s == net::DecodeStatus::kOk) {
    e->fields = expected_header(p.header);
    e->fields.merge(expected_payload(m));
    if (p.payload.size() > Msg::kWireSize) {
      std::vector<std::uint8_t> rest(p.payload.begin() + Msg::kWireSize, p.payload.end());
      e->fields["seamtrack.payload_extension"] = bytes_text(rest, 0, rest.size());
    }
  }
  return s;
}

// net's verdict, and the expectation that goes with it.
net::DecodeStatus reference(const std::vector<std::uint8_t>& b, Expectation* e) {
  net::Packet p;
  net::DecodeStatus s = net::parse_packet(b, &p);
  if (s == net::DecodeStatus::kOk) {
    switch (p.type()) {
      case net::MsgType::kTrigger:
        return decode_as<net::Trigger>(p, e);
      case net::MsgType::kResult:
        return decode_as<net::Result>(p, e);
      case net::MsgType::kConfig:
        return decode_as<net::Config>(p, e);
      case net::MsgType::kConfigAck:
        return decode_as<net::ConfigAck>(p, e);
      case net::MsgType::kStatusRequest:
        return decode_as<net::StatusRequest>(p, e);
      case net::MsgType::kStatusReply:
        return decode_as<net::StatusReply>(p, e);
      case net::MsgType::kHello:
        return decode_as<net::Hello>(p, e);
      case net::MsgType::kCapabilities:
        return decode_as<net::Capabilities>(p, e);
      case net::MsgType::kVersionRefused:
        return decode_as<net::VersionRefused>(p, e);
    }
  }
  return s;
}

TEST(Dissector, VerdictAndFieldsAgreeWithNetOnMutatedDatagrams) {
  const auto tshark = find_tshark();
  if (!tshark) {
    if (in_ci())
      FAIL() << "tshark is not installed (CI=true): toolchain/install-deps.sh installs it";
    GTEST_SKIP() << "tshark is not installed (apt-get install tshark); skipped outside CI";
  }
  const char* env_seed = std::getenv("SEAMTRACK_WIRESHARK_SEED");
  const std::uint32_t seed =
      env_seed != nullptr ? static_cast<std::uint32_t>(std::strtoul(env_seed, nullptr, 10)) : kSeed;
  std::mt19937 rng(seed);
  const auto base = bases();
  Capture cap;
  std::map<std::string, int> verdicts;
  for (int i = 0; i < kDatagrams; ++i) {
    std::vector<std::uint8_t> b = base[rng() % base.size()];
    std::string what;
    const unsigned kind = rng() % 16;
    if (kind < 2) {
      what = "unchanged";
    } else if (kind < 8) {
      const std::size_t at = rng() % net::kHeaderSize;
      b[at] = static_cast<std::uint8_t>(rng() & 0xFF);
      what = "header byte " + std::to_string(at) + " = " + std::to_string(b[at]);
    } else if (kind < 14) {
      const std::size_t at = net::kHeaderSize + rng() % (b.size() - net::kHeaderSize);
      b[at] = static_cast<std::uint8_t>(rng() & 0xFF);
      what =
          "payload byte " + std::to_string(at - net::kHeaderSize) + " = " + std::to_string(b[at]);
    } else if (kind < 15) {
      b.resize(1 + rng() % (b.size() - 1));  // an empty UDP payload is no datagram to dissect
      what = "cut to " + std::to_string(b.size()) + " bytes";
    } else {
      const std::size_t n = 1 + rng() % 8;
      for (std::size_t k = 0; k < n; ++k) b.push_back(static_cast<std::uint8_t>(rng() & 0xFF));
      what = std::to_string(n) + " trailing bytes";
    }
    Expectation e;
    const net::DecodeStatus s = reference(b, &e);
    e.what = "seed " + std::to_string(seed) + " case " + std::to_string(i) + ": " + what +
             " (net: " + std::string(net::to_string(s)) + ")";
    if (s == net::DecodeStatus::kOk) {
      // Every datagram has its own endpoints: a reply has no request here.
      e.no_request = b[6] == 2 || b[6] == 4 || b[6] == 6 || b[6] == 8 || b[6] == 9;
      verdicts["accepted"]++;
    } else {
      const std::string drop = drop_name(s);
      verdicts[drop]++;
      if (s == net::DecodeStatus::kBadField || s == net::DecodeStatus::kBadMajor) {
        // fields of these: the encoder test's cases
        e.drop = drop;
        e.malformed = s == net::DecodeStatus::kBadField;
        e.check_fields = false;
        // a VERSION_REFUSED of another major version is a reply too
        e.no_request = s == net::DecodeStatus::kBadMajor && b[6] == 9;
      } else {
        const std::string w = e.what;
        e = malformed_datagram(w, b, drop);
      }
    }
    // Its own endpoints (127.1.x.y), so that no datagram makes another look
    // like one sent to the sensor.
    const std::uint32_t dst = 0x7F010000u | static_cast<std::uint32_t>(i + 1);
    cap.add(Datagram{1'800'000'000'000'000'000 + i * 1'000'000LL, kLoopback,
                     static_cast<std::uint16_t>(20000 + i), dst, kDecodeAsPort, b},
            e);
  }
  std::string summary;
  for (const auto& [v, n] : verdicts) summary += " " + v + " " + std::to_string(n);
  std::printf("seed %u, %d datagrams:%s\n", seed, kDatagrams, summary.c_str());
  // Every verdict of net's among the cases (else the draw tests less than it says).
  for (const char* v : {"accepted", "drop_truncated", "drop_bad_magic", "drop_bad_major",
                        "drop_unknown_type", "drop_bad_length", "drop_bad_field"}) {
    EXPECT_GT(verdicts[v], 0) << "no case with verdict " << v;
  }
  // Decode As on the port: datagrams without the magic are dissected too.
  cap.check(
      *tshark, temp_path("mutations.pcap"),
      "-o seamtrack.sensor_port:0 -d udp.port==" + std::to_string(kDecodeAsPort) + ",seamtrack");
}

}  // namespace
}  // namespace seamtrack::wireshark::test
