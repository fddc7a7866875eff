#include "seamtrack/core/sensor_model.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace seamtrack {

// ---------------------------------------------------------------- readout ---

Nanos ReadoutModel::readout_ns(const Roi& roi) const {
  const double ms = full_frame_ms * (static_cast<double>(roi.width) / columns) *
                    (static_cast<double>(roi.height) / rows);
  return static_cast<Nanos>(std::llround(ms * 1e6));
}

double ReadoutModel::column_offset_ns(double roi_column, const Roi& roi) const {
  return (roi_column + 0.5) * static_cast<double>(readout_ns(roi)) / roi.width;
}

// ----------------------------------------------------------- camera model ---

namespace {

struct Radial {
  double value;        // radial factor
  double d_value_dr2;  // its derivative with respect to r^2
};

Radial radial_factor(const std::array<double, 8>& k, double r2) {
  const double num = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
  const double den = 1.0 + r2 * (k[5] + r2 * (k[6] + r2 * k[7]));
  const double d_num = k[0] + r2 * (2.0 * k[1] + r2 * 3.0 * k[4]);
  const double d_den = k[5] + r2 * (2.0 * k[6] + r2 * 3.0 * k[7]);
  return {num / den, (d_num * den - num * d_den) / (den * den)};
}

}  // namespace

Eigen::Vector2d SensorModel::distort(const Eigen::Vector2d& xy) const {
  const auto& k = camera.dist;
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y;
  const double rad = radial_factor(k, r2).value;
  const double p1 = k[2], p2 = k[3];
  return {x * rad + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
          y * rad + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y};
}

std::optional<Eigen::Vector2d> SensorModel::undistort(const Eigen::Vector2d& xy_d) const {
  const auto& k = camera.dist;
  const double p1 = k[2], p2 = k[3];
  Eigen::Vector2d xy = xy_d;
  for (int iter = 0; iter < 50; ++iter) {
    const double x = xy.x(), y = xy.y();
    const double r2 = x * x + y * y;
    const Radial r = radial_factor(k, r2);
    const Eigen::Vector2d f = distort(xy) - xy_d;
    Eigen::Matrix2d J;
    J(0, 0) = r.value + 2.0 * x * x * r.d_value_dr2 + 2.0 * p1 * y + 6.0 * p2 * x;
    J(0, 1) = 2.0 * x * y * r.d_value_dr2 + 2.0 * p1 * x + 2.0 * p2 * y;
    J(1, 0) = J(0, 1);
    J(1, 1) = r.value + 2.0 * y * y * r.d_value_dr2 + 6.0 * p1 * y + 2.0 * p2 * x;
    const double det = J.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-12) return std::nullopt;
    const Eigen::Vector2d step = J.inverse() * f;
    xy -= step;
    if (step.norm() < 1e-15 * (1.0 + xy.norm())) break;
  }
  if ((distort(xy) - xy_d).norm() > 1e-12) return std::nullopt;
  return xy;
}

std::optional<Eigen::Vector2d> SensorModel::project_K(const Eigen::Vector3d& p_K) const {
  if (!(p_K.z() > 1e-9)) return std::nullopt;
  const Eigen::Vector2d xy_d = distort(Eigen::Vector2d(p_K.x() / p_K.z(), p_K.y() / p_K.z()));
  return Eigen::Vector2d(camera.fx * xy_d.x() + camera.cx, camera.fy * xy_d.y() + camera.cy);
}

std::optional<Eigen::Vector2d> SensorModel::project_S(const Eigen::Vector3d& p_S) const {
  return project_K(T_S_K.inverse() * p_S);
}

std::optional<Eigen::Vector3d> SensorModel::ray_K(const Eigen::Vector2d& uv) const {
  const auto xy = undistort(
      Eigen::Vector2d((uv.x() - camera.cx) / camera.fx, (uv.y() - camera.cy) / camera.fy));
  if (!xy) return std::nullopt;
  return Eigen::Vector3d(xy->x(), xy->y(), 1.0).normalized();
}

std::optional<Eigen::Vector3d> SensorModel::triangulate(const Eigen::Vector2d& uv) const {
  const auto ray = ray_K(uv);
  if (!ray) return std::nullopt;
  const Eigen::Vector3d c_S = T_S_K.translation();
  const Eigen::Vector3d d_S = T_S_K.linear() * *ray;
  const double denom = laser_plane_S.n_S.dot(d_S);
  if (std::abs(denom) < 1e-12) return std::nullopt;
  const double s = (laser_plane_S.d_mm - laser_plane_S.n_S.dot(c_S)) / denom;
  if (!(s > 0.0)) return std::nullopt;
  return c_S + s * d_S;
}

// ----------------------------------------------------------------- loading ---

namespace {

int read_positive_int(const ConfigNode& parent, const std::string& key) {
  const ConfigNode n = parent.at(key);
  const std::int64_t v = n.as_int();
  if (v <= 0 || v > 65535)
    n.fail("must be a positive number of pixels (1..65535), got " + std::to_string(v));
  return static_cast<int>(v);
}

int read_nonnegative_int(const ConfigNode& parent, const std::string& key) {
  const ConfigNode n = parent.at(key);
  const std::int64_t v = n.as_int();
  if (v < 0 || v > 65535) n.fail("must be a pixel offset in 0..65535, got " + std::to_string(v));
  return static_cast<int>(v);
}

double read_positive(const ConfigNode& parent, const std::string& key) {
  const ConfigNode n = parent.at(key);
  const double v = n.as_double();
  if (!(v > 0.0)) n.fail("must be positive, got " + std::to_string(v));
  return v;
}

}  // namespace

// Ranges: wide enough for every industrial triangulation sensor, narrow
// enough that a typo (a missing decimal point, 1e300) is refused. A focal
// length in pixels is the lens's focal length over the pixel pitch: 4..200 mm
// on 2..20 um pixels gives 200..100000 px.
constexpr double kMaxFocalPx = 1e6;
constexpr double kMinFocalPx = 10.0;
constexpr double kMaxPixels = 65535.0;
constexpr double kMaxDistortion = 1000.0;  // OpenCV's rational terms reach tens
constexpr double kMaxSensorSizeMm = 10000.0;
constexpr double kMaxReadoutMs = 1000.0;
constexpr double kMinReadoutMs = 1e-3;

const FileSchema& sensor_model_schema() {
  static const FileSchema schema(
      "sensor model (sensor.yaml)",
      {
          map_key("image", Need::kRequired, "size of the full sensor array"),
          integer_key("image.width", Need::kRequired, 1, kMaxPixels, "px", "columns"),
          integer_key("image.height", Need::kRequired, 1, kMaxPixels, "px", "rows"),
          map_key("camera", Need::kRequired, "OpenCV camera model, full-frame pixels"),
          number_key("camera.fx", Need::kRequired, kMinFocalPx, kMaxFocalPx, "px",
                     "focal length along columns (lens focal length / pixel pitch)"),
          number_key("camera.fy", Need::kRequired, kMinFocalPx, kMaxFocalPx, "px",
                     "focal length along rows"),
          number_key("camera.cx", Need::kRequired, 0.0, kMaxPixels, "px",
                     "principal point column (inside the image)"),
          number_key("camera.cy", Need::kRequired, 0.0, kMaxPixels, "px",
                     "principal point row (inside the image)"),
          numbers_key("camera.dist", Need::kRequired, 4, 8, -kMaxDistortion, kMaxDistortion, "",
                      "OpenCV distortion k1, k2, p1, p2[, k3[, k4, k5, k6]]: 4, 5 or 8"),
          transform_key("camera.T_S_K", Need::kRequired, kMaxSensorSizeMm,
                        "pose of the camera frame K in the sensor frame S"),
          map_key("laser_plane_S", Need::kRequired, "the laser plane in S: n . p = d_mm"),
          numbers_key("laser_plane_S.n", Need::kRequired, 3, 3, -1.0 - 1e-6, 1.0 + 1e-6, "",
                      "unit normal of the plane"),
          number_key("laser_plane_S.d_mm", Need::kRequired, -kMaxSensorSizeMm, kMaxSensorSizeMm,
                     "mm", "distance of the plane from the origin of S"),
          map_key("readout", Need::kOptional,
                  "column-wise rolling readout (default: 3.5 ms, the image's size)"),
          number_key("readout.full_frame_ms", Need::kRequired, kMinReadoutMs, kMaxReadoutMs, "ms",
                     "readout time of columns x rows"),
          integer_key("readout.columns", Need::kRequired, 1, kMaxPixels, "px",
                      "columns that full_frame_ms refers to"),
          integer_key("readout.rows", Need::kOptional, 1, kMaxPixels, "px",
                      "rows that full_frame_ms refers to (default: image.height)"),
          map_key("roi", Need::kOptional, "region of interest (default: the whole image)"),
          integer_key("roi.x", Need::kRequired, 0, kMaxPixels, "px", "first column"),
          integer_key("roi.y", Need::kRequired, 0, kMaxPixels, "px", "first row"),
          integer_key("roi.width", Need::kRequired, 1, kMaxPixels, "px", "columns"),
          integer_key("roi.height", Need::kRequired, 1, kMaxPixels, "px", "rows"),
      });
  return schema;
}

SensorModel parse_sensor_model(const ConfigNode& root) {
  sensor_model_schema().check(root);
  SensorModel m;
  m.source = root.source();

  const ConfigNode image = root.at("image");
  m.image.width = read_positive_int(image, "width");
  m.image.height = read_positive_int(image, "height");

  const ConfigNode cam = root.at("camera");
  m.camera.fx = read_positive(cam, "fx");
  m.camera.fy = read_positive(cam, "fy");
  m.camera.cx = cam.get_double("cx");
  m.camera.cy = cam.get_double("cy");
  const ConfigNode dist = cam.at("dist");
  const std::vector<double> d = dist.as_doubles();
  if (d.size() != 4 && d.size() != 5 && d.size() != 8) {
    dist.fail("expected 4, 5 or 8 OpenCV coefficients [k1, k2, p1, p2, k3, k4, k5, k6], got " +
              std::to_string(d.size()) + " (thin-prism and tilt terms are not supported)");
  }
  m.camera.dist.fill(0.0);
  for (std::size_t i = 0; i < d.size(); ++i) m.camera.dist[i] = d[i];
  m.camera.dist_count = static_cast<int>(d.size());
  m.T_S_K = cam.at("T_S_K").as_transform();

  const ConfigNode plane = root.at("laser_plane_S");
  const ConfigNode n_node = plane.at("n");
  const auto n = n_node.as_array<3>();
  m.laser_plane_S.n_S = Eigen::Vector3d(n[0], n[1], n[2]);
  const double norm = m.laser_plane_S.n_S.norm();
  if (std::abs(norm - 1.0) > 1e-6) {
    std::ostringstream os;
    os.precision(9);
    os << "the plane normal must be a unit vector, its norm is " << norm;
    n_node.fail(os.str());
  }
  m.laser_plane_S.d_mm = plane.get_double("d_mm");

  if (const auto ro = root.find("readout")) {
    m.readout.full_frame_ms = read_positive(*ro, "full_frame_ms");
    m.readout.columns = read_positive_int(*ro, "columns");
    m.readout.rows = ro->has("rows") ? read_positive_int(*ro, "rows") : m.image.height;
  } else {
    m.readout.columns = m.image.width;
    m.readout.rows = m.image.height;
  }

  if (const auto roi = root.find("roi")) {
    m.roi = read_roi(*roi);
  } else {
    m.roi = Roi{0, 0, m.image.width, m.image.height};
  }

  validate_sensor_model(m);
  return m;
}

Roi read_roi(const ConfigNode& node, bool origin_optional) {
  auto origin = [&](const std::string& key) {
    return origin_optional && !node.find(key) ? 0 : read_nonnegative_int(node, key);
  };
  return Roi{origin("x"), origin("y"), read_positive_int(node, "width"),
             read_positive_int(node, "height")};
}

SensorModel load_sensor_model(const std::filesystem::path& file) {
  return parse_sensor_model(ConfigNode::load_file(file));
}

void validate_sensor_model(const SensorModel& m) {
  const std::string& src = m.source.empty() ? std::string("sensor model") : m.source;
  auto fail = [&](const std::string& key, const std::string& reason) {
    throw ConfigError(src, key, reason);
  };
  if (m.image.width <= 0 || m.image.height <= 0) fail("image", "width and height must be positive");
  if (!(m.camera.fx > 0.0) || !(m.camera.fy > 0.0))
    fail("camera.fx", "focal lengths must be positive");
  if (!std::isfinite(m.camera.cx) || m.camera.cx < 0.0 || m.camera.cx > m.image.width) {
    fail("camera.cx",
         "principal point must lie inside the image (0.." + std::to_string(m.image.width) + ")");
  }
  if (!std::isfinite(m.camera.cy) || m.camera.cy < 0.0 || m.camera.cy > m.image.height) {
    fail("camera.cy",
         "principal point must lie inside the image (0.." + std::to_string(m.image.height) + ")");
  }
  for (double k : m.camera.dist) {
    if (!std::isfinite(k)) fail("camera.dist", "coefficients must be finite");
  }
  if (!is_valid_rigid(m.T_S_K, 1e-9)) fail("camera.T_S_K", "not a rigid transform");
  if (std::abs(m.laser_plane_S.n_S.norm() - 1.0) > 1e-6)
    fail("laser_plane_S.n", "the plane normal must be a unit vector");
  if (!std::isfinite(m.laser_plane_S.d_mm)) fail("laser_plane_S.d_mm", "must be finite");
  if (!(m.readout.full_frame_ms > 0.0) || m.readout.columns <= 0 || m.readout.rows <= 0) {
    fail("readout", "full_frame_ms, columns and rows must be positive");
  }
  if (!m.roi.inside(m.image)) {
    std::ostringstream os;
    os << "ROI x=" << m.roi.x << " y=" << m.roi.y << " width=" << m.roi.width
       << " height=" << m.roi.height << " does not fit in the " << m.image.width << " x "
       << m.image.height << " image";
    fail("roi", os.str());
  }
  // Geometry: the camera must see the laser plane, not lie in it.
  const double camera_to_plane =
      m.laser_plane_S.n_S.dot(m.camera_centre_S()) - m.laser_plane_S.d_mm;
  if (std::abs(camera_to_plane) < 1.0) {
    fail("camera.T_S_K", "the camera centre lies within 1 mm of the laser plane: no triangulation");
  }
  const Eigen::Vector2d corners[] = {{0.0, 0.0},
                                     {m.image.width - 1.0, 0.0},
                                     {0.0, m.image.height - 1.0},
                                     {m.image.width - 1.0, m.image.height - 1.0},
                                     {0.5 * (m.image.width - 1.0), 0.5 * (m.image.height - 1.0)}};
  for (const auto& uv : corners) {
    if (!m.triangulate(uv)) {
      std::ostringstream os;
      os << "pixel (" << uv.x() << ", " << uv.y()
         << ") does not see the laser plane in front of the camera (check T_S_K, laser_plane_S "
            "and the distortion coefficients)";
      fail("camera", os.str());
    }
  }
}

std::string sensor_model_to_yaml(const SensorModel& m) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "image" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "width"
      << YAML::Value << m.image.width << YAML::Key << "height" << YAML::Value << m.image.height
      << YAML::EndMap;
  out << YAML::Key << "camera" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "fx" << YAML::Value << m.camera.fx;
  out << YAML::Key << "fy" << YAML::Value << m.camera.fy;
  out << YAML::Key << "cx" << YAML::Value << m.camera.cx;
  out << YAML::Key << "cy" << YAML::Value << m.camera.cy;
  out << YAML::Key << "dist" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < m.camera.dist_count; ++i) out << m.camera.dist[static_cast<std::size_t>(i)];
  out << YAML::EndSeq;
  out << YAML::Key << "T_S_K" << YAML::Value;
  emit_transform(out, m.T_S_K);
  out << YAML::EndMap;
  out << YAML::Key << "laser_plane_S" << YAML::Value << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "n" << YAML::Value << YAML::Flow << YAML::BeginSeq << m.laser_plane_S.n_S.x()
      << m.laser_plane_S.n_S.y() << m.laser_plane_S.n_S.z() << YAML::EndSeq;
  out << YAML::Key << "d_mm" << YAML::Value << m.laser_plane_S.d_mm << YAML::EndMap;
  out << YAML::Key << "readout" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key
      << "full_frame_ms" << YAML::Value << m.readout.full_frame_ms << YAML::Key << "columns"
      << YAML::Value << m.readout.columns << YAML::Key << "rows" << YAML::Value << m.readout.rows
      << YAML::EndMap;
  out << YAML::Key << "roi" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "x"
      << YAML::Value << m.roi.x << YAML::Key << "y" << YAML::Value << m.roi.y << YAML::Key
      << "width" << YAML::Value << m.roi.width << YAML::Key << "height" << YAML::Value
      << m.roi.height << YAML::EndMap;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

void save_sensor_model(const SensorModel& m, const std::filesystem::path& file) {
  std::ofstream f(file);
  if (!f) throw ConfigError(file.string(), "", "cannot open file for writing");
  f << sensor_model_to_yaml(m);
  if (!f) throw ConfigError(file.string(), "", "write failed");
}

// ----------------------------------------------------------------- figures ---

SensorFigures compute_sensor_figures(const SensorModel& m) {
  SensorFigures f;
  const Eigen::Vector3d c_S = m.camera_centre_S();
  f.standoff_mm = c_S.norm();
  const Eigen::Vector3d z_K_S = m.T_S_K.linear().col(2);
  f.triangulation_angle_deg =
      std::acos(std::clamp(z_K_S.dot(Eigen::Vector3d::UnitZ()), -1.0, 1.0)) * 180.0 / M_PI;

  const double u_last = m.image.width - 1.0, v_last = m.image.height - 1.0;
  const double u_mid = 0.5 * u_last, v_mid = 0.5 * v_last;
  auto tri = [&](double u, double v) {
    return m.triangulate({u, v}).value_or(Eigen::Vector3d::Constant(NAN));
  };
  f.depth_near_mm = tri(u_mid, 0.0).z();
  f.depth_far_mm = tri(u_mid, v_last).z();
  if (f.depth_near_mm > f.depth_far_mm) std::swap(f.depth_near_mm, f.depth_far_mm);
  auto width_at = [&](double v) {
    return std::abs(tri(u_last, v).y() - tri(0.0, v).y()) * m.image.width / u_last;
  };
  const double w_top = width_at(0.0), w_bottom = width_at(v_last);
  const bool top_is_near = tri(u_mid, 0.0).z() <= tri(u_mid, v_last).z();
  f.width_near_mm = top_is_near ? w_top : w_bottom;
  f.width_far_mm = top_is_near ? w_bottom : w_top;
  f.width_centre_mm = width_at(v_mid);

  const std::array<Eigen::Vector2d, 5> at = {
      Eigen::Vector2d(u_mid, v_mid), Eigen::Vector2d(0.5, 0.5), Eigen::Vector2d(u_last - 0.5, 0.5),
      Eigen::Vector2d(0.5, v_last - 0.5), Eigen::Vector2d(u_last - 0.5, v_last - 0.5)};
  for (std::size_t i = 0; i < at.size(); ++i) {
    const double u = at[i].x(), v = at[i].y();
    f.mm_per_px_across[i] = (tri(u + 0.5, v) - tri(u - 0.5, v)).norm();
    f.mm_per_px_depth[i] = (tri(u, v + 0.5) - tri(u, v - 0.5)).norm();
  }
  f.readout_full_ms = m.readout.full_frame_ms *
                      (static_cast<double>(m.image.width) / m.readout.columns) *
                      (static_cast<double>(m.image.height) / m.readout.rows);
  f.readout_roi_ms = ns_to_ms(m.readout.readout_ns(m.roi));
  return f;
}

}  // namespace seamtrack
