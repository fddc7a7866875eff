#include "capture_check.hpp"

#include <gtest/gtest.h>

#include <cstdio>

namespace seamtrack::wireshark::test {

std::size_t Capture::add(Datagram d, Expectation e) {
  datagrams_.push_back(std::move(d));
  expectations_.push_back(std::move(e));
  return datagrams_.size();
}

void Capture::link(std::size_t request, std::size_t reply,
                   std::optional<std::int64_t> rx_to_tx_ns) {
  const std::int64_t dt = datagram(reply).t_ns - datagram(request).t_ns;
  at(request).replied_by = reply;
  at(request).fields["seamtrack.response_in"] = std::to_string(reply);
  at(reply).reply_to = request;
  at(reply).fields["seamtrack.request_in"] = std::to_string(request);
  at(reply).fields["seamtrack.response_time"] = ns_as_seconds(dt);
  if (rx_to_tx_ns) {
    at(reply).fields["seamtrack.result.wire_round_trip"] = ns_as_seconds(dt - *rx_to_tx_ns);
  }
}

void Capture::check(const std::string& tshark, const std::string& pcap,
                    const std::string& options) const {
  write_pcap(pcap, datagrams_);
  const nlohmann::json packets = dissect(tshark, pcap, options);
  const std::vector<std::string> texts = dissect_text(tshark, pcap, options);
  ASSERT_EQ(packets.size(), datagrams_.size());
  ASSERT_EQ(texts.size(), datagrams_.size());
  for (std::size_t i = 0; i < datagrams_.size(); ++i) {
    const Expectation& e = expectations_[i];
    const std::string what = "frame " + std::to_string(i + 1) + " (" + e.what + ")";
    const FieldList found = seamtrack_fields(packets[i]);
    ASSERT_FALSE(found.empty()) << what << ": not dissected as seamtrack";
    Expected expected = e.fields;
    if (e.drop) {
      expected["seamtrack." + *e.drop] = "";
      EXPECT_EQ(single(found, "_ws.expert.group"), e.malformed ? kGroupMalformed : kGroupProtocol)
          << what;
      EXPECT_EQ(found.count("_ws.expert.message"), 1u) << what;
    } else {
      EXPECT_EQ(found.count("_ws.expert.message"), 0u)
          << what << ": unexpected expert info: " << found.find("_ws.expert.message")->second;
    }
    EXPECT_EQ(found.count("_ws.malformed"), e.malformed ? 1u : 0u) << what << ": malformed?";
    expect_fields(found, expected, {"seamtrack"}, what);
    for (const std::string& line : e.names) {
      EXPECT_NE(texts[i].find(line), std::string::npos)
          << what << ": the text tree has no '" << line << "':\n"
          << texts[i];
    }
  }
}

std::string bytes_text(const std::vector<std::uint8_t>& b, std::size_t from, std::size_t to) {
  std::string s;
  char buf[4];
  for (std::size_t i = from; i < to; ++i) {
    std::snprintf(buf, sizeof buf, "%02x", b[i]);
    if (!s.empty()) s += ':';
    s += buf;
  }
  return s;
}

Expected expected_header_prefix(const net::Header& h, std::size_t n) {
  Expected all = expected_header(h);
  Expected e{{"seamtrack", ""}};
  const std::pair<const char*, std::size_t> ends[] = {
      {"seamtrack.magic", 4},        {"seamtrack.version_major", 5}, {"seamtrack.version_minor", 6},
      {"seamtrack.type", 7},         {"seamtrack.flags", 8},         {"seamtrack.header_len", 10},
      {"seamtrack.payload_len", 12}, {"seamtrack.seq", 16}};
  for (const auto& [name, end] : ends) {
    if (n >= end) e[name] = all[name];
  }
  return e;
}

Expectation malformed_datagram(const std::string& what, const std::vector<std::uint8_t>& b,
                               const std::string& drop) {
  Expectation e;
  e.what = what;
  e.drop = drop;
  e.malformed = true;
  const auto le16 = [&b](std::size_t i) {
    return static_cast<std::uint16_t>(b[i] | (b[i + 1] << 8));
  };
  net::Header h;
  if (b.size() > 4) h.version_major = b[4];
  if (b.size() > 5) h.version_minor = b[5];
  if (b.size() > 6) h.type = b[6];
  if (b.size() > 7) h.flags = b[7];
  if (b.size() >= 12) {
    h.header_len = le16(8);
    h.payload_len = le16(10);
  }
  if (b.size() >= 16) h.seq = static_cast<std::uint32_t>(le16(12) | (le16(14) << 16));
  if (b.size() >= 4 && b[0] == 'S' && b[1] == 'T' && b[2] == 'R' && b[3] == 'K') {
    e.fields = expected_header_prefix(h, b.size());
    if (b.size() > net::kHeaderSize) e.fields["seamtrack.payload"] = bytes_text(b, 16, b.size());
  } else {
    e.fields = {{"seamtrack", ""}, {"seamtrack.magic", bytes_text(b, 0, 4)}};
    if (b.size() > 4) e.fields["seamtrack.payload"] = bytes_text(b, 4, b.size());
  }
  return e;
}

}  // namespace seamtrack::wireshark::test
