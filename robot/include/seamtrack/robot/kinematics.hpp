// Kinematics of a 6-axis arm with a spherical wrist (Staubli RX class).
//
// What: the robot model (standard Denavit-Hartenberg table, joint limits,
// base and flange transforms; robot/models/*.yaml), forward kinematics
// T_B_N(q), all inverse-kinematics solutions (up to 8: shoulder front/back x
// elbow up/down x wrist flip) with the one nearest the current joints, and the
// geometric Jacobian of the flange.
//
// Convention: link i's transform is T_{i-1,i} = Rz(q_i + offset_i) Tz(d_i)
// Tx(a_i) Rx(alpha_i) (standard DH); T_B_N(q) = T_B_0 * T_0_1 ... T_5_6 * T_6_N.
// Frames: B robot base, N null frame at the flange (docs/conventions.md, "The seam point and its
// angle"). Units: mm, rad.
//
// The inverse kinematics is closed form for the structure the loader checks:
// joints 2 and 3 parallel (alpha_2 = 0), wrist axes 4, 5, 6 meeting in one
// point (a_4 = a_5 = a_6 = 0, d_5 = 0, alpha_4, alpha_5 = +-90 deg).
//
// Memory: a Kinematics is a plain value (copy freely); no method allocates,
// so forward/inverse/jacobian may run in a 4 ms loop. Const methods are
// thread safe.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "seamtrack/core/config.hpp"
#include "seamtrack/core/transform.hpp"

namespace seamtrack::robot {

inline constexpr int kJointCount = 6;
using JointVector = Eigen::Matrix<double, kJointCount, 1>;  // rad
// Rows: linear velocity of N's origin (mm/s per rad/s), then angular velocity
// (rad/s per rad/s), both in B.
using Jacobian = Eigen::Matrix<double, 6, kJointCount>;

struct DhLink {
  double a_mm = 0.0;
  double alpha_rad = 0.0;
  double d_mm = 0.0;
  double offset_rad = 0.0;  // theta_i = q_i + offset_i
  double q_min_rad = 0.0;
  double q_max_rad = 0.0;
  double qd_max_rad_s = 0.0;  // velocity limit
};

struct RobotModel {
  std::string name;
  std::string source;  // file it was loaded from (for messages)
  std::array<DhLink, kJointCount> links{};
  Transform T_B_0 = Transform::Identity();  // base frame B -> DH frame 0
  Transform T_6_N = Transform::Identity();  // DH frame 6 -> null frame N (flange)
  JointVector q_home = JointVector::Zero();
};

// Loads and validates a robot model file; throws ConfigError naming the
// file, the key and the reason (also when the arm is not of the structure the
// closed-form IK needs).
RobotModel load_robot_model(const std::filesystem::path& file);
RobotModel parse_robot_model(const ConfigNode& root);
// Path of the RX160 model shipped in the source tree (robot/models/).
std::filesystem::path default_robot_model_path();

// One inverse-kinematics solution. config bits: 1 = shoulder back (wrist
// centre behind axis 1), 2 = elbow down, 4 = wrist flipped (sin q5 < 0).
struct IkSolution {
  JointVector q = JointVector::Zero();
  std::uint8_t config = 0;
  bool within_limits = false;
};

struct IkSolutions {
  std::array<IkSolution, 8> solution{};
  int count = 0;  // solutions found (0 when the pose is out of reach)
};

class Kinematics {
 public:
  explicit Kinematics(RobotModel model);

  const RobotModel& model() const { return model_; }

  // T_B_N(q).
  Transform forward(const JointVector& q) const;
  // T_B_i for i = 0..6 (DH frames, in B) and N last; index 7 is T_B_N.
  std::array<Transform, kJointCount + 2> frames(const JointVector& q) const;
  // Geometric Jacobian of N's origin and orientation, in B.
  Jacobian jacobian(const JointVector& q) const;
  // Smallest singular value of the Jacobian with its linear rows scaled by
  // 1/reach (dimensionless); near 0 at a singularity.
  double singularity_measure(const JointVector& q) const;

  // All solutions for T_B_N. Angles are wrapped, per joint, to the value
  // within the limits nearest to q_seed (joints with more than 360 deg of
  // travel have a choice). At a wrist singularity (q5 = 0) q4 is kept at
  // q_seed's and q6 takes the rest; at a shoulder singularity (wrist centre
  // on axis 1) q1 is kept at q_seed's.
  IkSolutions inverse_all(const Transform& T_B_N, const JointVector& q_seed) const;
  // The solution within the limits nearest to q_current (Euclidean joint
  // distance); nullopt when none is reachable.
  std::optional<JointVector> inverse_nearest(const Transform& T_B_N,
                                             const JointVector& q_current) const;

  bool within_limits(const JointVector& q) const;
  // Distance from axis 1 to the wrist centre at full stretch (mm).
  double reach_mm() const { return reach_mm_; }

 private:
  Transform link_transform(int i, double q) const;
  RobotModel model_;
  double reach_mm_ = 0.0;
  double forearm_mm_ = 0.0;     // |w3|: joint 3 axis to the wrist centre
  double forearm_angle_ = 0.0;  // direction of w3 in frame 2 at theta3 = 0
};

// Wraps an angle to (-pi, pi].
double wrap_angle(double rad);

}  // namespace seamtrack::robot
