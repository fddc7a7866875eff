// Helpers of the Wireshark dissector tests: a pcap writer (IPv4/UDP
// datagrams with nanosecond time stamps), running tshark with
// net/wireshark/seamtrack.lua, the dissection's fields as a flat list, and the
// fields the dissector must show for each message, built from net's structs.
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "seamtrack/net/protocol.hpp"

namespace seamtrack::wireshark::test {

inline constexpr std::uint32_t kLoopback = 0x7F000001;  // 127.0.0.1

// One UDP datagram of a capture.
struct Datagram {
  std::int64_t t_ns = 0;  // capture time, ns since the Unix epoch
  std::uint32_t src_ip = kLoopback;
  std::uint16_t src_port = 0;
  std::uint32_t dst_ip = kLoopback;
  std::uint16_t dst_port = 0;
  std::vector<std::uint8_t> bytes;  // the UDP payload
};

// Writes a pcap (nanosecond format, link type RAW: each record an IPv4
// packet with a UDP datagram). Throws std::runtime_error on I/O failure.
void write_pcap(const std::string& path, const std::vector<Datagram>& datagrams);

// A file of this test process in the temporary folder (its name holds the
// process id: ctest -j and other build trees run these tests at once).
std::string temp_path(const std::string& name);

// The path of tshark, or nothing when it is not installed.
std::optional<std::string> find_tshark();
// True when the environment says this is CI (CI=true), where a missing
// tshark is a failure, not a skip.
bool in_ci();

// tshark -X lua_script:<the dissector> -r <pcap> -2 -T json: the array of
// packets. Throws std::runtime_error when tshark fails or prints no JSON
// (its stderr is in the message).
nlohmann::json dissect(const std::string& tshark, const std::string& pcap,
                       const std::string& options = "");
// The same capture as tshark's text tree of the seamtrack layer (-V -O
// seamtrack), one string per packet: for checking the names shown.
std::vector<std::string> dissect_text(const std::string& tshark, const std::string& pcap,
                                      const std::string& options = "");

// Every field of one packet's seamtrack layer, by abbreviation (seamtrack.*,
// and the expert info's _ws.* fields), in tree order; a name that occurs more
// than once has more than one value.
using FieldList = std::multimap<std::string, std::string>;
FieldList seamtrack_fields(const nlohmann::json& packet);
// The value of a field present exactly once, else nothing.
std::optional<std::string> single(const FieldList& f, const std::string& name);

// What the dissector must show: field abbreviation -> value as tshark's JSON
// prints it.
using Expected = std::map<std::string, std::string>;

std::string ns_as_seconds(std::int64_t ns);  // "-0.000000400", tshark's duration form
std::string double_text(double v);           // "%.15g", tshark's double form

Expected expected_header(const net::Header& h);
Expected expected_payload(const net::Trigger& m);
Expected expected_payload(const net::Result& m);
Expected expected_payload(const net::Config& m);
Expected expected_payload(const net::ConfigAck& m);
Expected expected_payload(const net::StatusRequest& m);
Expected expected_payload(const net::StatusReply& m);
Expected expected_payload(const net::Hello& m);
Expected expected_payload(const net::Capabilities& m);
Expected expected_payload(const net::VersionRefused& m);

// Lines the text tree must hold for the enum fields of a message: the
// field's label, the name net's to_string gives and the number.
std::vector<std::string> expected_names(const net::Result& m);
std::vector<std::string> expected_names(const net::Config& m);
std::vector<std::string> expected_names(const net::ConfigAck& m);
std::vector<std::string> expected_names(const net::StatusReply& m);
std::vector<std::string> expected_names(const net::Capabilities& m);
std::vector<std::string> expected_names(const net::Header& h);

// Checks (GoogleTest EXPECTs) that every expected field is present exactly
// once with its value, and that no seamtrack.<prefix>* field is shown that
// is not expected (so that a field the dissector adds or renames, or one net
// adds, fails the test). `what` names the packet in messages.
void expect_fields(const FieldList& found, const Expected& expected,
                   const std::vector<std::string>& prefixes, const std::string& what);

// The datagram net's encoder makes for a message.
template <class Msg>
std::vector<std::uint8_t> encoded(std::uint32_t seq, const Msg& m) {
  std::vector<std::uint8_t> b(net::kMaxDatagramSize);
  b.resize(net::encode(seq, m, b));
  return b;
}

// The header net's encoder writes for a message.
template <class Msg>
net::Header header_of(std::uint32_t seq) {
  net::Header h;
  h.type = static_cast<std::uint8_t>(Msg::kType);
  h.payload_len = static_cast<std::uint16_t>(Msg::kWireSize);
  h.seq = seq;
  return h;
}

}  // namespace seamtrack::wireshark::test
