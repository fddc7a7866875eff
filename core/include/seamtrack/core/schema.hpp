// One schema per input file type: which keys a file may hold, of what kind,
// in what physical range, and what each means. The same table is what the
// reader enforces and what the docs print (`seamtrack schema NAME`), so the
// two cannot drift apart.
//
// Use (a reader of a new file type):
//   const FileSchema& schema = my_file_schema();        // written once, static
//   const ConfigNode root = load_checked(file, schema);  // throws ConfigError
//   ... root.at("a").get_double("b") ...                 // typed reads as before
// load_checked() reads the file (a missing file, a directory, an unreadable
// or empty one is named as such) and walks the whole document before any
// value is used: an unknown key is refused naming it and the keys known at
// that place; a required key that is missing, a value of the wrong kind, a
// number that is not finite or lies outside its stated range is refused with
// the file, the key path ("camera.fx", "pieces[2].length_mm") and the reason.
// What the walk cannot see key by key (an ROI inside the image, a unit
// normal, one key excluding another) stays in the reader.
//
// Key paths: dotted from the top level ("camera.fx"); "[]" stands for every
// element of a sequence ("pieces[].length_mm"); "*" for a key of any name
// ("presets.*"). A parent map or sequence needs its own entry. Start-up and
// tools only (allocates, throws); a FileSchema is immutable once built and
// may be shared between threads.
#pragma once

#include <cstddef>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "seamtrack/core/config.hpp"

namespace seamtrack {

enum class ValueKind {
  kMap,        // a map whose keys the schema lists
  kSequence,   // a sequence; its elements follow the entry "path[]" (unchecked without one)
  kNumber,     // a finite number within [min, max]
  kInteger,    // an integer within [min, max]
  kBool,       // true / false
  kString,     // a scalar taken as text
  kNumbers,    // a sequence of min_count..max_count finite numbers, each within [min, max]
  kTransform,  // {t_mm: [x, y, z], q_wxyz: [w, x, y, z]} (+ optional sigma), |t| within max mm
  kAny,        // not checked here (the reader checks it)
};

enum class Need { kOptional, kRequired };

struct KeySpec {
  std::string path;
  ValueKind kind = ValueKind::kAny;
  Need need = Need::kOptional;
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  std::size_t min_count = 0;  // kNumbers
  std::size_t max_count = std::numeric_limits<std::size_t>::max();
  std::string unit;     // "px", "mm", "ms", "deg", "" (none)
  std::string meaning;  // one line, for messages and docs
};

// Entry builders (the schemas read as tables).
KeySpec map_key(std::string path, Need need, std::string meaning);
KeySpec list_key(std::string path, Need need, std::string meaning);
KeySpec number_key(std::string path, Need need, double min, double max, std::string unit,
                   std::string meaning);
KeySpec integer_key(std::string path, Need need, double min, double max, std::string unit,
                    std::string meaning);
KeySpec numbers_key(std::string path, Need need, std::size_t min_count, std::size_t max_count,
                    double min, double max, std::string unit, std::string meaning);
KeySpec bool_key(std::string path, Need need, std::string meaning);
KeySpec string_key(std::string path, Need need, std::string meaning);
KeySpec transform_key(std::string path, Need need, double max_translation_mm, std::string meaning);
KeySpec any_key(std::string path, Need need, std::string meaning);

class FileSchema {
 public:
  // `name` is the file type ("sensor model"), used by `seamtrack schema`.
  FileSchema(std::string name, std::vector<KeySpec> keys);

  const std::string& name() const { return name_; }
  const std::vector<KeySpec>& keys() const { return keys_; }
  // The entry of a schema path ("camera.fx", "pieces[].length_mm"), or null.
  const KeySpec* find(std::string_view path) const;

  // Walks the document under `root`; throws ConfigError at the first problem.
  void check(const ConfigNode& root) const;

  // The schema as a Markdown table: key, kind, required, range, unit, meaning.
  std::string markdown_table() const;

 private:
  void check_node(const ConfigNode& node, const std::string& schema_path) const;
  void check_value(const ConfigNode& node, const KeySpec& spec) const;
  std::string name_;
  std::vector<KeySpec> keys_;
};

// ConfigNode::load_file(file) and schema.check(); the checked root.
ConfigNode load_checked(const std::filesystem::path& file, const FileSchema& schema);

}  // namespace seamtrack
