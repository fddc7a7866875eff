workpiece: {joint: v_groove, gap_mm: 0.5, opening_angle_deg: 60, depth_mm: 2}
T_S_W: {t_mm: [0, 0, 1], q_wxyz: [1, 0, 0, 0]}
