// The recorder's slot hand-off under contention (label liveview), built
// twice: as is, and with recorder.cpp compiled under ThreadSanitizer
// (recorder_tsan_tests): one thread records as fast as it can while another
// dumps again and again. Every dump must hold a full ring of frames, oldest
// first, each image exactly the one recorded for its frame (no torn copy),
// and TSan must see no data race.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <thread>

#include "seamtrack/firmware/recorder.hpp"

#if defined(__SANITIZE_THREAD__)
// OpenCV's image codecs load GDAL, whose own two mutexes TSan sees taken in
// both orders inside GDAL (uninstrumented, not the recorder's).
extern "C" const char* __tsan_default_suppressions();
extern "C" const char* __tsan_default_suppressions() {
  return "deadlock:libgdal.so\n";
}
#endif

namespace seamtrack::firmware {
namespace {

namespace fs = std::filesystem;

constexpr int kCapacity = 16;
constexpr int kDumps = 4;
constexpr Nanos kDumpTimeoutNs = 120 * kNanosPerSecond;  // slow under TSan

// Frame f's image: every pixel f mod 251 (a prime: neighbours differ).
std::uint8_t value_of(std::uint64_t f) {
  return static_cast<std::uint8_t>(f % 251);
}

TEST(RecorderRace, DumpsWhileRecordingHoldConsecutiveUntornFrames) {
  const fs::path dir =
      fs::temp_directory_path() / ("seamtrack_recorder_race_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const ImageSize full{128, 64};
  Recorder rec(RecorderConfig{kCapacity, dir}, full, CV_8UC1);
  std::atomic<bool> done{false};
  std::thread writer([&] {
    cv::Mat img(32, 128, CV_8UC1);
    RecordedFrame m;
    m.roi = Roi{0, 16, 128, 32};
    m.has_image = true;
    for (std::uint64_t f = 1; !done.load(std::memory_order_relaxed); ++f) {
      img.setTo(value_of(f));
      m.result.frame = f;
      m.result.gap_mm = static_cast<double>(f);
      rec.record(img, m);
    }
  });
  // The dumps start once the ring is full: a writer thread that a loaded
  // machine starts late must not make a dump see fewer frames than the ring.
  while (rec.recorded() < static_cast<std::uint64_t>(kCapacity)) std::this_thread::yield();
  std::vector<DumpOutcome> outs;
  for (int k = 0; k < kDumps; ++k) outs.push_back(rec.dump(kDumpTimeoutNs));
  done = true;
  writer.join();
  for (const DumpOutcome& o : outs) {
    ASSERT_TRUE(o.ok) << o.error;
    std::ifstream in(o.folder / "results.jsonl");
    std::string line;
    std::uint64_t prev = 0;
    int n = 0;
    while (std::getline(in, line)) {
      const nlohmann::json j = nlohmann::json::parse(line);
      const auto f = j["frame"].get<std::uint64_t>();
      // Oldest first; frames a dump before this one made record() skip are
      // missing, so the frames increase but need not be consecutive.
      if (n > 0) {
        EXPECT_GT(f, prev) << o.folder;
      }
      EXPECT_EQ(j["gap_mm"].get<double>(), static_cast<double>(f));
      const cv::Mat png =
          cv::imread((o.folder / j["image"].get<std::string>()).string(), cv::IMREAD_UNCHANGED);
      ASSERT_FALSE(png.empty());
      const cv::Mat roi = png(cv::Rect(0, 16, 128, 32));
      double lo = 0, hi = 0;
      cv::minMaxLoc(roi, &lo, &hi);
      EXPECT_EQ(lo, value_of(f)) << "frame " << f << " torn";
      EXPECT_EQ(hi, value_of(f)) << "frame " << f << " torn";
      prev = f;
      ++n;
    }
    EXPECT_EQ(n, kCapacity) << o.folder;
  }
  EXPECT_GT(rec.recorded(), static_cast<std::uint64_t>(kCapacity));
  EXPECT_GT(rec.skipped(), 0u) << "no record() met a held slot: the dumps did not overlap it";
  fs::remove_all(dir);
}

}  // namespace
}  // namespace seamtrack::firmware
