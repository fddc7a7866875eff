-- Wireshark dissector for the seamtrack wire protocol, version 1.0
-- (net/PROTOCOL.md is the specification; net/PROTOCOL.md "Wireshark" says
-- how to load this file).
--
-- Finds the protocol on any UDP port by its magic 'STRK' (heuristic), and on
-- the sensor port of the preference "seamtrack.sensor_port" (default 50200,
-- the port of the packaged seamtrackd.yaml) also without it, so that a
-- datagram with a wrong magic sent to the sensor is shown as such.
--
-- Every field of every message type is a filterable field named
-- seamtrack.<message>.<field> (header: seamtrack.<field>), with its unit and,
-- for enums, the value's name. Times are int64 ns, each with a generated
-- child showing it as a duration.
--
-- Validation: a datagram is checked like the sensor checks it (PROTOCOL.md
-- "Validation", table `checks` below, in the table's order; the first failure
-- decides) and the failure is shown as expert info named after the sensor's
-- counter (seamtrack.drop_truncated, ...). A malformed datagram (expert
-- info in the "Malformed" group) is not decoded past its header: its payload
-- is shown as bytes; one with a field out of range is decoded, the value
-- shown as it is, without a name. A datagram without the magic shows no
-- header field at all.
--
-- Request/response tracking (same UDP conversation, same seq): TRIGGER and
-- RESULT, CONFIG and CONFIG_ACK, STATUS_REQUEST and STATUS_REPLY, HELLO and
-- CAPABILITIES, a datagram of another major version and its VERSION_REFUSED.
-- A reply shows its request's frame and the time between the two in the
-- capture; a RESULT also the round trip on the wire as seen at the capture
-- point (that time minus the sensor's t_tx - t_rx).

local HEADER_SIZE = 16
local MAX_DATAGRAM = 1472 -- 1500-byte Ethernet MTU - 20 (IPv4) - 8 (UDP)
local MAGIC = "STRK"
local VERSION_MAJOR = 1
local DEFAULT_SENSOR_PORT = 50200

local proto = Proto("seamtrack", "seamtrack sensor protocol")
proto.prefs.sensor_port = Pref.uint("Sensor UDP port", DEFAULT_SENSOR_PORT,
  "UDP port of seamtrackd (network.port of its config); datagrams to or from it are "
  .. "dissected even without the magic")

-- ---- names (net/PROTOCOL.md; net/src/protocol.cpp's to_string) -------------

local TYPE_NAMES = {
  [1] = "TRIGGER", [2] = "RESULT", [3] = "CONFIG", [4] = "CONFIG_ACK",
  [5] = "STATUS_REQUEST", [6] = "STATUS_REPLY", [7] = "HELLO", [8] = "CAPABILITIES",
  [9] = "VERSION_REFUSED",
}
-- robot -> sensor types; the others are sensor -> robot
local REQUEST_TYPES = { [1] = true, [3] = true, [5] = true, [7] = true }
-- reply type -> the type it answers (VERSION_REFUSED: see its payload)
local ANSWERS = { [2] = 1, [4] = 3, [6] = 5, [8] = 7 }
-- payload bytes of the 1.0 layout of each type
local WIRE_SIZE = { [1] = 16, [2] = 144, [3] = 32, [4] = 64, [5] = 8, [6] = 344, [7] = 16,
  [8] = 112, [9] = 8 }

local RESULT_STATUS = {
  [0] = "ok", [1] = "no_line", [2] = "no_seam", [3] = "low_quality", [4] = "error",
  [16] = "busy", [17] = "camera_error", [18] = "camera_timeout", [19] = "bad_preset",
  [20] = "shutting_down",
}
local JOINT = { [0] = "butt", [1] = "lap", [2] = "fillet", [3] = "v_groove" }
local CLOCK_STATE = { [0] = "monotonic", [1] = "ptp_locked", [2] = "ptp_holdover" }
local TIMESTAMP_SOURCE = { [0] = "user", [1] = "kernel_software", [2] = "hardware" }
local CAMERA_BACKEND = { [0] = "sim", [1] = "replay", [2] = "aravis" }
local STRIPE_METHOD = { [0] = "default", [1] = "steger", [2] = "gaussian", [3] = "centroid" }
local CONFIG_STATUS = {
  [0] = "applied", [1] = "bad_roi", [2] = "bad_exposure", [3] = "bad_joint",
  [4] = "bad_stripe_method", [5] = "unsupported", [6] = "camera_error", [7] = "empty",
}
-- STATUS_REPLY counter slots (append-only); slots past the list are unused
local COUNTERS = {
  [0] = "datagrams_rx", "triggers_rx", "results_tx", "results_ok", "results_no_measurement",
  "results_error", "results_busy", "drop_truncated", "drop_oversized", "drop_bad_magic",
  "drop_bad_major", "drop_unknown_type", "drop_bad_length", "drop_bad_field",
  "drop_not_allowed", "drop_wrong_interface", "drop_wrong_direction", "seq_gaps", "seq_stale",
  "config_rx", "config_refused", "tx_errors", "no_kernel_timestamp", "status_rx", "hello_rx",
  "queue_overflow", "slow_results", "memory_locked_kib", "memory_resident_kib",
  "camera_timeouts", "camera_errors",
}
local COUNTER_SLOTS = 32
local COUNTER_HELP = {
  datagrams_rx = "every datagram read", triggers_rx = "valid TRIGGERs",
  results_tx = "RESULTs sent", results_ok = "RESULTs with status ok",
  results_no_measurement = "no_line, no_seam, low_quality",
  results_error = "error, camera_error, camera_timeout, bad_preset, shutting_down",
  results_busy = "busy", seq_gaps = "triggers never received (seq jumps)",
  seq_stale = "triggers with a seq not newer than the last", config_rx = "CONFIGs received",
  config_refused = "CONFIG_ACKs with status != applied", tx_errors = "sends that failed",
  no_kernel_timestamp = "triggers without a kernel stamp (user-space clock used)",
  status_rx = "STATUS_REQUESTs", hello_rx = "HELLOs",
  queue_overflow = "an internal queue was full",
  slow_results = "RESULTs later after acquisition start than the daemon's bound",
  memory_locked_kib = "not a count: memory locked at start, KiB",
  memory_resident_kib = "not a count: resident memory at start, KiB",
  camera_timeouts = "RESULTs camera_timeout", camera_errors = "RESULTs camera_error",
}

-- ---- fields -------------------------------------------------------------------

local F = {} -- abbreviation -> ProtoField
local function unit(u) return { " " .. u } end
local BASE_UNIT = base.DEC + base.UNIT_STRING

local function add_field(abbr, kind, label, opt)
  opt = opt or {}
  local pf
  local desc = opt.desc
  if kind == "u8" or kind == "u16" or kind == "u32" or kind == "u64" then
    local ctor = ({ u8 = ProtoField.uint8, u16 = ProtoField.uint16, u32 = ProtoField.uint32,
      u64 = ProtoField.uint64 })[kind]
    if opt.names then
      pf = ctor(abbr, label, base.DEC, opt.names, nil, desc)
    elseif opt.unit then
      pf = ctor(abbr, label, BASE_UNIT, unit(opt.unit), nil, desc)
    elseif opt.hex then
      pf = ctor(abbr, label, base.HEX, nil, nil, desc)
    else
      pf = ctor(abbr, label, base.DEC, nil, nil, desc)
    end
  elseif kind == "i64" then
    pf = ProtoField.int64(abbr, label, BASE_UNIT, unit(opt.unit or "ns"), nil, desc)
  elseif kind == "f64" then
    -- Wireshark 4.0's Lua has no unit string for doubles: the unit is in the label
    pf = ProtoField.double(abbr, opt.unit and (label .. " [" .. opt.unit .. "]") or label, desc)
  elseif kind == "char" then
    pf = ProtoField.stringz(abbr, label, base.ASCII, desc)
  elseif kind == "bytes" then
    pf = ProtoField.bytes(abbr, label, base.NONE, desc)
  elseif kind == "none" then
    pf = ProtoField.none(abbr, label, desc)
  elseif kind == "duration" then
    pf = ProtoField.relative_time(abbr, label, desc)
  elseif kind == "frame_request" then
    pf = ProtoField.framenum(abbr, label, base.NONE, frametype.REQUEST, desc)
  elseif kind == "frame_response" then
    pf = ProtoField.framenum(abbr, label, base.NONE, frametype.RESPONSE, desc)
  else
    error("seamtrack.lua: unknown field kind " .. kind)
  end
  F[abbr] = pf
  return pf
end

local function add_bit(abbr, label, bits, bit)
  local pf = ProtoField.bool(abbr, label, bits, nil, bit)
  F[abbr] = pf
  return pf
end

-- Header (PROTOCOL.md "Header")
add_field("seamtrack.magic", "bytes", "Magic")
add_field("seamtrack.version_major", "u8", "Version major")
add_field("seamtrack.version_minor", "u8", "Version minor")
add_field("seamtrack.type", "u8", "Type", { names = TYPE_NAMES })
add_field("seamtrack.flags", "u8", "Flags", { hex = true, desc = "none defined in 1.x" })
add_field("seamtrack.header_len", "u16", "Header length", { unit = "bytes" })
add_field("seamtrack.payload_len", "u16", "Payload length", { unit = "bytes" })
add_field("seamtrack.seq", "u32", "Sequence number")
add_field("seamtrack.header_extension", "bytes", "Header bytes of a newer minor version")
add_field("seamtrack.payload", "bytes", "Payload (not decoded)")
add_field("seamtrack.payload_extension", "bytes", "Payload bytes of a newer minor version")
add_field("seamtrack.other_major.type", "u8", "Type (of another major version)")
-- request/response tracking
add_field("seamtrack.response_in", "frame_response", "Response in")
add_field("seamtrack.request_in", "frame_request", "Request in")
add_field("seamtrack.response_time", "duration", "Response time",
  { desc = "capture time of the reply minus capture time of the request" })
add_field("seamtrack.result.wire_round_trip", "duration", "Round trip on the wire",
  { desc = "response time minus the sensor's t_tx - t_rx" })

-- Payload layouts: {offset, kind, name, options}; kind "u64x32" is the
-- counter array. Offsets are from the start of the payload.
local LAYOUTS = {
  [1] = { "trigger", {
    { 0, "i64", "t_send_ns", { label = "t_send (robot clock)", time = true } },
    { 8, "u16", "preset_id", { desc = "0: current configuration" } },
    { 10, "u16", "reserved_10" }, { 12, "u32", "reserved_12" },
  } },
  [2] = { "result", {
    { 0, "i64", "t_send_ns", { label = "t_send (robot clock, echoed)", time = true } },
    { 8, "i64", "t_rx_ns", { label = "t_rx (sensor clock, trigger received)", time = true } },
    { 16, "i64", "t_tx_ns", { label = "t_tx (sensor clock, result sent)", time = true } },
    { 24, "u64", "frame", { desc = "sensor frame counter; 0: nothing acquired" } },
    { 32, "i64", "start_offset_ns", { label = "start offset (t_start - t_rx)", time = true } },
    { 40, "i64", "seam_offset_ns", { label = "seam offset (t_seam - t_rx)", time = true } },
    { 48, "u32", "missed_triggers", { desc = "BUSY answers + seq gaps, running total" } },
    { 52, "u8", "status", { names = RESULT_STATUS, check = RESULT_STATUS } },
    { 53, "u8", "joint", { names = JOINT, check = JOINT } },
    { 54, "u8", "clock_state", { names = CLOCK_STATE, check = CLOCK_STATE } },
    { 55, "u8", "timestamp_source", { names = TIMESTAMP_SOURCE, check = TIMESTAMP_SOURCE } },
    { 56, "f64", "p_S_x_mm", { label = "p_S x", unit = "mm" } },
    { 64, "f64", "p_S_y_mm", { label = "p_S y", unit = "mm" } },
    { 72, "f64", "p_S_z_mm", { label = "p_S z", unit = "mm" } },
    { 80, "f64", "alpha_rad", { label = "alpha", unit = "rad" } },
    { 88, "f64", "gap_mm", { label = "gap", unit = "mm" } },
    { 96, "f64", "mismatch_mm", { label = "mismatch", unit = "mm" } },
    { 104, "f64", "width_mm", { label = "width", unit = "mm" } },
    { 112, "f64", "quality", { desc = "0..1" } },
    { 120, "f64", "column_px", { label = "column", unit = "px" } },
    { 128, "u16", "roi_x", { unit = "px" } }, { 130, "u16", "roi_y", { unit = "px" } },
    { 132, "u16", "roi_width", { unit = "px" } }, { 134, "u16", "roi_height", { unit = "px" } },
    { 136, "u16", "preset_id", { desc = "preset in force; 0: none" } },
    { 138, "u16", "reserved_138" }, { 140, "u32", "reserved_140" },
  } },
  [3] = { "config", {
    { 0, "u32", "mask", { hex = true, bits = "config" } },
    { 4, "u32", "reserved_4" },
    { 8, "i64", "exposure_ns", { label = "exposure", time = true } },
    { 16, "u16", "roi_x", { unit = "px" } }, { 18, "u16", "roi_y", { unit = "px" } },
    { 20, "u16", "roi_width", { unit = "px" } }, { 22, "u16", "roi_height", { unit = "px" } },
    { 24, "u8", "joint", { names = JOINT } },
    { 25, "u8", "stripe_method", { names = STRIPE_METHOD } },
    { 26, "u16", "reserved_26" }, { 28, "u32", "reserved_28" },
  } },
  [4] = { "config_ack", {
    { 0, "u64", "first_frame", { desc = "first frame with the new values; 0: refused" } },
    { 8, "u32", "applied_mask", { hex = true, bits = "config" } },
    { 12, "u8", "status", { names = CONFIG_STATUS, check = CONFIG_STATUS } },
    { 13, "u8", "reserved_13" }, { 14, "u16", "reserved_14" },
    { 16, "char48", "reason" },
  } },
  [5] = { "status_request", {
    { 0, "i64", "t_send_ns", { label = "t_send (robot clock)", time = true } },
  } },
  [6] = { "status_reply", {
    { 0, "i64", "t_send_ns", { label = "t_send (robot clock, echoed)", time = true } },
    { 8, "i64", "uptime_ns", { label = "uptime", time = true } },
    { 16, "u64", "frames", { desc = "frames acquired" } },
    { 24, "u8", "protocol_major" }, { 25, "u8", "protocol_minor" },
    { 26, "u8", "firmware_major" }, { 27, "u8", "firmware_minor" },
    { 28, "u8", "firmware_patch" },
    { 29, "u8", "clock_state", { names = CLOCK_STATE, check = CLOCK_STATE } },
    { 30, "u8", "timestamp_source", { names = TIMESTAMP_SOURCE, check = TIMESTAMP_SOURCE } },
    { 31, "u8", "camera_backend", { names = CAMERA_BACKEND, check = CAMERA_BACKEND } },
    { 32, "u64x32", "counters" },
    { 288, "i64", "rx_to_start_p50_ns", { label = "rx to start p50", time = true } },
    { 296, "i64", "rx_to_start_p99_ns", { label = "rx to start p99", time = true } },
    { 304, "i64", "rx_to_start_max_ns", { label = "rx to start max", time = true } },
    { 312, "i64", "rx_to_tx_p50_ns", { label = "rx to tx p50 (t_tx - t_rx)", time = true } },
    { 320, "i64", "rx_to_tx_p99_ns", { label = "rx to tx p99", time = true } },
    { 328, "i64", "rx_to_tx_max_ns", { label = "rx to tx max", time = true } },
    { 336, "u32", "latency_window", { unit = "frames" } },
    { 340, "u32", "reserved_340" },
  } },
  [7] = { "hello", {
    { 0, "i64", "t_send_ns", { label = "t_send (robot clock)", time = true } },
    { 8, "u8", "client_major" }, { 9, "u8", "client_minor" },
    { 10, "u16", "reserved_10" }, { 12, "u32", "reserved_12" },
  } },
  [8] = { "capabilities", {
    { 0, "i64", "t_send_ns", { label = "t_send (robot clock, echoed)", time = true } },
    { 8, "i64", "readout_full_frame_ns", { label = "readout of the full frame", time = true } },
    { 16, "u8", "protocol_major" }, { 17, "u8", "protocol_minor" },
    { 18, "u8", "firmware_major" }, { 19, "u8", "firmware_minor" },
    { 20, "u8", "firmware_patch" },
    { 21, "u8", "camera_backend", { names = CAMERA_BACKEND, check = CAMERA_BACKEND } },
    { 22, "u8", "timestamp_source", { names = TIMESTAMP_SOURCE, check = TIMESTAMP_SOURCE } },
    { 23, "u8", "clock_state", { names = CLOCK_STATE, check = CLOCK_STATE } },
    { 24, "u16", "image_width", { unit = "px" } }, { 26, "u16", "image_height", { unit = "px" } },
    { 28, "u16", "roi_x", { unit = "px" } }, { 30, "u16", "roi_y", { unit = "px" } },
    { 32, "u16", "roi_width", { unit = "px" } }, { 34, "u16", "roi_height", { unit = "px" } },
    { 36, "u16", "min_roi_width", { unit = "px" } },
    { 38, "u16", "min_roi_height", { unit = "px" } },
    { 40, "u8", "joint_mask", { hex = true, bits = "joint" } },
    { 41, "u8", "method_mask", { hex = true, bits = "method" } },
    { 42, "u16", "reserved_42" }, { 44, "u32", "reserved_44" },
    { 48, "i64", "exposure_min_ns", { label = "exposure min", time = true } },
    { 56, "i64", "exposure_max_ns", { label = "exposure max", time = true } },
    { 64, "i64", "exposure_ns", { label = "exposure (current)", time = true } },
    { 72, "u32", "max_trigger_rate_hz", { label = "max trigger rate", unit = "Hz" } },
    { 76, "u32", "reserved_76" },
    { 80, "char32", "sensor_id" },
  } },
  [9] = { "version_refused", {
    { 0, "u8", "received_major" }, { 1, "u8", "received_minor" },
    { 2, "u8", "received_type" },
    { 3, "u8", "sensor_major" }, { 4, "u8", "sensor_minor" },
    { 5, "u8", "reserved_5" }, { 6, "u16", "reserved_6" },
  } },
}

-- bit fields of the mask fields
local BITS = {
  config = { { "roi", "ROI", 0x1 }, { "exposure", "exposure", 0x2 }, { "joint", "joint", 0x4 },
    { "stripe_method", "stripe method", 0x8 }, { "unknown", "unknown bits", 0xFFFFFFF0 } },
  joint = { { "butt", "butt", 0x1 }, { "lap", "lap", 0x2 }, { "fillet", "fillet", 0x4 },
    { "v_groove", "v_groove", 0x8 } },
  method = { { "default", "default", 0x1 }, { "steger", "steger", 0x2 },
    { "gaussian", "gaussian", 0x4 }, { "centroid", "centroid", 0x8 } },
}
local KIND_BITS = { u8 = 8, u16 = 16, u32 = 32 }

for type_id, layout in pairs(LAYOUTS) do
  local msg = layout[1]
  add_field("seamtrack." .. msg, "none", TYPE_NAMES[type_id])
  for _, f in ipairs(layout[2]) do
    local off, kind, name, opt = f[1], f[2], f[3], f[4] or {}
    local abbr = "seamtrack." .. msg .. "." .. name
    local label = opt.label or name
    if kind == "u64x32" then
      add_field(abbr, "none", "counters")
      for slot = 0, COUNTER_SLOTS - 1 do
        local cname = COUNTERS[slot]
        if cname then
          add_field(abbr .. "." .. cname, "u64", string.format("[%d] %s", slot, cname),
            { desc = COUNTER_HELP[cname] })
        else
          add_field(abbr .. ".slot" .. slot, "u64", string.format("[%d] unused slot", slot))
        end
      end
    elseif kind == "char48" or kind == "char32" then
      add_field(abbr, "char", label)
    else
      add_field(abbr, kind, label, opt)
      if opt.time then
        add_field(abbr .. ".duration", "duration", label .. " as a duration")
      end
      if opt.bits then
        for _, b in ipairs(BITS[opt.bits]) do
          add_bit(abbr .. "." .. b[1], b[2], KIND_BITS[kind], b[3])
        end
      end
    end
  end
end
-- generated RESULT fields
add_field("seamtrack.result.t_start_ns", "i64", "t_start (sensor clock) = t_rx + start offset")
add_field("seamtrack.result.t_seam_ns", "i64", "t_seam (sensor clock) = t_rx + seam offset")
add_field("seamtrack.result.rx_to_tx_ns", "i64", "t_tx - t_rx (time in the sensor)")
add_field("seamtrack.result.rx_to_tx_ns.duration", "duration", "t_tx - t_rx as a duration")

local fields_list = {}
for _, pf in pairs(F) do fields_list[#fields_list + 1] = pf end
proto.fields = fields_list

-- ---- expert info: one per check of PROTOCOL.md "Validation" -----------------

local E = {
  drop_oversized = ProtoExpert.new("seamtrack.drop_oversized", "Datagram longer than 1472 bytes",
    expert.group.MALFORMED, expert.severity.ERROR),
  drop_truncated = ProtoExpert.new("seamtrack.drop_truncated",
    "Datagram shorter than 16 bytes or than header_len + payload_len",
    expert.group.MALFORMED, expert.severity.ERROR),
  drop_bad_magic = ProtoExpert.new("seamtrack.drop_bad_magic", "Magic is not 'STRK'",
    expert.group.MALFORMED, expert.severity.ERROR),
  drop_bad_major = ProtoExpert.new("seamtrack.drop_bad_major",
    "Another major version: refused by a 1.x sensor (answered with VERSION_REFUSED)",
    expert.group.PROTOCOL, expert.severity.WARN),
  drop_unknown_type = ProtoExpert.new("seamtrack.drop_unknown_type", "Type not in 1..9",
    expert.group.MALFORMED, expert.severity.ERROR),
  drop_bad_length = ProtoExpert.new("seamtrack.drop_bad_length",
    "Bad length: header_len < 16, trailing bytes, or payload shorter than its type's 1.0 layout",
    expert.group.MALFORMED, expert.severity.ERROR),
  drop_bad_field = ProtoExpert.new("seamtrack.drop_bad_field", "A field out of its range",
    expert.group.MALFORMED, expert.severity.ERROR),
  drop_wrong_direction = ProtoExpert.new("seamtrack.drop_wrong_direction",
    "A sensor -> robot message sent to the sensor",
    expert.group.PROTOCOL, expert.severity.WARN),
  no_request = ProtoExpert.new("seamtrack.no_request", "Reply to no request in this capture",
    expert.group.SEQUENCE, expert.severity.NOTE),
}
proto.experts = { E.drop_oversized, E.drop_truncated, E.drop_bad_magic, E.drop_bad_major,
  E.drop_unknown_type, E.drop_bad_length, E.drop_bad_field, E.drop_wrong_direction,
  E.no_request }

-- ---- state of the capture (request/response, sensor endpoints) ---------------

local requests = {}   -- "robot>sensor|type|seq" -> {frame=, time=}
local frames = {}     -- frame number -> what the first pass found
local sensors = {}    -- "addr:port" of endpoints seen acting as a sensor

function proto.init()
  requests, frames, sensors = {}, {}, {}
end

-- Capture time of this frame in ns since the first frame: pinfo.rel_ts is a
-- double of seconds (exact to well below 1 ns for captures shorter than
-- days), unlike pinfo.abs_ts (about 0.2 us at today's epoch times); a field
-- extractor of frame.time would be exact but has no value in tshark's first
-- pass of -2, which has no tree.
local function capture_ns(pinfo)
  return Int64(math.floor(pinfo.rel_ts * 1e9 + 0.5))
end

local function endpoint(addr, port) return tostring(addr) .. ":" .. tostring(port) end

-- ---- helpers ----------------------------------------------------------------------

-- int64 ns -> NSTime (seconds and nanoseconds of the same sign)
local function ns_to_nstime(v)
  local secs = v / 1000000000
  local nsecs = v - secs * 1000000000
  return NSTime(secs:tonumber(), nsecs:tonumber())
end

-- the header as it is in the datagram (nil fields where the bytes are absent)
local function read_header(tvb)
  local n = tvb:len()
  local h = { len = tvb:reported_len(), captured = n }
  if n >= 4 then h.magic = tvb(0, 4):string() end
  if n >= 5 then h.major = tvb(4, 1):uint() end
  if n >= 6 then h.minor = tvb(5, 1):uint() end
  if n >= 7 then h.type = tvb(6, 1):uint() end
  if n >= 8 then h.flags = tvb(7, 1):uint() end
  if n >= 10 then h.header_len = tvb(8, 2):le_uint() end
  if n >= 12 then h.payload_len = tvb(10, 2):le_uint() end
  if n >= 16 then h.seq = tvb(12, 4):le_uint() end
  return h
end

-- out-of-range enum fields of a complete 1.0 payload (the sensor's range checks)
local function bad_fields(tvb, h)
  local layout = LAYOUTS[h.type]
  local bad = {}
  for _, f in ipairs(layout[2]) do
    local opt = f[4]
    if opt and opt.check then
      local v = tvb(h.header_len + f[1], 1):uint()
      if opt.check[v] == nil then bad[#bad + 1] = layout[1] .. "." .. f[3] .. " = " .. v end
    end
  end
  return bad
end

-- ---- validation: PROTOCOL.md "Validation", in the table's order -----------------
-- Each check returns nil when the datagram passes it, else a text for the
-- expert info. A check that needs a header field the datagram lacks passes:
-- the truncation check is the one that refuses a short datagram. The sensor's
-- first two checks (allowlist, interface) depend on its config and are not
-- made here.
local checks = {
  { "drop_oversized", function(h)
    if h.len > MAX_DATAGRAM then return h.len .. " bytes > " .. MAX_DATAGRAM end
  end },
  { "drop_truncated", function(h)
    if h.len < HEADER_SIZE then return h.len .. " bytes < the 16-byte header" end
  end },
  { "drop_bad_magic", function(h)
    if h.magic ~= nil and h.magic ~= MAGIC then return "magic is not 'STRK'" end
  end },
  { "drop_bad_major", function(h)
    if h.major ~= nil and h.major ~= VERSION_MAJOR then
      return "version_major " .. h.major .. " (this dissector speaks 1.x)"
    end
  end },
  -- from here on the 1.x header fields (bytes 8-11), which a newer major may
  -- change: the table's steps 7-13
  { "drop_bad_length", function(h)
    if h.header_len ~= nil and h.header_len < HEADER_SIZE then
      return "header_len " .. h.header_len .. " < 16"
    end
  end },
  { "drop_truncated", function(h)
    if h.header_len ~= nil and h.payload_len ~= nil and h.len < h.header_len + h.payload_len then
      return string.format("%d bytes < header_len %d + payload_len %d", h.len, h.header_len,
        h.payload_len)
    end
  end },
  { "drop_bad_length", function(h)
    if h.header_len ~= nil and h.payload_len ~= nil and h.len > h.header_len + h.payload_len then
      return string.format("%d trailing bytes after the payload",
        h.len - h.header_len - h.payload_len)
    end
  end },
  { "drop_unknown_type", function(h)
    if h.type ~= nil and TYPE_NAMES[h.type] == nil then return "type " .. h.type end
  end },
  { "drop_wrong_direction", function(h)
    if h.type == nil or TYPE_NAMES[h.type] == nil or REQUEST_TYPES[h.type] then return nil end
    if h.to_sensor then return TYPE_NAMES[h.type] .. " sent to the sensor " .. h.dst end
  end },
  { "drop_bad_length", function(h)
    local need = h.type ~= nil and WIRE_SIZE[h.type] or nil
    if need ~= nil and h.payload_len ~= nil and h.payload_len < need then
      return string.format("payload_len %d < %d of the 1.0 %s", h.payload_len, need,
        TYPE_NAMES[h.type])
    end
  end },
  { "drop_bad_field", function(h, tvb)
    if h.type == nil or LAYOUTS[h.type] == nil or h.header_len == nil then return nil end
    if h.captured < h.header_len + WIRE_SIZE[h.type] then return nil end
    local bad = bad_fields(tvb, h)
    if #bad > 0 then return table.concat(bad, ", ") end
  end },
}

local function validate(tvb, h)
  for _, c in ipairs(checks) do
    local why = c[2](h, tvb)
    if why ~= nil then return c[1], why end
  end
  return nil
end

-- ---- the tree ----------------------------------------------------------------------

local function add_header(tree, tvb, h, other_major)
  local n = tvb:len()
  if h.magic ~= MAGIC then
    -- not a seamtrack header: none of its bytes is shown as a header field
    if n >= 4 then tree:add(F["seamtrack.magic"], tvb(0, 4)) end
    return
  end
  if n >= 4 then tree:add(F["seamtrack.magic"], tvb(0, 4)) end
  if n >= 5 then tree:add(F["seamtrack.version_major"], tvb(4, 1)) end
  if n >= 6 then tree:add(F["seamtrack.version_minor"], tvb(5, 1)) end
  if other_major then
    -- another major version: only its frozen bytes mean what they mean in 1.0
    if n >= 7 then tree:add(F["seamtrack.other_major.type"], tvb(6, 1)) end
    if n >= 16 then tree:add_le(F["seamtrack.seq"], tvb(12, 4)) end
    return
  end
  if n >= 7 then tree:add(F["seamtrack.type"], tvb(6, 1)) end
  if n >= 8 then tree:add(F["seamtrack.flags"], tvb(7, 1)) end
  if n >= 10 then tree:add_le(F["seamtrack.header_len"], tvb(8, 2)) end
  if n >= 12 then tree:add_le(F["seamtrack.payload_len"], tvb(10, 2)) end
  if n >= 16 then tree:add_le(F["seamtrack.seq"], tvb(12, 4)) end
end

-- Decodes a complete 1.0 payload (the caller checked its length).
local function add_payload(tree, tvb, h, type_id)
  local layout = LAYOUTS[type_id]
  local msg = layout[1]
  local base_off = h.header_len
  local sub = tree:add(F["seamtrack." .. msg], tvb(base_off, WIRE_SIZE[type_id]))
  local values = {}
  for _, f in ipairs(layout[2]) do
    local off, kind, name, opt = base_off + f[1], f[2], f[3], f[4] or {}
    local abbr = "seamtrack." .. msg .. "." .. name
    if kind == "u64x32" then
      local ct = sub:add(F[abbr], tvb(off, 8 * COUNTER_SLOTS))
      for slot = 0, COUNTER_SLOTS - 1 do
        local cname = COUNTERS[slot] or ("slot" .. slot)
        ct:add_le(F[abbr .. "." .. cname], tvb(off + 8 * slot, 8))
      end
    elseif kind == "char48" or kind == "char32" then
      local size = kind == "char48" and 48 or 32
      sub:add(F[abbr], tvb(off, size))
    else
      local size = ({ u8 = 1, u16 = 2, u32 = 4, u64 = 8, i64 = 8, f64 = 8 })[kind]
      local r = tvb(off, size)
      local item = sub:add_le(F[abbr], r)
      if kind == "i64" then
        values[name] = r:le_int64()
      elseif kind == "u64" then
        values[name] = r:le_uint64()
      elseif kind == "f64" then
        values[name] = r:le_float()
      else
        values[name] = r:le_uint()
      end
      if opt.time then
        item:add(F[abbr .. ".duration"], r, ns_to_nstime(values[name])):set_generated()
      end
      if opt.bits then
        for _, b in ipairs(BITS[opt.bits]) do item:add_le(F[abbr .. "." .. b[1]], r) end
      end
    end
  end
  if WIRE_SIZE[type_id] < h.payload_len then
    tree:add(F["seamtrack.payload_extension"],
      tvb(base_off + WIRE_SIZE[type_id], h.payload_len - WIRE_SIZE[type_id]))
  end
  return sub, values
end

local function info_text(type_id, seq, v)
  local s = string.format("%s seq=%d", TYPE_NAMES[type_id], seq)
  if type_id == 2 then
    s = s .. " " .. (RESULT_STATUS[v.status] or tostring(v.status)) .. " frame=" ..
        tostring(v.frame)
  elseif type_id == 4 then
    s = s .. " " .. (CONFIG_STATUS[v.status] or tostring(v.status))
  elseif type_id == 9 then
    s = string.format("%s (got %d.%d, sensor speaks %d.%d)", s, v.received_major,
      v.received_minor, v.sensor_major, v.sensor_minor)
  end
  return s
end

-- ---- the dissector ---------------------------------------------------------------

local function dissect(tvb, pinfo, root)
  pinfo.cols.protocol = "SEAMTRACK"
  local tree = root:add(proto, tvb())
  local h = read_header(tvb)
  local src = endpoint(pinfo.src, pinfo.src_port)
  h.dst = endpoint(pinfo.dst, pinfo.dst_port)

  -- what the first pass found decides on every later pass
  local state = frames[pinfo.number]
  local first_pass = not pinfo.visited or state == nil
  if first_pass then
    state = {}
    frames[pinfo.number] = state
    state.to_sensor = sensors[h.dst] == true or
        (pinfo.dst_port == proto.prefs.sensor_port and pinfo.src_port ~= proto.prefs.sensor_port)
  end
  h.to_sensor = state.to_sensor

  local failed, why = validate(tvb, h)
  local other_major = failed == "drop_bad_major"
  add_header(tree, tvb, h, other_major)

  if failed ~= nil then
    tree:add_proto_expert_info(E[failed], why)
  end

  local complete = failed == nil or failed == "drop_bad_field" or failed == "drop_wrong_direction"
  local type_id = h.type
  local values = nil
  if complete then
    if h.header_len > HEADER_SIZE then
      tree:add(F["seamtrack.header_extension"], tvb(HEADER_SIZE, h.header_len - HEADER_SIZE))
    end
    local _
    _, values = add_payload(tree, tvb, h, type_id)
  elseif other_major and h.type == 9 and h.header_len ~= nil and h.header_len >= HEADER_SIZE
      and h.captured >= h.header_len + WIRE_SIZE[9] then
    -- VERSION_REFUSED keeps its type and layout in every major version
    local _
    _, values = add_payload(tree, tvb, h, 9)
  elseif h.magic == nil and h.captured > 0 then
    tree:add(F["seamtrack.payload"], tvb(0))
  elseif h.magic ~= MAGIC and h.captured > 4 then
    tree:add(F["seamtrack.payload"], tvb(4))
  elseif h.captured > HEADER_SIZE then
    tree:add(F["seamtrack.payload"], tvb(HEADER_SIZE))
  end

  -- columns
  if complete or (other_major and values ~= nil) then
    pinfo.cols.info = info_text(type_id, h.seq, values)
    if other_major then pinfo.cols.info:append(" [version " .. h.major .. "]") end
  elseif other_major then
    pinfo.cols.info = string.format("version %d.%d datagram, type %d seq=%d", h.major,
      h.minor or 0, h.type or 0, h.seq or 0)
  else
    pinfo.cols.info = "[Malformed: " .. failed .. "] " .. why
  end
  if failed ~= nil and complete then
    pinfo.cols.info:append(" [" .. failed .. "]")
  end

  -- request/response tracking
  local usable = failed == nil or other_major
  if usable and h.seq ~= nil then
    if first_pass then
      -- requests: the robot -> sensor types, and any datagram of another
      -- major version but a VERSION_REFUSED (answered with VERSION_REFUSED)
      if (REQUEST_TYPES[type_id] and not other_major) or (other_major and type_id ~= 9) then
        if not other_major then sensors[h.dst] = true end
        local key = src .. ">" .. h.dst .. "|" .. (other_major and "v" or "") ..
            tostring(type_id) .. "|" .. h.seq
        requests[key] = { frame = pinfo.number, time = capture_ns(pinfo) }
      end
      local answers = not other_major and ANSWERS[type_id] or nil
      local prefix = ""
      if type_id == 9 and values ~= nil then
        -- the refused datagram: of another major version than 1 (a 1.x
        -- sensor's answer), or a 1.x request refused by a sensor of another
        -- major version
        answers = values.received_type
        prefix = values.received_major ~= VERSION_MAJOR and "v" or ""
      end
      if answers ~= nil and not REQUEST_TYPES[type_id] then
        if not other_major then sensors[src] = true end
        local key = h.dst .. ">" .. src .. "|" .. prefix .. tostring(answers) .. "|" .. h.seq
        local req = requests[key]
        if req ~= nil then
          state.request = req.frame
          state.response_time = capture_ns(pinfo) - req.time
          local req_state = frames[req.frame]
          if req_state ~= nil and req_state.response == nil then
            req_state.response = pinfo.number
          end
        else
          state.no_request = true
        end
      end
    end
    if state.response ~= nil then
      tree:add(F["seamtrack.response_in"], state.response):set_generated()
    end
    if state.request ~= nil then
      tree:add(F["seamtrack.request_in"], state.request):set_generated()
      tree:add(F["seamtrack.response_time"], ns_to_nstime(state.response_time)):set_generated()
    elseif state.no_request then
      tree:add_proto_expert_info(E.no_request)
    end
  end

  -- generated RESULT fields: sensor-clock times from the offsets
  if type_id == 2 and values ~= nil and (failed == nil or failed == "drop_wrong_direction") then
    local rx_to_tx = values.t_tx_ns - values.t_rx_ns
    tree:add(F["seamtrack.result.rx_to_tx_ns"], rx_to_tx):set_generated()
    tree:add(F["seamtrack.result.rx_to_tx_ns.duration"], ns_to_nstime(rx_to_tx)):set_generated()
    if values.frame ~= UInt64(0) then
      tree:add(F["seamtrack.result.t_start_ns"], values.t_rx_ns + values.start_offset_ns)
          :set_generated()
    end
    if values.status == 0 then
      tree:add(F["seamtrack.result.t_seam_ns"], values.t_rx_ns + values.seam_offset_ns)
          :set_generated()
    end
    if state.response_time ~= nil then
      local rtt = state.response_time - rx_to_tx
      tree:add(F["seamtrack.result.wire_round_trip"], ns_to_nstime(rtt)):set_generated()
    end
  end
  return tvb:len()
end

function proto.dissector(tvb, pinfo, root)
  return dissect(tvb, pinfo, root)
end

local function heuristic(tvb, pinfo, root)
  if tvb:len() < 4 or tvb(0, 4):string() ~= MAGIC then return false end
  dissect(tvb, pinfo, root)
  return true
end

proto:register_heuristic("udp", heuristic)

local registered_port = nil
local function register_port()
  local udp = DissectorTable.get("udp.port")
  if registered_port ~= nil then udp:remove(registered_port, proto) end
  registered_port = proto.prefs.sensor_port
  if registered_port ~= 0 then udp:add(registered_port, proto) end
end
function proto.prefs_changed() register_port() end
register_port()
