// The renderer: exact section of the workpiece by the laser plane, per-column
// root finding on the camera model, analytic pixel-area integration of the
// stripe, artefacts, quantisation. See render.hpp for the contract.
#include "seamtrack/sim/render.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "render_internal.hpp"

namespace seamtrack::sim {

namespace detail {

const std::array<float, 65536>& normal_table() {
  static const std::array<float, 65536> table = [] {
    std::array<float, 65536> t{};
    for (std::size_t k = 0; k < t.size(); ++k) {
      const double p = (static_cast<double>(k) + 0.5) / 65536.0;
      // Safeguarded Newton on Phi(x) = p: a Newton step that leaves the
      // bracket [lo, hi] is replaced by bisection (plain Newton diverges in
      // the tails, where the density is tiny).
      double lo = -10.0, hi = 10.0;
      double x = std::log(p / (1.0 - p)) / 1.702;  // logistic first guess
      for (int it = 0; it < 200; ++it) {
        const double cdf = 0.5 * std::erfc(-x / std::sqrt(2.0));
        const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2.0 * 3.14159265358979323846);
        if (cdf < p) {
          lo = x;
        } else {
          hi = x;
        }
        double next = x - (cdf - p) / pdf;
        if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
        const double step = std::abs(next - x);
        x = next;
        if (step < 1e-13 || hi - lo < 1e-13) break;
      }
      t[k] = static_cast<float>(x);
    }
    return t;
  }();
  return table;
}

}  // namespace detail

namespace {

using detail::mix64;
using detail::mix_seed;
using detail::SplitMix;

constexpr int kMaxHitsPerColumn = 6;
constexpr double kRootTolPx = 1e-10;  // |u - c| at a root
constexpr int kRootMaxIterations = 80;
constexpr double kPieceMaxPx = 16.0;   // longest projected piece searched at once
constexpr int kEdgeBisections = 16;    // a face's end within a column: to 1/65536 px
constexpr double kSpillReachPx = 1.5;  // a face's end this near a column may cover part of it
// Two hits of one column closer than this many sigmas, of about one width,
// are one stripe in the truth (two faces meeting inside the column); a
// narrow peak on a wide smear (a plate's edge beside a wall seen at a
// grazing angle) is two.
constexpr double kOverlapSigmas = 1.0;
constexpr double kOverlapSigmaRatio = 2.0;
constexpr double kWindowSigmas = 5.0;  // stripe rows rendered each side of the centre
constexpr double kMaxSigmaPx = 40.0;
constexpr double kSlopeStepMm = 1e-3;      // for the local image slope and sigma
constexpr double kCurvedFaceStepMm = 0.5;  // subdivision of faces swept along a curved path
// Rolling readout on a curved path: the section is solved exactly at every
// kCurvedKnotColumns-th column (and the last) and interpolated linearly in
// time between (same structure only; else solved exactly). The section moves
// smoothly with the pose, so the error is second order: 3.4e-3 px at most
// for a V-groove in a 5 mm bend at 250 mm/s, full-frame readout
// (RenderCurved.RollingReadoutOnABendMatchesPerColumnStaticRenders; 0.3 px
// with one interval over the whole frame). A solved section costs ~0.15 ms,
// an interpolated one ~1 us.
constexpr int kCurvedKnotColumns = 32;
constexpr double kOcclusionEps = 1e-9;  // relative, along an occlusion test segment
constexpr double kSqrt2 = 1.41421356237309504880;
constexpr double kSqrt2Pi = 2.50662827463100050242;

// Stream ids mixed into the seeds so that equal user seeds of two artefacts
// still give independent noise.
enum Stream : std::uint64_t {
  kStreamRead = 1,
  kStreamShot,
  kStreamSpeckle,
  kStreamBackground,
  kStreamGhost,
  kStreamSpatter,
  kStreamDropout
};

// The standard normal CDF Phi and its antiderivative x Phi(x) + phi(x),
// sharing one exp: Phi from Abramowitz & Stegun 7.1.26 for erf (absolute
// error below 1.5e-7, far below one grey level at 12 bit).
struct PhiPair {
  double cdf;
  double pdf;
};
inline PhiPair phi_pair(double x) {
  const double ax = std::abs(x) / kSqrt2;
  const double e = std::exp(-ax * ax);  // exp(-x^2 / 2)
  const double t = 1.0 / (1.0 + 0.3275911 * ax);
  const double poly =
      t *
      (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
  const double erf_ax = 1.0 - poly * e;
  return {x >= 0.0 ? 0.5 * (1.0 + erf_ax) : 0.5 * (1.0 - erf_ax), e / kSqrt2Pi};
}
inline double phi_cdf(double x) {
  return phi_pair(x).cdf;
}
// Antiderivative of Phi.
inline double phi_int(double x) {
  const PhiPair p = phi_pair(x);
  return x * p.cdf + p.pdf;
}

struct SectionPoint {
  Eigen::Vector3d p_S;
  Eigen::Vector2d yz;  // the cross-section point it came from, in W
};

struct SectionSeg {
  int a = 0, b = 0;           // indices into points
  Eigen::Vector2d n_yz;       // outward face normal in W
  Eigen::Vector3d n_S;        // outward face normal in S
  Eigen::Vector2d laser_yz;   // laser source in the W used for the tests
  Eigen::Vector2d camera_yz;  // camera centre, same
};

struct Section {
  std::vector<SectionPoint> points;
  std::vector<SectionSeg> segs;
  std::vector<int> chain_start;  // first point index of each chain (+ end)
};

struct Hit {
  double row = 0.0;        // full-frame
  double slope = 0.0;      // dv/du of the stripe, px/px
  double sigma_px = 1.0;   // along the column
  double amplitude = 0.0;  // continuous peak, fs, before dropouts
  double coverage = 1.0;   // fraction of the column's width the face covers
  Eigen::Vector3d p_S = Eigen::Vector3d::Zero();
};

struct ColumnHits {
  int count = 0;
  std::array<Hit, kMaxHitsPerColumn> hits;
};

// 2D segment test: does the open segment (p, q) (excluding a tiny stretch at
// q) cross the closed segment [a, b]?
bool segments_cross(const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& a,
                    const Eigen::Vector2d& b) {
  const Eigen::Vector2d r = q - p, s = b - a;
  const double den = r.x() * s.y() - r.y() * s.x();
  if (std::abs(den) < 1e-300) return false;  // parallel: grazing, not blocking
  const Eigen::Vector2d ap = a - p;
  const double t = (ap.x() * s.y() - ap.y() * s.x()) / den;  // along p -> q
  const double u = (ap.x() * r.y() - ap.y() * r.x()) / den;  // along a -> b
  return t > kOcclusionEps && t < 1.0 - kOcclusionEps && u >= 0.0 && u <= 1.0;
}

}  // namespace

// ------------------------------------------------------------------ Impl ---

struct Renderer::Impl {
  SensorModel sensor;
  Scenario sc;
  Transform T_K_S;
  Roi roi;
  int type = CV_8UC1;
  double max_value = 255.0;
  CrossSection xs;
  SeamFeature2 seam2;
  Eigen::Vector3d laser_origin_S;  // on the laser plane
  Eigen::Vector3d camera_S;

  // Per-frame scratch, sized once.
  std::vector<ColumnHits> columns;    // per ROI column
  std::vector<float> signal;          // ROI, row-major, fs, laser light + spatter
  std::vector<float> bg_col, bg_row;  // background gradients per column / row
  std::vector<std::vector<float>> glow_u, glow_v;
  std::size_t glow_count_ = 0;            // glows in use this frame
  std::vector<float> bloom_col;           // one column, for blooming
  Section moving_seam_section;            // moving: section at the seam's pose
  const SensorPoseFn* pose_fn = nullptr;  // moving: during render_moving only  // separable glows
  std::vector<double> dropout_factor;     // per ROI column
  Section section;                        // scratch for one pose
  Section knot_a, knot_b;                 // moving, curved path: solved sections
  std::vector<Transform> column_T_B_S;    // moving: pose per ROI column
  std::vector<double> column_t_ns;

  Impl(const SensorModel& s, const Scenario& scenario) : sensor(s), sc(scenario) {
    validate_scenario(sensor, sc, sc.name.empty() ? "scenario" : sc.name);
    T_K_S = sensor.T_S_K.inverse();
    roi = sc.options.roi ? *sc.options.roi : sensor.roi;
    type = sc.options.bit_depth == 8 ? CV_8UC1 : CV_16UC1;
    max_value = static_cast<double>((1 << sc.options.bit_depth) - 1);
    xs = cross_section(sc.workpiece);
    seam2 = seam_feature_W(sc.workpiece);
    const LaserPlane& lp = sensor.laser_plane_S;
    const Eigen::Vector3d o = sc.options.stripe.laser_origin_S_mm;
    laser_origin_S = o - (lp.n_S.dot(o) - lp.d_mm) * lp.n_S;
    camera_S = sensor.camera_centre_S();
    size_buffers();
    (void)detail::normal_table();  // build the table now, not in the first frame
  }

  void size_buffers() {
    columns.resize(static_cast<std::size_t>(roi.width));
    signal.assign(static_cast<std::size_t>(roi.width) * static_cast<std::size_t>(roi.height), 0.0f);
    glow_u.clear();
    glow_v.clear();
    bg_col.assign(static_cast<std::size_t>(roi.width), 0.0f);
    bg_row.assign(static_cast<std::size_t>(roi.height), 0.0f);
    dropout_factor.assign(static_cast<std::size_t>(roi.width), 1.0);
    column_T_B_S.resize(static_cast<std::size_t>(roi.width));
    column_t_ns.resize(static_cast<std::size_t>(roi.width));
  }

  // ---------------------------------------------------------- geometry ---

  // Section of the workpiece by the laser plane for one sensor pose.
  void build_section(const Transform& T_B_S, Section& out) const {
    out.points.clear();
    out.segs.clear();
    out.chain_start.clear();
    const Transform T_S_B = T_B_S.inverse();
    if (!sc.placement.path) {
      const Transform T_S_W = T_S_B * sc.placement.T_B_W;
      const Transform T_W_S = T_S_W.inverse();
      const Eigen::Vector3d X_S = T_S_W.linear().col(0);
      const LaserPlane& lp = sensor.laser_plane_S;
      const double den = lp.n_S.dot(X_S);
      const Eigen::Vector3d L_W = T_W_S * laser_origin_S;
      const Eigen::Vector3d C_W = T_W_S * camera_S;
      if (std::abs(den) < 1e-9) return;  // seam parallel to the laser plane: no section
      for (const FaceChain& chain : xs.chains) {
        const int first = static_cast<int>(out.points.size());
        out.chain_start.push_back(first);
        for (const Eigen::Vector2d& yz : chain.points_yz) {
          const Eigen::Vector3d P = T_S_W * Eigen::Vector3d(0.0, yz.x(), yz.y());
          const double t = (lp.d_mm - lp.n_S.dot(P)) / den;
          out.points.push_back({P + t * X_S, yz});
        }
        for (int i = first; i + 1 < static_cast<int>(out.points.size()); ++i) {
          SectionSeg seg;
          seg.a = i;
          seg.b = i + 1;
          const Eigen::Vector2d d = (out.points[static_cast<std::size_t>(i + 1)].yz -
                                     out.points[static_cast<std::size_t>(i)].yz)
                                        .normalized();
          seg.n_yz = {d.y(), -d.x()};
          seg.n_S = T_S_W.linear() * Eigen::Vector3d(0.0, seg.n_yz.x(), seg.n_yz.y());
          seg.laser_yz = L_W.tail<2>();
          seg.camera_yz = C_W.tail<2>();
          out.segs.push_back(seg);
        }
      }
      out.chain_start.push_back(static_cast<int>(out.points.size()));
      return;
    }
    build_curved_section(T_S_B, out);
  }

  // Curved seam path: every cross-section point sweeps a chain of lines and
  // arcs (offset curves of the path) whose crossings with the laser plane
  // are solved in closed form; faces are subdivided (the section of a swept
  // face is a curve).
  struct PathRoot {
    bool ok = false;
    double s = 0.0;
  };

  PathRoot path_root(const Eigen::Vector2d& yz, const Eigen::Vector3d& n_P, double d_P,
                     const Eigen::Vector3d& sensor_P, std::optional<double> near_s) const {
    const SeamPath& path = *sc.placement.path;
    PathRoot best;
    double best_cost = std::numeric_limits<double>::infinity();
    auto consider = [&](double s) {
      const Transform T = path.T_B_P().inverse() * path.T_B_W(s);  // T_P_W(s)
      const Eigen::Vector3d q = T * Eigen::Vector3d(0.0, yz.x(), yz.y());
      const double cost = near_s ? std::abs(s - *near_s) : (q - sensor_P).norm();
      if (cost < best_cost) {
        best_cost = cost;
        best = {true, s};
      }
    };
    // Straight continuations before the start and after the end, and the pieces.
    const auto& pieces = path.pieces();
    double s0 = 0.0;
    Eigen::Vector3d state(0.0, 0.0, 0.0);
    auto line_root = [&](const Eigen::Vector3d& st, double s_start, double lo, double hi) {
      const double h = st.z();
      const Eigen::Vector3d base(st.x() - yz.x() * std::sin(h), st.y() + yz.x() * std::cos(h),
                                 yz.y());
      const Eigen::Vector3d dir(std::cos(h), std::sin(h), 0.0);
      const double den = n_P.dot(dir);
      if (std::abs(den) < 1e-12) return;
      const double sig = (d_P - n_P.dot(base)) / den;
      if (sig >= lo && sig <= hi) consider(s_start + sig);
    };
    line_root(state, 0.0, -1e9, 0.0);
    for (const PathPiece& p : pieces) {
      const double h = state.z();
      if (p.radius_mm == 0.0) {
        line_root(state, s0, 0.0, p.length_mm);
        state += Eigen::Vector3d(p.length_mm * std::cos(h), p.length_mm * std::sin(h), 0.0);
      } else {
        const double R = p.radius_mm, phi_end = p.length_mm / R;
        const Eigen::Vector2d c = state.head<2>() + R * Eigen::Vector2d(-std::sin(h), std::cos(h));
        const double rho = R - yz.x();
        // n_x (c_x + rho sin th) + n_y (c_y - rho cos th) + n_z z = d
        const double A = rho * n_P.x(), B = -rho * n_P.y();
        const double K = d_P - n_P.x() * c.x() - n_P.y() * c.y() - n_P.z() * yz.y();
        const double amp = std::hypot(A, B);
        if (amp > 1e-12 && std::abs(K) <= amp) {
          const double base_th = std::atan2(A, B);
          const double off = std::acos(std::clamp(K / amp, -1.0, 1.0));
          for (double th : {base_th + off, base_th - off}) {
            // A sin th + B cos th = amp cos(th - base_th) = K.
            double phi = th - h;
            // Bring phi into the piece's range (sign of R) modulo 2 pi.
            const double two_pi = 2.0 * 3.14159265358979323846;
            if (phi_end > 0) {
              phi = std::fmod(phi, two_pi);
              if (phi < 0) phi += two_pi;
              if (phi <= phi_end + 1e-12) consider(s0 + R * phi);
            } else {
              phi = std::fmod(phi, two_pi);
              if (phi > 0) phi -= two_pi;
              if (phi >= phi_end - 1e-12) consider(s0 + R * phi);
            }
          }
        }
        state.head<2>() = c + R * Eigen::Vector2d(std::sin(h + phi_end), -std::cos(h + phi_end));
        state.z() = h + phi_end;
      }
      s0 += p.length_mm;
    }
    line_root(state, s0, 0.0, 1e9);
    return best;
  }

  void build_curved_section(const Transform& T_S_B, Section& out) const {
    const SeamPath& path = *sc.placement.path;
    const LaserPlane& lp = sensor.laser_plane_S;
    const Transform T_P_S = path.T_B_P().inverse() * T_S_B.inverse();
    const Eigen::Vector3d n_P = T_P_S.linear() * lp.n_S;
    const double d_P = lp.d_mm + n_P.dot(T_P_S.translation());
    const Eigen::Vector3d sensor_P = T_P_S.translation();
    const PathRoot seam_root = path_root(seam2.point_yz, n_P, d_P, sensor_P, std::nullopt);
    if (!seam_root.ok) return;
    const Transform T_S_P = T_P_S.inverse();
    for (const FaceChain& chain : xs.chains) {
      const int first = static_cast<int>(out.points.size());
      out.chain_start.push_back(first);
      std::vector<double> s_of;
      for (std::size_t i = 0; i + 1 < chain.points_yz.size(); ++i) {
        const Eigen::Vector2d a = chain.points_yz[i], b = chain.points_yz[i + 1];
        const int n =
            std::clamp(static_cast<int>(std::ceil((b - a).norm() / kCurvedFaceStepMm)), 1, 256);
        const int k0 = (i == 0) ? 0 : 1;
        for (int k = k0; k <= n; ++k) {
          const Eigen::Vector2d yz = a + (b - a) * (static_cast<double>(k) / n);
          const PathRoot r = path_root(yz, n_P, d_P, sensor_P, seam_root.s);
          if (!r.ok) continue;
          const Transform T_P_W = path.T_B_P().inverse() * path.T_B_W(r.s);
          Eigen::Vector3d p_S = T_S_P * (T_P_W * Eigen::Vector3d(0.0, yz.x(), yz.y()));
          // Polish onto the plane (closed form is exact up to rounding).
          p_S -= (lp.n_S.dot(p_S) - lp.d_mm) * lp.n_S;
          out.points.push_back({p_S, yz});
          s_of.push_back(r.s);
        }
      }
      for (int i = first; i + 1 < static_cast<int>(out.points.size()); ++i) {
        const auto& pa = out.points[static_cast<std::size_t>(i)];
        const auto& pb = out.points[static_cast<std::size_t>(i + 1)];
        if ((pb.yz - pa.yz).norm() < 1e-12) continue;
        SectionSeg seg;
        seg.a = i;
        seg.b = i + 1;
        const Eigen::Vector2d d = (pb.yz - pa.yz).normalized();
        seg.n_yz = {d.y(), -d.x()};
        const double s_mid = 0.5 * (s_of[static_cast<std::size_t>(i - first)] +
                                    s_of[static_cast<std::size_t>(i + 1 - first)]);
        const Transform T_S_W = T_S_P * (path.T_B_P().inverse() * path.T_B_W(s_mid));
        const Transform T_W_S = T_S_W.inverse();
        seg.n_S = T_S_W.linear() * Eigen::Vector3d(0.0, seg.n_yz.x(), seg.n_yz.y());
        seg.laser_yz = (T_W_S * laser_origin_S).tail<2>();
        seg.camera_yz = (T_W_S * camera_S).tail<2>();
        out.segs.push_back(seg);
      }
    }
    out.chain_start.push_back(static_cast<int>(out.points.size()));
  }

  bool project(const Eigen::Vector3d& p_S, Eigen::Vector2d& uv) const {
    const auto r = sensor.project_K(T_K_S * p_S);
    if (!r) return false;
    uv = *r;
    return true;
  }

  // Is the cross-section point yz (on face seg) lit by the laser and seen by
  // the camera? Tests in the W y-z plane: the faces are prisms along x_W.
  bool lit_and_seen(const Section& s, const SectionSeg& seg, const Eigen::Vector2d& yz) const {
    if (seg.n_yz.dot(seg.laser_yz - yz) <= 0.0) return false;
    if (seg.n_yz.dot(seg.camera_yz - yz) <= 0.0) return false;
    for (const FaceChain& chain : xs.chains) {
      for (std::size_t i = 0; i + 1 < chain.points_yz.size(); ++i) {
        const Eigen::Vector2d& a = chain.points_yz[i];
        const Eigen::Vector2d& b = chain.points_yz[i + 1];
        if (segments_cross(seg.laser_yz, yz, a, b)) return false;
        if (segments_cross(seg.camera_yz, yz, a, b)) return false;
      }
    }
    (void)s;
    return true;
  }

  // Brightness factor of a lit point: Lambert on the incidence (or, on a
  // shiny face, `diffuse` whatever the incidence) + Phong; a wall's optics
  // are the workpiece's wall_optics when set.
  double brightness(const SectionSeg& seg, const Eigen::Vector3d& p_S) const {
    const SurfaceOptics& o = sc.workpiece.wall_optics && is_wall_face(seg.n_yz)
                                 ? *sc.workpiece.wall_optics
                                 : sc.workpiece.optics;
    const Eigen::Vector3d l = (laser_origin_S - p_S).normalized();
    const Eigen::Vector3d v = (camera_S - p_S).normalized();
    const Eigen::Vector3d& n = seg.n_S;
    const double cos_i = std::max(0.0, n.dot(l));
    double b = o.diffuse * (o.shiny ? (cos_i > 0.0 ? 1.0 : 0.0) : cos_i);
    if (o.specular > 0.0) {
      const Eigen::Vector3d r = 2.0 * n.dot(l) * n - l;
      b += o.specular * std::pow(std::max(0.0, r.dot(v)), o.shininess);
    }
    return b;
  }

  // Stripe sigma along the column and slope dv/du at a hit.
  void local_shape(const SectionPoint& pa, const SectionPoint& pb, const SectionSeg& seg,
                   const Eigen::Vector3d& p_S, const Eigen::Vector2d& uv, Hit& hit) const {
    const Eigen::Vector3d t1 = (pb.p_S - pa.p_S).normalized();
    Eigen::Vector2d uv1;
    hit.slope = 0.0;
    hit.sigma_px = sc.options.stripe.sigma_px;
    if (!project(p_S + kSlopeStepMm * t1, uv1)) return;
    const Eigen::Vector2d j1 = (uv1 - uv) / kSlopeStepMm;
    if (std::abs(j1.x()) > 1e-9) hit.slope = std::clamp(j1.y() / j1.x(), -50.0, 50.0);
    const double w = sc.options.stripe.laser_sigma_mm;
    if (!(w > 0.0)) {
      // sigma_px is across the stripe; along the column it is wider on a
      // sloped stripe.
      hit.sigma_px = std::min(kMaxSigmaPx,
                              sc.options.stripe.sigma_px * std::sqrt(1.0 + hit.slope * hit.slope));
      return;
    }
    const Eigen::Vector3d t2 = seg.n_S.cross(t1).normalized();
    Eigen::Vector2d uv2;
    if (!project(p_S + kSlopeStepMm * t2, uv2)) return;
    const Eigen::Vector2d j2 = (uv2 - uv) / kSlopeStepMm;
    const double ddist = t2.dot(sensor.laser_plane_S.n_S);
    double sigma_v = kMaxSigmaPx;
    if (std::abs(j1.x()) > 1e-9 && std::abs(ddist) > 1e-9) {
      const double a = -j2.x() / j1.x();
      const double dv = a * j1.y() + j2.y();
      sigma_v = std::min(kMaxSigmaPx, w * std::abs(dv / ddist));
    }
    const double blur = sc.options.stripe.blur_px;
    hit.sigma_px = std::sqrt(sigma_v * sigma_v + blur * blur);
  }

  void add_hit(int roi_col, const Hit& h) {
    ColumnHits& ch = columns[static_cast<std::size_t>(roi_col)];
    for (int i = 0; i < ch.count; ++i) {
      if (std::abs(ch.hits[static_cast<std::size_t>(i)].row - h.row) < 1e-6)
        return;  // duplicate at a vertex
    }
    if (ch.count < kMaxHitsPerColumn) ch.hits[static_cast<std::size_t>(ch.count++)] = h;
  }

  // Calls on_root(c, alpha, uv) for every root u(alpha) = c of segment
  // [pa, pb] (projected to uva, uvb) in the full-frame columns [c_lo, c_hi].
  template <class OnRoot>
  void segment_roots(const SectionPoint& pa, const SectionPoint& pb, const Eigen::Vector2d& uva,
                     const Eigen::Vector2d& uvb, int c_lo, int c_hi, OnRoot&& on_root) const {
    // The stretch [A0, A1] of the segment to search, in pieces.
    double A0 = 0.0, A1 = 1.0;
    Eigen::Vector2d uvA0 = uva, uvA1 = uvb;
    if (c_lo == c_hi && (uva.x() - c_lo) * (uvb.x() - c_lo) < 0.0) {
      // One column (rolling readout): the projection is nearly linear, so a
      // short stretch around the linear estimate brackets the root (checked;
      // else the whole segment is searched).
      const double du = uvb.x() - uva.x();
      const double a_est = (c_lo - uva.x()) / du;
      const double half = std::min(0.5, kPieceMaxPx / 4.0 / std::abs(du));
      const double b0 = std::max(0.0, a_est - half), b1 = std::min(1.0, a_est + half);
      Eigen::Vector2d uvb0, uvb1;
      if (project(pa.p_S + b0 * (pb.p_S - pa.p_S), uvb0) &&
          project(pa.p_S + b1 * (pb.p_S - pa.p_S), uvb1) &&
          (uvb0.x() - c_lo) * (uvb1.x() - c_lo) < 0.0) {
        A0 = b0;
        A1 = b1;
        uvA0 = uvb0;
        uvA1 = uvb1;
      }
    }
    const double len_px = (uvA1 - uvA0).norm();
    const int n = std::clamp(static_cast<int>(std::ceil(len_px / kPieceMaxPx)), 1, 4096);
    double a0 = A0;
    Eigen::Vector2d uv0 = uvA0;
    for (int k = 1; k <= n; ++k) {
      const double a1 = A0 + (A1 - A0) * static_cast<double>(k) / n;
      Eigen::Vector2d uv1;
      if (k == n) {
        uv1 = uvA1;
      } else if (!project(pa.p_S + a1 * (pb.p_S - pa.p_S), uv1)) {
        a0 = a1;
        continue;
      }
      const double u_min = std::min(uv0.x(), uv1.x()), u_max = std::max(uv0.x(), uv1.x());
      const int c_first = std::max(c_lo, static_cast<int>(std::ceil(u_min)));
      const int c_last = std::min(c_hi, static_cast<int>(std::ceil(u_max)) - 1);
      for (int c = c_first; c <= c_last; ++c) {
        // Root of u(alpha) = c on [a0, a1] (Illinois false position).
        double lo = a0, hi = a1;
        double f_lo = uv0.x() - c, f_hi = uv1.x() - c;
        if (f_lo == 0.0 && f_hi == 0.0) continue;
        double alpha = lo;
        Eigen::Vector2d uv = uv0;
        int side = 0;
        bool ok = false;
        for (int it = 0; it < kRootMaxIterations; ++it) {
          alpha = (f_hi == f_lo) ? 0.5 * (lo + hi) : (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
          if (!project(pa.p_S + alpha * (pb.p_S - pa.p_S), uv)) break;
          const double f = uv.x() - c;
          if (std::abs(f) < kRootTolPx) {
            ok = true;
            break;
          }
          if ((f < 0) == (f_lo < 0)) {
            lo = alpha;
            f_lo = f;
            if (side == -1) f_hi *= 0.5;
            side = -1;
          } else {
            hi = alpha;
            f_hi = f;
            if (side == 1) f_lo *= 0.5;
            side = 1;
          }
          if (hi - lo < 1e-16) {
            ok = std::abs(f) < 1e-7;
            break;
          }
        }
        if (ok) on_root(c, alpha, uv);
      }
      a0 = a1;
      uv0 = uv1;
    }
  }

  // The stripe of the part of face seg around alpha (a point lit and seen)
  // that covers `coverage` (0..1) of column c's width: added to c's hits.
  void add_face_hit(const Section& s, const SectionSeg& seg, int c, double alpha,
                    const Eigen::Vector2d* uv_known, double coverage) {
    const SectionPoint& pa = s.points[static_cast<std::size_t>(seg.a)];
    const SectionPoint& pb = s.points[static_cast<std::size_t>(seg.b)];
    const Eigen::Vector3d p_S = pa.p_S + alpha * (pb.p_S - pa.p_S);
    Eigen::Vector2d uv;
    if (uv_known) {
      uv = *uv_known;
    } else if (!project(p_S, uv)) {
      return;
    }
    const double v_min = roi.y - 0.5 - kWindowSigmas * kMaxSigmaPx;
    const double v_max = roi.y + roi.height - 0.5 + kWindowSigmas * kMaxSigmaPx;
    if (uv.y() < v_min || uv.y() > v_max) return;
    Hit h;
    h.row = uv.y();
    h.p_S = p_S;
    h.amplitude = coverage * sc.options.stripe.peak_fs * brightness(seg, p_S);
    h.coverage = coverage;
    if (!(h.amplitude > 0.0)) return;
    local_shape(pa, pb, seg, p_S, uv, h);
    add_hit(c - roi.x, h);
  }

  // A pixel integrates its whole width. Face seg is lit and seen at column
  // c's centre (alpha_c): find where its lit and seen part ends on each side
  // within one column (bisection; u is linear in alpha over a column to far
  // below 1e-3 px), then add column c's hit for the part of its width that
  // the face covers (at that part's middle, amplitude scaled by its
  // fraction) if c lies in [c_lo, c_hi], and the part of a neighbour's width
  // that the face covers where the neighbour's centre does not see it.
  void add_column_hits(const Section& s, const SectionSeg& seg, const Eigen::Vector2d& uva,
                       const Eigen::Vector2d& uvb, int c, double alpha_c,
                       const Eigen::Vector2d& uv_c, int c_lo, int c_hi) {
    const SectionPoint& pa = s.points[static_cast<std::size_t>(seg.a)];
    const SectionPoint& pb = s.points[static_cast<std::size_t>(seg.b)];
    // du/dalpha at the root.
    Eigen::Vector2d uv_d;
    const double du_est = uvb.x() - uva.x();
    double du_dalpha = du_est;
    if (std::abs(du_est) > 1e-12) {
      const double h = 0.01 / std::abs(du_est);  // about 0.01 px
      const double a2 = alpha_c + (alpha_c + h <= 1.0 ? h : -h);
      if (project(pa.p_S + a2 * (pb.p_S - pa.p_S), uv_d) && std::abs(uv_d.x() - uv_c.x()) > 1e-9)
        du_dalpha = (uv_d.x() - uv_c.x()) / (a2 - alpha_c);
    }
    const bool in_range = c >= c_lo && c <= c_hi;
    if (!(std::abs(du_dalpha) > 1e-9)) {
      if (in_range) add_face_hit(s, seg, c, alpha_c, &uv_c, 1.0);
      return;
    }
    const auto alpha_at = [&](double u) { return alpha_c + (u - uv_c.x()) / du_dalpha; };
    const auto visible = [&](double u) {
      const double a = alpha_at(u);
      if (a < 0.0 || a > 1.0) return false;
      return lit_and_seen(s, seg, pa.yz + a * (pb.yz - pa.yz));
    };
    // reach[0]: columns the face reaches towards c - 1, reach[1]: towards
    // c + 1; 1 means it is still seen at the neighbour's centre.
    double reach[2] = {1.0, 1.0};
    for (int side = 0; side < 2; ++side) {
      const double d = side == 0 ? -1.0 : 1.0;
      if (visible(c + d)) continue;
      double lo = 0.0, hi = 1.0;
      for (int it = 0; it < kEdgeBisections; ++it) {
        const double mid = 0.5 * (lo + hi);
        (visible(c + d * mid) ? lo : hi) = mid;
      }
      reach[side] = lo;
    }
    if (in_range) {
      const double left = std::min(reach[0], 0.5), right = std::min(reach[1], 0.5);
      if (left == 0.5 && right == 0.5) {
        add_face_hit(s, seg, c, alpha_c, &uv_c, 1.0);
      } else if (left + right > 0.0) {
        add_face_hit(s, seg, c, alpha_at(c + 0.5 * (right - left)), nullptr, left + right);
      }
    }
    for (int side = 0; side < 2; ++side) {
      const int nb = c + (side == 0 ? -1 : 1);
      if (reach[side] >= 1.0 || reach[side] <= 0.5 || nb < c_lo || nb > c_hi) continue;
      const double d = side == 0 ? -1.0 : 1.0;
      const double spill = reach[side] - 0.5;
      add_face_hit(s, seg, nb, alpha_at(c + d * (0.5 + 0.5 * spill)), nullptr, spill);
    }
  }

  // Whether some point of face seg faces both the laser and the camera
  // (false: a face turned away, e.g. a plate's underside, shows nowhere).
  static bool may_face_light_and_camera(const SectionSeg& seg, const SectionPoint& pa,
                                        const SectionPoint& pb) {
    const auto faces = [&](const Eigen::Vector2d& src) {
      return seg.n_yz.dot(src - pa.yz) > 0.0 || seg.n_yz.dot(src - pb.yz) > 0.0;
    };
    return faces(seg.laser_yz) && faces(seg.camera_yz);
  }

  // Finds the hits of the section in the ROI columns [c_lo, c_hi]: per
  // face, the columns whose centre sees it lit, and the columns it covers
  // in part at the ends of its lit and seen stretches (add_column_hits).
  void find_hits(const Section& s, int c_lo, int c_hi) {
    for (const SectionSeg& seg : s.segs) {
      const SectionPoint& pa = s.points[static_cast<std::size_t>(seg.a)];
      const SectionPoint& pb = s.points[static_cast<std::size_t>(seg.b)];
      Eigen::Vector2d uva, uvb;
      if (!project(pa.p_S, uva) || !project(pb.p_S, uvb)) continue;
      if (c_lo == c_hi) {
        // One column (rolling readout): skip segments that cannot reach it.
        const double pad = 2.0 + 0.05 * std::abs(uvb.x() - uva.x());
        if (c_lo < std::min(uva.x(), uvb.x()) - pad || c_lo > std::max(uva.x(), uvb.x()) + pad)
          continue;
      }
      bool seen_at_centre = false;
      double hidden_alpha = -1.0;  // a root at c_lo that is not lit and seen
      Eigen::Vector2d hidden_uv;
      const auto on_root = [&](int c, double alpha, const Eigen::Vector2d& uv) {
        if (!lit_and_seen(s, seg, pa.yz + alpha * (pb.yz - pa.yz))) {
          hidden_alpha = alpha;
          hidden_uv = uv;
          return;
        }
        if (c >= c_lo && c <= c_hi) seen_at_centre = true;
        add_column_hits(s, seg, uva, uvb, c, alpha, uv, c_lo, c_hi);
      };
      if (c_lo < c_hi) {
        // One column more each side: a face seen at the centre of column
        // c_lo - 1 may cover part of column c_lo.
        segment_roots(pa, pb, uva, uvb, c_lo - 1, c_hi + 1, on_root);
      } else {
        segment_roots(pa, pb, uva, uvb, c_lo, c_lo, on_root);
        // Column c_lo's centre does not see this face: it may still cover
        // part of the column, from a neighbour's centre on.
        if (!seen_at_centre && may_face_light_and_camera(seg, pa, pb)) {
          for (const int nb : {c_lo - 1, c_lo + 1}) {
            if (hidden_alpha >= 0.0) {
              // The face spans the column but is hidden at its centre: only
              // a neighbour whose centre sees it (linear in alpha over a
              // column) can cover part of the column.
              const double du = uvb.x() - uva.x();
              if (!(std::abs(du) > 1e-12)) continue;
              const double a = hidden_alpha + (nb - hidden_uv.x()) / du;
              if (a < 0.0 || a > 1.0 || !lit_and_seen(s, seg, pa.yz + a * (pb.yz - pa.yz)))
                continue;
            } else if (std::min(std::abs(uva.x() - c_lo), std::abs(uvb.x() - c_lo)) >
                       kSpillReachPx) {
              continue;  // no root here and no end near: nothing to spill
            }
            segment_roots(pa, pb, uva, uvb, nb, nb, on_root);
          }
        }
      }
    }
  }

  // ------------------------------------------------------------- seam ---

  // The seam truth for one pose (no visibility yet).
  mutable double seam_edge_span_px = 0.0;  // columns between the seam's two edges

  void seam_at_pose(const Transform& T_B_S, SeamTruth& st, const Section& s) const {
    (void)s;
    const Transform T_S_B = T_B_S.inverse();
    Transform T_S_W;
    if (!sc.placement.path) {
      T_S_W = T_S_B * sc.placement.T_B_W;
    } else {
      const SeamPath& path = *sc.placement.path;
      const LaserPlane& lp = sensor.laser_plane_S;
      const Transform T_P_S = path.T_B_P().inverse() * T_B_S;
      const Eigen::Vector3d n_P = T_P_S.linear() * lp.n_S;
      const double d_P = lp.d_mm + n_P.dot(T_P_S.translation());
      const PathRoot r = path_root(seam2.point_yz, n_P, d_P, T_P_S.translation(), std::nullopt);
      if (!r.ok) throw std::runtime_error("render: the seam path does not cross the laser plane");
      T_S_W = T_S_B * path.T_B_W(r.s);
    }
    const LaserPlane& lp = sensor.laser_plane_S;
    const Eigen::Vector3d X_S = T_S_W.linear().col(0);
    const double den = lp.n_S.dot(X_S);
    auto on_plane = [&](const Eigen::Vector2d& yz) {
      const Eigen::Vector3d P = T_S_W * Eigen::Vector3d(0.0, yz.x(), yz.y());
      return Eigen::Vector3d(P + ((lp.d_mm - lp.n_S.dot(P)) / den) * X_S);
    };
    st.p_S_mm = on_plane(seam2.point_yz);
    // alpha: the normals of the defining section lines, projected into S's
    // y-z plane, normalised and bisected.
    auto proj = [&](const Eigen::Vector2d& n_yz) {
      const Eigen::Vector3d n = T_S_W.linear() * Eigen::Vector3d(0.0, n_yz.x(), n_yz.y());
      return Eigen::Vector2d(n.y(), n.z()).normalized();
    };
    const Eigen::Vector2d nb =
        (proj(seam2.face_normal_a_yz) + proj(seam2.face_normal_b_yz)).normalized();
    st.alpha_rad = std::atan2(nb.x(), -nb.y());
    st.gap_mm = seam2.gap_mm;
    st.mismatch_mm = seam2.mismatch_mm;
    st.width_mm = seam2.width_mm;
    const Eigen::Vector3d e_plus = on_plane(seam2.edge_plus_yz),
                          e_minus = on_plane(seam2.edge_minus_yz);
    st.mismatch_z_S_mm = e_plus.z() - e_minus.z();
    Eigen::Vector2d uv(std::nan(""), std::nan("")), uv_p = uv, uv_m = uv;
    project(st.p_S_mm, uv);
    project(e_plus, uv_p);
    project(e_minus, uv_m);
    seam_edge_span_px = std::abs(uv_p.x() - uv_m.x());
    st.column = uv.x();
    st.row = uv.y();
  }

  // ------------------------------------------------------------ render ---

  void clear_frame() {
    for (ColumnHits& c : columns) c.count = 0;
    std::fill(signal.begin(), signal.end(), 0.0f);
  }

  void build_dropouts(double seam_column) {
    std::fill(dropout_factor.begin(), dropout_factor.end(), 1.0);
    const Dropouts& d = sc.options.artefacts.dropouts;
    if (!d.enabled) return;
    auto apply = [&](double first, double last, double factor) {
      const int a = std::max(0, static_cast<int>(std::ceil(first)) - roi.x);
      const int b = std::min(roi.width - 1, static_cast<int>(std::floor(last)) - roi.x);
      for (int c = a; c <= b; ++c) {
        auto& f = dropout_factor[static_cast<std::size_t>(c)];
        f = std::min(f, factor);
      }
    };
    for (const DropoutSpan& s : d.spans) apply(s.first_column, s.last_column, s.factor);
    SplitMix rng(mix_seed(d.seed, sc.options.frame_index, kStreamDropout));
    for (int i = 0; i < d.random_count; ++i) {
      const double len = d.length_px * rng.uniform(0.5, 1.5);
      const double start = roi.x + rng.uniform(0.0, std::max(1.0, roi.width - len));
      apply(start, start + len, d.factor);
    }
    if (d.at_seam && std::isfinite(seam_column)) {
      apply(seam_column - 0.5 * d.seam_length_px, seam_column + 0.5 * d.seam_length_px, d.factor);
    }
  }

  void build_background() {
    const Background& b = sc.options.artefacts.background;
    std::fill(bg_col.begin(), bg_col.end(), 0.0f);
    std::fill(bg_row.begin(), bg_row.end(), 0.0f);
    glow_count_ = 0;
    if (!b.enabled) return;
    const double wu = std::max(1, sensor.image.width - 1),
                 wv = std::max(1, sensor.image.height - 1);
    for (int c = 0; c < roi.width; ++c) {
      bg_col[static_cast<std::size_t>(c)] =
          static_cast<float>(b.level_fs + b.gradient_u_fs * (roi.x + c) / wu);
    }
    for (int r = 0; r < roi.height; ++r) {
      bg_row[static_cast<std::size_t>(r)] = static_cast<float>(b.gradient_v_fs * (roi.y + r) / wv);
    }
    if (b.glow_fs > 0.0 && b.glow_count > 0) {
      SplitMix rng(mix_seed(b.seed, sc.options.frame_index, kStreamBackground));
      for (int g = 0; g < b.glow_count; ++g) {
        const double cu = rng.uniform(0.0, sensor.image.width),
                     cv = rng.uniform(0.0, sensor.image.height);
        const double rad = b.glow_radius_px * rng.uniform(0.6, 1.4);
        const double amp = b.glow_fs * rng.uniform(0.5, 1.0);
        // Reused rows: no allocation after the first frame.
        if (glow_u.size() <= static_cast<std::size_t>(g)) {
          glow_u.emplace_back(static_cast<std::size_t>(roi.width));
          glow_v.emplace_back(static_cast<std::size_t>(roi.height));
        }
        std::vector<float>& gu = glow_u[static_cast<std::size_t>(g)];
        std::vector<float>& gv = glow_v[static_cast<std::size_t>(g)];
        for (int c = 0; c < roi.width; ++c) {
          const double x = (roi.x + c - cu) / rad;
          gu[static_cast<std::size_t>(c)] = static_cast<float>(amp * std::exp(-0.5 * x * x));
        }
        for (int r = 0; r < roi.height; ++r) {
          const double y = (roi.y + r - cv) / rad;
          gv[static_cast<std::size_t>(r)] = static_cast<float>(std::exp(-0.5 * y * y));
        }
        ++glow_count_;
      }
    }
  }

  float background_at(int c, int r) const {
    float v = bg_col[static_cast<std::size_t>(c)] + bg_row[static_cast<std::size_t>(r)];
    for (std::size_t g = 0; g < glow_count_; ++g) {
      v += glow_u[g][static_cast<std::size_t>(c)] * glow_v[g][static_cast<std::size_t>(r)];
    }
    return v;
  }

  // Speckle factor at a full-frame pixel: bilinear interpolation of a random
  // grid (spacing grain_px), mean 1.
  double speckle_at(int u, int v, std::uint64_t seed) const {
    const Speckle& sp = sc.options.artefacts.speckle;
    const double g = std::max(0.5, sp.grain_px);
    const double x = u / g, y = v / g;
    const double fx = std::floor(x), fy = std::floor(y);
    const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
    const auto& tab = detail::normal_table();
    auto node = [&](std::int64_t i, std::int64_t j) {
      const std::uint64_t h = mix64(seed ^ (static_cast<std::uint64_t>(i) * 0x9E3779B97F4A7C15ULL) ^
                                    (static_cast<std::uint64_t>(j) * 0xC2B2AE3D27D4EB4FULL));
      return static_cast<double>(tab[h >> 48]);
    };
    const double tx = x - fx, ty = y - fy;
    const double n = (1 - tx) * (1 - ty) * node(ix, iy) + tx * (1 - ty) * node(ix + 1, iy) +
                     (1 - tx) * ty * node(ix, iy + 1) + tx * ty * node(ix + 1, iy + 1);
    // Bilinear interpolation of unit normals has a mean variance of (2/3)^2.
    return std::max(0.0, 1.0 + sp.contrast * 1.5 * n);
  }

  // Adds one Gaussian stripe sample to ROI column cc.
  void raster_stripe(int cc, double row_full, double slope, double sigma, double amp,
                     std::uint64_t speckle_seed) {
    if (!(amp > 0.0) || !(sigma > 0.0)) return;
    const double rr = row_full - roi.y;
    const double h = 0.5 * std::abs(slope);
    const double reach = kWindowSigmas * sigma + h + 1.0;
    const int r0 = std::max(0, static_cast<int>(std::floor(rr - reach)));
    const int r1 = std::min(roi.height - 1, static_cast<int>(std::ceil(rr + reach)));
    if (r0 > r1) return;
    const double scale = amp * sigma * kSqrt2Pi;
    const bool sloped = h > 1e-3;
    // Mean over the pixel's width of Phi((b - rr - w) / sigma), w in [-h, h].
    auto F = [&](double b) {
      const double x = (b - rr) / sigma;
      if (!sloped) return phi_cdf(x);
      const double hs = h / sigma;
      return (phi_int(x + hs) - phi_int(x - hs)) / (2.0 * hs);
    };
    const bool speckle = sc.options.artefacts.speckle.enabled;
    double f_prev = F(r0 - 0.5);
    for (int r = r0; r <= r1; ++r) {
      const double f_next = F(r + 0.5);
      double val = scale * (f_next - f_prev);
      f_prev = f_next;
      if (speckle && val > 1e-5) val *= speckle_at(cc + roi.x, r + roi.y, speckle_seed);
      signal[static_cast<std::size_t>(r) * static_cast<std::size_t>(roi.width) +
             static_cast<std::size_t>(cc)] += static_cast<float>(val);
    }
  }

  void raster_columns(const SeamTruth& seam) {
    const Artefacts& art = sc.options.artefacts;
    const std::uint64_t speckle_seed =
        mix_seed(art.speckle.seed, sc.options.frame_index, kStreamSpeckle);
    const double over = art.saturation.enabled ? art.saturation.overexposure : 1.0;
    for (int cc = 0; cc < roi.width; ++cc) {
      const ColumnHits& ch = columns[static_cast<std::size_t>(cc)];
      const double f = dropout_factor[static_cast<std::size_t>(cc)];
      for (int i = 0; i < ch.count; ++i) {
        const Hit& h = ch.hits[static_cast<std::size_t>(i)];
        raster_stripe(cc, h.row, h.slope, h.sigma_px, h.amplitude * f * over, speckle_seed);
      }
    }
    const GhostReflection& g = art.ghost;
    if (g.enabled && std::isfinite(seam.column)) {
      SplitMix rng(mix_seed(g.seed, sc.options.frame_index, kStreamGhost));
      const double offset = g.offset_px * rng.uniform(0.8, 1.2);
      const double ratio = g.ratio * rng.uniform(0.8, 1.2);
      for (int cc = 0; cc < roi.width; ++cc) {
        const double c = roi.x + cc;
        if (std::abs(c - seam.column) > g.half_span_px) continue;
        const double cm = 2.0 * seam.column - c - roi.x;  // mirror, ROI-relative
        const int i0 = static_cast<int>(std::floor(cm));
        if (i0 < 0 || i0 + 1 >= roi.width) continue;
        const ColumnHits& a = columns[static_cast<std::size_t>(i0)];
        const ColumnHits& b = columns[static_cast<std::size_t>(i0 + 1)];
        if (a.count == 0 || b.count == 0) continue;
        const double t = cm - i0;
        const Hit& ha = a.hits[0];
        const Hit& hb = b.hits[0];
        const double row = (1 - t) * ha.row + t * hb.row + offset;
        raster_stripe(cc, row, -((1 - t) * ha.slope + t * hb.slope), g.sigma_scale * ha.sigma_px,
                      ratio * ha.amplitude * over, speckle_seed);
      }
    }
    if (art.saturation.enabled) bloom();
  }

  // Charge above full scale spills along the column.
  void bloom() {
    const Saturation& s = sc.options.artefacts.saturation;
    const double L = std::max(0.1, s.bloom_length_px);
    const int reach = static_cast<int>(std::ceil(4.0 * L));
    std::vector<float>& col = bloom_col;
    col.resize(static_cast<std::size_t>(roi.height));
    for (int cc = 0; cc < roi.width; ++cc) {
      if (columns[static_cast<std::size_t>(cc)].count == 0) continue;
      bool any = false;
      for (int r = 0; r < roi.height; ++r) {
        float& px = signal[static_cast<std::size_t>(r) * roi.width + cc];
        col[static_cast<std::size_t>(r)] = px;
        if (px + background_at(cc, r) > 1.0f) any = true;
      }
      if (!any) continue;
      for (int r = 0; r < roi.height; ++r) {
        const double total = col[static_cast<std::size_t>(r)] + background_at(cc, r);
        if (total <= 1.0) continue;
        const double spill = (total - 1.0) * s.bloom_fraction;
        double norm = 0.0;
        for (int k = 1; k <= reach; ++k) norm += 2.0 * std::exp(-k / L);
        for (int k = 1; k <= reach; ++k) {
          const double share = spill * std::exp(-k / L) / norm;
          if (r - k >= 0)
            signal[static_cast<std::size_t>(r - k) * roi.width + cc] += static_cast<float>(share);
          if (r + k < roi.height)
            signal[static_cast<std::size_t>(r + k) * roi.width + cc] += static_cast<float>(share);
        }
      }
    }
  }

  void raster_spatter() {
    const Spatter& sp = sc.options.artefacts.spatter;
    if (!sp.enabled) return;
    SplitMix rng(mix_seed(sp.seed, sc.options.frame_index, kStreamSpatter));
    auto add = [&](int r, int c, double v) {
      if (r < 0 || c < 0 || r >= roi.height || c >= roi.width) return;
      signal[static_cast<std::size_t>(r) * roi.width + c] += static_cast<float>(v);
    };
    for (int i = 0; i < sp.blob_count; ++i) {
      const double u = rng.uniform(0.0, roi.width), v = rng.uniform(0.0, roi.height);
      const double s = sp.blob_radius_px * rng.uniform(0.5, 1.6);
      const double amp = sp.peak_fs * rng.uniform(0.4, 1.0);
      const int reach = static_cast<int>(std::ceil(4.0 * s));
      for (int r = static_cast<int>(v) - reach; r <= static_cast<int>(v) + reach; ++r) {
        for (int c = static_cast<int>(u) - reach; c <= static_cast<int>(u) + reach; ++c) {
          const double dx = c - u, dy = r - v;
          add(r, c, amp * std::exp(-0.5 * (dx * dx + dy * dy) / (s * s)));
        }
      }
    }
    for (int i = 0; i < sp.streak_count; ++i) {
      const Eigen::Vector2d p0(rng.uniform(0.0, roi.width), rng.uniform(0.0, roi.height));
      const double ang = rng.uniform(0.0, 2.0 * 3.14159265358979323846);
      const double len = sp.streak_length_px * rng.uniform(0.4, 1.2);
      const Eigen::Vector2d p1 = p0 + len * Eigen::Vector2d(std::cos(ang), std::sin(ang));
      const double s = sp.streak_sigma_px * rng.uniform(0.7, 1.3);
      const double amp = sp.peak_fs * rng.uniform(0.3, 0.9);
      const int reach = static_cast<int>(std::ceil(4.0 * s));
      const int c0 = static_cast<int>(std::floor(std::min(p0.x(), p1.x()))) - reach;
      const int c1 = static_cast<int>(std::ceil(std::max(p0.x(), p1.x()))) + reach;
      const int rr0 = static_cast<int>(std::floor(std::min(p0.y(), p1.y()))) - reach;
      const int rr1 = static_cast<int>(std::ceil(std::max(p0.y(), p1.y()))) + reach;
      const Eigen::Vector2d d = p1 - p0;
      for (int r = std::max(0, rr0); r <= std::min(roi.height - 1, rr1); ++r) {
        for (int c = std::max(0, c0); c <= std::min(roi.width - 1, c1); ++c) {
          const Eigen::Vector2d q(c, r);
          const double t = std::clamp((q - p0).dot(d) / d.squaredNorm(), 0.0, 1.0);
          const double dist2 = (q - (p0 + t * d)).squaredNorm();
          // A particle cooling along its flight: brighter at its start.
          add(r, c, amp * (1.0 - 0.6 * t) * std::exp(-0.5 * dist2 / (s * s)));
        }
      }
    }
  }

  template <typename T>
  void compose(cv::Mat& image) {
    const Artefacts& art = sc.options.artefacts;
    const auto& tab = detail::normal_table();
    const bool shot = art.shot_noise.enabled, read = art.read_noise.enabled;
    const std::uint64_t seed_shot =
        mix_seed(art.shot_noise.seed, sc.options.frame_index, kStreamShot);
    const std::uint64_t seed_read =
        mix_seed(art.read_noise.seed, sc.options.frame_index, kStreamRead);
    const float inv_fw = shot ? static_cast<float>(1.0 / art.shot_noise.full_well_e) : 0.0f;
    const float read_sigma = static_cast<float>(art.read_noise.sigma_fs);
    const float maxv = static_cast<float>(max_value);
    const bool glows = glow_count_ > 0;
    const std::uint64_t full_w = static_cast<std::uint64_t>(sensor.image.width);
    for (int r = 0; r < roi.height; ++r) {
      T* out = image.ptr<T>(r);
      const float* sig = &signal[static_cast<std::size_t>(r) * roi.width];
      const float bgr = bg_row[static_cast<std::size_t>(r)];
      std::uint64_t h_shot = 0, h_read = 0;
      for (int c = 0; c < roi.width; ++c) {
        float v = sig[c] + bg_col[static_cast<std::size_t>(c)] + bgr;
        if (glows) {
          for (std::size_t g = 0; g < glow_count_; ++g) {
            v += glow_u[g][static_cast<std::size_t>(c)] * glow_v[g][static_cast<std::size_t>(r)];
          }
        }
        // Counter-based noise indexed by the full-frame pixel: the noise at a
        // pixel does not depend on the ROI.
        const std::uint64_t idx =
            static_cast<std::uint64_t>(r + roi.y) * full_w + static_cast<std::uint64_t>(c + roi.x);
        const unsigned lane = static_cast<unsigned>(idx & 3u);
        if (lane == 0 || c == 0) {
          if (shot) h_shot = mix64(seed_shot ^ (idx >> 2));
          if (read) h_read = mix64(seed_read ^ (idx >> 2));
        }
        if (shot) {
          const float n = tab[(h_shot >> (16 * lane)) & 0xFFFFu];
          v += std::sqrt(std::max(v, 0.0f) * inv_fw) * n;
        }
        if (read) v += read_sigma * tab[(h_read >> (16 * lane)) & 0xFFFFu];
        v = std::clamp(v, 0.0f, 1.0f) * maxv;
        out[c] = static_cast<T>(v + 0.5f);  // v >= 0: round half up
      }
    }
  }

  void prepare_image(cv::Mat& image) const {
    if (image.rows != roi.height || image.cols != roi.width || image.type() != type) {
      image.create(roi.height, roi.width, type);
    }
  }

  static bool overlaps(const Hit& a, const Hit& b) {
    const double lo = std::min(a.sigma_px, b.sigma_px), hi = std::max(a.sigma_px, b.sigma_px);
    return std::abs(a.row - b.row) < kOverlapSigmas * lo && hi <= kOverlapSigmaRatio * lo;
  }

  void fill_truth(GroundTruth& gt, const SeamTruth& seam, const Section& seam_section,
                  bool moving) {
    gt.image = sensor.image;
    gt.roi = roi;
    gt.bit_depth = sc.options.bit_depth;
    gt.joint = sc.workpiece.joint;
    gt.seam = seam;
    const std::size_t W = static_cast<std::size_t>(sensor.image.width);
    gt.row.assign(W, std::nullopt);
    gt.p_S_mm.assign(W, std::nullopt);
    gt.peak_fs.assign(W, 0.0);
    gt.dropout.assign(W, false);
    gt.coverage.assign(W, 0.0);
    gt.extra_hits.clear();
    gt.t_offset_ns.clear();
    gt.T_B_S.clear();
    const double row_lo = roi.y - 0.5, row_hi = roi.y + roi.height - 0.5;
    for (int cc = 0; cc < roi.width; ++cc) {
      const ColumnHits& ch = columns[static_cast<std::size_t>(cc)];
      const std::size_t c = static_cast<std::size_t>(cc + roi.x);
      const double f = dropout_factor[static_cast<std::size_t>(cc)];
      gt.dropout[c] = f < 1.0;
      int best = -1;
      for (int i = 0; i < ch.count; ++i) {
        const Hit& h = ch.hits[static_cast<std::size_t>(i)];
        if (h.row < row_lo || h.row > row_hi) continue;
        if (best < 0 || h.amplitude > ch.hits[static_cast<std::size_t>(best)].amplitude) best = i;
      }
      if (best < 0) continue;
      const Hit& hb = ch.hits[static_cast<std::size_t>(best)];
      // Hits that overlap the brightest one (two faces meeting inside the
      // column, each covering part of its width) make one stripe: its centre
      // is their mean row weighted by their light (amplitude x sigma).
      double w_sum = 0.0, row_sum = 0.0;
      for (int i = 0; i < ch.count; ++i) {
        const Hit& h = ch.hits[static_cast<std::size_t>(i)];
        if (i != best && !overlaps(h, hb)) continue;
        w_sum += h.amplitude * h.sigma_px;  // the light of each in the column
        row_sum += h.amplitude * h.sigma_px * h.row;
      }
      gt.row[c] = row_sum / w_sum;
      gt.p_S_mm[c] = hb.p_S;
      gt.peak_fs[c] = hb.amplitude * f;
      gt.coverage[c] = hb.coverage;
      for (int i = 0; i < ch.count; ++i) {
        const Hit& h = ch.hits[static_cast<std::size_t>(i)];
        if (i == best || overlaps(h, hb) || h.row < row_lo || h.row > row_hi) continue;
        gt.extra_hits.push_back({static_cast<int>(c), h.row, h.p_S});
      }
    }
    if (moving) {
      gt.t_offset_ns.resize(W);
      gt.T_B_S.resize(W);
      for (std::size_t c = 0; c < W; ++c) {
        const double roi_c = static_cast<double>(c) - roi.x;
        gt.t_offset_ns[c] = sensor.readout.column_offset_ns(roi_c, roi);
        if (roi_c >= 0 && roi_c < roi.width) {
          gt.T_B_S[c] = column_T_B_S[static_cast<std::size_t>(roi_c)];
        } else {
          gt.T_B_S[c] = (*pose_fn)(gt.t_offset_ns[c]);  // not imaged; the pose then
        }
      }
    }
    gt.profile_S_mm.clear();
    for (std::size_t k = 0; k + 1 < seam_section.chain_start.size(); ++k) {
      std::vector<Eigen::Vector3d> poly;
      for (int i = seam_section.chain_start[k]; i < seam_section.chain_start[k + 1]; ++i) {
        poly.push_back(seam_section.points[static_cast<std::size_t>(i)].p_S);
      }
      gt.profile_S_mm.push_back(std::move(poly));
    }
    // Seam visible: in the ROI and the stripe seen on both sides of it,
    // within kSeamSidePx columns beyond its edges (a gap is dark).
    constexpr double kSeamSidePx = 8.0;
    bool near_stripe = false;
    if (std::isfinite(seam.column)) {
      const double half = 0.5 * seam_edge_span_px + kSeamSidePx;
      bool left = false, right = false;
      for (int c = static_cast<int>(std::floor(seam.column - half));
           c <= static_cast<int>(std::ceil(seam.column + half)); ++c) {
        if (c < 0 || c >= sensor.image.width || !gt.row[static_cast<std::size_t>(c)]) continue;
        if (c <= seam.column) left = true;
        if (c >= seam.column) right = true;
      }
      near_stripe = left && right;
    }
    gt.seam.visible = near_stripe && seam.column >= roi.x - 0.5 &&
                      seam.column <= roi.x + roi.width - 0.5 && seam.row >= row_lo &&
                      seam.row <= row_hi;
    gt.expect_flag = false;
    gt.expect_reason.clear();
    if (!gt.seam.visible) {
      gt.expect_flag = true;
      gt.expect_reason =
          "the seam is not visible in the image (outside the ROI, shadowed or occluded)";
    } else {
      constexpr int kSeamDropoutHalfPx = 4;
      int dark = 0;
      const int cs = static_cast<int>(std::lround(seam.column));
      for (int c = cs - kSeamDropoutHalfPx; c <= cs + kSeamDropoutHalfPx; ++c) {
        if (c >= 0 && c < sensor.image.width && gt.dropout[static_cast<std::size_t>(c)] &&
            gt.peak_fs[static_cast<std::size_t>(c)] < 0.05) {
          ++dark;
        }
      }
      if (dark > kSeamDropoutHalfPx) {
        gt.expect_flag = true;
        gt.expect_reason = "a dropout hides the stripe at the seam";
      }
    }
    gt.scenario_json = scenario_to_json(sc);
  }

  void render_static(cv::Mat& image, GroundTruth* gt) {
    prepare_image(image);
    clear_frame();
    build_section(sc.T_B_S, section);
    find_hits(section, roi.x, roi.x + roi.width - 1);
    SeamTruth seam;
    seam_at_pose(sc.T_B_S, seam, section);
    finish(image, gt, seam, section, false);
  }

  static bool same_structure(const Section& a, const Section& b) {
    if (a.points.size() != b.points.size() || a.segs.size() != b.segs.size() ||
        a.chain_start != b.chain_start)
      return false;
    for (std::size_t i = 0; i < a.segs.size(); ++i) {
      if (a.segs[i].a != b.segs[i].a || a.segs[i].b != b.segs[i].b) return false;
    }
    return true;
  }

  // out = (1 - w) a + w b, for sections of the same structure.
  static void lerp_section(const Section& a, const Section& b, double w, Section& out) {
    out.points.resize(a.points.size());
    out.segs.resize(a.segs.size());
    out.chain_start = a.chain_start;
    for (std::size_t i = 0; i < a.points.size(); ++i) {
      out.points[i].p_S = (1.0 - w) * a.points[i].p_S + w * b.points[i].p_S;
      out.points[i].yz = a.points[i].yz;
    }
    for (std::size_t i = 0; i < a.segs.size(); ++i) {
      SectionSeg& o = out.segs[i];
      o = a.segs[i];
      o.n_S = ((1.0 - w) * a.segs[i].n_S + w * b.segs[i].n_S).normalized();
      o.laser_yz = (1.0 - w) * a.segs[i].laser_yz + w * b.segs[i].laser_yz;
      o.camera_yz = (1.0 - w) * a.segs[i].camera_yz + w * b.segs[i].camera_yz;
    }
  }

  void render_moving(const SensorPoseFn& pose_at, cv::Mat& image, GroundTruth* gt) {
    prepare_image(image);
    clear_frame();
    for (int cc = 0; cc < roi.width; ++cc) {
      const double t = sensor.readout.column_offset_ns(cc, roi);
      column_t_ns[static_cast<std::size_t>(cc)] = t;
      column_T_B_S[static_cast<std::size_t>(cc)] = pose_at(t);
    }
    if (!sc.placement.path) {
      for (int cc = 0; cc < roi.width; ++cc) {
        build_section(column_T_B_S[static_cast<std::size_t>(cc)], section);
        find_hits(section, roi.x + cc, roi.x + cc);
      }
    } else {
      // Knots every kCurvedKnotColumns columns, interpolated between.
      int k0 = 0;
      build_section(column_T_B_S[0], knot_a);
      while (k0 < roi.width) {
        const int k1 = std::min(k0 + kCurvedKnotColumns, roi.width - 1);
        if (k1 > k0) build_section(column_T_B_S[static_cast<std::size_t>(k1)], knot_b);
        const bool lerp = k1 > k0 && same_structure(knot_a, knot_b);
        const int last = (k1 == roi.width - 1) ? k1 : k1 - 1;
        for (int cc = k0; cc <= last; ++cc) {
          if (cc == k0) {
            find_hits(knot_a, roi.x + cc, roi.x + cc);
          } else if (cc == k1) {
            find_hits(knot_b, roi.x + cc, roi.x + cc);
          } else if (lerp) {
            const double w = (column_t_ns[static_cast<std::size_t>(cc)] -
                              column_t_ns[static_cast<std::size_t>(k0)]) /
                             (column_t_ns[static_cast<std::size_t>(k1)] -
                              column_t_ns[static_cast<std::size_t>(k0)]);
            lerp_section(knot_a, knot_b, w, section);
            find_hits(section, roi.x + cc, roi.x + cc);
          } else {
            build_section(column_T_B_S[static_cast<std::size_t>(cc)], section);
            find_hits(section, roi.x + cc, roi.x + cc);
          }
        }
        if (k1 == roi.width - 1 || k1 == k0) break;
        std::swap(knot_a, knot_b);
        k0 = k1;
      }
    }
    // The seam's own column: the fixed point c = u_seam(pose(t(c))).
    SeamTruth seam;
    double c = 0.5 * (roi.width - 1);
    Transform T_B_S = pose_at(sensor.readout.column_offset_ns(c, roi));
    for (int it = 0; it < 20; ++it) {
      seam_at_pose(T_B_S, seam, section);
      if (!std::isfinite(seam.column)) break;
      const double c_new = std::clamp(seam.column - roi.x, -0.5, roi.width - 0.5);
      T_B_S = pose_at(sensor.readout.column_offset_ns(c_new, roi));
      if (std::abs(c_new - c) < 1e-9) {
        c = c_new;
        break;
      }
      c = c_new;
    }
    seam_at_pose(T_B_S, seam, section);
    seam.t_offset_ns = sensor.readout.column_offset_ns(c, roi);
    seam.T_B_S = T_B_S;
    build_section(T_B_S, moving_seam_section);
    pose_fn = &pose_at;
    finish(image, gt, seam, moving_seam_section, true);
    pose_fn = nullptr;
  }

  void finish(cv::Mat& image, GroundTruth* gt, const SeamTruth& seam, const Section& seam_section,
              bool moving) {
    build_dropouts(seam.column);
    build_background();
    raster_columns(seam);
    raster_spatter();
    if (type == CV_8UC1) {
      compose<std::uint8_t>(image);
    } else {
      compose<std::uint16_t>(image);
    }
    if (gt) fill_truth(*gt, seam, seam_section, moving);
  }
};

// -------------------------------------------------------------- Renderer ---

Renderer::Renderer(const SensorModel& sensor, const Scenario& scenario)
    : impl_(std::make_unique<Impl>(sensor, scenario)) {}
Renderer::~Renderer() = default;
Renderer::Renderer(Renderer&&) noexcept = default;
Renderer& Renderer::operator=(Renderer&&) noexcept = default;

int Renderer::image_type() const {
  return impl_->type;
}
cv::Size Renderer::image_size() const {
  return {impl_->roi.width, impl_->roi.height};
}
const Roi& Renderer::roi() const {
  return impl_->roi;
}

void Renderer::render_into(cv::Mat& image, GroundTruth* truth) {
  impl_->render_static(image, truth);
}

void Renderer::render_into(const SensorPoseFn& T_B_S_at, cv::Mat& image, GroundTruth* truth) {
  if (!T_B_S_at) throw std::invalid_argument("Renderer::render_into: empty pose function");
  impl_->render_moving(T_B_S_at, image, truth);
}

void Renderer::set_frame_index(std::uint64_t frame_index) {
  impl_->sc.options.frame_index = frame_index;
}

void Renderer::set_roi(const Roi& roi) {
  if (!roi.inside(impl_->sensor.image)) {
    throw std::invalid_argument("Renderer::set_roi: the ROI x=" + std::to_string(roi.x) +
                                " y=" + std::to_string(roi.y) + " " + std::to_string(roi.width) +
                                "x" + std::to_string(roi.height) + " does not fit in the image");
  }
  if (roi == impl_->roi) return;
  impl_->roi = roi;
  impl_->sc.options.roi = roi;
  impl_->size_buffers();
}

void Renderer::set_sensor_pose(const Transform& T_B_S) {
  if (!is_valid_rigid(T_B_S, 1e-6))
    throw std::invalid_argument("Renderer::set_sensor_pose: not a rigid transform");
  impl_->sc.T_B_S = T_B_S;
}

RenderResult render(const SensorModel& sensor, const Scenario& scenario) {
  Renderer r(sensor, scenario);
  RenderResult out;
  r.render_into(out.image, &out.truth);
  return out;
}

RenderResult render(const SensorModel& sensor, const Scenario& scenario,
                    const SensorPoseFn& T_B_S_at) {
  Renderer r(sensor, scenario);
  RenderResult out;
  r.render_into(T_B_S_at, out.image, &out.truth);
  return out;
}

}  // namespace seamtrack::sim
