// Robot simulator: scenario files, the taught motion, joint dynamics and the
// ideal (geometric) camera. See sim.hpp.
#include "seamtrack/robot/sim.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace seamtrack::robot {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegToRad = kPi / 180.0;
constexpr Nanos kSettleNs = 100 * kNanosPerMilli;  // simulated after the motion ends
constexpr double kCurveSampleMm = 0.25;            // seam sampling for the L1 -> L2 fit
constexpr int kHitIterations = 12;                 // column <-> time fixed point
constexpr double kHitConvergedNs = 0.01;
constexpr int kNewtonIterations = 30;
constexpr double kNewtonTolMm = 1e-12;
// V opening angles the renderer accepts (sim/workpiece.cpp).
constexpr double kMinOpeningDeg = 10.0;
constexpr double kMaxOpeningDeg = 170.0;

Nanos us_key(const ConfigNode& n, const std::string& key, Nanos fallback) {
  if (!n.has(key)) return fallback;
  const double us = n.get_double(key);
  if (us < 0.0) n.at(key).fail("must not be negative");
  return us_to_ns(us);
}

double positive(const ConfigNode& n, const std::string& key, double fallback) {
  const double v = n.get_double(key, fallback);
  if (!(v > 0.0)) n.at(key).fail("must be positive");
  return v;
}

double non_negative(const ConfigNode& n, const std::string& key, double fallback) {
  const double v = n.get_double(key, fallback);
  if (!(v >= 0.0)) n.at(key).fail("must not be negative");
  return v;
}

std::vector<PathPiece> parse_pieces(const ConfigNode& seam) {
  std::vector<PathPiece> pieces;
  if (seam.has("pieces")) {
    for (const ConfigNode& p : seam.at("pieces").elements()) {
      PathPiece c;
      c.radius_mm = p.get_double("radius_mm", 0.0);
      if (c.radius_mm != 0.0 && std::abs(c.radius_mm) < SeamCurve::kMinRadiusMm) {
        p.at("radius_mm").fail("|radius_mm| must be at least 0.5 (0 = straight)");
      }
      if (p.has("angle_deg")) {
        if (c.radius_mm == 0.0) p.at("angle_deg").fail("an angle needs a radius_mm");
        c.length_mm = std::abs(c.radius_mm) * std::abs(p.get_double("angle_deg")) * kDegToRad;
      } else {
        c.length_mm = p.get_double("length_mm");
      }
      if (!(c.length_mm > 0.0)) p.at("length_mm").fail("must be positive");
      pieces.push_back(c);
    }
    if (pieces.empty()) seam.at("pieces").fail("needs at least one piece");
    return pieces;
  }
  // shape: {type: line|arc|s_curve, ...}
  const ConfigNode shape = seam.at("shape");
  const std::string type = shape.get_string("type");
  const double straight = non_negative(shape, "straight_mm", 10.0);
  if (type == "line") {
    pieces.push_back({positive(shape, "length_mm", 100.0), 0.0});
    return pieces;
  }
  const double r = shape.get_double("radius_mm");
  if (std::abs(r) < SeamCurve::kMinRadiusMm)
    shape.at("radius_mm").fail("|radius_mm| must be at least 0.5");
  const double angle = positive(shape, "angle_deg", 60.0) * kDegToRad;
  const double arc = std::abs(r) * angle;
  if (straight > 0.0) pieces.push_back({straight, 0.0});
  if (type == "arc") {
    pieces.push_back({arc, r});
  } else if (type == "s_curve") {
    const std::int64_t repeat = shape.get_int("repeat", 1);
    if (repeat < 1 || repeat > 100) shape.at("repeat").fail("must be 1..100");
    for (std::int64_t i = 0; i < repeat; ++i) {
      // Out and back: left-right, straight, right-left, straight.
      pieces.push_back({arc, r});
      pieces.push_back({arc, -r});
      if (straight > 0.0) pieces.push_back({straight, 0.0});
      pieces.push_back({arc, -r});
      pieces.push_back({arc, r});
      if (straight > 0.0) pieces.push_back({straight, 0.0});
    }
    return pieces;
  } else {
    shape.at("type").fail("expected line, arc or s_curve, got '" + type + "'");
  }
  if (straight > 0.0) pieces.push_back({straight, 0.0});
  return pieces;
}

}  // namespace

std::filesystem::path scenario_dir() {
  return std::filesystem::path(SEAMTRACK_ROBOT_MODELS_DIR) / ".." / "scenarios";
}

// Ranges: what a welding cell can hold, so that a typo (a missing decimal
// point, 1e300) is refused before a simulation runs forever.
constexpr double kMaxCellMm = 10000.0;      // a pose or length inside a robot cell
constexpr double kMaxSimDurationS = 600.0;  // a simulated run of at most 10 minutes
constexpr double kMaxDelayUs = 1e6;         // any simulated latency or jitter: below 1 s
constexpr double kMaxClockOffsetNs = 1e18;  // clock offsets: 30 years either way

const FileSchema& sim_scenario_schema() {
  static const FileSchema schema(
      "robot simulator scenario (robot/scenarios/*.yaml)",
      {
          string_key("name", Need::kOptional, "name in messages"),
          string_key("robot_model", Need::kOptional,
                     "robot model file, relative to this file (default: the RX160)"),
          string_key("sensor_model", Need::kOptional,
                     "sensor model file, relative to this file (default: testdata/sensor.yaml)"),
          map_key("roi", Need::kOptional, "overrides the sensor model's ROI"),
          integer_key("roi.x", Need::kRequired, 0, 65535, "px", "first column"),
          integer_key("roi.y", Need::kRequired, 0, 65535, "px", "first row"),
          integer_key("roi.width", Need::kRequired, 1, 65535, "px", "columns"),
          integer_key("roi.height", Need::kRequired, 1, 65535, "px", "rows"),
          transform_key("T_N_S", Need::kRequired, kMaxCellMm, "the sensor tool on the flange"),
          map_key("seam", Need::kRequired, "the workpiece's seam"),
          string_key("seam.joint", Need::kOptional, "butt, lap, fillet or v_groove (butt)"),
          number_key("seam.gap_mm", Need::kOptional, 0.0, 10.0, "mm", "butt gap / V root gap"),
          number_key("seam.depth_mm", Need::kOptional, 0.0, 100.0, "mm", "v_groove depth"),
          number_key("seam.opening_angle_deg", Need::kOptional, kMinOpeningDeg, kMaxOpeningDeg,
                     "deg", "v_groove full opening angle"),
          number_key("seam.plate_thickness_mm", Need::kOptional, 0.1, 100.0, "mm",
                     "plate thickness"),
          transform_key("seam.T_B_P", Need::kRequired, kMaxCellMm,
                        "path plane in B; z_P into the material"),
          list_key("seam.pieces", Need::kOptional, "the path as pieces (or shape)"),
          map_key("seam.pieces[]", Need::kOptional, "one piece: straight or an arc"),
          number_key("seam.pieces[].length_mm", Need::kOptional, 0.0, kMaxCellMm, "mm",
                     "piece length"),
          number_key("seam.pieces[].radius_mm", Need::kOptional, -1e6, 1e6, "mm",
                     "arc radius, signed (0: straight)"),
          number_key("seam.pieces[].angle_deg", Need::kOptional, -3600.0, 3600.0, "deg",
                     "arc angle instead of length_mm"),
          map_key("seam.shape", Need::kOptional, "the path as a shape (or pieces)"),
          string_key("seam.shape.type", Need::kRequired, "line, arc or s_curve"),
          number_key("seam.shape.length_mm", Need::kOptional, 0.0, kMaxCellMm, "mm", "line length"),
          number_key("seam.shape.radius_mm", Need::kOptional, -1e6, 1e6, "mm", "arc radius"),
          number_key("seam.shape.angle_deg", Need::kOptional, 0.0, 360.0, "deg", "arc angle"),
          number_key("seam.shape.straight_mm", Need::kOptional, 0.0, kMaxCellMm, "mm",
                     "straight before, between and after the arcs"),
          integer_key("seam.shape.repeat", Need::kOptional, 1, 100, "", "s_curve repetitions"),
          map_key("motion", Need::kOptional, "how the robot moves the sensor"),
          number_key("motion.speed_mm_s", Need::kOptional, 0.0, 2000.0, "mm/s", "path speed"),
          number_key("motion.accel_mm_s2", Need::kOptional, 0.0, 1e6, "mm/s^2", "acceleration"),
          number_key("motion.lead_mm", Need::kOptional, 0.0, 1000.0, "mm",
                     "run-in before the seam"),
          number_key("motion.lateral_amplitude_mm", Need::kOptional, 0.0, 100.0, "mm",
                     "sine across the seam"),
          number_key("motion.lateral_frequency_hz", Need::kOptional, 0.0, 100.0, "Hz",
                     "frequency of the sine"),
          number_key("motion.duration_s", Need::kOptional, 0.0, kMaxSimDurationS, "s",
                     "run time (needed with speed 0)"),
          map_key("robot", Need::kOptional, "servo dynamics"),
          number_key("robot.natural_hz", Need::kOptional, 0.0, 1000.0, "Hz",
                     "servo natural frequency"),
          number_key("robot.damping", Need::kOptional, 0.0, 10.0, "", "servo damping ratio"),
          number_key("robot.encoder_noise_rad", Need::kOptional, 0.0, 0.1, "rad",
                     "1-sigma joint encoder noise"),
          number_key("robot.integration_step_us", Need::kOptional, 1.0, 4000.0, "us",
                     "integration step (divides 4 ms)"),
          map_key("timing", Need::kOptional, "network and camera timing"),
          number_key("timing.send_latency_us", Need::kOptional, 0.0, kMaxDelayUs, "us",
                     "robot send latency"),
          number_key("timing.wire_delay_us", Need::kOptional, 0.0, kMaxDelayUs, "us", "wire delay"),
          number_key("timing.wire_jitter_us", Need::kOptional, 0.0, kMaxDelayUs, "us",
                     "wire jitter"),
          number_key("timing.camera_start_latency_us", Need::kOptional, 0.0, kMaxDelayUs, "us",
                     "trigger to acquisition start"),
          number_key("timing.sensor_jitter_us", Need::kOptional, 0.0, kMaxDelayUs, "us",
                     "start jitter"),
          number_key("timing.processing_us", Need::kOptional, 0.0, kMaxDelayUs, "us",
                     "vision time"),
          integer_key("timing.robot_clock_offset_ns", Need::kOptional, -kMaxClockOffsetNs,
                      kMaxClockOffsetNs, "ns", "robot clock - true time"),
          integer_key("timing.sensor_clock_offset_ns", Need::kOptional, -kMaxClockOffsetNs,
                      kMaxClockOffsetNs, "ns", "sensor clock - true time"),
          number_key("timing.trigger_loss", Need::kOptional, 0.0, 1.0, "",
                     "fraction of triggers lost (below 1)"),
          number_key("timing.result_loss", Need::kOptional, 0.0, 1.0, "",
                     "fraction of results lost (below 1)"),
          integer_key("trigger_every_cycles", Need::kOptional, 1, 250, "",
                      "a trigger every N 4 ms cycles"),
          number_key("measurement_noise_mm", Need::kOptional, 0.0, 10.0, "mm",
                     "ideal camera's 1-sigma noise"),
          integer_key("seed", Need::kOptional, 0, 9.2e18, "", "random seed"),
      });
  return schema;
}

SimScenario parse_sim_scenario(const ConfigNode& root, const std::filesystem::path& base_dir) {
  // Every key known and every number in range: the reads below need no key
  // lists of their own.
  sim_scenario_schema().check(root);
  SimScenario s;
  s.source = root.source();
  s.name = root.get_string("name", "scenario");
  auto resolve = [&](const std::string& key, const std::filesystem::path& fallback) {
    if (!root.has(key)) return fallback;
    std::filesystem::path p = root.get_string(key);
    if (p.is_relative()) p = base_dir / p;
    if (!std::filesystem::exists(p)) root.at(key).fail("file not found: " + p.string());
    return p;
  };
  s.robot_model = resolve("robot_model", default_robot_model_path());
  s.sensor_model = resolve("sensor_model", std::filesystem::path(SEAMTRACK_ROBOT_MODELS_DIR) /
                                               ".." / ".." / "testdata" / "sensor.yaml");
  if (auto n = root.find("roi")) s.roi = read_roi(*n);
  s.T_N_S = root.at("T_N_S").as_transform();

  const ConfigNode seam = root.at("seam");
  const std::string joint = seam.get_string("joint", "butt");
  const auto jt = joint_type_from_string(joint);
  if (!jt) seam.at("joint").fail("expected butt, lap, fillet or v_groove, got '" + joint + "'");
  s.joint = *jt;
  s.gap_mm = non_negative(seam, "gap_mm", 0.0);
  s.plate_thickness_mm = positive(seam, "plate_thickness_mm", s.plate_thickness_mm);
  if (s.joint != JointType::kVGroove) {
    for (const char* k : {"depth_mm", "opening_angle_deg"}) {
      if (seam.has(k)) seam.at(k).fail("only for joint: v_groove");
    }
  } else {
    s.depth_mm = positive(seam, "depth_mm", s.depth_mm);
    if (s.depth_mm > s.plate_thickness_mm)
      seam.at("depth_mm").fail("must not exceed plate_thickness_mm");
    s.opening_angle_deg = seam.get_double("opening_angle_deg", s.opening_angle_deg);
    if (!(s.opening_angle_deg >= kMinOpeningDeg && s.opening_angle_deg <= kMaxOpeningDeg))
      seam.at("opening_angle_deg").fail("must be within 10..170 deg");
  }
  try {
    s.seam = SeamCurve(seam.at("T_B_P").as_transform(), parse_pieces(seam));
  } catch (const std::invalid_argument& e) {
    seam.at("pieces").fail(e.what());
  }

  if (auto m = root.find("motion")) {
    s.motion.speed_mm_s = non_negative(*m, "speed_mm_s", s.motion.speed_mm_s);
    if (s.motion.speed_mm_s > 2000.0) m->at("speed_mm_s").fail("above 2000 mm/s");
    s.motion.accel_mm_s2 = positive(*m, "accel_mm_s2", s.motion.accel_mm_s2);
    s.motion.lead_mm = non_negative(*m, "lead_mm", s.motion.lead_mm);
    s.motion.lateral_amplitude_mm = non_negative(*m, "lateral_amplitude_mm", 0.0);
    s.motion.lateral_frequency_hz = positive(*m, "lateral_frequency_hz", 1.0);
    s.motion.duration_s = non_negative(*m, "duration_s", 0.0);
    if (s.motion.speed_mm_s == 0.0 && s.motion.duration_s == 0.0) {
      m->at("duration_s").fail("a motion with speed 0 needs a duration_s");
    }
  }
  if (auto r = root.find("robot")) {
    s.dynamics.natural_hz = positive(*r, "natural_hz", s.dynamics.natural_hz);
    s.dynamics.damping = positive(*r, "damping", s.dynamics.damping);
    s.dynamics.encoder_noise_rad =
        non_negative(*r, "encoder_noise_rad", s.dynamics.encoder_noise_rad);
    s.dynamics.integration_step_ns =
        us_key(*r, "integration_step_us", s.dynamics.integration_step_ns);
    if (s.dynamics.integration_step_ns <= 0 ||
        kRobotCycleNs % s.dynamics.integration_step_ns != 0) {
      r->at("integration_step_us").fail("must divide the 4 ms cycle");
    }
  }
  if (auto t = root.find("timing")) {
    TimingModel& tm = s.timing;
    tm.send_latency_ns = us_key(*t, "send_latency_us", tm.send_latency_ns);
    tm.wire_delay_ns = us_key(*t, "wire_delay_us", tm.wire_delay_ns);
    tm.wire_jitter_ns = us_key(*t, "wire_jitter_us", tm.wire_jitter_ns);
    tm.camera_start_latency_ns = us_key(*t, "camera_start_latency_us", tm.camera_start_latency_ns);
    tm.sensor_jitter_ns = us_key(*t, "sensor_jitter_us", tm.sensor_jitter_ns);
    tm.processing_ns = us_key(*t, "processing_us", tm.processing_ns);
    tm.robot_clock_offset_ns = t->get_int("robot_clock_offset_ns", tm.robot_clock_offset_ns);
    tm.sensor_clock_offset_ns = t->get_int("sensor_clock_offset_ns", tm.sensor_clock_offset_ns);
    tm.trigger_loss = non_negative(*t, "trigger_loss", 0.0);
    tm.result_loss = non_negative(*t, "result_loss", 0.0);
    if (tm.trigger_loss >= 1.0) t->at("trigger_loss").fail("must be below 1");
    if (tm.result_loss >= 1.0) t->at("result_loss").fail("must be below 1");
  }
  s.trigger_every_cycles = static_cast<int>(root.get_int("trigger_every_cycles", 1));
  if (s.trigger_every_cycles < 1 || s.trigger_every_cycles > 250)
    root.at("trigger_every_cycles").fail("must be 1..250");
  s.measurement_noise_mm = non_negative(root, "measurement_noise_mm", s.measurement_noise_mm);
  s.seed = static_cast<std::uint64_t>(root.get_int("seed", 1));
  return s;
}

SimScenario load_sim_scenario(const std::filesystem::path& file) {
  return parse_sim_scenario(ConfigNode::load_file(file), file.parent_path());
}

Eigen::Vector2d seam_point_W(const SimScenario& sc) {
  switch (sc.joint) {
    case JointType::kVGroove:
      return {0.0, sc.depth_mm};  // the root: depth below the surface, middle of the root gap
    case JointType::kButt:        // midpoint of the top edges (no mismatch in the simulator)
    case JointType::kLap:         // the inner corner, on the lower plate's top
    case JointType::kFillet:      // the face lines' intersection
      break;
  }
  return {0.0, 0.0};
}

SeamCurve seam_point_curve(const SimScenario& sc, const SeamCurve& path) {
  const Eigen::Vector2d p = seam_point_W(sc);
  Transform T_B_P = path.T_B_P();
  T_B_P.translation() += p.y() * T_B_P.linear().col(2);  // y_W = 0 for every joint (above)
  return SeamCurve(T_B_P, path.pieces());
}

SeamCurve true_seam(const SimScenario& sc) {
  return seam_point_curve(sc, sc.seam);
}

// ------------------------------------------------------------ TeachMotion ---

TeachMotion::TeachMotion(const SimScenario& sc) {
  const SeamCurve c = true_seam(sc);
  std::vector<Eigen::Vector3d> pts;
  for (double s = 0.0; s <= c.length_mm() + 1e-9; s += kCurveSampleMm) pts.push_back(c.point_B(s));
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : pts) centroid += p;
  centroid /= static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) cov += (p - centroid) * (p - centroid).transpose();
  const Eigen::Vector3d z_S = c.T_B_P().linear().col(2);
  Eigen::Vector3d d;
  if (c.length_mm() < 1e-6 || pts.size() < 3) {
    d = c.tangent_B(0.0);
  } else {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    d = es.eigenvectors().col(2);
  }
  d = (d - d.dot(z_S) * z_S).normalized();
  if (d.dot(c.tangent_B(0.0)) < 0.0) d = -d;
  dir_ = d;
  double lo = 0.0, hi = 0.0;
  for (const auto& p : pts) {
    lo = std::min(lo, (p - centroid).dot(d));
    hi = std::max(hi, (p - centroid).dot(d));
  }
  const MotionSpec& m = sc.motion;
  if (m.speed_mm_s > 0.0) {
    L1_ = centroid + (lo - m.lead_mm) * d;
    L2_ = centroid + (hi + m.lead_mm) * d;
  } else {
    L1_ = L2_ = centroid;
  }
  R_B_S_.col(0) = d;
  R_B_S_.col(2) = z_S;
  R_B_S_.col(1) = z_S.cross(d);
  distance_ = (L2_ - L1_).norm();
  v_ = m.speed_mm_s;
  a_ = m.accel_mm_s2;
  if (v_ > 0.0) {
    if (distance_ < v_ * v_ / a_) v_ = std::sqrt(distance_ * a_);  // triangular profile
    t_acc_ = v_ / a_;
    t_total_ = 2.0 * t_acc_ + (distance_ - v_ * t_acc_) / v_;
  }
  amp_ = m.lateral_amplitude_mm;
  freq_ = m.lateral_frequency_hz;
  duration_ns_ = static_cast<Nanos>(std::max(t_total_, m.duration_s) * 1e9);
}

Transform TeachMotion::T_B_S(Nanos tau_ns) const {
  const double t = ns_to_s(tau_ns);
  double s = 0.0;
  if (v_ > 0.0) {
    if (t <= 0.0) {
      s = 0.0;
    } else if (t < t_acc_) {
      s = 0.5 * a_ * t * t;
    } else if (t < t_total_ - t_acc_) {
      s = 0.5 * a_ * t_acc_ * t_acc_ + v_ * (t - t_acc_);
    } else if (t < t_total_) {
      const double tr = t_total_ - t;
      s = distance_ - 0.5 * a_ * tr * tr;
    } else {
      s = distance_;
    }
  }
  const double lateral = amp_ * std::sin(2.0 * kPi * freq_ * std::max(0.0, t));
  Transform T = Transform::Identity();
  T.linear() = R_B_S_;
  T.translation() = L1_ + s * dir_ + lateral * R_B_S_.col(1);
  return T;
}

// --------------------------------------------------------------- RobotSim ---

RobotSim::RobotSim(const Kinematics& kinematics, const RobotDynamics& dynamics,
                   const Transform& T_N_S)
    : kinematics_(kinematics), dyn_(dynamics), T_N_S_(T_N_S) {}

void RobotSim::run(const std::function<Transform(Nanos)>& T_B_S_command, Nanos duration_ns,
                   const JointVector& q_seed, std::uint64_t seed) {
  const Nanos dt_ns = dyn_.integration_step_ns;
  end_ns_ = duration_ns + kSettleNs;
  const std::size_t cycles = static_cast<std::size_t>(end_ns_ / kRobotCycleNs) + 2;
  const Transform T_S_N = T_N_S_.inverse();
  setpoints_.clear();
  setpoints_.reserve(cycles);
  JointVector seed_q = q_seed;
  for (std::size_t k = 0; k < cycles; ++k) {
    const Nanos tau = static_cast<Nanos>(k) * kRobotCycleNs;
    const auto q =
        kinematics_.inverse_nearest(T_B_S_command(std::min(tau, duration_ns)) * T_S_N, seed_q);
    if (!q)
      throw std::runtime_error("setpoint at " + std::to_string(ns_to_ms(tau)) +
                               " ms is out of reach");
    setpoints_.push_back(*q);
    seed_q = *q;
  }
  const double w = 2.0 * kPi * dyn_.natural_hz, z = dyn_.damping;
  const double T = static_cast<double>(kRobotCycleNs);
  // Reference: during cycle k the controller moves from setpoint k-1 to k.
  auto reference = [&](double tau, JointVector* r, JointVector* rd) {
    const std::size_t k = std::min(static_cast<std::size_t>(tau / T), cycles - 1);
    const JointVector& a = setpoints_[k == 0 ? 0 : k - 1];
    const JointVector& b = setpoints_[k];
    const double f = (tau - static_cast<double>(k) * T) / T;
    *r = a + f * (b - a);
    *rd = (b - a) / (T * 1e-9);
  };
  auto accel = [&](double tau, const JointVector& q, const JointVector& v) {
    JointVector r, rd;
    reference(tau, &r, &rd);
    return JointVector(w * w * (r - q) + 2.0 * z * w * (rd - v));
  };
  const std::size_t steps = static_cast<std::size_t>(end_ns_ / dt_ns) + 1;
  q_.assign(steps, JointVector::Zero());
  qd_.assign(steps, JointVector::Zero());
  JointVector q = setpoints_[0], v = JointVector::Zero();
  const double h = static_cast<double>(dt_ns) * 1e-9;  // s
  for (std::size_t i = 0; i < steps; ++i) {
    q_[i] = q;
    qd_[i] = v;
    const double tau = static_cast<double>(i) * static_cast<double>(dt_ns);
    const double hn = static_cast<double>(dt_ns);
    // RK4 on (q, v).
    const JointVector k1q = v, k1v = accel(tau, q, v);
    const JointVector k2q = v + 0.5 * h * k1v,
                      k2v = accel(tau + 0.5 * hn, q + 0.5 * h * k1q, v + 0.5 * h * k1v);
    const JointVector k3q = v + 0.5 * h * k2v,
                      k3v = accel(tau + 0.5 * hn, q + 0.5 * h * k2q, v + 0.5 * h * k2v);
    const JointVector k4q = v + h * k3v, k4v = accel(tau + hn, q + h * k3q, v + h * k3v);
    q += h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
    v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
  }
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  measured_.clear();
  for (Nanos tau = 0; tau <= end_ns_; tau += kRobotCycleNs) {
    JointSample s;
    s.t_ns = tau;
    s.q = q_true(static_cast<double>(tau));
    for (int j = 0; j < kJointCount; ++j) s.q[j] += dyn_.encoder_noise_rad * noise(rng);
    measured_.push_back(s);
  }
}

JointVector RobotSim::q_true(double tau_ns) const {
  const double dt = static_cast<double>(dyn_.integration_step_ns);
  const double x = std::clamp(tau_ns, 0.0, static_cast<double>(q_.size() - 1) * dt) / dt;
  std::size_t i = static_cast<std::size_t>(x);
  if (i + 1 >= q_.size()) return q_.back();
  const double u = x - static_cast<double>(i);
  const double hs = dt * 1e-9;
  // Cubic Hermite with the integrated velocities.
  const double h00 = 2 * u * u * u - 3 * u * u + 1, h10 = u * u * u - 2 * u * u + u;
  const double h01 = -2 * u * u * u + 3 * u * u, h11 = u * u * u - u * u;
  return h00 * q_[i] + h10 * hs * qd_[i] + h01 * q_[i + 1] + h11 * hs * qd_[i + 1];
}

Transform RobotSim::T_B_S_true(double tau_ns) const {
  return kinematics_.forward(q_true(tau_ns)) * T_N_S_;
}

// ----------------------------------------------------------- ideal camera ---

std::optional<SeamHit> find_seam_hit(const SensorModel& sensor, const SeamCurve& seam,
                                     const std::function<Transform(double)>& T_B_S_at,
                                     double s_hint) {
  const Roi& roi = sensor.roi;
  double offset = 0.5 * static_cast<double>(sensor.readout.readout_ns(roi));
  double s = s_hint;
  SeamHit hit;
  for (int it = 0; it < kHitIterations; ++it) {
    const Transform T_S_B = T_B_S_at(offset).inverse();
    for (int n = 0; n < kNewtonIterations; ++n) {
      const Eigen::Vector3d p_S = T_S_B * seam.point_B(s);
      const double dx = (T_S_B.linear() * seam.tangent_B(s)).x();
      if (std::abs(dx) < 1e-9) return std::nullopt;  // seam parallel to the laser plane
      const double step = p_S.x() / dx;
      s -= step;
      if (std::abs(step) < kNewtonTolMm) break;
    }
    hit.p_S = T_S_B * seam.point_B(s);
    const auto uv = sensor.project_S(hit.p_S);
    if (!uv) return std::nullopt;
    const double u = uv->x(), v = uv->y();
    if (u < roi.x - 0.5 || u > roi.x + roi.width - 0.5 || v < roi.y - 0.5 ||
        v > roi.y + roi.height - 0.5) {
      return std::nullopt;
    }
    hit.column = u;
    const double next = sensor.readout.column_offset_ns(u - roi.x, roi);
    const bool done = std::abs(next - offset) < kHitConvergedNs;
    offset = next;
    if (done) break;
  }
  hit.s_mm = s;
  hit.offset_ns = offset;
  return hit;
}

IdealCamera::IdealCamera(const SensorModel& sensor, const SeamCurve& seam, double noise_mm,
                         std::uint64_t seed)
    : sensor_(sensor), seam_(seam), noise_mm_(noise_mm), rng_(seed) {}

CameraFrame IdealCamera::capture(const std::function<Transform(double)>& T_B_S_at,
                                 std::uint64_t /*frame*/) {
  CameraFrame f;
  f.measurement.status = SeamStatus::kNoSeam;
  const auto hit = find_seam_hit(sensor_, seam_, T_B_S_at, s_hint_);
  if (!hit) return f;
  s_hint_ = hit->s_mm;
  std::normal_distribution<double> n(0.0, noise_mm_);
  f.measurement.status = SeamStatus::kOk;
  f.measurement.p_S = hit->p_S + Eigen::Vector3d(0.0, n(rng_), n(rng_));
  f.measurement.p_S.x() = 0.0;  // on the laser plane
  f.measurement.alpha_rad = 0.0;
  f.measurement.quality = 1.0;
  f.measurement.column = hit->column;
  f.seam_offset_ns = hit->offset_ns;
  f.s_true_mm = hit->s_mm;
  f.p_true_B = seam_.point_B(hit->s_mm);
  return f;
}

}  // namespace seamtrack::robot
