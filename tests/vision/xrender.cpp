#include "xrender.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace seamtrack::vision::xrender {

namespace {

// Sheet sigmas beyond which a pixel's centre ray is taken as unlit.
constexpr double kPruneSigmas = 6.0;
// Relative parameter below which a shadow ray's crossing is its own start.
constexpr double kShadowEps = 1e-7;

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

// OpenCV's distortion model (k1, k2, p1, p2, k3, k4, k5, k6), written out
// here rather than taken from SensorModel: the renderer follows the model's
// definition, not the product's code.
struct Distortion {
  double k1, k2, p1, p2, k3, k4, k5, k6;
  explicit Distortion(const CameraIntrinsics& c)
      : k1(c.dist[0]),
        k2(c.dist[1]),
        p1(c.dist[2]),
        p2(c.dist[3]),
        k3(c.dist[4]),
        k4(c.dist[5]),
        k5(c.dist[6]),
        k6(c.dist[7]) {}
  double radial(double x, double y) const {
    const double r2 = x * x + y * y;
    return (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1.0 + r2 * (k4 + r2 * (k5 + r2 * k6)));
  }
  Eigen::Vector2d tangential(double x, double y) const {
    const double r2 = x * x + y * y;
    return {2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x), p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y};
  }
  Eigen::Vector2d forward(const Eigen::Vector2d& p) const {
    return p * radial(p.x(), p.y()) + tangential(p.x(), p.y());
  }
  // Fixed-point iteration p <- (p_d - tangential(p)) / radial(p).
  Eigen::Vector2d inverse(const Eigen::Vector2d& pd) const {
    Eigen::Vector2d p = pd;
    for (int it = 0; it < 200; ++it) {
      const Eigen::Vector2d next = (pd - tangential(p.x(), p.y())) / radial(p.x(), p.y());
      const bool done = (next - p).norm() < 1e-15;
      p = next;
      if (done) break;
    }
    return p;
  }
};

struct Segment {
  Eigen::Vector2d a, b;      // (y_W, z_W)
  Eigen::Vector3d normal_S;  // outward
  bool shiny = false;        // a shiny wall: as bright as a face square to the laser
};

std::vector<Segment> segments_of(const Scene& s) {
  std::vector<Segment> out;
  const sim::CrossSection cs = sim::cross_section(s.workpiece);
  for (const auto& ch : cs.chains) {
    for (std::size_t i = 1; i < ch.points_yz.size(); ++i) {
      Segment g;
      g.a = ch.points_yz[i - 1];
      g.b = ch.points_yz[i];
      const Eigen::Vector2d e = g.b - g.a;
      if (e.norm() < 1e-12) continue;
      // Material on the right walking a -> b (y right, z down): outward is (e_z, -e_y).
      const Eigen::Vector2d n = Eigen::Vector2d(e.y(), -e.x()).normalized();
      g.normal_S = s.T_S_W.linear() * Eigen::Vector3d(0.0, n.x(), n.y());
      g.shiny = s.workpiece.wall_optics && s.workpiece.wall_optics->shiny && sim::is_wall_face(n);
      out.push_back(g);
    }
  }
  return out;
}

// A counter-based stream (splitmix64) and Box-Muller normals.
class Stream {
 public:
  explicit Stream(std::uint64_t seed) : s_(seed) {}
  std::uint64_t next() {
    s_ += 0x9E3779B97F4A7C15ULL;
    std::uint64_t z = s_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  double uniform() { return (static_cast<double>(next() >> 11) + 0.5) * 0x1.0p-53; }
  double normal() {
    return std::sqrt(-2.0 * std::log(uniform())) * std::cos(6.283185307179586 * uniform());
  }

 private:
  std::uint64_t s_;
};

class Caster {
 public:
  Caster(const RayTable& rays, const SensorModel& model, const Scene& s)
      : s_(s), segs_(segments_of(s)), plane_(model.laser_plane_S) {
    const Transform T_W_S = s.T_S_W.inverse();
    cam_W_ = T_W_S * rays.camera_S();
    const Eigen::Vector3d l = T_W_S * s.laser_origin_S;
    laser_W_ = {l.y(), l.z()};
    R_W_S_ = T_W_S.linear();
  }
  // First hit along the ray (direction in S): segment index and distance.
  bool cast(const Eigen::Vector3d& d_S, int& seg, double& t) const {
    const Eigen::Vector3d d = R_W_S_ * d_S;
    const Eigen::Vector2d o2(cam_W_.y(), cam_W_.z()), d2(d.y(), d.z());
    seg = -1;
    t = 1e300;
    for (std::size_t i = 0; i < segs_.size(); ++i) {
      const Eigen::Vector2d e = segs_[i].b - segs_[i].a;
      const double den = cross2(d2, e);
      if (std::abs(den) < 1e-15) continue;
      const Eigen::Vector2d ao = segs_[i].a - o2;
      const double ti = cross2(ao, e) / den;
      const double si = cross2(ao, d2) / den;
      if (ti > 0.0 && ti < t && si >= 0.0 && si <= 1.0) {
        t = ti;
        seg = static_cast<int>(i);
      }
    }
    return seg >= 0;
  }
  double plane_distance(const Eigen::Vector3d& p_S) const {
    return plane_.n_S.dot(p_S) - plane_.d_mm;
  }
  bool lit(const Eigen::Vector2d& h, int seg) const {
    const Eigen::Vector2d e1 = laser_W_ - h;
    for (std::size_t i = 0; i < segs_.size(); ++i) {
      if (static_cast<int>(i) == seg) continue;
      const Eigen::Vector2d e = segs_[i].b - segs_[i].a;
      const double den = cross2(e1, e);
      if (std::abs(den) < 1e-15) continue;
      const Eigen::Vector2d ah = segs_[i].a - h;
      const double u = cross2(ah, e) / den;
      const double v = cross2(ah, e1) / den;
      if (u > kShadowEps && u < 1.0 && v >= 0.0 && v <= 1.0) return false;
    }
    return true;
  }
  // Laser light of one ray, relative to `peak`.
  double light(const Eigen::Vector3d& cam_S, const Eigen::Vector3d& d_S) const {
    int seg;
    double t;
    if (!cast(d_S, seg, t)) return 0.0;
    const Eigen::Vector3d p_S = cam_S + t * d_S;
    const double dist = plane_distance(p_S);
    const double sig = s_.sheet_sigma_mm;
    if (std::abs(dist) > 8.0 * sig) return 0.0;
    const Segment& g = segs_[static_cast<std::size_t>(seg)];
    if (g.normal_S.dot(d_S) >= 0.0) return 0.0;  // a back face
    const double cos_in = -g.normal_S.dot((p_S - s_.laser_origin_S).normalized());
    if (cos_in <= 0.0) return 0.0;
    const Eigen::Vector3d p_W = R_W_S_ * d_S * t + cam_W_;
    if (!lit({p_W.y(), p_W.z()}, seg)) return 0.0;
    return std::exp(-0.5 * dist * dist / (sig * sig)) * (g.shiny ? 1.0 : cos_in);
  }

 private:
  const Scene& s_;
  std::vector<Segment> segs_;
  LaserPlane plane_;
  Eigen::Vector3d cam_W_;
  Eigen::Vector2d laser_W_;
  Eigen::Matrix3d R_W_S_;
};

}  // namespace

RayTable::RayTable(const SensorModel& model, int supersample)
    : roi_(model.roi), n_(supersample), camera_S_(model.T_S_K.translation()) {
  if (n_ < 1) throw std::invalid_argument("xrender::RayTable: supersample must be >= 1");
  const CameraIntrinsics& c = model.camera;
  const Distortion dist(c);
  const Eigen::Matrix3d R_S_K = model.T_S_K.linear();
  const auto ray_of = [&](double u, double v) {
    const Eigen::Vector2d pd((u - c.cx) / c.fx, (v - c.cy) / c.fy);
    const Eigen::Vector2d p = dist.inverse(pd);
    max_residual_ = std::max(max_residual_, (dist.forward(p) - pd).norm());
    return Eigen::Vector3d(R_S_K * Eigen::Vector3d(p.x(), p.y(), 1.0).normalized());
  };
  rays_.reserve(static_cast<std::size_t>(roi_.width) * roi_.height * n_ * n_);
  centre_.reserve(static_cast<std::size_t>(roi_.width) * roi_.height);
  for (int r = 0; r < roi_.height; ++r)
    for (int sr = 0; sr < n_; ++sr)
      for (int col = 0; col < roi_.width; ++col)
        for (int sc = 0; sc < n_; ++sc)
          rays_.push_back(
              ray_of(roi_.x + col + (sc + 0.5) / n_ - 0.5, roi_.y + r + (sr + 0.5) / n_ - 0.5));
  for (int r = 0; r < roi_.height; ++r)
    for (int col = 0; col < roi_.width; ++col) centre_.push_back(ray_of(roi_.x + col, roi_.y + r));
}

const Eigen::Vector3d& RayTable::ray(int r, int col, int sr, int sc) const {
  return rays_[((static_cast<std::size_t>(r) * n_ + sr) * roi_.width + col) * n_ + sc];
}
const Eigen::Vector3d& RayTable::centre_ray(int r, int col) const {
  return centre_[static_cast<std::size_t>(r) * roi_.width + col];
}

cv::Mat render(const RayTable& rays, const SensorModel& model, const Scene& s) {
  const Roi& roi = rays.roi();
  const Caster caster(rays, model, s);
  const int n = rays.supersample();
  const Eigen::Vector3d cam = rays.camera_S();
  // Which pixels may see the sheet: centre ray's hit within the prune band,
  // dilated by one pixel.
  cv::Mat near(roi.height, roi.width, CV_8UC1, cv::Scalar(0));
  const double band = kPruneSigmas * s.sheet_sigma_mm;
  for (int r = 0; r < roi.height; ++r)
    for (int c = 0; c < roi.width; ++c) {
      int seg;
      double t;
      const Eigen::Vector3d& d = rays.centre_ray(r, c);
      if (!caster.cast(d, seg, t)) continue;
      if (std::abs(caster.plane_distance(cam + t * d)) > band) continue;
      for (int dr = -1; dr <= 1; ++dr)
        for (int dc = -1; dc <= 1; ++dc) {
          const int rr = r + dr, cc = c + dc;
          if (rr >= 0 && rr < roi.height && cc >= 0 && cc < roi.width)
            near.at<std::uint8_t>(rr, cc) = 1;
        }
    }
  Stream noise(s.noise_seed);
  cv::Mat out(roi.height, roi.width, CV_8UC1);
  for (int r = 0; r < roi.height; ++r)
    for (int c = 0; c < roi.width; ++c) {
      double laser = 0.0;
      if (near.at<std::uint8_t>(r, c)) {
        for (int sr = 0; sr < n; ++sr)
          for (int sc = 0; sc < n; ++sc) laser += caster.light(cam, rays.ray(r, c, sr, sc));
        laser /= n * n;
      }
      const double speckle =
          s.speckle_sigma > 0.0
              ? std::exp(s.speckle_sigma * noise.normal() - 0.5 * s.speckle_sigma * s.speckle_sigma)
              : 1.0;
      const double read = s.read_noise > 0.0 ? s.read_noise * noise.normal() : 0.0;
      const double v =
          s.background + s.background_ramp * c / roi.width + s.peak * laser * speckle + read;
      out.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(std::clamp(std::round(v), 0.0, 255.0));
    }
  return out;
}

Eigen::Vector3d seam_point_S(const Scene& s) {
  const sim::SeamFeature2 f = sim::seam_feature_W(s.workpiece);
  return s.T_S_W * Eigen::Vector3d(0.0, f.point_yz.x(), f.point_yz.y());
}

}  // namespace seamtrack::vision::xrender
