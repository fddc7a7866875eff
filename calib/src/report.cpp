// The hand-eye calibration report (see report.hpp): an HTML page and PNG
// plots drawn with OpenCV.
#include "seamtrack/calib/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace seamtrack::calib {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
const cv::Scalar kBlack(0, 0, 0), kGrid(225, 225, 225), kBlue(200, 140, 60), kGrey(150, 150, 150),
    kRed(40, 40, 220), kWhite(255, 255, 255);
constexpr double kFont = 0.42;

void text(cv::Mat& img, const std::string& s, cv::Point at, const cv::Scalar& c = kBlack) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, kFont, c, 1, cv::LINE_AA);
}

std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

// A scale from 0 to a round maximum above vmax (1, 2 or 5 x 10^k).
double nice_max(double vmax) {
  if (!(vmax > 0.0) || !std::isfinite(vmax)) return 1.0;
  const double e = std::pow(10.0, std::floor(std::log10(vmax)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * e >= vmax) return m * e;
  return 10.0 * e;
}

struct Series {
  std::string name;
  cv::Scalar colour;
  std::vector<double> values;  // one per group; NaN: none
};

// Grouped bars in `area` of img: one group per label, one bar per series.
void bar_panel(cv::Mat& img, const cv::Rect& area, const std::string& title,
               const std::vector<std::string>& labels, const std::vector<Series>& series) {
  const int left = area.x + 60, right = area.x + area.width - 10;
  const int top = area.y + 52, bottom = area.y + area.height - 30;
  double vmax = 0.0;
  for (const auto& s : series)
    for (double v : s.values)
      if (std::isfinite(v)) vmax = std::max(vmax, v);
  vmax = nice_max(vmax);
  const auto y_of = [&](double v) {
    return bottom - static_cast<int>(std::lround(std::clamp(v / vmax, 0.0, 1.0) * (bottom - top)));
  };
  text(img, title, {area.x + 5, area.y + 16});
  for (int k = 0; k <= 4; ++k) {
    const double v = vmax * k / 4.0;
    cv::line(img, {left, y_of(v)}, {right, y_of(v)}, kGrid, 1);
    char b[32];
    std::snprintf(b, sizeof b, "%.3g", v);
    text(img, b, {area.x + 5, y_of(v) + 4});
  }
  cv::line(img, {left, top}, {left, bottom}, kBlack, 1);
  cv::line(img, {left, bottom}, {right, bottom}, kBlack, 1);
  const int groups = static_cast<int>(labels.size());
  const int gw = (right - left) / std::max(groups, 1);
  const int bw = std::max(4, (gw - 12) / std::max(static_cast<int>(series.size()), 1));
  for (int g = 0; g < groups; ++g) {
    const int x0 = left + g * gw + 6;
    for (std::size_t s = 0; s < series.size(); ++s) {
      const double v = series[s].values[static_cast<std::size_t>(g)];
      if (!std::isfinite(v)) continue;
      const int x = x0 + static_cast<int>(s) * bw;
      cv::rectangle(img, {x, y_of(v)}, {x + bw - 2, bottom}, series[s].colour, cv::FILLED);
    }
    text(img, labels[static_cast<std::size_t>(g)], {x0, bottom + 16});
  }
  int lx = area.x + 5;
  for (const auto& s : series) {
    int base = 0;
    const cv::Size sz = cv::getTextSize(s.name, cv::FONT_HERSHEY_SIMPLEX, kFont, 1, &base);
    cv::rectangle(img, {lx, area.y + 26}, {lx + 10, area.y + 36}, s.colour, cv::FILLED);
    text(img, s.name, {lx + 14, area.y + 36});
    lx += 28 + sz.width;
  }
}

bool write_png(const cv::Mat& img, const std::filesystem::path& file, std::string* error) {
  try {
    if (cv::imwrite(file.string(), img)) return true;
    *error = "cannot write " + file.string();
  } catch (const cv::Exception& e) {
    *error = "cannot write " + file.string() + ": " + e.what();
  }
  return false;
}

// Each pose's sensor frame in B and where the feature (point) or the board
// centre (board) was in S.
struct PoseView {
  Transform T_B_S;
  Eigen::Vector3d where_S;
  bool outlier = false;
};

std::vector<PoseView> pose_views(const HandEyeResult& r, const HandEyeDataset& ds) {
  std::vector<PoseView> v;
  const Transform T_S_N = r.T_N_S.inverse();
  const std::size_t n = r.method == "point" ? ds.points.size() : ds.boards.size();
  for (std::size_t j = 0; j < n; ++j) {
    PoseView p;
    if (r.method == "point") {
      p.T_B_S = ds.points[j].T_B_N * r.T_N_S;
      p.where_S = ds.points[j].p_S;
    } else {
      p.T_B_S = ds.boards[j].T_B_N * r.T_N_S;
      const Eigen::Vector3d centre_T((ds.board.cols - 1) * ds.board.square_mm / 2.0,
                                     (ds.board.rows - 1) * ds.board.square_mm / 2.0, 0.0);
      p.where_S = T_S_N * ds.boards[j].T_B_N.inverse() * r.T_B_T * centre_T;
    }
    p.outlier = j < r.observations.size() && r.observations[j].outlier;
    v.push_back(p);
  }
  return v;
}

// Scatter of where_S (two of its axes) and a polar plot of z_S's tilt and
// azimuth about the mean viewing direction.
cv::Mat draw_poses(const HandEyeResult& r, const std::vector<PoseView>& views) {
  const int w = 760, h = 380;
  cv::Mat img(h, w, CV_8UC3, kWhite);
  const bool point = r.method == "point";
  const int ax = point ? 1 : 0, ay = point ? 2 : 1;
  const char* names[] = {"x_S", "y_S", "z_S"};
  // Left: where in S.
  const cv::Rect L(50, 40, 300, 300);
  double ext = 0.0;
  for (const auto& p : views)
    ext = std::max({ext, std::abs(p.where_S[ax]), std::abs(p.where_S[ay])});
  ext = nice_max(ext);
  const auto to_px = [&](double a, double b) {
    return cv::Point(L.x + static_cast<int>(std::lround((a / ext + 1.0) * L.width / 2.0)),
                     L.y + static_cast<int>(std::lround((b / ext + 1.0) * L.height / 2.0)));
  };
  cv::rectangle(img, L, kBlack, 1);
  cv::line(img, to_px(-ext, 0), to_px(ext, 0), kGrid, 1);
  cv::line(img, to_px(0, -ext), to_px(0, ext), kGrid, 1);
  for (std::size_t j = 0; j < views.size(); ++j) {
    const auto& p = views[j];
    const cv::Point c = to_px(p.where_S[ax], p.where_S[ay]);
    cv::circle(img, c, 4, p.outlier ? kRed : kBlue, cv::FILLED, cv::LINE_AA);
    text(img, std::to_string(j), c + cv::Point(5, -4), kGrey);
  }
  char b[160];
  std::snprintf(b, sizeof b, "%s in S: %s right, %s down, +-%.3g mm",
                point ? "feature" : "board centre", names[ax], names[ay], ext);
  text(img, b, {L.x - 40, 25});
  // Right: viewing directions.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : views) mean += p.T_B_S.linear().col(2);
  mean = mean.norm() > 0.0 ? Eigen::Vector3d(mean.normalized()) : Eigen::Vector3d::UnitZ();
  Eigen::Vector3d e1 = mean.unitOrthogonal();
  const Eigen::Vector3d e2 = mean.cross(e1);
  const cv::Point c0(570, 190);
  const int R = 150;
  double tmax = 0.0;
  std::vector<std::pair<double, double>> ta;
  for (const auto& p : views) {
    const Eigen::Vector3d z = p.T_B_S.linear().col(2);
    const double tilt = std::acos(std::clamp(z.dot(mean), -1.0, 1.0)) * kRadToDeg;
    ta.emplace_back(tilt, std::atan2(z.dot(e2), z.dot(e1)));
    tmax = std::max(tmax, tilt);
  }
  tmax = std::max(nice_max(tmax), 1.0);
  for (int k = 1; k <= 4; ++k) cv::circle(img, c0, R * k / 4, kGrid, 1, cv::LINE_AA);
  cv::line(img, c0 - cv::Point(R, 0), c0 + cv::Point(R, 0), kGrid, 1);
  cv::line(img, c0 - cv::Point(0, R), c0 + cv::Point(0, R), kGrid, 1);
  for (std::size_t j = 0; j < ta.size(); ++j) {
    const double rr = ta[j].first / tmax * R;
    const cv::Point c = c0 + cv::Point(static_cast<int>(std::lround(rr * std::cos(ta[j].second))),
                                       static_cast<int>(std::lround(rr * std::sin(ta[j].second))));
    cv::circle(img, c, 4, views[j].outlier ? kRed : kBlue, cv::FILLED, cv::LINE_AA);
    text(img, std::to_string(j), c + cv::Point(5, -4), kGrey);
  }
  std::snprintf(b, sizeof b, "z_S of each pose: tilt from the mean, rings %.3g deg", tmax / 4.0);
  text(img, b, {395, 25});
  text(img, "red: outlier", {10, h - 10}, kRed);
  return img;
}

const char* kLabels[] = {"t x_S", "t y_S", "t z_S", "rot x_S", "rot y_S", "rot z_S"};

// Two panels (translation mm, rotation deg) of grouped bars.
cv::Mat draw_components(const std::string& title, const std::vector<Series>& six) {
  cv::Mat img(340, 900, CV_8UC3, kWhite);
  std::vector<Series> t = six, rot = six;
  for (std::size_t s = 0; s < six.size(); ++s) {
    t[s].values.assign(six[s].values.begin(), six[s].values.begin() + 3);
    rot[s].values.assign(six[s].values.begin() + 3, six[s].values.end());
  }
  bar_panel(img, cv::Rect(0, 0, 450, 340), title + ": translation (mm)",
            {kLabels[0], kLabels[1], kLabels[2]}, t);
  bar_panel(img, cv::Rect(450, 0, 450, 340), title + ": rotation (deg)",
            {kLabels[3], kLabels[4], kLabels[5]}, rot);
  return img;
}

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else if (c == '"')
      o += "&quot;";
    else
      o += c;
  }
  return o;
}

std::string cell(const std::string& id, double v) {
  return "<td id=\"" + id + "\">" + num(v) + "</td>";
}

}  // namespace

std::vector<std::string> handeye_report_files() {
  return {"index.html", "residuals.png", "poses.png", "sigma.png", "predicted.png"};
}

bool write_handeye_report(const HandEyeResult& r, const HandEyeDataset& ds,
                          const std::filesystem::path& dir, std::string* error) {
  if (!r.ok) {
    *error = "no report of a failed calibration";
    return false;
  }
  const bool point = r.method == "point";
  const std::size_t n = point ? ds.points.size() : ds.boards.size();
  if (n != r.observations.size() || (!point && !ds.sensor)) {
    *error = "the result does not belong to the data set " + ds.source;
    return false;
  }
  // The bound of the inliers at the estimate.
  CramerRaoBound bound;
  if (point) {
    std::vector<PointObservation> in;
    for (std::size_t j = 0; j < n; ++j)
      if (!r.observations[j].outlier) in.push_back(ds.points[j]);
    bound = point_based_crlb(in, r.T_N_S, r.p_B);
  } else {
    std::vector<BoardObservation> in;
    for (std::size_t j = 0; j < n; ++j)
      if (!r.observations[j].outlier) in.push_back(ds.boards[j]);
    bound = pose_based_crlb(in, *ds.sensor, r.T_N_S, r.T_B_T);
  }
  std::optional<PoseError> err;
  if (ds.truth_T_N_S) err = pose_error_S(r.T_N_S, *ds.truth_T_N_S);

  std::vector<double> sigma(6), predicted(6, NAN), achieved(6, NAN);
  for (int i = 0; i < 3; ++i) {
    sigma[i] = r.sigma_t_mm[i];
    sigma[3 + i] = r.sigma_rot_deg[i];
    if (bound.ok) {
      predicted[i] = bound.sigma_t_mm[i];
      predicted[3 + i] = bound.sigma_rot_deg[i];
    }
    if (err) {
      achieved[i] = std::abs(err->t_mm[i]);
      achieved[3 + i] = std::abs(err->rot_rad[i]) * kRadToDeg;
    }
  }
  if (!write_residual_png(r, dir / "residuals.png", error)) return false;
  if (!write_png(draw_poses(r, pose_views(r, ds)), dir / "poses.png", error)) return false;
  if (!write_png(draw_components("reported 1-sigma of T_N_S", {{"1-sigma", kBlue, sigma}}),
                 dir / "sigma.png", error))
    return false;
  std::vector<Series> pv = {{"Cramer-Rao bound", kGrey, predicted}, {"reported", kBlue, sigma}};
  if (err) pv.push_back({"achieved |error|", kRed, achieved});
  if (!write_png(draw_components(err ? "predicted vs achieved" : "predicted", pv),
                 dir / "predicted.png", error))
    return false;

  const char* unit = point ? "mm" : "px";
  std::ostringstream h;
  const Eigen::Vector3d t = r.T_N_S.translation();
  const auto q = quaternion_wxyz(r.T_N_S);
  h << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>seamtrack hand-eye "
       "calibration</title>\n<style>body{font-family:sans-serif;max-width:60em;margin:1em auto}"
       "td,th{padding:2px 8px;text-align:right}table{border-collapse:collapse}"
       "tr:nth-child(even){background:#f4f4f4}.warn{color:#b00}</style></head><body>\n";
  h << "<h1>Hand-eye calibration (" << (point ? "point-based" : "pose-based, chessboard")
    << ")</h1>\n<p>Data set: <code>" << esc(ds.source) << "</code>, " << n << " observations, "
    << "<span id=\"outliers\">" << r.outlier_count << "</span> outlier(s).</p>\n";
  h << "<h2>T_N_S</h2>\n<table><tr><th></th><th>x</th><th>y</th><th>z</th><th></th></tr>\n";
  h << "<tr><th>t (mm)</th>" << cell("t_x", t.x()) << cell("t_y", t.y()) << cell("t_z", t.z())
    << "<td></td></tr>\n";
  h << "<tr><th>q (w x y z)</th>" << cell("q_w", q[0]) << cell("q_x", q[1]) << cell("q_y", q[2])
    << cell("q_z", q[3]) << "</tr></table>\n";
  h << "<h2>Uncertainty of each component (along the S axes)</h2>\n<table><tr><th></th>";
  for (const char* l : kLabels) h << "<th>" << l << "</th>";
  h << "</tr>\n<tr><th>reported 1-sigma</th>";
  const char* ids[] = {"t_x", "t_y", "t_z", "rot_x", "rot_y", "rot_z"};
  for (int i = 0; i < 6; ++i) h << cell(std::string("sigma_") + ids[i], sigma[i]);
  h << "</tr>\n<tr><th>predicted (Cramer-Rao)</th>";
  for (int i = 0; i < 6; ++i)
    h << (bound.ok ? cell(std::string("crb_") + ids[i], predicted[i]) : "<td>-</td>");
  h << "</tr>\n";
  if (err) {
    h << "<tr><th>achieved |error| (truth in the data set)</th>";
    for (int i = 0; i < 6; ++i) h << cell(std::string("error_") + ids[i], achieved[i]);
    h << "</tr>\n";
  }
  h << "</table>\n<p>Units: mm (t), deg (rot). The prediction is the Cramer-Rao bound of the "
       "inlier observations at the result with the stated noise; ";
  h << (err ? "the achieved error is against the truth the data set carries.</p>\n"
            : "the data set carries no truth: predicted only.</p>\n");
  h << "<img src=\"sigma.png\" alt=\"sigma.png: reported 1-sigma of each component\">\n";
  h << "<img src=\"predicted.png\" alt=\"predicted.png: predicted vs achieved\">\n";
  h << "<h2>Residuals and noise</h2>\n<p>Inlier residual RMS <span id=\"rms\">" << num(r.rms)
    << "</span> " << unit << ", max <span id=\"max\">" << num(r.max_residual) << "</span> " << unit
    << ". Noise check: residuals <span id=\"noise_scale\">" << num(r.noise_scale)
    << "</span> x the stated noise (" << r.noise_dof << " degrees of freedom, consistent range "
    << num(r.noise_scale_low) << "-" << num(r.noise_scale_high) << "), robust scale "
    << num(r.robust_scale) << ": <b id=\"verdict\">" << esc(r.noise_verdict) << "</b>.</p>\n";
  for (const auto& w : r.warnings) h << "<p class=\"warn\">WARNING: " << esc(w) << "</p>\n";
  h << "<img src=\"residuals.png\" alt=\"residuals.png: residual per pose\">\n";
  h << "<table><tr><th>#</th><th>observation</th><th>residual (" << unit << ")</th><th>fitted</th>"
    << "<th>pose corr. mm</th><th>deg</th><th>chi2</th><th>outlier</th></tr>\n";
  for (std::size_t j = 0; j < n; ++j) {
    const auto& o = r.observations[j];
    h << "<tr><td>" << j << "</td><td>" << esc(o.label) << "</td>"
      << cell("obs_rms_" + std::to_string(j), o.rms) << "<td>" << num(o.rms_fitted) << "</td><td>"
      << num(o.pose_correction_mm) << "</td><td>" << num(o.pose_correction_deg) << "</td><td>"
      << num(o.chi2) << "</td><td>" << (o.outlier ? "<b class=\"warn\">yes</b>" : "")
      << "</td></tr>\n";
  }
  h << "</table>\n<h2>The pose set seen from the sensor</h2>\n"
       "<img src=\"poses.png\" alt=\"poses.png: the pose set seen from the sensor\">\n";
  h << "<p>Observability: " << esc(r.observability.diagnosis) << "</p>\n";
  for (const auto& g : r.guidance) h << "<p>Advice: " << esc(g) << "</p>\n";
  h << "</body></html>\n";
  const auto page = dir / "index.html";
  std::ofstream out(page);
  out << h.str();
  if (!out) {
    *error = "cannot write " + page.string();
    return false;
  }
  return true;
}

}  // namespace seamtrack::calib
