// Wire codec: byte-array fixtures written from PROTOCOL.md by hand, round
// trips, strict validation of every malformed form, sequence-number wrap.
#include "seamtrack/net/protocol.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

namespace seamtrack::net {
namespace {

using Bytes = std::vector<std::uint8_t>;

// Appends v little-endian (the fixture builder: independent of the codec).
template <class T>
void le(Bytes& b, T v) {
  std::uint64_t u = 0;
  std::memcpy(&u, &v, sizeof(T));
  for (std::size_t i = 0; i < sizeof(T); ++i) b.push_back(static_cast<std::uint8_t>(u >> (8 * i)));
}

Bytes header_bytes(std::uint8_t type, std::uint16_t payload_len, std::uint32_t seq) {
  return Bytes{'S',
               'T',
               'R',
               'K',
               1,
               0,
               type,
               0,
               16,
               0,
               static_cast<std::uint8_t>(payload_len & 0xFF),
               static_cast<std::uint8_t>(payload_len >> 8),
               static_cast<std::uint8_t>(seq),
               static_cast<std::uint8_t>(seq >> 8),
               static_cast<std::uint8_t>(seq >> 16),
               static_cast<std::uint8_t>(seq >> 24)};
}

Bytes encoded(std::uint32_t seq, const auto& msg) {
  Bytes out(kMaxDatagramSize);
  const std::size_t n = encode(seq, msg, out);
  out.resize(n);
  return out;
}

TEST(Protocol, VisitedSizesAreTheDocumentedSizes) {
  EXPECT_EQ(wire_size_by_visit(MsgType::kTrigger), Trigger::kWireSize);
  EXPECT_EQ(wire_size_by_visit(MsgType::kResult), Result::kWireSize);
  EXPECT_EQ(wire_size_by_visit(MsgType::kConfig), Config::kWireSize);
  EXPECT_EQ(wire_size_by_visit(MsgType::kConfigAck), ConfigAck::kWireSize);
  EXPECT_EQ(wire_size_by_visit(MsgType::kStatusRequest), StatusRequest::kWireSize);
  EXPECT_EQ(wire_size_by_visit(MsgType::kStatusReply), StatusReply::kWireSize);
  EXPECT_EQ(wire_size_by_visit(MsgType::kHello), Hello::kWireSize);
  EXPECT_EQ(wire_size_by_visit(MsgType::kCapabilities), Capabilities::kWireSize);
  EXPECT_EQ(wire_size_by_visit(MsgType::kVersionRefused), VersionRefused::kWireSize);
}

TEST(Protocol, TriggerMatchesFixtureBytes) {
  // Given the TRIGGER of PROTOCOL.md's example: seq 0x01020304, t_send
  // 0x1122334455667788 ns, preset 7.
  Bytes want = header_bytes(1, 16, 0x01020304);
  const Bytes payload{0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11, 7, 0, 0, 0, 0, 0, 0, 0};
  want.insert(want.end(), payload.begin(), payload.end());
  Trigger t;
  t.t_send_ns = 0x1122334455667788;
  t.preset_id = 7;
  // When encoded, then it is those bytes, and they decode back.
  EXPECT_EQ(encoded(0x01020304, t), want);
  Header h;
  Trigger back;
  ASSERT_EQ(decode(want, &h, &back), DecodeStatus::kOk);
  EXPECT_EQ(h.seq, 0x01020304u);
  EXPECT_EQ(back.t_send_ns, 0x1122334455667788);
  EXPECT_EQ(back.preset_id, 7);
}

TEST(Protocol, VersionRefusalAnswersAnotherMajorWithFixtureBytes) {
  // Given a major-2 datagram (its header is all a 1.x sensor may read) ...
  Bytes v2{'S',  'T',  'R',  'K',  2, 3, 1, 0, 20, 0, 4, 0,
           0xFE, 0xFF, 0xFF, 0xFF, 0, 0, 0, 0, 9,  9, 9, 9};
  Packet p;
  ASSERT_EQ(parse_packet(v2, &p), DecodeStatus::kBadMajor);
  std::uint32_t seq = 0;
  VersionRefused v;
  ASSERT_TRUE(version_refusal_for(v2, &seq, &v));
  // ... the refusal echoes its seq, names its version and type and the
  // sensor's version, in the bytes PROTOCOL.md gives.
  Bytes want = header_bytes(9, 8, 0xFFFFFFFE);
  const Bytes payload{2, 3, 1, kVersionMajor, kVersionMinor, 0, 0, 0};
  want.insert(want.end(), payload.begin(), payload.end());
  EXPECT_EQ(encoded(seq, v), want);
  VersionRefused back;
  ASSERT_EQ(decode(want, nullptr, &back), DecodeStatus::kOk);
  EXPECT_EQ(back.received_major, 2);
  EXPECT_EQ(back.received_minor, 3);
  EXPECT_EQ(back.sensor_major, kVersionMajor);
  // Not a refusal case: our own major, no magic, shorter than a header.
  EXPECT_FALSE(version_refusal_for(header_bytes(1, 0, 1), &seq, &v));
  Bytes nomagic = v2;
  nomagic[0] = 'X';
  EXPECT_FALSE(version_refusal_for(nomagic, &seq, &v));
  EXPECT_FALSE(version_refusal_for(Bytes(v2.begin(), v2.begin() + 15), &seq, &v));
}

TEST(Protocol, ResultFieldOffsetsMatchFixture) {
  Result r;
  r.t_send_ns = -5;
  r.t_rx_ns = 1000;
  r.t_tx_ns = 2000;
  r.frame = 42;
  r.start_offset_ns = 12345;
  r.seam_offset_ns = 1750000;
  r.missed_triggers = 3;
  r.status = static_cast<std::uint8_t>(ResultStatus::kBusy);
  r.joint = 2;
  r.clock_state = 1;
  r.timestamp_source = 1;
  r.p_S_mm = {0.5, -1.25, 2.0};
  r.alpha_rad = 0.1;
  r.gap_mm = 0.2;
  r.mismatch_mm = -0.3;
  r.width_mm = 4.0;
  r.quality = 0.9;
  r.column_px = 255.5;
  r.roi_x = 1;
  r.roi_y = 2;
  r.roi_width = 512;
  r.roi_height = 32;
  r.preset_id = 9;
  Bytes want = header_bytes(2, 144, 77);
  le<std::int64_t>(want, -5);
  le<std::int64_t>(want, 1000);
  le<std::int64_t>(want, 2000);
  le<std::uint64_t>(want, 42);
  le<std::int64_t>(want, 12345);
  le<std::int64_t>(want, 1750000);
  le<std::uint32_t>(want, 3);
  want.insert(want.end(), {16, 2, 1, 1});
  for (double v : {0.5, -1.25, 2.0, 0.1, 0.2, -0.3, 4.0, 0.9, 255.5}) le<double>(want, v);
  for (std::uint16_t v : {1, 2, 512, 32, 9, 0}) le<std::uint16_t>(want, v);
  le<std::uint32_t>(want, 0);
  ASSERT_EQ(want.size(), kHeaderSize + Result::kWireSize);
  EXPECT_EQ(encoded(77, r), want);
  Result back;
  ASSERT_EQ(decode(want, nullptr, &back), DecodeStatus::kOk);
  EXPECT_EQ(back.seam_offset_ns, 1750000);
  EXPECT_EQ(back.p_S_mm[1], -1.25);
  EXPECT_EQ(back.column_px, 255.5);
  EXPECT_EQ(back.roi_height, 32);
}

TEST(Protocol, ConfigAndAckRoundTrip) {
  Config c;
  c.mask = kConfigRoi | kConfigJoint;
  c.roi_x = 0;
  c.roi_y = 112;
  c.roi_width = 512;
  c.roi_height = 32;
  c.joint = 3;
  const Bytes bytes = encoded(5, c);
  ASSERT_EQ(bytes.size(), kHeaderSize + Config::kWireSize);
  // mask at payload offset 0, ROI at 16..23, joint at 24 (PROTOCOL.md).
  EXPECT_EQ(bytes[kHeaderSize + 0], 0x05);
  EXPECT_EQ(bytes[kHeaderSize + 18], 112);
  EXPECT_EQ(bytes[kHeaderSize + 21], 2);  // 512 = 0x0200
  EXPECT_EQ(bytes[kHeaderSize + 24], 3);
  Config back;
  ASSERT_EQ(decode(bytes, nullptr, &back), DecodeStatus::kOk);
  EXPECT_EQ(back.roi_height, 32);

  ConfigAck a;
  a.first_frame = 5001;
  a.applied_mask = c.mask;
  a.status = static_cast<std::uint8_t>(ConfigStatus::kBadRoi);
  set_text(a.reason, "roi.width: 600 > image width 512");
  const Bytes ab = encoded(5, a);
  EXPECT_EQ(ab[kHeaderSize + 12], 1);  // status
  EXPECT_EQ(ab[kHeaderSize + 16], 'r');
  ConfigAck aback;
  ASSERT_EQ(decode(ab, nullptr, &aback), DecodeStatus::kOk);
  EXPECT_EQ(aback.first_frame, 5001u);
  EXPECT_EQ(get_text(aback.reason), "roi.width: 600 > image width 512");
}

TEST(Protocol, ReasonTextIsTruncatedAndTerminated) {
  ConfigAck a;
  set_text(a.reason, std::string(200, 'x'));
  EXPECT_EQ(get_text(a.reason).size(), kReasonSize - 1);
}

TEST(Protocol, StatusHelloCapabilitiesRoundTrip) {
  StatusReply s;
  s.t_send_ns = 99;
  s.counters[static_cast<std::size_t>(Counter::kDropBadMagic)] = 17;
  s.counters[kCounterSlots - 1] = 0xFFFFFFFFFFull;
  s.rx_to_start_p99_ns = 21000;
  s.latency_window = 1024;
  StatusReply sb;
  ASSERT_EQ(decode(encoded(1, s), nullptr, &sb), DecodeStatus::kOk);
  EXPECT_EQ(sb.counters[static_cast<std::size_t>(Counter::kDropBadMagic)], 17u);
  EXPECT_EQ(sb.counters[kCounterSlots - 1], 0xFFFFFFFFFFull);
  EXPECT_EQ(sb.rx_to_start_p99_ns, 21000);
  EXPECT_EQ(sb.latency_window, 1024u);

  Hello h;
  h.t_send_ns = 3;
  Hello hb;
  ASSERT_EQ(decode(encoded(2, h), nullptr, &hb), DecodeStatus::kOk);
  EXPECT_EQ(hb.client_major, kVersionMajor);

  Capabilities c;
  c.image_width = 512;
  c.image_height = 256;
  c.joint_mask = 0xF;
  c.exposure_max_ns = 10'000'000;
  set_text(c.sensor_id, "sim-0001");
  const Bytes cb = encoded(2, c);
  // image_width at payload offset 24 (PROTOCOL.md).
  EXPECT_EQ(cb[kHeaderSize + 24], 0x00);
  EXPECT_EQ(cb[kHeaderSize + 25], 0x02);
  Capabilities cback;
  ASSERT_EQ(decode(cb, nullptr, &cback), DecodeStatus::kOk);
  EXPECT_EQ(get_text(cback.sensor_id), "sim-0001");
  EXPECT_EQ(cback.exposure_max_ns, 10'000'000);
}

// ---- strict validation ----

Bytes valid_trigger() {
  Trigger t;
  t.t_send_ns = 1;
  return encoded(1, t);
}

TEST(ProtocolValidation, TruncatedHeaderAndPayload) {
  Packet p;
  const Bytes good = valid_trigger();
  for (std::size_t n = 0; n < good.size(); ++n) {
    const Bytes cut(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(n));
    EXPECT_EQ(parse_packet(cut, &p), DecodeStatus::kTruncated) << "length " << n;
  }
  EXPECT_EQ(parse_packet(good, &p), DecodeStatus::kOk);
}

TEST(ProtocolValidation, Oversized) {
  Bytes big = valid_trigger();
  big.resize(kMaxDatagramSize + 1);
  Packet p;
  EXPECT_EQ(parse_packet(big, &p), DecodeStatus::kOversized);
}

TEST(ProtocolValidation, TrailingBytesAreRefused) {
  Bytes b = valid_trigger();
  b.push_back(0);
  Packet p;
  EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kBadLength);
}

TEST(ProtocolValidation, WrongMagicMajorType) {
  Packet p;
  Bytes b = valid_trigger();
  b[0] = 'X';
  EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kBadMagic);
  b = valid_trigger();
  b[4] = 2;
  EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kBadMajor);
  b = valid_trigger();
  b[6] = 0;
  EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kUnknownType);
  b[6] = 10;
  EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kUnknownType);
}

TEST(ProtocolValidation, ShortPayloadForItsTypeIsBadLength) {
  // A header that says TRIGGER with an 8-byte payload is consistent but
  // shorter than TRIGGER's 1.0 layout.
  Bytes b = header_bytes(1, 8, 1);
  b.resize(b.size() + 8, 0);
  Trigger t;
  EXPECT_EQ(decode(b, nullptr, &t), DecodeStatus::kBadLength);
}

TEST(ProtocolValidation, HeaderShorterThan16IsBadLength) {
  Bytes b = valid_trigger();
  b[8] = 12;  // header_len 12
  b[10] = 20;
  Packet p;
  EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kBadLength);
}

TEST(ProtocolValidation, NewerMinorWithLongerHeaderAndPayloadIsRead) {
  // Given a 1.3 sender whose header has 4 more bytes and whose TRIGGER has 8
  // more: the 1.0 receiver reads the prefixes it knows.
  Bytes b{'S', 'T', 'R', 'K', 1, 3, 1, 0x80, 20, 0, 24, 0, 9, 0, 0, 0, 0xAA, 0xBB, 0xCC, 0xDD};
  le<std::int64_t>(b, 123456789);
  le<std::uint16_t>(b, 2);
  b.resize(b.size() + 6 + 8, 0xEE);
  Header h;
  Trigger t;
  ASSERT_EQ(decode(b, &h, &t), DecodeStatus::kOk);
  EXPECT_EQ(h.version_minor, 3);
  EXPECT_EQ(h.seq, 9u);
  EXPECT_EQ(t.t_send_ns, 123456789);
  EXPECT_EQ(t.preset_id, 2);
}

TEST(ProtocolValidation, UnknownResultStatusIsBadField) {
  Result r;
  r.status = 4;
  Bytes b = encoded(1, r);
  Result back;
  EXPECT_EQ(decode(b, nullptr, &back), DecodeStatus::kOk);
  b[kHeaderSize + 52] = 5;  // status byte: 5 is not a status
  EXPECT_EQ(decode(b, nullptr, &back), DecodeStatus::kBadField);
}

TEST(ProtocolValidation, WrongTypeForDecoder) {
  Result r;
  EXPECT_EQ(decode(valid_trigger(), nullptr, &r), DecodeStatus::kWrongType);
}

TEST(ProtocolValidation, RandomBytesNeverDecodeAsTrigger) {
  // Deterministic pseudo-random datagrams of every length up to 64 bytes:
  // none passes (the magic alone rules out all but 2^-32 of them).
  std::uint64_t state = 0x9E3779B97F4A7C15ull;
  int accepted = 0;
  for (int i = 0; i < 20000; ++i) {
    Bytes b(static_cast<std::size_t>(i % 65));
    for (auto& x : b) {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      x = static_cast<std::uint8_t>(state >> 56);
    }
    Packet p;
    if (parse_packet(b, &p) == DecodeStatus::kOk) ++accepted;
  }
  EXPECT_EQ(accepted, 0);
}

// PROTOCOL.md's order: frozen bytes first (prefix, magic, major), then the
// 1.x lengths, then the type, then direction and the type's layout.
TEST(ProtocolValidation, FrozenBytesAreCheckedBeforeTheLengthFields) {
  Packet p;
  // No magic, payload_len far past the end: bad magic, not truncated.
  Bytes b = header_bytes(1, 1000, 1);
  b[0] = 'X';
  EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kBadMagic);
  // Another major with header_len 4 (bytes 8-11 mean nothing there): bad major.
  b = header_bytes(1, 16, 1);
  b[4] = 2;
  b[8] = 4;
  EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kBadMajor);
  // Lengths before the type: an unknown type that is also truncated is truncated.
  b = header_bytes(42, 100, 1);
  EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kTruncated);
  b = header_bytes(42, 0, 1);
  b[8] = 0;  // header_len 0
  EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kBadLength);
  b = header_bytes(42, 0, 1);
  b.push_back(0);
  EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kBadLength);
  EXPECT_EQ(parse_packet(header_bytes(42, 0, 1), &p), DecodeStatus::kUnknownType);
}

TEST(ProtocolValidation, DirectionComesBeforeThePayloadLayout) {
  Packet p;
  // A RESULT with an 8-byte payload sent to the sensor: wrong direction.
  Bytes b = header_bytes(2, 8, 1);
  b.resize(b.size() + 8, 0);
  EXPECT_EQ(parse_request(b, &p), DecodeStatus::kWrongDirection);
  // ... and bad length to a client.
  EXPECT_EQ(parse_reply(b, &p), DecodeStatus::kBadLength);
  // A TRIGGER with an 8-byte payload: bad length to the sensor, wrong
  // direction to a client.
  b = header_bytes(1, 8, 1);
  b.resize(b.size() + 8, 0);
  EXPECT_EQ(parse_request(b, &p), DecodeStatus::kBadLength);
  EXPECT_EQ(parse_reply(b, &p), DecodeStatus::kWrongDirection);
  for (std::uint8_t t = 1; t <= 9; ++t) {
    const bool request = t == 1 || t == 3 || t == 5 || t == 7;
    EXPECT_EQ(is_request_type(static_cast<MsgType>(t)), request) << int{t};
    Bytes full = header_bytes(t, static_cast<std::uint16_t>(min_payload_size(MsgType{t})), 1);
    full.resize(full.size() + min_payload_size(MsgType{t}), 0);
    EXPECT_EQ(parse_request(full, &p), request ? DecodeStatus::kOk : DecodeStatus::kWrongDirection)
        << int{t};
  }
  // Earlier failures come through unchanged.
  EXPECT_EQ(parse_request(Bytes(15, 0), &p), DecodeStatus::kTruncated);
  EXPECT_EQ(parse_reply(Bytes(16, 0), &p), DecodeStatus::kBadMagic);
}

TEST(ProtocolValidation, AClientRefusesAnUnknownEnumAsBadField) {
  Result r;
  Bytes b = encoded(1, r);
  b[kHeaderSize + 53] = 4;  // joint 4: not a joint type
  Packet p;
  ASSERT_EQ(parse_reply(b, &p), DecodeStatus::kOk);
  EXPECT_EQ(decode_payload(p, &r), DecodeStatus::kBadField);
}

TEST(Protocol, VersionRefusedIsNeverLargerThanTheDatagramItAnswers) {
  // 16..23-byte datagrams of another major: refused, not answered.
  std::uint32_t seq = 0;
  VersionRefused v;
  for (std::size_t n = kHeaderSize; n < kHeaderSize + VersionRefused::kWireSize; ++n) {
    Bytes b = header_bytes(1, static_cast<std::uint16_t>(n - kHeaderSize), 5);
    b[4] = 2;
    b.resize(n, 0);
    Packet p;
    EXPECT_EQ(parse_packet(b, &p), DecodeStatus::kBadMajor) << n;
    EXPECT_FALSE(version_refusal_for(b, &seq, &v)) << n;
  }
  Bytes b = header_bytes(1, 8, 5);
  b[4] = 0;
  b.resize(kHeaderSize + 8, 0);
  ASSERT_TRUE(version_refusal_for(b, &seq, &v));
  EXPECT_EQ(encoded(seq, v).size(), b.size());
  EXPECT_EQ(v.received_major, 0);
  // Longer than any datagram: no answer either.
  b.resize(kMaxDatagramSize + 1, 0);
  EXPECT_FALSE(version_refusal_for(b, &seq, &v));
}

// ---- sequence numbers ----

TEST(Seq, DistanceAndOrderAcrossTheWrap) {
  constexpr std::uint32_t kNearWrap = 0xFFFFFFF0u;
  EXPECT_EQ(seq_distance(kNearWrap + 20u, kNearWrap), 20);  // 0x00000004 after 0xFFFFFFF0
  EXPECT_TRUE(seq_newer(3u, 0xFFFFFFFEu));
  EXPECT_FALSE(seq_newer(0xFFFFFFFEu, 3u));
  EXPECT_EQ(seq_distance(0xFFFFFFFEu, 3u), -5);
  EXPECT_FALSE(seq_newer(7u, 7u));
  // A run of 100 consecutive seqs starting near the wrap is strictly ordered.
  std::uint32_t prev = kNearWrap;
  for (int i = 1; i < 100; ++i) {
    const std::uint32_t s = kNearWrap + static_cast<std::uint32_t>(i);
    EXPECT_TRUE(seq_newer(s, prev));
    EXPECT_EQ(seq_distance(s, prev), 1);
    prev = s;
  }
}

TEST(Seq, WrapsInTheHeader) {
  Trigger t;
  const Bytes b = encoded(0xFFFFFFFFu, t);
  EXPECT_EQ(b[12], 0xFF);
  EXPECT_EQ(b[15], 0xFF);
  Header h;
  ASSERT_EQ(decode(b, &h, &t), DecodeStatus::kOk);
  EXPECT_EQ(h.seq + 1u, 0u);
}

}  // namespace
}  // namespace seamtrack::net
