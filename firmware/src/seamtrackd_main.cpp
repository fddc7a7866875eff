// seamtrackd --config FILE: the sensor daemon (docs/conventions.md, "The commands' common
// behaviour"). Validates the config, starts the daemon, waits for SIGTERM or SIGINT, stops cleanly
// (answering what is in flight) and prints the counters.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include "seamtrack/core/config.hpp"
#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/firmware/live_view.hpp"
#include "seamtrack/firmware/recorder.hpp"
#include "startup_check.hpp"

int main(int argc, char** argv) {
  CLI::App app("seamtrackd: the seamtrack sensor daemon");
  std::string config_file;
  bool check_only = false;
  std::string http_address;
  app.add_option("--config,-c", config_file, "daemon configuration (YAML)")->required();
  app.add_option("--http", http_address,
                 "live view at ADDR:PORT (port 0: any free one); overrides http.address");
  app.add_flag("--check", check_only,
               "validate the configuration, open what start-up opens (interface, port, camera, "
               "CPUs), report and exit");
  app.set_version_flag("--version", SEAMTRACK_VERSION);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // A missing --config reported while an unknown word is left over: name the word.
    std::string what = e.what();
    const std::vector<std::string> rest = app.remaining();
    if (dynamic_cast<const CLI::RequiredError*>(&e) != nullptr && !rest.empty())
      what = "'" + rest.front() + "' is not an option of seamtrackd";
    std::fprintf(stderr, "seamtrackd: bad usage: %s (see seamtrackd --help)\n", what.c_str());
    return 2;
  }

  // Block the stop signals in every thread; the main thread waits for them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGUSR1);  // the recorder's dump (firmware/doc/live-view.md)
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  seamtrack::firmware::DaemonConfig cfg;
  bool loaded = false;
  try {
    cfg = seamtrack::firmware::load_daemon_config(config_file);
    loaded = true;
    if (!http_address.empty()) {
      if (!seamtrack::firmware::parse_http_address(http_address, &cfg.http)) {
        throw seamtrack::ConfigError("command line", "--http",
                                     "'" + http_address + "' is not IPv4:PORT (port 0..65535)");
      }
      const std::string why = seamtrack::firmware::check_http_address(cfg.http, cfg.udp);
      if (!why.empty()) throw seamtrack::ConfigError("command line", "--http", why);
    }
    if (check_only) {
      const seamtrack::firmware::StartupCheck chk = seamtrack::firmware::check_startup(cfg);
      for (const std::string& w : chk.warnings)
        std::fprintf(stderr, "seamtrackd: warning: %s\n", w.c_str());
      if (!chk.ok()) {
        // One line: the first failure (start-up stops there too), and how many more.
        const std::size_t more = chk.errors.size() - 1;
        std::fprintf(stderr, "seamtrackd: start-up would fail: %s%s\n", chk.errors.front().c_str(),
                     more == 0 ? "" : (" (and " + std::to_string(more) + " more)").c_str());
        return 2;
      }
      std::string opened;
      for (const std::string& o : chk.opened) opened += (opened.empty() ? "" : ", ") + o;
      std::printf("seamtrackd: %s: OK (%s)\n", config_file.c_str(), opened.c_str());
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
    for (;;) {
      sigwait(&stop_signals, &sig);
      if (sig != SIGUSR1) break;
      if (daemon.recorder() == nullptr) {
        std::fprintf(stderr, "seamtrackd: SIGUSR1: the recorder is off (recorder.frames is 0)\n");
      } else if (!daemon.recorder()->request_dump()) {
        std::fprintf(stderr, "seamtrackd: SIGUSR1: a dump is in progress\n");
      }
    }
    std::printf("seamtrackd: %s, stopping\n", sig == SIGTERM ? "SIGTERM" : "SIGINT");
    if (live) live->stop();
    daemon.stop();
    std::printf("%s", daemon.counters_report().c_str());
    return 0;
  } catch (const seamtrack::ConfigError& e) {
    std::fprintf(stderr, "seamtrackd: bad configuration: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    // Start-up failed on the outside world. What --check finds (a missing
    // interface, an unreadable replay folder, a CPU that does not exist) is
    // the configuration's fault: named by file and key as --check names it,
    // exit 2. Anything else: the daemon's own reason, exit 1.
    if (loaded) {
      const seamtrack::firmware::StartupCheck chk = seamtrack::firmware::check_startup(cfg);
      if (!chk.ok()) {
        std::fprintf(stderr, "seamtrackd: start-up failed: %s\n", chk.errors.front().c_str());
        return 2;
      }
    }
    std::fprintf(stderr, "seamtrackd: %s: start-up failed: %s\n", config_file.c_str(), e.what());
    return 1;
  }
}
