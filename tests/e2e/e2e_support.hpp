// What the end-to-end tests share.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>

namespace seamtrack::test {

// A fresh, empty output directory for one test run (per process, so parallel
// ctest runs do not meet).
inline std::filesystem::path e2e_out_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() /
                 ("seamtrack_e2e_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace seamtrack::test
