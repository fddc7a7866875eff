// Joint history: ring buffer behaviour and the linear interpolation against
// values worked out by hand.
#include "seamtrack/robot/joint_history.hpp"

#include <gtest/gtest.h>

namespace seamtrack::robot {
namespace {

constexpr double kExactTol = 1e-15;  // rad: the weights are exact binary fractions here
static_assert(!std::is_copy_constructible_v<JointHistory<8>>);
static_assert(!std::is_copy_assignable_v<RingBuffer<int, 8>>);

TEST(RingBuffer, OverwritesTheOldestWhenFull) {
  RingBuffer<int, 4> rb;
  for (int i = 1; i <= 6; ++i) rb.push(i);
  ASSERT_EQ(rb.size(), 4u);
  EXPECT_EQ(rb.oldest(), 3);
  EXPECT_EQ(rb.newest(), 6);
  EXPECT_EQ(rb[1], 4);
}

JointVector ramp(double v) {
  return (JointVector() << v, 2 * v, -v, 0.5 * v, 0, 10 * v).finished();
}

TEST(JointHistory, InterpolationWeightsAreTheRightWayRound) {
  JointHistory<8> h;
  ASSERT_TRUE(h.push(0, ramp(0.0)));
  ASSERT_TRUE(h.push(4'000'000, ramp(4.0)));
  JointVector q;
  // A quarter of the way from t_k to t_{k+1}: q = 0.75 q_k + 0.25 q_{k+1} = 1.
  ASSERT_EQ(h.interpolate(1'000'000, &q), InterpolationStatus::kOk);
  EXPECT_NEAR(q[0], 1.0, kExactTol);
  EXPECT_NEAR(q[5], 10.0, kExactTol);
  // The paper's printed eq. (1) would give 0.25 q_k + 0.75 q_{k+1} = 3 here.
  EXPECT_GT(std::abs(q[0] - 3.0), 1.0);
  // At the sample times the samples themselves.
  ASSERT_EQ(h.interpolate(0, &q), InterpolationStatus::kOk);
  EXPECT_EQ(q, ramp(0.0));
  ASSERT_EQ(h.interpolate(4'000'000, &q), InterpolationStatus::kOk);
  EXPECT_EQ(q, ramp(4.0));
}

// Samples with velocities: the Hermite reproduces a cubic motion exactly
// (a straight line cannot), and a hand-worked midpoint value.
TEST(JointHistory, HermiteWithVelocitiesIsExactForACubicMotion) {
  constexpr double kCubicTol = 1e-12;  // rad, rounding only
  // q(t) = 0.3 + 2 t - 40 t^2 + 900 t^3 per joint (scaled), t in s.
  auto q_at = [](double t) { return ramp(0.3 + 2 * t - 40 * t * t + 900 * t * t * t); };
  auto qd_at = [](double t) { return ramp(2 - 80 * t + 2700 * t * t); };
  JointHistory<8> h;
  for (int k = 0; k < 4; ++k) {
    const double t = 0.004 * k;
    ASSERT_TRUE(h.push(4'000'000LL * k, q_at(t), qd_at(t)));
  }
  JointVector q;
  for (Nanos t_ns : {1'000'000LL, 5'300'000LL, 11'999'000LL}) {
    ASSERT_EQ(h.interpolate(t_ns, &q), InterpolationStatus::kOk);
    EXPECT_NEAR((q - q_at(static_cast<double>(t_ns) * 1e-9)).cwiseAbs().maxCoeff(), 0.0, kCubicTol)
        << t_ns;
  }
  // Midpoint by hand: (q_k + q_{k+1}) / 2 + h (qd_k - qd_{k+1}) / 8.
  JointHistory<8> m;
  ASSERT_TRUE(m.push(0, ramp(0.0), ramp(100.0)));
  ASSERT_TRUE(m.push(4'000'000, ramp(1.0), ramp(0.0)));
  ASSERT_EQ(m.interpolate(2'000'000, &q), InterpolationStatus::kOk);
  EXPECT_NEAR(q[0], 0.5 + 0.004 * 100.0 / 8.0, kCubicTol);
  // Without velocities on one side: the straight line.
  JointHistory<8> l;
  ASSERT_TRUE(l.push(0, ramp(0.0), ramp(100.0)));
  ASSERT_TRUE(l.push(4'000'000, ramp(1.0)));
  ASSERT_EQ(l.interpolate(2'000'000, &q), InterpolationStatus::kOk);
  EXPECT_NEAR(q[0], 0.5, kCubicTol);
}

TEST(JointHistory, FindsTheRightPairAcrossTheRing) {
  JointHistory<8> h;
  // 20 samples of q = t (ms) + t^2/100 (not linear, so each pair differs).
  for (int k = 0; k < 20; ++k) {
    const double t = 4.0 * k;
    ASSERT_TRUE(h.push(static_cast<Nanos>(t * 1e6), ramp(t + t * t / 100.0)));
  }
  ASSERT_EQ(h.size(), 8u);
  EXPECT_EQ(h.oldest().t_ns, 48'000'000);
  JointVector q;
  // t = 61 ms lies between 60 (q = 96) and 64 (q = 104.96): 0.75 * 96 + 0.25 * 104.96 = 98.24.
  ASSERT_EQ(h.interpolate(61'000'000, &q), InterpolationStatus::kOk);
  EXPECT_NEAR(q[0], 98.24, 1e-12);
  EXPECT_EQ(h.interpolate(47'999'999, &q), InterpolationStatus::kTooOld);
  EXPECT_EQ(h.interpolate(76'000'001, &q), InterpolationStatus::kNotYet);
}

TEST(JointHistory, RefusesSamplesThatDoNotMoveForward) {
  JointHistory<4> h;
  JointVector q;
  EXPECT_EQ(h.interpolate(0, &q), InterpolationStatus::kEmpty);
  EXPECT_TRUE(h.push(100, ramp(1)));
  EXPECT_FALSE(h.push(100, ramp(2)));
  EXPECT_FALSE(h.push(50, ramp(2)));
  EXPECT_EQ(h.size(), 1u);
}

}  // namespace
}  // namespace seamtrack::robot
