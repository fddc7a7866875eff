// Scenario validation, scenario files (YAML via core's ConfigNode), the
// scenario's JSON echo, and writing a rendered image with its truth.
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <stdexcept>

#include "seamtrack/sim/render.hpp"

namespace seamtrack::sim {

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string num(double v) {
  std::ostringstream os;
  os.precision(9);
  os << v;
  return os.str();
}

struct Checker {
  const std::string& source;
  [[noreturn]] void fail(const std::string& key, const std::string& reason) const {
    throw ConfigError(source, key, reason);
  }
  void range(const std::string& key, double v, double lo, double hi,
             const std::string& unit = "") const {
    if (!std::isfinite(v) || v < lo || v > hi) {
      fail(key, "must be within " + num(lo) + ".." + num(hi) + unit + ", got " + num(v));
    }
  }
  void positive(const std::string& key, double v, double hi) const {
    if (!std::isfinite(v) || !(v > 0.0) || v > hi)
      fail(key, "must be positive (at most " + num(hi) + "), got " + num(v));
  }
};

}  // namespace

void apply_preset(Artefacts& a, ArtefactPreset preset) {
  if (preset == ArtefactPreset::kClean) return;
  a.read_noise.enabled = true;
  a.read_noise.sigma_fs = 0.008;
  a.shot_noise.enabled = true;
  a.shot_noise.full_well_e = 6000.0;
  a.speckle.enabled = true;
  a.speckle.contrast = 0.25;
  a.speckle.grain_px = 2.0;
  a.background.enabled = true;
  a.background.level_fs = 0.035;
  a.background.gradient_u_fs = 0.02;
  a.background.gradient_v_fs = 0.015;
  if (preset == ArtefactPreset::kHard) {
    a.speckle.contrast = 0.35;
    a.background.glow_fs = 0.08;
    a.background.glow_count = 2;
    a.saturation.enabled = true;
    a.saturation.overexposure = 1.8;
    a.ghost.enabled = true;
    a.spatter.enabled = true;
    a.dropouts.enabled = true;
    a.dropouts.random_count = 2;
  }
}

std::optional<ArtefactPreset> artefact_preset_from_string(std::string_view name) {
  if (name == "clean") return ArtefactPreset::kClean;
  if (name == "noisy") return ArtefactPreset::kNoisy;
  if (name == "hard") return ArtefactPreset::kHard;
  return std::nullopt;
}

void validate_scenario(const SensorModel& sensor, const Scenario& sc, const std::string& source) {
  const Checker ck{source};
  validate_workpiece(sc.workpiece, source);
  const RenderOptions& o = sc.options;
  if (o.bit_depth != 8 && o.bit_depth != 10 && o.bit_depth != 12) {
    ck.fail("image.bit_depth", "must be 8, 10 or 12, got " + std::to_string(o.bit_depth));
  }
  const Roi roi = o.roi ? *o.roi : sensor.roi;
  if (!roi.inside(sensor.image)) {
    ck.fail("image.roi", "x=" + std::to_string(roi.x) + " y=" + std::to_string(roi.y) + " width=" +
                             std::to_string(roi.width) + " height=" + std::to_string(roi.height) +
                             " does not fit in the " + std::to_string(sensor.image.width) + " x " +
                             std::to_string(sensor.image.height) + " image");
  }
  const StripeOptions& s = o.stripe;
  ck.range("stripe.sigma_px", s.sigma_px, 0.3, 20.0, " px");
  ck.range("stripe.laser_sigma_mm", s.laser_sigma_mm, 0.0, 2.0, " mm");
  ck.range("stripe.blur_px", s.blur_px, 0.0, 10.0, " px");
  ck.range("stripe.peak_fs", s.peak_fs, 0.0, 20.0);
  if (!s.laser_origin_S_mm.allFinite()) ck.fail("stripe.laser_origin_S_mm", "must be finite");
  const LaserPlane& lp = sensor.laser_plane_S;
  const Eigen::Vector3d lo =
      s.laser_origin_S_mm - (lp.n_S.dot(s.laser_origin_S_mm) - lp.d_mm) * lp.n_S;
  if (!(lo.z() < -1.0)) {
    ck.fail("stripe.laser_origin_S_mm",
            "the laser source must lie on the sensor side (z_S < -1 mm), got z_S = " + num(lo.z()));
  }
  const Artefacts& a = o.artefacts;
  ck.range("artefacts.read_noise.sigma_fs", a.read_noise.sigma_fs, 0.0, 1.0);
  ck.positive("artefacts.shot_noise.full_well_e", a.shot_noise.full_well_e, 1e9);
  ck.range("artefacts.speckle.contrast", a.speckle.contrast, 0.0, 2.0);
  ck.range("artefacts.speckle.grain_px", a.speckle.grain_px, 0.5, 100.0, " px");
  ck.range("artefacts.background.level_fs", a.background.level_fs, -1.0, 1.0);
  ck.range("artefacts.background.gradient_u_fs", a.background.gradient_u_fs, -1.0, 1.0);
  ck.range("artefacts.background.gradient_v_fs", a.background.gradient_v_fs, -1.0, 1.0);
  ck.range("artefacts.background.glow_fs", a.background.glow_fs, 0.0, 2.0);
  ck.range("artefacts.background.glow_count", a.background.glow_count, 0, 64);
  ck.range("artefacts.background.glow_radius_px", a.background.glow_radius_px, 1.0, 10000.0, " px");
  ck.range("artefacts.saturation.overexposure", a.saturation.overexposure, 0.0, 100.0);
  ck.range("artefacts.saturation.bloom_fraction", a.saturation.bloom_fraction, 0.0, 1.0);
  ck.range("artefacts.saturation.bloom_length_px", a.saturation.bloom_length_px, 0.1, 50.0, " px");
  ck.range("artefacts.ghost.ratio", a.ghost.ratio, 0.0, 2.0);
  ck.range("artefacts.ghost.offset_px", a.ghost.offset_px, -1000.0, 1000.0, " px");
  ck.range("artefacts.ghost.half_span_px", a.ghost.half_span_px, 0.0, 10000.0, " px");
  ck.range("artefacts.ghost.sigma_scale", a.ghost.sigma_scale, 0.1, 20.0);
  ck.range("artefacts.spatter.blob_count", a.spatter.blob_count, 0, 1000);
  ck.range("artefacts.spatter.streak_count", a.spatter.streak_count, 0, 1000);
  ck.range("artefacts.spatter.peak_fs", a.spatter.peak_fs, 0.0, 20.0);
  ck.range("artefacts.spatter.blob_radius_px", a.spatter.blob_radius_px, 0.2, 50.0, " px");
  ck.range("artefacts.spatter.streak_length_px", a.spatter.streak_length_px, 0.0, 2000.0, " px");
  ck.range("artefacts.spatter.streak_sigma_px", a.spatter.streak_sigma_px, 0.2, 20.0, " px");
  ck.range("artefacts.dropouts.random_count", a.dropouts.random_count, 0, 1000);
  ck.range("artefacts.dropouts.length_px", a.dropouts.length_px, 0.0, 10000.0, " px");
  ck.range("artefacts.dropouts.factor", a.dropouts.factor, 0.0, 1.0);
  ck.range("artefacts.dropouts.seam_length_px", a.dropouts.seam_length_px, 0.0, 10000.0, " px");
  for (std::size_t i = 0; i < a.dropouts.spans.size(); ++i) {
    const DropoutSpan& d = a.dropouts.spans[i];
    const std::string key = "artefacts.dropouts.spans[" + std::to_string(i) + "]";
    if (d.last_column < d.first_column) ck.fail(key, "last_column must not be before first_column");
    ck.range(key + ".factor", d.factor, 0.0, 1.0);
  }
  if (!is_valid_rigid(sc.T_B_S, 1e-6)) ck.fail("T_B_S", "not a rigid transform");
  if (!is_valid_rigid(sc.placement.T_B_W, 1e-6))
    ck.fail("placement", "T_B_W is not a rigid transform");

  if (!sc.placement.path) {
    const Transform T_S_W = sc.T_B_S.inverse() * sc.placement.T_B_W;
    const Eigen::Vector3d X_S = T_S_W.linear().col(0);
    if (std::abs(lp.n_S.dot(X_S)) < 0.05) {
      ck.fail("placement",
              "the seam runs (nearly) inside the laser plane: the plane must cross it");
    }
    if (sc.check_field_of_view) {
      const SeamFeature2 f = seam_feature_W(sc.workpiece);
      const Eigen::Vector3d P = T_S_W * Eigen::Vector3d(0.0, f.point_yz.x(), f.point_yz.y());
      const Eigen::Vector3d p_S = P + ((lp.d_mm - lp.n_S.dot(P)) / lp.n_S.dot(X_S)) * X_S;
      const auto uv = sensor.project_S(p_S);
      std::ostringstream os;
      os.precision(6);
      os << "the seam point p_S = (" << p_S.x() << ", " << p_S.y() << ", " << p_S.z() << ") mm ";
      if (!uv) {
        ck.fail("placement", os.str() + "is behind the camera");
      }
      if (uv->x() < roi.x - 0.5 || uv->x() > roi.x + roi.width - 0.5 || uv->y() < roi.y - 0.5 ||
          uv->y() > roi.y + roi.height - 0.5) {
        os << "projects to pixel (" << uv->x() << ", " << uv->y() << "), outside the ROI (x "
           << roi.x << ".." << roi.x + roi.width - 1 << ", y " << roi.y << ".."
           << roi.y + roi.height - 1 << "): the workpiece is outside the field of view";
        ck.fail("placement", os.str());
      }
    }
  }
}

// ------------------------------------------------------------ YAML -> ---

namespace {

Workpiece parse_workpiece(const ConfigNode& n) {
  Workpiece w;
  const ConfigNode j = n.at("joint");
  const std::string name = j.as_string();
  const auto jt = joint_type_from_string(name);
  if (!jt) j.fail("unknown joint type '" + name + "' (butt, lap, fillet, v_groove)");
  w.joint = *jt;
  if (w.joint == JointType::kFillet) w.opening_angle_rad = 90.0 * kDeg;
  if (w.joint == JointType::kVGroove) w.opening_angle_rad = 60.0 * kDeg;
  w.gap_mm = n.get_double("gap_mm", w.gap_mm);
  w.mismatch_mm = n.get_double("mismatch_mm", w.mismatch_mm);
  w.plate_thickness_mm = n.get_double("plate_thickness_mm", w.plate_thickness_mm);
  w.step_mm = n.get_double("step_mm", w.step_mm);
  if (n.has("opening_angle_deg")) w.opening_angle_rad = n.get_double("opening_angle_deg") * kDeg;
  w.depth_mm = n.get_double("depth_mm", w.depth_mm);
  w.upright_thickness_mm = n.get_double("upright_thickness_mm", w.upright_thickness_mm);
  w.upright_height_mm = n.get_double("upright_height_mm", w.upright_height_mm);
  w.corner_joint = n.get_bool("corner_joint", w.corner_joint);
  w.half_width_mm = n.get_double("half_width_mm", w.half_width_mm);
  if (n.has("backing_depth_mm")) w.backing_depth_mm = n.get_double("backing_depth_mm");
  w.optics.diffuse = n.get_double("diffuse", w.optics.diffuse);
  w.optics.specular = n.get_double("specular", w.optics.specular);
  w.optics.shininess = n.get_double("shininess", w.optics.shininess);
  w.optics.shiny = n.get_bool("shiny", w.optics.shiny);
  if (auto wall = n.find("wall")) {
    SurfaceOptics o = w.optics;  // what the wall does not say is the plates'
    o.diffuse = wall->get_double("diffuse", o.diffuse);
    o.specular = wall->get_double("specular", o.specular);
    o.shininess = wall->get_double("shininess", o.shininess);
    o.shiny = wall->get_bool("shiny", o.shiny);
    w.wall_optics = o;
  }
  // Key-named errors for the values (the validator names "workpiece.<key>").
  validate_workpiece(w, n.source());
  return w;
}

std::uint64_t read_seed(const ConfigNode& n, std::uint64_t fallback) {
  if (!n.has("seed")) return fallback;
  const ConfigNode s = n.at("seed");
  const std::int64_t v = s.as_int();
  if (v < 0) s.fail("must be >= 0, got " + std::to_string(v));
  return static_cast<std::uint64_t>(v);
}

bool section_enabled(const std::optional<ConfigNode>& n) {
  return n && n->get_bool("enabled", true);
}

void parse_artefacts(const ConfigNode& n, Artefacts& a) {
  if (auto s = n.find("read_noise")) {
    a.read_noise.enabled = section_enabled(s);
    a.read_noise.seed = read_seed(*s, a.read_noise.seed);
    a.read_noise.sigma_fs = s->get_double("sigma_fs", a.read_noise.sigma_fs);
  }
  if (auto s = n.find("shot_noise")) {
    a.shot_noise.enabled = section_enabled(s);
    a.shot_noise.seed = read_seed(*s, a.shot_noise.seed);
    a.shot_noise.full_well_e = s->get_double("full_well_e", a.shot_noise.full_well_e);
  }
  if (auto s = n.find("speckle")) {
    a.speckle.enabled = section_enabled(s);
    a.speckle.seed = read_seed(*s, a.speckle.seed);
    a.speckle.contrast = s->get_double("contrast", a.speckle.contrast);
    a.speckle.grain_px = s->get_double("grain_px", a.speckle.grain_px);
  }
  if (auto s = n.find("background")) {
    auto& b = a.background;
    b.enabled = section_enabled(s);
    b.seed = read_seed(*s, b.seed);
    b.level_fs = s->get_double("level_fs", b.level_fs);
    b.gradient_u_fs = s->get_double("gradient_u_fs", b.gradient_u_fs);
    b.gradient_v_fs = s->get_double("gradient_v_fs", b.gradient_v_fs);
    b.glow_fs = s->get_double("glow_fs", b.glow_fs);
    b.glow_count = static_cast<int>(s->get_int("glow_count", b.glow_count));
    b.glow_radius_px = s->get_double("glow_radius_px", b.glow_radius_px);
  }
  if (auto s = n.find("saturation")) {
    auto& b = a.saturation;
    b.enabled = section_enabled(s);
    b.overexposure = s->get_double("overexposure", b.overexposure);
    b.bloom_fraction = s->get_double("bloom_fraction", b.bloom_fraction);
    b.bloom_length_px = s->get_double("bloom_length_px", b.bloom_length_px);
  }
  if (auto s = n.find("ghost")) {
    auto& g = a.ghost;
    g.enabled = section_enabled(s);
    g.seed = read_seed(*s, g.seed);
    g.ratio = s->get_double("ratio", g.ratio);
    g.offset_px = s->get_double("offset_px", g.offset_px);
    g.half_span_px = s->get_double("half_span_px", g.half_span_px);
    g.sigma_scale = s->get_double("sigma_scale", g.sigma_scale);
  }
  if (auto s = n.find("spatter")) {
    auto& p = a.spatter;
    p.enabled = section_enabled(s);
    p.seed = read_seed(*s, p.seed);
    p.blob_count = static_cast<int>(s->get_int("blob_count", p.blob_count));
    p.streak_count = static_cast<int>(s->get_int("streak_count", p.streak_count));
    p.peak_fs = s->get_double("peak_fs", p.peak_fs);
    p.blob_radius_px = s->get_double("blob_radius_px", p.blob_radius_px);
    p.streak_length_px = s->get_double("streak_length_px", p.streak_length_px);
    p.streak_sigma_px = s->get_double("streak_sigma_px", p.streak_sigma_px);
  }
  if (auto s = n.find("dropouts")) {
    auto& d = a.dropouts;
    d.enabled = section_enabled(s);
    d.seed = read_seed(*s, d.seed);
    d.random_count = static_cast<int>(s->get_int("random_count", d.random_count));
    d.length_px = s->get_double("length_px", d.length_px);
    d.factor = s->get_double("factor", d.factor);
    d.at_seam = s->get_bool("at_seam", d.at_seam);
    d.seam_length_px = s->get_double("seam_length_px", d.seam_length_px);
    if (auto spans = s->find("spans")) {
      for (const ConfigNode& e : spans->elements()) {
        DropoutSpan span;
        span.first_column = static_cast<int>(e.get_int("first_column"));
        span.last_column = static_cast<int>(e.get_int("last_column"));
        span.factor = e.get_double("factor", d.factor);
        d.spans.push_back(span);
      }
    }
  }
}

SeamPath parse_path(const ConfigNode& n) {
  const Transform T_B_P = n.at("T_B_P").as_transform();
  std::vector<PathPiece> pieces;
  for (const ConfigNode& e : n.at("pieces").elements()) {
    PathPiece p;
    p.length_mm = e.get_double("length_mm");
    p.radius_mm = e.get_double("radius_mm", 0.0);
    if (!(p.length_mm > 0.0)) e.at("length_mm").fail("must be positive");
    if (p.radius_mm != 0.0 && std::abs(p.radius_mm) < 1.0)
      e.at("radius_mm").fail("must be 0 or at least 1 mm in magnitude");
    pieces.push_back(p);
  }
  if (pieces.empty()) n.at("pieces").fail("needs at least one piece");
  return SeamPath(T_B_P, std::move(pieces));
}

}  // namespace

// Ranges: physical for the scene (a workpiece within 1 m, angles within a
// turn), and for the artefacts what a camera can show (fractions of full
// scale within 0..10, counts that a frame can hold): a typo is refused
// before it renders for hours.
constexpr double kMaxSceneMm = 10000.0;
// Poses in B may be anywhere the caller's B frame puts them: the demo's sim
// camera moves from a pose placed by CLOCK_MONOTONIC (250 mm/s since boot),
// so only absurd values (a typo's 1e300) are refused.
constexpr double kMaxBaseMm = 1e12;
constexpr double kMaxCount = 10000.0;
constexpr double kMaxPx = 10000.0;
constexpr double kMaxFs = 10.0;

const FileSchema& scenario_schema() {
  using N = Need;
  static const FileSchema schema(
      "render scenario (sim/README.md)",
      {
          string_key("name", N::kOptional, "file stem default and messages"),
          map_key("workpiece", N::kRequired, "the workpiece and its joint"),
          string_key("workpiece.joint", N::kRequired, "butt, lap, fillet or v_groove"),
          number_key("workpiece.gap_mm", N::kOptional, 0, 1000, "mm", "butt gap / V root gap"),
          number_key("workpiece.mismatch_mm", N::kOptional, -1000, 1000, "mm", "butt mismatch"),
          number_key("workpiece.plate_thickness_mm", N::kOptional, 0, 1000, "mm",
                     "plate thickness"),
          number_key("workpiece.step_mm", N::kOptional, 0, 1000, "mm", "lap: upper plate"),
          number_key("workpiece.opening_angle_deg", N::kOptional, 10, 170, "deg",
                     "fillet / v_groove opening"),
          number_key("workpiece.depth_mm", N::kOptional, 0, 1000, "mm", "v_groove depth"),
          number_key("workpiece.upright_thickness_mm", N::kOptional, 0, 1000, "mm", "fillet"),
          number_key("workpiece.upright_height_mm", N::kOptional, 0, 1000, "mm", "fillet"),
          bool_key("workpiece.corner_joint", N::kOptional, "fillet: corner instead of T"),
          number_key("workpiece.half_width_mm", N::kOptional, 0, 1000, "mm", "plate half width"),
          number_key("workpiece.backing_depth_mm", N::kOptional, 0, 1000, "mm",
                     "surface seen through a gap"),
          number_key("workpiece.diffuse", N::kOptional, 0, 100, "", "Lambert factor"),
          number_key("workpiece.specular", N::kOptional, 0, 100, "", "Phong factor"),
          number_key("workpiece.shininess", N::kOptional, 1, 10000, "", "Phong exponent"),
          bool_key("workpiece.shiny", N::kOptional,
                   "every face as bright as diffuse says whatever its incidence"),
          map_key("workpiece.wall", N::kOptional,
                  "optics of the faces not parallel to the plates (gap walls, V faces); "
                  "unset keys are the plates'"),
          number_key("workpiece.wall.diffuse", N::kOptional, 0, 100, "", "Lambert factor"),
          number_key("workpiece.wall.specular", N::kOptional, 0, 100, "", "Phong factor"),
          number_key("workpiece.wall.shininess", N::kOptional, 1, 10000, "", "Phong exponent"),
          bool_key("workpiece.wall.shiny", N::kOptional,
                   "as bright as diffuse says whatever the incidence"),
          map_key("placement", N::kOptional, "seam point and angle in S"),
          numbers_key("placement.p_S_mm", N::kRequired, 3, 3, -kMaxSceneMm, kMaxSceneMm, "mm",
                      "seam point in S"),
          number_key("placement.alpha_deg", N::kOptional, -80, 80, "deg", "seam angle"),
          number_key("placement.yaw_deg", N::kOptional, -80, 80, "deg",
                     "seam direction about the normal"),
          transform_key("T_S_W", N::kOptional, kMaxSceneMm, "static pose of W in S"),
          transform_key("T_B_W", N::kOptional, kMaxBaseMm, "straight seam in B"),
          map_key("path", N::kOptional, "a curved seam in B"),
          transform_key("path.T_B_P", N::kRequired, kMaxBaseMm, "path plane in B"),
          list_key("path.pieces", N::kRequired, "the path's pieces"),
          map_key("path.pieces[]", N::kOptional, "one piece"),
          number_key("path.pieces[].length_mm", N::kRequired, 0, kMaxSceneMm, "mm", "length"),
          number_key("path.pieces[].radius_mm", N::kOptional, -1e6, 1e6, "mm",
                     "signed radius (0: straight)"),
          transform_key("T_B_S", N::kOptional, kMaxBaseMm, "static sensor pose"),
          bool_key("check_field_of_view", N::kOptional, "refuse a seam the pose does not see"),
          map_key("image", N::kOptional, "the image written"),
          integer_key("image.bit_depth", N::kOptional, 8, 12, "bit", "8, 10 or 12"),
          map_key("image.roi", N::kOptional, "ROI (default: the sensor's)"),
          integer_key("image.roi.x", N::kRequired, 0, 65535, "px", "first column"),
          integer_key("image.roi.y", N::kRequired, 0, 65535, "px", "first row"),
          integer_key("image.roi.width", N::kRequired, 1, 65535, "px", "columns"),
          integer_key("image.roi.height", N::kRequired, 1, 65535, "px", "rows"),
          integer_key("image.frame_index", N::kOptional, 0, 9.2e18, "", "mixed into every seed"),
          map_key("stripe", N::kOptional, "the laser stripe"),
          number_key("stripe.sigma_px", N::kOptional, 0, 100, "px", "across the stripe"),
          number_key("stripe.laser_sigma_mm", N::kOptional, 0, 100, "mm", "sheet thickness"),
          number_key("stripe.blur_px", N::kOptional, 0, 100, "px", "optics blur"),
          number_key("stripe.peak_fs", N::kOptional, 0, kMaxFs, "", "peak, fraction of full scale"),
          numbers_key("stripe.laser_origin_S_mm", N::kOptional, 3, 3, -kMaxSceneMm, kMaxSceneMm,
                      "mm", "laser origin in S"),
          map_key("artefacts", N::kOptional, "camera artefacts (a section given is enabled)"),
          map_key("artefacts.read_noise", N::kOptional, "Gaussian read noise"),
          bool_key("artefacts.read_noise.enabled", N::kOptional, "off when false"),
          integer_key("artefacts.read_noise.seed", N::kOptional, 0, 9.2e18, "", "random seed"),
          number_key("artefacts.read_noise.sigma_fs", N::kOptional, 0, kMaxFs, "",
                     "1-sigma, fraction of full scale"),
          map_key("artefacts.shot_noise", N::kOptional, "Poisson shot noise"),
          bool_key("artefacts.shot_noise.enabled", N::kOptional, "off when false"),
          integer_key("artefacts.shot_noise.seed", N::kOptional, 0, 9.2e18, "", "random seed"),
          number_key("artefacts.shot_noise.full_well_e", N::kOptional, 1, 1e9, "e-", "full well"),
          map_key("artefacts.speckle", N::kOptional, "laser speckle"),
          bool_key("artefacts.speckle.enabled", N::kOptional, "off when false"),
          integer_key("artefacts.speckle.seed", N::kOptional, 0, 9.2e18, "", "random seed"),
          number_key("artefacts.speckle.contrast", N::kOptional, 0, 10, "", "speckle contrast"),
          number_key("artefacts.speckle.grain_px", N::kOptional, 0, kMaxPx, "px", "grain size"),
          map_key("artefacts.background", N::kOptional, "ambient light"),
          bool_key("artefacts.background.enabled", N::kOptional, "off when false"),
          integer_key("artefacts.background.seed", N::kOptional, 0, 9.2e18, "", "random seed"),
          number_key("artefacts.background.level_fs", N::kOptional, 0, kMaxFs, "", "level"),
          number_key("artefacts.background.gradient_u_fs", N::kOptional, -kMaxFs, kMaxFs, "",
                     "gradient along columns"),
          number_key("artefacts.background.gradient_v_fs", N::kOptional, -kMaxFs, kMaxFs, "",
                     "gradient along rows"),
          number_key("artefacts.background.glow_fs", N::kOptional, 0, kMaxFs, "", "glow peak"),
          integer_key("artefacts.background.glow_count", N::kOptional, 0, kMaxCount, "", "glows"),
          number_key("artefacts.background.glow_radius_px", N::kOptional, 0, kMaxPx, "px",
                     "glow radius"),
          map_key("artefacts.saturation", N::kOptional, "over-exposure and bloom"),
          bool_key("artefacts.saturation.enabled", N::kOptional, "off when false"),
          number_key("artefacts.saturation.overexposure", N::kOptional, 0, 1000, "",
                     "gain over full scale"),
          number_key("artefacts.saturation.bloom_fraction", N::kOptional, 0, 1, "",
                     "bloom fraction"),
          number_key("artefacts.saturation.bloom_length_px", N::kOptional, 0, kMaxPx, "px",
                     "bloom length"),
          map_key("artefacts.ghost", N::kOptional, "secondary reflection"),
          bool_key("artefacts.ghost.enabled", N::kOptional, "off when false"),
          integer_key("artefacts.ghost.seed", N::kOptional, 0, 9.2e18, "", "random seed"),
          number_key("artefacts.ghost.ratio", N::kOptional, 0, 10, "", "ghost / stripe"),
          number_key("artefacts.ghost.offset_px", N::kOptional, -kMaxPx, kMaxPx, "px", "offset"),
          number_key("artefacts.ghost.half_span_px", N::kOptional, 0, kMaxPx, "px", "half span"),
          number_key("artefacts.ghost.sigma_scale", N::kOptional, 0, 100, "", "width factor"),
          map_key("artefacts.spatter", N::kOptional, "weld spatter"),
          bool_key("artefacts.spatter.enabled", N::kOptional, "off when false"),
          integer_key("artefacts.spatter.seed", N::kOptional, 0, 9.2e18, "", "random seed"),
          integer_key("artefacts.spatter.blob_count", N::kOptional, 0, kMaxCount, "", "blobs"),
          integer_key("artefacts.spatter.streak_count", N::kOptional, 0, kMaxCount, "", "streaks"),
          number_key("artefacts.spatter.peak_fs", N::kOptional, 0, kMaxFs, "", "peak"),
          number_key("artefacts.spatter.blob_radius_px", N::kOptional, 0, kMaxPx, "px",
                     "blob radius"),
          number_key("artefacts.spatter.streak_length_px", N::kOptional, 0, kMaxPx, "px",
                     "streak length"),
          number_key("artefacts.spatter.streak_sigma_px", N::kOptional, 0, kMaxPx, "px",
                     "streak width"),
          map_key("artefacts.dropouts", N::kOptional, "stripe dropouts"),
          bool_key("artefacts.dropouts.enabled", N::kOptional, "off when false"),
          integer_key("artefacts.dropouts.seed", N::kOptional, 0, 9.2e18, "", "random seed"),
          integer_key("artefacts.dropouts.random_count", N::kOptional, 0, kMaxCount, "",
                      "random dropouts"),
          number_key("artefacts.dropouts.length_px", N::kOptional, 0, kMaxPx, "px",
                     "dropout length"),
          number_key("artefacts.dropouts.factor", N::kOptional, 0, 1, "", "intensity factor"),
          bool_key("artefacts.dropouts.at_seam", N::kOptional, "one at the seam"),
          number_key("artefacts.dropouts.seam_length_px", N::kOptional, 0, kMaxPx, "px",
                     "its length"),
          list_key("artefacts.dropouts.spans", N::kOptional, "dropouts at given columns"),
          map_key("artefacts.dropouts.spans[]", N::kOptional, "one span"),
          integer_key("artefacts.dropouts.spans[].first_column", N::kRequired, 0, 65535, "px",
                      "first column"),
          integer_key("artefacts.dropouts.spans[].last_column", N::kRequired, 0, 65535, "px",
                      "last column"),
          number_key("artefacts.dropouts.spans[].factor", N::kOptional, 0, 1, "",
                     "intensity factor"),
      });
  return schema;
}

Scenario parse_scenario(const ConfigNode& root) {
  // Every key known and every number in range: the reads below need no key
  // lists of their own.
  scenario_schema().check(root);
  Scenario sc;
  sc.name = root.get_string("name", root.source());
  sc.workpiece = parse_workpiece(root.at("workpiece"));
  if (root.has("T_B_S")) sc.T_B_S = root.at("T_B_S").as_transform();
  int ways = 0;
  if (auto p = root.find("placement")) {
    ++ways;
    const auto pv = p->at("p_S_mm").as_array<3>();
    const double alpha = p->get_double("alpha_deg", 0.0) * kDeg;
    const double yaw = p->get_double("yaw_deg", 0.0) * kDeg;
    if (std::abs(alpha) > 80.0 * kDeg) p->at("alpha_deg").fail("must be within -80..80 deg");
    if (std::abs(yaw) > 80.0 * kDeg)
      p->at("yaw_deg").fail("must be within -80..80 deg (the seam must cross the laser plane)");
    sc.placement.T_B_W =
        sc.T_B_S * place_seam_T_S_W(sc.workpiece, Eigen::Vector3d(pv[0], pv[1], pv[2]), alpha, yaw);
  }
  if (root.has("T_S_W")) {
    ++ways;
    sc.placement.T_B_W = sc.T_B_S * root.at("T_S_W").as_transform();
  }
  if (root.has("T_B_W")) {
    ++ways;
    sc.placement.T_B_W = root.at("T_B_W").as_transform();
  }
  if (root.has("path")) {
    ++ways;
    sc.placement.path = parse_path(root.at("path"));
  }
  if (ways == 0) root.fail("needs one of placement, T_S_W, T_B_W or path (where the workpiece is)");
  if (ways > 1) root.fail("give only one of placement, T_S_W, T_B_W and path");
  sc.check_field_of_view = root.get_bool("check_field_of_view", !sc.placement.path.has_value());
  if (auto im = root.find("image")) {
    sc.options.bit_depth = static_cast<int>(im->get_int("bit_depth", 8));
    if (auto r = im->find("roi")) sc.options.roi = read_roi(*r);
    const std::int64_t fi = im->get_int("frame_index", 0);
    if (fi < 0) im->at("frame_index").fail("must be >= 0");
    sc.options.frame_index = static_cast<std::uint64_t>(fi);
  }
  if (auto s = root.find("stripe")) {
    auto& st = sc.options.stripe;
    st.sigma_px = s->get_double("sigma_px", st.sigma_px);
    if (!(st.sigma_px > 0.0)) s->at("sigma_px").fail("must be positive, got " + num(st.sigma_px));
    st.laser_sigma_mm = s->get_double("laser_sigma_mm", st.laser_sigma_mm);
    if (st.laser_sigma_mm < 0.0)
      s->at("laser_sigma_mm").fail("must be >= 0, got " + num(st.laser_sigma_mm));
    st.blur_px = s->get_double("blur_px", st.blur_px);
    st.peak_fs = s->get_double("peak_fs", st.peak_fs);
    if (s->has("laser_origin_S_mm")) {
      const auto o = s->at("laser_origin_S_mm").as_array<3>();
      st.laser_origin_S_mm = Eigen::Vector3d(o[0], o[1], o[2]);
    }
  }
  if (auto a = root.find("artefacts")) parse_artefacts(*a, sc.options.artefacts);
  return sc;
}

Scenario load_scenario(const std::filesystem::path& file) {
  return parse_scenario(ConfigNode::load_file(file));
}

// ------------------------------------------------------------- -> JSON ---

namespace {

nlohmann::json transform_json(const Transform& T) {
  return {{"t_mm", translation_mm(T)}, {"q_wxyz", quaternion_wxyz(T)}};
}

}  // namespace

std::string scenario_to_json(const Scenario& sc) {
  using nlohmann::json;
  const Workpiece& w = sc.workpiece;
  json wp = {{"joint", std::string(to_string(w.joint))},
             {"gap_mm", w.gap_mm},
             {"mismatch_mm", w.mismatch_mm},
             {"plate_thickness_mm", w.plate_thickness_mm},
             {"step_mm", w.step_mm},
             {"opening_angle_deg", w.opening_angle_rad / kDeg},
             {"depth_mm", w.depth_mm},
             {"upright_thickness_mm", w.upright_thickness_mm},
             {"upright_height_mm", w.upright_height_mm},
             {"corner_joint", w.corner_joint},
             {"half_width_mm", w.half_width_mm},
             {"backing_depth_mm", w.backing_depth_mm ? json(*w.backing_depth_mm) : json(nullptr)},
             {"diffuse", w.optics.diffuse},
             {"specular", w.optics.specular},
             {"shininess", w.optics.shininess}};
  // Written only when set, so that the JSON of a scene without them is
  // what it always was.
  if (w.optics.shiny) wp["shiny"] = true;
  if (w.wall_optics) {
    wp["wall"] = {{"diffuse", w.wall_optics->diffuse},
                  {"specular", w.wall_optics->specular},
                  {"shininess", w.wall_optics->shininess},
                  {"shiny", w.wall_optics->shiny}};
  }
  const RenderOptions& o = sc.options;
  const Artefacts& a = o.artefacts;
  json art = {
      {"read_noise",
       {{"enabled", a.read_noise.enabled},
        {"seed", a.read_noise.seed},
        {"sigma_fs", a.read_noise.sigma_fs}}},
      {"shot_noise",
       {{"enabled", a.shot_noise.enabled},
        {"seed", a.shot_noise.seed},
        {"full_well_e", a.shot_noise.full_well_e}}},
      {"speckle",
       {{"enabled", a.speckle.enabled},
        {"seed", a.speckle.seed},
        {"contrast", a.speckle.contrast},
        {"grain_px", a.speckle.grain_px}}},
      {"background",
       {{"enabled", a.background.enabled},
        {"seed", a.background.seed},
        {"level_fs", a.background.level_fs},
        {"gradient_u_fs", a.background.gradient_u_fs},
        {"gradient_v_fs", a.background.gradient_v_fs},
        {"glow_fs", a.background.glow_fs},
        {"glow_count", a.background.glow_count},
        {"glow_radius_px", a.background.glow_radius_px}}},
      {"saturation",
       {{"enabled", a.saturation.enabled},
        {"overexposure", a.saturation.overexposure},
        {"bloom_fraction", a.saturation.bloom_fraction},
        {"bloom_length_px", a.saturation.bloom_length_px}}},
      {"ghost",
       {{"enabled", a.ghost.enabled},
        {"seed", a.ghost.seed},
        {"ratio", a.ghost.ratio},
        {"offset_px", a.ghost.offset_px},
        {"half_span_px", a.ghost.half_span_px},
        {"sigma_scale", a.ghost.sigma_scale}}},
      {"spatter",
       {{"enabled", a.spatter.enabled},
        {"seed", a.spatter.seed},
        {"blob_count", a.spatter.blob_count},
        {"streak_count", a.spatter.streak_count},
        {"peak_fs", a.spatter.peak_fs},
        {"blob_radius_px", a.spatter.blob_radius_px},
        {"streak_length_px", a.spatter.streak_length_px},
        {"streak_sigma_px", a.spatter.streak_sigma_px}}},
  };
  json spans = json::array();
  for (const auto& s : a.dropouts.spans) {
    spans.push_back(
        {{"first_column", s.first_column}, {"last_column", s.last_column}, {"factor", s.factor}});
  }
  art["dropouts"] = {{"enabled", a.dropouts.enabled},
                     {"seed", a.dropouts.seed},
                     {"spans", spans},
                     {"random_count", a.dropouts.random_count},
                     {"length_px", a.dropouts.length_px},
                     {"factor", a.dropouts.factor},
                     {"at_seam", a.dropouts.at_seam},
                     {"seam_length_px", a.dropouts.seam_length_px}};
  json j = {{"name", sc.name},
            {"workpiece", wp},
            {"T_B_W", transform_json(sc.placement.T_B_W)},
            {"T_B_S", transform_json(sc.T_B_S)},
            {"image", {{"bit_depth", o.bit_depth}, {"frame_index", o.frame_index}}},
            {"stripe",
             {{"sigma_px", o.stripe.sigma_px},
              {"laser_sigma_mm", o.stripe.laser_sigma_mm},
              {"blur_px", o.stripe.blur_px},
              {"peak_fs", o.stripe.peak_fs},
              {"laser_origin_S_mm",
               {o.stripe.laser_origin_S_mm.x(), o.stripe.laser_origin_S_mm.y(),
                o.stripe.laser_origin_S_mm.z()}}}},
            {"artefacts", art}};
  if (o.roi)
    j["image"]["roi"] = {
        {"x", o.roi->x}, {"y", o.roi->y}, {"width", o.roi->width}, {"height", o.roi->height}};
  if (sc.placement.path) {
    json pieces = json::array();
    for (const auto& p : sc.placement.path->pieces())
      pieces.push_back({{"length_mm", p.length_mm}, {"radius_mm", p.radius_mm}});
    j["path"] = {{"T_B_P", transform_json(sc.placement.path->T_B_P())}, {"pieces", pieces}};
  }
  // A name that is not UTF-8 (scenario files may hold any bytes) is written
  // with U+FFFD for the bad bytes instead of throwing (found by
  // fuzz_render_scenario).
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

void save_rendered(const RenderResult& result, const std::filesystem::path& dir,
                   const std::string& stem) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw std::runtime_error("cannot create directory " + dir.string() + ": " + ec.message());
  const std::filesystem::path png = dir / (stem + ".png");
  // Fixed compression settings: the same image gives the same bytes.
  const std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, 9, cv::IMWRITE_PNG_STRATEGY,
                                   cv::IMWRITE_PNG_STRATEGY_DEFAULT};
  bool ok = false;
  try {
    ok = cv::imwrite(png.string(), result.image, params);
  } catch (const cv::Exception& e) {
    throw std::runtime_error("cannot write " + png.string() + ": " + e.what());
  }
  if (!ok) throw std::runtime_error("cannot write " + png.string());
  save_ground_truth_json(result.truth, dir / (stem + ".json"));
}

}  // namespace seamtrack::sim
