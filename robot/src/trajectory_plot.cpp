// PNG of a procedure (OpenCV drawing): top view of the seam and the paths,
// and the error along the seam.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "seamtrack/robot/procedures.hpp"

namespace seamtrack::robot {
namespace {

constexpr int kWidth = 1400;
constexpr int kMapHeight = 760;
constexpr int kErrHeight = 340;
constexpr int kMargin = 60;

const cv::Scalar kBlack(0, 0, 0), kGrey(180, 180, 180), kGreen(40, 160, 40), kBlue(200, 90, 20),
    kRed(30, 30, 220), kWhite(255, 255, 255);

void text(cv::Mat& img, const std::string& s, cv::Point at, const cv::Scalar& c,
          double scale = 0.5) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, c, 1, cv::LINE_AA);
}

}  // namespace

bool write_procedure_png(const ProcedureReport& r, const std::string& path, std::string* error) {
  if (r.truth_B.size() < 2) {
    if (error) *error = "the report has no ground-truth seam to plot";
    return false;
  }
  cv::Mat img(kMapHeight + kErrHeight, kWidth, CV_8UC3, kWhite);

  // ---- top view (x_B right, y_B up), equal scale.
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  auto grow = [&](const std::vector<Eigen::Vector3d>& pts) {
    for (const auto& p : pts) {
      x0 = std::min(x0, p.x());
      x1 = std::max(x1, p.x());
      y0 = std::min(y0, p.y());
      y1 = std::max(y1, p.y());
    }
  };
  grow(r.truth_B);
  grow(r.sensor_B);
  grow(r.laser_B);
  const double span_x = std::max(x1 - x0, 1.0), span_y = std::max(y1 - y0, 1.0);
  const double scale =
      std::min((kWidth - 2.0 * kMargin) / span_x, (kMapHeight - 2.0 * kMargin) / span_y);
  const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
  auto map = [&](const Eigen::Vector3d& p) {
    return cv::Point2d(kWidth / 2.0 + (p.x() - cx) * scale,
                       kMapHeight / 2.0 - (p.y() - cy) * scale);
  };
  auto polyline = [&](const std::vector<Eigen::Vector3d>& pts, const cv::Scalar& c, int thick) {
    std::vector<cv::Point> v;
    v.reserve(pts.size());
    for (const auto& p : pts) {
      const cv::Point2d q = map(p);
      v.emplace_back(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
    }
    if (v.size() >= 2) cv::polylines(img, v, false, c, thick, cv::LINE_AA);
  };
  polyline(r.truth_B, kBlack, 3);
  polyline(r.sensor_B, kBlue, 1);
  polyline(r.laser_B, kRed, 1);
  for (const auto& p : r.taught_B) {
    const cv::Point2d q = map(p);
    cv::circle(img, cv::Point(static_cast<int>(q.x), static_cast<int>(q.y)), 2, kGreen, -1,
               cv::LINE_AA);
  }
  // Scale bar: 10 mm.
  const int bar = static_cast<int>(10.0 * scale);
  cv::line(img, {kMargin, kMapHeight - 25}, {kMargin + bar, kMapHeight - 25}, kBlack, 2);
  text(img, "10 mm", {kMargin, kMapHeight - 32}, kBlack);
  char title[256];
  std::snprintf(title, sizeof title, "%s: top view (x_B right, y_B up)",
                std::string(to_string(r.procedure)).c_str());
  text(img, title, {kMargin, 30}, kBlack, 0.7);
  text(img, "true seam", {kWidth - 330, 30}, kBlack);
  text(img, "taught (filtered) seam", {kWidth - 330, 50}, kGreen);
  text(img, "sensor origin S (true)", {kWidth - 330, 70}, kBlue);
  text(img, "laser spot L (true)", {kWidth - 330, 90}, kRed);

  // ---- error along the seam (um).
  const int top = kMapHeight + 30, bottom = kMapHeight + kErrHeight - 45;
  const int left = kMargin + 30, right = kWidth - kMargin;
  double s_max = 1.0, e_max = 0.0;
  for (const auto& e : r.taught_error) {
    s_max = std::max(s_max, e.x());
    e_max = std::max(e_max, e.y());
  }
  for (const auto& e : r.laser_error) {
    s_max = std::max(s_max, e.x());
    e_max = std::max(e_max, e.y());
  }
  const bool track =
      r.procedure == Procedure::kTrackKnown || r.procedure == Procedure::kTrackUnknown;
  const double target_um = track ? 100.0 : 30.0;
  const double e_top_um = std::max(target_um * 1.5, e_max * 1e3 * 1.1);
  auto emap = [&](double s, double e_mm) {
    return cv::Point(
        left + static_cast<int>((right - left) * s / s_max),
        bottom - static_cast<int>((bottom - top) * std::min(e_mm * 1e3, e_top_um) / e_top_um));
  };
  cv::rectangle(img, {left, top}, {right, bottom}, kGrey, 1);
  cv::line(img, emap(0, target_um * 1e-3), emap(s_max, target_um * 1e-3), kGrey, 1);
  char lab[128];
  std::snprintf(lab, sizeof lab, "target %.0f um", target_um);
  text(img, lab, {right - 140, emap(0, target_um * 1e-3).y - 5}, kGrey);
  std::snprintf(lab, sizeof lab, "%.0f um", e_top_um);
  text(img, lab, {5, top + 10}, kBlack, 0.45);
  text(img, "0", {left - 15, bottom}, kBlack, 0.45);
  std::snprintf(lab, sizeof lab, "arc length along the seam, 0 .. %.0f mm", s_max);
  text(img, lab, {left, bottom + 25}, kBlack);
  text(img, "perpendicular error: taught seam (green), laser spot (red)", {left, top - 8}, kBlack);
  for (const auto& e : r.taught_error) cv::circle(img, emap(e.x(), e.y()), 1, kGreen, -1);
  for (std::size_t i = 1; i < r.laser_error.size(); ++i) {
    cv::line(img, emap(r.laser_error[i - 1].x(), r.laser_error[i - 1].y()),
             emap(r.laser_error[i].x(), r.laser_error[i].y()), kRed, 1, cv::LINE_AA);
  }
  try {
    if (!cv::imwrite(path, img)) {
      if (error) *error = "could not write " + path;
      return false;
    }
  } catch (const cv::Exception& ex) {
    if (error) *error = "could not write " + path + ": " + ex.what();
    return false;
  }
  return true;
}

}  // namespace seamtrack::robot
