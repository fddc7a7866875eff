// `seamtrack render` as a user runs it: the default sensor model is found
// relative to the working directory, and outside the repository a missing
// --sensor is a usage error that says what to do.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "cli_support.hpp"

namespace seamtrack::cli::test {
namespace {

namespace fs = std::filesystem;

struct RenderRun {
  int status = -1;
  std::string err;
};

// Runs `seamtrack render ARGS` with `cwd` as the working directory.
RenderRun render_in(const fs::path& cwd, const std::string& args, const fs::path& scratch) {
  const fs::path err = scratch / "stderr.txt";
  const std::string cmd =
      "cd '" + cwd.string() + "' && " + kExe + " render " + args + " 2>'" + err.string() + "'";
  return {run_status(cmd), read_text(err)};
}

TEST(Render, TheDefaultSensorIsTheRepositorysAndOutsideItTheErrorNamesSensor) {
  const fs::path dir =
      fs::temp_directory_path() / ("seamtrack_cli_render_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string args = "--quiet --joint butt --gap-mm 0.2 --out '" + dir.string() + "/out'";
  // Given the repository's root as the working directory, the default works;
  const RenderRun in_repo = render_in(SEAMTRACK_SOURCE_DIR, args + " --name default", dir);
  EXPECT_EQ(in_repo.status, 0) << in_repo.err;
  EXPECT_TRUE(fs::exists(dir / "out" / "default.png"));
  EXPECT_TRUE(fs::exists(dir / "out" / "default.json"));
  // elsewhere, the missing default is a usage error that tells what to pass.
  const RenderRun outside = render_in(dir, args + " --name elsewhere", dir);
  EXPECT_EQ(outside.status, 2) << outside.err;
  EXPECT_NE(outside.err.find("--sensor"), std::string::npos) << outside.err;
  EXPECT_NE(outside.err.find("testdata/sensor.yaml"), std::string::npos) << outside.err;
  EXPECT_FALSE(fs::exists(dir / "out" / "elsewhere.png"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace seamtrack::cli::test
