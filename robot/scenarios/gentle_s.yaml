# The closed-loop procedures: the gentle S of robot/TRAJECTORY.md
# ("gentle-s": straight 30, +R80 40 deg, -R60 60 deg, straight 30; 178.7 mm).
# Default of `seamtrack demo --procedure track-known|track-unknown`.
name: gentle_s
robot_model: ../models/staubli_rx160.yaml
sensor_model: ../../testdata/sensor.yaml
# Half the rows (1.75 ms readout) so that a frame fits the 4 ms cycle with its jitter.
roi: {x: 0, y: 64, width: 512, height: 128}
# Sensor on the flange: the standoff point 300 mm out along z_N.
T_N_S: {t_mm: [0, 0, 300], q_wxyz: [1, 0, 0, 0]}
seam:
  joint: butt
  gap_mm: 0.1
  # A plate on a table 603 mm above the base, facing up (z_P into the
  # material = -z_B), the seam running towards -x_B.
  T_B_P: {t_mm: [1045, -2.5, 602.7], q_wxyz: [0, 0, 1, 0]}
  pieces:
    - {length_mm: 30}
    - {radius_mm: 80, angle_deg: 40}
    - {radius_mm: -60, angle_deg: 60}
    - {length_mm: 30}
motion: {speed_mm_s: 250, accel_mm_s2: 5000, lead_mm: 8}
robot: {natural_hz: 25, damping: 0.8, encoder_noise_rad: 2.0e-6, integration_step_us: 50}
timing:
  send_latency_us: 20
  wire_delay_us: 100
  wire_jitter_us: 20
  camera_start_latency_us: 500
  sensor_jitter_us: 500
  processing_us: 700
  robot_clock_offset_ns: 1000123456789
  sensor_clock_offset_ns: -36012345678
  trigger_loss: 0.0
  result_loss: 0.0
trigger_every_cycles: 1
measurement_noise_mm: 0.003
seed: 1
