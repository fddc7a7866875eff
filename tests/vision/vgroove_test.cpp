// V-groove specifics: steep faces in the extractor (StripeParams::spread_lines),
// the tilted V-groove scenes with the option off and on side by side with
// the reasons frames are refused, and the width a frame cannot give
// (unknown, never 0).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "seamtrack/sim/render.hpp"
#include "seamtrack/vision/pipeline.hpp"
#include "seamtrack/vision/profile.hpp"
#include "seamtrack/vision/seam_features.hpp"
#include "seamtrack/vision/stripe.hpp"
#include "seamtrack/vision/stripe_steep.hpp"
#include "synthetic.hpp"
#include "vgroove_census.hpp"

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

// The plates' stripe of the steep-face frames, on a noisy background.
test::StripeSpec plate_spec() {
  test::StripeSpec spec;
  spec.sigma_px = kPlateSigma;
  spec.peak = kPlatePeak;
  spec.background = 8.0;
  spec.noise = 2.0;
  spec.seed = 7;
  return spec;
}

cv::Mat steep_face_image(bool glow, std::vector<std::optional<double>>* face_rows,
                         double face_sigma = kFaceSigma, double slope = kFaceSlope) {
  std::vector<std::optional<double>> plate(kWidth), face(kWidth), band(kWidth);
  for (int c = 0; c < kWidth; ++c) {
    if (c < kFaceFirst) plate[c] = kPlateRow;
    if (c >= kFaceFirst + kFaceColumns) plate[c] = kPlateRow + slope * kFaceColumns;
    if (c >= kFaceFirst && c < kFaceFirst + kFaceColumns)
      face[c] = kPlateRow + slope * (c - kFaceFirst + 0.5);
    if (glow && c >= kGlowFirst && c < kGlowFirst + kGlowColumns) band[c] = kGlowRow;
  }
  cv::Mat img = test::stripe_image(kWidth, kHeight, plate, plate_spec());
  test::add_stripe(img, face, face_sigma, kFacePeak, 255.0);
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

// ---- the steep-face pass after the extractor (stripe_steep.hpp) ----
// The default extractor, then recover_steep_faces on its result; a column
// the pass filled counts in off_face unless it lies on the face.
struct PassFound {
  FaceFound found;
  int filled = 0, off_face = 0;
};
PassFound extract_and_recover(const cv::Mat& img, const std::vector<std::optional<double>>& face,
                              const SteepFaceParams& params = SteepFaceParams{},
                              double on_face_px = kOnFacePx) {
  StripeExtractor ex(StripeParams{}, kWidth, kHeight);
  StripeColumns out(kWidth);
  EXPECT_EQ(ex.extract(img, Roi{0, 0, kWidth, kHeight}, out), FrameError::kNone);
  const StripeColumns before = out;
  PassFound r;
  r.filled = recover_steep_faces(params, img, 65535.0, out);
  EXPECT_EQ(out.valid_count, before.valid_count + r.filled);
  for (int c = 0; c < kWidth; ++c) {
    if (!out.valid[c]) continue;
    const bool on = face[c] && std::abs(out.row_px[c] - *face[c]) <= on_face_px;
    if (!before.valid[c] && !on) ++r.off_face;
    if (c < kFaceFirst || c >= kFaceFirst + kFaceColumns) continue;
    if (on) ++r.found.on_face;
    if (std::abs(out.row_px[c] - kGlowRow) <= kOnFacePx) ++r.found.on_glow;
  }
  return r;
}

TEST(SteepFacePass, FillsTheSpreadFaceTheExtractorLeftEmpty) {
  std::vector<std::optional<double>> face;
  const cv::Mat img = steep_face_image(false, &face);
  const FaceFound off = extract_face(img, face, false);
  const PassFound on = extract_and_recover(img, face);
  std::printf("[steep-pass] face columns on the face: extractor %d, with the pass %d of %d\n",
              off.on_face, on.found.on_face, kFaceColumns);
  // Every face column but its two ends (the plates' light shares them) is
  // on the face, and the extractor alone leaves most of them empty; every
  // column the pass fills is on the face.
  constexpr int kEndColumns = 2;
  EXPECT_GE(on.found.on_face, kFaceColumns - kEndColumns);
  EXPECT_LT(off.on_face, kFaceColumns / 2);
  EXPECT_GE(on.filled, on.found.on_face - off.on_face);
  EXPECT_EQ(on.off_face, 0);
}

TEST(SteepFacePass, FillsTheMirroredFaceToo) {
  // The frame upside down: the face falls where it rose, and the slope
  // search finds it among the other sign's slopes (each sign is searched,
  // or skipped where its rows hold no ridge, on its own).
  std::vector<std::optional<double>> face;
  const cv::Mat img = steep_face_image(false, &face);
  cv::Mat flipped;
  cv::flip(img, flipped, 0);
  for (auto& row : face)
    if (row) row = (kHeight - 1) - *row;
  const PassFound on = extract_and_recover(flipped, face);
  constexpr int kEndColumns = 2;
  EXPECT_GE(on.found.on_face, kFaceColumns - kEndColumns);
  EXPECT_EQ(on.off_face, 0);
}

TEST(SteepFacePass, FillsAFaceAsWideAsTheWidestStripeAtTheSteepestSlope) {
  // A line's light spreads along a column over its perpendicular width
  // times sqrt(1 + slope^2), and over the slope's rows the column spans:
  // the scenes' widest stripe (sigma 2 px, synthetic.hpp kSceneRanges) at
  // the steepest slope its base window serves (5 rows per column) has an FWHM of
  // 29 rows along the column. Its ridge must fit in the search window and
  // under max_fwhm_px (a window of 12 rows each side and 20 rows of FWHM
  // lost such faces on noisy frames, refused).
  // The face rises kWideSlope rows per column (it and the plate beyond stay
  // in the image).
  // With half_px_per_slope the window grows on steeper paths: this window,
  // search_half_px, serves slopes up to search_half_px / half_px_per_slope.
  constexpr double kWideSlope = 4.5;
  const SteepFaceParams sp;
  const double max_slope = sp.half_px_per_slope > 0.0
                               ? std::min(sp.max_slope_px, sp.search_half_px / sp.half_px_per_slope)
                               : sp.max_slope_px;
  constexpr double kFwhmPerSigma = 2.3548;  // a Gaussian's FWHM / sigma
  const double sigma = test::kSceneRanges.sigma_px[1] * std::sqrt(1.0 + max_slope * max_slope) +
                       max_slope / kFwhmPerSigma;
  std::vector<std::optional<double>> face;
  const cv::Mat img = steep_face_image(false, &face, sigma, kWideSlope);
  const FaceFound off = extract_face(img, face, false);
  const PassFound on = extract_and_recover(img, face);
  std::printf(
      "[steep-pass] a face of sigma %.1f rows: on the face extractor %d, with the pass %d of %d "
      "(filled %d)\n",
      sigma, off.on_face, on.found.on_face, kFaceColumns, on.filled);
  // Its two end columns share the plates' light; a wide line's centroid is
  // within kOnFacePx of the face's row on all but a few more.
  constexpr int kEndColumns = 4;
  EXPECT_GE(on.found.on_face, kFaceColumns - kEndColumns);
  EXPECT_EQ(on.off_face, 0);
}

// Speckle on a wide ridge (a steep face of the scenes' widest stripe,
// sigma 2 px, at kSpeckleSlope rows per column: an FWHM of about 20 rows
// along the column), made deterministic: a dark grain of kGrainRows rows
// kGrainOffsetPx from the ridge's centre, above it on even columns and below
// on odd ones (kind kGrains); or the ridge's centre moved kZigzagPx off the
// face's line, up and down from column to column (kind kZigzag: speckle
// moves a wide ridge's centroid by a few rows, 95 % of them within 2.4-4.5
// rows at an FWHM of 12-30 on noisy frames).
constexpr double kSpeckleSlope = 3.5;
constexpr int kGrainRows = 2;
constexpr double kGrainOffsetPx = 2.0;
constexpr double kZigzagPx = 1.5;
enum class Speckle { kGrains, kZigzag };
cv::Mat speckled_face_image(Speckle kind, std::vector<std::optional<double>>* face_rows) {
  constexpr double kFwhmPerSigma = 2.3548;  // a Gaussian's FWHM / sigma
  const double sigma =
      test::kSceneRanges.sigma_px[1] * std::sqrt(1.0 + kSpeckleSlope * kSpeckleSlope) +
      kSpeckleSlope / kFwhmPerSigma;
  cv::Mat img = steep_face_image(false, face_rows, sigma, kSpeckleSlope);
  if (kind == Speckle::kZigzag) {
    // The same plates, the face painted again with its centre moved.
    std::vector<std::optional<double>> moved(kWidth);
    for (int c = kFaceFirst; c < kFaceFirst + kFaceColumns; ++c)
      moved[c] = *(*face_rows)[c] + (c % 2 ? -kZigzagPx : kZigzagPx);
    std::vector<std::optional<double>> plate(kWidth);
    for (int c = 0; c < kWidth; ++c) {
      if (c < kFaceFirst) plate[c] = kPlateRow;
      if (c >= kFaceFirst + kFaceColumns) plate[c] = kPlateRow + kSpeckleSlope * kFaceColumns;
    }
    img = test::stripe_image(kWidth, kHeight, plate, plate_spec());
    test::add_stripe(img, moved, sigma, kFacePeak, 255.0);
    *face_rows = moved;
    return img;
  }
  for (int c = kFaceFirst; c < kFaceFirst + kFaceColumns; ++c) {
    const int r0 = static_cast<int>(std::lround(
        *(*face_rows)[c] + (c % 2 ? kGrainOffsetPx : -kGrainOffsetPx - kGrainRows + 1)));
    for (int r = r0; r < r0 + kGrainRows; ++r)
      if (r >= 0 && r < kHeight) img.at<std::uint8_t>(r, c) = 8;  // the background
  }
  return img;
}

// A dark grain inside a wide ridge cuts its light below half its peak over
// two 3-row sums: the ridge's extent goes on across it (bridge_rows), so
// its centroid stays on the face. Stopped at the grain, the ridge's window
// is a part of it, its centroid about 4 rows off towards the other side,
// alternating from column to column: nothing is filled.
TEST(SteepFacePass, AWideRidgeExtendsAcrossADarkSpeckleGrain) {
  std::vector<std::optional<double>> face;
  const cv::Mat img = speckled_face_image(Speckle::kGrains, &face);
  // The grain's missing light moves the centroid by a fraction of a row
  // (2 rows 2-3 rows from the centre of about 20 above half: 0.4 row), the
  // image's noise by a little more.
  constexpr double kGrainTolPx = 1.5;
  const PassFound on = extract_and_recover(img, face, SteepFaceParams{}, kGrainTolPx);
  SteepFaceParams off_params;
  off_params.bridge_rows = 0;
  const PassFound off = extract_and_recover(img, face, off_params, kGrainTolPx);
  std::printf(
      "[steep-pass] dark grains in a wide face: on the face with bridging %d, without %d of %d\n",
      on.found.on_face, off.found.on_face, kFaceColumns);
  // All but the face's ends (their columns share the plates' light).
  constexpr int kEndColumns = 4;
  EXPECT_GE(on.found.on_face, kFaceColumns - kEndColumns);
  EXPECT_EQ(on.off_face, 0);
  EXPECT_LT(off.found.on_face, kFaceColumns / 2);
}

// A wide ridge's centroid moved a couple of rows from column to column
// (speckle) is on the path within max_offset_fwhm of its FWHM (here 5 of
// its ~20 rows): the face is followed. Within max_offset_px (2 rows) alone,
// a path from one moved centre misses the next by twice kZigzagPx: nothing
// is filled.
TEST(SteepFacePass, AWideRidgesToleranceGrowsWithItsWidth) {
  std::vector<std::optional<double>> face;
  const cv::Mat img = speckled_face_image(Speckle::kZigzag, &face);
  const PassFound on = extract_and_recover(img, face);
  SteepFaceParams off_params;
  off_params.max_offset_fwhm = 0.0;
  const PassFound off = extract_and_recover(img, face, off_params);
  std::printf(
      "[steep-pass] a zigzag wide face: on the face with the width's tolerance %d, with 2 rows %d "
      "of %d\n",
      on.found.on_face, off.found.on_face, kFaceColumns);
  constexpr int kEndColumns = 4;  // as above
  EXPECT_GE(on.found.on_face, kFaceColumns - kEndColumns);
  EXPECT_EQ(on.off_face, 0);
  EXPECT_LT(off.found.on_face, kFaceColumns / 2);
}

// The path starts at the piece's end column's centroid. Where that column
// is the corner (it holds the plate's line and the face's first light), the
// centroid lies between the two lines: here kAnchorOffPx rows off the face's
// line towards the plate, more than the centroid tolerance (max_offset_px).
// Every straight path from it up to the face's slope, max_slope_px, misses
// the face's first column; the search reaches max_offset_px / search_columns
// rows per column further, and such a path meets the face within the
// tolerance from its first column on: the face is followed.
TEST(SteepFacePass, AFaceAtTheSteepestSlopeIsFoundFromACornerColumn) {
  SteepFaceParams p;
  p.max_slope_px = 4.0;       // the face's slope: the face and the plate beyond stay in the image
  p.half_px_per_slope = 0.0;  // the window search_half_px (FWHM 8 rows of 30)
  p.max_offset_fwhm = 0.0;    // the tolerance max_offset_px alone (the face's FWHM: 8 rows)
  // Halfway between the tolerance and the tolerance plus the search's extra reach.
  const double kAnchorOffPx = p.max_offset_px + 0.5 * p.max_offset_px / p.search_columns;
  std::vector<std::optional<double>> face;
  const cv::Mat img = steep_face_image(false, &face, kFaceSigma, p.max_slope_px);
  StripeExtractor ex(StripeParams{}, kWidth, kHeight);
  StripeColumns out(kWidth);
  ASSERT_EQ(ex.extract(img, Roi{0, 0, kWidth, kHeight}, out), FrameError::kNone);
  // The plate's piece's last column (the extractor also takes the face's
  // first columns, whose light the plate's shares): its row moved onto a
  // corner's centroid, kAnchorOffPx before the face's line there.
  int anchor = kFaceFirst - 1;
  ASSERT_TRUE(out.valid[anchor]);
  while (out.valid[anchor + 1]) ++anchor;
  ASSERT_LT(anchor, kFaceFirst + 4);
  out.row_px[anchor] =
      static_cast<float>(kPlateRow + p.max_slope_px * (anchor - kFaceFirst + 0.5) - kAnchorOffPx);
  // The far plate's first column moved off the face by several tolerances:
  // only the search from the near corner can find the face.
  int far = anchor + 1;
  while (!out.valid[far]) ++far;
  ASSERT_GT(far, kFaceFirst + kFaceColumns - 5);
  out.row_px[far] += static_cast<float>(4.0 * p.max_offset_px);
  const StripeColumns before = out;
  recover_steep_faces(p, img, 65535.0, out);
  int on_face = 0, off_face = 0;
  for (int c = kFaceFirst; c < kFaceFirst + kFaceColumns; ++c) {
    if (before.valid[c] || !out.valid[c]) continue;
    if (std::abs(out.row_px[c] - *face[c]) <= kOnFacePx)
      ++on_face;
    else
      ++off_face;
  }
  std::printf(
      "[steep-pass] a face at the steepest slope from a corner column %.2f rows off: "
      "filled on the face %d, off it %d of %d\n",
      kAnchorOffPx, on_face, off_face, kFaceColumns);
  // The face's first half at least: from the corner column on (the far
  // plate's piece starts the search from the other end too).
  EXPECT_GE(on_face, kFaceColumns / 2);
  EXPECT_EQ(off_face, 0);
}

TEST(SteepFacePass, FillsNoColumnOffTheFaceBesideAGlow) {
  // The extractor takes the glow over its 20 columns (a valid line the
  // pass does not revisit); the face's empty columns on either side of it
  // are filled on the face only, never at the glow's row.
  std::vector<std::optional<double>> face;
  const cv::Mat img = steep_face_image(true, &face);
  const FaceFound off = extract_face(img, face, false);
  const PassFound on = extract_and_recover(img, face);
  std::printf("[steep-pass] with a glow: on the face extractor %d, with the pass %d; filled %d\n",
              off.on_face, on.found.on_face, on.filled);
  EXPECT_EQ(on.off_face, 0);
  EXPECT_GT(on.found.on_face, off.on_face);
}

// The steep-face frame with another light over the face's first
// kOtherColumns columns: a line dimmer than the plate's and wider (a ghost:
// a third as bright, 1.6 times as wide), starting kOtherJumpPx rows above
// the plate's end (farther than a searched face moves over the two columns
// from the plate's end: the extractor leaves the corner column empty) and
// running away from the face; the extractor takes it there, the face's
// light there has no candidate of its own. face_sigma / face_peak: the
// face's line (8-bit units, clipped at 255).
constexpr int kOtherColumns = 20;
constexpr double kOtherJumpPx = 30.0, kOtherSlope = -0.6;
cv::Mat face_under_another_line(double face_sigma, double face_peak,
                                std::vector<std::optional<double>>* face) {
  std::vector<std::optional<double>> plate(kWidth), other(kWidth);
  face->assign(kWidth, std::nullopt);
  for (int c = 0; c < kWidth; ++c) {
    if (c < kFaceFirst) plate[c] = kPlateRow;
    if (c >= kFaceFirst + kFaceColumns) plate[c] = kPlateRow + kFaceSlope * kFaceColumns;
    if (c >= kFaceFirst && c < kFaceFirst + kFaceColumns)
      (*face)[c] = kPlateRow + kFaceSlope * (c - kFaceFirst + 0.5);
    if (c > kFaceFirst && c < kFaceFirst + kOtherColumns)
      other[c] = kPlateRow - kOtherJumpPx + kOtherSlope * (c - kFaceFirst);
  }
  cv::Mat img = test::stripe_image(kWidth, kHeight, plate, plate_spec());
  test::add_stripe(img, *face, face_sigma, face_peak, 255.0);
  test::add_stripe(img, other, 1.6 * kPlateSigma, kPlatePeak / 3.0, 255.0);
  return img;
}

// Face columns under the other line: how many the extractor gives the
// other line, and after the pass how many lie on the face, on the other
// line, elsewhere.
struct UnderOther {
  int other_before = 0, on_face = 0, on_other = 0, elsewhere = 0;
};
UnderOther pass_under_another_line(const cv::Mat& img,
                                   const std::vector<std::optional<double>>& face,
                                   const SteepFaceParams& p) {
  StripeExtractor ex(StripeParams{}, kWidth, kHeight);
  StripeColumns out(kWidth);
  EXPECT_EQ(ex.extract(img, Roi{0, 0, kWidth, kHeight}, out), FrameError::kNone);
  const auto other_row = [](int c) {
    return kPlateRow - kOtherJumpPx + kOtherSlope * (c - kFaceFirst);
  };
  UnderOther u;
  for (int c = kFaceFirst + 1; c < kFaceFirst + kOtherColumns; ++c)
    if (out.valid[c] && std::abs(out.row_px[c] - other_row(c)) <= kOnFacePx) ++u.other_before;
  recover_steep_faces(p, img, 65535.0, out);
  for (int c = kFaceFirst + 1; c < kFaceFirst + kOtherColumns; ++c) {
    if (!out.valid[c]) continue;
    if (std::abs(out.row_px[c] - *face[c]) <= kOnFacePx)
      ++u.on_face;
    else if (std::abs(out.row_px[c] - other_row(c)) <= kOnFacePx)
      ++u.on_other;
    else
      ++u.elsewhere;
  }
  return u;
}

TEST(SteepFacePass, FollowsAFaceThroughAnotherLinesColumns) {
  // The dim spread face (FWHM 8 rows, peak under a quarter of the plate's)
  // continues the plate's end; the other line starts 30 rows off it.
  std::vector<std::optional<double>> face;
  const cv::Mat img = face_under_another_line(kFaceSigma, kFacePeak, &face);
  SteepFaceParams without;
  without.through_other_lines = false;
  const UnderOther off = pass_under_another_line(img, face, without);
  const UnderOther on = pass_under_another_line(img, face, SteepFaceParams{});
  std::printf(
      "[steep-pass] a face under another line (%d columns, the extractor's %d): on the face "
      "without the rule %d, with it %d; on the other line %d / %d, elsewhere %d / %d\n",
      kOtherColumns, on.other_before, off.on_face, on.on_face, off.on_other, on.on_other,
      off.elsewhere, on.elsewhere);
  ASSERT_GE(on.other_before, kOtherColumns - 2);  // the extractor takes the other line
  constexpr int kEndColumns = 2;                  // the corner's columns share the plate's light
  EXPECT_GE(on.on_face, kOtherColumns - kEndColumns);
  EXPECT_LE(off.on_face, kEndColumns);
  EXPECT_EQ(on.elsewhere, 0);
}

TEST(SteepFacePass, AClippedFaceDoesNotTakeAnotherLinesColumns) {
  // The same face bright enough to clip at full scale and too wide for the
  // extractor (FWHM 14 rows): its ridge is a bloomed plateau, the other
  // line keeps its columns.
  std::vector<std::optional<double>> face;
  const cv::Mat img = face_under_another_line(6.0, 3.0 * kPlatePeak, &face);
  const UnderOther on = pass_under_another_line(img, face, SteepFaceParams{});
  std::printf("[steep-pass] a clipped face under another line: on the face %d, on the line %d\n",
              on.on_face, on.on_other);
  // The extractor takes the other line but where the face's own light is bright enough.
  ASSERT_GE(on.other_before, kOtherColumns / 2);
  EXPECT_EQ(on.on_other, on.other_before);
}

TEST(SteepFacePass, LeavesAFrameWithoutGapsAlone) {
  // A flat line over the whole ROI: no empty run between two pieces, the
  // result is unchanged to the bit.
  std::vector<std::optional<double>> plate(kWidth, kPlateRow);
  test::StripeSpec spec;
  spec.sigma_px = kPlateSigma;
  spec.peak = kPlatePeak;
  spec.seed = 7;
  const cv::Mat img = test::stripe_image(kWidth, kHeight, plate, spec);
  StripeExtractor ex(StripeParams{}, kWidth, kHeight);
  StripeColumns out(kWidth);
  ASSERT_EQ(ex.extract(img, Roi{0, 0, kWidth, kHeight}, out), FrameError::kNone);
  ASSERT_EQ(out.valid_count, kWidth);
  const StripeColumns before = out;
  EXPECT_EQ(recover_steep_faces(SteepFaceParams{}, img, 65535.0, out), 0);
  EXPECT_EQ(out.row_px, before.row_px);
  EXPECT_EQ(out.valid, before.valid);
}

TEST(SteepFacePass, ParametersNameTheFieldThatIsWrong) {
  SteepFaceParams p;
  EXPECT_EQ(p.validate(), "");
  p.max_slope_px = 0.5;  // below min_slope_px
  EXPECT_NE(p.validate().find("max_slope_px"), std::string::npos) << p.validate();
  p = SteepFaceParams{};
  p.search_half_px = 2;
  EXPECT_NE(p.validate().find("search_half_px"), std::string::npos) << p.validate();
  p = SteepFaceParams{};
  p.max_offset_fwhm = 0.6;
  EXPECT_NE(p.validate().find("max_offset_fwhm"), std::string::npos) << p.validate();
  p = SteepFaceParams{};
  p.bridge_rows = -1;
  EXPECT_NE(p.validate().find("bridge_rows"), std::string::npos) << p.validate();
  p = SteepFaceParams{};
  p.half_px_per_slope = -1.0;
  EXPECT_NE(p.validate().find("half_px_per_slope"), std::string::npos) << p.validate();
  p = SteepFaceParams{};
  EXPECT_TRUE(p.applies_to(JointType::kVGroove));  // on by default, V-groove joints only
  EXPECT_FALSE(p.applies_to(JointType::kButt));
  p.all_joints = true;
  EXPECT_TRUE(p.applies_to(JointType::kButt));
  p.enabled = false;
  EXPECT_FALSE(p.applies_to(JointType::kVGroove));
}

// ---- the tilted V-groove scenes with spread_lines off and on ----
// Scenes drawn from the documented ranges (synthetic.hpp, kSceneRanges:
// tilt up to +-25 deg, root gap 0..0.6 mm), the committed seed kSeed (in
// sample) and SEAMTRACK_VISION_SEED (default kSeed + 1, out of sample),
// kFrames per set; noisy and hard presets. Printed per set, seed and
// setting ([vgroove-steep]): frames ok (and within kWrongMm) of the
// measurable ones, seam RMS (y, z), silent wrong answers (each listed with
// its quality factors), frames the truth flags (a dropout hides the seam)
// reported ok; and, for the default setting, why each refused measurable
// frame was refused (SEAMTRACK_VISION_VERBOSE: each such frame with its
// quality factors and segments).
constexpr std::uint64_t kSeed = 20;
constexpr int kFrames = 48;
constexpr double kWrongMm = 0.1;  // "wrong": ok but the seam point farther off
// A run of this many columns whose true row moves by at least
// kSteepStepPx from one column to the next is a steep face.
constexpr int kSteepRunColumns = 8;
constexpr double kSteepStepPx = 1.5;

struct SideStats {
  int measurable = 0, ok = 0, wrong = 0, n = 0;
  int flagged_ok = 0;  // ok on a frame the truth flags (a dropout hides the seam)
  double s2_y = 0.0, s2_z = 0.0;
  std::map<std::string, int> refused;  // reason -> frames
  double rms_y() const { return n ? std::sqrt(s2_y / n) : 0.0; }
  double rms_z() const { return n ? std::sqrt(s2_z / n) : 0.0; }
};

bool has_steep_face(const sim::GroundTruth& gt) {
  int run = 0, best = 0;
  for (std::size_t c = 1; c < gt.row.size(); ++c) {
    const bool steep =
        gt.row[c] && gt.row[c - 1] && std::abs(*gt.row[c] - *gt.row[c - 1]) >= kSteepStepPx;
    run = steep ? run + 1 : 0;
    best = std::max(best, run);
  }
  return best >= kSteepRunColumns;
}

// Why a measurable frame was not reported ok within kWrongMm (off: the
// default extractor; on: the same frame with spread_lines).
std::string refusal(const SeamMeasurement& off, const SeamFeatures& f, const SeamMeasurement& on,
                    const sim::GroundTruth& gt) {
  const auto right = [&](const SeamMeasurement& m) {
    return m.status == SeamStatus::kOk && (m.p_S - gt.seam.p_S_mm).norm() <= kWrongMm;
  };
  const bool near = (off.p_S - gt.seam.p_S_mm).norm() <= kWrongMm;
  if (off.status == SeamStatus::kOk) return "ok but wrong";
  if (f.end_cut_by_roi) return "a face end cut by the ROI";
  if (off.status == SeamStatus::kNoSeam || f.q_support < 0.5) {
    if (right(on)) return "steep face missed by the extractor, found with spread_lines";
    if (off.status == SeamStatus::kNoSeam)
      return has_steep_face(gt) ? "steep face missed by the extractor, also with spread_lines"
                                : "no groove found";
  }
  if (f.q_geometry < 0.5 && f.gap_clutter_points >= 1.0)
    return near ? "clutter in the groove, point within 0.1 mm"
                : "clutter in the groove, point farther off";
  if (!near) return "another junction taken, refused";
  if (f.q_support < 0.5) return "face columns missing";
  if (f.q_unique < 0.6) return "a competing junction";
  if (f.q_geometry < 0.5) return "face ends asymmetric or gap beyond spec";
  return "quality below the threshold (several factors)";
}

std::uint64_t out_of_sample_seed() {
  const char* v = std::getenv("SEAMTRACK_VISION_SEED");
  return v ? std::strtoull(v, nullptr, 10) : kSeed + 1;
}

// The V-groove pipeline of the steep sets: 12-bit frames, the spec's
// widest root gap plus 2 columns.
PipelineConfig steep_config(const SensorModel& sensor) {
  PipelineConfig cfg;
  cfg.sensor = sensor;
  cfg.stripe.full_scale_16 = 4095.0;
  cfg.seam.joint = JointType::kVGroove;
  cfg.seam.max_gap_mm = test::kSceneRanges.v_root_gap_mm[1] + 0.05;
  return cfg;
}

TEST(VGrooveSteep, SpreadLinesOffAndOnInAndOutOfSample) {
  const SensorModel sensor = test::default_sensor();
  PipelineConfig cfg = steep_config(sensor);
  // SEAMTRACK_VISION_STEEP=0 / 1: the steep-face pass off / on in both settings.
  if (const char* v = std::getenv("SEAMTRACK_VISION_STEEP")) cfg.steep.enabled = *v != '0';
  // SEAMTRACK_VISION_STEEP_JUMPS=0 / 1: PipelineConfig::steep_face_jumps.
  if (const char* v = std::getenv("SEAMTRACK_VISION_STEEP_JUMPS")) cfg.steep_face_jumps = *v != '0';
  PipelineConfig cfg_on = cfg;
  cfg_on.stripe.spread_lines = true;
  Pipeline off(cfg), on(cfg_on);
  const char* kSetNames[] = {"clean", "noisy", "hard"};
  const bool verbose = std::getenv("SEAMTRACK_VISION_VERBOSE") != nullptr;
  for (int set = 1; set <= 2; ++set) {
    for (const std::uint64_t seed : {kSeed, out_of_sample_seed()}) {
      SideStats st[2];
      test::VGrooveCensus census;  // the default setting's frames, by class
      test::VGrooveBound bound;    // the hard set's frames by what one frame can decide
      for (int k = 0; k < kFrames; ++k) {
        const test::RandomScene s =
            test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, set, seed, k);
        const sim::RenderResult r = sim::render(sensor, s.scenario);
        const sim::GroundTruth& gt = r.truth;
        PipelineDetail d_off(off), d_on(on);
        const SeamMeasurement m[2] = {off.process(r.image, gt.roi, &d_off),
                                      on.process(r.image, gt.roi, &d_on)};
        const std::string cls =
            census.add(m[0], d_off, gt,
                       std::string(kSetNames[set]) + " seed " + std::to_string(seed) + " frame " +
                           std::to_string(k));
        if (set == 2)
          bound.add(gt, s.scenario, cls,
                    std::string(kSetNames[set]) + " seed " + std::to_string(seed) + " frame " +
                        std::to_string(k));
        // SEAMTRACK_VISION_PNG=dir: each frame not ok (the default setting)
        // as a picture (vgroove_census.hpp, census_write_png).
        if (const char* dir = std::getenv("SEAMTRACK_VISION_PNG"); dir && cls != "ok") {
          const std::string file = std::string(dir) + "/" + kSetNames[set] + "_seed" +
                                   std::to_string(seed) + "_frame" + std::to_string(k) + ".png";
          EXPECT_TRUE(test::census_write_png(file, r.image, gt.roi, d_off, m[0], gt)) << file;
        }
        for (int i = 0; i < 2; ++i) {
          const bool trusted = m[i].status == SeamStatus::kOk;
          const double err = (m[i].p_S - gt.seam.p_S_mm).norm();
          if (trusted && (!gt.seam.visible || err > kWrongMm)) {
            ++st[i].wrong;
            const SeamFeatures& f = i ? d_on.features : d_off.features;
            std::printf(
                "[vgroove-steep]   wrong (spread_lines %s): %s seed %llu frame %d q %.3f off %.3f "
                "mm (fit %.2f support %.2f geometry %.2f unique %.2f coverage %.2f) clutter "
                "%.2f%s\n",
                i ? "on" : "off", kSetNames[set], static_cast<unsigned long long>(seed), k,
                m[i].quality, err, f.q_fit, f.q_support, f.q_geometry, f.q_unique, f.q_coverage,
                f.gap_clutter_points, gt.expect_flag ? " (truth flags it)" : "");
          }
          if (trusted && gt.seam.visible && gt.expect_flag) ++st[i].flagged_ok;
          if (!gt.seam.visible || gt.expect_flag) continue;
          ++st[i].measurable;
          if (trusted && err <= kWrongMm) {
            ++st[i].ok;
            ++st[i].n;
            st[i].s2_y += std::pow(m[i].p_S.y() - gt.seam.p_S_mm.y(), 2);
            st[i].s2_z += std::pow(m[i].p_S.z() - gt.seam.p_S_mm.z(), 2);
          } else if (i == 0) {
            const std::string why = refusal(m[0], d_off.features, m[1], gt);
            ++st[0].refused[why];
            if (verbose) {
              // Diagnosis: the refused frame's factors and its feature lines.
              const SeamFeatures& f = d_off.features;
              std::printf(
                  "[vgroove-steep]     %s seed %llu frame %d %s q %.3f off %.3f mm (fit %.2f "
                  "support %.2f geometry %.2f unique %.2f coverage %.2f) runner-up %.2f: %s\n",
                  kSetNames[set], static_cast<unsigned long long>(seed), k,
                  std::string(to_string(m[0].status)).c_str(), m[0].quality, err, f.q_fit,
                  f.q_support, f.q_geometry, f.q_unique, f.q_coverage, f.runner_up_ratio,
                  why.c_str());
              for (int g = 0; g < d_off.segments.count; ++g) {
                const Segment& sg = d_off.segments.seg[static_cast<std::size_t>(g)];
                std::printf(
                    "[vgroove-steep]       seg %d chain %d idx %d..%d (%.3f %.3f)..(%.3f %.3f) "
                    "len %.3f\n",
                    g, sg.chain, sg.first, sg.last, sg.start.x(), sg.start.y(), sg.end.x(),
                    sg.end.y(), sg.length_mm());
              }
            }
          }
        }
      }
      for (int i = 0; i < 2; ++i) {
        std::printf(
            "[vgroove-steep] tilted v_groove %-5s seed %llu spread_lines %-3s | ok %d/%d (%.1f %%) "
            "rms y %.2f z %.2f um wrong %d flagged reported ok %d\n",
            kSetNames[set], static_cast<unsigned long long>(seed), i ? "on" : "off", st[i].ok,
            st[i].measurable, st[i].measurable ? 100.0 * st[i].ok / st[i].measurable : 0.0,
            st[i].rms_y() * 1e3, st[i].rms_z() * 1e3, st[i].wrong, st[i].flagged_ok);
      }
      for (const auto& [reason, n] : st[0].refused)
        std::printf("[vgroove-steep]   refused (spread_lines off) %2d: %s\n", n, reason.c_str());
      const std::string census_name =
          std::string("VGrooveSteep ") + kSetNames[set] + " seed " + std::to_string(seed);
      census.print(census_name.c_str());
      if (set == 2) bound.print(census_name.c_str());
      // The census and the counts above read the same frames the same way.
      EXPECT_EQ(census.ok, st[0].ok) << census_name;
      EXPECT_EQ(census.measurable, st[0].measurable) << census_name;
      if (seed == kSeed) {
        // What holds on the committed seed (measured with the steep-face
        // pass on, the default; spread_lines off / on: noisy 47 / 47 of 48
        // ok, hard 8 / 8 of 37, no wrong answer; out of sample, seeds
        // 21-23, noisy 47 / 47, 44 / 43, 46 / 46): the option loses no
        // noisy frame here and gives no wrong answer (the frames it would add
        // are found without it: a face's far piece or a land wall is no
        // competitor); neither setting gives
        // a silent wrong answer, nor trusts a frame whose seam a dropout
        // hides (hard frame 32: a flat run of light beside a gap edge,
        // deep in the gap, is no land wall).
        EXPECT_EQ(st[0].wrong, 0) << kSetNames[set];
        EXPECT_EQ(st[1].wrong, 0) << kSetNames[set];
        EXPECT_EQ(st[0].flagged_ok, 0) << kSetNames[set];
        EXPECT_EQ(st[1].flagged_ok, 0) << kSetNames[set];
        if (set == 1) {
          EXPECT_GE(st[1].ok, st[0].ok);
        }
      }
    }
  }
}

// A hard frame (seed 42, out of sample) whose dropout lies over the root:
// in it only a ghost's light (the reflection of the other face, not
// darkened by the dropout), four points that lie on a wall's line through
// the +y face's edge and read a root gap, the seam 0.23 mm off. The ghost
// continues the second line it makes below the +y face in the lit columns
// beside the dropout (dimmer than the face there): it is marked a
// reflection and the seam is refused (PipelineConfig::mark_reflections).
// Without the mark the higher face's dark course refuses it as well
// (seam_features.cpp, v_groove_course_dropout: the ghost's light in the
// dropout's columns shows no dropout there; hidden_root 0).
TEST(VGrooveSteep, AGhostInADropoutOverTheRootIsNoRootWall) {
  const SensorModel sensor = test::default_sensor();
  const test::RandomScene s =
      test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 2, 42, 14);
  const sim::RenderResult r = sim::render(sensor, s.scenario);
  ASSERT_TRUE(r.truth.expect_flag);  // the dropout hides the seam
  PipelineConfig cfg = steep_config(sensor);
  Pipeline with(cfg);
  PipelineDetail d(with);
  const SeamMeasurement m = with.process(r.image, r.truth.roi, &d);
  EXPECT_NE(m.status, SeamStatus::kOk) << "q " << m.quality;
  EXPECT_GT(d.features.reflection_points, 0);
  cfg.mark_reflections = false;
  Pipeline without(cfg);
  PipelineDetail dw(without);
  const SeamMeasurement w = without.process(r.image, r.truth.roi, &dw);
  // Without the mark: farther than kWrongMm off, refused by the dark course.
  EXPECT_GT((w.p_S - r.truth.seam.p_S_mm).norm(), kWrongMm);
  EXPECT_EQ(dw.features.v_groove_geometry.hidden_root, 0.0);
  EXPECT_NE(w.status, SeamStatus::kOk) << "q " << w.quality;
}

// Hard frames (seeds 25, 26) with a ghost's marked run between the faces'
// root ends beside the root's own light (a wall, at least as bright, within
// the widest root gap of it): the root is read from that light, the ghost
// weighed as clutter, and the seam is measured (refused, 7-19 um off, where
// any marked point between the ends refused it).
TEST(VGrooveSteep, AReflectionBesideTheRootsOwnLightIsClutter) {
  const SensorModel sensor = test::default_sensor();
  Pipeline pipeline(steep_config(sensor));
  for (const auto& [seed, k] : {std::pair<std::uint64_t, int>{25, 34}, {26, 16}}) {
    const test::RandomScene s =
        test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 2, seed, k);
    const sim::RenderResult r = sim::render(sensor, s.scenario);
    ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag) << seed << " frame " << k;
    PipelineDetail d(pipeline);
    const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
    int marked = 0;
    for (int i = 0; i < d.profile.count; ++i)
      marked += d.profile.reflection[static_cast<std::size_t>(i)];
    EXPECT_GT(marked, 0) << seed << " frame " << k;
    EXPECT_EQ(d.features.reflection_points, 0) << seed << " frame " << k;
    EXPECT_EQ(m.status, SeamStatus::kOk) << seed << " frame " << k << " q " << m.quality;
    EXPECT_LE((m.p_S - r.truth.seam.p_S_mm).norm(), kWrongMm) << seed << " frame " << k;
  }
}

// Hard frames with a land wall seen at one root edge and the other face's
// end at the same depth (seeds 30 and 40: both edges seen, 3 um off; ghost
// light between them, deep in the gap, refused them at clutter 1.5-2.8): the
// light between the edges is no clutter and the seam is measured
// (SeamFeatures::v_groove_edges_seen). Not where the other face ends higher
// (seed 35 frame 14, flagged: a dropout over a closed groove cut the +y face
// 0.2 mm up, a ghost in it ran down from the -y edge as a wall; 0.285 mm
// off without that condition), nor where light lies behind the walled land
// (seed 45 frame 34, flagged: a ghost's streak across the gap into the land
// took 3 of the wall's points; ok 25 um off without it).
TEST(VGrooveSteep, BothRootEdgesSeenMakeTheLightBetweenThemNoClutter) {
  const SensorModel sensor = test::default_sensor();
  Pipeline pipeline(steep_config(sensor));
  for (const auto& [seed, k] : {std::pair<std::uint64_t, int>{30, 14}, {40, 41}}) {
    const test::RandomScene s =
        test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 2, seed, k);
    const sim::RenderResult r = sim::render(sensor, s.scenario);
    ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag) << seed << " frame " << k;
    PipelineDetail d(pipeline);
    const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
    EXPECT_TRUE(d.features.v_groove_edges_seen) << seed << " frame " << k;
    EXPECT_GE(d.features.gap_clutter_points, 1.0) << seed << " frame " << k;
    EXPECT_EQ(m.status, SeamStatus::kOk) << seed << " frame " << k << " q " << m.quality;
    EXPECT_LE((m.p_S - r.truth.seam.p_S_mm).norm(), test::kCensusNearMm) << seed << " frame " << k;
  }
  for (const auto& [seed, k] : {std::pair<std::uint64_t, int>{35, 14}, {45, 34}}) {
    const test::RandomScene s =
        test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 2, seed, k);
    const sim::RenderResult r = sim::render(sensor, s.scenario);
    ASSERT_TRUE(r.truth.expect_flag) << seed << " frame " << k;  // a dropout at the root
    PipelineDetail d(pipeline);
    const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
    EXPECT_FALSE(d.features.v_groove_edges_seen) << seed << " frame " << k;
    EXPECT_NE(m.status, SeamStatus::kOk) << seed << " frame " << k << " q " << m.quality;
  }
}

// A hard frame (seed 27 frame 67, flagged: a dropout hides the root) whose
// -y face's top lost 18 columns to a second dropout: between the top plate's
// light and the face's they hold a ghost's flat run in the groove's open
// space over the face, where no surface lies. A dropout darkens the stripe,
// not its reflection: the frame loses columns, and the dark stretch between
// the faces' ends (read as a 0.60 mm root gap for a 0.07 mm one, the root
// 0.30 mm off at q 0.86 without this) may be a dropout too. No land wall
// shows an edge: the root lies anywhere from the ends' height down to the
// faces' intersection, and the seam is refused (v_groove_top_edge_dark_mm
// as evidence for v_groove_hidden_root_factor). A face's top lost without
// light over the face (too faint) is no such evidence:
// VGrooveEnds.ALineThatMeetsItsTopPlateInsideThePlatesLightIsNoFace.
TEST(VGrooveSteep, AReflectionOverAFacesDarkTopEdgeShowsADropout) {
  const SensorModel sensor = test::default_sensor();
  Pipeline pipeline(steep_config(sensor));
  const test::RandomScene s =
      test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 2, 27, 67);
  const sim::RenderResult r = sim::render(sensor, s.scenario);
  ASSERT_TRUE(r.truth.expect_flag);  // the dropout over the root
  PipelineDetail d(pipeline);
  const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
  EXPECT_GT(m.gap_mm, r.truth.seam.gap_mm + 0.3);  // the dropout read as the root gap
  EXPECT_FALSE(d.features.v_groove_edges_seen);
  EXPECT_EQ(d.features.v_groove_geometry.hidden_root, 0.0);
  EXPECT_NE(m.status, SeamStatus::kOk) << "q " << m.quality;
}

// Hard frames (AccuracyRandom's tilted V-groove hard set) whose root a
// dropout hides, a ghost's light crossing one root edge's band at about one
// depth (2 points, 0.005-0.011 mm apart in depth, farther apart across):
// read as a land wall there, it let the root stand at the faces' ends,
// 0.16 mm (seed 22 frame 83) and 0.14 mm (seed 37 frame 48) too shallow at
// q 0.68-1.0. Light that does not reach farther down than across
// (v_groove_wall_runs_down) shows no edge: the hidden root refuses them. A
// wall that does (seed 41 frame 39, 0.43 mm down over 5 points, a dropout
// elsewhere) still shows its edge, and its frame is measured.
TEST(VGrooveSteep, LightAtARootEdgeThatDoesNotRunDownTheWallIsNoWall) {
  const SensorModel sensor = test::default_sensor();
  Pipeline pipeline(steep_config(sensor));
  for (const auto& [seed, k] : {std::pair<std::uint64_t, int>{22, 83}, {37, 48}}) {
    const test::RandomScene s =
        test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 2, seed, k);
    const sim::RenderResult r = sim::render(sensor, s.scenario);
    ASSERT_TRUE(r.truth.seam.visible) << seed << " frame " << k;
    PipelineDetail d(pipeline);
    const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
    EXPECT_EQ(d.features.v_groove_geometry.hidden_root, 0.0) << seed << " frame " << k;
    EXPECT_NE(m.status, SeamStatus::kOk) << seed << " frame " << k << " q " << m.quality;
  }
  const test::RandomScene s =
      test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 2, 41, 39);
  const sim::RenderResult r = sim::render(sensor, s.scenario);
  ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag);
  PipelineDetail d(pipeline);
  const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
  EXPECT_EQ(d.features.v_groove_geometry.hidden_root, 1.0);
  EXPECT_EQ(m.status, SeamStatus::kOk) << "q " << m.quality;
  EXPECT_LE((m.p_S - r.truth.seam.p_S_mm).norm(), kWrongMm);
}

// Hard frames (AccuracyRandom's tilted V-groove hard set, seeds 20 and 29)
// whose only light between the faces' root ends, apart from a land wall at
// one edge, is a spatter spot: a round blob at one row over 4-6 columns, its
// peak rising and falling within them (seed 20 frame 20: 2.5 mm below the
// root, seed 29 frame 2: in the open groove just above it). Weighed as
// clutter it refused them (clutter 4-6, q 0), 5-26 um off; a spot is no
// reflection of a face a dropout hides, and with the wall placing an edge
// they are measured. A flagged frame (seed 52 frame 116: a dropout inside a
// wide gap, no wall lit, a spot in it) stays refused. (A spot beside other
// light no gap shows still counts: JointsAndMethods/Accuracy v_groove hard,
// rendered-6, flagged, keeps its untrusted quality under 0.3.)
TEST(VGrooveSteep, ASpatterSpotBesideAWalledRootIsNoClutter) {
  const SensorModel sensor = test::default_sensor();
  Pipeline pipeline(steep_config(sensor));
  for (const auto& [seed, k] : {std::pair<std::uint64_t, int>{20, 20}, {29, 2}}) {
    const test::RandomScene s =
        test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 2, seed, k);
    const sim::RenderResult r = sim::render(sensor, s.scenario);
    ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag) << seed << " frame " << k;
    PipelineDetail d(pipeline);
    const SeamMeasurement m = pipeline.process(r.image, r.truth.roi, &d);
    EXPECT_LT(d.features.gap_clutter_points, 1.0) << seed << " frame " << k;
    EXPECT_EQ(m.status, SeamStatus::kOk) << seed << " frame " << k << " q " << m.quality;
    EXPECT_LE((m.p_S - r.truth.seam.p_S_mm).norm(), kWrongMm) << seed << " frame " << k;
  }
  const test::RandomScene s =
      test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 2, 52, 116);
  const sim::RenderResult r = sim::render(sensor, s.scenario);
  ASSERT_TRUE(r.truth.expect_flag);  // the dropout over the root
  const SeamMeasurement m = pipeline.process(r.image, r.truth.roi);
  EXPECT_NE(m.status, SeamStatus::kOk) << "q " << m.quality;
}

// What one hard frame can decide (test::VGrooveBound, [vgroove-hard-bound]):
// rendered hard V-grooves (60 deg, 2 mm deep) whose random dropouts lie away
// from the seam, so that the class comes from the root's own evidence. A
// narrow root gap leaves no room for a dropout (stretch); a wide one seen
// square, its land walls unlit, is also a closed groove with a dropout on its
// root (none), unless both dropouts the preset draws are seen elsewhere
// (count) or the ghost shows the faces over it (ghost); tilted, the laser
// lights a land wall the camera sees, which places the root's edge (wall).
TEST(VGrooveSteep, TheHardBoundClassesFramesByTheirEvidence) {
  using Bound = test::VGrooveBound;
  const SensorModel sensor = test::default_sensor();
  struct Case {
    double gap_mm, alpha_deg;
    bool ghost;
    std::uint64_t dropout_seed;
    Bound::Class expect;
  };
  constexpr std::uint64_t kOneRun = 10, kTwoRuns = 11;
  const Case cases[] = {{0.10, 0.0, false, kOneRun, Bound::kStretch},
                        {0.50, 0.0, false, kOneRun, Bound::kNone},
                        {0.50, 0.0, false, kTwoRuns, Bound::kCount},
                        {0.50, 0.0, true, kOneRun, Bound::kGhost},
                        {0.50, 20.0, false, kOneRun, Bound::kWall}};
  constexpr int kAwayColumns = 60;
  for (const Case& c : cases) {
    sim::Scenario sc;
    sc.workpiece.joint = JointType::kVGroove;
    sc.workpiece.gap_mm = c.gap_mm;
    sc.workpiece.depth_mm = 2.0;
    sc.workpiece.plate_thickness_mm = 3.0;
    sc.workpiece.opening_angle_rad = 60.0 * M_PI / 180.0;
    sc.placement.T_B_W = sim::place_seam_T_S_W(sc.workpiece, Eigen::Vector3d(0.0, 0.0, 1.0),
                                               c.alpha_deg * M_PI / 180.0);
    sc.options.stripe.sigma_px = 1.5;
    sc.options.stripe.peak_fs = 0.8;
    sim::Artefacts& a = sc.options.artefacts;
    sim::apply_preset(a, sim::ArtefactPreset::kHard);
    a.ghost.enabled = c.ghost;
    a.dropouts.seed = c.dropout_seed;
    const sim::RenderResult r = sim::render(sensor, sc);
    const double cs = r.truth.seam.column;
    for (std::size_t i = 0; i < r.truth.dropout.size(); ++i)
      ASSERT_FALSE(r.truth.dropout[i] && std::abs(static_cast<double>(i) - cs) < kAwayColumns)
          << "the random dropouts must lie away from the seam: another dropout_seed";
    const Bound::Class got = Bound::classify(r.truth, sc);
    EXPECT_EQ(got, c.expect) << "gap " << c.gap_mm << " alpha " << c.alpha_deg << " ghost "
                             << c.ghost << " dropout seed " << c.dropout_seed << ": "
                             << Bound::kNames[got];
  }
}

// A steep V face steps farther per column than a flat line: the pipeline
// raises the segmenter's jump limit for V-groove joints (the steep-face pass
// on) to the step of a face at the slope the pass's base window serves,
// its steep limit (for chains running steep in the image) to that of a
// face at the pass's steepest slope (PipelineConfig::steep_face_jumps), and
// leaves every other joint's limits alone.
TEST(VGrooveSteep, TheSegmentersJumpLimitFollowsTheSteepestFace) {
  const SensorModel sensor = test::default_sensor();
  PipelineConfig butt = steep_config(sensor);
  butt.seam.joint = JointType::kButt;
  butt.seam.max_gap_mm = 0.3;
  const double given = butt.segments.max_jump_mm;
  EXPECT_EQ(Pipeline(butt).config().segments.max_jump_mm, given);
  EXPECT_EQ(Pipeline(butt).config().segments.steep_jump_mm, 0.0);
  PipelineConfig off = steep_config(sensor);
  off.steep.enabled = false;
  EXPECT_EQ(Pipeline(off).config().segments.max_jump_mm, given);
  PipelineConfig own = steep_config(sensor);
  own.steep_face_jumps = false;
  EXPECT_EQ(Pipeline(own).config().segments.max_jump_mm, given);
  const PipelineConfig cfg = steep_config(sensor);
  const Pipeline vgroove(cfg);
  const SegmentParams& sp = vgroove.config().segments;
  EXPECT_GT(sp.max_jump_mm, given);
  EXPECT_GE(sp.steep_jump_mm, sp.max_jump_mm);
  EXPECT_EQ(sp.steep_course_px, cfg.steep.min_slope_px);
  const double limit = sp.steep_jump_mm;
  // The step at the image centre, one of the pixels the pipeline samples:
  // the steep limit is at least that (the largest over the ROI).
  const double rows = cfg.steep.max_slope_px + cfg.steep.max_offset_px;
  const double u = (sensor.image.width - 2) / 2.0, v = (sensor.image.height - 1) / 2.0;
  const auto a = sensor.triangulate(Eigen::Vector2d(u, v));
  const auto b = sensor.triangulate(Eigen::Vector2d(u + 1.0, v + rows));
  ASSERT_TRUE(a && b);
  const double centre_step = (*b - *a).tail<2>().norm();
  std::printf("V-groove jump limit %.4f mm (face step at the centre %.4f mm)\n", limit,
              centre_step);
  EXPECT_GT(limit, given);
  EXPECT_GE(limit, centre_step);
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
  // is 3.0 mm wide, so at 5.6 mm its +y top edge (7.1 mm) is outside.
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

// ---- a face in collinear pieces ----
// A V-groove whose -y face lost a few columns in its middle (speckle, a dim
// stretch): the segmentation gives that face as two collinear pieces. Each
// pairs with the +y face into a candidate groove, but they are one
// junction: the pair through the far piece is no competitor, and q_unique
// stays 1 (with the far piece counted as a runner-up at 0.8 of the best, a
// noisy frame was refused at q_unique 0.4).
TEST(VGrooveFaces, AFaceInTwoCollinearPiecesIsOneJunction) {
  constexpr double kPitch = 0.025;  // mm per column
  constexpr double kDepth = 1.5, kHalfOpen = 30.0 * M_PI / 180.0, kGap = 0.2;
  const double half_top = kDepth * std::tan(kHalfOpen) + kGap / 2;
  // The -y face's columns lost: y from -0.55 to -0.45 mm (4 columns, more
  // than the segmentation bridges), leaving an upper piece of about 0.6 mm
  // and a lower one of about 0.8 mm along the face.
  constexpr double kHoleLo = -0.55, kHoleHi = -0.45;
  std::vector<Eigen::Vector2d> pts;
  std::vector<float> cols;
  for (int i = 0; i < 480; ++i) {
    const double y = -6.0 + i * kPitch, ay = std::abs(y);
    if (ay < kGap / 2 || (y > kHoleLo && y < kHoleHi)) continue;
    const double z = ay >= half_top ? 0.0 : kDepth - (ay - kGap / 2) / std::tan(kHalfOpen);
    pts.emplace_back(y, z);
    cols.push_back(static_cast<float>(i + 16));
  }
  const Profile pr = test::make_profile(pts, cols);
  SegmentList sl;
  Segmenter seg(SegmentParams{}, 512);
  seg.segment(pr, sl);
  SeamParams p;
  p.joint = JointType::kVGroove;
  SeamFeatures f;
  const SeamMeasurement m = measure_seam(pr, sl, LaserPlane{}, p, &f);
  // The face's two pieces: both usable, on one line.
  int pieces = 0;
  for (int s = 0; s < sl.count; ++s) {
    const Segment& g = sl.seg[static_cast<std::size_t>(s)];
    if (g.length_mm() >= p.min_length_mm && g.end.x() < 0.0 && g.start.x() > -half_top - 0.05)
      ++pieces;
  }
  ASSERT_EQ(pieces, 2) << "the -y face in two pieces";
  EXPECT_EQ(f.runner_up_ratio, 0.0);
  EXPECT_EQ(f.q_unique, 1.0);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  // Exact points: the root within the edge sampling (half a column).
  constexpr double kExactTolMm = 0.5 * kPitch;
  EXPECT_NEAR(m.p_S.y(), 0.0, kExactTolMm);
  EXPECT_NEAR(m.p_S.z(), kDepth, kExactTolMm);
}

// A tilted V-groove with a root gap whose land's side wall below the +y
// edge is lit and seen (wall_mm of it below the edge), sampled per column
// of kSectionPitch: its profile, the groove's normal and its root (y_S, z_S).
constexpr double kSectionPitch = 0.025;  // mm per column
struct VGrooveSection {
  Profile profile;
  Eigen::Vector2d normal_dir, root;
};
VGrooveSection tilted_section_with_wall(double wall_mm) {
  constexpr double kPitch = kSectionPitch;
  constexpr double kDepth = 1.5, kHalfOpen = 30.0 * M_PI / 180.0, kGap = 0.4;
  constexpr double kTilt = 22.0 * M_PI / 180.0;  // the groove's normal off z_S
  // The section in the groove's frame (u across, v depth), as a polyline:
  // -y plate, -y face, the +y edge's wall, +y face, +y plate.
  const double half_top = kDepth * std::tan(kHalfOpen) + kGap / 2;
  const std::vector<Eigen::Vector2d> a_part = {{-7.0, 0.0}, {-half_top, 0.0}, {-kGap / 2, kDepth}};
  const std::vector<Eigen::Vector2d> b_part = {
      {kGap / 2, kDepth + wall_mm}, {kGap / 2, kDepth}, {half_top, 0.0}, {7.0, 0.0}};
  const Eigen::Rotation2Dd rot(kTilt);
  // Sample each part's polyline (rotated into y_S, z_S) at the columns its
  // y range covers; the parts do not overlap in y (the wall lies in the
  // gap's columns for this tilt).
  std::vector<Eigen::Vector2d> pts;
  std::vector<float> cols;
  const auto sample = [&](const std::vector<Eigen::Vector2d>& part) {
    for (std::size_t k = 0; k + 1 < part.size(); ++k) {
      const Eigen::Vector2d p0 = rot * part[k], p1 = rot * part[k + 1];
      const double lo = std::min(p0.x(), p1.x()), hi = std::max(p0.x(), p1.x());
      for (int c = static_cast<int>(std::ceil(lo / kPitch)); c * kPitch < hi; ++c) {
        const double y = c * kPitch;
        if (!pts.empty() && y <= pts.back().x() + 1e-9) continue;
        const double t = (y - p0.x()) / (p1.x() - p0.x());
        pts.emplace_back(y, p0.y() + t * (p1.y() - p0.y()));
        cols.push_back(static_cast<float>(c + 300));
      }
    }
  };
  sample(a_part);
  sample(b_part);
  return {test::make_profile(pts, cols), rot * Eigen::Vector2d(0.0, 1.0),
          rot * Eigen::Vector2d(0.0, kDepth)};
}

// The section above: the wall is a short line along the groove's normal, between
// the faces. Paired with the -y face it would make a "groove" whose
// bisector lies a quarter of the opening angle off the top plates' normal;
// it is no groove, and so no competitor: q_unique stays 1 (the wall's pair
// scored 0.8-0.9 of the groove's on noisy frames, q_unique 0.2-0.4).
TEST(VGrooveFaces, ALandWallAlongTheGroovesNormalIsNoFace) {
  constexpr double kWallMm = 0.5;  // the wall's seen length below the edge
  const VGrooveSection sec = tilted_section_with_wall(kWallMm);
  const Profile& pr = sec.profile;
  SegmentList sl;
  Segmenter seg(SegmentParams{}, 1024);
  seg.segment(pr, sl);
  SeamParams p;
  p.joint = JointType::kVGroove;
  SeamFeatures f;
  const SeamMeasurement m = measure_seam(pr, sl, LaserPlane{}, p, &f);
  // The wall is a line of its own, usable, between the faces.
  int wall = -1;
  const Eigen::Vector2d& normal_dir = sec.normal_dir;
  for (int s = 0; s < sl.count; ++s) {
    const Segment& g = sl.seg[static_cast<std::size_t>(s)];
    if (g.length_mm() >= p.min_length_mm && std::abs(g.dir.dot(normal_dir)) > std::cos(0.02))
      wall = s;
  }
  ASSERT_GE(wall, 0) << "the wall as a line along the groove's normal";
  EXPECT_NE(f.seg[1], wall);
  EXPECT_EQ(f.runner_up_ratio, 0.0);
  EXPECT_EQ(f.q_unique, 1.0);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  // Exact points: the root within the edge sampling (half a column).
  const Eigen::Vector2d& root = sec.root;
  constexpr double kExactTolMm = 0.5 * kSectionPitch;
  EXPECT_NEAR(m.p_S.y(), root.x(), kExactTolMm);
  EXPECT_NEAR(m.p_S.z(), root.y(), kExactTolMm);
}

// The same section without the symmetric-groove test: the wall, the next
// piece of the +y face's chain towards the root and bent away from it,
// pairs with the -y face into a "groove" read at the wall's end. It is the
// chosen junction again, no competitor: q_unique stays 1 (counted as one,
// it refused noisy tilted frames at q_unique 0-0.45, 10-25 um off).
TEST(VGrooveFaces, AFacesWallBelowItsEdgeIsNoCompetitor) {
  // A wall as long as the -y face's shorter part: counted as a competitor,
  // its pair would score near the groove's (q_unique well below 1).
  constexpr double kWallMm = 1.2;
  const VGrooveSection sec = tilted_section_with_wall(kWallMm);
  SegmentList sl;
  Segmenter seg(SegmentParams{}, 1024);
  seg.segment(sec.profile, sl);
  SeamParams p;
  p.joint = JointType::kVGroove;
  p.v_groove_symmetric = false;
  SeamFeatures f;
  const SeamMeasurement m = measure_seam(sec.profile, sl, LaserPlane{}, p, &f);
  // The wall and the +y face: neighbouring pieces of one chain, both usable.
  int wall = -1;
  for (int s = 0; s + 1 < sl.count; ++s) {
    const Segment& g = sl.seg[static_cast<std::size_t>(s)];
    const Segment& h = sl.seg[static_cast<std::size_t>(s + 1)];
    if (g.length_mm() >= p.min_length_mm && h.length_mm() >= p.min_length_mm &&
        g.chain == h.chain && h.first == g.last + 1 &&
        std::abs(g.dir.dot(sec.normal_dir)) > std::cos(0.02))
      wall = s;
  }
  ASSERT_GE(wall, 0) << "the wall as the piece before the +y face in its chain";
  EXPECT_EQ(f.seg[1], wall + 1);
  EXPECT_EQ(f.runner_up_ratio, 0.0);
  EXPECT_EQ(f.q_unique, 1.0);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  constexpr double kExactTolMm = 0.5 * kSectionPitch;
  EXPECT_NEAR(m.p_S.y(), sec.root.x(), kExactTolMm);
  EXPECT_NEAR(m.p_S.z(), sec.root.y(), kExactTolMm);
}

// ---- where a face ends: its land wall, lost columns, its top plate ----
// A V-groove section in the groove's frame (u across, v depth, away from
// the sensor) as polylines, rotated by `tilt_deg` into (y_S, z_S), moved
// by shift_y_mm along y_S and sampled per column of kSectionPitch (a
// column's first surface in y; columns in `lost` [lo, hi) give no point),
// each point moved along z_S by noise_mm times a fixed sequence
// (sin(2.39996 i): RMS about 0.7 noise_mm, no seed).
struct SectionPart {
  std::vector<Eigen::Vector2d> uv;
  double noise_scale = 1.0;  // of noise_mm, for this part's points
};
Profile sample_section(const std::vector<SectionPart>& parts, double tilt_deg, double shift_y_mm,
                       double noise_mm, const std::vector<std::pair<int, int>>& lost = {}) {
  const Eigen::Rotation2Dd rot(tilt_deg * M_PI / 180.0);
  std::vector<Eigen::Vector2d> pts;
  std::vector<float> cols;
  for (const SectionPart& part : parts) {
    for (std::size_t k = 0; k + 1 < part.uv.size(); ++k) {
      const Eigen::Vector2d p0 = rot * part.uv[k] + Eigen::Vector2d(shift_y_mm, 0.0),
                            p1 = rot * part.uv[k + 1] + Eigen::Vector2d(shift_y_mm, 0.0);
      const double lo = std::min(p0.x(), p1.x()), hi = std::max(p0.x(), p1.x());
      for (int c = static_cast<int>(std::ceil(lo / kSectionPitch)); c * kSectionPitch < hi; ++c) {
        const double y = c * kSectionPitch;
        if (!pts.empty() && y <= pts.back().x() + 1e-9) continue;
        bool gone = false;
        for (const auto& [l, h] : lost) gone = gone || (c >= l && c < h);
        if (gone) continue;
        const double t = (y - p0.x()) / (p1.x() - p0.x());
        const double n =
            part.noise_scale * noise_mm * std::sin(2.39996 * static_cast<double>(pts.size()));
        pts.emplace_back(y, p0.y() + t * (p1.y() - p0.y()) + n);
        cols.push_back(static_cast<float>(c + 300));
      }
    }
  }
  return test::make_profile(pts, cols);
}
SeamMeasurement measure_section(const Profile& pr, SeamFeatures* f, SegmentList* segments) {
  SegmentList& sl = *segments;
  Segmenter seg(SegmentParams{}, 1024);
  seg.segment(pr, sl);
  SeamParams p;
  p.joint = JointType::kVGroove;
  return measure_seam(pr, sl, LaserPlane{}, p, f);
}

// A tilted groove whose -y land wall below the root edge is seen (it runs
// on from the face's chain, bent 35 deg away from it, behind its line):
// the wall's first points near the corner lie within the face's tolerance
// of its line (asserted), and growing through them read the face's end
// down the wall, the root too deep (noisy frames 0.11-0.12 mm off). They
// are the wall's (v_groove_leave_wall): the root within kWallRootTolMm.
TEST(VGrooveEnds, AFaceDoesNotGrowIntoItsLandWall) {
  constexpr double kDepth = 1.5, kHalfOpen = 35.0 * M_PI / 180.0, kGap = 0.3, kWall = 0.6;
  constexpr double kTilt = -25.0, kNoise = 0.025;
  const double half_top = kDepth * std::tan(kHalfOpen) + kGap / 2;
  const std::vector<SectionPart> parts = {
      {{{-7.0, 0.0}, {-half_top, 0.0}, {-kGap / 2, kDepth}, {-kGap / 2, kDepth + kWall}}},
      {{{kGap / 2, kDepth}, {half_top, 0.0}, {7.0, 0.0}}}};
  const Eigen::Rotation2Dd rot(kTilt * M_PI / 180.0);
  const Eigen::Vector2d corner = rot * Eigen::Vector2d(-kGap / 2, kDepth);
  // The first column past the corner lies 0.8 of a column beyond it.
  const double shift =
      (std::ceil(corner.x() / kSectionPitch) + 0.8) * kSectionPitch - corner.x() - kSectionPitch;
  const Profile pr = sample_section(parts, kTilt, shift, kNoise);
  const Eigen::Vector2d root = rot * Eigen::Vector2d(0.0, kDepth) + Eigen::Vector2d(shift, 0.0);
  SeamFeatures f;
  SegmentList sl;
  const SeamMeasurement m = measure_section(pr, &f, &sl);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  // Precondition: the wall's first point past the corner lies within 3 RMS
  // of the -y face's line (growth would take it).
  ASSERT_GE(f.seg[0], 0);
  const Segment& face = sl.seg[static_cast<std::size_t>(f.seg[0])];
  int first_wall = -1;
  for (int i = 0; i < pr.count && first_wall < 0; ++i)
    if (pr.y_mm[static_cast<std::size_t>(i)] > corner.x() + shift) first_wall = i;
  ASSERT_GE(first_wall, 0);
  EXPECT_LE(std::abs(face.distance(pr.yz(first_wall))), 3.0 * face.rms_mm);
  // The sampled noise moves the lines by a few um; the end columns' sampling
  // (half a column along each face, 0.0125 mm) bounds the rest.
  constexpr double kWallRootTolMm = 0.025;
  EXPECT_NEAR(m.p_S.y(), root.x(), kWallRootTolMm);
  EXPECT_NEAR(m.p_S.z(), root.y(), kWallRootTolMm);
  // The face keeps its own columns up to the corner: its edge there.
  const Eigen::Vector2d edge = corner + Eigen::Vector2d(shift, 0.0);
  EXPECT_LE((f.edge_a - edge).norm(), kWallRootTolMm);
}

// The other land's gap wall chained into a steep face (noisy tilted frame,
// seed 27, scene 27; the +y face at 3.4 rows per column): with a segmenter
// jump limit of kChainingJumpMm the -y land's wall below its edge, lit over
// five columns and going deeper, chains into the +y face's segment; its
// last two points sit at the face's root end, going deeper inwards, and the
// face's own root end lies 0.3 mm above them. They leave the face
// (v_groove_leave_gap_wall); with them the root was read down the wall,
// 0.127 mm off, reported ok. The pipeline's own V-groove limit
// (steep_face_jumps, 0.51 mm) is higher; the rule holds for any limit.
TEST(VGrooveEnds, TheOtherLandsGapWallIsNotPartOfAFace) {
  constexpr double kChainingJumpMm = 0.4;  // chains the wall on this frame (0.25: it does not)
  const SensorModel sensor = test::default_sensor();
  PipelineConfig cfg = steep_config(sensor);
  cfg.steep_face_jumps = false;
  cfg.segments.max_jump_mm = kChainingJumpMm;
  Pipeline pipeline(cfg);
  const test::RandomScene s =
      test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 1, 27, 27);
  const sim::RenderResult r = sim::render(sensor, s.scenario);
  ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag);
  const SeamMeasurement m = pipeline.process(r.image, r.truth.roi);
  EXPECT_EQ(m.status, SeamStatus::kOk) << m.quality;
  EXPECT_LE((m.p_S - r.truth.seam.p_S_mm).norm(), kWrongMm) << m.quality;
}

// The other land's gap wall below the other face's edge, cut from the face
// by the outlier trim but its last point: noisy tilted frame (seed 22,
// scene 4) with a steep-face pass searching up to 8 rows per column (a
// window of 28 rows each side, FWHM up to 40). The +y face (6.6 rows per
// column) is recovered; the -y land's wall goes down from the -y face's
// end over 4 columns, and the +y face's segment keeps the wall's deepest
// point, 0.31 mm below the face's next point: its end read there, the root
// too deep (0.133 mm off, reported ok). A run that starts at the other
// face's end and reaches this face's end through the points between them
// is the wall's (v_groove_leave_gap_wall): not a wrong answer.
TEST(VGrooveEnds, TheOtherLandsWallBetweenTheFacesIsNotAFacesEnd) {
  const SensorModel sensor = test::default_sensor();
  PipelineConfig cfg = steep_config(sensor);
  cfg.steep.max_slope_px = 8.0;
  cfg.steep.search_half_px = 28;
  cfg.steep.max_fwhm_px = 40.0;
  cfg.steep.half_px_per_slope = 0.0;
  Pipeline pipeline(cfg);
  const test::RandomScene s =
      test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 1, 22, 4);
  const sim::RenderResult r = sim::render(sensor, s.scenario);
  ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag);
  const SeamMeasurement m = pipeline.process(r.image, r.truth.roi);
  EXPECT_EQ(m.status, SeamStatus::kOk) << m.quality;
  EXPECT_LE((m.p_S - r.truth.seam.p_S_mm).norm(), kWrongMm) << m.quality;
}

// A step beyond a face at the base window's slope follows only a chain
// running steep in the image: hard tilted frame (the suites' scene
// generator; hard set, seed 20, scene 33: the committed seed's hard set),
// whose -y face runs under 1 row per column in the image into the root,
// where the root gap's lit wall goes down 4 points, the first 9 rows (0.36
// mm) below the face's end across a lost column. With every chain allowed
// the steep limit (steep.max_slope_px 10 plus the centroid's tolerance:
// 0.51 mm) the face's chain runs on into the wall: the wall's piece takes
// the face's last point and the face's pieces split 5.2 deg apart, the
// outer one a rival pair with the +y face (refused, q_unique 0.11). The
// face's chain ends at the wall (SegmentParams::steep_course_px), and the
// root is read on the face.
TEST(VGrooveSteep, AFacesChainDoesNotRunIntoTheRootWallAtTheSearchsSlope) {
  const SensorModel sensor = test::default_sensor();
  Pipeline pipeline(steep_config(sensor));
  const test::RandomScene s =
      test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 2, 20, 33);
  const sim::RenderResult r = sim::render(sensor, s.scenario);
  ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag);
  const SeamMeasurement m = pipeline.process(r.image, r.truth.roi);
  EXPECT_EQ(m.status, SeamStatus::kOk) << m.quality;
  EXPECT_LE((m.p_S - r.truth.seam.p_S_mm).norm(), kWrongMm) << m.quality;
}

// A short land wall that the growth takes whole: on a hard tilted frame
// (the suites' scene generator, counter-based: the same frame on every
// platform; hard set, seed 44, scene 22) the +y face's speckle gives it a
// tolerance that covers its last columns and the wall's first two below
// the edge, and too few points lie beyond them to be a wall's run. The
// grown points themselves are then the run (v_groove_leave_wall): past the
// corner they leave the face, whose end was read down the wall (the root
// 0.14 mm too deep, reported ok). Not a wrong answer: refused, or within
// kWrongMm.
TEST(VGrooveEnds, AShortWallTheFaceGrewOverIsNotTheFace) {
  const SensorModel sensor = test::default_sensor();
  const PipelineConfig cfg = steep_config(sensor);
  Pipeline pipeline(cfg);
  const test::RandomScene s =
      test::random_scene(test::SceneFamily::kTilted, JointType::kVGroove, 2, 44, 22);
  const sim::RenderResult r = sim::render(sensor, s.scenario);
  ASSERT_TRUE(r.truth.seam.visible && !r.truth.expect_flag);
  const SeamMeasurement m = pipeline.process(r.image, r.truth.roi);
  const double err = (m.p_S - r.truth.seam.p_S_mm).norm();
  if (m.status == SeamStatus::kOk) {
    EXPECT_LE(err, kWrongMm) << m.quality;
  }
}

// A hard frame's ghost: a line parallel to the +y face, 0.25 mm across from
// it, seen over the face's lower 0.9 mm (the real face lost: steep, dim),
// then the +y plate's light from the groove's top edge on. Paired with the
// -y face the ghost reads a 0.45 mm root gap, the root 0.125 mm off; its
// line meets the plate's line 0.25 mm inside the plate's light, so it is no
// face (v_groove_top_overrun_mm): refused. The real face's lower part in
// its place meets its plate where the plate's light begins: the root
// within kTopRootTolMm, ok.
TEST(VGrooveEnds, ALineThatMeetsItsTopPlateInsideThePlatesLightIsNoFace) {
  constexpr double kDepth = 1.5, kHalfOpen = 30.0 * M_PI / 180.0, kGap = 0.2;
  constexpr double kSeenMm = 0.9;  // of the +y face (or its ghost), from the root up
  const double half_top = kDepth * std::tan(kHalfOpen) + kGap / 2;
  const Eigen::Vector2d up(std::sin(kHalfOpen), -std::cos(kHalfOpen));  // +y face, rootwards up
  constexpr double kExactTolMm = 0.5 * kSectionPitch;                   // the ends' column sampling
  for (const double across : {0.25, 0.0}) {
    SCOPED_TRACE(across);
    const Eigen::Vector2d b0(kGap / 2 + across, kDepth);
    const std::vector<SectionPart> parts = {{{{-7.0, 0.0}, {-half_top, 0.0}, {-kGap / 2, kDepth}}},
                                            {{b0, b0 + kSeenMm * up}},
                                            {{{half_top, 0.0}, {7.0, 0.0}}}};
    const Profile pr = sample_section(parts, 0.0, 0.0, 0.0);
    SeamFeatures f;
    SegmentList sl;
    const SeamMeasurement m = measure_section(pr, &f, &sl);
    if (across > 0.0) {
      EXPECT_NE(m.status, SeamStatus::kOk) << m.quality;
      EXPECT_EQ(f.q_geometry, 0.0);
      EXPECT_GT(std::abs(m.p_S.y()), 0.1);  // what it would have reported: wrong
    } else {
      ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
      EXPECT_NEAR(m.p_S.y(), 0.0, kExactTolMm);
      EXPECT_NEAR(m.p_S.z(), kDepth, kExactTolMm);
    }
  }
}

// A tilted groove whose steep -y face lost its last two columns (its end
// read 0.2 mm high) and whose +y face lost ten columns eight from its root
// end: those eight are a piece of their own. Without them the +y face's
// end too is read high and the root rests on the -y face's short end,
// 0.1 mm and more off; across the lost columns the +y face goes on through
// them (v_groove_grow_across_lost) and the root rests on its end.
TEST(VGrooveEnds, AFaceGoesOnAcrossLostColumnsToItsRootEnd) {
  constexpr double kDepth = 1.5, kHalfOpen = 30.0 * M_PI / 180.0, kGap = 0.3, kTilt = 15.0;
  const double half_top = kDepth * std::tan(kHalfOpen) + kGap / 2;
  const std::vector<SectionPart> parts = {{{{-7.0, 0.0}, {-half_top, 0.0}, {-kGap / 2, kDepth}}},
                                          {{{kGap / 2, kDepth}, {half_top, 0.0}, {7.0, 0.0}}}};
  const Eigen::Rotation2Dd rot(kTilt * M_PI / 180.0);
  const Eigen::Vector2d ea = rot * Eigen::Vector2d(-kGap / 2, kDepth),
                        eb = rot * Eigen::Vector2d(kGap / 2, kDepth);
  const int ca = static_cast<int>(std::floor(ea.x() / kSectionPitch)),
            cb = static_cast<int>(std::ceil(eb.x() / kSectionPitch));
  const Profile pr = sample_section(parts, kTilt, 0.0, 0.0, {{ca - 1, ca + 1}, {cb + 8, cb + 18}});
  SeamFeatures f;
  SegmentList sl;
  const SeamMeasurement m = measure_section(pr, &f, &sl);
  ASSERT_EQ(m.status, SeamStatus::kOk) << m.quality;
  const Eigen::Vector2d root = rot * Eigen::Vector2d(0.0, kDepth);
  // The -y face's lost end moves the root along the +y face's edge only
  // through the gap's edges' depth: within the end sampling of a column.
  constexpr double kExactTolMm = kSectionPitch;
  EXPECT_NEAR(m.p_S.y(), root.x(), kExactTolMm);
  EXPECT_NEAR(m.p_S.z(), root.y(), kExactTolMm);
}

}  // namespace
}  // namespace seamtrack::vision
