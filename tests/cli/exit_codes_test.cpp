// The exit-code table (0 success, 1 the work found a problem, 2 bad usage
// or input) held by each subcommand as a user runs it, the staged outputs
// (no overwrite without --force, nothing left behind), the schema tables the
// docs print, and the demo's daemon dying with the demo. The bad-input side
// (every exit 2) is the sweep, cli_bad_input_sweep.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <thread>

#include "cli_support.hpp"

namespace seamtrack::cli::test {
namespace {

namespace fs = std::filesystem;

const std::string kSource = SEAMTRACK_SOURCE_DIR;
const std::string kSensor = kSource + "/testdata/sensor.yaml";
const std::string kDaemonExe = std::string(SEAMTRACK_BINARY_DIR) + "/firmware/seamtrackd";
// A daemon's start-up (config, scenario, pipelines) and the demo's set-up
// before it spawns seamtrackd take well under this on a loaded CI machine.
constexpr auto kStartTimeout = std::chrono::seconds(60);

fs::path scratch(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("seamtrack_exit_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

struct CmdRun {
  int status = -1;
  std::string out, err;
};

CmdRun run(const std::string& args, const fs::path& dir) {
  const fs::path out = dir / "stdout.txt", err = dir / "stderr.txt";
  CmdRun r;
  r.status = run_status("cd '" + dir.string() + "' && " + args + " >'" + out.string() + "' 2>'" +
                        err.string() + "' </dev/null");
  r.out = read_text(out);
  r.err = read_text(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

// A running seamtrackd (sim camera, virtual pace) on a loopback port of its
// choosing, stopped with SIGTERM at the end.
class SimDaemon {
 public:
  explicit SimDaemon(const fs::path& dir) {
    const fs::path cfg = dir / "seamtrackd.yaml";
    std::ofstream(cfg) << "sensor_model: " << kSensor
                       << "\nnetwork: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1]}\n"
                          "realtime: {policy: off, lock_memory: false}\n"
                          "camera: {backend: sim, sim: {pace: virtual}}\n"
                          "presets:\n  - {id: 1, joint: butt}\n";
    int fds[2];
    if (pipe(fds) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(fds[1], 1);
      close(fds[0]);
      execl(kDaemonExe.c_str(), kDaemonExe.c_str(), "--config", cfg.c_str(), nullptr);
      _exit(127);
    }
    close(fds[1]);
    FILE* f = fdopen(fds[0], "r");
    char line[512];
    const std::regex listening("listening on 127\\.0\\.0\\.1:([0-9]+)");
    while (f != nullptr && std::fgets(line, sizeof line, f) != nullptr) {
      std::cmatch m;
      if (std::regex_search(line, m, listening)) {
        port_ = std::stoi(m[1]);
        break;
      }
    }
    out_ = f;
  }
  ~SimDaemon() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      waitpid(pid_, nullptr, 0);
    }
    if (out_ != nullptr) std::fclose(out_);
  }
  int port() const { return port_; }

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  FILE* out_ = nullptr;
};

TEST(ExitCodes, HelpPrintsTheTable) {
  const fs::path dir = scratch("help");
  const CmdRun r = run(kExe + " --help", dir);
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.out.find("Exit codes (every subcommand)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("2  bad usage or bad input"), std::string::npos) << r.out;
  fs::remove_all(dir);
}

TEST(ExitCodes, TheSchemaTablesAreTheOnesTheDocsPrint) {
  const fs::path dir = scratch("schema");
  const CmdRun sensor = run(kExe + " schema sensor", dir);
  ASSERT_EQ(sensor.status, 0) << sensor.err;
  const std::string table = sensor.out.substr(sensor.out.find("| key |"));
  EXPECT_NE(read_text(kSource + "/docs/sensor-model.md").find(table), std::string::npos)
      << "docs/sensor-model.md does not print `seamtrack schema sensor`:\n"
      << table;
  // docs/scenarios.md holds both scenario tables, each as the command prints it.
  const std::string scenarios_doc = read_text(kSource + "/docs/scenarios.md");
  for (const std::string name : {"scenario", "robot-scenario"}) {
    const CmdRun r = run(kExe + " schema " + name, dir);
    ASSERT_EQ(r.status, 0) << r.err;
    const auto at = r.out.find("| key |");
    ASSERT_NE(at, std::string::npos) << r.out;
    const std::string t = r.out.substr(at);
    EXPECT_NE(scenarios_doc.find(t), std::string::npos)
        << "docs/scenarios.md does not print `seamtrack schema " << name << "`:\n"
        << t;
  }
  const CmdRun robot = run(kExe + " schema robot-scenario", dir);
  EXPECT_NE(robot.out.find("`motion.duration_s`"), std::string::npos) << robot.out;
  // calib/doc/files.md holds the calibration input files' tables.
  const std::string calib_doc = read_text(kSource + "/calib/doc/files.md");
  for (const std::string name : {"handeye-point", "handeye-board", "laser-plane-views"}) {
    const CmdRun r = run(kExe + " schema " + name, dir);
    ASSERT_EQ(r.status, 0) << r.err;
    const auto at = r.out.find("| key |");
    ASSERT_NE(at, std::string::npos) << r.out;
    const std::string t = r.out.substr(at);
    EXPECT_NE(calib_doc.find(t), std::string::npos)
        << "calib/doc/files.md does not print `seamtrack schema " << name << "`:\n"
        << t;
  }
  // The listing names every file type a table is printed for.
  const CmdRun list = run(kExe + " schema", dir);
  ASSERT_EQ(list.status, 0) << list.err;
  for (const std::string name : {"sensor", "scenario", "robot-scenario", "handeye-point",
                                 "handeye-board", "laser-plane-views"})
    EXPECT_NE(list.out.find(name + " "), std::string::npos) << list.out;
  fs::remove_all(dir);
}

TEST(ExitCodes, SensorCheckAndTheDaemonCheckPassTheCommittedFiles) {
  const fs::path dir = scratch("check");
  EXPECT_EQ(run(kExe + " sensor check " + kSensor, dir).status, 0);
  // The annotated example, pointed at the checkout's model (README.md).
  std::string example = read_text(kSource + "/firmware/deploy/seamtrackd.yaml");
  const std::string packaged = "/usr/share/seamtrack/sensor.yaml";
  ASSERT_NE(example.find(packaged), std::string::npos);
  example.replace(example.find(packaged), packaged.size(), kSensor);
  std::ofstream(dir / "seamtrackd.yaml") << example;
  const CmdRun chk = run(kDaemonExe + " --check --config seamtrackd.yaml", dir);
  EXPECT_EQ(chk.status, 0) << chk.err;
  EXPECT_NE(chk.out.find("OK (UDP 0.0.0.0:50200, camera sim)"), std::string::npos) << chk.out;
  fs::remove_all(dir);
}

TEST(ExitCodes, RenderRefusesToOverwriteUnlessForced) {
  const fs::path dir = scratch("render");
  const std::string args = kExe + " render --quiet --sensor " + kSensor +
                           " --joint butt --gap-mm 0.2 --name one --out out";
  EXPECT_EQ(run(args, dir).status, 0);
  ASSERT_TRUE(fs::exists(dir / "out" / "one.png"));
  const auto written = fs::last_write_time(dir / "out" / "one.png");
  const CmdRun again = run(args, dir);
  EXPECT_EQ(again.status, 2);
  EXPECT_NE(again.err.find("already exists"), std::string::npos) << again.err;
  EXPECT_EQ(fs::last_write_time(dir / "out" / "one.png"), written);
  EXPECT_EQ(run(args + " --force", dir).status, 0);
  // Only the outputs: no staging folder left beside them.
  std::size_t entries = 0;
  for (const auto& e : fs::directory_iterator(dir)) entries += e.path().filename() != "out";
  EXPECT_EQ(entries, 0u);
  fs::remove_all(dir);
}

TEST(ExitCodes, ProbeFailsOnErrorResultsAndReportsThemByStatus) {
  const fs::path dir = scratch("probe");
  SimDaemon sensor(dir);
  ASSERT_GT(sensor.port(), 0) << "seamtrackd did not start";
  const std::string target = " 127.0.0.1:" + std::to_string(sensor.port());
  const CmdRun ok = run(kExe + " probe" + target + " --rate 100 --count 20 --json", dir);
  EXPECT_EQ(ok.status, 0) << ok.out << ok.err;
  // Preset 99 is not in the config: every answer is bad_preset, an error.
  const CmdRun bad =
      run(kExe + " probe" + target + " --rate 100 --count 20 --preset 99 --json", dir);
  EXPECT_EQ(bad.status, 1) << bad.out << bad.err;
  const nlohmann::json j = nlohmann::json::parse(bad.out);
  EXPECT_EQ(j["lost"], 0);
  EXPECT_EQ(j["errors"], 20);
  EXPECT_EQ(j["by_status"]["bad_preset"], 20) << bad.out;
  const CmdRun text = run(kExe + " probe" + target + " --rate 100 --count 5 --preset 99", dir);
  EXPECT_EQ(text.status, 1);
  EXPECT_NE(text.out.find("bad_preset 5 (error)"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("FAILED: 5 error RESULTs"), std::string::npos) << text.out;
  fs::remove_all(dir);
}

TEST(ExitCodes, ProbeFailsOnLostTriggers) {
  const fs::path dir = scratch("probe_lost");
  // A port nobody answers on (a bound, silent socket would do; an unbound
  // loopback port drops the triggers just the same).
  const CmdRun r = run(kExe + " probe 127.0.0.1:9 --rate 200 --count 10 --drain 0.1", dir);
  EXPECT_EQ(r.status, 1) << r.out << r.err;
  EXPECT_NE(r.out.find("0 answered"), std::string::npos) << r.out;
  fs::remove_all(dir);
}

TEST(ExitCodes, CalibDelaySimulatesAndWritesItsCsvsOnlyOnce) {
  const fs::path dir = scratch("delay");
  const CmdRun r = run(kExe + " calib delay --simulate --write-csv rec --json", dir);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "rec" / "delay_robot.csv"));
  const CmdRun again = run(kExe + " calib delay --simulate --write-csv rec", dir);
  EXPECT_EQ(again.status, 2);
  EXPECT_NE(again.err.find("--write-csv"), std::string::npos) << again.err;
  const CmdRun csv =
      run(kExe + " calib delay --robot rec/delay_robot.csv --sensor rec/delay_sensor.csv", dir);
  EXPECT_EQ(csv.status, 0) << csv.err;
  fs::remove_all(dir);
}

// The calibration's own round trip as the checks of the sweep leave it:
// plan -> synth through the plan -> handeye, each exit 0, its outputs in
// place and no work file (".partial-") left; a handeye whose PNG cannot be
// written leaves no result YAML.
TEST(ExitCodes, CalibPlanSynthHandeyeRoundTripLeavesOnlyItsOutputs) {
  const fs::path dir = scratch("calib");
  std::ofstream(dir / "tool.yaml")
      << "T_N_S: {t_mm: [55, -8, 185], q_wxyz: [0.6945, 0.0681, -0.0173, 0.7161]}\n";
  const CmdRun plan = run(kExe + " calib plan --sensor " + kSensor +
                              " --tool tool.yaml --feature-mm 750,120,250 --poses 8 "
                              "--candidates 400 -o plan.yaml",
                          dir);
  ASSERT_EQ(plan.status, 0) << plan.err;
  const CmdRun synth = run(kExe + " calib synth point --plan plan.yaml --out set", dir);
  ASSERT_EQ(synth.status, 0) << synth.err;
  const CmdRun he = run(kExe + " calib handeye set/point_handeye.yaml -o r.yaml -q", dir);
  EXPECT_EQ(he.status, 0) << he.err;
  EXPECT_TRUE(fs::is_regular_file(dir / "r.yaml"));
  EXPECT_TRUE(fs::is_regular_file(dir / "r.png"));
  const CmdRun bad_png =
      run(kExe + " calib handeye set/point_handeye.yaml -o r2.yaml --png no_such_folder/r2.png -q",
          dir);
  EXPECT_EQ(bad_png.status, 2) << bad_png.err;
  EXPECT_FALSE(fs::exists(dir / "r2.yaml"));
  for (const auto& e : fs::recursive_directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".partial-"), std::string::npos) << e.path();
  fs::remove_all(dir);
}

TEST(ExitCodes, TheDemoWritesItsFolderOnceAndItsDaemonDiesWithIt) {
  const fs::path dir = scratch("demo");
  // In process with the ideal camera: the quick one.
  const std::string demo = kExe + " demo --camera ideal --skip-calibration --quiet --out out";
  const CmdRun r = run(demo, dir);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "out" / "seam.csv"));
  const CmdRun again = run(demo, dir);
  EXPECT_EQ(again.status, 2);
  EXPECT_NE(again.err.find("already exists"), std::string::npos) << again.err;

  // Over UDP: SIGTERM to the demo once its seamtrackd runs; the daemon must
  // go with it and the demo's folder must not appear.
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string out = (dir / "udp").string();
    if (chdir(dir.c_str()) != 0) _exit(127);
    if (std::freopen("/dev/null", "w", stdout) == nullptr) _exit(127);
    if (std::freopen("/dev/null", "w", stderr) == nullptr) _exit(127);
    execl(kExe.c_str(), kExe.c_str(), "demo", "--udp", "--quiet", "--out", out.c_str(), nullptr);
    _exit(127);
  }
  ASSERT_GT(pid, 0);
  // Find the child seamtrackd in /proc.
  pid_t daemon_pid = -1;
  const auto deadline = std::chrono::steady_clock::now() + kStartTimeout;
  while (daemon_pid < 0 && std::chrono::steady_clock::now() < deadline) {
    for (const auto& e : fs::directory_iterator("/proc")) {
      const std::string stat = read_text(e.path() / "stat");
      const auto close_paren = stat.rfind(')');
      if (close_paren == std::string::npos) continue;
      int ppid = 0;
      char state = 0;
      if (std::sscanf(stat.c_str() + close_paren + 1, " %c %d", &state, &ppid) != 2) continue;
      if (ppid == pid && stat.find("(seamtrackd)") != std::string::npos)
        daemon_pid = std::stoi(e.path().filename().string());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_GT(daemon_pid, 0) << "the demo did not start seamtrackd";
  kill(pid, SIGTERM);
  int st = 0;
  waitpid(pid, &st, 0);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 128 + SIGTERM) << st;
  // The daemon is gone (reaped by init once the kernel's SIGKILL landed).
  bool gone = false;
  for (int i = 0; i < 200 && !gone; ++i) {
    const std::string stat = read_text("/proc/" + std::to_string(daemon_pid) + "/stat");
    gone = stat.empty() || stat.find(") Z") != std::string::npos;
    if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(gone) << "seamtrackd " << daemon_pid << " outlived the demo";
  EXPECT_FALSE(fs::exists(dir / "udp"));
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".udp.partial"), std::string::npos)
        << "left behind: " << e.path();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace seamtrack::cli::test
