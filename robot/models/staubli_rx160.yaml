# Staubli RX160 (6 axes, spherical wrist), standard Denavit-Hartenberg table.
#
# Where the numbers come from:
#   * Link lengths, joint limits and velocity limits: the ROS-Industrial
#     description of the RX160 (github.com/ros-industrial/staubli,
#     staubli_rx160_support/urdf/rx160_macro.xacro), which takes them from
#     Staubli's RX160 data sheet: shoulder height 550 mm above the mounting
#     face, shoulder offset 150 mm, upper arm 825 mm, forearm 625 mm, wrist
#     centre to flange 110 mm; limits +-160, +-137.5, +-150, +-270,
#     -105..+120, +-270 deg; 200, 200, 255, 315, 360, 870 deg/s.
#   * The DH table below is our own derivation from that geometry (the URDF
#     gives joint origins and axes, not DH parameters). The offsets make
#     q = 0 Staubli's zero: upper arm and forearm pointing straight up, every
#     frame parallel to B, the flange at (150, 0, 2110) mm. The joint axes and
#     directions are the URDF's (z, y, y, z, y, z in B at q = 0);
#     tests/robot/kinematics_test.cpp checks the table against a chain built
#     directly from the URDF's joint origins and axes.
#
# Convention: T_{i-1,i} = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
# B is on the mounting face under axis 1 (z up, x forward); N is the flange
# (z out of the flange face), as Staubli's tool-less "flange" frame.
name: staubli_rx160
dh_convention: standard
joints:
  - {a_mm: 150.0, alpha_deg: -90.0, d_mm: 550.0, offset_deg: 0.0,   min_deg: -160.0, max_deg: 160.0, max_velocity_deg_s: 200.0}
  - {a_mm: 825.0, alpha_deg: 0.0,   d_mm: 0.0,   offset_deg: -90.0, min_deg: -137.5, max_deg: 137.5, max_velocity_deg_s: 200.0}
  - {a_mm: 0.0,   alpha_deg: 90.0,  d_mm: 0.0,   offset_deg: 90.0,  min_deg: -150.0, max_deg: 150.0, max_velocity_deg_s: 255.0}
  - {a_mm: 0.0,   alpha_deg: -90.0, d_mm: 625.0, offset_deg: 0.0,   min_deg: -270.0, max_deg: 270.0, max_velocity_deg_s: 315.0}
  - {a_mm: 0.0,   alpha_deg: 90.0,  d_mm: 0.0,   offset_deg: 0.0,   min_deg: -105.0, max_deg: 120.0, max_velocity_deg_s: 360.0}
  - {a_mm: 0.0,   alpha_deg: 0.0,   d_mm: 110.0, offset_deg: 0.0,   min_deg: -270.0, max_deg: 270.0, max_velocity_deg_s: 870.0}
T_B_0: {t_mm: [0, 0, 0], q_wxyz: [1, 0, 0, 0]}
T_6_N: {t_mm: [0, 0, 0], q_wxyz: [1, 0, 0, 0]}
# A welding pose: forearm horizontal, flange pointing down.
home_deg: [0.0, 20.0, 100.0, 0.0, 60.0, 0.0]
