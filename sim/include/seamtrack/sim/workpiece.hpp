// Workpieces for the synthetic stripe renderer: the cross-section of a joint
// (butt, lap, fillet, V-groove) in a workpiece frame W, how W is placed, and
// the seam a perfect sensor would report for it (docs/conventions.md, "The seam point and its
// angle").
//
// Frame W: x_W runs along the seam, z_W points INTO the material (away from
// a sensor looking at the joint square on), y_W = z_W x x_W across the seam.
// The joint is a prism: its cross-section in W's y-z plane is extruded along
// x_W (straight seam) or swept along a SeamPath (curved seam). With
// T_S_W = identity a flat butt joint has its seam point at p_S = 0, alpha = 0.
//
// Cross-sections per joint type (y, z in W, mm):
//   butt      -y plate top at z = -mismatch/2 for y < -gap/2, +y plate top at
//             z = +mismatch/2 for y > +gap/2; vertical edge faces; seam point
//             (0, 0) = midpoint of the two top edges.
//   lap       lower plate top at z = 0 everywhere; upper plate (thickness
//             step_mm) on the -y side, top at z = -step_mm, edge face at y = 0;
//             seam point (0, 0) = inner corner; mismatch = step_mm. (Rotate W
//             by pi about z_W for an upper plate on +y.)
//   fillet    base face from (0, 0) along +y; the upright's front face leaves
//             (0, 0) at opening_angle from the base face, towards -z (the
//             sensor side): direction (cos a, -sin a); seam point (0, 0) =
//             the intersection of the face lines; seam normal = bisector of
//             the face normals (for a = 90 deg: (y, z) = (0.707, -0.707), so
//             alpha = 45 deg at T_S_W = identity). T joint: the base plate
//             continues behind the upright; corner joint: it ends there.
//   v_groove  top surface z = 0 for |y| >= width/2, walls down to the root
//             (+-root_gap/2, depth_mm), root faces down to plate_thickness;
//             width = root_gap + 2 depth tan(opening/2); seam point (0, depth).
//
// Units: mm and rad (YAML keys in degrees end in _deg). Plain values; thread
// safe to read from several threads; no allocation except cross_section().
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/seam_path.hpp"
#include "seamtrack/core/transform.hpp"

namespace seamtrack::sim {

// Optical surface of the plates (brightness of the stripe, not its position).
struct SurfaceOptics {
  double diffuse = 1.0;     // Lambertian factor on cos(incidence)
  double specular = 0.0;    // Phong factor (0 = matte)
  double shininess = 20.0;  // Phong exponent
  // A shiny face (a sheared or machined edge that sends the laser light
  // towards the camera): brightness `diffuse` whatever the incidence, as
  // bright as a face square to the laser, instead of diffuse * cos(incidence).
  bool shiny = false;
};

struct Workpiece {
  JointType joint = JointType::kButt;
  // butt: gap between the edges and mismatch (see docs/conventions.md: positive when
  // the +y plate lies farther from the sensor). v_groove: root gap in gap_mm.
  double gap_mm = 0.0;
  double mismatch_mm = 0.0;
  double plate_thickness_mm = 3.0;                // butt, lap (lower plate), fillet base, v_groove
  double step_mm = 2.0;                           // lap: thickness of the upper plate (the step)
  double opening_angle_rad = 1.5707963267948966;  // fillet: between faces; v_groove: full V angle
  double depth_mm = 2.5;                          // v_groove: depth of the V below the top surface
  double upright_thickness_mm = 3.0;              // fillet: thickness of the upright plate
  double upright_height_mm = 15.0;                // fillet: length of the upright's front face
  bool corner_joint = false;                      // fillet: corner joint instead of T joint
  double half_width_mm = 30.0;                    // plates end this far from the seam in y_W
  // A backing surface seen through a gap (butt gap, v_groove root gap) at
  // z_W = plate_thickness_mm + backing_depth_mm; none when not set.
  std::optional<double> backing_depth_mm;
  SurfaceOptics optics;
  // The optics of the joint's walls (none: `optics`): every face not
  // parallel to the plates' surface (is_wall_face): a butt joint's edge
  // faces (its gap walls, a pure step's face), the lap's upper edge face,
  // the fillet's upright, the V-groove's faces and root faces.
  std::optional<SurfaceOptics> wall_optics;
};

// Whether a face with outward normal n_yz (unit, in W) is a wall: not
// parallel to the plates' surface (normal not +-z_W).
bool is_wall_face(const Eigen::Vector2d& n_yz);

// One face chain of a cross-section: points (y_W, z_W) in mm, in order, with
// the material on the RIGHT when walking along the chain in the (y, z) plane
// drawn with y to the right and z down (so a top surface runs towards +y and
// its outward normal is -z_W).
struct FaceChain {
  std::vector<Eigen::Vector2d> points_yz;
};

struct CrossSection {
  std::vector<FaceChain> chains;
};

// The seam of a workpiece as its definition says (docs/conventions.md, "The seam point and its
// angle"), in W.
struct SeamFeature2 {
  Eigen::Vector2d point_yz = Eigen::Vector2d::Zero();  // seam point (y_W, z_W), mm
  Eigen::Vector2d normal_yz{0.0, -1.0};                // unit seam normal n (out of the material)
  // The two section lines the seam is defined by (fillet, v_groove: the
  // faces; butt: the two top faces; lap: lower plate top and upper edge face).
  double gap_mm = 0.0;
  double mismatch_mm = 0.0;  // step along the seam normal (butt, lap)
  double width_mm = 0.0;     // v_groove: width at the top surface
  // The two edge points whose z_S difference is the literal mismatch in S
  // (butt: top edges of the -y and +y plates; lap: lower corner and upper
  // edge; v_groove: the two root corners); equal to point_yz for fillet.
  Eigen::Vector2d edge_minus_yz = Eigen::Vector2d::Zero();
  Eigen::Vector2d edge_plus_yz = Eigen::Vector2d::Zero();
  // Outward unit normals (y, z in W) of the faces that define the seam
  // normal: both the plates' normal (butt, lap) or the two faces (fillet,
  // v_groove), whose normals projected into the laser plane are bisected.
  Eigen::Vector2d face_normal_a_yz{0.0, -1.0};
  Eigen::Vector2d face_normal_b_yz{0.0, -1.0};
};

// Throws ConfigError(source, "workpiece.<key>", reason) for a bad parameter
// (negative gap, opening angle outside (0, pi), ...).
void validate_workpiece(const Workpiece& w, const std::string& source = "workpiece");

CrossSection cross_section(const Workpiece& w);
SeamFeature2 seam_feature_W(const Workpiece& w);

// Places W so that its seam point lands on p_S with seam normal at alpha
// (rotation about x_S, docs/conventions.md, "The seam point and its angle") and the seam direction
// x_W turned by yaw_rad about the seam normal away from x_S: the T_S_W the scenario keys
// `placement: {p_S_mm, alpha_deg, yaw_deg}` produce.
Transform place_seam_T_S_W(const Workpiece& w, const Eigen::Vector3d& p_S_mm, double alpha_rad,
                           double yaw_rad = 0.0);

// ------------------------------------------------------------ seam paths ---
// A planar seam path in B for moving (end-to-end) use: the line/arc path of
// core/seam_path.hpp (the robot simulator steers along the same one). The
// workpiece frame at arc length s is T_B_W(s); the cross-section is swept
// along it.
class SeamPath : public PlanarSeamPath {
 public:
  using PlanarSeamPath::PlanarSeamPath;
  static SeamPath straight(const Transform& T_B_P, double length_mm);
  static SeamPath arc(const Transform& T_B_P, double radius_mm, double angle_rad);
  // Two arcs of the given radius, each turning by angle_rad, first left then right.
  static SeamPath s_curve(const Transform& T_B_P, double radius_mm, double angle_rad);

  // Any s: beyond the ends the path continues straight.
  Transform T_B_W(double s_mm) const { return frame_B(s_mm); }
};

// Where the workpiece is: a straight seam along x_W of T_B_W, or (when path
// is set) swept along the path. For a static sensor use B = S (T_B_S = I).
struct WorkpiecePlacement {
  Transform T_B_W = Transform::Identity();
  std::optional<SeamPath> path;
};

}  // namespace seamtrack::sim
