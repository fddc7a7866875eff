// Progress of a long subcommand on stderr: "phase: done/total, elapsed".
// On a terminal one line rewritten in place (at most every kTerminalPeriod);
// when stderr is piped, a plain line at the start of each phase and then
// every kPipePeriod, so a log shows the run advancing without flooding it.
// A run that finishes a phase within kQuietStart prints nothing for it
// (progress is for what takes more than a couple of seconds). `quiet`
// turns it off. Single-threaded: one Progress per command, called from the
// thread that does the work.
#pragma once

#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

namespace seamtrack::cli {

class Progress {
 public:
  static constexpr std::chrono::milliseconds kTerminalPeriod{200};
  static constexpr std::chrono::milliseconds kPipePeriod{2000};
  static constexpr std::chrono::milliseconds kQuietStart{1000};

  explicit Progress(bool quiet) : quiet_(quiet), tty_(::isatty(STDERR_FILENO) == 1) {}
  ~Progress() { finish(); }
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // Starts a phase of `total` steps (0: unknown).
  void phase(const std::string& name, std::uint64_t total) {
    finish();
    name_ = name;
    total_ = total;
    done_ = 0;
    start_ = Clock::now();
    last_ = start_;
    shown_ = false;
  }
  // Sets the steps done so far; prints when it is time.
  void update(std::uint64_t done) {
    done_ = done;
    if (quiet_ || name_.empty()) return;
    const auto now = Clock::now();
    if (now - start_ < kQuietStart) return;
    if (shown_ && now - last_ < (tty_ ? kTerminalPeriod : kPipePeriod)) return;
    last_ = now;
    shown_ = true;
    print(now, false);
  }
  void step() { update(done_ + 1); }
  // Ends the phase: the final count (if anything was shown) and a new line.
  void finish() {
    if (quiet_ || name_.empty()) return;
    if (shown_) print(Clock::now(), true);
    name_.clear();
  }

 private:
  using Clock = std::chrono::steady_clock;
  void print(Clock::time_point now, bool final_line) {
    const double s = std::chrono::duration<double>(now - start_).count();
    char counts[64];
    if (total_ > 0)
      std::snprintf(counts, sizeof counts, "%llu/%llu", static_cast<unsigned long long>(done_),
                    static_cast<unsigned long long>(total_));
    else
      std::snprintf(counts, sizeof counts, "%llu", static_cast<unsigned long long>(done_));
    if (tty_) {
      std::fprintf(stderr, "\r  %s: %s, %.1f s\033[K%s", name_.c_str(), counts, s,
                   final_line ? "\n" : "");
    } else {
      std::fprintf(stderr, "  %s: %s, %.1f s%s\n", name_.c_str(), counts, s,
                   final_line ? " (done)" : "");
    }
    std::fflush(stderr);
  }
  bool quiet_;
  bool tty_;
  std::string name_;
  std::uint64_t total_ = 0;
  std::uint64_t done_ = 0;
  Clock::time_point start_{};
  Clock::time_point last_{};
  bool shown_ = false;
};

}  // namespace seamtrack::cli
