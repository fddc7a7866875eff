// The live view end to end (label liveview): seamtrackd as a process with the
// sim camera and the live view on loopback (HTTP port 0, read back from its
// output), triggered over UDP; then /api/status, /api/profile.json,
// /api/frame.png and /metrics checked against the RESULTs and the protocol's
// STATUS, and `/` loaded in headless Chromium, whose DOM must show the
// latest RESULT's seam values. The address checks of the config as unit tests.
// GCC 12 at -O1 with ASan reports -Wmaybe-uninitialized inside std::regex's
// std::function members (a false positive of its inliner: the full ASan
// build, SEAMTRACK_ASAN_SCOPE=all, stopped on it).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "seamtrack/firmware/live_view.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <thread>

#include "seamtrack/core/config.hpp"
#include "seamtrack/firmware/daemon_config.hpp"
#include "seamtrack/firmware/recorder.hpp"
#include "test_support.hpp"

// After Eigen (through the headers above): <resolv.h>, which httplib.h
// includes, defines _res, a name Eigen uses.
#include <httplib.h>

namespace seamtrack::firmware::test {
namespace {

constexpr int kRoiX = 0, kRoiY = 96, kRoiWidth = 512, kRoiHeight = 64;  // the test's ROI
constexpr int kTriggers = 40;  // enough for a latency histogram with several frames

std::string live_yaml(const std::string& http) {
  return "sensor_model: " + sensor_yaml_path() +
         "\n"
         "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1]}\n"
         "realtime: {policy: off}\n"
         "camera:\n"
         "  backend: sim\n"
         "  roi: {x: " +
         std::to_string(kRoiX) + ", y: " + std::to_string(kRoiY) +
         ", width: " + std::to_string(kRoiWidth) + ", height: " + std::to_string(kRoiHeight) +
         "}\n"
         "  exposure_us: 100\n"
         "  sim: {pace: virtual, static_content: true}\n" +
         http;
}

// seamtrackd as a child process; its stdout read line by line.
class DaemonProcess {
 public:
  explicit DaemonProcess(const std::string& config_file) {
    int out_pipe[2];
    if (pipe(out_pipe) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(out_pipe[1], 1);
      close(out_pipe[0]);
      execl(SEAMTRACKD_PATH, "seamtrackd", "--config", config_file.c_str(),
            static_cast<char*>(nullptr));
      _exit(127);
    }
    close(out_pipe[1]);
    out_ = fdopen(out_pipe[0], "r");
  }
  pid_t pid() const { return pid_; }
  ~DaemonProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      int status = 0;
      waitpid(pid_, &status, 0);
    }
    if (out_ != nullptr) std::fclose(out_);
  }
  // Reads lines until one contains `what`; returns it ("" at end of output).
  std::string line_with(const std::string& what) {
    char line[512];
    while (out_ != nullptr && std::fgets(line, sizeof line, out_) != nullptr) {
      if (std::string(line).find(what) != std::string::npos) return line;
    }
    return "";
  }

 private:
  pid_t pid_ = -1;
  FILE* out_ = nullptr;
};

// Prometheus text format 0.0.4: "name{labels} value" per sample line,
// "# HELP" / "# TYPE" comments. Returns sample -> value; fails the test on a
// line that is neither.
std::map<std::string, double> parse_prometheus(const std::string& text) {
  static const std::regex sample(
      R"(^([a-zA-Z_:][a-zA-Z0-9_:]*(\{[a-zA-Z_][a-zA-Z0-9_]*="[^"]*"(,[a-zA-Z_][a-zA-Z0-9_]*="[^"]*")*\})?) ([-+0-9.eE]+|\+Inf|NaN)$)");
  static const std::regex comment(R"(^# (HELP|TYPE) [a-zA-Z_:][a-zA-Z0-9_:]* .*$)");
  std::map<std::string, double> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::smatch m;
    if (std::regex_match(line, m, sample)) {
      EXPECT_EQ(out.count(m[1]), 0u) << "sample given twice: " << line;
      out[m[1]] = std::strtod(m[4].str().c_str(), nullptr);
    } else {
      EXPECT_TRUE(std::regex_match(line, comment)) << "not Prometheus text: '" << line << "'";
    }
  }
  return out;
}

// `data-value="..."` of the element with this id in Chromium's dumped DOM.
std::string dom_value(const std::string& dom, const std::string& id) {
  const std::regex re("id=\"" + id + "\"[^>]*data-value=\"([^\"]*)\"");
  std::smatch m;
  return std::regex_search(dom, m, re) ? m[1].str() : std::string("<no " + id + ">");
}

std::string run(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return out;
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  pclose(p);
  return out;
}

TEST(LiveViewConfig, AddressParsedAndRefusedOnTheRobotsAddress) {
  HttpConfig h;
  EXPECT_FALSE(parse_http_address("127.0.0.1", &h));
  EXPECT_FALSE(parse_http_address("127.0.0.1:99999", &h));
  EXPECT_FALSE(parse_http_address("localhost:80", &h));
  ASSERT_TRUE(parse_http_address("127.0.0.1:8080", &h));
  EXPECT_EQ(h.address, "127.0.0.1");
  EXPECT_EQ(h.port, 8080);
  net::UdpOptions robot;
  robot.bind_address = "192.168.10.2";
  EXPECT_TRUE(check_http_address(h, robot).empty());
  HttpConfig same = h;
  same.address = "192.168.10.2";
  EXPECT_NE(check_http_address(same, robot).find("robot's address"), std::string::npos);
  HttpConfig any = h;
  any.address = "0.0.0.0";
  EXPECT_NE(check_http_address(any, robot).find("0.0.0.0"), std::string::npos);
  net::UdpOptions on_lo;
  on_lo.interface = "lo";  // the robot's interface is lo here: 127.0.0.1 lies on it
  EXPECT_NE(check_http_address(h, on_lo).find("robot's interface"), std::string::npos);
}

TEST(LiveViewConfig, ConfigFileRefusesTheRobotsInterface) {
  EXPECT_THROW(config_from_yaml("network: {bind_address: 127.0.0.1, port: 0, interface: lo}\n"
                                "camera: {backend: sim}\n"
                                "http: {address: \"127.0.0.1:0\"}\n"),
               ConfigError);
  EXPECT_THROW(config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n"
                                "http: {address: \"127.0.0.1\"}\n"),
               ConfigError);
  const DaemonConfig c = config_from_yaml(
      "network: {port: 0}\ncamera: {backend: sim}\nhttp: {address: \"127.0.0.1:0\"}\n");
  EXPECT_TRUE(c.http.enabled);
}

TEST(LiveView, EndpointsAndPageShowTheLatestResult) {
  const std::string dir = ::testing::TempDir() + "/live_view_test";
  std::filesystem::remove_all(dir);  // no profile folder of an earlier run
  std::filesystem::create_directories(dir);
  const std::string file = dir + "/seamtrackd.yaml";
  std::ofstream(file) << live_yaml("http: {address: \"127.0.0.1:0\"}\n");
  DaemonProcess d(file);
  const std::string listen = d.line_with("listening on ");
  ASSERT_FALSE(listen.empty()) << "seamtrackd did not start";
  const auto at = listen.find("listening on ") + 13;
  const auto udp = net::parse_socket_address(listen.substr(at, listen.find(' ', at) - at));
  ASSERT_TRUE(udp) << listen;
  const std::string live = d.line_with("live view on http://127.0.0.1:");
  ASSERT_FALSE(live.empty()) << "no live view line";
  const int port = std::atoi(live.c_str() + live.rfind(':') + 1);
  ASSERT_GT(port, 0) << live;

  Client robot(kLoopback, udp->ip, udp->port);
  net::Result last;
  for (int k = 0; k < kTriggers; ++k) {
    ASSERT_TRUE(robot.trigger(static_cast<std::uint32_t>(k + 1), k));
    const auto r = robot.receive<net::Result>();
    ASSERT_TRUE(r) << "no RESULT for trigger " << k;
    last = *r;
  }
  ASSERT_EQ(last.status, static_cast<std::uint8_t>(net::ResultStatus::kOk));

  httplib::Client http("127.0.0.1", port);
  // /api/status: the last RESULT, bit for bit (JSON numbers round-trip).
  const auto st = http.Get("/api/status");
  ASSERT_TRUE(st) << "GET /api/status failed";
  ASSERT_EQ(st->status, 200);
  const nlohmann::json sj = nlohmann::json::parse(st->body);
  EXPECT_EQ(sj["result"]["frame"].get<std::uint64_t>(), last.frame);
  EXPECT_EQ(sj["result"]["status"], "ok");
  EXPECT_EQ(sj["result"]["p_S_mm"][1].get<double>(), last.p_S_mm[1]);
  EXPECT_EQ(sj["result"]["p_S_mm"][2].get<double>(), last.p_S_mm[2]);
  EXPECT_EQ(sj["result"]["gap_mm"].get<double>(), last.gap_mm);
  EXPECT_EQ(sj["result"]["quality"].get<double>(), last.quality);
  EXPECT_EQ(sj["counters"]["triggers_rx"].get<std::uint64_t>(), kTriggers);
  EXPECT_EQ(sj["latency_ns"]["window"].get<int>(), kTriggers);

  // /api/profile.json: the stripe across the ROI, the profile, the seam.
  const auto pr = http.Get("/api/profile.json");
  ASSERT_TRUE(pr);
  const nlohmann::json pj = nlohmann::json::parse(pr->body);
  EXPECT_EQ(pj["frame"].get<std::uint64_t>(), last.frame);
  EXPECT_GT(pj["stripe"]["row_px"].size(), static_cast<std::size_t>(kRoiWidth / 2));
  EXPECT_GT(pj["profile"]["y_mm"].size(), static_cast<std::size_t>(kRoiWidth / 2));
  EXPECT_EQ(pj["profile"]["y_mm"].size(), pj["profile"]["z_mm"].size());
  EXPECT_EQ(pj["seam"]["y_mm"].get<double>(), last.p_S_mm[1]);

  // /api/frame.png: a PNG of the ROI's size; the overlay in colour.
  const auto png = http.Get("/api/frame.png");
  ASSERT_TRUE(png);
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  const std::vector<std::uint8_t> bytes(png->body.begin(), png->body.end());
  const cv::Mat img = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(img.empty()) << "not a PNG";
  EXPECT_EQ(img.cols, kRoiWidth);
  EXPECT_EQ(img.rows, kRoiHeight);
  EXPECT_EQ(img.channels(), 1);
  const auto ov = http.Get("/api/frame.png?overlay=1");
  ASSERT_TRUE(ov);
  const cv::Mat oimg =
      cv::imdecode(std::vector<std::uint8_t>(ov->body.begin(), ov->body.end()), cv::IMREAD_COLOR);
  ASSERT_FALSE(oimg.empty());
  EXPECT_EQ(oimg.cols, kRoiWidth);
  int red = 0;
  for (int y = 0; y < oimg.rows; ++y)
    for (int x = 0; x < oimg.cols; ++x) red += oimg.at<cv::Vec3b>(y, x) == cv::Vec3b(0, 0, 255);
  EXPECT_GT(red, kRoiWidth / 2) << "the stripe is not drawn";

  // /metrics against the protocol's STATUS (asked first: its own datagram
  // is then counted in both).
  ASSERT_TRUE(robot.send(1000, net::StatusRequest{}));
  const auto status = robot.receive<net::StatusReply>();
  ASSERT_TRUE(status);
  const auto met = http.Get("/metrics");
  ASSERT_TRUE(met);
  EXPECT_EQ(met->get_header_value("Content-Type"), "text/plain; version=0.0.4");
  const std::map<std::string, double> m = parse_prometheus(met->body);
  for (std::size_t i = 0; i < static_cast<std::size_t>(net::Counter::kCount); ++i) {
    const auto c = static_cast<net::Counter>(i);
    const bool gauge = c == net::Counter::kMemoryLockedKib || c == net::Counter::kMemoryResidentKib;
    const std::string name =
        "seamtrack_" + std::string(net::to_string(c)) + (gauge ? "" : "_total");
    ASSERT_EQ(m.count(name), 1u) << name << " missing";
    EXPECT_EQ(m.at(name), static_cast<double>(status->counters[i])) << name;
  }
  EXPECT_EQ(
      m.at("seamtrack_results_by_status_total{status=\"ok\"}"),
      static_cast<double>(status->counters[static_cast<std::size_t>(net::Counter::kResultsOk)]));
  EXPECT_EQ(m.at("seamtrack_rx_to_start_seconds_count"), kTriggers);
  EXPECT_EQ(m.at("seamtrack_rx_to_start_seconds_bucket{le=\"+Inf\"}"), kTriggers);
  EXPECT_EQ(m.at("seamtrack_acquisition_to_result_seconds_count"), kTriggers);
  EXPECT_EQ(m.count("seamtrack_camera_busy{backend=\"sim\"}"), 1u);
  EXPECT_EQ(m.count("seamtrack_track_valid"), 1u);

  // `/` in headless Chromium: the DOM shows the latest RESULT.
  if (run("command -v chromium").empty()) GTEST_SKIP() << "chromium is not installed";
  // 20 rounds of updates, then the page is idle (virtual time runs out).
  const std::string url = "'http://127.0.0.1:" + std::to_string(port) + "/?updates=20'";
  // One profile folder per run: a second run on the same folder hands its
  // URL to the first instance and waits.
  const auto flags = [&dir](const std::string& profile) {
    return " --headless --no-sandbox --disable-gpu --disable-background-networking"
           " --disable-component-update --disable-sync --no-first-run --user-data-dir=" +
           dir + "/" + profile + " ";
  };
  const std::string dom = run("timeout 120 chromium" + flags("chromium-dom") +
                              "--virtual-time-budget=5000 --dump-dom " + url + " 2>/dev/null");
  ASSERT_NE(dom.find("seamtrack live view"), std::string::npos) << dom.substr(0, 500);
  const std::regex drawn("data-drawn-frame=\"([0-9]+)\"");
  std::smatch dm;
  ASSERT_TRUE(std::regex_search(dom, dm, drawn)) << "the page drew no frame";
  EXPECT_EQ(std::stoull(dm[1].str()), last.frame);
  EXPECT_EQ(dom_value(dom, "seam-frame"), std::to_string(last.frame));
  EXPECT_EQ(dom_value(dom, "seam-status"), "ok");
  EXPECT_EQ(std::strtod(dom_value(dom, "seam-y").c_str(), nullptr), last.p_S_mm[1]);
  EXPECT_EQ(std::strtod(dom_value(dom, "seam-z").c_str(), nullptr), last.p_S_mm[2]);
  EXPECT_EQ(std::strtod(dom_value(dom, "seam-gap").c_str(), nullptr), last.gap_mm);
  EXPECT_EQ(std::strtod(dom_value(dom, "seam-mismatch").c_str(), nullptr), last.mismatch_mm);
  EXPECT_EQ(std::strtod(dom_value(dom, "seam-quality").c_str(), nullptr), last.quality);
  // The alpha shown in degrees is the RESULT's radians converted.
  constexpr double kDegreeRoundingDeg = 1e-9;  // a double's rounding in the conversion
  EXPECT_NEAR(std::strtod(dom_value(dom, "seam-alpha").c_str(), nullptr),
              last.alpha_rad * 180.0 / M_PI, kDegreeRoundingDeg);
  const std::string shot = dir + "/live_view.png";
  std::filesystem::remove(shot);
  // Virtual time, as for the DOM: in real time headless Chromium takes the
  // screenshot at the load event, before the page's first fetches return.
  run("timeout 120 chromium" + flags("chromium-shot") +
      "--virtual-time-budget=5000 --window-size=1400,1100 --screenshot=" + shot + " " + url +
      " 2>/dev/null");
  const cv::Mat screen = cv::imread(shot);
  ASSERT_FALSE(screen.empty()) << "no screenshot at " << shot;
  EXPECT_EQ(screen.cols, 1400);
  // The image with its overlay is on it: the stripe's red pixels, about one
  // per ROI column (the page shows the image at 1:1 or larger).
  int red_px = 0;
  for (int y = 0; y < screen.rows; ++y) {
    for (int x = 0; x < screen.cols; ++x) {
      const cv::Vec3b p = screen.at<cv::Vec3b>(y, x);
      red_px += p[2] > 200 && p[1] < 80 && p[0] < 80;
    }
  }
  EXPECT_GT(red_px, kRoiWidth / 2) << "the screenshot shows no stripe: " << shot;
  std::printf("screenshot: %s\n", shot.c_str());
}

// ---- settings from the page, the token, the recorder's dump ----

constexpr char kToken[] = "s3cret-token-for-the-test";

std::string token_file(const std::string& name, const std::string& content) {
  const std::string dir = ::testing::TempDir() + "/live_view_settings";
  std::filesystem::create_directories(dir);
  const std::string f = dir + "/" + name;
  std::ofstream(f) << content;
  return f;
}

TEST(LiveViewConfig, TokenFileMissingUnreadableOrEmptyIsAClearConfigError) {
  const std::string base = "network: {port: 0}\ncamera: {backend: sim}\n";
  const auto error_of = [&base](const std::string& http) {
    try {
      config_from_yaml(base + http);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string missing =
      error_of("http: {address: \"127.0.0.1:0\", token_file: /nonexistent/token}\n");
  EXPECT_NE(missing.find("http.token_file"), std::string::npos) << missing;
  EXPECT_NE(missing.find("/nonexistent/token"), std::string::npos) << missing;
  EXPECT_NE(missing.find("no such file"), std::string::npos) << missing;
  const std::string empty = token_file("empty", "");
  EXPECT_NE(error_of("http: {address: \"127.0.0.1:0\", token_file: " + empty + "}\n").find("empty"),
            std::string::npos);
  const std::string blank = token_file("blank", "   \n\nsecond line\n");
  EXPECT_NE(error_of("http: {address: \"127.0.0.1:0\", token_file: " + blank + "}\n")
                .find("the token (first line) is empty"),
            std::string::npos);
  const std::string good = token_file("good", std::string(kToken) + "\n");
  const DaemonConfig c =
      config_from_yaml(base + "http: {address: \"127.0.0.1:0\", token_file: " + good + "}\n");
  EXPECT_EQ(c.http.token, kToken);
}

// The daemon and its live view in this process, triggered over loopback.
struct InProcess {
  explicit InProcess(const std::string& http_yaml)
      : daemon(config_from_yaml(live_yaml(http_yaml) +
                                "presets:\n  - {id: 7, joint: lap, stripe_method: centroid}\n")),
        live(daemon, daemon.config().http) {
    daemon.start();
    live.start();
  }
  ~InProcess() {
    live.stop();
    daemon.stop();
  }
  Daemon daemon;
  LiveView live;
};

httplib::Result post(httplib::Client& c, const std::string& path, const std::string& body,
                     const std::string& token) {
  httplib::Headers h;
  if (!token.empty()) h.emplace("Authorization", "Bearer " + token);
  return c.Post(path, h, body, "application/json");
}

TEST(LiveViewSettings, RefusedWithoutTheTokenAppliedWithItFromTheNextFrame) {
  const std::string tf = token_file("token", std::string(kToken) + "\n");
  InProcess p("http: {address: \"127.0.0.1:0\", token_file: " + tf + "}\n");
  Client robot(kLoopback, kLoopback, p.daemon.local_address().port);
  httplib::Client http("127.0.0.1", p.live.port());
  std::uint32_t seq = 0;
  const auto shoot = [&]() {
    EXPECT_TRUE(robot.trigger(++seq, 0));
    const auto r = robot.receive<net::Result>();
    EXPECT_TRUE(r);
    return r.value_or(net::Result{});
  };
  EXPECT_EQ(shoot().joint, static_cast<std::uint8_t>(JointType::kButt));

  const std::string lap = R"({"joint": "lap"})";
  for (const std::string& wrong : {std::string(), std::string("s3cret-token-for-the-tesT"),
                                   std::string(kToken) + "x", std::string("s3cret")}) {
    const auto r = post(http, "/api/settings", lap, wrong);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 401) << "token '" << wrong << "'";
    EXPECT_EQ(nlohmann::json::parse(r->body)["status"], "bad_token");
  }
  EXPECT_EQ(shoot().joint, static_cast<std::uint8_t>(JointType::kButt)) << "a refused change took";

  const auto ok = post(http, "/api/settings", lap, kToken);
  ASSERT_TRUE(ok);
  ASSERT_EQ(ok->status, 200) << ok->body;
  const nlohmann::json oj = nlohmann::json::parse(ok->body);
  EXPECT_EQ(oj["status"], "applied");
  const net::Result next = shoot();
  EXPECT_EQ(next.frame, oj["first_frame"].get<std::uint64_t>());
  EXPECT_EQ(next.joint, static_cast<std::uint8_t>(JointType::kLap));

  // ROI and exposure: the RESULT carries the ROI; the page's status shows both.
  const auto roi = post(http, "/api/settings",
                        R"({"roi": {"x": 16, "y": 100, "width": 480, "height": 48},
                            "exposure_us": 250, "joint": "butt", "stripe_method": "steger"})",
                        kToken);
  ASSERT_TRUE(roi);
  ASSERT_EQ(roi->status, 200) << roi->body;
  const net::Result after = shoot();
  EXPECT_EQ(after.roi_x, 16);
  EXPECT_EQ(after.roi_y, 100);
  EXPECT_EQ(after.roi_width, 480);
  EXPECT_EQ(after.roi_height, 48);
  EXPECT_EQ(after.joint, static_cast<std::uint8_t>(JointType::kButt));

  // A preset from the config: its values as one change.
  const auto pre = post(http, "/api/settings", R"({"preset": 7})", kToken);
  ASSERT_TRUE(pre);
  ASSERT_EQ(pre->status, 200) << pre->body;
  EXPECT_EQ(shoot().joint, static_cast<std::uint8_t>(JointType::kLap));
  const auto no_preset = post(http, "/api/settings", R"({"preset": 8})", kToken);
  ASSERT_TRUE(no_preset);
  EXPECT_EQ(no_preset->status, 422);
  EXPECT_NE(no_preset->body.find("no preset 8"), std::string::npos) << no_preset->body;
}

// Bad values get the refusal a CONFIG datagram with them gets (status and
// reason of its CONFIG_ACK), and change nothing.
TEST(LiveViewSettings, BadValuesGetTheSameRefusalsAsConfig) {
  const std::string tf = token_file("token", std::string(kToken) + "\n");
  InProcess p("http: {address: \"127.0.0.1:0\", token_file: " + tf + "}\n");
  Client robot(kLoopback, kLoopback, p.daemon.local_address().port);
  httplib::Client http("127.0.0.1", p.live.port());
  struct Case {
    std::string body;
    net::Config config;  // the same change as a datagram
  };
  net::Config bad_roi;
  bad_roi.mask = net::kConfigRoi;
  bad_roi.roi_y = 240;
  bad_roi.roi_width = 512;
  bad_roi.roi_height = 64;  // rows 240..303 of 256
  net::Config bad_exposure;
  bad_exposure.mask = net::kConfigExposure;
  bad_exposure.exposure_ns = 10'000'000'000;  // 10 s
  net::Config empty;
  const std::vector<Case> cases = {
      {R"({"roi": {"x": 0, "y": 240, "width": 512, "height": 64}})", bad_roi},
      {R"({"exposure_us": 10000000})", bad_exposure},
      {R"({})", empty},
  };
  std::uint32_t seq = 100;
  for (const Case& c : cases) {
    const auto r = post(http, "/api/settings", c.body, kToken);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 422) << c.body;
    const nlohmann::json j = nlohmann::json::parse(r->body);
    ASSERT_TRUE(robot.send(++seq, c.config));
    const auto ack = robot.receive<net::ConfigAck>();
    ASSERT_TRUE(ack);
    EXPECT_EQ(j["status"].get<std::string>(),
              std::string(net::to_string(static_cast<net::ConfigStatus>(ack->status))))
        << c.body;
    EXPECT_EQ(j["reason"].get<std::string>(), std::string(net::get_text(ack->reason))) << c.body;
  }
  // Values a CONFIG cannot even carry: the CONFIG status of the field.
  const std::vector<std::pair<std::string, std::string>> names = {
      {R"({"joint": "zigzag"})", "bad_joint"},
      {R"({"stripe_method": "magic"})", "bad_stripe_method"},
      {R"({"roi": {"x": -1, "y": 0, "width": 512, "height": 64}})", "bad_roi"},
      {R"({"exposure_us": "long"})", "bad_exposure"},
      {R"({"gain": 2})", "unsupported"}};
  for (const auto& [body, status] : names) {
    const auto r = post(http, "/api/settings", body, kToken);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 422) << body;
    EXPECT_EQ(nlohmann::json::parse(r->body)["status"], status) << body;
  }
  const auto not_json = post(http, "/api/settings", "{roi", kToken);
  ASSERT_TRUE(not_json);
  EXPECT_EQ(not_json->status, 400);
  // Nothing changed: the next RESULT has the configured ROI and joint.
  ASSERT_TRUE(robot.trigger(++seq, 0));
  const auto res = robot.receive<net::Result>();
  ASSERT_TRUE(res);
  EXPECT_EQ(res->roi_y, kRoiY);
  EXPECT_EQ(res->roi_height, kRoiHeight);
  EXPECT_EQ(res->joint, static_cast<std::uint8_t>(JointType::kButt));
}

TEST(LiveViewSettings, ReadOnlyWithoutATokenFile) {
  InProcess p("http: {address: \"127.0.0.1:0\"}\n");
  httplib::Client http("127.0.0.1", p.live.port());
  const auto r = post(http, "/api/settings", R"({"joint": "lap"})", kToken);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  EXPECT_EQ(nlohmann::json::parse(r->body)["status"], "read_only");
  const auto st = http.Get("/api/status");
  ASSERT_TRUE(st);
  EXPECT_EQ(nlohmann::json::parse(st->body)["configuration"]["settings"], "read-only");
}

// The recorder's dump over HTTP (with the token) and on SIGUSR1.
TEST(LiveViewRecorder, DumpOnPostWithTheTokenAndOnSigusr1) {
  const std::string dir = ::testing::TempDir() + "/live_view_recorder";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string tf = token_file("token", std::string(kToken) + "\n");
  const std::string file = dir + "/seamtrackd.yaml";
  std::ofstream(file) << live_yaml("http: {address: \"127.0.0.1:0\", token_file: " + tf +
                                   "}\nrecorder: {frames: 16, folder: " + dir + "/dumps}\n");
  DaemonProcess d(file);
  const std::string listen = d.line_with("listening on ");
  ASSERT_FALSE(listen.empty()) << "seamtrackd did not start";
  const auto at = listen.find("listening on ") + 13;
  const auto udp = net::parse_socket_address(listen.substr(at, listen.find(' ', at) - at));
  ASSERT_TRUE(udp);
  const std::string live = d.line_with("live view on http://127.0.0.1:");
  const int port = std::atoi(live.c_str() + live.rfind(':') + 1);
  Client robot(kLoopback, udp->ip, udp->port);
  for (int k = 0; k < 20; ++k) {
    ASSERT_TRUE(robot.trigger(static_cast<std::uint32_t>(k + 1), k));
    ASSERT_TRUE(robot.receive<net::Result>());
  }
  httplib::Client http("127.0.0.1", port);
  http.set_read_timeout(60);
  const auto refused = post(http, "/api/recorder/dump", "", "");
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 401);
  const auto ok = post(http, "/api/recorder/dump", "", kToken);
  ASSERT_TRUE(ok);
  ASSERT_EQ(ok->status, 200) << ok->body;
  const nlohmann::json j = nlohmann::json::parse(ok->body);
  EXPECT_EQ(j["frames"].get<int>(), 16);
  EXPECT_TRUE(std::filesystem::exists(j["folder"].get<std::string>() + "/results.jsonl"));

  kill(d.pid(), SIGUSR1);
  // The daemon logs the dump; then /api/status counts two.
  int dumps = 0;
  for (int i = 0; i < 500 && dumps < 2; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const auto st = http.Get("/api/status");
    if (st) dumps = nlohmann::json::parse(st->body)["recorder"]["dumps"].get<int>();
  }
  EXPECT_EQ(dumps, 2) << "SIGUSR1 made no dump";
  int folders = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/dumps"))
    folders += e.is_directory() && e.path().filename().string().rfind("dump-", 0) == 0 &&
               e.path().extension() != ".partial";
  EXPECT_EQ(folders, 2);
}

}  // namespace
}  // namespace seamtrack::firmware::test
