// The simulated cameras: `sim` renders stripe images of a scenario with the
// vision renderer (rolling readout: every ROI column with the sensor pose at
// its own sample time), `replay` plays a folder of images back, one per
// trigger. Both follow the timing model of camera.hpp, in real or virtual
// time.
//
// Sim motion: the workpiece is fixed in B; the sensor starts at the
// scenario's T_B_S and moves along +x_S at speed_mm_s while weaving along y_S
// with amplitude a and period P: T_B_S(t) = T_B_S0 * Trans(v t, a sin(2 pi t / P), 0),
// t on the sensor clock (ns since its epoch, so that tests can compute the
// ground truth at any t_seam). A weave of +d along y_S moves the seam to
// y_S = y0 - d.
//
// Pose-channel motion (simulation of a closed loop, sim_pose_channel.hpp):
// with `pose_channel` set, the pose of every column comes from the robot
// simulator's samples of its true T_B_S on the sensor clock instead of the
// formula. Before rendering, the camera waits (at most pose_wait_ns) until
// the channel covers the frame's last column; a frame it cannot cover is
// answered camera_timeout (the simulator is behind) or camera_error (the pose
// is older than the ring, or the channel is empty); the camera counts each
// reason and prints the counts when it is destroyed (daemon shutdown).
//
// Frames: S sensor, B base. Units mm, s, ns. Not thread safe beyond the
// Camera contract.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "seamtrack/firmware/camera.hpp"
#include "seamtrack/sim/render.hpp"

namespace seamtrack::firmware {

struct SimMotion {
  double speed_mm_s = 0.0;
  double weave_amplitude_mm = 0.0;
  double weave_period_s = 1.0;
};

// Camera faults the sim camera injects (camera.sim.faults), by the daemon's
// frame number (1, 2, ...; 0 in a field: never) or, for an absent camera,
// from the start of a given frame on for a time:
//  - missing: the frame never arrives; wait_frame gives up after
//    frame_timeout_ns (camera_timeout);
//  - late: the frame arrives late_ns after its readout ends; later than
//    frame_timeout_ns it is given up as missing (camera_timeout), else used;
//  - corrupt: the frame arrives with a damaged payload, which the camera
//    reports (as an incomplete GigE Vision buffer would be): camera_error;
//  - wrong_size: the frame arrives with a payload of another size than the
//    ROI's: camera_error;
//  - gone: from frame gone_at_frame on, for gone_for_ns, the camera answers
//    no trigger (start() fails: camera_error); then it is back.
struct SimFaults {
  std::uint64_t missing_every = 0;
  std::uint64_t late_every = 0;
  Nanos late_ns = 0;
  std::uint64_t corrupt_every = 0;
  std::uint64_t wrong_size_every = 0;
  std::uint64_t gone_at_frame = 0;
  Nanos gone_for_ns = 0;
  Nanos frame_timeout_ns = 20 * kNanosPerMilli;
  bool any() const {
    return missing_every + late_every + corrupt_every + wrong_size_every + gone_at_frame > 0;
  }
};

struct SimCameraOptions {
  TimingModel timing;
  sim::Scenario scenario;
  SimMotion motion;
  std::filesystem::path pose_channel;        // empty: the motion formula above
  Nanos pose_wait_ns = 20 * kNanosPerMilli;  // longest wait for the simulator's poses
  // Fraction of the frames (chosen by a hash of the frame number) rendered
  // with the renderer's weld spatter (artefacts.hpp), as unreliable frames
  // for the robot side's filtering; 0: none.
  double spatter_fraction = 0.0;
  // Render once per configuration and copy that image for every frame
  // (benchmarks at kHz rates); otherwise every frame is rendered with the
  // pose at each column's sample time.
  bool static_content = false;
  SimFaults faults;
  CameraSettings initial;
};

// T_B_S of the sim camera at sensor time t_ns.
Transform sim_T_B_S(const SimCameraOptions& options, double t_ns);

// Throws ConfigError (from the renderer's scenario validation) when the
// scenario does not fit the sensor, std::runtime_error naming the file when
// the pose channel cannot be opened.
std::unique_ptr<Camera> make_sim_camera(const SensorModel& sensor, const SimCameraOptions& options);

struct ReplayCameraOptions {
  TimingModel timing;
  std::filesystem::path folder;  // *.png, played in file-name order
  bool loop = true;              // after the last image start again; else camera_error
  CameraSettings initial;
};

// Loads every image at once (bounded: at most kMaxReplayImages); each must be
// full-frame (the sensor model's image size), 8 or 16 bit grey. Throws
// std::runtime_error naming the file and what is wrong.
inline constexpr std::size_t kMaxReplayImages = 4096;
std::unique_ptr<Camera> make_replay_camera(const SensorModel& sensor,
                                           const ReplayCameraOptions& options);

}  // namespace seamtrack::firmware
