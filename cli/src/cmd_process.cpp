// seamtrack process: run the vision pipeline on image files.
//
//   seamtrack process --sensor FILE [--joint TYPE] [--method M] IMAGE...|DIR
//                     [--stripe-csv FILE] [--overlay DIR] [--roi X,Y,W,H] [--bit-depth N]
//                     [--max-gap MM] [--window Y,HALF]
//
// Prints one JSON object per image and line (docs/conventions.md, "Files"): file,
// status, p_S_mm, alpha_rad, gap_mm, mismatch_mm, quality, column (full-frame
// sub-pixel column), plus width_mm, joint, method, valid_columns and, for
// status error, "error" with the reason. Values are null where there is no
// measurement (no_line, no_seam, error); a low_quality result keeps its
// values so the user can see what was not trusted.
//
// The ROI of an image: --roi, else the "roi" of a ground-truth JSON beside it
// (NNN.json next to NNN.png, as the renderer writes), else the sensor
// model's roi; a full-frame image (the sensor's size, as seamtrackd's recorder
// writes them) is cut to it. The full scale of a 16-bit image: --bit-depth, else the
// sidecar's "bit_depth", else 12 bit when no pixel exceeds 4095 and 16 bit
// otherwise. --window Y,HALF: look for the seam only within y_S = Y +- HALF
// mm (vision::SeamWindow, what the daemon's tracking passes). A missing, unreadable or wrong-sized
// image gives status error for that file; the others are still processed; the exit status is 1 when
// any file failed, 2 for bad usage (sensor model, options), else 0.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "command.hpp"
#include "output.hpp"
#include "progress.hpp"
#include "seamtrack/core/config.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/vision/pipeline.hpp"

namespace seamtrack::cli {
namespace {

namespace fs = std::filesystem;
using vision::Pipeline;
using vision::PipelineConfig;
using vision::PipelineDetail;

struct Options {
  std::string sensor;
  std::string joint = "butt";
  std::string method = "gaussian";
  std::vector<std::string> inputs;
  std::string stripe_csv;
  std::string overlay;
  std::string roi;
  std::optional<int> bit_depth;  // unset: sidecar, else 12 or 16
  bool force = false;
  bool quiet = false;
  double max_gap_mm = vision::SeamParams{}.max_gap_mm;
  std::string window;  // "Y,HALF" (mm), empty: none
};

// Reads an image with libpng's and OpenCV's own warnings held back (they
// would print before, and unlike, the tool's one line about the file): fd 2
// points at /dev/null for the duration. The tool is single-threaded here.
cv::Mat read_image_quietly(const std::string& file) {
  std::fflush(stderr);
  const int saved = ::dup(STDERR_FILENO);
  const int null_fd = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
  if (saved >= 0 && null_fd >= 0) ::dup2(null_fd, STDERR_FILENO);
  cv::Mat img;
  try {
    img = cv::imread(file, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    img = cv::Mat();
  }
  if (saved >= 0) {
    ::dup2(saved, STDERR_FILENO);
    ::close(saved);
  }
  if (null_fd >= 0) ::close(null_fd);
  return img;
}

bool is_image(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return ext == ".png" || ext == ".pgm" || ext == ".tif" || ext == ".tiff" || ext == ".bmp";
}

// Expands directories into their images (sorted); keeps files as given.
std::vector<std::string> expand(const std::vector<std::string>& inputs) {
  std::vector<std::string> out;
  for (const std::string& in : inputs) {
    std::error_code ec;
    if (fs::is_directory(in, ec)) {
      std::vector<std::string> files;
      for (const auto& e : fs::directory_iterator(in, ec))
        if (e.is_regular_file() && is_image(e.path())) files.push_back(e.path().string());
      std::sort(files.begin(), files.end());
      out.insert(out.end(), files.begin(), files.end());
    } else {
      out.push_back(in);
    }
  }
  return out;
}

std::optional<Roi> parse_roi(const std::string& text) {
  Roi r;
  char c1 = 0, c2 = 0, c3 = 0;
  std::istringstream is(text);
  if (!(is >> r.x >> c1 >> r.y >> c2 >> r.width >> c3 >> r.height) || c1 != ',' || c2 != ',' ||
      c3 != ',')
    return std::nullopt;
  return r;
}

// "Y,HALF" (mm) as a search window, unchecked (validate() says what is wrong).
std::optional<vision::SeamWindow> parse_window(const std::string& text) {
  vision::SeamWindow w;
  char comma = 0;
  std::istringstream is(text);
  std::string rest;
  if (!(is >> w.center_y_mm >> comma >> w.half_width_mm) || comma != ',' || (is >> rest))
    return std::nullopt;
  return w;
}

struct Sidecar {
  std::optional<Roi> roi;
  std::optional<int> bit_depth;
};

Sidecar read_sidecar(const fs::path& image) {
  Sidecar s;
  fs::path json = image;
  json.replace_extension(".json");
  std::ifstream in(json);
  if (!in) return s;
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    if (j.contains("roi") && j["roi"].is_object()) {
      const auto& r = j["roi"];
      s.roi = Roi{r.at("x").get<int>(), r.at("y").get<int>(), r.at("width").get<int>(),
                  r.at("height").get<int>()};
    }
    if (j.contains("bit_depth") && j["bit_depth"].is_number_integer())
      s.bit_depth = j["bit_depth"].get<int>();
  } catch (const std::exception&) {
    // Not a ground-truth file: ignore it.
  }
  return s;
}

nlohmann::json result_json(const std::string& file, const SeamMeasurement& m, const Options& o,
                           int valid_columns, const std::string& error) {
  nlohmann::json j;
  j["file"] = file;
  j["status"] = std::string(to_string(m.status));
  const bool has = m.status == SeamStatus::kOk || m.status == SeamStatus::kLowQuality;
  if (has) {
    j["p_S_mm"] = {m.p_S.x(), m.p_S.y(), m.p_S.z()};
    j["alpha_rad"] = m.alpha_rad;
    // Unknown is null: a figure the joint does not define (a lap's gap, a
    // fillet's mismatch) or the frame cannot give (a V-groove's width with a
    // top plate out of view) is NaN in the measurement.
    const auto known = [](double v) {
      return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
    };
    j["gap_mm"] = known(m.gap_mm);
    j["mismatch_mm"] = known(m.mismatch_mm);
    j["quality"] = m.quality;
    j["column"] = m.column;
    j["width_mm"] = known(m.width_mm);
  } else {
    for (const char* k :
         {"p_S_mm", "alpha_rad", "gap_mm", "mismatch_mm", "quality", "column", "width_mm"})
      j[k] = nullptr;
  }
  j["joint"] = o.joint;
  j["method"] = o.method;
  if (valid_columns >= 0)
    j["valid_columns"] = valid_columns;
  else
    j["valid_columns"] = nullptr;
  if (!error.empty()) j["error"] = error;
  return j;
}

// Image with the stripe (green), the segments (the seam's feature lines
// yellow, the others blue) and the seam point (red cross, or orange when not
// ok) drawn on it, upscaled 2x for legibility.
cv::Mat overlay(const cv::Mat& image, const Roi& roi, const SensorModel& sensor,
                const PipelineDetail& d, const SeamMeasurement& m, double full_scale) {
  constexpr int kScale = 2;
  cv::Mat gray8;
  image.convertTo(gray8, CV_8U, 255.0 / full_scale);
  cv::Mat big;
  cv::resize(gray8, big, cv::Size(), kScale, kScale, cv::INTER_NEAREST);
  cv::Mat bgr;
  cv::cvtColor(big, bgr, cv::COLOR_GRAY2BGR);
  auto to_px = [&](double u_full, double v_full) {
    return cv::Point2d((u_full - roi.x + 0.5) * kScale - 0.5,
                       (v_full - roi.y + 0.5) * kScale - 0.5);
  };
  for (int i = 0; i < d.stripe.count; ++i) {
    if (!d.stripe.valid[static_cast<std::size_t>(i)]) continue;
    const cv::Point2d p =
        to_px(d.stripe.full_column(i), d.stripe.row_px[static_cast<std::size_t>(i)]);
    cv::circle(bgr, p, 0, cv::Scalar(0, 220, 0), 1);
  }
  auto is_feature = [&](int s) {
    for (int k = 0; k < d.features.seg_count; ++k)
      if (d.features.seg[k] == s) return true;
    return false;
  };
  for (int s = 0; s < d.segments.count; ++s) {
    const vision::Segment& seg = d.segments.seg[static_cast<std::size_t>(s)];
    const auto a = sensor.project_S(Eigen::Vector3d(0.0, seg.start.x(), seg.start.y()));
    const auto b = sensor.project_S(Eigen::Vector3d(0.0, seg.end.x(), seg.end.y()));
    if (!a || !b) continue;
    const cv::Scalar colour = is_feature(s) ? cv::Scalar(0, 230, 255) : cv::Scalar(255, 120, 0);
    cv::line(bgr, to_px(a->x(), a->y()), to_px(b->x(), b->y()), colour, 1, cv::LINE_AA);
  }
  std::string label = std::string(to_string(m.status));
  if (m.status == SeamStatus::kOk || m.status == SeamStatus::kLowQuality) {
    if (const auto p = sensor.project_S(m.p_S)) {
      const cv::Point2d c = to_px(p->x(), p->y());
      const cv::Scalar colour =
          m.status == SeamStatus::kOk ? cv::Scalar(0, 0, 255) : cv::Scalar(0, 140, 255);
      cv::drawMarker(bgr, c, colour, cv::MARKER_CROSS, 16, 1, cv::LINE_AA);
      cv::circle(bgr, c, 6, colour, 1, cv::LINE_AA);
    }
    char buf[160];
    std::snprintf(buf, sizeof buf, " q=%.2f y=%.3f z=%.3f mm a=%.2f deg col=%.1f", m.quality,
                  m.p_S.y(), m.p_S.z(), m.alpha_rad * 180.0 / M_PI, m.column);
    label += buf;
  }
  cv::putText(bgr, label, cv::Point(6, 16), cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  return bgr;
}

int run(const Options& o) {
  SensorModel sensor;
  try {
    sensor = load_sensor_model(o.sensor);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "seamtrack process: %s\n", e.what());
    return 2;
  }
  const auto joint = joint_type_from_string(o.joint);
  if (!joint) {
    std::fprintf(
        stderr,
        "seamtrack process: --joint: unknown joint type '%s' (butt, lap, fillet, v_groove)\n",
        o.joint.c_str());
    return 2;
  }
  const auto method = vision::stripe_method_from_string(o.method);
  if (!method) {
    std::fprintf(stderr,
                 "seamtrack process: --method: unknown method '%s' (centroid, gaussian, steger)\n",
                 o.method.c_str());
    return 2;
  }
  std::optional<Roi> forced_roi;
  if (!o.roi.empty()) {
    forced_roi = parse_roi(o.roi);
    if (!forced_roi || !forced_roi->inside(sensor.image)) {
      std::fprintf(
          stderr, "seamtrack process: --roi: '%s' is not X,Y,W,H inside the %d x %d sensor image\n",
          o.roi.c_str(), sensor.image.width, sensor.image.height);
      return 2;
    }
  }
  std::optional<vision::SeamWindow> window;
  if (!o.window.empty()) {
    window = parse_window(o.window);
    const std::string why = window ? window->validate() : "expected Y,HALF in mm";
    if (!why.empty()) {
      std::fprintf(stderr, "seamtrack process: --window: '%s': %s\n", o.window.c_str(),
                   why.c_str());
      return 2;
    }
  }
  if (!(o.max_gap_mm > 0.0 && o.max_gap_mm <= 50.0)) {
    std::fprintf(stderr, "seamtrack process: --max-gap must be in (0, 50] mm, got %g\n",
                 o.max_gap_mm);
    return 2;
  }
  if (o.bit_depth && (*o.bit_depth < 8 || *o.bit_depth > 16)) {
    std::fprintf(stderr, "seamtrack process: --bit-depth must be 8..16, got %d\n", *o.bit_depth);
    return 2;
  }
  const std::vector<std::string> files = expand(o.inputs);
  if (files.empty()) {
    std::fprintf(stderr, "seamtrack process: no images given (or the directories hold none)\n");
    return 2;
  }
  // Outputs: staged, and moved into place once every image is processed.
  std::string why;
  std::optional<StagedDir> overlay_dir;
  if (!o.overlay.empty()) {
    overlay_dir = StagedDir::prepare(o.overlay, o.force, "--overlay", &why);
    if (!overlay_dir) {
      std::fprintf(stderr, "seamtrack process: %s\n", why.c_str());
      return 2;
    }
  }
  std::optional<StagedFile> csv_file;
  std::ofstream csv;
  if (!o.stripe_csv.empty()) {
    csv_file = StagedFile::prepare(o.stripe_csv, o.force, "--stripe-csv", &why);
    if (!csv_file) {
      std::fprintf(stderr, "seamtrack process: %s\n", why.c_str());
      return 2;
    }
    csv.open(csv_file->work());
    if (!csv) {
      std::fprintf(stderr, "seamtrack process: --stripe-csv: cannot write %s\n",
                   o.stripe_csv.c_str());
      return 2;
    }
    csv << "file,column,row,valid,peak,width_px\n";
  }

  // One pipeline per full scale (configured once, reused for every image).
  std::map<int, std::unique_ptr<Pipeline>> pipelines;
  auto pipeline_for = [&](int full_scale) -> Pipeline& {
    auto& p = pipelines[full_scale];
    if (!p) {
      PipelineConfig cfg;
      cfg.sensor = sensor;
      cfg.stripe.method = *method;
      cfg.stripe.full_scale_16 = full_scale;
      cfg.seam.joint = *joint;
      cfg.seam.max_gap_mm = o.max_gap_mm;
      p = std::make_unique<Pipeline>(cfg);
    }
    return *p;
  };

  int failed = 0;
  Progress progress(o.quiet);
  progress.phase("process, images", files.size());
  for (const std::string& file : files) {
    progress.step();
    SeamMeasurement m;
    m.joint = *joint;
    std::string error;
    int valid_columns = -1;
    std::error_code ec;
    cv::Mat img;
    Roi roi = sensor.roi;
    if (const std::string problem = input_file_problem(file); !problem.empty()) {
      error = problem;
    } else {
      img = read_image_quietly(file);
      if (img.empty()) error = "cannot read the image (not an image file, or corrupt)";
    }
    Sidecar side;
    if (error.empty()) {
      side = read_sidecar(file);
      if (forced_roi)
        roi = *forced_roi;
      else if (side.roi)
        roi = *side.roi;
      if (img.type() != CV_8UC1 && img.type() != CV_16UC1) {
        error = "image must be single-channel 8 or 16 bit, this one has " +
                std::to_string(img.channels()) + " channel(s) of " +
                (img.depth() == CV_8U    ? "8"
                 : img.depth() == CV_16U ? "16"
                                         : "other") +
                " bit";
      } else if (img.cols == sensor.image.width && img.rows == sensor.image.height &&
                 (img.cols != roi.width || img.rows != roi.height) && roi.inside(sensor.image)) {
        // A full frame (seamtrackd's recorder writes them): the ROI cut out of it.
        img = img(cv::Rect(roi.x, roi.y, roi.width, roi.height)).clone();
      } else if (img.cols != roi.width || img.rows != roi.height) {
        error = "image is " + std::to_string(img.cols) + " x " + std::to_string(img.rows) +
                ", expected the ROI's " + std::to_string(roi.width) + " x " +
                std::to_string(roi.height) + " (ROI x " + std::to_string(roi.x) + ", y " +
                std::to_string(roi.y) + "; give --roi X,Y,W,H for another ROI)";
      } else if (!roi.inside(sensor.image)) {
        error = "ROI is not inside the sensor image";
      }
    }
    int full_scale = 255;
    if (error.empty() && img.depth() == CV_16U) {
      int bits = o.bit_depth ? *o.bit_depth : side.bit_depth.value_or(0);
      if (bits < 9 || bits > 16) {
        double mx = 0.0;
        cv::minMaxLoc(img, nullptr, &mx);
        bits = mx > 4095.0 ? 16 : 12;
      }
      full_scale = (1 << bits) - 1;
    }
    PipelineDetail* detail_ptr = nullptr;
    std::unique_ptr<PipelineDetail> detail;
    if (error.empty()) {
      Pipeline& p = pipeline_for(full_scale);
      detail = std::make_unique<PipelineDetail>(p);
      detail_ptr = detail.get();
      m = p.process(img, roi, detail_ptr, window ? &*window : nullptr);
      if (m.status == SeamStatus::kError) error = std::string(vision::to_string(detail->error));
      valid_columns = detail->stripe.valid_count;
    }
    if (!error.empty()) {
      m.status = SeamStatus::kError;
      ++failed;
      std::fprintf(stderr, "seamtrack process: %s: %s\n", file.c_str(), error.c_str());
    }
    std::printf("%s\n", result_json(file, m, o, valid_columns, error).dump().c_str());
    std::fflush(stdout);
    if (detail_ptr && csv) {
      for (int i = 0; i < detail->stripe.count; ++i) {
        const auto k = static_cast<std::size_t>(i);
        csv << file << ',' << detail->stripe.full_column(i) << ',';
        if (detail->stripe.valid[k]) {
          char buf[96];
          std::snprintf(buf, sizeof buf, "%.4f,1,%.1f,%.3f", detail->stripe.row_px[k],
                        detail->stripe.peak[k], detail->stripe.width_px[k]);
          csv << buf << '\n';
        } else {
          csv << ",0,,\n";
        }
      }
    }
    if (detail_ptr && !o.overlay.empty()) {
      // <parent dir>_<stem>_overlay.png: images of several directories do not collide.
      const fs::path src(file);
      const std::string parent = src.parent_path().filename().string();
      const fs::path out = overlay_dir->work() / ((parent.empty() ? "" : parent + "_") +
                                                  src.stem().string() + "_overlay.png");
      const cv::Mat ov = overlay(img, roi, sensor, *detail, m, full_scale);
      bool ok = false;
      try {
        ok = cv::imwrite(out.string(), ov);
      } catch (const cv::Exception&) {
        ok = false;
      }
      if (!ok) {
        std::fprintf(stderr, "seamtrack process: %s: cannot write overlay %s\n", file.c_str(),
                     overlay_dir->shown(out).string().c_str());
        ++failed;
      }
    }
  }
  progress.finish();
  if (csv_file) {
    csv.close();
    if (!csv) {
      std::fprintf(stderr, "seamtrack process: --stripe-csv: write error on %s\n",
                   o.stripe_csv.c_str());
      return 1;
    }
    if (!csv_file->commit(&why)) {
      std::fprintf(stderr, "seamtrack process: --stripe-csv: %s\n", why.c_str());
      return 1;
    }
  }
  if (overlay_dir && !overlay_dir->commit(&why)) {
    std::fprintf(stderr, "seamtrack process: --overlay: %s\n", why.c_str());
    return 1;
  }
  return failed > 0 ? 1 : 0;
}

void setup_process(CLI::App& app) {
  auto* cmd = app.add_subcommand("process",
                                 "Run the vision pipeline on image files: one JSON line per image");
  static Options o;
  cmd->add_option("--sensor", o.sensor, "sensor model (sensor.yaml)")->required();
  cmd->add_option("--joint", o.joint, "joint type: butt, lap, fillet, v_groove")
      ->capture_default_str();
  cmd->add_option("--method", o.method, "stripe method: centroid, gaussian, steger")
      ->capture_default_str();
  cmd->add_option("--stripe-csv", o.stripe_csv,
                  "write the per-column stripe (file,column,row,valid,...; full-frame)");
  cmd->add_option("--overlay", o.overlay,
                  "write <stem>_overlay.png with stripe, segments and seam into this directory");
  cmd->add_option(
      "--roi", o.roi,
      "ROI of the images, X,Y,W,H full-frame (default: sidecar JSON, else the sensor's)");
  cmd->add_option("--max-gap", o.max_gap_mm,
                  "the joint's widest butt / root gap, mm: a wider one is low_quality")
      ->capture_default_str();
  cmd->add_option("--window", o.window,
                  "search window Y,HALF (mm, y_S): the seam only within Y +- HALF (tracking)");
  cmd->add_option("--bit-depth", o.bit_depth,
                  "bits of 16-bit images, 8..16 (default: sidecar JSON, else 12 or 16)");
  cmd->add_flag("--force", o.force, "replace an existing --overlay folder or --stripe-csv file");
  cmd->add_flag("--quiet", o.quiet, "no progress line on stderr");
  cmd->add_option("IMAGES", o.inputs, "image files or directories of images")->required();
  cmd->callback([] { set_exit_code(run(o)); });
}

}  // namespace
}  // namespace seamtrack::cli

SEAMTRACK_COMMAND(seamtrack::cli::setup_process)
