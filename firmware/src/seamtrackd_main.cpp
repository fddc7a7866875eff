// seamtrackd --config FILE: the sensor daemon (DESIGN.md section 7).
// Validates the config, starts the daemon, waits for SIGTERM or SIGINT,
// stops cleanly (answering what is in flight) and prints the counters.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <memory>

#include "seamtrack/core/config.hpp"
#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/firmware/live_view.hpp"

int main(int argc, char** argv) {
  CLI::App app("seamtrackd: the seamtrack sensor daemon");
  std::string config_file;
  bool check_only = false;
  std::string http_address;
  app.add_option("--config,-c", config_file, "daemon configuration (YAML)")->required();
  app.add_option("--http", http_address,
                 "live view at ADDR:PORT (port 0: any free one); overrides http.address");
  app.add_flag("--check", check_only, "validate the configuration and exit");
  app.set_version_flag("--version", SEAMTRACK_VERSION);
  CLI11_PARSE(app, argc, argv);

  // Block the stop signals in every thread; the main thread waits for them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  try {
    seamtrack::firmware::DaemonConfig cfg = seamtrack::firmware::load_daemon_config(config_file);
    if (!http_address.empty()) {
      if (!seamtrack::firmware::parse_http_address(http_address, &cfg.http)) {
        throw seamtrack::ConfigError("command line", "--http",
                                     "'" + http_address + "' is not IPv4:PORT (port 0..65535)");
      }
      const std::string why = seamtrack::firmware::check_http_address(cfg.http, cfg.udp);
      if (!why.empty()) throw seamtrack::ConfigError("command line", "--http", why);
    }
    if (check_only) {
      std::printf("seamtrackd: %s: OK\n", config_file.c_str());
      return 0;
    }
    seamtrack::firmware::Daemon daemon(cfg);
    daemon.start();
    for (const std::string& w : daemon.warnings())
      std::fprintf(stderr, "seamtrackd: warning: %s\n", w.c_str());
    std::printf("seamtrackd: listening on %s (camera %s)\n",
                daemon.local_address().to_string().c_str(),
                std::string(seamtrack::net::to_string(cfg.backend)).c_str());
    std::printf("seamtrackd: %s\n", daemon.memory_report().c_str());
    // The live view's threads are created here, at this thread's normal
    // priority, after the daemon's real-time threads.
    std::unique_ptr<seamtrack::firmware::LiveView> live;
    if (cfg.http.enabled) {
      live = std::make_unique<seamtrack::firmware::LiveView>(daemon, cfg.http);
      live->start();
      std::printf("seamtrackd: live view on http://%s:%d/\n", cfg.http.address.c_str(),
                  live->port());
    }
    std::fflush(stdout);
    int sig = 0;
    sigwait(&stop_signals, &sig);
    std::printf("seamtrackd: %s, stopping\n", sig == SIGTERM ? "SIGTERM" : "SIGINT");
    if (live) live->stop();
    daemon.stop();
    std::printf("%s", daemon.counters_report().c_str());
    return 0;
  } catch (const seamtrack::ConfigError& e) {
    std::fprintf(stderr, "seamtrackd: bad configuration: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "seamtrackd: %s\n", e.what());
    return 1;
  }
}
