// Image artefacts of the synthetic stripe renderer: what a real laser-line
// sensor adds to the ideal stripe. Each artefact is switched on separately
// and each random one has its own seed, so a test can vary one artefact while
// the others stay byte-identical. The frame index of RenderOptions is mixed
// into every seed (a simulated camera gets fresh noise per frame).
//
// Intensities are fractions of full scale ("_fs": 1.0 = 255 at 8 bit, 1023
// at 10 bit, 4095 at 12 bit). Pixel positions are FULL-FRAME (column, row).
// Plain values; thread safe to read.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

namespace seamtrack::sim {

// Gaussian read noise of the sensor and ADC, added to every pixel.
struct ReadNoise {
  bool enabled = false;
  std::uint64_t seed = 1;
  double sigma_fs = 0.008;  // ~2 DN at 8 bit
};

// Photon shot noise: Gaussian with variance signal_fs / full_well_e (fs^2),
// i.e. Poisson statistics of a pixel whose full scale is full_well_e electrons.
struct ShotNoise {
  bool enabled = false;
  std::uint64_t seed = 2;
  double full_well_e = 6000.0;
};

// Laser speckle: multiplicative, spatially correlated (grain size in px),
// mean 1, standard deviation `contrast`, on the laser light only.
struct Speckle {
  bool enabled = false;
  std::uint64_t seed = 3;
  double contrast = 0.25;
  double grain_px = 2.0;
};

// Ambient light: a level, linear gradients over the full frame, and
// (glow_fs > 0) a few smooth random glows (arc light, reflections of lamps).
struct Background {
  bool enabled = false;
  std::uint64_t seed = 4;
  double level_fs = 0.03;
  double gradient_u_fs = 0.02;  // change from column 0 to the last column
  double gradient_v_fs = 0.01;  // change from row 0 to the last row
  double glow_fs = 0.0;         // peak of each random glow
  int glow_count = 2;
  double glow_radius_px = 60.0;
};

// Saturation of the stripe's core: the laser light is multiplied by
// `overexposure`, the charge above full scale spills along the column into
// neighbouring rows (blooming: fraction of the excess, spread over about
// bloom_length_px), and the result clips at full scale. Clipping at full
// scale happens always; this switch only adds overexposure and blooming.
struct Saturation {
  bool enabled = false;
  double overexposure = 2.5;
  double bloom_fraction = 0.5;
  double bloom_length_px = 2.0;
};

// A secondary reflection: a weaker ghost stripe. The ghost of column c is the
// true stripe of the mirror column 2 c_seam - c (light reflected off one
// groove wall onto the other), shifted by offset_px rows, over the columns
// within half_span_px of the seam column, `ratio` times as bright and
// sigma_scale times as wide. seed: jitter of offset and ratio per frame.
struct GhostReflection {
  bool enabled = false;
  std::uint64_t seed = 5;
  double ratio = 0.35;
  double offset_px = 14.0;
  double half_span_px = 60.0;
  double sigma_scale = 1.6;
};

// Weld spatter: bright round blobs and straight streaks (glowing particles
// in flight) at random positions in the ROI.
struct Spatter {
  bool enabled = false;
  std::uint64_t seed = 6;
  int blob_count = 6;
  int streak_count = 3;
  double peak_fs = 1.2;         // may exceed 1: clips
  double blob_radius_px = 2.0;  // Gaussian sigma of a blob
  double streak_length_px = 40.0;
  double streak_sigma_px = 0.9;
};

// A dark or occluded stretch of the stripe: full-frame columns [first, last],
// laser light multiplied by `factor` (0 = gone).
struct DropoutSpan {
  int first_column = 0;
  int last_column = 0;
  double factor = 0.0;
};

// Dropouts: the explicit spans, plus random_count random spans of about
// length_px columns, plus (at_seam) one of seam_length_px centred on the
// seam column.
struct Dropouts {
  bool enabled = false;
  std::uint64_t seed = 7;
  std::vector<DropoutSpan> spans;
  int random_count = 0;
  double length_px = 15.0;
  double factor = 0.0;
  bool at_seam = false;
  double seam_length_px = 24.0;
};

struct Artefacts {
  ReadNoise read_noise;
  ShotNoise shot_noise;
  Speckle speckle;
  Background background;
  Saturation saturation;
  GhostReflection ghost;
  Spatter spatter;
  Dropouts dropouts;
};

// The test sets' artefact presets (testdata/README.md): clean (none), noisy
// (read and shot noise, speckle, background with gradients) and hard (noisy
// with stronger speckle, glows, saturation, a ghost, spatter and 2 random
// dropouts). apply_preset switches on and sets the preset's artefacts and
// leaves the seeds and everything else as they are.
enum class ArtefactPreset { kClean, kNoisy, kHard };
void apply_preset(Artefacts& a, ArtefactPreset preset);
// Names on the command line: clean, noisy, hard; nullopt for another.
std::optional<ArtefactPreset> artefact_preset_from_string(std::string_view name);

}  // namespace seamtrack::sim
