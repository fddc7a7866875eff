// The recorder (label liveview; firmware/doc/live-view.md, "The recorder"):
// the ring and its dump files; a run of the daemon with the sim camera
// dumped, then replayed through the replay camera and `seamtrack process`
// to the same RESULTs bit for bit; the vision thread allocates nothing with
// the recorder on, a dump in progress included; the memory locked with it.
//
// This executable replaces the global operator new
// (tests/support/counting_new.hpp) to count allocations made by the daemon's
// vision thread (ASan replaces it too: label no_asan).
#include "seamtrack/firmware/recorder.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <new>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../support/counting_new.hpp"
#include "seamtrack/firmware/daemon.hpp"
#include "test_support.hpp"

namespace {
// Allocations by threads named g_watched while g_counting.
std::atomic<bool> g_counting{false};
std::atomic<long> g_watched_news{0};
char g_watched[16] = "st-vision";
thread_local bool t_is_recording_thread = false;  // the unit test's "vision" thread
std::atomic<long> g_recording_news{0};
}  // namespace

void seamtrack::test::on_allocation() noexcept {
  if (!g_counting.load(std::memory_order_relaxed)) return;
  if (t_is_recording_thread) g_recording_news.fetch_add(1, std::memory_order_relaxed);
  char name[16] = {};
  // For the calling thread glibc reads the name with prctl: no allocation.
  if (pthread_getname_np(pthread_self(), name, sizeof name) == 0 &&
      std::strcmp(name, g_watched) == 0) {
    g_watched_news.fetch_add(1, std::memory_order_relaxed);
  }
}

namespace seamtrack::firmware::test {
namespace {

namespace fs = std::filesystem;

constexpr std::uint32_t kRecorderSeed = 20261223;       // the unit test's random pixels
constexpr Nanos kDumpTimeoutNs = 60 * kNanosPerSecond;  // a few hundred small PNGs

fs::path fresh_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("seamtrack_recorder_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::vector<nlohmann::json> read_jsonl(const fs::path& file) {
  std::vector<nlohmann::json> out;
  std::ifstream in(file);
  std::string line;
  while (std::getline(in, line)) out.push_back(nlohmann::json::parse(line));
  return out;
}

// ---- the ring, without a daemon ----

TEST(Recorder, DumpHoldsTheLastFramesOldestFirstWithTheirPixelsAndResults) {
  constexpr int kCapacity = 8, kFrames = 13;  // wraps: frames 6..13 remain
  const ImageSize full{64, 32};
  const fs::path dir = fresh_dir("unit");
  Recorder rec(RecorderConfig{kCapacity, dir}, full, CV_8UC1);
  std::mt19937 rng(kRecorderSeed);
  std::vector<cv::Mat> images;
  std::vector<Roi> rois;
  for (int f = 1; f <= kFrames; ++f) {
    const Roi roi{static_cast<int>(rng() % 16), static_cast<int>(rng() % 8), 32 + f % 8, 16};
    cv::Mat img(roi.height, roi.width, CV_8UC1);
    cv::randu(img, 1, 255);
    RecordedFrame m;
    m.result.frame = static_cast<std::uint64_t>(f);
    m.result.status = static_cast<std::uint8_t>(net::ResultStatus::kOk);
    m.result.gap_mm = 0.1 * f;
    m.roi = roi;
    m.has_image = f != 9;  // frame 9: a camera error, no image
    rec.record(img, m);
    images.push_back(img);
    rois.push_back(roi);
  }
  EXPECT_EQ(rec.recorded(), static_cast<std::uint64_t>(kFrames));
  const DumpOutcome o = rec.dump(kDumpTimeoutNs);
  ASSERT_TRUE(o.ok) << o.error;
  EXPECT_EQ(o.frames, static_cast<std::size_t>(kCapacity));
  EXPECT_EQ(o.images, static_cast<std::size_t>(kCapacity - 1));
  EXPECT_FALSE(fs::exists(o.folder.string() + ".partial"));
  const std::vector<nlohmann::json> lines = read_jsonl(o.folder / "results.jsonl");
  ASSERT_EQ(lines.size(), static_cast<std::size_t>(kCapacity));
  for (int i = 0; i < kCapacity; ++i) {
    const int f = kFrames - kCapacity + 1 + i;
    const nlohmann::json& l = lines[static_cast<std::size_t>(i)];
    EXPECT_EQ(l["frame"].get<int>(), f);
    EXPECT_EQ(l["gap_mm"].get<double>(), 0.1 * f);  // exact: JSON round-trips doubles
    if (f == 9) {
      EXPECT_TRUE(l["image"].is_null());
      continue;
    }
    const cv::Mat png =
        cv::imread((o.folder / l["image"].get<std::string>()).string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(png.cols, full.width);
    ASSERT_EQ(png.rows, full.height);
    const Roi& r = rois[static_cast<std::size_t>(f - 1)];
    const cv::Mat inside = png(cv::Rect(r.x, r.y, r.width, r.height));
    EXPECT_EQ(cv::norm(inside, images[static_cast<std::size_t>(f - 1)], cv::NORM_INF), 0.0)
        << "frame " << f;
    EXPECT_EQ(cv::sum(png)[0], cv::sum(inside)[0]) << "frame " << f << ": pixels outside the ROI";
    std::ifstream side(o.folder / (l["image"].get<std::string>().substr(0, 16) + ".json"));
    const nlohmann::json sj = nlohmann::json::parse(side);
    EXPECT_EQ(sj["roi"]["x"].get<int>(), r.x);
    EXPECT_EQ(sj["roi"]["width"].get<int>(), r.width);
    EXPECT_EQ(sj["bit_depth"].get<int>(), 8);
  }
  fs::remove_all(dir);
}

// record() while a dump runs: it never waits and never allocates; frames
// whose slot a dump holds are skipped and counted, and recording goes on.
TEST(Recorder, RecordDuringADumpSkipsWithoutAllocating) {
  constexpr int kCapacity = 64;
  const ImageSize full{512, 256};
  const fs::path dir = fresh_dir("concurrent");
  Recorder rec(RecorderConfig{kCapacity, dir}, full, CV_16UC1);
  cv::Mat img(64, 512, CV_16UC1);
  cv::randu(img, 0, 65535);
  RecordedFrame m;
  m.roi = Roi{0, 96, 512, 64};
  m.has_image = true;
  for (int f = 1; f <= kCapacity; ++f) {
    m.result.frame = static_cast<std::uint64_t>(f);
    rec.record(img, m);
  }
  std::atomic<bool> done{false};
  std::uint64_t frame = kCapacity;
  std::thread writer([&] {
    t_is_recording_thread = true;
    while (!done.load()) {
      m.result.frame = ++frame;
      rec.record(img, m);
    }
  });
  g_recording_news = 0;
  g_counting = true;
  const DumpOutcome o = rec.dump(kDumpTimeoutNs);
  done = true;
  writer.join();
  g_counting = false;
  ASSERT_TRUE(o.ok) << o.error;
  EXPECT_EQ(g_recording_news.load(), 0) << "record() allocated";
  EXPECT_EQ(o.frames, static_cast<std::size_t>(kCapacity));
  EXPECT_GT(rec.skipped(), 0u) << "no record() met a held slot: the test did not overlap a dump";
  EXPECT_GT(rec.recorded(), static_cast<std::uint64_t>(kCapacity)) << "recording did not resume";
  const std::vector<nlohmann::json> lines = read_jsonl(o.folder / "results.jsonl");
  ASSERT_EQ(lines.size(), static_cast<std::size_t>(kCapacity));
  // The ring as it was when the dump began: consecutive frames, oldest first.
  for (int i = 1; i < kCapacity; ++i) {
    EXPECT_EQ(lines[static_cast<std::size_t>(i)]["frame"].get<int>(),
              lines[static_cast<std::size_t>(i - 1)]["frame"].get<int>() + 1);
  }
  const cv::Mat png =
      cv::imread((o.folder / lines[0]["image"].get<std::string>()).string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(png.type(), CV_16UC1);
  EXPECT_EQ(cv::norm(png(cv::Rect(0, 96, 512, 64)), img, cv::NORM_INF), 0.0);
  fs::remove_all(dir);
}

TEST(RecorderConfig, KeysParsedAndBadValuesNamed) {
  const std::string base = "network: {bind_address: 127.0.0.1, port: 0}\ncamera: {backend: sim}\n";
  const DaemonConfig c = config_from_yaml("recorder: {frames: 100, folder: /tmp/rec}\n" + base);
  EXPECT_EQ(c.recorder.frames, 100);
  EXPECT_EQ(c.recorder.folder, fs::path("/tmp/rec"));
  const auto error_of = [&base](const std::string& yaml) {
    try {
      config_from_yaml(yaml + base);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error_of("recorder: {frames: 5000, folder: /tmp}\n").find("recorder.frames"),
            std::string::npos);
  EXPECT_NE(error_of("recorder: {frames: 10}\n").find("recorder.folder"), std::string::npos);
  EXPECT_NE(error_of("recorder: {frames: 10, folder: /tmp, size: 3}\n").find("size"),
            std::string::npos);
  EXPECT_EQ(config_from_yaml(base).recorder.frames, 0);  // off by default
}

// ---- the daemon: record, dump, replay ----

struct TriggerRun {
  std::vector<net::Result> results;
};

// The scenes a dump is replayed from: the seam weaving across the ROI, and
// the same faster with spatter on a seeded fraction of the frames.
const std::string kWeave = "motion: {speed_mm_s: 50, weave_amplitude_mm: 1.0, weave_period_s: 0.1}";
const std::string kSpatter =
    "motion: {speed_mm_s: 80, weave_amplitude_mm: 2.0, weave_period_s: 0.07}, spatter_fraction: "
    "0.3";

std::string sim_yaml(const fs::path& rec_dir, int frames, const std::string& realtime,
                     const std::string& scene = kWeave) {
  return "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1]}\n"
         "realtime: " +
         realtime +
         "\n"
         "camera:\n"
         "  backend: sim\n"
         "  roi: {x: 0, y: 96, width: 512, height: 64}\n"
         "  exposure_us: 100\n"
         "  sim: {pace: virtual, zero_readout: true, " +
         scene +
         "}\n"
         "vision: {joint: butt, tracking: {half_width_mm: 0}}\n"
         "recorder: {frames: " +
         std::to_string(frames) + ", folder: " + rec_dir.string() + "}\n";
}

std::string replay_yaml(const fs::path& dump) {
  return "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1]}\n"
         "realtime: {policy: off}\n"
         "camera:\n"
         "  backend: replay\n"
         "  roi: {x: 0, y: 96, width: 512, height: 64}\n"
         "  exposure_us: 100\n"
         "  replay: {folder: " +
         dump.string() +
         ", loop: false, pace: virtual, zero_readout: true}\n"
         "vision: {joint: butt, tracking: {half_width_mm: 0}}\n";
}

// The vision thread records a frame just after its RESULT is sent: wait
// until it has recorded `n` (a dump right after the last RESULT could miss it).
void wait_recorded(const Daemon& d, std::uint64_t n) {
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::nanoseconds(kReplyTimeoutNs);
  while (d.recorder()->recorded() < n && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ASSERT_GE(d.recorder()->recorded(), n);
}

// `n` triggers, one at a time (each RESULT before the next trigger: no BUSY).
TriggerRun trigger(Daemon& d, int n, std::uint32_t first_seq = 1) {
  Client robot(kLoopback, kLoopback, d.local_address().port);
  TriggerRun run;
  for (int i = 0; i < n; ++i) {
    EXPECT_TRUE(robot.trigger(first_seq + static_cast<std::uint32_t>(i), 0));
    const auto r = robot.receive<net::Result>();
    EXPECT_TRUE(r) << "no RESULT for trigger " << i;
    if (r) run.results.push_back(*r);
  }
  return run;
}

// The measurement of a RESULT, compared bit for bit (NaN = NaN).
void expect_same_measurement(const net::Result& a, const net::Result& b, const std::string& what) {
  const auto bits = [](double v) {
    std::uint64_t u = 0;
    std::memcpy(&u, &v, sizeof u);
    return std::isnan(v) ? std::uint64_t{0x7ff8000000000000} : u;
  };
  EXPECT_EQ(a.status, b.status) << what;
  for (int k = 0; k < 3; ++k) EXPECT_EQ(bits(a.p_S_mm[k]), bits(b.p_S_mm[k])) << what;
  EXPECT_EQ(bits(a.alpha_rad), bits(b.alpha_rad)) << what;
  EXPECT_EQ(bits(a.gap_mm), bits(b.gap_mm)) << what;
  EXPECT_EQ(bits(a.mismatch_mm), bits(b.mismatch_mm)) << what;
  EXPECT_EQ(bits(a.width_mm), bits(b.width_mm)) << what;
  EXPECT_EQ(bits(a.quality), bits(b.quality)) << what;
  EXPECT_EQ(bits(a.column_px), bits(b.column_px)) << what;
  EXPECT_EQ(a.roi_y, b.roi_y) << what;
  EXPECT_EQ(a.roi_height, b.roi_height) << what;
}

std::string run_command(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return out;
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  pclose(p);
  return out;
}

class RecorderReplay : public ::testing::TestWithParam<std::string> {};

TEST_P(RecorderReplay, ADumpReplaysToTheSameResultsBitForBit) {
  constexpr int kRing = 48, kTriggers = 60;  // the ring keeps the last 48 of 60
  const fs::path dir = fresh_dir("replay");
  TriggerRun recorded;
  DumpOutcome o;
  {
    Daemon d(config_from_yaml(sim_yaml(dir, kRing, "{policy: off}", GetParam())));
    d.start();
    recorded = trigger(d, kTriggers);
    ASSERT_NE(d.recorder(), nullptr);
    wait_recorded(d, kTriggers);
    o = d.recorder()->dump(kDumpTimeoutNs);
    d.stop();
  }
  ASSERT_TRUE(o.ok) << o.error;
  ASSERT_EQ(recorded.results.size(), static_cast<std::size_t>(kTriggers));
  ASSERT_EQ(o.frames, static_cast<std::size_t>(kRing));
  ASSERT_EQ(o.images, static_cast<std::size_t>(kRing));
  std::size_t ok = 0;
  std::vector<double> ys;
  for (int i = kTriggers - kRing; i < kTriggers; ++i) {
    const net::Result& r = recorded.results[static_cast<std::size_t>(i)];
    ok += r.status == static_cast<std::uint8_t>(net::ResultStatus::kOk);
    ys.push_back(r.p_S_mm[1]);
  }
  // The scene must measure and move, or equal RESULTs prove little.
  ASSERT_GE(ok, static_cast<std::size_t>(kRing / 4)) << "the sim scene gave few ok results";
  EXPECT_GT(*std::max_element(ys.begin(), ys.end()) - *std::min_element(ys.begin(), ys.end()), 0.1)
      << "the seam did not move between frames";

  // results.jsonl carries the RESULTs as sent.
  const std::vector<nlohmann::json> lines = read_jsonl(o.folder / "results.jsonl");
  ASSERT_EQ(lines.size(), static_cast<std::size_t>(kRing));
  for (int i = 0; i < kRing; ++i) {
    const net::Result& r = recorded.results[static_cast<std::size_t>(kTriggers - kRing + i)];
    EXPECT_EQ(lines[static_cast<std::size_t>(i)]["frame"].get<std::uint64_t>(), r.frame);
    EXPECT_EQ(lines[static_cast<std::size_t>(i)]["status_code"].get<int>(), r.status);
  }

  // The replay camera over the dump.
  TriggerRun replayed;
  {
    Daemon d(config_from_yaml(replay_yaml(o.folder)));
    d.start();
    replayed = trigger(d, kRing);
    d.stop();
  }
  ASSERT_EQ(replayed.results.size(), static_cast<std::size_t>(kRing));
  for (int i = 0; i < kRing; ++i) {
    expect_same_measurement(recorded.results[static_cast<std::size_t>(kTriggers - kRing + i)],
                            replayed.results[static_cast<std::size_t>(i)],
                            "replayed frame " + std::to_string(i));
  }

  // `seamtrack process` over the dump (ROI and bit depth from the sidecars).
  const std::string out =
      run_command(std::string(SEAMTRACK_CLI_PATH) + " process --sensor " + sensor_yaml_path() +
                  " --joint butt --method gaussian " + o.folder.string() + " 2>&1");
  std::istringstream in(out);
  std::string line;
  int i = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] != '{') continue;
    const nlohmann::json j = nlohmann::json::parse(line);
    ASSERT_LT(i, kRing) << out;
    const net::Result& r = recorded.results[static_cast<std::size_t>(kTriggers - kRing + i)];
    const std::string what = "process line " + std::to_string(i);
    EXPECT_EQ(j["status"].get<std::string>(),
              std::string(net::to_string(static_cast<net::ResultStatus>(r.status))))
        << what;
    if (r.status == static_cast<std::uint8_t>(net::ResultStatus::kOk)) {
      for (int k = 0; k < 3; ++k)
        EXPECT_EQ(j["p_S_mm"][k].get<double>(), r.p_S_mm[static_cast<std::size_t>(k)]) << what;
      EXPECT_EQ(j["alpha_rad"].get<double>(), r.alpha_rad) << what;
      EXPECT_EQ(j["gap_mm"].get<double>(), r.gap_mm) << what;
      EXPECT_EQ(j["mismatch_mm"].get<double>(), r.mismatch_mm) << what;
      EXPECT_EQ(j["quality"].get<double>(), r.quality) << what;
      EXPECT_EQ(j["column"].get<double>(), r.column_px) << what;
    }
    ++i;
  }
  EXPECT_EQ(i, kRing) << out;
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Scenes, RecorderReplay, ::testing::Values(kWeave, kSpatter),
                         [](const ::testing::TestParamInfo<std::string>& i) {
                           return i.param == kWeave ? std::string("Weave")
                                                    : std::string("WeaveWithSpatter");
                         });

// The vision thread with the recorder (and the live view's snapshots) on,
// a dump running through part of the run: no allocation on it once warm.
TEST(RecorderDaemon, VisionThreadDoesNotAllocateWithTheRecorderOn) {
  constexpr int kRing = 32, kWarmup = kRing + 8, kTriggers = 120;  // the ring full, wrapping
  const fs::path dir = fresh_dir("noalloc");
  DaemonConfig cfg = config_from_yaml(sim_yaml(dir, kRing, "{policy: off}"));
  cfg.http.enabled = true;  // the snapshot copy too (no server: the daemon side only)
  Daemon d(cfg);
  d.start();
  trigger(d, kWarmup);
  g_watched_news = 0;
  g_counting = true;
  std::thread dumper([&d] { d.recorder()->dump(kDumpTimeoutNs); });
  const TriggerRun run = trigger(d, kTriggers, kWarmup + 1);
  dumper.join();
  g_counting = false;
  d.stop();
  EXPECT_EQ(run.results.size(), static_cast<std::size_t>(kTriggers));
  EXPECT_EQ(g_watched_news.load(), 0) << "the vision thread allocated";
  EXPECT_EQ(d.recorder()->dumps(), 1u);
  fs::remove_all(dir);
}

// seamtrackd as a child process on `config`: the MiB its start-up line says
// it locked (-1: no such line; 0 with *refused: mlock was refused).
double seamtrackd_locked_mib(const fs::path& config, bool* refused) {
  int out_pipe[2];
  if (pipe(out_pipe) != 0) return -1.0;
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(out_pipe[1], 1);
    dup2(out_pipe[1], 2);
    close(out_pipe[0]);
    execl(SEAMTRACKD_PATH, "seamtrackd", "--config", config.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out_pipe[1]);
  FILE* out = fdopen(out_pipe[0], "r");
  double mib = -1.0;
  char line[512];
  while (std::fgets(line, sizeof line, out) != nullptr) {
    if (std::strstr(line, "mlock") != nullptr) *refused = true;
    if (const char* m = std::strstr(line, "memory at start: locked ")) {
      mib = std::strtod(m + std::strlen("memory at start: locked "), nullptr);
      std::printf("[ figure ] %s: %s", config.filename().c_str(), m);
      break;
    }
  }
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  std::fclose(out);
  return mib;
}

// The memory locked at start with the recorder on, seamtrackd on the
// example config (firmware/deploy/seamtrackd.yaml, on loopback): the ring is
// locked with the rest (its bytes on top of the daemon without it), and the
// total stays within the footprint target.
TEST(RecorderDaemon, LockedMemoryWithTheRecorderOnIsTheRingOnTopAndWithinTheTarget) {
  constexpr int kRing = 200;  // 0.8 s at 250 Hz: 25 MiB of 8-bit 512 x 256 frames
  // Besides the ring's bytes: the heap's and the stacks' locked size varies
  // by a few hundred KiB between two start-ups.
  constexpr double kSlackMib = 1.0;
  constexpr double kTargetMib = 64.0;  // locked memory fit for a small sensor computer
  const fs::path dir = fresh_dir("locked");
  std::ifstream in(std::string(SEAMTRACK_SOURCE_DIR) + "/firmware/deploy/seamtrackd.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string base = ss.str();
  const auto replace = [&base](const std::string& from, const std::string& to) {
    const std::size_t at = base.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    base.replace(at, from.size(), to);
  };
  replace("/usr/share/seamtrack/sensor.yaml", sensor_yaml_path());
  replace("bind_address: 0.0.0.0", "bind_address: 127.0.0.1");
  replace("port: 50200", "port: 0");
  std::ofstream(dir / "without.yaml") << base;
  std::ofstream(dir / "with.yaml") << base << "recorder: {frames: " << kRing
                                   << ", folder: " << (dir / "dumps").string() << "}\n";
  bool refused = false;
  const double without = seamtrackd_locked_mib(dir / "without.yaml", &refused);
  const double with = seamtrackd_locked_mib(dir / "with.yaml", &refused);
  fs::remove_all(dir);
  ASSERT_GE(without, 0.0) << "no start-up line";
  ASSERT_GE(with, 0.0) << "no start-up line";
  if (refused) GTEST_SKIP() << "mlock refused here (no CAP_IPC_LOCK): nothing locked";
  const double ring_mib = kRing * 512.0 * 256.0 / (1024.0 * 1024.0);
  EXPECT_NEAR(with - without, ring_mib, kSlackMib);
  EXPECT_LE(with, kTargetMib);
}

}  // namespace
}  // namespace seamtrack::firmware::test
