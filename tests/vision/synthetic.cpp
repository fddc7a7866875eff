#include "synthetic.hpp"

#include <cmath>
#include <string>

#include "seamtrack/core/config.hpp"

namespace seamtrack::vision::test {

SensorModel default_sensor() {
  return load_sensor_model(std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml");
}

namespace {
double phi(double x) {
  return 0.5 * std::erfc(-x / std::sqrt(2.0));
}

void paint(cv::Mat& f, const std::vector<std::optional<double>>& centres, double sigma,
           double peak) {
  const double norm = phi(0.5 / sigma) - phi(-0.5 / sigma);
  for (int c = 0; c < f.cols && c < static_cast<int>(centres.size()); ++c) {
    if (!centres[static_cast<std::size_t>(c)]) continue;
    const double mu = *centres[static_cast<std::size_t>(c)];
    for (int r = 0; r < f.rows; ++r) {
      if (std::abs(r - mu) > 8.0 * sigma + 2.0) continue;
      f.at<double>(r, c) +=
          peak * (phi((r + 0.5 - mu) / sigma) - phi((r - 0.5 - mu) / sigma)) / norm;
    }
  }
}
}  // namespace

cv::Mat stripe_image(int width, int height, const std::vector<std::optional<double>>& centres,
                     const StripeSpec& spec) {
  cv::Mat f(height, width, CV_64F, cv::Scalar(spec.background));
  paint(f, centres, spec.sigma_px, spec.peak);
  std::mt19937 rng(spec.seed);
  std::normal_distribution<double> n(0.0, 1.0);
  cv::Mat out(height, width, spec.type);
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      double v = f.at<double>(r, c) + (spec.noise > 0.0 ? spec.noise * n(rng) : 0.0);
      v = std::clamp(std::round(v), 0.0, spec.full_scale);
      if (spec.type == CV_8UC1)
        out.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(v);
      else
        out.at<std::uint16_t>(r, c) = static_cast<std::uint16_t>(v);
    }
  return out;
}

void add_stripe(cv::Mat& img, const std::vector<std::optional<double>>& centres, double sigma_px,
                double peak, double full_scale) {
  cv::Mat f;
  img.convertTo(f, CV_64F);
  paint(f, centres, sigma_px, peak);
  cv::Mat clipped = cv::min(cv::max(f, 0.0), full_scale);
  clipped.convertTo(img, img.type());
}

Profile make_profile(const std::vector<Eigen::Vector2d>& yz, const std::vector<float>& columns) {
  Profile p(static_cast<int>(yz.size()));
  for (std::size_t i = 0; i < yz.size(); ++i) {
    p.x_mm[i] = 0.0;
    p.y_mm[i] = yz[i].x();
    p.z_mm[i] = yz[i].y();
    p.column[i] = columns[i];
    p.row_px[i] = 0.0f;
  }
  p.count = static_cast<int>(yz.size());
  return p;
}

ExactStripe exact_stripe(const SensorModel& model, const Roi& roi, const SurfaceFn& z_of_y) {
  ExactStripe out;
  out.row.resize(static_cast<std::size_t>(roi.width));
  out.p_S.resize(static_cast<std::size_t>(roi.width));
  for (int i = 0; i < roi.width; ++i) {
    const double u = roi.x + i;
    // f(v) = z(v) - surface(y(v)); the pixel ray goes deeper with v.
    auto f = [&](double v) -> std::optional<double> {
      const auto p = model.triangulate(Eigen::Vector2d(u, v));
      if (!p) return std::nullopt;
      const auto zs = z_of_y(p->y());
      if (!zs) return std::nullopt;
      return p->z() - *zs;
    };
    // Scan for the first sign change (nearest surface along the ray, as the
    // camera sees it), then bisect.
    double lo = roi.y - 0.5;
    auto flo = f(lo);
    const double step = 0.25;
    for (double v = lo + step; v <= roi.y + roi.height - 0.5 + 1e-9; v += step) {
      const auto fv = f(v);
      if (flo && fv && *flo < 0.0 && *fv >= 0.0) {
        double a = v - step, b = v;
        for (int it = 0; it < 80; ++it) {
          const double m = 0.5 * (a + b);
          const auto fm = f(m);
          if (!fm) break;
          (*fm < 0.0 ? a : b) = m;
        }
        const double row = 0.5 * (a + b);
        out.row[static_cast<std::size_t>(i)] = row;
        out.p_S[static_cast<std::size_t>(i)] = model.triangulate(Eigen::Vector2d(u, row));
        break;
      }
      flo = fv;
    }
  }
  return out;
}

// ------------------------------------------------------- random scenes ---

const char* to_string(SceneFamily f) {
  switch (f) {
    case SceneFamily::kTilted:
      return "tilted";
    case SceneFamily::kButtTilt:
      return "butt-tilt";
    case SceneFamily::kPureStep:
      return "pure-step";
  }
  return "?";
}

namespace {

// A counter-based stream (splitmix64): platform-independent, unlike the
// standard library's distributions.
class Draw {
 public:
  explicit Draw(std::uint64_t key) : state_(key) {}
  double uniform(double lo, double hi) {
    return lo + (hi - lo) * static_cast<double>(next() >> 11) * 0x1.0p-53;
  }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }
  std::uint64_t next() {
    state_ += 0x9E3779B97F4A7C15ULL;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }

 private:
  std::uint64_t state_;
};

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

}  // namespace

RandomScene random_scene(SceneFamily family, JointType joint, int set, std::uint64_t seed,
                         int index) {
  Draw d(seed * 0x100000001B3ULL ^ (static_cast<std::uint64_t>(family) << 48) ^
         (static_cast<std::uint64_t>(joint) << 40) ^ (static_cast<std::uint64_t>(set) << 32) ^
         static_cast<std::uint64_t>(index));
  d.next();
  RandomScene out;
  sim::Scenario& sc = out.scenario;
  sim::Workpiece& w = sc.workpiece;
  w.joint = family == SceneFamily::kTilted ? joint : JointType::kButt;
  sc.name = std::string(to_string(family)) + "/" + std::string(seamtrack::to_string(w.joint)) +
            "/" + std::to_string(index);
  const SceneRanges& r = kSceneRanges;
  double zlo = r.butt_z_mm[0], zhi = r.butt_z_mm[1];
  switch (w.joint) {
    case JointType::kButt:
      if (family == SceneFamily::kPureStep) {
        w.gap_mm = 0.0;
        w.mismatch_mm = d.uniform(r.step_mm[0], r.step_mm[1]) * (d.chance(0.5) ? 1.0 : -1.0);
      } else {
        w.gap_mm = d.uniform(r.butt_gap_mm[0], r.butt_gap_mm[1]);
        w.mismatch_mm = d.uniform(-r.butt_mismatch_mm, r.butt_mismatch_mm);
      }
      break;
    case JointType::kLap:
      w.step_mm = d.uniform(r.lap_step_mm[0], r.lap_step_mm[1]);
      zlo = r.lap_z_mm[0], zhi = r.lap_z_mm[1];
      break;
    case JointType::kFillet:
      w.opening_angle_rad = d.uniform(r.fillet_opening_deg[0], r.fillet_opening_deg[1]) * kDegToRad;
      zlo = r.fillet_z_mm[0], zhi = r.fillet_z_mm[1];
      break;
    case JointType::kVGroove:
      w.opening_angle_rad = d.uniform(r.v_opening_deg[0], r.v_opening_deg[1]) * kDegToRad;
      w.gap_mm = d.uniform(r.v_root_gap_mm[0], r.v_root_gap_mm[1]);
      w.depth_mm = d.uniform(r.v_depth_mm[0], r.v_depth_mm[1]);
      w.plate_thickness_mm = w.depth_mm + 1.0;
      zlo = r.v_z_mm[0], zhi = r.v_z_mm[1];
      break;
  }
  out.shiny_walls = d.chance(r.shiny_fraction);
  if (out.shiny_walls) {
    sim::SurfaceOptics wall = w.optics;
    wall.shiny = true;
    w.wall_optics = wall;
  }
  const Eigen::Vector3d p_S(0.0, d.uniform(-r.y_mm, r.y_mm), d.uniform(zlo, zhi));
  const double alpha = d.uniform(-r.tilt_deg, r.tilt_deg) * kDegToRad;
  sc.placement.T_B_W = sim::place_seam_T_S_W(w, p_S, alpha);
  sc.options.stripe.sigma_px = d.uniform(r.sigma_px[0], r.sigma_px[1]);
  sc.options.stripe.peak_fs = d.uniform(r.peak_fs[0], r.peak_fs[1]);
  constexpr sim::ArtefactPreset kPresets[] = {
      sim::ArtefactPreset::kClean, sim::ArtefactPreset::kNoisy, sim::ArtefactPreset::kHard};
  sim::Artefacts& a = sc.options.artefacts;
  sim::apply_preset(a, kPresets[set]);
  a.read_noise.seed = d.next();
  a.shot_noise.seed = d.next();
  a.speckle.seed = d.next();
  a.background.seed = d.next();
  a.ghost.seed = d.next();
  a.spatter.seed = d.next();
  a.dropouts.seed = d.next();
  if (set == 2 && d.chance(r.hard_seam_dropout_fraction)) {
    a.dropouts.enabled = true;
    a.dropouts.at_seam = true;
  }
  return out;
}

}  // namespace seamtrack::vision::test
