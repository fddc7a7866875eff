#include "capture_check.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <set>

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
    // the expert infos: the drop reason, the note of a reply without request
    std::multiset<std::string> groups;
    if (e.drop) {
      expected["seamtrack." + *e.drop] = "";
      EXPECT_EQ(found.count("seamtrack." + *e.drop), 1u) << what << ": no expert info " << *e.drop;
      groups.insert(e.malformed ? kGroupMalformed : kGroupProtocol);
    }
    if (e.no_request) {
      expected["seamtrack.no_request"] = "";
      EXPECT_EQ(found.count("seamtrack.no_request"), 1u) << what << ": no note no_request";
      groups.insert(kGroupSequence);
    }
    std::multiset<std::string> found_groups;
    for (auto [it, end] = found.equal_range("_ws.expert.group"); it != end; ++it) {
      found_groups.insert(it->second);
    }
    EXPECT_EQ(found_groups, groups) << what << ": expert info groups";
    EXPECT_EQ(found.count("_ws.expert.message"), groups.size()) << what << ": expert infos";
    EXPECT_EQ(found.count("_ws.malformed"), e.malformed ? 1u : 0u) << what << ": malformed?";
    if (!e.check_fields) {
      // only the verdict: no other drop_* expert info
      for (const auto& [name, value] : found) {
        if (name.rfind("seamtrack.drop_", 0) == 0 && expected.count(name) == 0) {
          ADD_FAILURE() << what << ": expert info " << name << " not expected";
        }
      }
      continue;
    }
    expect_fields(found, expected, {"seamtrack"}, what);
    for (const std::string& line : e.names) {
      EXPECT_NE(texts[i].find(line), std::string::npos)
          << what << ": the text tree has no '" << line << "':\n"
          << texts[i];
    }
  }
  if (::testing::Test::HasFailure()) {
    std::printf("the capture is kept: %s\n", pcap.c_str());
  } else {
    std::remove(pcap.c_str());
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

void drop_generated_result_fields(Expected& e) {
  for (const char* g : {"rx_to_tx_ns", "rx_to_tx_ns.duration", "t_start_ns", "t_seam_ns"}) {
    e.erase(std::string("seamtrack.result.") + g);
  }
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
    e.fields = {{"seamtrack", ""}};
    if (b.size() >= 4) e.fields["seamtrack.magic"] = bytes_text(b, 0, 4);
    if (b.size() > 4) e.fields["seamtrack.payload"] = bytes_text(b, 4, b.size());
    if (!b.empty() && b.size() < 4) e.fields["seamtrack.payload"] = bytes_text(b, 0, b.size());
  }
  return e;
}

}  // namespace seamtrack::wireshark::test
