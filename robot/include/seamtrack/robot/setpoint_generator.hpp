// The real-time Setpoint Generator of trajectory-based control (the paper's
// figure 2): it owns the Motion Location Buffer and computes, each time it is
// asked (every 4 ms), only the NEXT Cartesian setpoint T_B_T,d(k) of a tool
// frame T (the sensor tool S when teaching, the laser tool L when tracking)
// along the path from the current pose through the buffered locations.
//
// Path: straight lines between the locations, each interior corner rounded
// by a circular arc tangent to both lines (tangent distance at most
// MotionDescriptor::max_blend_mm and at most half of the outgoing line), so
// the path is tangent continuous and the robot does not stop at corners.
// Orientation: slerp on the rotation manifold between the locations'
// orientations as a function of arc length (each location's knot at its arc
// length along the path as it was appended, a point inside the corner arc
// that later rounds it), so it is continuous everywhere.
// Speed along the path: the largest that respects, at every setpoint,
//   speed <= velocity_mm_s, the arc's lateral limit sqrt(lateral * r), the
//   angular limit, and a stop at the end of the buffered path;
//   (v(k+1) - v(k)) / T in [-decel, +accel].
// A location appended before the end is reached extends the path ahead of
// the current setpoint (never behind it), so the motion goes on at speed.
// When the buffer runs empty the motion ends at the last location in a
// controlled stop within the deceleration limit: never a jump.
//
// Units: mm, rad, mm/s, mm/s^2, rad/s; cycle in ns. Frames: every pose is
// T_B_T (tool T in the robot base B).
// Memory: all storage is allocated at construction (capacity locations);
// append() and next() never allocate. Not thread safe: the 4 ms loop owns it.
#pragma once

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <string>

#include "seamtrack/core/time.hpp"
#include "seamtrack/core/transform.hpp"
#include "seamtrack/robot/motion_buffer.hpp"

namespace seamtrack::robot {

// The Motion descriptor: limits of the tool's motion along the path.
struct MotionDescriptor {
  double velocity_mm_s = 250.0;          // path speed
  double accel_mm_s2 = 10000.0;          // tangential acceleration
  double decel_mm_s2 = 10000.0;          // tangential deceleration (positive number)
  double lateral_accel_mm_s2 = 20000.0;  // centripetal, v^2 / r in the corner arcs
  double angular_velocity_rad_s = 30.0;  // tool rotation rate
  double max_blend_mm = 5.0;             // largest corner rounding (tangent distance)
  Nanos cycle_ns = kRobotCycleNs;        // setpoint period

  // Empty string when usable, else what is wrong (e.g. "velocity_mm_s must be > 0").
  std::string validate() const;
};

// One setpoint, as the generator hands it to the inverse kinematics.
struct Setpoint {
  Transform T_B_T = Transform::Identity();        // pose of the tool, in B
  Eigen::Vector3d v_B = Eigen::Vector3d::Zero();  // mm/s, (p(k) - p(k-1)) / T
  double speed_mm_s = 0.0;                        // |v_B|, along the path
  double s_mm = 0.0;                              // arc length since reset()
  std::size_t locations_ahead = 0;                // buffered locations not yet reached
  bool moving = false;                            // false once at rest
};

// Why append() refused a location.
enum class AppendResult : std::uint8_t {
  kOk = 0,
  kFull = 1,        // the Motion Location Buffer is full
  kInvalid = 2,     // non-finite or non-rigid pose
  kCoincident = 3,  // closer than kMinSegmentMm to the previous location
  kStopping = 4,    // a controlled stop was requested; no new locations
};
const char* to_string(AppendResult result);

class SetpointGenerator {
 public:
  // Segments shorter than this are refused (a pure rotation is not a path).
  static constexpr double kMinSegmentMm = 1e-3;

  // capacity: how many locations the Motion Location Buffer holds.
  // Throws std::invalid_argument when motion.validate() is not empty.
  SetpointGenerator(const MotionDescriptor& motion, std::size_t capacity);

  // At rest at T_B_T_now, buffer emptied.
  void reset(const Transform& T_B_T_now);

  // Adds a location at the end of the Motion Location Buffer.
  AppendResult append(const Transform& T_B_T_location);

  // The next setpoint (advances time by one cycle).
  Setpoint next();

  // Controlled stop: decelerates at decel along the buffered path and drops
  // what is left once at rest. Cleared by reset().
  void request_stop();

  bool moving() const { return v_mm_s_ > 0.0 || s_mm_ < path_end_s_; }
  // Locations appended and not yet reached.
  std::size_t locations_ahead() const;
  std::size_t capacity() const { return entries_.capacity(); }
  bool full() const { return entries_.full(); }
  // Arc length (mm) from the current setpoint to the end of the buffered path.
  double remaining_mm() const { return path_end_s_ - s_mm_; }
  // Distance (mm) the tool needs to stop from its current speed.
  double stopping_distance_mm() const;
  const Setpoint& current() const { return current_; }
  // The last location appended (or the reset pose).
  const Transform& last_location() const { return last_location_; }
  const MotionDescriptor& motion() const { return motion_; }

 private:
  // The path portion that leads to one location: a line, then (once the
  // next location is known) the corner arc at the location; plus the
  // orientation segment ending at the location's knot.
  struct Entry {
    Transform T_B_T = Transform::Identity();
    Eigen::Vector3d line_a = Eigen::Vector3d::Zero();   // start of the line
    Eigen::Vector3d line_u = Eigen::Vector3d::UnitX();  // unit direction
    double line_s0 = 0.0;
    double line_len = 0.0;
    bool has_arc = false;
    Eigen::Vector3d arc_p0 = Eigen::Vector3d::Zero();  // arc start
    Eigen::Vector3d arc_u = Eigen::Vector3d::UnitX();  // tangent at the start
    Eigen::Vector3d arc_n = Eigen::Vector3d::UnitY();  // towards the centre
    double arc_r = 0.0;
    double arc_angle = 0.0;
    double arc_s0 = 0.0;
    double arc_cap_mm_s = 0.0;  // lateral-acceleration speed limit
    double stop_cap_s = -1.0;   // >= 0: a sharp corner here, speed 0 at this s
    Eigen::Quaterniond q0 = Eigen::Quaterniond::Identity();  // orientation segment
    Eigen::Quaterniond q1 = Eigen::Quaterniond::Identity();
    double ori_s0 = 0.0;
    double ori_s1 = 0.0;
    double ori_cap_mm_s = 0.0;  // angular-velocity speed limit
    double end_s() const { return has_arc ? arc_s0 + arc_r * arc_angle : line_s0 + line_len; }
  };

  Eigen::Vector3d position_at(double s) const;
  Eigen::Quaterniond orientation_at(double s) const;
  double orientation_cap(const Entry& e) const;
  double max_next_speed() const;
  void drop_passed();

  MotionDescriptor motion_;
  double T_s_ = 0.004;  // cycle in s
  BoundedBuffer<Entry> entries_;
  Transform last_location_ = Transform::Identity();
  Eigen::Vector3d rest_p_ = Eigen::Vector3d::Zero();  // pose when no entries remain
  Eigen::Quaterniond rest_q_ = Eigen::Quaterniond::Identity();
  double s_mm_ = 0.0;
  double v_mm_s_ = 0.0;
  double path_end_s_ = 0.0;
  bool stopping_ = false;
  Setpoint current_;
};

}  // namespace seamtrack::robot
