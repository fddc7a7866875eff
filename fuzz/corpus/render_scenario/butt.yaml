name: butt_example
workpiece: {joint: butt, gap_mm: 0.2, mismatch_mm: 0.1, plate_thickness_mm: 3}
placement: {p_S_mm: [0, 0.5, 1.0], alpha_deg: 5, yaw_deg: 0}
image: {bit_depth: 8, roi: {x: 0, y: 0, width: 512, height: 256}}
stripe: {sigma_px: 1.3, peak_fs: 0.75}
artefacts:
  read_noise: {seed: 1, sigma_fs: 0.008}
  speckle: {seed: 3, contrast: 0.25, grain_px: 2}
  dropouts: {seed: 7, random_count: 1, spans: [{first_column: 100, last_column: 120, factor: 0.1}]}
