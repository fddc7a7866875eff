// Shared by the fuzz targets of the YAML readers: the input as YAML text, and
// the rule they all check, that bad input of any kind is refused with a
// ConfigError (which names the file, the key and the reason), never with
// another exception, a crash or undefined behaviour.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "seamtrack/core/config.hpp"

namespace seamtrack::fuzz {

// Runs f(); returns normally on success or a ConfigError; aborts (a finding)
// on any other exception or on a ConfigError without a reason.
template <class F>
void expect_config_error_only(const char* target, F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    if (e.reason().empty()) {
      std::fprintf(stderr, "%s: ConfigError without a reason: %s\n", target, e.what());
      std::abort();
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: not a ConfigError: %s\n", target, e.what());
    std::abort();
  }
}

// A per-process scratch directory for readers that take a file.
inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    std::filesystem::path d =
        std::filesystem::temp_directory_path() / ("seamtrack-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

inline std::filesystem::path write_scratch(const std::string& name, const std::uint8_t* data,
                                           std::size_t size) {
  const std::filesystem::path p = scratch_dir() / name;
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return p;
}

}  // namespace seamtrack::fuzz
