// Ground-truth files: JSON form of GroundTruth (ground_truth.hpp).
#include "seamtrack/sim/ground_truth.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

namespace seamtrack::sim {

namespace {

using nlohmann::json;

constexpr char kFormat[] = "seamtrack.ground_truth/1";
// Values are written rounded to these steps (far below any tolerance the
// tests use; keeps the committed files small).
// Values are written rounded to these decimals (far below any tolerance
// the tests use; keeps the committed files small). Rounding as
// round(v * 10^d) / 10^d gives the double nearest the decimal, which the
// JSON writer prints in its short form.
constexpr double kPxScale = 1e7;  // px: 1e-7
constexpr double kMmScale = 1e7;  // mm: 1e-7 (0.1 nm)
constexpr double kFsScale = 1e5;  // fraction of full scale
constexpr double kNsScale = 1e3;  // ns
constexpr double kRadScale = 1e12;

double round_to(double v, double scale) {
  return std::round(v * scale) / scale;
}

json vec3(const Eigen::Vector3d& p, double step) {
  return json::array({round_to(p.x(), step), round_to(p.y(), step), round_to(p.z(), step)});
}

json transform_json(const Transform& T) {
  const auto t = translation_mm(T);
  const auto q = quaternion_wxyz(T);
  return {
      {"t_mm", {round_to(t[0], 1e9), round_to(t[1], 1e9), round_to(t[2], 1e9)}},
      {"q_wxyz",
       {round_to(q[0], 1e12), round_to(q[1], 1e12), round_to(q[2], 1e12), round_to(q[3], 1e12)}}};
}

json num_or_null(double v, double step) {
  return std::isfinite(v) ? json(round_to(v, step)) : json(nullptr);
}

// Reading with errors that name the file and the key.
struct Reader {
  const std::string& source;
  [[noreturn]] void fail(const std::string& key, const std::string& why) const {
    throw std::runtime_error(source + ": " + key + ": " + why);
  }
  const json& at(const json& j, const std::string& key, const std::string& path) const {
    if (!j.is_object() || !j.contains(key)) fail(path + key, "missing key");
    return j.at(key);
  }
  double number(const json& j, const std::string& path) const {
    if (!j.is_number()) fail(path, "expected a number");
    return j.get<double>();
  }
  std::optional<double> number_or_null(const json& j, const std::string& path) const {
    if (j.is_null()) return std::nullopt;
    return number(j, path);
  }
  Eigen::Vector3d vec3(const json& j, const std::string& path) const {
    if (!j.is_array() || j.size() != 3) fail(path, "expected [x, y, z]");
    return {number(j[0], path), number(j[1], path), number(j[2], path)};
  }
  Transform transform(const json& j, const std::string& path) const {
    const json& t = at(j, "t_mm", path + ".");
    const json& q = at(j, "q_wxyz", path + ".");
    if (!t.is_array() || t.size() != 3 || !q.is_array() || q.size() != 4)
      fail(path, "expected {t_mm: [3], q_wxyz: [4]}");
    return make_transform_wxyz(
        {number(t[0], path), number(t[1], path), number(t[2], path)},
        {number(q[0], path), number(q[1], path), number(q[2], path), number(q[3], path)});
  }
};

}  // namespace

std::string ground_truth_to_json(const GroundTruth& gt) {
  json j;
  j["format"] = kFormat;
  j["image"] = {{"width", gt.image.width}, {"height", gt.image.height}};
  j["roi"] = {{"x", gt.roi.x}, {"y", gt.roi.y}, {"width", gt.roi.width}, {"height", gt.roi.height}};
  j["bit_depth"] = gt.bit_depth;
  j["joint"] = std::string(to_string(gt.joint));
  const SeamTruth& s = gt.seam;
  j["seam"] = {
      {"visible", s.visible},
      {"p_S_mm", vec3(s.p_S_mm, kMmScale)},
      {"alpha_rad", round_to(s.alpha_rad, kRadScale)},
      {"gap_mm", round_to(s.gap_mm, kMmScale)},
      {"mismatch_mm", round_to(s.mismatch_mm, kMmScale)},
      {"mismatch_z_S_mm", round_to(s.mismatch_z_S_mm, kMmScale)},
      {"width_mm", round_to(s.width_mm, kMmScale)},
      {"column", num_or_null(s.column, kPxScale)},
      {"row", num_or_null(s.row, kPxScale)},
      {"t_offset_ns", s.t_offset_ns ? json(round_to(*s.t_offset_ns, kNsScale)) : json(nullptr)},
      {"T_B_S", s.T_B_S ? transform_json(*s.T_B_S) : json(nullptr)}};
  j["expect"] = {{"flag", gt.expect_flag}, {"reason", gt.expect_reason}};
  json rows = json::array(), pts = json::array(), peaks = json::array(), drops = json::array(),
       covs = json::array();
  for (std::size_t c = 0; c < gt.row.size(); ++c) {
    rows.push_back(gt.row[c] ? json(round_to(*gt.row[c], kPxScale)) : json(nullptr));
    pts.push_back(c < gt.p_S_mm.size() && gt.p_S_mm[c] ? vec3(*gt.p_S_mm[c], kMmScale)
                                                       : json(nullptr));
    peaks.push_back(c < gt.peak_fs.size() ? round_to(gt.peak_fs[c], kFsScale) : 0.0);
    drops.push_back(c < gt.dropout.size() && gt.dropout[c] ? 1 : 0);
    covs.push_back(c < gt.coverage.size() ? round_to(gt.coverage[c], kFsScale) : 1.0);
  }
  json cols = {
      {"row", rows}, {"p_S_mm", pts}, {"peak_fs", peaks}, {"dropout", drops}, {"coverage", covs}};
  if (!gt.t_offset_ns.empty()) {
    json t = json::array(), poses = json::array();
    for (double v : gt.t_offset_ns) t.push_back(round_to(v, kNsScale));
    for (const Transform& T : gt.T_B_S) poses.push_back(transform_json(T));
    cols["t_offset_ns"] = t;
    cols["T_B_S"] = poses;
  } else {
    cols["t_offset_ns"] = nullptr;
    cols["T_B_S"] = nullptr;
  }
  j["columns"] = cols;
  json extra = json::array();
  for (const ExtraHit& e : gt.extra_hits) {
    extra.push_back({{"column", e.column},
                     {"row", round_to(e.row, kPxScale)},
                     {"p_S_mm", vec3(e.p_S, kMmScale)}});
  }
  j["extra_hits"] = extra;
  json prof = json::array();
  for (const auto& poly : gt.profile_S_mm) {
    json p = json::array();
    for (const auto& q : poly) p.push_back(vec3(q, kMmScale));
    prof.push_back(p);
  }
  j["profile_S_mm"] = prof;
  if (!gt.scenario_json.empty()) {
    j["scenario"] = json::parse(gt.scenario_json, nullptr, false);
  } else {
    j["scenario"] = nullptr;
  }
  return j.dump() + "\n";
}

GroundTruth ground_truth_from_json(const std::string& text, const std::string& source) {
  const Reader rd{source};
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded()) rd.fail("<file>", "not valid JSON");
  if (!j.is_object()) rd.fail("<file>", "expected a JSON object");
  const json& fmt = rd.at(j, "format", "");
  if (!fmt.is_string() || fmt.get<std::string>() != kFormat)
    rd.fail("format", std::string("expected \"") + kFormat + "\"");
  GroundTruth gt;
  const json& im = rd.at(j, "image", "");
  gt.image.width = static_cast<int>(rd.number(rd.at(im, "width", "image."), "image.width"));
  gt.image.height = static_cast<int>(rd.number(rd.at(im, "height", "image."), "image.height"));
  const json& roi = rd.at(j, "roi", "");
  gt.roi = Roi{static_cast<int>(rd.number(rd.at(roi, "x", "roi."), "roi.x")),
               static_cast<int>(rd.number(rd.at(roi, "y", "roi."), "roi.y")),
               static_cast<int>(rd.number(rd.at(roi, "width", "roi."), "roi.width")),
               static_cast<int>(rd.number(rd.at(roi, "height", "roi."), "roi.height"))};
  gt.bit_depth = static_cast<int>(rd.number(rd.at(j, "bit_depth", ""), "bit_depth"));
  const json& jt = rd.at(j, "joint", "");
  const auto joint = jt.is_string() ? joint_type_from_string(jt.get<std::string>()) : std::nullopt;
  if (!joint) rd.fail("joint", "unknown joint type");
  gt.joint = *joint;
  const json& s = rd.at(j, "seam", "");
  const json& vis = rd.at(s, "visible", "seam.");
  if (!vis.is_boolean()) rd.fail("seam.visible", "expected true or false");
  gt.seam.visible = vis.get<bool>();
  gt.seam.p_S_mm = rd.vec3(rd.at(s, "p_S_mm", "seam."), "seam.p_S_mm");
  gt.seam.alpha_rad = rd.number(rd.at(s, "alpha_rad", "seam."), "seam.alpha_rad");
  gt.seam.gap_mm = rd.number(rd.at(s, "gap_mm", "seam."), "seam.gap_mm");
  gt.seam.mismatch_mm = rd.number(rd.at(s, "mismatch_mm", "seam."), "seam.mismatch_mm");
  gt.seam.mismatch_z_S_mm = rd.number(rd.at(s, "mismatch_z_S_mm", "seam."), "seam.mismatch_z_S_mm");
  gt.seam.width_mm = rd.number(rd.at(s, "width_mm", "seam."), "seam.width_mm");
  gt.seam.column =
      rd.number_or_null(rd.at(s, "column", "seam."), "seam.column").value_or(std::nan(""));
  gt.seam.row = rd.number_or_null(rd.at(s, "row", "seam."), "seam.row").value_or(std::nan(""));
  gt.seam.t_offset_ns = rd.number_or_null(rd.at(s, "t_offset_ns", "seam."), "seam.t_offset_ns");
  if (const json& T = rd.at(s, "T_B_S", "seam."); !T.is_null())
    gt.seam.T_B_S = rd.transform(T, "seam.T_B_S");
  const json& ex = rd.at(j, "expect", "");
  gt.expect_flag = rd.at(ex, "flag", "expect.").get<bool>();
  gt.expect_reason = rd.at(ex, "reason", "expect.").get<std::string>();
  const json& cols = rd.at(j, "columns", "");
  const json& rows = rd.at(cols, "row", "columns.");
  const json& pts = rd.at(cols, "p_S_mm", "columns.");
  const json& peaks = rd.at(cols, "peak_fs", "columns.");
  const json& drops = rd.at(cols, "dropout", "columns.");
  const std::size_t W = static_cast<std::size_t>(gt.image.width);
  for (const json* a : {&rows, &pts, &peaks, &drops}) {
    if (!a->is_array() || a->size() != W)
      rd.fail("columns", "every per-column array needs image.width entries");
  }
  gt.row.resize(W);
  gt.p_S_mm.resize(W);
  gt.peak_fs.resize(W);
  gt.dropout.resize(W);
  // Optional (files before the renderer integrated across columns): 1.
  const auto cov_it = cols.find("coverage");
  const json* covs = cov_it != cols.end() && !cov_it->is_null() ? &*cov_it : nullptr;
  if (covs && (!covs->is_array() || covs->size() != W))
    rd.fail("columns.coverage", "needs image.width entries");
  gt.coverage.assign(W, 1.0);
  for (std::size_t c = 0; c < W; ++c) {
    const std::string key = "columns[" + std::to_string(c) + "]";
    gt.row[c] = rd.number_or_null(rows[c], key + ".row");
    if (!pts[c].is_null()) gt.p_S_mm[c] = rd.vec3(pts[c], key + ".p_S_mm");
    gt.peak_fs[c] = rd.number(peaks[c], key + ".peak_fs");
    gt.dropout[c] = rd.number(drops[c], key + ".dropout") != 0.0;
    if (covs) gt.coverage[c] = rd.number((*covs)[c], key + ".coverage");
  }
  const json& tt = rd.at(cols, "t_offset_ns", "columns.");
  if (!tt.is_null()) {
    const json& poses = rd.at(cols, "T_B_S", "columns.");
    if (!tt.is_array() || tt.size() != W || !poses.is_array() || poses.size() != W) {
      rd.fail("columns.t_offset_ns", "needs image.width entries (and as many T_B_S)");
    }
    for (std::size_t c = 0; c < W; ++c) {
      gt.t_offset_ns.push_back(rd.number(tt[c], "columns.t_offset_ns"));
      gt.T_B_S.push_back(rd.transform(poses[c], "columns.T_B_S"));
    }
  }
  for (const json& e : rd.at(j, "extra_hits", "")) {
    ExtraHit h;
    h.column = static_cast<int>(rd.number(rd.at(e, "column", "extra_hits."), "extra_hits.column"));
    h.row = rd.number(rd.at(e, "row", "extra_hits."), "extra_hits.row");
    h.p_S = rd.vec3(rd.at(e, "p_S_mm", "extra_hits."), "extra_hits.p_S_mm");
    gt.extra_hits.push_back(h);
  }
  for (const json& poly : rd.at(j, "profile_S_mm", "")) {
    std::vector<Eigen::Vector3d> p;
    for (const json& q : poly) p.push_back(rd.vec3(q, "profile_S_mm"));
    gt.profile_S_mm.push_back(std::move(p));
  }
  if (j.contains("scenario") && !j["scenario"].is_null()) gt.scenario_json = j["scenario"].dump();
  return gt;
}

void save_ground_truth_json(const GroundTruth& gt, const std::filesystem::path& file) {
  std::ofstream f(file, std::ios::binary);
  if (!f) throw std::runtime_error("cannot open " + file.string() + " for writing");
  f << ground_truth_to_json(gt);
  if (!f) throw std::runtime_error("write failed: " + file.string());
}

GroundTruth load_ground_truth_json(const std::filesystem::path& file) {
  std::ifstream f(file, std::ios::binary);
  if (!f) throw std::runtime_error("cannot open " + file.string());
  std::stringstream ss;
  ss << f.rdbuf();
  return ground_truth_from_json(ss.str(), file.string());
}

}  // namespace seamtrack::sim
