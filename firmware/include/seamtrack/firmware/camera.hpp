// The camera interface of seamtrackd and the timing model the simulated
// backends share (docs/conventions.md, "Time").
//
// One acquisition: start() on the trigger thread (returns at once with the
// start time t_start on the sensor clock: the middle of the first column's
// exposure, the exposure folded in), then wait_frame() on the readout thread
// fills the caller's ROI-sized image and returns when the readout is done.
// configure() changes ROI and exposure between frames only (never while an
// acquisition is started and not yet waited for).
//
// Memory: images are owned by the caller (preallocated frame buffers); a
// backend keeps its own buffers. start() and wait_frame() do not allocate in
// the hardware backends; the simulated camera's renderer works in its own
// preallocated scratch space. Thread safety: start() from one thread,
// wait_frame() and configure() from one other thread, never concurrently
// with each other for the same frame (the daemon's state machine ensures it);
// abort() from any thread.
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <random>
#include <string>

#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/core/time.hpp"
#include "seamtrack/net/protocol.hpp"

namespace seamtrack::firmware {

struct CameraSettings {
  Roi roi;
  Nanos exposure_ns = 100 * kNanosPerMicro;
  bool operator==(const CameraSettings&) const = default;
};

struct CameraInfo {
  net::CameraBackend backend = net::CameraBackend::kSim;
  std::string id;  // model / serial / folder, for CAPABILITIES and logs
  ImageSize image{512, 256};
  int cv_type = CV_8UC1;  // CV_8UC1 or CV_16UC1
  Nanos exposure_min_ns = 1 * kNanosPerMicro;
  Nanos exposure_max_ns = 100 * kNanosPerMilli;
  int min_roi_width = 16;
  int min_roi_height = 4;
};

enum class CameraStatus : std::uint8_t { kOk, kError, kTimeout, kAborted };

class Camera {
 public:
  virtual ~Camera() = default;
  virtual const CameraInfo& info() const = 0;
  virtual const CameraSettings& settings() const = 0;
  // Empty string when applied; else the reason, and the settings are unchanged.
  virtual std::string configure(const CameraSettings& settings) = 0;
  // Starts one acquisition now. `frame` is the daemon's frame counter,
  // `t_rx_ns` the trigger's receive stamp (the virtual-time clock of the
  // simulated backends starts from it).
  virtual CameraStatus start(std::uint64_t frame, Nanos t_rx_ns, Nanos* t_start_ns) = 0;
  // Waits for the frame started last; `image` must be ROI-sized of info().cv_type.
  virtual CameraStatus wait_frame(cv::Mat& image, Nanos* t_ready_ns) = 0;
  // After a wait_frame() that returned kOk: the frame's start time, given
  // start()'s. A backend that starts the acquisition on a thread of its own
  // (the aravis software trigger) knows the true one only then.
  virtual Nanos frame_start_ns(Nanos start_estimate_ns) const { return start_estimate_ns; }
  virtual void abort() {}
};

// Pacing of the simulated backends (sim, replay).
enum class Pace : std::uint8_t {
  kRealTime,  // start() reads the clock; wait_frame() sleeps until the readout ends
  kVirtual,   // times follow from t_rx and the model; nothing sleeps (fast tests)
};

// docs/conventions.md, "Time": t_start = t_trigger + start latency + jitter +
// exposure / 2; readout T_ro scaled by the ROI; column c sampled at
// t_start + (c + 0.5) T_ro / W (ReadoutModel::column_offset_ns).
// Zero-readout mode (latency benchmark): no modelled latency, jitter,
// exposure or readout: t_start is the instant start() runs.
struct TimingModel {
  Pace pace = Pace::kRealTime;
  Nanos start_latency_ns = 20 * kNanosPerMicro;
  Nanos start_jitter_ns = 5 * kNanosPerMicro;  // uniform in [0, jitter)
  bool zero_readout = false;
  ReadoutModel readout;
  std::uint64_t seed = 1;
};

// The timing state of one simulated camera. Not thread safe on its own; the
// camera's start()/wait_frame() discipline serialises it.
class SimTiming {
 public:
  explicit SimTiming(const TimingModel& model);
  // Start time of an acquisition triggered at t_rx_ns (virtual) or now (real).
  Nanos start(Nanos t_rx_ns, Nanos exposure_ns);
  // End of the readout of the frame that started at t_start.
  Nanos readout_end(Nanos t_start_ns, const Roi& roi) const;
  // Sleeps until t (real time only; at once in virtual time).
  void sleep_until(Nanos t_ns) const;
  const TimingModel& model() const { return model_; }

 private:
  TimingModel model_;
  std::mt19937_64 rng_;
};

// Checks an ROI against a camera: inside the image, at least the minimum
// size. Empty string when fine, else the reason naming the numbers.
std::string check_roi(const Roi& roi, const CameraInfo& info);

}  // namespace seamtrack::firmware
