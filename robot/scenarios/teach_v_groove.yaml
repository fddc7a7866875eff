# Teaching an approximately known V-groove seam: teach_s_curve.yaml's seam
# (S-bends of 5 mm radius, up to 5 mm across L1 -> L2, 250 mm/s) cut as a
# 60 deg V, 2.5 mm deep, with a 0.3 mm root gap in 3.5 mm plates. The seam
# point is the root (docs/conventions.md, "The seam point and its angle"), so the simulator's truth and the
# taught line L1 -> L2 lie depth_mm below the plate surface: the sensor's
# standoff point S passes through the root (p_S near 0) and the plate
# surface is 2.5 mm nearer the sensor.
name: teach_v_groove
robot_model: ../models/staubli_rx160.yaml
sensor_model: ../../testdata/sensor.yaml
# Half the rows (1.75 ms readout, a frame fits the 4 ms cycle with its
# jitter), moved 32 rows towards the sensor from teach_s_curve's y: 64 so that
# the whole profile is in view: the root (z_S = 0) near row 128 and the plate
# surface (z_S = -2.5 mm) near row 62, both about 30 rows inside the ROI.
roi: {x: 0, y: 32, width: 512, height: 128}
T_N_S: {t_mm: [0, 0, 300], q_wxyz: [1, 0, 0, 0]}
seam:
  joint: v_groove
  gap_mm: 0.3               # root gap
  depth_mm: 2.5             # the V below the plate surface
  opening_angle_deg: 60     # full V angle
  plate_thickness_mm: 3.5
  # The plate surface, as in teach_s_curve.yaml (z_P into the material = -z_B).
  T_B_P: {t_mm: [1045, -2.5, 602.7], q_wxyz: [0, 0, 1, 0]}
  shape: {type: s_curve, radius_mm: 5, angle_deg: 60, straight_mm: 10, repeat: 3}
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
