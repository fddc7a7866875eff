// The seamtrack wire protocol (net/PROTOCOL.md is the byte-by-byte
// specification; this header is its C++ form).
//
// Every datagram is a 16-byte Header followed by one message payload, all
// fields little-endian on the wire. Each payload is a fixed-layout struct whose
// size is checked at compile time (static_assert) against the size that
// PROTOCOL.md gives; encoding and decoding copy field by field with explicit
// byte order (never by casting the buffer), so the code is correct on any host.
//
// Versions: within one major version fields are only appended. A receiver
// reads the prefix it knows and ignores what follows; a payload shorter than
// the version 1.0 layout is refused (kBadLength); another major version is
// refused (kBadMajor), and the sensor answers it with VERSION_REFUSED, whose
// layout (and the header's magic, version, type and seq) every major version
// keeps, so that a client of any version can read why it got no answer.
//
// Units: times int64 ns (t_send: robot clock; t_rx, t_tx and the offsets:
// sensor clock), lengths mm, angles rad, pixel coordinates full-frame.
//
// Nothing here allocates, throws or reads a clock: decode and encode are safe
// on the real-time path. All functions are pure and thread safe; buffers are
// owned by the caller.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace seamtrack::net {

// ---- constants -------------------------------------------------------------

inline constexpr std::uint32_t kMagic = 0x4B525453;  // bytes 'S' 'T' 'R' 'K' on the wire
inline constexpr std::uint8_t kVersionMajor = 1;
inline constexpr std::uint8_t kVersionMinor = 0;
inline constexpr std::size_t kHeaderSize = 16;
// 1500-byte Ethernet MTU - 20 (IPv4 header) - 8 (UDP header): every message
// fits one frame unfragmented; anything larger is refused as oversized.
inline constexpr std::size_t kMaxDatagramSize = 1472;

enum class MsgType : std::uint8_t {
  kTrigger = 1,         // robot -> sensor
  kResult = 2,          // sensor -> robot
  kConfig = 3,          // robot -> sensor
  kConfigAck = 4,       // sensor -> robot
  kStatusRequest = 5,   // robot -> sensor
  kStatusReply = 6,     // sensor -> robot
  kHello = 7,           // robot -> sensor
  kCapabilities = 8,    // sensor -> robot
  kVersionRefused = 9,  // sensor -> robot: answer to a datagram of another major version
};
std::string_view to_string(MsgType type);
bool is_known_type(std::uint8_t type);

// ---- header ------------------------------------------------------------------

struct Header {
  std::uint32_t magic = kMagic;
  std::uint8_t version_major = kVersionMajor;
  std::uint8_t version_minor = kVersionMinor;
  std::uint8_t type = 0;   // MsgType
  std::uint8_t flags = 0;  // none defined in 1.0: senders write 0, receivers ignore
  std::uint16_t header_len = kHeaderSize;
  std::uint16_t payload_len = 0;
  // TRIGGER: the robot's k. Replies echo the seq of the message they answer
  // (RESULT the trigger's, CONFIG_ACK the config's, ...).
  std::uint32_t seq = 0;
};
static_assert(sizeof(Header) == kHeaderSize);

// ---- shared enums --------------------------------------------------------------

// RESULT status. 0..4 are the vision statuses (core SeamStatus, same values);
// the others say why there is no measurement for this trigger.
enum class ResultStatus : std::uint8_t {
  kOk = 0,
  kNoLine = 1,
  kNoSeam = 2,
  kLowQuality = 3,
  kError = 4,           // the pipeline failed on this frame
  kBusy = 16,           // camera still busy with the previous frame; no acquisition
  kCameraError = 17,    // the backend failed to acquire
  kCameraTimeout = 18,  // no frame within the backend's timeout
  kBadPreset = 19,      // TRIGGER named a preset the sensor does not have
  kShuttingDown = 20,   // trigger received while the daemon stops
};
std::string_view to_string(ResultStatus status);
bool is_known_result_status(std::uint8_t status);

enum class ClockState : std::uint8_t {
  kMonotonic = 0,    // free-running CLOCK_MONOTONIC of the sensor computer
  kPtpLocked = 1,    // sensor clock is the PTP time base and locked
  kPtpHoldover = 2,  // PTP time base, currently not locked
};
enum class TimestampSource : std::uint8_t {
  kUser = 0,            // no kernel stamp: clock read in user space after receive
  kKernelSoftware = 1,  // SO_TIMESTAMPING software receive stamp
  kHardware = 2,        // NIC hardware receive stamp
};
enum class CameraBackend : std::uint8_t { kSim = 0, kReplay = 1, kAravis = 2 };
enum class StripeMethod : std::uint8_t { kDefault = 0, kSteger = 1, kGaussian = 2, kCentroid = 3 };
inline constexpr int kStripeMethodCount = 4;
std::string_view to_string(StripeMethod method);
std::string_view to_string(ClockState state);
std::string_view to_string(TimestampSource source);
std::string_view to_string(CameraBackend backend);

// STATUS_REPLY counter slots. Indices are part of the protocol: new counters
// are appended, none is ever renumbered.
enum class Counter : std::uint8_t {
  kDatagramsRx = 0,           // every datagram read from the socket
  kTriggersRx = 1,            // valid TRIGGERs (each gets exactly one RESULT)
  kResultsTx = 2,             // RESULTs sent
  kResultsOk = 3,             // ... with status ok
  kResultsNoMeasurement = 4,  // ... no_line, no_seam, low_quality
  kResultsError = 5,          // ... error, camera_error, camera_timeout, bad_preset, shutting_down
  kResultsBusy = 6,           // ... busy
  kDropTruncated = 7,
  kDropOversized = 8,
  kDropBadMagic = 9,
  kDropBadMajor = 10,
  kDropUnknownType = 11,
  kDropBadLength = 12,
  kDropBadField = 13,
  kDropNotAllowed = 14,  // source address not on the allowlist
  kDropWrongInterface = 15,
  kDropWrongDirection = 16,  // a sensor -> robot message sent to the sensor
  kSeqGaps = 17,             // triggers the robot sent that never arrived (seq jumps)
  kSeqStale = 18,  // triggers whose seq is not newer than the last (duplicates, reordering)
  kConfigRx = 19,
  kConfigRefused = 20,
  kTxErrors = 21,
  kNoKernelTimestamp = 22,
  kStatusRx = 23,
  kHelloRx = 24,
  kQueueOverflow = 25,      // an internal queue was full (the datagram is answered BUSY or dropped)
  kSlowResults = 26,        // RESULTs sent later after acquisition start than the daemon's bound
  kMemoryLockedKib = 27,    // not a count: memory locked at start, KiB (VmLck)
  kMemoryResidentKib = 28,  // not a count: resident memory at start, KiB (VmRSS)
  kCameraTimeouts = 29,     // RESULTs camera_timeout (a frame that never came, or came too late)
  kCameraErrors = 30,       // RESULTs camera_error (a failed start, a corrupt or wrong-size frame)
  kCount = 31,
};
inline constexpr std::size_t kCounterSlots = 32;  // wire array size; unused slots are 0
static_assert(static_cast<std::size_t>(Counter::kCount) <= kCounterSlots);
std::string_view to_string(Counter counter);

// ---- payloads ------------------------------------------------------------------

struct Trigger {
  static constexpr MsgType kType = MsgType::kTrigger;
  static constexpr std::size_t kWireSize = 16;
  std::int64_t t_send_ns = 0;   // robot clock, when the robot sent it
  std::uint16_t preset_id = 0;  // 0: current configuration
  std::uint16_t reserved0 = 0;
  std::uint32_t reserved1 = 0;
};
static_assert(sizeof(Trigger) == Trigger::kWireSize);

struct Result {
  static constexpr MsgType kType = MsgType::kResult;
  static constexpr std::size_t kWireSize = 144;
  std::int64_t t_send_ns = 0;  // echoed from the TRIGGER (robot clock)
  std::int64_t t_rx_ns = 0;    // trigger arrival, sensor clock
  std::int64_t t_tx_ns = 0;    // just before this RESULT was sent, sensor clock
  std::uint64_t frame = 0;     // sensor frame counter (1, 2, ...); 0 when nothing was acquired
  std::int64_t start_offset_ns = 0;   // t_start - t_rx (0 when nothing was acquired)
  std::int64_t seam_offset_ns = 0;    // t_seam - t_rx (0 without a seam)
  std::uint32_t missed_triggers = 0;  // running count: BUSY answers + seq gaps seen
  std::uint8_t status = 0;            // ResultStatus
  std::uint8_t joint = 0;             // core JointType
  std::uint8_t clock_state = 0;       // ClockState
  std::uint8_t timestamp_source = 0;  // TimestampSource of t_rx
  std::array<double, 3> p_S_mm{};     // seam point in S (NaN without a measurement)
  double alpha_rad = 0.0;
  double gap_mm = 0.0;
  double mismatch_mm = 0.0;
  double width_mm = 0.0;
  double quality = 0.0;     // 0..1
  double column_px = 0.0;   // full-frame sub-pixel column of the seam
  std::uint16_t roi_x = 0;  // ROI of this frame, full-frame px
  std::uint16_t roi_y = 0;
  std::uint16_t roi_width = 0;
  std::uint16_t roi_height = 0;
  std::uint16_t preset_id = 0;
  std::uint16_t reserved0 = 0;
  std::uint32_t reserved1 = 0;
};
static_assert(sizeof(Result) == Result::kWireSize);

// CONFIG: the fields whose bit is set in `mask` change; the others keep their
// value. The sensor answers with exactly one CONFIG_ACK.
inline constexpr std::uint32_t kConfigRoi = 1u << 0;
inline constexpr std::uint32_t kConfigExposure = 1u << 1;
inline constexpr std::uint32_t kConfigJoint = 1u << 2;
inline constexpr std::uint32_t kConfigStripeMethod = 1u << 3;
inline constexpr std::uint32_t kConfigKnownMask = 0xF;

struct Config {
  static constexpr MsgType kType = MsgType::kConfig;
  static constexpr std::size_t kWireSize = 32;
  std::uint32_t mask = 0;
  std::uint32_t reserved0 = 0;
  std::int64_t exposure_ns = 0;
  std::uint16_t roi_x = 0;
  std::uint16_t roi_y = 0;
  std::uint16_t roi_width = 0;
  std::uint16_t roi_height = 0;
  std::uint8_t joint = 0;          // core JointType
  std::uint8_t stripe_method = 0;  // StripeMethod
  std::uint16_t reserved1 = 0;
  std::uint32_t reserved2 = 0;
};
static_assert(sizeof(Config) == Config::kWireSize);

enum class ConfigStatus : std::uint8_t {
  kApplied = 0,
  kBadRoi = 1,
  kBadExposure = 2,
  kBadJoint = 3,
  kBadStripeMethod = 4,
  kUnsupported = 5,  // a mask bit this sensor does not know
  kCameraError = 6,  // the backend refused the change
  kEmpty = 7,        // mask was 0
};
std::string_view to_string(ConfigStatus status);

inline constexpr std::size_t kReasonSize = 48;
struct ConfigAck {
  static constexpr MsgType kType = MsgType::kConfigAck;
  static constexpr std::size_t kWireSize = 64;
  std::uint64_t first_frame = 0;  // first sensor frame that uses it; 0 when refused
  std::uint32_t applied_mask = 0;
  std::uint8_t status = 0;  // ConfigStatus
  std::uint8_t reserved0 = 0;
  std::uint16_t reserved1 = 0;
  std::array<char, kReasonSize> reason{};  // ASCII, NUL-padded; empty when applied
};
static_assert(sizeof(ConfigAck) == ConfigAck::kWireSize);

struct StatusRequest {
  static constexpr MsgType kType = MsgType::kStatusRequest;
  static constexpr std::size_t kWireSize = 8;
  std::int64_t t_send_ns = 0;  // robot clock, echoed
};
static_assert(sizeof(StatusRequest) == StatusRequest::kWireSize);

struct StatusReply {
  static constexpr MsgType kType = MsgType::kStatusReply;
  static constexpr std::size_t kWireSize = 344;
  std::int64_t t_send_ns = 0;  // echoed
  std::int64_t uptime_ns = 0;
  std::uint64_t frames = 0;  // frames acquired so far
  std::uint8_t protocol_major = kVersionMajor;
  std::uint8_t protocol_minor = kVersionMinor;
  std::uint8_t firmware_major = 0;
  std::uint8_t firmware_minor = 0;
  std::uint8_t firmware_patch = 0;
  std::uint8_t clock_state = 0;                         // ClockState
  std::uint8_t timestamp_source = 0;                    // TimestampSource of the last trigger
  std::uint8_t camera_backend = 0;                      // CameraBackend
  std::array<std::uint64_t, kCounterSlots> counters{};  // indexed by Counter
  // Latency summary over the last `latency_window` frames (ns).
  std::int64_t rx_to_start_p50_ns = 0;
  std::int64_t rx_to_start_p99_ns = 0;
  std::int64_t rx_to_start_max_ns = 0;
  std::int64_t rx_to_tx_p50_ns = 0;
  std::int64_t rx_to_tx_p99_ns = 0;
  std::int64_t rx_to_tx_max_ns = 0;
  std::uint32_t latency_window = 0;
  std::uint32_t reserved0 = 0;
};
static_assert(sizeof(StatusReply) == StatusReply::kWireSize);

struct Hello {
  static constexpr MsgType kType = MsgType::kHello;
  static constexpr std::size_t kWireSize = 16;
  std::int64_t t_send_ns = 0;  // echoed
  std::uint8_t client_major = kVersionMajor;
  std::uint8_t client_minor = kVersionMinor;
  std::uint16_t reserved0 = 0;
  std::uint32_t reserved1 = 0;
};
static_assert(sizeof(Hello) == Hello::kWireSize);

inline constexpr std::size_t kSensorIdSize = 32;
struct Capabilities {
  static constexpr MsgType kType = MsgType::kCapabilities;
  static constexpr std::size_t kWireSize = 112;
  std::int64_t t_send_ns = 0;  // echoed
  std::int64_t readout_full_frame_ns = 0;
  std::uint8_t protocol_major = kVersionMajor;
  std::uint8_t protocol_minor = kVersionMinor;
  std::uint8_t firmware_major = 0;
  std::uint8_t firmware_minor = 0;
  std::uint8_t firmware_patch = 0;
  std::uint8_t camera_backend = 0;    // CameraBackend
  std::uint8_t timestamp_source = 0;  // best receive stamp the endpoint has
  std::uint8_t clock_state = 0;       // ClockState
  std::uint16_t image_width = 0;      // px
  std::uint16_t image_height = 0;
  std::uint16_t roi_x = 0;  // current ROI
  std::uint16_t roi_y = 0;
  std::uint16_t roi_width = 0;
  std::uint16_t roi_height = 0;
  std::uint16_t min_roi_width = 0;
  std::uint16_t min_roi_height = 0;
  std::uint8_t joint_mask = 0;   // bit i: JointType i supported
  std::uint8_t method_mask = 0;  // bit i: StripeMethod i supported
  std::uint16_t reserved0 = 0;
  std::uint32_t reserved2 = 0;
  std::int64_t exposure_min_ns = 0;
  std::int64_t exposure_max_ns = 0;
  std::int64_t exposure_ns = 0;           // current
  std::uint32_t max_trigger_rate_hz = 0;  // at the current ROI, from the readout model
  std::uint32_t reserved1 = 0;
  std::array<char, kSensorIdSize> sensor_id{};  // ASCII, NUL-padded
};
static_assert(sizeof(Capabilities) == Capabilities::kWireSize);

// The answer to a datagram with the right magic but another major version.
// Frozen across major versions: type 9, this 8-byte layout, the header's
// magic (bytes 0-3), version (4-5), type (6) and seq (12-15). Its header
// carries the sensor's own version and the seq of the refused datagram.
struct VersionRefused {
  static constexpr MsgType kType = MsgType::kVersionRefused;
  static constexpr std::size_t kWireSize = 8;
  std::uint8_t received_major = 0;  // of the refused datagram
  std::uint8_t received_minor = 0;
  std::uint8_t received_type = 0;
  std::uint8_t sensor_major = kVersionMajor;  // the major version the sensor speaks
  std::uint8_t sensor_minor = kVersionMinor;
  std::uint8_t reserved0 = 0;
  std::uint16_t reserved1 = 0;
};
static_assert(sizeof(VersionRefused) == VersionRefused::kWireSize);

// Fills *out from the header of a datagram that parse_packet() refused with
// kBadMajor (the frozen header bytes: version, type, seq). False when the
// datagram is not such a datagram (no magic, shorter than a header, longer
// than kMaxDatagramSize) and when it is shorter than the answer
// (kHeaderSize + VersionRefused::kWireSize = 24 bytes): VERSION_REFUSED is
// never larger than the datagram it answers, so 16..23-byte datagrams of
// another major version are counted but not answered.
bool version_refusal_for(std::span<const std::uint8_t> datagram, std::uint32_t* seq,
                         VersionRefused* out);

// A client's side: true when the datagram is a VERSION_REFUSED from a sensor
// of ANY major version (read through the frozen bytes only); fills *seq with
// the refused datagram's seq and *out.
bool decode_version_refusal(std::span<const std::uint8_t> datagram, std::uint32_t* seq,
                            VersionRefused* out);

// ---- decoding ----------------------------------------------------------------

enum class DecodeStatus : std::uint8_t {
  kOk = 0,
  kTruncated,  // shorter than a header, or than header_len + payload_len
  kOversized,  // longer than kMaxDatagramSize
  kBadMagic,
  kBadMajor,  // another major version
  kUnknownType,
  kBadLength,       // header_len < 16, payload shorter than the type's 1.0 layout, trailing bytes
  kBadField,        // a field out of its range (e.g. an unknown status)
  kWrongType,       // decode_payload<T> called on a packet of another type
  kWrongDirection,  // parse_request: a sensor -> robot type; parse_reply: robot -> sensor
};
std::string_view to_string(DecodeStatus status);

// A validated datagram: the header and a view of its payload (into the
// caller's buffer; valid as long as that buffer is).
struct Packet {
  Header header;
  std::span<const std::uint8_t> payload;
  MsgType type() const { return static_cast<MsgType>(header.type); }
};

// The checks every receiver makes, in PROTOCOL.md's validation order: what
// is frozen across major versions first (size of the frozen 16-byte prefix,
// magic, major version), then the 1.x header (header_len, the datagram's
// length against header_len + payload_len), then the type:
//   kOversized    more than kMaxDatagramSize bytes
//   kTruncated    fewer than kHeaderSize bytes
//   kBadMagic     bytes 0-3 are not 'S' 'T' 'R' 'K'
//   kBadMajor     version_major != kVersionMajor
//   kBadLength    header_len < kHeaderSize
//   kTruncated    fewer bytes than header_len + payload_len
//   kBadLength    more bytes than header_len + payload_len (trailing bytes)
//   kUnknownType  type not in 1..9
// On kOk fills *out (any known type, either direction).
DecodeStatus parse_packet(std::span<const std::uint8_t> datagram, Packet* out);

// True for the types a robot sends to a sensor: TRIGGER, CONFIG,
// STATUS_REQUEST, HELLO.
bool is_request_type(MsgType type);
// The minimum (1.0) payload size of a type; 0 for an unknown one.
std::size_t min_payload_size(MsgType type);

// The sensor's validation of a datagram (after its own allowlist and
// interface checks): parse_packet, then
//   kWrongDirection  a sensor -> robot type (RESULT, CONFIG_ACK, ...)
//   kBadLength       payload shorter than the type's 1.0 layout
// The last step, a field out of range (kBadField), is decode_payload's.
DecodeStatus parse_request(std::span<const std::uint8_t> datagram, Packet* out);
// The same for a client: a robot -> sensor type is kWrongDirection.
DecodeStatus parse_reply(std::span<const std::uint8_t> datagram, Packet* out);

// Decodes the payload of a parsed packet (the known prefix; a longer payload
// from a newer minor version is accepted). Checks enum ranges.
template <class Msg>
DecodeStatus decode_payload(const Packet& packet, Msg* out);

// Parse + decode in one step, for the common case of one expected type.
template <class Msg>
DecodeStatus decode(std::span<const std::uint8_t> datagram, Header* header, Msg* out) {
  Packet p;
  const DecodeStatus s = parse_packet(datagram, &p);
  if (s != DecodeStatus::kOk) return s;
  if (header != nullptr) *header = p.header;
  return decode_payload(p, out);
}

// ---- encoding ------------------------------------------------------------------

// Writes header + payload into `out`; returns the datagram size, or 0 when
// `out` is too small. `seq` goes into the header.
template <class Msg>
std::size_t encode(std::uint32_t seq, const Msg& msg, std::span<std::uint8_t> out);

// The payload size the codec actually writes for a type (tests compare it
// with Msg::kWireSize, the size PROTOCOL.md documents).
std::size_t wire_size_by_visit(MsgType type);

// Encodes only a header (tests and fuzzers build malformed datagrams with it).
void encode_header(const Header& header, std::span<std::uint8_t, kHeaderSize> out);

// Copies text into a fixed, NUL-padded char field (truncating) and back.
template <std::size_t N>
void set_text(std::array<char, N>& field, std::string_view text) {
  field.fill('\0');
  for (std::size_t i = 0; i < text.size() && i + 1 < N; ++i) field[i] = text[i];
}
template <std::size_t N>
std::string_view get_text(const std::array<char, N>& field) {
  std::size_t n = 0;
  while (n < N && field[n] != '\0') ++n;
  return std::string_view(field.data(), n);
}

// ---- sequence numbers ----------------------------------------------------------

// Serial-number arithmetic on the 32-bit seq (RFC 1982 style): the signed
// distance from b to a, correct across the wrap at 2^32.
constexpr std::int32_t seq_distance(std::uint32_t a, std::uint32_t b) {
  return static_cast<std::int32_t>(a - b);
}
// True when a comes after b (within 2^31 of it).
constexpr bool seq_newer(std::uint32_t a, std::uint32_t b) {
  return seq_distance(a, b) > 0;
}

}  // namespace seamtrack::net
