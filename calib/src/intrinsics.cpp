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
// A reprojection RMS above this is no camera model of these images: refused.
constexpr double kRefuseRmsPx = 2.0;
// Images beyond kBadImageFactor x the median that may be left out, as a
// share of the images (more: the set is refused as inconsistent).
constexpr double kMaxBadImageFraction = 0.3;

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
  if (!(board.square_mm > 0.0) || !std::isfinite(board.square_mm) || board.cols < 2 ||
      board.rows < 2) {
    r.error = "impossible board: square size " + std::to_string(board.square_mm) + " mm, " +
              std::to_string(board.cols) + " x " + std::to_string(board.rows) +
              " inner corners (the square size must be > 0, at least 2 x 2 corners)";
    return r;
  }
  int flags = cv::CALIB_USE_INTRINSIC_GUESS;
  if (options.fix_k3) flags |= cv::CALIB_FIX_K3;
  if (options.fix_k2) flags |= cv::CALIB_FIX_K2;
  if (options.fix_k1) flags |= cv::CALIB_FIX_K1;
  if (options.fix_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (options.fix_principal_point) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
  // One solve; the start (and the value of every fixed parameter) is the
  // input model's.
  cv::Mat std_intr, per_view;
  cv::Matx33d K;
  cv::Mat dist;
  auto solve = [&](const std::vector<std::size_t>& idx) {
    std::vector<std::vector<cv::Point3f>> ob;
    std::vector<std::vector<cv::Point2f>> im;
    for (std::size_t i : idx) {
      ob.push_back(object[i]);
      im.push_back(image[i]);
    }
    K = cv::Matx33d(base.camera.fx, 0, base.camera.cx, 0, base.camera.fy, base.camera.cy, 0, 0, 1);
    dist = cv::Mat::zeros(5, 1, CV_64F);
    for (int i = 0; i < 5 && i < base.camera.dist_count; ++i)
      dist.at<double>(i) = base.camera.dist[static_cast<std::size_t>(i)];
    std::vector<cv::Mat> rvecs, tvecs;
    cv::Mat std_extr;
    return cv::calibrateCamera(
        ob, im, cv::Size(base.image.width, base.image.height), K, dist, rvecs, tvecs, std_intr,
        std_extr, per_view, flags,
        cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12));
  };
  std::vector<std::size_t> idx(r.used.size());
  for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  try {
    r.rms_px = solve(idx);
    // An image far off the rest (another board, a blurred or moved one) is
    // left out and named, the worst first, while the others stay enough.
    std::vector<std::string> left_out;
    for (;;) {
      std::vector<double> e;
      for (int i = 0; i < per_view.rows; ++i) e.push_back(per_view.at<double>(i));
      std::vector<double> sorted = e;
      std::sort(sorted.begin(), sorted.end());
      const double med = sorted[sorted.size() / 2];
      const std::size_t worst =
          static_cast<std::size_t>(std::max_element(e.begin(), e.end()) - e.begin());
      if (!(e[worst] > kBadImageFactor * med && e[worst] > kGoodRmsPx)) break;
      if (static_cast<int>(idx.size()) - 1 < options.min_images ||
          static_cast<double>(left_out.size() + 1) > kMaxBadImageFraction * r.used.size())
        break;
      left_out.push_back(r.used[idx[worst]]);
      r.warnings.push_back(r.used[idx[worst]] + ": reprojection RMS " + std::to_string(e[worst]) +
                           " px, far above the other images' median " + std::to_string(med) +
                           " px: left out; check this image");
      idx.erase(idx.begin() + static_cast<std::ptrdiff_t>(worst));
      r.rms_px = solve(idx);
    }
    std::vector<std::string> used;
    for (std::size_t i : idx) used.push_back(r.used[i]);
    for (const auto& n : left_out) r.rejected.push_back(n);
    r.used = used;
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
  if (!(r.rms_px <= kRefuseRmsPx)) {
    r.error = "reprojection RMS " + std::to_string(r.rms_px) + " px: the model does not fit the " +
              "images (the board size, the corner count or the start model is wrong), refused";
    return r;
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
  // Observability: a free parameter whose 1-sigma exceeds its magnitude is
  // not determined by these images; the model is refused (fix it instead).
  // The tangential terms are left out of the test: near zero on any good
  // lens, their sigma exceeds their value without the model being wrong.
  struct Free {
    const char* name;
    double value, sigma;
    bool free;
    const char* advice;
  };
  const Free params[] = {
      {"fx", r.camera.fx, r.sigma.fx, true, "more images at varied distances and tilts"},
      {"fy", r.camera.fy, r.sigma.fy, true, "more images at varied distances and tilts"},
      {"cx", r.camera.cx, r.sigma.cx, !options.fix_principal_point,
       "keep the principal point from the model (drop --free-principal-point)"},
      {"cy", r.camera.cy, r.sigma.cy, !options.fix_principal_point,
       "keep the principal point from the model (drop --free-principal-point)"},
      {"k1", r.camera.dist[0], r.sigma.dist[0], !options.fix_k1,
       "images with the board in the corners of the view, or fix k1 at the model's value "
       "(--fix-k1)"},
      {"k2", r.camera.dist[1], r.sigma.dist[1], !options.fix_k2,
       "fix k2 at the model's value (--fix-k2) unless the images fill the corners at strong tilts"},
  };
  std::string unobservable;
  for (const auto& p : params) {
    if (!p.free) continue;
    if (!(p.sigma <= std::abs(p.value)) || !std::isfinite(p.sigma)) {
      unobservable += std::string(unobservable.empty() ? "" : "; ") + p.name + " = " +
                      std::to_string(p.value) + " +- " + std::to_string(p.sigma) + " (" + p.advice +
                      ")";
    }
  }
  if (!unobservable.empty()) {
    r.error = "not observable from these images, refused (1-sigma larger than the value): " +
              unobservable;
    return r;
  }
  r.ok = true;
  return r;
}

}  // namespace seamtrack::calib
