# The paper's section 5 experiment: a straight seam in the middle of the
# field of view, the sensor moved across it with a 1 Hz sine; full frame
# (3.5 ms readout), so a trigger every second cycle (8 ms). The injected total
# delay t_send -> seam sample is 3.4 ms on average: 20 us send latency is
# before t_send, then 100 + 10 (mean of 20 us jitter) wire + 1290 start
# latency + 250 (mean of 0.5 ms sensor jitter) + 1750 (the middle column).
name: delay_sine
robot_model: ../models/staubli_rx160.yaml
sensor_model: ../../testdata/sensor.yaml
T_N_S: {t_mm: [0, 0, 300], q_wxyz: [1, 0, 0, 0]}
seam:
  joint: butt
  gap_mm: 0.1
  T_B_P: {t_mm: [1000, 0, 602.7], q_wxyz: [0, 0, 1, 0]}
  shape: {type: line, length_mm: 60}
motion: {speed_mm_s: 0, lateral_amplitude_mm: 2.0, lateral_frequency_hz: 1.0, duration_s: 10}
robot: {natural_hz: 25, damping: 0.8, encoder_noise_rad: 2.0e-6, integration_step_us: 50}
timing:
  send_latency_us: 20
  wire_delay_us: 100
  wire_jitter_us: 20
  camera_start_latency_us: 1290
  sensor_jitter_us: 500
  processing_us: 700
  robot_clock_offset_ns: 1000123456789
  sensor_clock_offset_ns: -36012345678
trigger_every_cycles: 2
measurement_noise_mm: 0.003
seed: 2
