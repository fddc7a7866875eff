#include "seamtrack/calib/intrinsics.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace seamtrack::calib {
namespace {

constexpr double kBlackLevel = 0.1 * 255.0;
constexpr double kWhiteLevel = 0.9 * 255.0;
constexpr int kSubPixWindow = 6;
// An image whose reprojection RMS exceeds this multiple of the median is
// reported.
constexpr double kBadImageFactor = 3.0;
constexpr double kGoodRmsPx = 0.5;

}  // namespace

ChessboardDetection detect_chessboard(const cv::Mat& gray_in, const ChessboardSpec& board) {
  ChessboardDetection d;
  if (gray_in.empty() || gray_in.type() != CV_8UC1) {
    d.error = "expected an 8-bit grey image";
    return d;
  }
  const cv::Size pattern(board.cols, board.rows);
  std::vector<cv::Point2f> corners;
  bool found = false;
  try {
    found = cv::findChessboardCorners(gray_in, pattern, corners,
                                      cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
  } catch (const cv::Exception& e) {
    d.error = e.what();
    return d;
  }
  if (!found || corners.size() != static_cast<std::size_t>(board.cols * board.rows)) {
    d.error = "board not found";
    return d;
  }
  cv::cornerSubPix(gray_in, corners, cv::Size(kSubPixWindow, kSubPixWindow), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
  // Half-turn ambiguity: the square diagonally outside corner 0 must be black.
  if ((board.cols + board.rows) % 2 == 1) {
    const cv::Point2f c0 = corners[0];
    const cv::Point2f dx = corners[1] - c0;
    const cv::Point2f dy = corners[static_cast<std::size_t>(board.cols)] - c0;
    const cv::Point2f p = c0 - 0.5f * dx - 0.5f * dy;
    const int u = static_cast<int>(std::lround(p.x)), v = static_cast<int>(std::lround(p.y));
    if (u >= 0 && v >= 0 && u < gray_in.cols && v < gray_in.rows) {
      const cv::Point2f q =
          corners.back() + 0.5f * dx + 0.5f * dy;  // its opposite (white when in order)
      const int uq = static_cast<int>(std::lround(q.x)), vq = static_cast<int>(std::lround(q.y));
      const bool q_inside = uq >= 0 && vq >= 0 && uq < gray_in.cols && vq < gray_in.rows;
      const double a = gray_in.at<std::uint8_t>(v, u);
      const double b = q_inside ? gray_in.at<std::uint8_t>(vq, uq) : 255.0 - a;
      if (a > b) std::reverse(corners.begin(), corners.end());
    }
  }
  for (const auto& c : corners) d.uv.emplace_back(c.x, c.y);
  d.found = true;
  return d;
}

cv::Mat render_chessboard(const SensorModel& sensor, const ChessboardSpec& board,
                          const Transform& T_K_T, int supersample) {
  cv::Mat img(sensor.image.height, sensor.image.width, CV_8UC1);
  const Transform T_T_K = T_K_T.inverse();
  const Eigen::Vector3d c_T = T_T_K.translation();
  const int ss = std::max(supersample, 1);
  const double s = board.square_mm;
  for (int v = 0; v < img.rows; ++v) {
    for (int u = 0; u < img.cols; ++u) {
      double acc = 0.0;
      for (int a = 0; a < ss; ++a) {
        for (int b = 0; b < ss; ++b) {
          const Eigen::Vector2d uv(u + (a + 0.5) / ss - 0.5, v + (b + 0.5) / ss - 0.5);
          const auto ray = sensor.ray_K(uv);
          double value = kWhiteLevel * 0.5;  // background outside the board
          if (ray) {
            const Eigen::Vector3d d_T = T_T_K.linear() * *ray;
            if (std::abs(d_T.z()) > 1e-12) {
              const double lambda = -c_T.z() / d_T.z();
              if (lambda > 0.0) {
                const Eigen::Vector3d p = c_T + lambda * d_T;
                // Squares i in [-1, cols], j in [-1, rows]; the outer ring is the margin.
                const double i = std::floor(p.x() / s) + 1.0, j = std::floor(p.y() / s) + 1.0;
                const bool on_board =
                    i >= -1.0 && j >= -1.0 && i <= board.cols + 1.0 && j <= board.rows + 1.0;
                if (on_board) {
                  const bool margin = i < 0.0 || j < 0.0 || i > board.cols || j > board.rows;
                  const bool black = !margin && static_cast<long>(i + j) % 2 == 0;
                  value = black ? kBlackLevel : kWhiteLevel;
                }
              }
            }
          }
          acc += value;
        }
      }
      img.at<std::uint8_t>(v, u) = cv::saturate_cast<std::uint8_t>(acc / (ss * ss));
    }
  }
  return img;
}

IntrinsicsResult calibrate_intrinsics(const std::vector<std::pair<std::string, cv::Mat>>& images,
                                      const ChessboardSpec& board, const SensorModel& base,
                                      const IntrinsicsOptions& options) {
  IntrinsicsResult r;
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> image;
  std::vector<cv::Point3f> obj;
  for (const auto& c : board.corners_T()) obj.emplace_back(c.x(), c.y(), 0.0f);
  for (const auto& [name, img] : images) {
    if (img.cols != base.image.width || img.rows != base.image.height) {
      r.rejected.push_back(name);
      r.warnings.push_back(name + ": " + std::to_string(img.cols) + " x " +
                           std::to_string(img.rows) + " is not the sensor's full frame (" +
                           std::to_string(base.image.width) + " x " +
                           std::to_string(base.image.height) + "), skipped");
      continue;
    }
    const ChessboardDetection det = detect_chessboard(img, board);
    if (!det.found) {
      r.rejected.push_back(name);
      r.warnings.push_back(name + ": no chessboard found, skipped");
      continue;
    }
    std::vector<cv::Point2f> pts;
    for (const auto& uv : det.uv)
      pts.emplace_back(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
    object.push_back(obj);
    image.push_back(pts);
    r.used.push_back(name);
  }
  if (static_cast<int>(r.used.size()) < options.min_images) {
    r.error = "only " + std::to_string(r.used.size()) + " usable chessboard images, at least " +
              std::to_string(options.min_images) +
              " needed (15-30 with the board tilted 20-40 deg in varied directions)";
    return r;
  }
  cv::Matx33d K(base.camera.fx, 0, base.camera.cx, 0, base.camera.fy, base.camera.cy, 0, 0, 1);
  cv::Mat dist = cv::Mat::zeros(5, 1, CV_64F);
  int flags = cv::CALIB_USE_INTRINSIC_GUESS;
  if (options.fix_k3) flags |= cv::CALIB_FIX_K3;
  if (options.fix_k2) flags |= cv::CALIB_FIX_K2;
  if (options.fix_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (options.fix_principal_point) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat std_intr, std_extr, per_view;
  try {
    r.rms_px = cv::calibrateCamera(
        object, image, cv::Size(base.image.width, base.image.height), K, dist, rvecs, tvecs,
        std_intr, std_extr, per_view, flags,
        cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12));
  } catch (const cv::Exception& e) {
    r.error = std::string("OpenCV calibrateCamera failed: ") + e.what();
    return r;
  }
  r.camera = base.camera;
  r.camera.fx = K(0, 0);
  r.camera.fy = K(1, 1);
  r.camera.cx = K(0, 2);
  r.camera.cy = K(1, 2);
  r.camera.dist.fill(0.0);
  for (int i = 0; i < 5; ++i) r.camera.dist[static_cast<std::size_t>(i)] = dist.at<double>(i);
  r.camera.dist_count = 5;
  r.sigma.fx = std_intr.at<double>(0);
  r.sigma.fy = std_intr.at<double>(1);
  r.sigma.cx = std_intr.at<double>(2);
  r.sigma.cy = std_intr.at<double>(3);
  for (int i = 0; i < 5; ++i)
    r.sigma.dist[static_cast<std::size_t>(i)] = std_intr.at<double>(4 + i);
  for (int i = 0; i < per_view.rows; ++i) r.per_image_rms_px.push_back(per_view.at<double>(i));
  std::vector<double> sorted = r.per_image_rms_px;
  std::sort(sorted.begin(), sorted.end());
  const double med = sorted[sorted.size() / 2];
  for (std::size_t i = 0; i < r.per_image_rms_px.size(); ++i) {
    if (r.per_image_rms_px[i] > kBadImageFactor * med) {
      r.warnings.push_back(r.used[i] + ": reprojection RMS " +
                           std::to_string(r.per_image_rms_px[i]) + " px, far above the median " +
                           std::to_string(med) + " px: check this image");
    }
  }
  if (r.rms_px > kGoodRmsPx) {
    r.warnings.push_back(
        "reprojection RMS " + std::to_string(r.rms_px) +
        " px is above 0.5 px: check focus, board flatness and the corner detection");
  }
  if (!(r.camera.fx > 0.0) || !std::isfinite(r.camera.fx)) {
    r.error = "calibrateCamera returned an invalid focal length";
    return r;
  }
  r.ok = true;
  return r;
}

}  // namespace seamtrack::calib
