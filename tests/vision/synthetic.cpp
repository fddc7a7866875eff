#include "synthetic.hpp"

#include <cmath>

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

}  // namespace seamtrack::vision::test
