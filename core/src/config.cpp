#include "seamtrack/core/config.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

namespace seamtrack {

namespace {

std::string describe_error(const std::string& source, const std::string& key,
                           const std::string& reason) {
  if (key.empty()) return source + ": " + reason;
  return source + ": " + key + ": " + reason;
}

const char* type_name(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null:
      return "null";
    case YAML::NodeType::Scalar:
      return "a scalar";
    case YAML::NodeType::Sequence:
      return "a sequence";
    case YAML::NodeType::Map:
      return "a map";
    default:
      return "nothing";
  }
}

std::string child_path(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}

}  // namespace

ConfigError::ConfigError(const std::string& source, const std::string& key,
                         const std::string& reason)
    : std::runtime_error(describe_error(source, key, reason)),
      source_(source),
      key_(key),
      reason_(reason) {}

ConfigNode::ConfigNode(YAML::Node node, std::string source, std::string path)
    : node_(std::move(node)), source_(std::move(source)), path_(std::move(path)) {}

std::string input_file_problem(const std::filesystem::path& file, bool allow_empty) {
  std::error_code ec;
  const auto st = std::filesystem::status(file, ec);
  if (ec || !std::filesystem::exists(st)) {
    if (ec && ec != std::errc::no_such_file_or_directory) return "cannot read it: " + ec.message();
    return "no such file";
  }
  if (std::filesystem::is_directory(st)) return "is a directory, not a file";
  if (!std::filesystem::is_regular_file(st) && !std::filesystem::is_character_file(st) &&
      !std::filesystem::is_fifo(st))
    return "is not a regular file";
  std::ifstream in(file, std::ios::binary);
  if (!in) return std::string("cannot read it: ") + std::strerror(errno);
  if (!allow_empty && std::filesystem::is_regular_file(st) &&
      std::filesystem::file_size(file, ec) == 0 && !ec)
    return "is empty";
  return {};
}

void require_input_file(const std::filesystem::path& file, bool allow_empty) {
  const std::string why = input_file_problem(file, allow_empty);
  if (!why.empty()) throw ConfigError(file.string(), "", why);
}

ConfigNode ConfigNode::load_file(const std::filesystem::path& file) {
  require_input_file(file);
  std::ifstream in(file);
  if (!in) {
    throw ConfigError(file.string(), "", std::string("cannot read it: ") + std::strerror(errno));
  }
  std::stringstream ss;
  ss << in.rdbuf();
  if (ss.str().find_first_not_of(" \t\r\n") == std::string::npos)
    throw ConfigError(file.string(), "", "is empty (only white space)");
  return parse(ss.str(), file.string());
}

ConfigNode ConfigNode::parse(const std::string& text, const std::string& source) {
  try {
    YAML::Node root = YAML::Load(text);
    if (root.IsNull())
      throw ConfigError(source, "", "holds no YAML document (empty or comments only)");
    if (!root.IsMap()) {
      throw ConfigError(
          source, "", std::string("expected a YAML map at the top level, got ") + type_name(root));
    }
    return ConfigNode(root, source, "");
  } catch (const YAML::Exception& e) {
    throw ConfigError(source, "",
                      "YAML syntax error at line " + std::to_string(e.mark.line + 1) + ", column " +
                          std::to_string(e.mark.column + 1) + ": " + e.msg);
  }
}

void ConfigNode::fail(const std::string& reason) const {
  throw ConfigError(source_, path_.empty() ? std::string("(top level)") : path_, reason);
}

bool ConfigNode::has(const std::string& key) const {
  return node_.IsMap() && node_[key].IsDefined() && !node_[key].IsNull();
}

ConfigNode ConfigNode::at(const std::string& key) const {
  if (!node_.IsMap()) fail(std::string("expected a map, got ") + type_name(node_));
  const YAML::Node child = node_[key];
  if (!child.IsDefined() || child.IsNull()) {
    throw ConfigError(source_, child_path(path_, key), "missing key");
  }
  return ConfigNode(child, source_, child_path(path_, key));
}

std::optional<ConfigNode> ConfigNode::find(const std::string& key) const {
  if (!has(key)) return std::nullopt;
  return at(key);
}

std::vector<ConfigNode> ConfigNode::elements() const {
  if (!node_.IsSequence()) fail(std::string("expected a sequence, got ") + type_name(node_));
  std::vector<ConfigNode> out;
  out.reserve(node_.size());
  for (std::size_t i = 0; i < node_.size(); ++i) {
    out.emplace_back(node_[i], source_, path_ + "[" + std::to_string(i) + "]");
  }
  return out;
}

std::string ConfigNode::scalar_text() const {
  if (!node_.IsScalar()) fail(std::string("expected a scalar, got ") + type_name(node_));
  return node_.Scalar();
}

double ConfigNode::as_double() const {
  const std::string s = scalar_text();
  const char* begin = s.c_str();
  char* end = nullptr;
  errno = 0;
  double v = std::strtod(begin, &end);
  std::string lower = s;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (lower == ".nan" || lower == ".inf" || lower == "-.inf" || lower == "+.inf") {
    fail("expected a finite number, got '" + s + "'");
  }
  if (end == begin || *end != '\0') fail("expected a number, got '" + s + "'");
  if (!std::isfinite(v) || errno == ERANGE) fail("expected a finite number, got '" + s + "'");
  return v;
}

std::int64_t ConfigNode::as_int() const {
  const std::string s = scalar_text();
  const char* begin = s.c_str();
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(begin, &end, 10);
  if (end == begin || *end != '\0' || errno == ERANGE) fail("expected an integer, got '" + s + "'");
  return static_cast<std::int64_t>(v);
}

bool ConfigNode::as_bool() const {
  const std::string s = scalar_text();
  if (s == "true" || s == "True" || s == "yes" || s == "on") return true;
  if (s == "false" || s == "False" || s == "no" || s == "off") return false;
  fail("expected true or false, got '" + s + "'");
}

std::string ConfigNode::as_string() const {
  return scalar_text();
}

std::vector<double> ConfigNode::as_doubles() const {
  std::vector<double> out;
  for (const ConfigNode& e : elements()) out.push_back(e.as_double());
  return out;
}

Transform ConfigNode::as_transform() const {
  if (!node_.IsMap()) {
    fail(std::string("expected a transform {t_mm: [x, y, z], q_wxyz: [w, x, y, z]}, got ") +
         type_name(node_));
  }
  reject_unknown_keys({"t_mm", "q_wxyz", "sigma"});
  const auto t = at("t_mm").as_array<3>();
  const ConfigNode qn = at("q_wxyz");
  const auto q = qn.as_array<4>();
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (std::abs(norm - 1.0) > 1e-3) {
    std::ostringstream os;
    os << "not a unit quaternion (norm " << norm << "); the order is [w, x, y, z]";
    qn.fail(os.str());
  }
  return make_transform_wxyz(t, q);
}

double ConfigNode::get_double(const std::string& key, double fallback) const {
  const auto n = find(key);
  return n ? n->as_double() : fallback;
}

std::int64_t ConfigNode::get_int(const std::string& key, std::int64_t fallback) const {
  const auto n = find(key);
  return n ? n->as_int() : fallback;
}

bool ConfigNode::get_bool(const std::string& key, bool fallback) const {
  const auto n = find(key);
  return n ? n->as_bool() : fallback;
}

std::string ConfigNode::get_string(const std::string& key, const std::string& fallback) const {
  const auto n = find(key);
  return n ? n->as_string() : fallback;
}

std::vector<std::string> ConfigNode::unknown_keys(
    std::initializer_list<std::string_view> known) const {
  std::vector<std::string> out;
  if (!node_.IsMap()) return out;
  for (const auto& kv : node_) {
    // A key that is a map or a sequence ({[a]: 1}) is valid YAML but never
    // one of ours (found by fuzz_render_scenario).
    if (!kv.first.IsScalar())
      fail(std::string("a key must be a scalar, got ") + type_name(kv.first));
    const std::string k = kv.first.as<std::string>();
    if (std::find(known.begin(), known.end(), k) == known.end())
      out.push_back(child_path(path_, k));
  }
  return out;
}

void ConfigNode::reject_unknown_keys(std::initializer_list<std::string_view> known) const {
  const auto unknown = unknown_keys(known);
  if (unknown.empty()) return;
  std::string list;
  for (const auto& k : known) list += (list.empty() ? "" : ", ") + std::string(k);
  throw ConfigError(source_, unknown.front(), "unknown key (known here: " + list + ")");
}

void emit_transform(YAML::Emitter& out, const Transform& T) {
  const auto t = translation_mm(T);
  const auto q = quaternion_wxyz(T);
  out << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "t_mm" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (double v : t) out << v;
  out << YAML::EndSeq;
  out << YAML::Key << "q_wxyz" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (double v : q) out << v;
  out << YAML::EndSeq;
  out << YAML::EndMap;
}

}  // namespace seamtrack
