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
