// V-groove specifics: steep faces in the extractor (StripeParams::spread_lines)
// and the width a frame cannot give (unknown, never 0).
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <vector>

#include "seamtrack/sim/render.hpp"
#include "seamtrack/vision/pipeline.hpp"
#include "seamtrack/vision/stripe.hpp"
#include "synthetic.hpp"

namespace seamtrack::vision {
namespace {

// An 8-bit ROI: a bright flat line (plate), a steep face of kFaceSlope rows
// per column whose light is spread over many rows at a low peak (its FWHM
// about 8 rows, peak under a quarter of the plate's), then the plate again;
// optionally a glow: a band as wide as the face's line, a little brighter
// than it, that stays at one row over kGlowColumns columns above the face.
constexpr int kWidth = 320, kHeight = 256;
constexpr int kFaceFirst = 140, kFaceColumns = 40;
constexpr double kPlateRow = 60.0, kFaceSlope = 2.5;  // rows per column
constexpr double kPlatePeak = 200.0, kPlateSigma = 1.2;
constexpr double kFaceSigma = 3.5;                    // FWHM 8.2 rows
constexpr double kFacePeak = 45.0, kGlowPeak = 55.0;  // 8-bit units
constexpr int kGlowFirst = kFaceFirst + 10, kGlowColumns = 20;
constexpr double kGlowRow = 20.0;

cv::Mat steep_face_image(bool glow, std::vector<std::optional<double>>* face_rows) {
  std::vector<std::optional<double>> plate(kWidth), face(kWidth), band(kWidth);
  for (int c = 0; c < kWidth; ++c) {
    if (c < kFaceFirst) plate[c] = kPlateRow;
    if (c >= kFaceFirst + kFaceColumns) plate[c] = kPlateRow + kFaceSlope * kFaceColumns;
    if (c >= kFaceFirst && c < kFaceFirst + kFaceColumns)
      face[c] = kPlateRow + kFaceSlope * (c - kFaceFirst + 0.5);
    if (glow && c >= kGlowFirst && c < kGlowFirst + kGlowColumns) band[c] = kGlowRow;
  }
  test::StripeSpec spec;
  spec.sigma_px = kPlateSigma;
  spec.peak = kPlatePeak;
  spec.background = 8.0;
  spec.noise = 2.0;
  spec.seed = 7;
  cv::Mat img = test::stripe_image(kWidth, kHeight, plate, spec);
  test::add_stripe(img, face, kFaceSigma, kFacePeak, 255.0);
  if (glow) test::add_stripe(img, band, kFaceSigma, kGlowPeak, 255.0);
  *face_rows = face;
  return img;
}

struct FaceFound {
  int on_face = 0;  // face columns valid within kOnFacePx of the face's row
  int on_glow = 0;  // face columns whose chosen line is the glow's
};
// A spread line's centre: its light is skewed by the slope within the
// column, the centre is within a row of the face's row at the column centre.
constexpr double kOnFacePx = 1.0;

FaceFound extract_face(const cv::Mat& img, const std::vector<std::optional<double>>& face,
                       bool spread) {
  StripeParams p;
  p.spread_lines = spread;
  StripeExtractor ex(p, kWidth, kHeight);
  StripeColumns out(kWidth);
  EXPECT_EQ(ex.extract(img, Roi{0, 0, kWidth, kHeight}, out), FrameError::kNone);
  FaceFound f;
  for (int c = kFaceFirst; c < kFaceFirst + kFaceColumns; ++c) {
    if (!out.valid[c]) continue;
    if (std::abs(out.row_px[c] - *face[c]) <= kOnFacePx) ++f.on_face;
    if (std::abs(out.row_px[c] - kGlowRow) <= kOnFacePx) ++f.on_glow;
  }
  return f;
}

TEST(SteepFaces, ASpreadFaceIsFoundWithSpreadLines) {
  std::vector<std::optional<double>> face;
  const cv::Mat img = steep_face_image(false, &face);
  const FaceFound off = extract_face(img, face, false);
  const FaceFound on = extract_face(img, face, true);
  std::printf("[steep-face] face columns on the face: without spread_lines %d, with %d of %d\n",
              off.on_face, on.on_face, kFaceColumns);
  // With the option every face column but its two ends (the plates' light
  // shares them) is found.
  constexpr int kEndColumns = 2;
  EXPECT_GE(on.on_face, kFaceColumns - kEndColumns);
  EXPECT_GT(on.on_face, off.on_face);
}

TEST(SteepFaces, AGlowThatStaysAtOneRowGetsNoCreditForItsWidth) {
  // The glow is wider than the flat line and brighter than the face: scored
  // by its integrated light it would beat the face over its columns (the
  // two capped jumps cost less than what its 20 columns gain); it does not
  // move from column to column, so it is scored by its contrast, and the
  // face keeps its columns.
  std::vector<std::optional<double>> face;
  const cv::Mat img = steep_face_image(true, &face);
  const FaceFound on = extract_face(img, face, true);
  std::printf("[steep-face] with a glow: face columns on the face %d, on the glow %d of %d\n",
              on.on_face, on.on_glow, kFaceColumns);
  EXPECT_EQ(on.on_glow, 0);
  constexpr int kEndColumns = 2;
  EXPECT_GE(on.on_face, kFaceColumns - kEndColumns);
}

// Item "unknown is null": a rendered clean V-groove whose +y top plate lies
// outside the field of view gives its root, and its width as NaN (null in
// the JSON of `seamtrack process`, NaN in RESULT), never 0; the same groove
// in the middle of the view gives its width.
TEST(VGrooveWidth, ATopPlateOutsideTheViewMakesTheWidthUnknown) {
  const SensorModel sensor = test::default_sensor();
  PipelineConfig cfg;
  cfg.sensor = sensor;
  cfg.seam.joint = JointType::kVGroove;
  Pipeline pipeline(cfg);
  sim::Scenario sc;
  sc.name = "v_width";
  sc.workpiece.joint = JointType::kVGroove;
  sc.workpiece.gap_mm = 0.2;
  sc.workpiece.depth_mm = 2.0;
  sc.workpiece.plate_thickness_mm = 3.0;
  sc.workpiece.opening_angle_rad = 70.0 * M_PI / 180.0;
  // Clean frames: the seam point within a few um (the clean V-groove set's
  // RMS is 3 um), the width within two columns (0.05 mm).
  constexpr double kSeamTolMm = 0.010, kWidthTolMm = 0.05;
  // Seam y_S: the view spans about -6.5 .. 6.5 mm at this depth; the groove
  // is 2.8 mm wide, so at 5.6 mm its +y top edge (7.0 mm) is outside.
  struct Case {
    double y_mm;
    bool width_known;
  };
  for (const Case c : {Case{0.0, true}, Case{5.6, false}}) {
    sc.placement.T_B_W =
        sim::place_seam_T_S_W(sc.workpiece, Eigen::Vector3d(0.0, c.y_mm, 1.0), 0.0);
    const sim::RenderResult r = sim::render(sensor, sc);
    const SeamMeasurement m = pipeline.process(r.image, r.truth.roi);
    SCOPED_TRACE(c.y_mm);
    ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
    EXPECT_NEAR(m.p_S.y(), r.truth.seam.p_S_mm.y(), kSeamTolMm);
    EXPECT_NEAR(m.p_S.z(), r.truth.seam.p_S_mm.z(), kSeamTolMm);
    if (c.width_known) {
      EXPECT_NEAR(m.width_mm, r.truth.seam.width_mm, kWidthTolMm);
    } else {
      EXPECT_TRUE(std::isnan(m.width_mm)) << m.width_mm;
    }
  }
}

}  // namespace
}  // namespace seamtrack::vision
