workpiece: {joint: fillet}
path: {T_B_P: {t_mm: [0, 0, 0], q_wxyz: [1, 0, 0, 0]}, pieces: [{length_mm: 50}, {length_mm: 30, radius_mm: 40}]}
