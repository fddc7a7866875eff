#include "seamtrack/calib/laser_plane.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "seamtrack/core/config.hpp"
#include "seamtrack/core/schema.hpp"
#include "seamtrack/sim/render.hpp"
#include "seamtrack/vision/stripe.hpp"

namespace seamtrack::calib {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
constexpr int kRejectIterations = 5;
// The view that disagrees most is the one whose leaving out makes the rest
// most consistent: the smallest RMS of all the other views' points (none
// rejected, so a bad view among them cannot hide) about their own fit. It
// disagrees when its points' RMS distance from that plane exceeds
// kBadViewFactor times that RMS and kBadViewFloorMm (a fifth of a pixel at
// the standoff, 25.4 um/px: below it a view is as good as the stripe
// extraction).
constexpr double kBadViewFactor = 5.0;
constexpr double kBadViewFloorMm = 0.005;
constexpr double kMaxBadViewFraction = 0.3;

struct PlaneFit {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitX();
  Eigen::Vector3d spread = Eigen::Vector3d::Zero();  // variances along the eigenvectors, ascending
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
};

PlaneFit fit_plane(const std::vector<Eigen::Vector3d>& pts, const std::vector<bool>& use) {
  PlaneFit f;
  int n = 0;
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (use[i]) {
      f.centroid += pts[i];
      ++n;
    }
  f.centroid /= std::max(n, 1);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (use[i]) C += (pts[i] - f.centroid) * (pts[i] - f.centroid).transpose();
  C /= std::max(n, 1);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  f.spread = es.eigenvalues();
  f.axes = es.eigenvectors();
  f.normal = es.eigenvectors().col(0);
  return f;
}

}  // namespace

std::vector<Eigen::Vector2d> extract_stripe_pixels(const cv::Mat& image,
                                                   const SensorModel& sensor) {
  std::vector<Eigen::Vector2d> uv;
  const Roi roi{0, 0, image.cols, image.rows};
  if (!roi.inside(sensor.image)) return uv;
  vision::StripeExtractor extractor(vision::StripeParams{}, image.cols, image.rows);
  vision::StripeColumns cols(image.cols);
  if (extractor.extract(image, roi, cols) != vision::FrameError::kNone) return uv;
  for (int i = 0; i < cols.count; ++i) {
    if (cols.valid[static_cast<std::size_t>(i)])
      uv.emplace_back(cols.full_column(i), cols.row_px[static_cast<std::size_t>(i)]);
  }
  return uv;
}

namespace {

// The target in the field of view (about 13 x 10 mm): within a metre of S.
constexpr double kMaxTargetMm = 1000.0;
// Pixels: full-frame coordinates of the largest sensor the model allows (the
// reader checks them against the sensor's image).
constexpr double kMaxPixel = 65535.0;

}  // namespace

const FileSchema& laser_plane_views_schema() {
  static const FileSchema schema(
      "laser-plane views (calib laser-plane VIEWS.yaml)",
      {
          list_key("views", Need::kRequired, "one entry per pose of the flat target"),
          map_key("views[]", Need::kOptional, "one view: T_S_P and image or stripe_px"),
          transform_key("views[].T_S_P", Need::kRequired, kMaxTargetMm,
                        "the target's pose in S; its plane is z_P = 0"),
          string_key("views[].image", Need::kOptional,
                     "full-frame image of the stripe, relative to this file"),
          list_key("views[].stripe_px", Need::kOptional, "stripe pixels (instead of image)"),
          numbers_key("views[].stripe_px[]", Need::kOptional, 2, 2, 0.0, kMaxPixel, "px",
                      "a stripe pixel, full-frame [u, v] inside the image"),
          map_key("truth", Need::kOptional,
                  "written by calib synth: the plane the images were rendered with"),
          numbers_key("truth.n", Need::kRequired, 3, 3, -1.0 - 1e-6, 1.0 + 1e-6, "",
                      "unit normal in S"),
          number_key("truth.d_mm", Need::kRequired, -kMaxTargetMm, kMaxTargetMm, "mm",
                     "n . p = d_mm"),
      });
  return schema;
}

std::vector<LaserPlaneView> load_laser_plane_views(const std::filesystem::path& file,
                                                   const SensorModel& sensor) {
  const ConfigNode root = ConfigNode::load_file(file);
  laser_plane_views_schema().check(root);
  std::vector<LaserPlaneView> views;
  for (const auto& v : root.at("views").elements()) {
    LaserPlaneView view;
    view.label = file.filename().string() + ": " + v.path();
    view.T_S_P = v.at("T_S_P").as_transform();
    if (!(view.T_S_P.translation().norm() <= kMaxTargetMm))
      v.at("T_S_P").at("t_mm").fail(
          "the target is " + std::to_string(view.T_S_P.translation().norm()) +
          " mm from the sensor origin, beyond " + std::to_string(kMaxTargetMm) + " mm");
    if (v.has("image") == v.has("stripe_px")) v.fail("give exactly one of image and stripe_px");
    if (v.has("image")) {
      const ConfigNode im = v.at("image");
      std::filesystem::path path(im.as_string());
      if (!path.is_absolute()) path = file.parent_path() / path;
      const cv::Mat img = cv::imread(path.string(), cv::IMREAD_GRAYSCALE);
      if (img.empty()) im.fail("cannot read image " + path.string());
      if (img.cols != sensor.image.width || img.rows != sensor.image.height) {
        im.fail("image is " + std::to_string(img.cols) + " x " + std::to_string(img.rows) +
                ", the sensor's full frame is " + std::to_string(sensor.image.width) + " x " +
                std::to_string(sensor.image.height));
      }
      view.stripe_uv = extract_stripe_pixels(img, sensor);
    } else {
      for (const auto& e : v.at("stripe_px").elements()) {
        const auto uv = e.as_array<2>();
        if (!(uv[0] >= 0.0 && uv[0] <= sensor.image.width && uv[1] >= 0.0 &&
              uv[1] <= sensor.image.height))
          e.fail("pixel outside the sensor's " + std::to_string(sensor.image.width) + " x " +
                 std::to_string(sensor.image.height) + " image");
        view.stripe_uv.emplace_back(uv[0], uv[1]);
      }
    }
    views.push_back(view);
  }
  return views;
}

SyntheticLaserPlaneSet make_laser_plane_set(const SensorModel& truth, int views,
                                            std::uint64_t seed) {
  SyntheticLaserPlaneSet set;
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<double> height(-3.0, 3.0), tilt(-15.0, 15.0), across(-2.0, 2.0);
  sim::Scenario sc;
  sc.name = "laser-plane target";
  sc.workpiece.joint = JointType::kButt;  // a butt joint without gap or mismatch is a flat plate
  sc.check_field_of_view = false;
  while (static_cast<int>(set.images.size()) < views) {
    const double a = tilt(gen) * M_PI / 180.0, b = tilt(gen) * M_PI / 180.0;
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(b, Eigen::Vector3d::UnitY()))
                                  .toRotationMatrix();
    const Transform T_S_P =
        make_transform(Eigen::Vector3d(0.0, across(gen), height(gen)), Eigen::Quaterniond(R));
    sc.placement.T_B_W = T_S_P;
    sc.options.frame_index = set.images.size();
    const sim::RenderResult rr = sim::render(truth, sc);
    set.images.push_back(rr.image);
    set.T_S_P.push_back(T_S_P);
  }
  return set;
}

LaserPlaneResult calibrate_laser_plane(const std::vector<LaserPlaneView>& views,
                                       const SensorModel& sensor,
                                       const LaserPlaneOptions& options) {
  LaserPlaneResult r;
  if (static_cast<int>(views.size()) < options.min_views) {
    r.error = "too few target views: " + std::to_string(views.size()) + " given, at least " +
              std::to_string(options.min_views) +
              " needed (5-10 at different heights and tilts recommended)";
    return r;
  }
  std::vector<Eigen::Vector3d> pts;
  std::vector<int> view_of;
  const Eigen::Vector3d c_S = sensor.camera_centre_S();
  for (std::size_t v = 0; v < views.size(); ++v) {
    const auto& view = views[v];
    const std::string who = view.label.empty() ? "view " + std::to_string(v) : view.label;
    if (!is_valid_rigid(view.T_S_P, 1e-6)) {
      r.error = who + ": T_S_P is not a finite rigid transform";
      return r;
    }
    const Eigen::Vector3d n_P = view.T_S_P.linear().col(2);
    const double d_P = n_P.dot(view.T_S_P.translation());
    int count = 0;
    for (const auto& uv : view.stripe_uv) {
      if (!uv.allFinite()) {
        r.error = who + ": a stripe pixel is not finite";
        return r;
      }
      const auto ray = sensor.ray_K(uv);
      if (!ray) continue;
      const Eigen::Vector3d d_S = sensor.T_S_K.linear() * *ray;
      const double denom = n_P.dot(d_S);
      if (std::abs(denom) < 1e-9) continue;
      const double s = (d_P - n_P.dot(c_S)) / denom;
      if (!(s > 0.0)) continue;
      pts.push_back(c_S + s * d_S);
      view_of.push_back(static_cast<int>(v));
      ++count;
    }
    if (count < options.min_points_per_view) {
      r.error = who + ": only " + std::to_string(count) +
                " stripe points on the target (at least " +
                std::to_string(options.min_points_per_view) +
                "): is the stripe in the image and the target pose right?";
      return r;
    }
  }
  // Total least squares with iterative rejection over the points of the
  // views in `in_view`.
  auto robust_fit = [&](const std::vector<bool>& in_view, std::vector<bool>* use_out,
                        double* rms_out) {
    std::vector<bool> use(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i)
      use[i] = in_view[static_cast<std::size_t>(view_of[i])];
    PlaneFit fit;
    double rms = 0.0;
    for (int it = 0; it < kRejectIterations; ++it) {
      fit = fit_plane(pts, use);
      double ss = 0.0;
      int n = 0;
      for (std::size_t i = 0; i < pts.size(); ++i)
        if (use[i]) {
          ss += std::pow(fit.normal.dot(pts[i] - fit.centroid), 2);
          ++n;
        }
      rms = std::sqrt(ss / std::max(n, 1));
      bool changed = false;
      for (std::size_t i = 0; i < pts.size(); ++i) {
        if (!in_view[static_cast<std::size_t>(view_of[i])]) continue;
        const bool keep = std::abs(fit.normal.dot(pts[i] - fit.centroid)) <=
                          options.reject_sigma * std::max(rms, 1e-6);
        if (keep != use[i]) changed = true;
        use[i] = keep;
      }
      if (!changed) break;
    }
    if (use_out) *use_out = use;
    if (rms_out) *rms_out = rms;
    return fit;
  };
  // One view that disagrees with the rest (an image of another scene, a
  // wrong target pose) is found by leaving each view out in turn: its points
  // against the plane of the others. The worst is left out while one is bad.
  std::vector<bool> in_view(views.size(), true);
  auto name_of_view = [&](std::size_t v) {
    return views[v].label.empty() ? "view " + std::to_string(v) : views[v].label;
  };
  for (;;) {
    const int remaining = static_cast<int>(std::count(in_view.begin(), in_view.end(), true));
    if (remaining <= options.min_views) break;
    std::vector<double> out_rms(views.size(), 0.0), rest_rms(views.size(), 0.0);
    for (std::size_t v = 0; v < views.size(); ++v) {
      if (!in_view[v]) continue;
      std::vector<bool> others = in_view;
      others[v] = false;
      const PlaneFit g = robust_fit(others, nullptr, nullptr);
      double ss = 0.0, ss_rest = 0.0;
      int n = 0, n_rest = 0;
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const auto w = static_cast<std::size_t>(view_of[i]);
        const double e2 = std::pow(g.normal.dot(pts[i] - g.centroid), 2);
        if (w == v) {
          ss += e2;
          ++n;
        } else if (others[w]) {
          ss_rest += e2;
          ++n_rest;
        }
      }
      out_rms[v] = std::sqrt(ss / std::max(n, 1));
      rest_rms[v] = std::sqrt(ss_rest / std::max(n_rest, 1));
    }
    std::size_t worst = views.size();
    for (std::size_t v = 0; v < views.size(); ++v)
      if (in_view[v] && (worst == views.size() || rest_rms[v] < rest_rms[worst])) worst = v;
    const double rest = rest_rms[worst];
    const double limit = std::max(kBadViewFactor * rest, kBadViewFloorMm);
    if (!(out_rms[worst] > limit)) break;
    in_view[worst] = false;
    r.rejected_views.push_back(name_of_view(worst));
    r.warnings.push_back(name_of_view(worst) + ": disagrees with the other views (its points " +
                         std::to_string(out_rms[worst]) + " mm RMS from their plane, theirs " +
                         std::to_string(rest) +
                         " mm), left out: check its image (the right scene?) and its target pose");
  }
  if (static_cast<double>(r.rejected_views.size()) > kMaxBadViewFraction * views.size()) {
    r.error = std::to_string(r.rejected_views.size()) + " of " + std::to_string(views.size()) +
              " views disagree with the rest: the set is inconsistent, refused (check the "
              "target poses and the images)";
    return r;
  }
  std::vector<bool> use;
  double rms = 0.0;
  const PlaneFit f = robust_fit(in_view, &use, &rms);
  const double mid_spread = std::sqrt(std::max(f.spread[1], 0.0));
  if (mid_spread < options.min_spread_mm) {
    r.error =
        "degenerate set, refused: all stripe points lie close to one line (spread across it " +
        std::to_string(mid_spread) +
        " mm): the tilt of the laser plane about that line is unobservable; add target poses at "
        "different heights (z_S, several mm apart) or tilted about x_S";
    return r;
  }
  Eigen::Vector3d n = f.normal;
  if (n.dot(sensor.laser_plane_S.n_S) < 0.0) n = -n;
  r.plane.n_S = n.normalized();
  r.plane.d_mm = r.plane.n_S.dot(f.centroid);
  r.rms_mm = rms;
  r.points_used = static_cast<int>(std::count(use.begin(), use.end(), true));
  int in_view_points = 0;
  for (std::size_t i = 0; i < pts.size(); ++i)
    in_view_points += in_view[static_cast<std::size_t>(view_of[i])] ? 1 : 0;
  r.points_rejected = in_view_points - r.points_used;
  const int dof = std::max(r.points_used - 3, 1);
  const double s2 = rms * rms * r.points_used / dof;
  r.sigma_d_mm = std::sqrt(s2 / r.points_used);
  // Tilt about the in-plane axis e_k: var = s2 / (N * spread along the other in-plane axis).
  r.sigma_tilt_deg[0] = std::sqrt(s2 / (r.points_used * std::max(f.spread[2], 1e-12))) * kRadToDeg;
  r.sigma_tilt_deg[1] = std::sqrt(s2 / (r.points_used * std::max(f.spread[1], 1e-12))) * kRadToDeg;
  r.angle_to_nominal_deg =
      std::acos(std::clamp(r.plane.n_S.dot(sensor.laser_plane_S.n_S.normalized()), -1.0, 1.0)) *
      kRadToDeg;
  r.view_offset_mm.assign(views.size(), 0.0);
  std::vector<int> counts(views.size(), 0);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (!use[i]) continue;
    r.view_offset_mm[static_cast<std::size_t>(view_of[i])] +=
        r.plane.n_S.dot(pts[i]) - r.plane.d_mm;
    ++counts[static_cast<std::size_t>(view_of[i])];
  }
  for (std::size_t v = 0; v < views.size(); ++v) {
    r.view_offset_mm[v] /= std::max(counts[v], 1);
    if (!in_view[v]) continue;
    if (std::abs(r.view_offset_mm[v]) > 3.0 * std::max(rms, 1e-3) && counts[v] > 0) {
      r.warnings.push_back((views[v].label.empty() ? "view " + std::to_string(v) : views[v].label) +
                           ": its points sit " + std::to_string(r.view_offset_mm[v]) +
                           " mm off the plane on average: check this target pose");
    }
  }
  if (r.points_rejected > static_cast<int>(0.2 * pts.size())) {
    r.warnings.push_back(std::to_string(r.points_rejected) + " of " + std::to_string(pts.size()) +
                         " stripe points rejected: reflections or a wrong target pose?");
  }
  r.ok = true;
  return r;
}

}  // namespace seamtrack::calib
