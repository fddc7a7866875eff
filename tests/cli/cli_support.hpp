// What the cli tests share: the seamtrack executable of this build, running
// a shell command for its exit status, and reading a captured stream back.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace seamtrack::cli::test {

inline const std::string kExe = std::string(SEAMTRACK_BINARY_DIR) + "/cli/seamtrack";

// Runs `cmd` with the shell; its exit status, or -1 if it did not exit.
inline int run_status(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// The whole text of a file (empty if it cannot be read).
inline std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace seamtrack::cli::test
