// Reading YAML files with errors a user can act on.
//
// Every value is read through a ConfigNode, which knows the file it came from
// and its key path ("camera.fx", "roi.width"). Any problem throws ConfigError
// whose message names the file, the key and the reason, e.g.
//   testdata/sensor.yaml: camera.fx: expected a number, got 'abc'
// Used at start-up and in tools, never on the frame path (it allocates and
// throws). Not thread safe across writers; a const ConfigNode may be read from
// several threads.
#pragma once

#include <yaml-cpp/yaml.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "seamtrack/core/transform.hpp"

namespace seamtrack {

class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& source, const std::string& key, const std::string& reason);
  const std::string& source() const { return source_; }
  const std::string& key() const { return key_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string source_;
  std::string key_;
  std::string reason_;
};

class ConfigNode {
 public:
  ConfigNode(YAML::Node node, std::string source, std::string path);

  // Loads a YAML file; throws ConfigError naming the file if it is missing,
  // a directory, unreadable or empty, or cannot be parsed (with the line and
  // column of a syntax error).
  static ConfigNode load_file(const std::filesystem::path& file);
  // Parses YAML text; `source` names it in messages.
  static ConfigNode parse(const std::string& text, const std::string& source);

  const std::string& source() const { return source_; }
  const std::string& path() const { return path_; }
  const YAML::Node& yaml() const { return node_; }
  bool is_map() const { return node_.IsMap(); }
  bool is_sequence() const { return node_.IsSequence(); }
  bool has(const std::string& key) const;

  // A required child of a map (throws "missing key") and an optional one.
  ConfigNode at(const std::string& key) const;
  std::optional<ConfigNode> find(const std::string& key) const;
  // Elements of a sequence, each with the path "key[i]".
  std::vector<ConfigNode> elements() const;

  double as_double() const;  // finite numbers only
  std::int64_t as_int() const;
  bool as_bool() const;
  std::string as_string() const;
  std::vector<double> as_doubles() const;  // a sequence of finite numbers
  template <std::size_t N>
  std::array<double, N> as_array() const {
    const std::vector<double> v = as_doubles();
    if (v.size() != N)
      fail("expected " + std::to_string(N) + " numbers, got " + std::to_string(v.size()));
    std::array<double, N> a{};
    for (std::size_t i = 0; i < N; ++i) a[i] = v[i];
    return a;
  }
  // {t_mm: [x, y, z], q_wxyz: [w, x, y, z]}. The quaternion must have unit
  // norm to within 1e-3 (hand-typed values such as 0.7071 pass) and is then
  // normalised exactly.
  Transform as_transform() const;

  // Convenience: required and defaulted scalar children.
  double get_double(const std::string& key) const { return at(key).as_double(); }
  double get_double(const std::string& key, double fallback) const;
  std::int64_t get_int(const std::string& key) const { return at(key).as_int(); }
  std::int64_t get_int(const std::string& key, std::int64_t fallback) const;
  bool get_bool(const std::string& key, bool fallback) const;
  std::string get_string(const std::string& key) const { return at(key).as_string(); }
  std::string get_string(const std::string& key, const std::string& fallback) const;

  // Keys of this map that are not in `known` (for warnings about typos).
  std::vector<std::string> unknown_keys(std::initializer_list<std::string_view> known) const;
  // Refuses any key not in `known` (for files whose schema is closed).
  void reject_unknown_keys(std::initializer_list<std::string_view> known) const;

  [[noreturn]] void fail(const std::string& reason) const;

 private:
  std::string scalar_text() const;
  YAML::Node node_;
  std::string source_;
  std::string path_;
};

// Why `file` cannot be read as an input file: "no such file", "is a
// directory, not a file", "cannot read it: Permission denied", "is empty"
// (when `allow_empty` is false); empty when it can. For every input a tool
// takes (YAML, CSV, images), so that each is named the same way.
std::string input_file_problem(const std::filesystem::path& file, bool allow_empty = false);
// Throws ConfigError(file, "", reason) when input_file_problem() finds one.
void require_input_file(const std::filesystem::path& file, bool allow_empty = false);

// Emits T in the file form {t_mm: [...], q_wxyz: [...]} (flow style) with
// enough digits to round-trip doubles exactly.
void emit_transform(YAML::Emitter& out, const Transform& T);

}  // namespace seamtrack
