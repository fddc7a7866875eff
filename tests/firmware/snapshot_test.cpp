// TripleBuffer and LatencyHistogram (firmware/include/seamtrack/firmware/snapshot.hpp).
// Also built with -fsanitize=thread (snapshot_tsan_tests): the concurrency
// test then proves the hand-off free of data races, not only of torn reads.
#include "seamtrack/firmware/snapshot.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

namespace seamtrack::firmware {
namespace {

// A snapshot whose every word carries its sequence: a torn read shows as
// two different words.
struct Pattern {
  std::uint64_t sequence = 0;
  std::vector<std::uint64_t> words;
};

TEST(TripleBuffer, ReaderSeesNothingUntilPublished) {
  TripleBuffer<Pattern> tb(Pattern{0, std::vector<std::uint64_t>(4, 0)});
  EXPECT_FALSE(tb.update());
  EXPECT_EQ(tb.front().sequence, 0u);
  tb.back().sequence = 7;
  tb.publish();
  ASSERT_TRUE(tb.update());
  EXPECT_EQ(tb.front().sequence, 7u);
  EXPECT_FALSE(tb.update());  // nothing newer
  EXPECT_EQ(tb.front().sequence, 7u);
}

TEST(TripleBuffer, ReaderGetsTheNewestOfSeveral) {
  TripleBuffer<Pattern> tb(Pattern{});
  for (std::uint64_t s = 1; s <= 5; ++s) {
    tb.back().sequence = s;
    tb.publish();
  }
  ASSERT_TRUE(tb.update());
  EXPECT_EQ(tb.front().sequence, 5u);
  EXPECT_EQ(tb.published(), 5u);
}

TEST(TripleBuffer, WriterNeverOverwritesTheReadersSlot) {
  TripleBuffer<Pattern> tb(Pattern{});
  tb.back().sequence = 1;
  tb.publish();
  ASSERT_TRUE(tb.update());
  const Pattern* held = &tb.front();
  for (std::uint64_t s = 2; s < 50; ++s) {
    EXPECT_NE(&tb.back(), held) << "at " << s;
    tb.back().sequence = s;
    tb.publish();
  }
  EXPECT_EQ(held->sequence, 1u);
}

// One writer publishing as fast as it can, one reader checking every
// snapshot it gets: all words equal the sequence (not torn) and sequences
// only grow.
TEST(TripleBuffer, NoTornSnapshotUnderConcurrency) {
  constexpr std::size_t kWords = 4096;          // 32 KiB: a copy takes long enough to overlap
  constexpr std::uint64_t kSnapshots = 20'000;  // writer's publications
  TripleBuffer<Pattern> tb(Pattern{0, std::vector<std::uint64_t>(kWords, 0)});
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t s = 1; s <= kSnapshots; ++s) {
      Pattern& p = tb.back();
      p.sequence = s;
      for (std::uint64_t& w : p.words) w = s;
      tb.publish();
    }
    done.store(true, std::memory_order_release);
  });
  std::uint64_t last = 0, reads = 0, torn = 0, backwards = 0;
  for (;;) {
    const bool finished = done.load(std::memory_order_acquire);
    if (tb.update()) {
      const Pattern& p = tb.front();
      for (std::uint64_t w : p.words) torn += (w != p.sequence) ? 1 : 0;
      backwards += (p.sequence <= last) ? 1 : 0;
      last = p.sequence;
      ++reads;
    }
    if (finished && !tb.update()) break;
  }
  writer.join();
  // After the writer finished, the reader's last update has the last one.
  if (tb.front().sequence != last) last = tb.front().sequence;
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(backwards, 0u);
  EXPECT_EQ(last, kSnapshots);
  EXPECT_GT(reads, 0u);
}

TEST(LatencyHistogram, CumulativeBucketsAndSum) {
  LatencyHistogram h;
  h.record(5'000);        // <= 10 us
  h.record(10'000);       // <= 10 us (bounds are inclusive)
  h.record(150'000);      // <= 200 us
  h.record(500'000'000);  // beyond the last bound: +Inf only
  EXPECT_EQ(h.count(), 4u);
  EXPECT_EQ(h.sum_ns(), 5'000u + 10'000u + 150'000u + 500'000'000u);
  EXPECT_EQ(h.cumulative(0), 2u);
  EXPECT_EQ(h.cumulative(3), 2u);  // <= 100 us
  EXPECT_EQ(h.cumulative(4), 3u);  // <= 200 us
  EXPECT_EQ(h.cumulative(LatencyHistogram::kBoundsNs.size() - 1), 3u);
  EXPECT_EQ(h.cumulative(LatencyHistogram::kBoundsNs.size()), 4u);
}

}  // namespace
}  // namespace seamtrack::firmware
