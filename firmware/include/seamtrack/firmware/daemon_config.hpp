// seamtrackd's configuration file (YAML; firmware/deploy/seamtrackd.yaml is
// the annotated example, firmware/doc/config.md lists every key).
//
// load_daemon_config() reads and validates the whole file before anything
// starts: an unknown key, a missing file, a value out of range or a bad
// combination throws ConfigError whose message names the file, the key and
// the reason, so the daemon never starts half-configured. Paths in the file
// are relative to the file's folder. Start-up only (allocates, throws).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "seamtrack/core/config.hpp"
#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/firmware/camera.hpp"
#include "seamtrack/firmware/realtime.hpp"
#include "seamtrack/firmware/sim_camera.hpp"
#include "seamtrack/net/protocol.hpp"
#include "seamtrack/net/udp.hpp"
#include "seamtrack/vision/stripe.hpp"

namespace seamtrack::firmware {

struct RealtimeConfig {
  RealtimePolicy policy = RealtimePolicy::kWarn;
  int trigger_priority = 80;  // SCHED_FIFO, trigger thread
  int worker_priority = 70;   // readout and vision threads
  int trigger_cpu = -1;       // -1: not pinned
  int worker_cpu = -1;        // vision thread
  int readout_cpu = -1;       // readout thread; the config's default is worker_cpu
  bool lock_memory = true;    // lock the daemon's memory (firmware/README.md, "Memory")
  // A frame whose acquisition start -> RESULT sent takes longer is counted
  // (slow_results) and logged by the service thread.
  Nanos slow_result_ns = 10 * kNanosPerMilli;
};

struct AravisConfig {
  std::string device;                       // Aravis device id ("Fake_1", a serial, an IP address)
  bool enable_fake_interface = false;       // arv_enable_interface("Fake")
  std::string trigger_source = "Software";  // or a hardware line ("Line1")
  Nanos frame_timeout_ns = 200 * kNanosPerMilli;
  Nanos start_latency_ns = 0;  // the camera's trigger-to-exposure delay (datasheet)
  int stream_buffers = 4;
  double fake_trigger_frequency_hz = 0.0;  // > 0: raise the fake camera's trigger polling
  bool fake_fill_render = true;            // fake cameras: frames rendered from the sim scenario
};

struct Preset {
  std::uint16_t id = 0;
  std::optional<Roi> roi;
  std::optional<Nanos> exposure_ns;
  std::optional<JointType> joint;
  std::optional<vision::StripeMethod> method;
};

// Tracking mode (vision.tracking): per pipeline (joint type, stripe method)
// the last ok seam's y_S is kept, with its velocity from the ok result
// before it; while it is at most max_age_frames frames old (camera frames,
// whatever their results) the seam is looked for only within
// +- half_width_mm of its predicted y_S (vision::SeamWindow). Only ok results feed
// it; a preset or ROI change drops it, and so does its age: the next frame
// searches the whole ROI again (re-acquisition). half_width_mm 0: off.
//
// With gap_prior (butt joints), once the track has three prediction
// residuals it also passes its prior (vision::SeamWindow::expected_gap_mm,
// center_sigma_mm): the ok results' gap (exponential mean, weight
// kGapWeight) and the RMS of its prediction residuals (exponential mean of
// their squares, at least min_sigma_mm) times sqrt(frames since the last ok
// one). A dark stretch wider than the gap is then read as the gap beside a
// dropout where the prediction tells the side, and low_quality where not.
//
// With root_prior (V-groove pipelines; on by default), once the track has
// kMinRootFrames ok results it passes their root height
// (vision::SeamWindow::expected_root_height_mm: the root above the faces'
// intersection; exponential mean, weight kGapWeight), the frames' scatter
// about it (frame_root_sigma_mm: the root mean square of each frame's
// deviation from the mean before it, exponential mean of weight kGapWeight,
// at least kMinRootSigmaMm, at most kMaxRootSigmaMm or no prior) and the
// mean's own sigma (that scatter times
// sqrt(kGapWeight / (2 - kGapWeight)), a third of it). A frame whose root
// agrees within 3 sigma is set by both; one that does not is low_quality,
// and after kMaxRootMismatches such frames in a row (a step in the root
// gap) the track measures its root height anew: the next frame goes without
// the prior, and the prior returns after kMinRootFrames ok results.
// Unlike the gap, the root height does not change where the laser line
// crosses the seam obliquely (bends), so this prior is on by default.
struct TrackingConfig {
  static constexpr double kGapWeight = 0.2;         // per ok result
  static constexpr double kResidualWeight = 0.2;    // per ok result with a prediction
  static constexpr int kMinResiduals = 3;           // before the prior is passed
  static constexpr int kMinRootFrames = 5;          // ok results before the root prior is passed
  static constexpr double kMinRootSigmaMm = 0.002;  // floor of a frame's root sigma
  static constexpr int kMaxRootMismatches = 3;      // frames against the root, then re-measure
  // A track whose frames scatter more than this about their mean root
  // height does not pass it (the height is changing: its mean lags, and a
  // wide scatter would let it pull frames off by tens of um).
  static constexpr double kMaxRootSigmaMm = 0.025;
  // After a frame that was not ok the window spans from the last ok
  // position to the prediction, widened by this many half widths per such
  // frame (a seam that accelerated out of it, or stopped).
  static constexpr double kMissGrowth = 1.0;
  // The track from agreeing answers (gap_prior on; ConsensusTrack,
  // firmware/README.md, "Tracking"): ok and refused (low_quality) answers'
  // seam points and gaps. Why: a dropout beside the gap or a hole elsewhere
  // changes from frame to frame, the seam does not; on hard butt frames a
  // third of the refused answers lie within 25 um of the seam, the wrong
  // readings scatter. Chosen on TrackingHard's seed 20 (in sample; seeds
  // 21-23 out of sample), in process with lines over the frame index:
  // The frames looked back on: 6 / 8 / 10 gave ok on 31 / 38 / 44 of 225
  // frames.
  static constexpr std::uint64_t kConsensusFrames = 10;
  // Answers on one line that make a set: three (two always lie on a line).
  static constexpr int kConsensusMinAgree = 3;
  // A set's answers lie within this of its line: about the hard target's
  // seam RMS (25 um), the scatter of right answers.
  static constexpr double kConsensusAgreeMm = 0.03;
  // Their gaps within SeamWindow::kPriorGapTolMm plus this fraction of the
  // pair's mean gap (the gap's own reading scatter grows with the gap).
  static constexpr double kConsensusGapRel = 0.1;
  // A line steeper than this is no seam's (20 mm/s: a straight seam at up
  // to 10 deg to a path at 115 mm/s, 7 m/min; the S-curves that move faster
  // run with gap_prior off). In the daemon 8 mm/s gives the same ok counts
  // on seeds 20, 22, 23 (seed 21: 79 against 77 of 228).
  static constexpr double kConsensusMaxSpeedMmPerNs = 20.0e-9;
  // The prior's sigma, at least (the set's RMS residual when larger). In
  // the daemon, seed 20 (seeds 21 / 22 / 23): 10 um gave ok on 38 (74 / 67 /
  // 67) frames, 20 um 51 (77 / 70 / 71), 30 um 50 (78 / 70 / 73) but ok
  // answers on frames the truth flags 62 um (seed 21: 110 um) off. A held
  // line passes no prior (ConsensusTrack::window).
  static constexpr double kConsensusMinSigmaMm = 0.02;
  // A set passes the gap prior only where its gap is evidenced: one of its
  // answers was accepted by its geometry (ok, or refused with q_geometry >
  // 0), or kConsensusMinAgree of its own gap readings (not the track's gap
  // read back, gap_from_track) agree within this: two columns (2 x 25.4
  // um). Else it gives the window alone. Why: refused answers the geometry
  // rejected read the gap within tolerance one time in four (a dropout or
  // a step's shadow beside the gap, often alike frame after frame), and
  // sets of them gave gap priors 0.2-0.5 mm too wide, with ok answers
  // 0.12-0.23 mm off under them. TrackingHard on even triggers, seeds 20-33
  // (chosen on them), ok / wrong: no rule 980 / 10; refused answers wider
  // than vision.max_gap_mm kept out (SeamTrack) 1010 / 2; and evidence
  // alone 747 / 0, or with own readings within 0.025 / 0.04 / 0.05 / 0.06
  // mm 866 / 899 / 975 / 999 ok, 0 / 0 / 0 / 8 wrong. Out of sample (seeds
  // 34-45): 831 / 4 without, 825 / 3 with it (none of the 3 from a set of
  // rejected readings); with SeamTrack's own checks on the answer (a step
  // read under an evidenced wider gap; a refused answer below
  // kMinAcceptedSupport evidences nothing) 821 / 1. The narrowest
  // kConsensusMinAgree of the set's own readings, not all of them (a
  // dropout beside the gap widens one frame's reading, not the others'),
  // with the set's line fitted to all its answers (ConsensusTrack): even
  // triggers 982 / 0 -> 997 / 0, seeds 34-45 829 / 1 -> 847 / 1. Any
  // kConsensusMinAgree of them (readings widened alike above a narrower
  // one): 998 / 0 and 846 / 1, but a prior 0.14 mm too wide on seed 38 and,
  // in the daemon's own run, an ok answer 0.12 mm off under it.
  static constexpr double kConsensusTightGapMm = 0.05;
  double half_width_mm = 1.0;  // mm along y_S each side; 0 = tracking off
  int max_age_frames = 25;     // frames (100 ms at 250 Hz) a window outlives its ok frame
  bool gap_prior = false;      // pass the track's gap and prediction sigma (butt); opt-in
  double min_sigma_mm = 0.01;  // floor of the prediction's sigma, mm
  bool root_prior = true;      // pass the track's root height (v_groove)
  bool enabled() const { return half_width_mm > 0.0; }
};

struct VisionConfig {
  JointType joint = JointType::kButt;
  vision::StripeMethod method = vision::StripeMethod::kGaussian;
  double quality_threshold = 0.5;
  // The joint specification's widest butt gap / V-groove root gap, mm: a
  // wider measured gap is taken for a dropout beside the gap and reported
  // low_quality (vision::SeamParams::max_gap_mm).
  double max_gap_mm = 1.0;
  TrackingConfig tracking;
};

// The live view (firmware/doc/live-view.md): an HTTP server at address:port,
// off unless configured (http.address or --http). Never on the robot's
// dedicated interface (check_http_address()). Read-only unless token_file is
// given: then a request carrying that file's token may change the settings
// and start a recorder dump.
struct HttpConfig {
  bool enabled = false;
  std::string address;               // IPv4, as given
  std::uint16_t port = 0;            // 0: any free port
  std::filesystem::path token_file;  // empty: read-only
  std::string token;                 // the file's first line, read at load time
};

// The recorder (firmware/doc/live-view.md, "The recorder"): the last
// `frames` frames and RESULTs in a preallocated ring (0: off), dumped into a
// new folder under `folder`.
struct RecorderConfig {
  int frames = 0;
  std::filesystem::path folder;
};
inline constexpr int kMaxRecorderFrames = 4096;  // = kMaxReplayImages: a dump replays whole

// The token of a token file: its first line without trailing white space.
// Throws ConfigError naming the file (`source`, `key`) when it is missing,
// unreadable or the token is empty.
std::string read_token_file(const std::filesystem::path& file, const std::string& source,
                            const std::string& key);

// Parses "A.B.C.D:PORT" into `out` (address, port); false if malformed.
bool parse_http_address(const std::string& text, HttpConfig* out);
// Empty when the live view may listen at http.address; else why not: the
// address is the robot's (network.bind_address), or lies on network.interface,
// or is 0.0.0.0 while the robot has a dedicated address or interface.
std::string check_http_address(const HttpConfig& http, const net::UdpOptions& udp);

struct DaemonConfig {
  std::string source;  // the file, for messages
  std::string sensor_id = "seamtrack";
  SensorModel sensor;
  net::UdpOptions udp;
  net::ClockState clock = net::ClockState::kMonotonic;
  RealtimeConfig realtime;
  net::CameraBackend backend = net::CameraBackend::kSim;
  CameraSettings camera;  // initial ROI and exposure
  SimCameraOptions sim;
  ReplayCameraOptions replay;
  AravisConfig aravis;
  VisionConfig vision;
  std::vector<Preset> presets;
  int frame_buffers = 4;  // preallocated frames between readout and vision (2..16)
  HttpConfig http;
  RecorderConfig recorder;
};

// Every key the parser accepts, as its path in the file ("network.port",
// "camera.sim.motion.speed_mm_s", "presets[].roi.x"); keys whose value is a
// map are given through their own keys. firmware/README.md describes each.
std::vector<std::string> known_config_keys();

DaemonConfig load_daemon_config(const std::filesystem::path& file);
// `base_dir` resolves relative paths.
DaemonConfig parse_daemon_config(const ConfigNode& root, const std::filesystem::path& base_dir);

// The vision StripeMethod for a wire code (0 = the configured default).
std::optional<vision::StripeMethod> stripe_method_from_wire(std::uint8_t code,
                                                            vision::StripeMethod fallback);

}  // namespace seamtrack::firmware
