#include "seamtrack/core/schema.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace seamtrack {

namespace {

KeySpec make(std::string path, ValueKind kind, Need need, std::string meaning) {
  KeySpec k;
  k.path = std::move(path);
  k.kind = kind;
  k.need = need;
  k.meaning = std::move(meaning);
  return k;
}

std::string format_number(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

std::string range_text(const KeySpec& k) {
  const bool lo = std::isfinite(k.min), hi = std::isfinite(k.max);
  std::string r;
  if (lo && hi)
    r = format_number(k.min) + " .. " + format_number(k.max);
  else if (lo)
    r = ">= " + format_number(k.min);
  else if (hi)
    r = "<= " + format_number(k.max);
  if (!k.unit.empty() && !r.empty()) r += " " + k.unit;
  return r;
}

const char* kind_text(ValueKind k) {
  switch (k) {
    case ValueKind::kMap:
      return "map";
    case ValueKind::kSequence:
      return "list";
    case ValueKind::kNumber:
      return "number";
    case ValueKind::kInteger:
      return "integer";
    case ValueKind::kBool:
      return "true/false";
    case ValueKind::kString:
      return "text";
    case ValueKind::kNumbers:
      return "numbers";
    case ValueKind::kTransform:
      return "transform";
    case ValueKind::kAny:
      return "any";
  }
  return "any";
}

// The schema path of a child: "a.b" of "a" and "b"; "a[]" for elements.
std::string join(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}

// The parent schema path of an entry ("a.b" -> "a", "a[].b" -> "a[]", "a" -> "").
std::string parent_of(const std::string& path) {
  const auto dot = path.rfind('.');
  if (dot == std::string::npos) return "";
  return path.substr(0, dot);
}

std::string leaf_of(const std::string& path) {
  const auto dot = path.rfind('.');
  return dot == std::string::npos ? path : path.substr(dot + 1);
}

}  // namespace

KeySpec map_key(std::string path, Need need, std::string meaning) {
  return make(std::move(path), ValueKind::kMap, need, std::move(meaning));
}
KeySpec list_key(std::string path, Need need, std::string meaning) {
  return make(std::move(path), ValueKind::kSequence, need, std::move(meaning));
}
KeySpec number_key(std::string path, Need need, double min, double max, std::string unit,
                   std::string meaning) {
  KeySpec k = make(std::move(path), ValueKind::kNumber, need, std::move(meaning));
  k.min = min;
  k.max = max;
  k.unit = std::move(unit);
  return k;
}
KeySpec integer_key(std::string path, Need need, double min, double max, std::string unit,
                    std::string meaning) {
  KeySpec k = number_key(std::move(path), need, min, max, std::move(unit), std::move(meaning));
  k.kind = ValueKind::kInteger;
  return k;
}
KeySpec numbers_key(std::string path, Need need, std::size_t min_count, std::size_t max_count,
                    double min, double max, std::string unit, std::string meaning) {
  KeySpec k = number_key(std::move(path), need, min, max, std::move(unit), std::move(meaning));
  k.kind = ValueKind::kNumbers;
  k.min_count = min_count;
  k.max_count = max_count;
  return k;
}
KeySpec bool_key(std::string path, Need need, std::string meaning) {
  return make(std::move(path), ValueKind::kBool, need, std::move(meaning));
}
KeySpec string_key(std::string path, Need need, std::string meaning) {
  return make(std::move(path), ValueKind::kString, need, std::move(meaning));
}
KeySpec transform_key(std::string path, Need need, double max_translation_mm, std::string meaning) {
  KeySpec k = make(std::move(path), ValueKind::kTransform, need, std::move(meaning));
  k.min = -max_translation_mm;
  k.max = max_translation_mm;
  k.unit = "mm";
  return k;
}
KeySpec any_key(std::string path, Need need, std::string meaning) {
  return make(std::move(path), ValueKind::kAny, need, std::move(meaning));
}

FileSchema::FileSchema(std::string name, std::vector<KeySpec> keys)
    : name_(std::move(name)), keys_(std::move(keys)) {}

const KeySpec* FileSchema::find(std::string_view path) const {
  for (const KeySpec& k : keys_)
    if (k.path == path) return &k;
  return nullptr;
}

void FileSchema::check(const ConfigNode& root) const {
  check_node(root, "");
}

// `node` is a map (the top level, or a kMap entry) at `schema_path`.
void FileSchema::check_node(const ConfigNode& node, const std::string& schema_path) const {
  if (!node.is_map()) node.fail("expected a map");
  std::vector<std::string> known;
  for (const KeySpec& k : keys_) {
    const std::string leaf = leaf_of(k.path);
    // "a[]" describes the elements of the list "a", not a key of this map.
    const bool elements = leaf.size() > 2 && leaf.compare(leaf.size() - 2, 2, "[]") == 0;
    if (parent_of(k.path) == schema_path && !elements) known.push_back(leaf);
  }
  const YAML::Node& y = node.yaml();
  for (const auto& kv : y) {
    const std::string key = kv.first.Scalar();
    const KeySpec* spec = find(join(schema_path, key));
    if (spec == nullptr) spec = find(join(schema_path, "*"));
    const std::string shown = node.path().empty() ? key : node.path() + "." + key;
    if (spec == nullptr) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      throw ConfigError(node.source(), shown,
                        "unknown key (known here: " + (list.empty() ? "none" : list) + ")");
    }
    const ConfigNode child(kv.second, node.source(), shown);
    if (kv.second.IsNull() && spec->kind != ValueKind::kAny) {
      child.fail(std::string("has no value (expected ") + kind_text(spec->kind) +
                 (spec->meaning.empty() ? "" : ": " + spec->meaning) + ")");
    }
    check_value(child, *spec);
  }
  for (const KeySpec& k : keys_) {
    if (k.need != Need::kRequired || parent_of(k.path) != schema_path) continue;
    const std::string leaf = leaf_of(k.path);
    if (leaf == "*") continue;
    if (!node.has(leaf)) {
      throw ConfigError(node.source(), node.path().empty() ? leaf : node.path() + "." + leaf,
                        "missing key (" + k.meaning + ")");
    }
  }
}

void FileSchema::check_value(const ConfigNode& node, const KeySpec& spec) const {
  auto out_of_range = [&](double v) {
    node.fail(format_number(v) + " is out of range: must be within " + range_text(spec) +
              (spec.meaning.empty() ? "" : " (" + spec.meaning + ")"));
  };
  switch (spec.kind) {
    case ValueKind::kMap:
      check_node(node, spec.path);
      return;
    case ValueKind::kSequence: {
      const auto elements = node.elements();  // refuses a non-sequence
      const KeySpec* each = find(spec.path + "[]");
      if (each == nullptr) return;
      for (const ConfigNode& e : elements) {
        if (e.yaml().IsNull()) e.fail("empty element");
        check_value(e, *each);
      }
      return;
    }
    case ValueKind::kNumber: {
      const double v = node.as_double();
      if (v < spec.min || v > spec.max) out_of_range(v);
      return;
    }
    case ValueKind::kInteger: {
      const auto v = static_cast<double>(node.as_int());
      if (v < spec.min || v > spec.max) out_of_range(v);
      return;
    }
    case ValueKind::kBool:
      (void)node.as_bool();
      return;
    case ValueKind::kString:
      (void)node.as_string();
      return;
    case ValueKind::kNumbers: {
      const auto elements = node.elements();
      if (elements.size() < spec.min_count || elements.size() > spec.max_count) {
        std::string want =
            spec.min_count == spec.max_count
                ? std::to_string(spec.min_count)
                : std::to_string(spec.min_count) + ".." + std::to_string(spec.max_count);
        node.fail("expected " + want + " numbers, got " + std::to_string(elements.size()));
      }
      for (const ConfigNode& e : elements) {
        const double v = e.as_double();
        if (v < spec.min || v > spec.max) {
          e.fail(format_number(v) + " is out of range: must be within " + range_text(spec) +
                 (spec.meaning.empty() ? "" : " (" + spec.meaning + ")"));
        }
      }
      return;
    }
    case ValueKind::kTransform: {
      (void)node.as_transform();  // keys, counts, finite numbers, unit quaternion
      for (const ConfigNode& e : node.at("t_mm").elements()) {
        const double v = e.as_double();
        if (v < spec.min || v > spec.max) {
          e.fail(format_number(v) + " mm is out of range: a translation within " +
                 range_text(spec) + " (" + spec.meaning + ")");
        }
      }
      return;
    }
    case ValueKind::kAny:
      return;
  }
}

std::string FileSchema::markdown_table() const {
  std::ostringstream os;
  os << "| key | kind | required | range | meaning |\n|---|---|---|---|---|\n";
  for (const KeySpec& k : keys_) {
    std::string range = range_text(k);
    if (k.kind == ValueKind::kNumbers) {
      const std::string n = k.min_count == k.max_count
                                ? std::to_string(k.min_count)
                                : std::to_string(k.min_count) + "-" + std::to_string(k.max_count);
      range = n + " x " + (range.empty() ? "any" : range);
    }
    if (k.kind == ValueKind::kTransform) range = "t_mm within " + range;
    os << "| `" << k.path << "` | " << kind_text(k.kind) << " | "
       << (k.need == Need::kRequired ? "yes" : "no") << " | " << range << " | " << k.meaning
       << " |\n";
  }
  return os.str();
}

ConfigNode load_checked(const std::filesystem::path& file, const FileSchema& schema) {
  ConfigNode root = ConfigNode::load_file(file);
  schema.check(root);
  return root;
}

}  // namespace seamtrack
