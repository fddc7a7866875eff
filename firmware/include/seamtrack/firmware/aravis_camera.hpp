// The `aravis` camera backend: any GenICam camera through Aravis 0.8
// (GigE Vision, USB3 Vision, and Aravis's fake cameras).
//
// Set-up (constructor, start-up only): Mono8 pixels, continuous acquisition
// with TriggerMode On and TriggerSource Software (or a hardware line, e.g.
// Line1), ExposureTime, the ROI as OffsetX/OffsetY/Width/Height, a stream
// with preallocated buffers. Full-frame coordinates are the camera's sensor
// coordinates; the camera's sensor must be at least the sensor model's image.
// An ROI change stops the acquisition, drops the old buffers, pushes buffers
// of the new payload size and starts again (between frames, readout thread).
//
// Timing: start() records the sensor clock just before the software trigger
// command; t_start = that + aravis.start_latency_us (the camera's trigger to
// exposure delay, from its datasheet or a calibration) + exposure / 2. With a
// hardware line trigger the line is wired to the trigger source and t_start
// is counted from t_rx instead. Buffer timestamps are kept for diagnosis
// only: a camera's own clock is not the sensor clock.
//
// Fake cameras ("Fake_1" on the Fake interface, or a GigE Vision fake served
// with arv_gv_fake_camera_new): their trigger polling is raised with
// arv_fake_camera_set_trigger_frequency, and their fill pattern can be
// replaced by the renderer so that the pipeline sees a real stripe.
//
// A camera that disappears (a GigE camera unplugged or powered off, the
// fake camera stopped) and comes back: the link to it (camera, stream,
// trigger sender) fails at the first command that gets no answer or the
// first frame that does not come within frame_timeout_ms. From then on
// start() answers kError at once, without any camera traffic, while the
// backend's supervisor thread closes the old link (on a thread of its own
// when the camera does not answer, as Aravis waits 5 x 500 ms for each
// command) and reopens the camera with a doubling back-off of 10 ms to
// 200 ms. For a GigE Vision camera each attempt is first a GVCP READREG
// from a socket of the backend's own (one datagram, 30 ms at most), so that
// Aravis's 2.5 s open of an absent camera is not paid on every attempt. The
// software trigger command is sent by a thread of the link's own with the
// trigger thread's scheduling and CPU: the trigger thread never waits for
// the camera.
//
// Thread safety: the Camera contract. Throws std::runtime_error naming the
// Aravis call and its message when the camera cannot be set up.
#pragma once

#include <memory>

#include "seamtrack/firmware/camera.hpp"
#include "seamtrack/firmware/daemon_config.hpp"

struct _ArvFakeCamera;

namespace seamtrack::firmware {

std::unique_ptr<Camera> make_aravis_camera(const DaemonConfig& config);

// What the backend's supervisor did: links that failed, reopens that
// succeeded, the time from a failure to the reopen (the last and longest).
struct AravisStats {
  std::uint64_t losses = 0;
  std::uint64_t reopens = 0;
  Nanos last_outage_ns = 0;
  Nanos longest_outage_ns = 0;
};
// False when `camera` is not an aravis camera.
bool aravis_stats(const Camera& camera, AravisStats* stats);

// Replaces a fake camera's fill pattern by images of `scenario` rendered for
// the region each buffer has (static sensor pose). The returned handle owns
// the renderer; keep it alive while the fake camera runs.
class FakeFill;
std::shared_ptr<FakeFill> install_render_fill(_ArvFakeCamera* fake, const SensorModel& sensor,
                                              const sim::Scenario& scenario);

}  // namespace seamtrack::firmware
