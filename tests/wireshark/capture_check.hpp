// A capture under construction together with what the dissector must show
// for each of its datagrams; check() writes the pcap, dissects it with tshark
// and compares every packet's seamtrack fields with the expectation.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "tshark_support.hpp"

namespace seamtrack::wireshark::test {

// Expert info groups as tshark's JSON prints them (epan/proto.h PI_*).
inline const std::string kGroupMalformed = "117440512";  // PI_MALFORMED 0x07000000
inline const std::string kGroupProtocol = "150994944";   // PI_PROTOCOL 0x09000000
inline const std::string kGroupSequence = "33554432";    // PI_SEQUENCE 0x02000000

struct Expectation {
  std::string what;                 // names the packet in failure messages
  Expected fields;                  // every seamtrack field the packet must show, and only those
  std::vector<std::string> names;   // lines of the text tree (enum names, units)
  std::optional<std::string> drop;  // the expert info's counter name, e.g. "drop_truncated"
  bool malformed = false;           // shown as malformed (_ws.malformed)
  std::size_t reply_to = 0;         // frame number of the request this replies to (1-based)
  std::size_t replied_by = 0;       // frame number of its reply
  bool no_request = false;          // a reply whose request is not in the capture (a note)
  bool check_fields = true;         // false: only the verdict (expert info, malformed) is checked
};

class Capture {
 public:
  // Appends a datagram; returns its frame number (1-based).
  std::size_t add(Datagram d, Expectation e);
  Expectation& at(std::size_t frame) { return expectations_[frame - 1]; }
  const Datagram& datagram(std::size_t frame) const { return datagrams_[frame - 1]; }
  // Links a reply to its request: the tracking fields both must show (the
  // round trip on the wire for a RESULT, with its t_tx - t_rx).
  void link(std::size_t request, std::size_t reply, std::optional<std::int64_t> rx_to_tx_ns);
  // Writes `pcap`, dissects it (with tshark's `options`, e.g. "-o
  // seamtrack.sensor_port:N") and checks every packet (GoogleTest EXPECTs).
  void check(const std::string& tshark, const std::string& pcap,
             const std::string& options = "") const;
  std::size_t size() const { return datagrams_.size(); }

 private:
  std::vector<Datagram> datagrams_;
  std::vector<Expectation> expectations_;
};

// "aa:bb:..": tshark's form of a bytes field.
std::string bytes_text(const std::vector<std::uint8_t>& b, std::size_t from, std::size_t to);

// Header fields of a datagram whose magic is right, as far as its bytes go
// (a datagram shorter than the header shows the fields it has).
Expected expected_header_prefix(const net::Header& h, std::size_t datagram_size);

// What a malformed datagram shows: with the magic, its header fields as far
// as its bytes go and the rest as payload bytes; without it, the four bytes
// that are not the magic and the rest as bytes. Never a decoded value.
Expectation malformed_datagram(const std::string& what, const std::vector<std::uint8_t>& b,
                               const std::string& drop);

// Removes the fields the dissector generates for a valid RESULT only.
void drop_generated_result_fields(Expected& e);

// The expected fields of a valid message.
template <class Msg>
Expectation valid_message(const std::string& what, std::uint32_t seq, const Msg& m) {
  Expectation e;
  e.what = what;
  e.fields = expected_header(header_of<Msg>(seq));
  e.fields.merge(expected_payload(m));
  e.names = expected_names(header_of<Msg>(seq));
  if constexpr (requires { expected_names(m); }) {
    for (auto& n : expected_names(m)) e.names.push_back(n);
  }
  return e;
}

}  // namespace seamtrack::wireshark::test
