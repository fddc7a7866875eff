// libFuzzer target: any bytes as a datagram, through every receiver-side
// function of net/protocol.hpp (parse_packet, parse_request, parse_reply,
// every decode_payload, the version-refusal helpers).
//
// Besides "no crash, no UB", it checks the properties PROTOCOL.md promises:
// - parse_request and parse_reply agree with parse_packet on every datagram
//   parse_packet refuses, and refuse exactly the other direction's types;
// - a VERSION_REFUSED answer is never larger than the datagram it answers;
// - a payload that decodes re-encodes to the same bytes (the known 1.0
//   prefix of the payload, and the header's type / seq), and decodes again
//   to the same message.
#include <array>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <span>

#include "seamtrack/net/protocol.hpp"

namespace {

using namespace seamtrack::net;

void require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz_datagram: property violated: %s\n", what);
    std::abort();
  }
}

template <class Msg>
void round_trip(const Packet& p) {
  Msg m{};
  const DecodeStatus s = decode_payload(p, &m);
  if (s != DecodeStatus::kOk) {
    require(s == DecodeStatus::kBadField || s == DecodeStatus::kBadLength,
            "decode_payload: status other than ok / bad_field / bad_length");
    require(s != DecodeStatus::kBadLength || p.payload.size() < Msg::kWireSize,
            "decode_payload: bad_length on a payload of the full size");
    return;
  }
  std::array<std::uint8_t, kHeaderSize + Msg::kWireSize> buf{};
  const std::size_t n = encode(p.header.seq, m, buf);
  require(n == buf.size(), "encode: wrong size");
  // The payload's known prefix is reproduced byte for byte.
  require(std::memcmp(buf.data() + kHeaderSize, p.payload.data(), Msg::kWireSize) == 0,
          "re-encoded payload differs from the decoded bytes");
  Header h2;
  Msg m2{};
  require(decode(std::span<const std::uint8_t>(buf.data(), n), &h2, &m2) == DecodeStatus::kOk,
          "re-encoded datagram does not decode");
  require(h2.seq == p.header.seq && h2.type == p.header.type, "re-encoded header differs");
  std::array<std::uint8_t, kHeaderSize + Msg::kWireSize> buf2{};
  require(encode(h2.seq, m2, buf2) == n && buf == buf2, "second round trip differs");
}

void decode_any(const Packet& p) {
  switch (p.type()) {
    case MsgType::kTrigger:
      return round_trip<Trigger>(p);
    case MsgType::kResult:
      return round_trip<Result>(p);
    case MsgType::kConfig:
      return round_trip<Config>(p);
    case MsgType::kConfigAck:
      return round_trip<ConfigAck>(p);
    case MsgType::kStatusRequest:
      return round_trip<StatusRequest>(p);
    case MsgType::kStatusReply:
      return round_trip<StatusReply>(p);
    case MsgType::kHello:
      return round_trip<Hello>(p);
    case MsgType::kCapabilities:
      return round_trip<Capabilities>(p);
    case MsgType::kVersionRefused:
      return round_trip<VersionRefused>(p);
  }
  require(false, "parse_packet accepted an unknown type");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> d(data, size);
  Packet p;
  const DecodeStatus s = parse_packet(d, &p);
  Packet rq, rp;
  const DecodeStatus sq = parse_request(d, &rq);
  const DecodeStatus sp = parse_reply(d, &rp);
  if (s != DecodeStatus::kOk) {
    require(sq == s && sp == s, "parse_request / parse_reply differ from parse_packet");
  } else {
    require(p.payload.data() == d.data() + p.header.header_len &&
                p.header.header_len + p.payload.size() == size,
            "payload view outside the datagram");
    const bool request = is_request_type(p.type());
    const bool short_payload = p.payload.size() < min_payload_size(p.type());
    require((sq == DecodeStatus::kWrongDirection) == !request, "parse_request direction");
    require((sp == DecodeStatus::kWrongDirection) == request, "parse_reply direction");
    if (request) {
      require((sq == DecodeStatus::kBadLength) == short_payload, "parse_request length");
    } else {
      require((sp == DecodeStatus::kBadLength) == short_payload, "parse_reply length");
    }
    decode_any(p);
  }

  std::uint32_t seq = 0;
  VersionRefused v;
  if (version_refusal_for(d, &seq, &v)) {
    require(s == DecodeStatus::kBadMajor, "a version refusal for a datagram of this version");
    require(kHeaderSize + VersionRefused::kWireSize <= size, "VERSION_REFUSED larger than request");
    std::array<std::uint8_t, kHeaderSize + VersionRefused::kWireSize> buf{};
    const std::size_t n = encode(seq, v, buf);
    std::uint32_t seq2 = 0;
    VersionRefused v2;
    require(decode_version_refusal(std::span<const std::uint8_t>(buf.data(), n), &seq2, &v2) &&
                seq2 == seq && v2.received_major == v.received_major,
            "VERSION_REFUSED does not decode");
  }
  (void)decode_version_refusal(d, &seq, &v);
  return 0;
}
