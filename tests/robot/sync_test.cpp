// Synchronisation: t_s in both modes, T_B_C composition, no use of the
// sensor clock's absolute times, and the seq-ordered location buffer.
#include "seamtrack/robot/sync.hpp"

#include <gtest/gtest.h>

#include <limits>

namespace seamtrack::robot {
namespace {

constexpr double kPoseTolMm = 1e-9;
constexpr double kRotTolRad = 1e-12;

Kinematics rx160() {
  return Kinematics(load_robot_model(default_robot_model_path()));
}

net::Result ok_result(Nanos t_send, Nanos t_rx_sensor_clock, Nanos seam_offset) {
  net::Result r;
  r.status = static_cast<std::uint8_t>(net::ResultStatus::kOk);
  r.t_send_ns = t_send;
  r.t_rx_ns = t_rx_sensor_clock;
  r.t_tx_ns = t_rx_sensor_clock + 5'000'000;
  r.start_offset_ns = 200'000;
  r.seam_offset_ns = seam_offset;
  r.p_S_mm = {0.0, 1.5, -0.25};
  r.alpha_rad = 0.1;
  return r;
}

TEST(Sync, SyncTimeInBothModes) {
  SyncParams p;
  p.delta_T_ns = 3'400'000;
  p.d_net_ns = 120'000;
  const net::Result r = ok_result(1'000'000'000, 777, 2'000'000);
  EXPECT_EQ(sync_time_ns(r, SyncMode::kFixedDelay, p), 1'003'400'000);
  EXPECT_EQ(sync_time_ns(r, SyncMode::kPerFrame, p), 1'000'000'000 + 120'000 + 2'000'000);
}

TEST(Sync, SensorClockAbsoluteTimesAreNeverUsed) {
  // The same measurement stamped on two sensor clocks 1000 s apart (and one
  // absurdly far away) must give the same seam location.
  const Kinematics k = rx160();
  JointHistory<64> h;
  for (int i = 0; i < 50; ++i) {
    JointVector q = k.model().q_home;
    q[0] += 1e-3 * i;
    ASSERT_TRUE(h.push(5'000'000'000 + i * kRobotCycleNs, q));
  }
  SyncParams p;
  for (SyncMode mode : {SyncMode::kFixedDelay, SyncMode::kPerFrame}) {
    SyncedSeam a, b, c;
    const Nanos t_send = 5'000'000'000 + 20 * kRobotCycleNs + 1'234'567;
    ASSERT_EQ(synchronise(7, ok_result(t_send, 42, 1'900'000), mode, p, h, k, &a), SyncStatus::kOk);
    ASSERT_EQ(synchronise(7, ok_result(t_send, 42 + 1'000 * kNanosPerSecond, 1'900'000), mode, p, h,
                          k, &b),
              SyncStatus::kOk);
    ASSERT_EQ(synchronise(7, ok_result(t_send, std::numeric_limits<Nanos>::min() / 2, 1'900'000),
                          mode, p, h, k, &c),
              SyncStatus::kOk);
    EXPECT_EQ(a.t_s_ns, b.t_s_ns);
    EXPECT_EQ(a.t_s_ns, c.t_s_ns);
    EXPECT_LT(translation_distance(a.T_B_C, b.T_B_C), kPoseTolMm);
    EXPECT_LT(translation_distance(a.T_B_C, c.T_B_C), kPoseTolMm);
  }
}

TEST(Sync, SeamFrameIsComposedAsFkTimesToolTimesMeasurement) {
  const Kinematics k = rx160();
  JointHistory<8> h;
  const JointVector q0 = k.model().q_home;
  JointVector q1 = q0;
  q1[0] += 0.004;  // rad
  ASSERT_TRUE(h.push(0, q0));
  ASSERT_TRUE(h.push(kRobotCycleNs, q1));
  SyncParams p;
  p.T_N_S = make_transform(Eigen::Vector3d(10, -5, 250),
                           Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())));
  p.d_net_ns = 100'000;
  // t_s = 0 + 100 us + 900 us = 1 ms: a quarter of the way.
  SyncedSeam s;
  ASSERT_EQ(synchronise(1, ok_result(0, 99, 900'000), SyncMode::kPerFrame, p, h, k, &s),
            SyncStatus::kOk);
  JointVector q_quarter = q0;
  q_quarter[0] += 0.001;
  const Transform expected =
      k.forward(q_quarter) * p.T_N_S * seam_frame_T_S_C(Eigen::Vector3d(0.0, 1.5, -0.25), 0.1);
  EXPECT_LT(translation_distance(s.T_B_C, expected), kPoseTolMm);
  EXPECT_LT(rotation_angle_between(s.T_B_C, expected), kRotTolRad);
}

TEST(Sync, StatusesForMissingData) {
  const Kinematics k = rx160();
  JointHistory<8> h;
  SyncParams p;
  SyncedSeam s;
  EXPECT_EQ(synchronise(1, ok_result(0, 0, 0), SyncMode::kPerFrame, p, h, k, &s),
            SyncStatus::kEmpty);
  ASSERT_TRUE(h.push(10 * kRobotCycleNs, k.model().q_home));
  ASSERT_TRUE(h.push(11 * kRobotCycleNs, k.model().q_home));
  EXPECT_EQ(synchronise(1, ok_result(0, 0, 0), SyncMode::kPerFrame, p, h, k, &s),
            SyncStatus::kTooOld);
  EXPECT_EQ(synchronise(1, ok_result(11 * kRobotCycleNs, 0, 0), SyncMode::kPerFrame, p, h, k, &s),
            SyncStatus::kNotYet);
  net::Result none = ok_result(10 * kRobotCycleNs, 0, 0);
  none.status = static_cast<std::uint8_t>(net::ResultStatus::kNoSeam);
  EXPECT_EQ(synchronise(1, none, SyncMode::kPerFrame, p, h, k, &s), SyncStatus::kNoMeasurement);
  net::Result nan = ok_result(10 * kRobotCycleNs, 0, 0);
  nan.p_S_mm[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(synchronise(1, nan, SyncMode::kPerFrame, p, h, k, &s), SyncStatus::kBadResult);
}

TEST(SeamLocationBuffer, KeepsSeqOrderAndItsBound) {
  SeamLocationBuffer buf(3);
  SyncedSeam s;
  s.seq = 5;
  EXPECT_EQ(buf.add(s), SeamLocationBuffer::Add::kStored);
  s.seq = 4;
  EXPECT_EQ(buf.add(s), SeamLocationBuffer::Add::kOutOfOrder);
  s.seq = 5;
  EXPECT_EQ(buf.add(s), SeamLocationBuffer::Add::kOutOfOrder);
  s.seq =
      0xFFFFFFFFu;  // older than 5 in serial arithmetic? no: 5 - 0xFFFFFFFF = 6 > 0, so it is older
  EXPECT_EQ(buf.add(s), SeamLocationBuffer::Add::kOutOfOrder);
  s.seq = 9;
  EXPECT_EQ(buf.add(s), SeamLocationBuffer::Add::kStored);
  s.seq = 10;
  EXPECT_EQ(buf.add(s), SeamLocationBuffer::Add::kStored);
  s.seq = 11;
  EXPECT_EQ(buf.add(s), SeamLocationBuffer::Add::kFull);
  EXPECT_EQ(buf.size(), 3u);
  EXPECT_EQ(buf.refused_out_of_order(), 3u);
  EXPECT_EQ(buf.refused_full(), 1u);
}

}  // namespace
}  // namespace seamtrack::robot
