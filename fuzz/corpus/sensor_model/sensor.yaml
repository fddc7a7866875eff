# Default sensor model of the simulated seamtrack sensor (512 x 256 CMOS).
#
# Geometry (derivation in README.md, "The default sensor model"):
#   laser plane   x_S = 0; the laser fans out in y_S and shines along +z_S
#   camera        100 mm from the S origin (the nominal standoff point), its
#                 optical axis tilted 40 deg from the laser direction towards
#                 -x_S (triangulation angle 40 deg), image columns along +y_S,
#                 rows increasing with depth z_S
#   intrinsics    fx = fy = 100 mm / 0.0254 mm = 3937 px, so that 512 columns
#                 cover 13.0 mm across the seam at the standoff (25.4 um/px);
#                 principal point at the array centre; mild barrel distortion
#                 of a 40 mm machine-vision lens
# `seamtrack sensor check testdata/sensor.yaml` prints the derived figures.
image: {width: 512, height: 256}
camera:
  fx: 3937.0
  fy: 3937.0
  cx: 255.5
  cy: 127.5
  dist: [-0.12, 0.35, 0.0002, -0.0001, 0.0]
  T_S_K: {t_mm: [-64.27876096865393, 0.0, -76.60444431189781],
          q_wxyz: [0.6644630243886747, 0.24184476264797525, 0.24184476264797525, 0.6644630243886747]}
laser_plane_S: {n: [1, 0, 0], d_mm: 0}
readout: {full_frame_ms: 3.5, columns: 512, rows: 256}
roi: {x: 0, y: 0, width: 512, height: 256}
