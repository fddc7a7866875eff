// Seam Location Buffer: removal of unreliable measurements, position-domain
// filtering (the same at any speed), prediction ahead of the last point.
#include "seamtrack/robot/seam_buffer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace seamtrack::robot {
namespace {

constexpr double kNoiseMm = 0.010;          // 10 um per coordinate across the seam
constexpr double kCircleBiasTolMm = 0.002;  // local quadratic on R = 10 mm, h = 2.5 mm
constexpr double kPredictTolMm = 0.03;      // 5 mm ahead on a circle (6 mm end fit)

SeamLocation at(std::uint64_t seq, const Eigen::Vector3d& p, double quality = 1.0,
                SeamStatus status = SeamStatus::kOk) {
  SeamLocation l;
  l.seq = seq;
  l.p_B = p;
  l.quality = quality;
  l.status = status;
  return l;
}

Eigen::Vector3d circle(double R, double s) {
  return {R * std::sin(s / R), R * (1.0 - std::cos(s / R)), 0.0};
}

double circle_error(double R, const Eigen::Vector3d& p) {
  return std::abs((p - Eigen::Vector3d(0, R, 0)).norm() - R);
}

TEST(SeamBuffer, OptionsValidateNamesTheKey) {
  SeamBufferOptions o;
  EXPECT_EQ(o.validate(), "");
  o.filter_half_width_mm = 0.0;
  EXPECT_NE(o.validate().find("filter_half_width_mm"), std::string::npos);
  EXPECT_THROW(SeamBuffer{o}, std::invalid_argument);
}

TEST(SeamBuffer, RejectsStatusQualityOrderAndNonFinite) {
  SeamBuffer b;
  EXPECT_EQ(b.add(at(1, {0, 0, 0})), SeamAddResult::kAccepted);
  EXPECT_EQ(b.add(at(2, {1, 0, 0}, 1.0, SeamStatus::kNoSeam)), SeamAddResult::kBadStatus);
  EXPECT_EQ(b.add(at(3, {1, 0, 0}, 0.1)), SeamAddResult::kLowQuality);
  EXPECT_EQ(b.add(at(3, {1, 0, 0})), SeamAddResult::kOutOfOrder);  // seq 3 again
  EXPECT_EQ(b.add(at(4, {std::nan(""), 0, 0})), SeamAddResult::kInvalid);
  EXPECT_EQ(b.add(at(5, {1, 0, 0})), SeamAddResult::kAccepted);
  EXPECT_EQ(b.stats().bad_status, 1u);
  EXPECT_EQ(b.stats().low_quality, 1u);
  EXPECT_EQ(b.stats().out_of_order, 1u);
  EXPECT_EQ(b.stats().invalid, 1u);
  EXPECT_EQ(b.stats().accepted, 2u);
}

TEST(SeamBuffer, FiltersNoiseOnALine) {
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, kNoiseMm);
  SeamBuffer b;
  double raw_sq = 0.0;
  int n = 0;
  for (int i = 0; i <= 200; ++i) {
    const double y = noise(rng), z = noise(rng);
    raw_sq += y * y + z * z;
    ++n;
    b.add(at(static_cast<std::uint64_t>(i), {1.0 * i, y, z}));
  }
  b.flush();
  ASSERT_GT(b.filtered_count(), 190u);
  double sq = 0.0;
  for (std::size_t i = 0; i < b.filtered_count(); ++i) {
    const auto& p = b.filtered(i).p_B;
    sq += p.y() * p.y() + p.z() * p.z();
  }
  const double raw_rms = std::sqrt(raw_sq / n);
  const double rms = std::sqrt(sq / static_cast<double>(b.filtered_count()));
  EXPECT_LT(rms, 0.7 * raw_rms) << "raw " << raw_rms << " filtered " << rms;
}

TEST(SeamBuffer, TightCircleKeepsItsShape) {
  const double R = 10.0;
  SeamBuffer b;
  for (int i = 0; i <= 60; ++i) b.add(at(static_cast<std::uint64_t>(i), circle(R, 1.0 * i)));
  b.flush();
  ASSERT_GT(b.filtered_count(), 55u);
  for (std::size_t i = 0; i < b.filtered_count(); ++i) {
    EXPECT_LT(circle_error(R, b.filtered(i).p_B), kCircleBiasTolMm) << i;
    EXPECT_NEAR(b.filtered(i).curvature_per_mm, 1.0 / R, 0.01);
  }
}

// Position-domain filtering: a lateral ripple of 3 mm wavelength is damped
// the same whether the seam was measured every 0.25 mm (slow) or every
// 1 mm (fast). A time-domain filter of fixed length would not be.
TEST(SeamBuffer, FilterResponseIsIndependentOfSpeed) {
  const double kWavelengthMm = 5.0, kAmpMm = 0.02;
  auto gain = [&](double spacing) {
    SeamBuffer b;
    std::uint64_t seq = 0;
    for (double x = 0.0; x <= 100.0; x += spacing) {
      b.add(at(seq++, {x, kAmpMm * std::sin(2 * M_PI * x / kWavelengthMm), 0.0}));
    }
    b.flush();
    double num = 0.0, den = 0.0;
    for (std::size_t i = 0; i < b.filtered_count(); ++i) {
      const auto& p = b.filtered(i).p_B;
      if (p.x() < 10.0 || p.x() > 90.0) continue;
      const double ref = std::sin(2 * M_PI * p.x() / kWavelengthMm);
      num += p.y() * ref;
      den += ref * ref;
    }
    return num / den / kAmpMm;
  };
  const double slow = gain(0.25), fast = gain(1.0);
  EXPECT_LT(slow, 0.9);  // it does filter at this wavelength
  EXPECT_GT(slow, 0.1);
  EXPECT_NEAR(slow, fast, 0.15) << "slow " << slow << " fast " << fast;
}

TEST(SeamBuffer, SpatterOutliersAreRemoved) {
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, kNoiseMm * 0.5);
  SeamBuffer b;
  int gross = 0, medium = 0;
  for (int i = 0; i <= 300; ++i) {
    Eigen::Vector3d p(1.0 * i, noise(rng), noise(rng));
    if (i % 20 == 7) {
      p.y() += 1.5;  // far off: the gate
      ++gross;
    } else if (i % 20 == 14) {
      p.z() -= 0.12;  // inside the gate: the local-fit test
      ++medium;
    }
    b.add(at(static_cast<std::uint64_t>(i), p));
  }
  b.flush();
  EXPECT_GE(b.stats().outlier_gate, static_cast<std::size_t>(gross));
  // Every medium outlier goes; a few good neighbours may go with them.
  const std::size_t removed = b.stats().outlier_gate + b.stats().outlier_fit;
  EXPECT_GE(removed, static_cast<std::size_t>(gross + medium));
  EXPECT_LE(removed, static_cast<std::size_t>(3 * (gross + medium)));
  for (std::size_t i = 0; i < b.filtered_count(); ++i) {
    const auto& p = b.filtered(i).p_B;
    EXPECT_LT(std::hypot(p.y(), p.z()), 0.03) << "at x = " << p.x();
  }
}

TEST(SeamBuffer, RestartsWhenTheSeamReallyMoved) {
  SeamBufferOptions o;
  o.restart_after_rejects = 5;
  SeamBuffer b(o);
  std::uint64_t seq = 0;
  for (int i = 0; i < 20; ++i) b.add(at(seq++, {1.0 * i, 0, 0}));
  for (int i = 20; i < 40; ++i) b.add(at(seq++, {1.0 * i, 3.0, 0}));  // a 3 mm step
  EXPECT_EQ(b.stats().restarts, 1u);
  auto last = b.last_measured();
  ASSERT_TRUE(last);
  EXPECT_NEAR(last->p_B.y(), 3.0, 1e-9);
}

// Points along y = 0, 1 mm apart from x0 on, with noise_mm of noise across;
// returns how many were accepted.
int add_line(SeamBuffer& b, std::uint64_t& seq, double x0, int n, double noise_mm,
             std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, noise_mm);
  int accepted = 0;
  for (int i = 0; i < n; ++i) {
    if (b.add(at(seq++, {x0 + 1.0 * i, noise(rng), 0.0})) == SeamAddResult::kAccepted) ++accepted;
  }
  return accepted;
}

double max_filtered_offset(const SeamBuffer& b) {
  double m = 0.0;
  for (std::size_t i = 0; i < b.filtered_count(); ++i) {
    m = std::max(m, std::abs(b.filtered(i).p_B.y()));
  }
  return m;
}

constexpr double kSmallNoiseMm = 0.005;
constexpr double kFilteredTolMm = 0.010;  // filtered line off y = 0 (5 um noise)

// A spatter point that passes the gate widened by a gap (two points lost)
// tilts the prediction: without removing it, the gate refused every true
// point after it until a restart (the session-2 failure of track-unknown).
TEST(SeamBuffer, AnOutlierAtTheEndDoesNotLockOutTheSeam) {
  std::mt19937 rng(3);
  SeamBuffer b;
  std::uint64_t seq = 0;
  add_line(b, seq, 0.0, 20, kSmallNoiseMm, rng);
  seq += 2;                                                                 // two lost
  ASSERT_EQ(b.add(at(seq++, {22.0, 0.8, 0.0})), SeamAddResult::kAccepted);  // u = 3 mm: in the gate
  const int kMore = 20;
  EXPECT_EQ(add_line(b, seq, 23.0, kMore, kSmallNoiseMm, rng), kMore);
  EXPECT_EQ(b.stats().restarts, 0u);
  EXPECT_GE(b.stats().outlier_replaced + b.stats().outlier_fit, 1u);
  b.flush();
  EXPECT_LT(max_filtered_offset(b), kFilteredTolMm);
}

// An outlier among the first few points (no prediction to gate it yet):
// the true points after it are not lost, and the taught seam holds no trace
// of it.
TEST(SeamBuffer, AnOutlierAmongTheFirstPointsIsRemoved) {
  std::mt19937 rng(5);
  SeamBuffer b;
  std::uint64_t seq = 0;
  // The robot accelerating from rest: the first points close together.
  for (double x : {0.0, 0.03, 0.25}) b.add(at(seq++, {x, 0.0, 0.0}));
  ASSERT_EQ(b.add(at(seq++, {0.85, 1.1, 0.0})), SeamAddResult::kAccepted);
  const int kMore = 30;
  EXPECT_GE(add_line(b, seq, 1.5, kMore, kSmallNoiseMm, rng), kMore - 3);
  b.flush();
  ASSERT_GT(b.filtered_count(), static_cast<std::size_t>(kMore - 6));
  EXPECT_LT(max_filtered_offset(b), kFilteredTolMm);
  EXPECT_GT(b.measured_end_s(), 25.0);
}

// Three consecutive rejected points that agree with one another: the seam
// really is there (a step), so the fit restarts at once, not after
// restart_after_rejects points.
TEST(SeamBuffer, ConsistentRejectedPointsRestartTheFit) {
  std::mt19937 rng(9);
  SeamBuffer b;
  std::uint64_t seq = 0;
  add_line(b, seq, 0.0, 20, 0.0, rng);
  for (int i = 20; i < 30; ++i) b.add(at(seq++, {1.0 * i, 2.0, 0.0}));  // a 2 mm step
  EXPECT_EQ(b.stats().restarts, 1u);
  EXPECT_EQ(b.stats().outlier_gate, 2u);  // the first two, the third restarts
  auto last = b.last_measured();
  ASSERT_TRUE(last);
  EXPECT_NEAR(last->p_B.y(), 2.0, 1e-9);
}

// The prediction with a share of the curvature: 0 follows the end tangent.
TEST(SeamBuffer, PredictionCurvatureShareZeroIsTheTangent) {
  const double R = 20.0;
  SeamBuffer b;
  for (int i = 0; i <= 30; ++i) b.add(at(static_cast<std::uint64_t>(i), circle(R, 1.0 * i)));
  auto full = b.predict(5.0, 1.0);
  auto line = b.predict(5.0, 0.0);
  auto end = b.predict(0.0, 0.0);
  ASSERT_TRUE(full && line && end);
  EXPECT_LT(circle_error(R, full->p_B), kPredictTolMm);
  const Eigen::Vector3d expected = end->p_B + 5.0 * end->tangent_B;
  EXPECT_LT((line->p_B - expected).norm(), 1e-9);
  // The straight continuation leaves the circle by about d^2 / 2R.
  EXPECT_NEAR(circle_error(R, line->p_B), 25.0 / (2.0 * R), kPredictTolMm);
}

TEST(SeamBuffer, PredictsAlongTheOsculatingCircle) {
  const double R = 20.0;
  SeamBuffer b;
  for (int i = 0; i <= 30; ++i) b.add(at(static_cast<std::uint64_t>(i), circle(R, 1.0 * i)));
  auto e = b.predict(5.0);
  ASSERT_TRUE(e);
  EXPECT_TRUE(e->predicted);
  EXPECT_LT(circle_error(R, e->p_B), kPredictTolMm);
  EXPECT_LT((e->p_B - circle(R, 35.0)).norm(), 0.05);
  // Beyond the allowed horizon: no answer.
  EXPECT_FALSE(b.predict(b.options().max_prediction_mm + 1.0));
  // A point is projected back to its arc length.
  auto s = b.project(circle(R, 12.3) + Eigen::Vector3d(0, 0, 0.0), 10.0);
  ASSERT_TRUE(s);
  EXPECT_NEAR(*s, 12.3, 0.02);
}

TEST(SeamBuffer, PredictionCurvatureIsClamped) {
  SeamBufferOptions o;
  o.min_radius_mm = 8.0;
  SeamBuffer b(o);
  for (int i = 0; i <= 20; ++i) b.add(at(static_cast<std::uint64_t>(i), circle(3.0, 0.3 * i)));
  auto e = b.predict(2.0);
  ASSERT_TRUE(e);
  EXPECT_LE(e->curvature_per_mm, 1.0 / 8.0 + 1e-12);
}

}  // namespace
}  // namespace seamtrack::robot
