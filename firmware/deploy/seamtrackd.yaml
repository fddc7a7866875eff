# seamtrackd example configuration (firmware/doc/config.md lists every key).
# Paths are relative to this file's folder.
sensor_id: sensor-0001
sensor_model: /usr/share/seamtrack/sensor.yaml   # the packaged default model

network:
  interface: ""              # the dedicated NIC to the robot, e.g. enp2s0 (SO_BINDTODEVICE)
  bind_address: 0.0.0.0      # or the NIC's own address
  port: 50200
  allowlist: [127.0.0.1]     # robot controller addresses; empty list: accept any source
  timestamps: software       # none | software | hardware (hardware needs clock: ptp)
  receive_buffer_bytes: 1048576

clock: monotonic             # monotonic | ptp

realtime:
  policy: warn               # off | warn | fatal
  trigger_priority: 80       # SCHED_FIFO
  worker_priority: 70
  trigger_cpu: 1             # isolate this CPU for the trigger thread (isolcpus / systemd),
                             # and steer the robot NIC's interrupt to it (firmware/README.md)
  readout_cpu: 1             # the readout thread; absent: worker_cpu
  worker_cpu: 1              # the vision thread: with the readout thread (firmware/README.md)
  slow_result_ms: 10         # acquisition -> RESULT above this: counted (slow_results) and logged
  lock_memory: true

camera:
  backend: sim               # sim | replay | aravis
  roi: {x: 0, y: 112, width: 512, height: 32}
  exposure_us: 100
  sim:
    pace: real               # real | virtual
    start_latency_us: 20
    start_jitter_us: 5
    zero_readout: false
    motion: {speed_mm_s: 20, weave_amplitude_mm: 0.5, weave_period_s: 1.0}
  # aravis:
  #   device: "Fake_1"           # Aravis device id, serial or camera IP address
  #   enable_fake_interface: true
  #   trigger_source: Software   # or Line1 for a hardware trigger line
  #   frame_timeout_ms: 200
  #   start_latency_us: 10
  #   fake_trigger_frequency_hz: 1000
  # replay:
  #   folder: /var/lib/seamtrack/replay

vision:
  joint: butt                # butt | lap | fillet | v_groove
  stripe_method: gaussian    # centroid | gaussian | steger
  quality_threshold: 0.5
  max_gap_mm: 1.0            # the joint specification's widest gap: wider is low_quality
  tracking:                  # search window around the last ok seam (firmware/README.md)
    half_width_mm: 1.0       # +- mm along y_S; 0 = off (every frame searches the whole ROI)
    max_age_frames: 25       # frames after its ok frame a window is used; then re-acquire
    gap_prior: false         # butt, opt-in: the track's gap tells the gap from a dropout beside it
    root_prior: true         # v_groove: the track's root height sets the root depth (firmware/README.md)
    min_sigma_mm: 0.01       # floor of the track's prediction sigma

presets:
  - {id: 1, roi: {x: 0, y: 64, width: 512, height: 128}, joint: fillet}

frame_buffers: 4

# The live view and /metrics (firmware/doc/live-view.md): off unless given
# here or with --http ADDR:PORT; refused on the robot's address or interface.
# Read-only unless token_file names a file whose first line is the token the
# settings and the recorder's dump need.
# http: {address: "192.168.1.10:8080", token_file: /etc/seamtrack/live-view.token}
# The recorder: the last `frames` frames and RESULTs (128 KiB each, locked),
# dumped on SIGUSR1 or POST /api/recorder/dump into a new folder under `folder`.
# recorder: {frames: 200, folder: /var/lib/seamtrack/recordings}
