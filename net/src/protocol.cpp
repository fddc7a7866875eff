// Wire codec: every field is copied with explicit little-endian byte order at
// the offset PROTOCOL.md gives; the offsets come from visiting the fields in
// declaration order, and a static check per message proves that the visited
// size equals the documented wire size.
#include "seamtrack/net/protocol.hpp"

#include <bit>
#include <cstring>
#include <type_traits>

#include "seamtrack/core/seam.hpp"

namespace seamtrack::net {
namespace {

// ---- byte order ----

template <class T>
void put_le(std::uint8_t* p, T value) {
  static_assert(std::is_integral_v<T>);
  using U = std::make_unsigned_t<T>;
  U u = static_cast<U>(value);
  for (std::size_t i = 0; i < sizeof(T); ++i) {
    p[i] = static_cast<std::uint8_t>(u & 0xFFu);
    u = static_cast<U>(u >> 8);
  }
}

template <class T>
T get_le(const std::uint8_t* p) {
  static_assert(std::is_integral_v<T>);
  using U = std::make_unsigned_t<T>;
  U u = 0;
  for (std::size_t i = sizeof(T); i-- > 0;) u = static_cast<U>((u << 8) | p[i]);
  return static_cast<T>(u);
}

// Writes each visited field at the running offset.
class Writer {
 public:
  explicit Writer(std::uint8_t* p) : p_(p) {}
  template <class T>
  void operator()(const T& v) {
    if constexpr (std::is_integral_v<T>) {
      put_le(p_ + n_, v);
      n_ += sizeof(T);
    } else if constexpr (std::is_same_v<T, double>) {
      put_le(p_ + n_, std::bit_cast<std::uint64_t>(v));
      n_ += 8;
    } else {
      for (const auto& e : v) (*this)(e);  // std::array of the above
    }
  }
  std::size_t size() const { return n_; }

 private:
  std::uint8_t* p_;
  std::size_t n_ = 0;
};

class Reader {
 public:
  explicit Reader(const std::uint8_t* p) : p_(p) {}
  template <class T>
  void operator()(T& v) {
    if constexpr (std::is_integral_v<T>) {
      v = get_le<T>(p_ + n_);
      n_ += sizeof(T);
    } else if constexpr (std::is_same_v<T, double>) {
      v = std::bit_cast<double>(get_le<std::uint64_t>(p_ + n_));
      n_ += 8;
    } else {
      for (auto& e : v) (*this)(e);
    }
  }

 private:
  const std::uint8_t* p_;
  std::size_t n_ = 0;
};

// Counts bytes only (compile-time size check).
class Sizer {
 public:
  template <class T>
  constexpr void operator()(const T& v) {
    if constexpr (std::is_integral_v<T> || std::is_same_v<T, double>) {
      n_ += sizeof(T);
    } else {
      for (const auto& e : v) (*this)(e);
    }
  }
  std::size_t n_ = 0;
};

// ---- field lists, in wire order (PROTOCOL.md) ----

template <class H, class F>
constexpr void visit(H& h, F& f) requires std::is_same_v<std::remove_const_t<H>, Header> {
  f(h.magic), f(h.version_major), f(h.version_minor), f(h.type), f(h.flags), f(h.header_len),
      f(h.payload_len), f(h.seq);
}
template <class M, class F>
constexpr void visit(M& m, F& f) requires std::is_same_v<std::remove_const_t<M>, Trigger> {
  f(m.t_send_ns), f(m.preset_id), f(m.reserved0), f(m.reserved1);
}
template <class M, class F>
constexpr void visit(M& m, F& f) requires std::is_same_v<std::remove_const_t<M>, Result> {
  f(m.t_send_ns), f(m.t_rx_ns), f(m.t_tx_ns), f(m.frame), f(m.start_offset_ns), f(m.seam_offset_ns),
      f(m.missed_triggers), f(m.status), f(m.joint), f(m.clock_state), f(m.timestamp_source),
      f(m.p_S_mm), f(m.alpha_rad), f(m.gap_mm), f(m.mismatch_mm), f(m.width_mm), f(m.quality),
      f(m.column_px), f(m.roi_x), f(m.roi_y), f(m.roi_width), f(m.roi_height), f(m.preset_id),
      f(m.reserved0), f(m.reserved1);
}
template <class M, class F>
constexpr void visit(M& m, F& f) requires std::is_same_v<std::remove_const_t<M>, Config> {
  f(m.mask), f(m.reserved0), f(m.exposure_ns), f(m.roi_x), f(m.roi_y), f(m.roi_width),
      f(m.roi_height), f(m.joint), f(m.stripe_method), f(m.reserved1), f(m.reserved2);
}
template <class M, class F>
constexpr void visit(M& m, F& f) requires std::is_same_v<std::remove_const_t<M>, ConfigAck> {
  f(m.first_frame), f(m.applied_mask), f(m.status), f(m.reserved0), f(m.reserved1);
  for (auto& c : m.reason) {
    if constexpr (std::is_const_v<M>) {
      f(static_cast<std::uint8_t>(c));
    } else {
      std::uint8_t b = 0;
      f(b);
      c = static_cast<char>(b);
    }
  }
}
template <class M, class F>
constexpr void visit(M& m, F& f) requires std::is_same_v<std::remove_const_t<M>, StatusRequest> {
  f(m.t_send_ns);
}
template <class M, class F>
constexpr void visit(M& m, F& f) requires std::is_same_v<std::remove_const_t<M>, StatusReply> {
  f(m.t_send_ns), f(m.uptime_ns), f(m.frames), f(m.protocol_major), f(m.protocol_minor),
      f(m.firmware_major), f(m.firmware_minor), f(m.firmware_patch), f(m.clock_state),
      f(m.timestamp_source), f(m.camera_backend), f(m.counters), f(m.rx_to_start_p50_ns),
      f(m.rx_to_start_p99_ns), f(m.rx_to_start_max_ns), f(m.rx_to_tx_p50_ns), f(m.rx_to_tx_p99_ns),
      f(m.rx_to_tx_max_ns), f(m.latency_window), f(m.reserved0);
}
template <class M, class F>
constexpr void visit(M& m, F& f) requires std::is_same_v<std::remove_const_t<M>, Hello> {
  f(m.t_send_ns), f(m.client_major), f(m.client_minor), f(m.reserved0), f(m.reserved1);
}
template <class M, class F>
constexpr void visit(M& m, F& f) requires std::is_same_v<std::remove_const_t<M>, Capabilities> {
  f(m.t_send_ns), f(m.readout_full_frame_ns), f(m.protocol_major), f(m.protocol_minor),
      f(m.firmware_major), f(m.firmware_minor), f(m.firmware_patch), f(m.camera_backend),
      f(m.timestamp_source), f(m.clock_state), f(m.image_width), f(m.image_height), f(m.roi_x),
      f(m.roi_y), f(m.roi_width), f(m.roi_height), f(m.min_roi_width), f(m.min_roi_height),
      f(m.joint_mask), f(m.method_mask), f(m.reserved0), f(m.reserved2), f(m.exposure_min_ns),
      f(m.exposure_max_ns), f(m.exposure_ns), f(m.max_trigger_rate_hz), f(m.reserved1);
  for (auto& c : m.sensor_id) {
    if constexpr (std::is_const_v<M>) {
      f(static_cast<std::uint8_t>(c));
    } else {
      std::uint8_t b = 0;
      f(b);
      c = static_cast<char>(b);
    }
  }
}

template <class M, class F>
constexpr void visit(M& m, F& f) requires std::is_same_v<std::remove_const_t<M>, VersionRefused> {
  f(m.received_major), f(m.received_minor), f(m.received_type), f(m.sensor_major),
      f(m.sensor_minor), f(m.reserved0), f(m.reserved1);
}

template <class M>
constexpr std::size_t visited_size() {
  M m{};
  Sizer s;
  visit(m, s);
  return s.n_;
}

// ---- per-message range checks (decode) ----

bool valid(const Trigger&) {
  return true;
}
bool valid(const Result& m) {
  return is_known_result_status(m.status) && m.joint < kJointTypeCount && m.clock_state <= 2 &&
         m.timestamp_source <= 2;
}
// CONFIG values are checked by the sensor, which answers a bad one with a
// CONFIG_ACK that names it (a silent drop would leave the robot guessing).
bool valid(const Config&) {
  return true;
}
bool valid(const ConfigAck& m) {
  return m.status <= static_cast<std::uint8_t>(ConfigStatus::kEmpty);
}
bool valid(const StatusRequest&) {
  return true;
}
bool valid(const StatusReply& m) {
  return m.clock_state <= 2 && m.timestamp_source <= 2 && m.camera_backend <= 2;
}
bool valid(const Hello&) {
  return true;
}
bool valid(const Capabilities& m) {
  return m.clock_state <= 2 && m.timestamp_source <= 2 && m.camera_backend <= 2;
}
bool valid(const VersionRefused&) {
  return true;
}

}  // namespace

// ---- names ----

std::string_view to_string(MsgType type) {
  switch (type) {
    case MsgType::kTrigger:
      return "TRIGGER";
    case MsgType::kResult:
      return "RESULT";
    case MsgType::kConfig:
      return "CONFIG";
    case MsgType::kConfigAck:
      return "CONFIG_ACK";
    case MsgType::kStatusRequest:
      return "STATUS_REQUEST";
    case MsgType::kStatusReply:
      return "STATUS_REPLY";
    case MsgType::kHello:
      return "HELLO";
    case MsgType::kCapabilities:
      return "CAPABILITIES";
    case MsgType::kVersionRefused:
      return "VERSION_REFUSED";
  }
  return "unknown";
}

bool is_known_type(std::uint8_t type) {
  return type >= 1 && type <= 9;
}

std::string_view to_string(ResultStatus status) {
  switch (status) {
    case ResultStatus::kOk:
      return "ok";
    case ResultStatus::kNoLine:
      return "no_line";
    case ResultStatus::kNoSeam:
      return "no_seam";
    case ResultStatus::kLowQuality:
      return "low_quality";
    case ResultStatus::kError:
      return "error";
    case ResultStatus::kBusy:
      return "busy";
    case ResultStatus::kCameraError:
      return "camera_error";
    case ResultStatus::kCameraTimeout:
      return "camera_timeout";
    case ResultStatus::kBadPreset:
      return "bad_preset";
    case ResultStatus::kShuttingDown:
      return "shutting_down";
  }
  return "unknown";
}

bool is_known_result_status(std::uint8_t s) {
  return s <= 4 || (s >= 16 && s <= 20);
}

std::string_view to_string(StripeMethod method) {
  switch (method) {
    case StripeMethod::kDefault:
      return "default";
    case StripeMethod::kSteger:
      return "steger";
    case StripeMethod::kGaussian:
      return "gaussian";
    case StripeMethod::kCentroid:
      return "centroid";
  }
  return "unknown";
}

std::string_view to_string(ClockState state) {
  switch (state) {
    case ClockState::kMonotonic:
      return "monotonic";
    case ClockState::kPtpLocked:
      return "ptp_locked";
    case ClockState::kPtpHoldover:
      return "ptp_holdover";
  }
  return "unknown";
}

std::string_view to_string(TimestampSource source) {
  switch (source) {
    case TimestampSource::kUser:
      return "user";
    case TimestampSource::kKernelSoftware:
      return "kernel_software";
    case TimestampSource::kHardware:
      return "hardware";
  }
  return "unknown";
}

std::string_view to_string(CameraBackend backend) {
  switch (backend) {
    case CameraBackend::kSim:
      return "sim";
    case CameraBackend::kReplay:
      return "replay";
    case CameraBackend::kAravis:
      return "aravis";
  }
  return "unknown";
}

std::string_view to_string(ConfigStatus status) {
  switch (status) {
    case ConfigStatus::kApplied:
      return "applied";
    case ConfigStatus::kBadRoi:
      return "bad_roi";
    case ConfigStatus::kBadExposure:
      return "bad_exposure";
    case ConfigStatus::kBadJoint:
      return "bad_joint";
    case ConfigStatus::kBadStripeMethod:
      return "bad_stripe_method";
    case ConfigStatus::kUnsupported:
      return "unsupported";
    case ConfigStatus::kCameraError:
      return "camera_error";
    case ConfigStatus::kEmpty:
      return "empty";
  }
  return "unknown";
}

std::string_view to_string(Counter counter) {
  switch (counter) {
    case Counter::kDatagramsRx:
      return "datagrams_rx";
    case Counter::kTriggersRx:
      return "triggers_rx";
    case Counter::kResultsTx:
      return "results_tx";
    case Counter::kResultsOk:
      return "results_ok";
    case Counter::kResultsNoMeasurement:
      return "results_no_measurement";
    case Counter::kResultsError:
      return "results_error";
    case Counter::kResultsBusy:
      return "results_busy";
    case Counter::kDropTruncated:
      return "drop_truncated";
    case Counter::kDropOversized:
      return "drop_oversized";
    case Counter::kDropBadMagic:
      return "drop_bad_magic";
    case Counter::kDropBadMajor:
      return "drop_bad_major";
    case Counter::kDropUnknownType:
      return "drop_unknown_type";
    case Counter::kDropBadLength:
      return "drop_bad_length";
    case Counter::kDropBadField:
      return "drop_bad_field";
    case Counter::kDropNotAllowed:
      return "drop_not_allowed";
    case Counter::kDropWrongInterface:
      return "drop_wrong_interface";
    case Counter::kDropWrongDirection:
      return "drop_wrong_direction";
    case Counter::kSeqGaps:
      return "seq_gaps";
    case Counter::kSeqStale:
      return "seq_stale";
    case Counter::kConfigRx:
      return "config_rx";
    case Counter::kConfigRefused:
      return "config_refused";
    case Counter::kTxErrors:
      return "tx_errors";
    case Counter::kNoKernelTimestamp:
      return "no_kernel_timestamp";
    case Counter::kStatusRx:
      return "status_rx";
    case Counter::kHelloRx:
      return "hello_rx";
    case Counter::kQueueOverflow:
      return "queue_overflow";
    case Counter::kSlowResults:
      return "slow_results";
    case Counter::kMemoryLockedKib:
      return "memory_locked_kib";
    case Counter::kMemoryResidentKib:
      return "memory_resident_kib";
    case Counter::kCameraTimeouts:
      return "camera_timeouts";
    case Counter::kCameraErrors:
      return "camera_errors";
    case Counter::kCount:
      break;
  }
  return "unknown";
}

std::string_view to_string(DecodeStatus status) {
  switch (status) {
    case DecodeStatus::kOk:
      return "ok";
    case DecodeStatus::kTruncated:
      return "truncated";
    case DecodeStatus::kOversized:
      return "oversized";
    case DecodeStatus::kBadMagic:
      return "bad magic";
    case DecodeStatus::kBadMajor:
      return "unsupported major version";
    case DecodeStatus::kUnknownType:
      return "unknown message type";
    case DecodeStatus::kBadLength:
      return "bad length";
    case DecodeStatus::kBadField:
      return "field out of range";
    case DecodeStatus::kWrongType:
      return "wrong message type";
    case DecodeStatus::kWrongDirection:
      return "wrong direction";
  }
  return "unknown";
}

// ---- header ----

void encode_header(const Header& header, std::span<std::uint8_t, kHeaderSize> out) {
  Writer w(out.data());
  visit(header, w);
}

DecodeStatus parse_packet(std::span<const std::uint8_t> d, Packet* out) {
  // Frozen across major versions: the 16-byte prefix, magic, version.
  if (d.size() > kMaxDatagramSize) return DecodeStatus::kOversized;
  if (d.size() < kHeaderSize) return DecodeStatus::kTruncated;
  Header h;
  Reader r(d.data());
  visit(h, r);
  if (h.magic != kMagic) return DecodeStatus::kBadMagic;
  if (h.version_major != kVersionMajor) return DecodeStatus::kBadMajor;
  // The 1.x header: bytes 8-11 mean header_len and payload_len only here.
  if (h.header_len < kHeaderSize) return DecodeStatus::kBadLength;
  const std::size_t total = std::size_t{h.header_len} + h.payload_len;
  if (d.size() < total) return DecodeStatus::kTruncated;
  if (d.size() > total) return DecodeStatus::kBadLength;
  if (!is_known_type(h.type)) return DecodeStatus::kUnknownType;
  out->header = h;
  out->payload = d.subspan(h.header_len, h.payload_len);
  return DecodeStatus::kOk;
}

bool is_request_type(MsgType type) {
  return type == MsgType::kTrigger || type == MsgType::kConfig || type == MsgType::kStatusRequest ||
         type == MsgType::kHello;
}

std::size_t min_payload_size(MsgType type) {
  switch (type) {
    case MsgType::kTrigger:
      return Trigger::kWireSize;
    case MsgType::kResult:
      return Result::kWireSize;
    case MsgType::kConfig:
      return Config::kWireSize;
    case MsgType::kConfigAck:
      return ConfigAck::kWireSize;
    case MsgType::kStatusRequest:
      return StatusRequest::kWireSize;
    case MsgType::kStatusReply:
      return StatusReply::kWireSize;
    case MsgType::kHello:
      return Hello::kWireSize;
    case MsgType::kCapabilities:
      return Capabilities::kWireSize;
    case MsgType::kVersionRefused:
      return VersionRefused::kWireSize;
  }
  return 0;
}

namespace {
DecodeStatus parse_directed(std::span<const std::uint8_t> d, bool want_request, Packet* out) {
  Packet p;
  const DecodeStatus s = parse_packet(d, &p);
  if (s != DecodeStatus::kOk) return s;
  if (is_request_type(p.type()) != want_request) return DecodeStatus::kWrongDirection;
  if (p.payload.size() < min_payload_size(p.type())) return DecodeStatus::kBadLength;
  *out = p;
  return DecodeStatus::kOk;
}
}  // namespace

DecodeStatus parse_request(std::span<const std::uint8_t> d, Packet* out) {
  return parse_directed(d, true, out);
}

DecodeStatus parse_reply(std::span<const std::uint8_t> d, Packet* out) {
  return parse_directed(d, false, out);
}

namespace {
// The header of a datagram of any version, read through the bytes every
// major version keeps (magic, version, type, seq); false without the magic
// or when it is not a datagram's size.
bool read_any_version_header(std::span<const std::uint8_t> d, Header* h) {
  if (d.size() < kHeaderSize || d.size() > kMaxDatagramSize) return false;
  Reader r(d.data());
  visit(*h, r);
  return h->magic == kMagic;
}
}  // namespace

bool version_refusal_for(std::span<const std::uint8_t> d, std::uint32_t* seq, VersionRefused* out) {
  Header h;
  if (!read_any_version_header(d, &h) || h.version_major == kVersionMajor) return false;
  if (d.size() < kHeaderSize + VersionRefused::kWireSize) return false;  // never larger
  *seq = h.seq;
  *out = VersionRefused{};
  out->received_major = h.version_major;
  out->received_minor = h.version_minor;
  out->received_type = h.type;
  return true;
}

bool decode_version_refusal(std::span<const std::uint8_t> d, std::uint32_t* seq,
                            VersionRefused* out) {
  Header h;
  if (!read_any_version_header(d, &h) ||
      h.type != static_cast<std::uint8_t>(MsgType::kVersionRefused)) {
    return false;
  }
  if (h.header_len < kHeaderSize ||
      std::size_t{h.header_len} + VersionRefused::kWireSize > d.size()) {
    return false;
  }
  VersionRefused v;
  Reader pr(d.data() + h.header_len);
  visit(v, pr);
  *seq = h.seq;
  *out = v;
  return true;
}

// ---- payloads ----

template <class Msg>
DecodeStatus decode_payload(const Packet& packet, Msg* out) {
  if (packet.type() != Msg::kType) return DecodeStatus::kWrongType;
  if (packet.payload.size() < Msg::kWireSize) return DecodeStatus::kBadLength;
  Msg m{};
  Reader r(packet.payload.data());
  visit(m, r);
  if (!valid(m)) return DecodeStatus::kBadField;
  *out = m;
  return DecodeStatus::kOk;
}

template <class Msg>
std::size_t encode(std::uint32_t seq, const Msg& msg, std::span<std::uint8_t> out) {
  const std::size_t total = kHeaderSize + Msg::kWireSize;
  if (out.size() < total) return 0;
  Header h;
  h.type = static_cast<std::uint8_t>(Msg::kType);
  h.payload_len = static_cast<std::uint16_t>(Msg::kWireSize);
  h.seq = seq;
  Writer w(out.data());
  visit(h, w);
  visit(msg, w);
  return w.size();
}

// The documented wire sizes are the visited sizes (checked at compile time
// here; the struct sizes are checked in the header).
#define SEAMTRACK_NET_INSTANTIATE(Msg)                                                         \
  template DecodeStatus decode_payload<Msg>(const Packet&, Msg*);                              \
  template std::size_t encode<Msg>(std::uint32_t, const Msg&, std::span<std::uint8_t>);        \
  static_assert(Msg::kWireSize + kHeaderSize <= kMaxDatagramSize, #Msg " must fit one frame"); \
  static_assert(visited_size<Msg>() == Msg::kWireSize, #Msg ": field list != wire size");
SEAMTRACK_NET_INSTANTIATE(Trigger)
SEAMTRACK_NET_INSTANTIATE(Result)
SEAMTRACK_NET_INSTANTIATE(Config)
SEAMTRACK_NET_INSTANTIATE(ConfigAck)
SEAMTRACK_NET_INSTANTIATE(StatusRequest)
SEAMTRACK_NET_INSTANTIATE(StatusReply)
SEAMTRACK_NET_INSTANTIATE(Hello)
SEAMTRACK_NET_INSTANTIATE(Capabilities)
SEAMTRACK_NET_INSTANTIATE(VersionRefused)
#undef SEAMTRACK_NET_INSTANTIATE

std::size_t wire_size_by_visit(MsgType type) {
  switch (type) {
    case MsgType::kTrigger:
      return visited_size<Trigger>();
    case MsgType::kResult:
      return visited_size<Result>();
    case MsgType::kConfig:
      return visited_size<Config>();
    case MsgType::kConfigAck:
      return visited_size<ConfigAck>();
    case MsgType::kStatusRequest:
      return visited_size<StatusRequest>();
    case MsgType::kStatusReply:
      return visited_size<StatusReply>();
    case MsgType::kHello:
      return visited_size<Hello>();
    case MsgType::kCapabilities:
      return visited_size<Capabilities>();
    case MsgType::kVersionRefused:
      return visited_size<VersionRefused>();
  }
  return 0;
}

}  // namespace seamtrack::net
