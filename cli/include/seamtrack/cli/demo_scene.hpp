// What `seamtrack demo` renders for a robot simulator scenario: the joint's
// cross-section from the scenario's own keys, swept along its seam path (the
// plate surface), so that the renderers (in process, and the daemon's
// scenario file) and the ground truth (robot::true_seam: a V's root at
// depth_mm) read the same numbers. Header-only: it joins the robot side and
// the renderer, which do not depend on each other; the demo and the tests
// that check its truth against the renderer share it.
#pragma once

#include <numbers>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/core/transform.hpp"
#include "seamtrack/robot/sim.hpp"
#include "seamtrack/sim/render.hpp"

namespace seamtrack::cli {

inline sim::Workpiece demo_workpiece(const robot::SimScenario& sc) {
  sim::Workpiece w;
  w.joint = sc.joint;
  w.gap_mm = sc.gap_mm;
  w.plate_thickness_mm = sc.plate_thickness_mm;
  if (sc.joint == JointType::kVGroove) {
    w.depth_mm = sc.depth_mm;
    w.opening_angle_rad = sc.opening_angle_deg * std::numbers::pi / 180.0;
  }
  return w;
}

// The scene: demo_workpiece along the scenario's seam path, seen from T_B_S
// through `roi` (no artefacts).
inline sim::Scenario demo_scene(const robot::SimScenario& sc, const Transform& T_B_S,
                                const Roi& roi) {
  sim::Scenario vs;
  vs.name = sc.name;
  vs.workpiece = demo_workpiece(sc);
  vs.placement.path = sim::SeamPath(sc.seam.T_B_P(), sc.seam.pieces());
  vs.T_B_S = T_B_S;
  vs.options.roi = roi;
  return vs;
}

}  // namespace seamtrack::cli
