// net/PROTOCOL.md "Validation", row by row, against the real daemon over
// loopback: one datagram per row, built byte by byte from the spec (not with
// the codec), and the STATUS counters an independent client reads before and
// after it. Each row names the one counter it must raise (every other drop
// counter must stay put) and the answer, if any, it must get. Then the points
// PROTOCOL.md decides beyond the table: sequence bookkeeping (first trigger,
// stale and replayed triggers, missed_triggers wrapping), frame-less RESULTs,
// STATUS counting its own request, CONFIG_ACK timing.
//
// Step 2 (drop_wrong_interface) needs a second network interface; it is
// exercised by firmware_netns_tests (tests/firmware/netns_test.cpp), which
// makes its own network namespaces.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "../firmware/test_support.hpp"
#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/net/protocol.hpp"
#include "seamtrack/net/udp.hpp"

namespace seamtrack::firmware::test {
namespace {

using net::Counter;
using Bytes = std::vector<std::uint8_t>;

// ---- datagrams from the spec's byte layouts ----

template <class T>
void le(Bytes& b, T v) {
  std::uint64_t u = 0;
  std::memcpy(&u, &v, sizeof(T));
  for (std::size_t i = 0; i < sizeof(T); ++i) b.push_back(static_cast<std::uint8_t>(u >> (8 * i)));
}

struct Hdr {
  std::uint8_t magic0 = 'S';
  std::uint8_t major = 1;
  std::uint8_t minor = 0;
  std::uint8_t type = 1;
  std::uint8_t flags = 0;
  std::uint16_t header_len = 16;
  std::uint16_t payload_len = 0;
  std::uint32_t seq = 0;
};

Bytes header(const Hdr& h) {
  Bytes b{h.magic0, 'T', 'R', 'K', h.major, h.minor, h.type, h.flags};
  le(b, h.header_len);
  le(b, h.payload_len);
  le(b, h.seq);
  return b;
}

// A datagram: the header (payload_len = payload.size() unless given) + payload.
Bytes datagram(Hdr h, const Bytes& payload, bool set_len = true) {
  if (set_len) h.payload_len = static_cast<std::uint16_t>(payload.size());
  Bytes b = header(h);
  if (h.header_len > b.size()) b.resize(h.header_len, 0);  // a newer minor's longer header
  b.insert(b.end(), payload.begin(), payload.end());
  return b;
}

Bytes trigger_payload(std::int64_t t_send, std::uint16_t preset = 0) {
  Bytes p;
  le(p, t_send);
  le(p, preset);
  le<std::uint16_t>(p, 0);
  le<std::uint32_t>(p, 0);
  return p;
}

Bytes zeros(std::size_t n) {
  return Bytes(n, 0);
}

// ---- the robot side ----

class Robot {
 public:
  Robot(std::uint32_t ip, std::uint16_t sensor_port) : target_{kLoopback, sensor_port}, batch_(1) {
    net::UdpOptions o;
    o.bind_address = net::SocketAddress{ip, 0}.to_string();
    o.bind_address.resize(o.bind_address.find(':'));
    std::string err;
    ep_ = net::UdpEndpoint::open(o, &err);
    if (!ep_) throw std::runtime_error("test robot: " + err);
  }
  bool send(const Bytes& b) { return ep_->send_to(target_, b); }
  std::optional<Bytes> receive(Nanos timeout = kReplyTimeoutNs) {
    if (ep_->receive_for(std::span<net::RxDatagram>(batch_.data(), 1), timeout) != 1)
      return std::nullopt;
    const auto v = batch_[0].bytes();
    return Bytes(v.begin(), v.end());
  }
  // The STATUS counters, through the wire (what an independent client sees).
  std::optional<net::StatusReply> status(std::uint32_t seq) {
    Bytes p;
    le<std::int64_t>(p, 77);
    if (!send(datagram(Hdr{.type = 5, .seq = seq}, p))) return std::nullopt;
    const auto r = receive();
    if (!r) return std::nullopt;
    net::StatusReply s;
    if (net::decode(*r, nullptr, &s) != net::DecodeStatus::kOk) return std::nullopt;
    return s;
  }

 private:
  net::SocketAddress target_;
  std::unique_ptr<net::UdpEndpoint> ep_;
  std::vector<net::RxDatagram> batch_;
};

std::string still_sim_yaml() {
  return "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1]}\n"
         "realtime: {policy: off}\n"
         "vision: {tracking: {half_width_mm: 0}}\n"
         "camera:\n"
         "  backend: sim\n"
         "  roi: {x: 0, y: 112, width: 512, height: 32}\n"
         "  sim: {pace: virtual, static_content: true}\n"
         "presets:\n"
         "  - {id: 3, roi: {x: 0, y: 64, width: 512, height: 128}}\n";
}

enum class Answer { kNone, kVersionRefused, kResult, kConfigAck, kStatusReply, kCapabilities };

struct Row {
  Row(std::string n, Bytes b, Counter c, Answer a = Answer::kNone)
      : name(std::move(n)), bytes(std::move(b)), counter(c), answer(a) {}
  std::string name;
  Bytes bytes;
  Counter counter;  // the one counter this datagram raises (drop_* or the valid kind's)
  Answer answer;
};

constexpr Counter kDropCounters[] = {Counter::kDropTruncated,      Counter::kDropOversized,
                                     Counter::kDropBadMagic,       Counter::kDropBadMajor,
                                     Counter::kDropUnknownType,    Counter::kDropBadLength,
                                     Counter::kDropBadField,       Counter::kDropNotAllowed,
                                     Counter::kDropWrongInterface, Counter::kDropWrongDirection};

std::uint64_t at(const net::StatusReply& s, Counter c) {
  return s.counters[static_cast<std::size_t>(c)];
}

std::vector<Row> table() {
  std::vector<Row> rows;
  const Bytes trig = trigger_payload(1000);
  // 3: oversized, whatever else is wrong with it.
  {
    Bytes b = datagram(Hdr{.seq = 1}, trig);
    b.resize(net::kMaxDatagramSize + 1, 0);
    rows.push_back({"3 oversized trigger", b, Counter::kDropOversized});
    b[0] = 'X';
    rows.push_back({"3 oversized without magic", b, Counter::kDropOversized});
  }
  // 4: shorter than the frozen 16-byte prefix, magic or not.
  rows.push_back({"4 empty", {}, Counter::kDropTruncated});
  {
    const Bytes h = header(Hdr{.seq = 2});
    rows.push_back(
        {"4 15 bytes of a header", Bytes(h.begin(), h.begin() + 15), Counter::kDropTruncated});
    rows.push_back({"4 15 bytes without magic", Bytes(15, 0xA5), Counter::kDropTruncated});
  }
  // 5: the magic, before any length field (bytes 8-11 mean nothing without it).
  rows.push_back({"5 16 zero bytes", zeros(16), Counter::kDropBadMagic});
  rows.push_back({"5 bad magic, lengths inconsistent",
                  datagram(Hdr{.magic0 = 'X', .header_len = 16, .payload_len = 1000}, {}, false),
                  Counter::kDropBadMagic});
  // 6: another major, before the 1.x header fields; answered only when the
  // answer (24 bytes) is not larger than the datagram.
  rows.push_back({"6 major 2, 32 bytes", datagram(Hdr{.major = 2, .seq = 0xABCD}, trig),
                  Counter::kDropBadMajor, Answer::kVersionRefused});
  rows.push_back({"6 major 2, 24 bytes", datagram(Hdr{.major = 2, .seq = 0xABCE}, zeros(8)),
                  Counter::kDropBadMajor, Answer::kVersionRefused});
  rows.push_back(
      {"6 major 2, 16 bytes", header(Hdr{.major = 2, .payload_len = 0}), Counter::kDropBadMajor});
  {
    const Bytes b = datagram(Hdr{.major = 2}, zeros(7));
    rows.push_back({"6 major 2, 23 bytes", b, Counter::kDropBadMajor});
  }
  rows.push_back({"6 major 0, header_len 4 (not read)",
                  datagram(Hdr{.major = 0, .header_len = 4, .payload_len = 9}, zeros(16), false),
                  Counter::kDropBadMajor, Answer::kVersionRefused});
  // 7: header_len < 16, before the type.
  rows.push_back({"7 header_len 12",
                  datagram(Hdr{.header_len = 12, .payload_len = 20}, trig, false),
                  Counter::kDropBadLength});
  rows.push_back({"7 header_len 0, unknown type",
                  datagram(Hdr{.type = 42, .header_len = 0, .payload_len = 32}, trig, false),
                  Counter::kDropBadLength});
  // 8: shorter than header_len + payload_len, before the type.
  rows.push_back({"8 trigger missing 8 payload bytes",
                  datagram(Hdr{.payload_len = 16}, zeros(8), false), Counter::kDropTruncated});
  rows.push_back({"8 unknown type, truncated",
                  datagram(Hdr{.type = 42, .payload_len = 100}, zeros(8), false),
                  Counter::kDropTruncated});
  // 9: trailing bytes.
  {
    Bytes b = datagram(Hdr{.seq = 3}, trig);
    b.push_back(0);
    rows.push_back({"9 trigger + 1 trailing byte", b, Counter::kDropBadLength});
  }
  // 10: unknown type.
  for (std::uint8_t t : {0, 10, 255}) {
    rows.push_back({"10 type " + std::to_string(t), datagram(Hdr{.type = t}, trig),
                    Counter::kDropUnknownType});
  }
  // 11: sensor -> robot types, whatever their payload.
  for (std::uint8_t t : {2, 4, 6, 8, 9}) {
    rows.push_back({"11 type " + std::to_string(t) + ", full payload",
                    datagram(Hdr{.type = t}, zeros(net::min_payload_size(net::MsgType{t}))),
                    Counter::kDropWrongDirection});
  }
  rows.push_back({"11 RESULT with an 8-byte payload", datagram(Hdr{.type = 2}, zeros(8)),
                  Counter::kDropWrongDirection});
  // 12: payload shorter than the type's 1.0 layout.
  rows.push_back(
      {"12 TRIGGER payload 8", datagram(Hdr{.type = 1}, zeros(8)), Counter::kDropBadLength});
  rows.push_back(
      {"12 CONFIG payload 31", datagram(Hdr{.type = 3}, zeros(31)), Counter::kDropBadLength});
  rows.push_back(
      {"12 STATUS_REQUEST payload 0", datagram(Hdr{.type = 5}, {}), Counter::kDropBadLength});
  rows.push_back(
      {"12 HELLO payload 15", datagram(Hdr{.type = 7}, zeros(15)), Counter::kDropBadLength});
  // Valid datagrams: the counter of their kind, and their answer.
  rows.push_back({"valid TRIGGER", datagram(Hdr{.type = 1, .seq = 10}, trig), Counter::kTriggersRx,
                  Answer::kResult});
  {
    // A newer minor: longer header and payload, flags and reserved set.
    Bytes p = trigger_payload(1001);
    p[10] = 0xEE;
    p.resize(p.size() + 8, 0xEE);
    rows.push_back(
        {"valid TRIGGER 1.3, longer header and payload, flags",
         datagram(Hdr{.minor = 3, .type = 1, .flags = 0x80, .header_len = 20, .seq = 11}, p),
         Counter::kTriggersRx, Answer::kResult});
  }
  rows.push_back({"valid CONFIG (mask 0: refused with an ACK)",
                  datagram(Hdr{.type = 3, .seq = 12}, zeros(32)), Counter::kConfigRx,
                  Answer::kConfigAck});
  {
    Bytes p;
    le<std::int64_t>(p, 5);
    rows.push_back({"valid STATUS_REQUEST", datagram(Hdr{.type = 5, .seq = 13}, p),
                    Counter::kStatusRx, Answer::kStatusReply});
  }
  {
    Bytes p;
    le<std::int64_t>(p, 6);
    p.push_back(7);  // client_major 7: answered whatever it says
    p.resize(16, 0);
    rows.push_back({"valid HELLO, client_major 7", datagram(Hdr{.type = 7, .seq = 14}, p),
                    Counter::kHelloRx, Answer::kCapabilities});
  }
  return rows;
}

class ValidationTable : public ::testing::Test {
 protected:
  void SetUp() override {
    daemon_ = std::make_unique<Daemon>(config_from_yaml(still_sim_yaml()));
    daemon_->start();
    robot_ = std::make_unique<Robot>(kLoopback, daemon_->local_address().port);
  }
  void TearDown() override { daemon_->stop(); }
  std::unique_ptr<Daemon> daemon_;
  std::unique_ptr<Robot> robot_;
};

TEST_F(ValidationTable, EveryRowRaisesItsCounterAndGetsItsAnswer) {
  std::uint32_t fence = 1000;
  for (const Row& row : table()) {
    SCOPED_TRACE(row.name);
    const auto before = robot_->status(fence++);
    ASSERT_TRUE(before);
    ASSERT_TRUE(robot_->send(row.bytes));
    std::optional<Bytes> answer;
    if (row.answer != Answer::kNone) {
      answer = robot_->receive();
      ASSERT_TRUE(answer) << "no answer";
    }
    // The next STATUS_REPLY comes after the row's datagram was handled (one
    // trigger thread reads in order); nothing else may arrive before it.
    const auto after = robot_->status(fence++);
    ASSERT_TRUE(after) << "another datagram came before the STATUS_REPLY";
    // The row's counter +1; every other drop counter unchanged; the reply
    // counts its own request (datagrams_rx: the row + the request).
    const std::uint64_t status_extra = row.counter == Counter::kStatusRx ? 1 : 0;
    EXPECT_EQ(at(*after, row.counter) - at(*before, row.counter), 1 + status_extra)
        << net::to_string(row.counter);
    for (Counter c : kDropCounters) {
      if (c != row.counter) {
        EXPECT_EQ(at(*after, c), at(*before, c)) << net::to_string(c);
      }
    }
    EXPECT_EQ(at(*after, Counter::kDatagramsRx) - at(*before, Counter::kDatagramsRx), 2u);
    EXPECT_EQ(at(*after, Counter::kStatusRx) - at(*before, Counter::kStatusRx), 1u + status_extra);

    if (!answer) continue;
    net::Packet p;
    ASSERT_EQ(net::parse_reply(*answer, &p), net::DecodeStatus::kOk);
    switch (row.answer) {
      case Answer::kVersionRefused: {
        // Never larger than the datagram it answers; the frozen layout.
        EXPECT_EQ(answer->size(), 24u);
        EXPECT_LE(answer->size(), row.bytes.size());
        EXPECT_EQ(p.type(), net::MsgType::kVersionRefused);
        EXPECT_EQ(p.header.seq,
                  static_cast<std::uint32_t>(row.bytes[12] | row.bytes[13] << 8 |
                                             row.bytes[14] << 16 | row.bytes[15] << 24));
        EXPECT_EQ((*answer)[16], row.bytes[4]);  // received_major
        EXPECT_EQ((*answer)[17], row.bytes[5]);  // received_minor
        EXPECT_EQ((*answer)[18], row.bytes[6]);  // received_type
        EXPECT_EQ((*answer)[19], net::kVersionMajor);
        break;
      }
      case Answer::kResult:
        // (results_tx is not checked: it is counted after the send, so a
        // STATUS read right after the RESULT may not include it yet.)
        EXPECT_EQ(p.type(), net::MsgType::kResult);
        break;
      case Answer::kConfigAck: {
        net::ConfigAck a;
        ASSERT_EQ(net::decode_payload(p, &a), net::DecodeStatus::kOk);
        EXPECT_EQ(a.status, static_cast<std::uint8_t>(net::ConfigStatus::kEmpty));
        EXPECT_EQ(at(*after, Counter::kConfigRefused) - at(*before, Counter::kConfigRefused), 1u);
        break;
      }
      case Answer::kStatusReply:
        EXPECT_EQ(p.type(), net::MsgType::kStatusReply);
        break;
      case Answer::kCapabilities:
        EXPECT_EQ(p.type(), net::MsgType::kCapabilities);
        break;
      case Answer::kNone:
        break;
    }
  }
}

TEST_F(ValidationTable, Step1ForeignSourcesAreCountedAndNeverAnswered) {
  Robot foreign(kForeign, daemon_->local_address().port);
  const auto before = robot_->status(1);
  ASSERT_TRUE(before);
  ASSERT_TRUE(foreign.send(datagram(Hdr{.seq = 1}, trigger_payload(1))));
  ASSERT_TRUE(foreign.send(datagram(Hdr{.major = 2, .seq = 2}, trigger_payload(1))));  // no refusal
  ASSERT_TRUE(foreign.send(zeros(3)));
  const auto after = robot_->status(2);
  ASSERT_TRUE(after);
  EXPECT_EQ(at(*after, Counter::kDropNotAllowed) - at(*before, Counter::kDropNotAllowed), 3u);
  EXPECT_EQ(at(*after, Counter::kDropBadMajor), at(*before, Counter::kDropBadMajor));
  EXPECT_EQ(at(*after, Counter::kDropTruncated), at(*before, Counter::kDropTruncated));
  EXPECT_EQ(at(*after, Counter::kTriggersRx), at(*before, Counter::kTriggersRx));
  constexpr Nanos kNoAnswerWaitNs = 200 * kNanosPerMilli;
  EXPECT_FALSE(foreign.receive(kNoAnswerWaitNs));
}

// Sends a TRIGGER and returns its RESULT (or nullopt).
std::optional<net::Result> trigger(Robot& r, std::uint32_t seq, std::int64_t t_send,
                                   std::uint16_t preset = 0) {
  if (!r.send(datagram(Hdr{.type = 1, .seq = seq}, trigger_payload(t_send, preset))))
    return std::nullopt;
  const auto b = r.receive();
  if (!b) return std::nullopt;
  net::Header h;
  net::Result res;
  if (net::decode(*b, &h, &res) != net::DecodeStatus::kOk || h.seq != seq) return std::nullopt;
  return res;
}

TEST_F(ValidationTable, FirstTriggerIsNeitherGapNorStaleAndReplaysAreMeasured) {
  // The first trigger, far from 0: no gap, not stale.
  auto r = trigger(*robot_, 0x80000000u, 1);
  ASSERT_TRUE(r);
  auto s = robot_->status(1);
  ASSERT_TRUE(s);
  EXPECT_EQ(at(*s, Counter::kSeqGaps), 0u);
  EXPECT_EQ(at(*s, Counter::kSeqStale), 0u);
  EXPECT_EQ(r->missed_triggers, 0u);
  // The same seq again (a replay): stale, and measured like any trigger.
  const auto replay = trigger(*robot_, 0x80000000u, 2);
  ASSERT_TRUE(replay);
  EXPECT_EQ(replay->t_send_ns, 2);
  EXPECT_GT(replay->frame, r->frame);
  EXPECT_EQ(replay->status, static_cast<std::uint8_t>(net::ResultStatus::kOk));
  // An older seq: stale too, measured; the newest stays.
  const auto older = trigger(*robot_, 0x7FFFFFF0u, 3);
  ASSERT_TRUE(older);
  EXPECT_GT(older->frame, replay->frame);
  // An unknown preset 5 ahead of the newest: a valid trigger in the
  // bookkeeping (4 missing), answered bad_preset, frame-less.
  const auto bad = trigger(*robot_, 0x80000005u, 4, 999);
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, static_cast<std::uint8_t>(net::ResultStatus::kBadPreset));
  EXPECT_EQ(bad->frame, 0u);
  EXPECT_EQ(bad->preset_id, 999);  // the unknown id, echoed
  EXPECT_EQ(bad->roi_x, 0);        // frame-less: no ROI, no joint, no start
  EXPECT_EQ(bad->roi_y, 0);
  EXPECT_EQ(bad->roi_width, 0);
  EXPECT_EQ(bad->roi_height, 0);
  EXPECT_EQ(bad->joint, 0);
  EXPECT_EQ(bad->start_offset_ns, 0);
  EXPECT_EQ(bad->seam_offset_ns, 0);
  EXPECT_TRUE(std::isnan(bad->p_S_mm[1]));
  EXPECT_EQ(bad->missed_triggers, 4u);
  s = robot_->status(2);
  ASSERT_TRUE(s);
  EXPECT_EQ(at(*s, Counter::kSeqStale), 2u);
  EXPECT_EQ(at(*s, Counter::kSeqGaps), 4u);
  EXPECT_EQ(at(*s, Counter::kTriggersRx), 4u);
  // A frame's RESULT carries the frame's ROI.
  ASSERT_TRUE(r);
  EXPECT_EQ(r->roi_y, 112);
  EXPECT_EQ(r->roi_height, 32);
}

TEST_F(ValidationTable, MissedTriggersIsTheLow32BitsOfTheSum) {
  // Gaps of 2^31 - 2 twice, then 5: seq_gaps = 2^32 + 1 (u64 in STATUS),
  // missed_triggers (u32) wraps to 1.
  ASSERT_TRUE(trigger(*robot_, 0u, 1));
  ASSERT_TRUE(trigger(*robot_, 0x7FFFFFFFu, 2));
  const auto r3 = trigger(*robot_, 0xFFFFFFFEu, 3);
  ASSERT_TRUE(r3);
  EXPECT_EQ(r3->missed_triggers, 0xFFFFFFFCu);
  const auto r4 = trigger(*robot_, 4u, 4);  // across the wrap: 0xFFFFFFFF, 0, 1, 2, 3 missing
  ASSERT_TRUE(r4);
  EXPECT_EQ(r4->missed_triggers, 1u);
  const auto s = robot_->status(1);
  ASSERT_TRUE(s);
  EXPECT_EQ(at(*s, Counter::kSeqGaps), 0x100000001u);
  EXPECT_EQ(at(*s, Counter::kSeqStale), 0u);
}

TEST_F(ValidationTable, AppliedConfigAckComesBeforeTheFirstFrameThatUsesIt) {
  ASSERT_TRUE(trigger(*robot_, 1, 1));  // frame 1 at the start ROI
  Bytes c;
  le<std::uint32_t>(c, net::kConfigRoi);
  le<std::uint32_t>(c, 0);
  le<std::int64_t>(c, 0);
  for (std::uint16_t v : {0, 96, 512, 64}) le(c, v);  // x, y, width, height
  c.resize(32, 0);
  ASSERT_TRUE(robot_->send(datagram(Hdr{.type = 3, .seq = 50}, c)));
  const auto ack_bytes = robot_->receive();
  ASSERT_TRUE(ack_bytes);
  net::Header h;
  net::ConfigAck ack;
  ASSERT_EQ(net::decode(*ack_bytes, &h, &ack), net::DecodeStatus::kOk);
  EXPECT_EQ(h.seq, 50u);
  EXPECT_EQ(ack.status, static_cast<std::uint8_t>(net::ConfigStatus::kApplied))
      << net::get_text(ack.reason);
  EXPECT_EQ(ack.applied_mask, net::kConfigRoi);
  EXPECT_EQ(ack.first_frame, 2u);  // the next frame started
  // The trigger after the ACK: not BUSY, its frame uses the new ROI.
  const auto r = trigger(*robot_, 2, 2);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, static_cast<std::uint8_t>(net::ResultStatus::kOk));
  EXPECT_GE(r->frame, ack.first_frame);
  EXPECT_EQ(r->roi_y, 96);
  EXPECT_EQ(r->roi_height, 64);
}

}  // namespace
}  // namespace seamtrack::firmware::test
