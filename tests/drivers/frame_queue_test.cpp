#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "drivers/frame_queue.h"

namespace omnilux {
namespace {

using namespace std::chrono_literals;

// Waits that must run out (nothing is pushed during them).
constexpr auto kShortTimeout = 10ms;

Frame frame(std::uint64_t sequence) {
  Frame f;
  f.sequence = sequence;
  return f;
}

TEST(FrameQueue, DropsOldestWhenFull) {
  FrameQueue q(3);
  for (std::uint64_t i = 0; i < 5; ++i) EXPECT_TRUE(q.push(frame(i)));
  EXPECT_EQ(q.size(), 3u);
  EXPECT_EQ(q.dropped(), 2u);
  for (std::uint64_t expected : {2u, 3u, 4u}) {
    auto e = q.pop(kShortTimeout);
    ASSERT_TRUE(e && e->ok());
    EXPECT_EQ((*e)->sequence, expected);
  }
  EXPECT_FALSE(q.pop(kShortTimeout).has_value());
}

TEST(FrameQueue, CloseDrainsThenReturnsTheTerminalError) {
  FrameQueue q(3);
  q.push(frame(7));
  q.close(fail(ErrorCode::kDisconnected, "gone"));
  EXPECT_FALSE(q.push(frame(8)));
  auto first = q.pop(kShortTimeout);
  ASSERT_TRUE(first && first->ok());
  for (int i = 0; i < 2; ++i) {
    auto e = q.pop(kShortTimeout);
    ASSERT_TRUE(e.has_value());
    ASSERT_FALSE(e->ok());
    EXPECT_EQ(e->error().code, ErrorCode::kDisconnected);
  }
  q.reset();
  EXPECT_TRUE(q.push(frame(9)));
}

TEST(FrameQueue, ShrinkingCountsTheDroppedEntries) {
  FrameQueue q(4);
  for (std::uint64_t i = 0; i < 4; ++i) q.push(frame(i));
  q.set_capacity(0);  // clamped to 1
  EXPECT_EQ(q.capacity(), 1u);
  EXPECT_EQ(q.dropped(), 3u);
}

TEST(FrameQueue, BackpressureBlocksTheProducerUntilStop) {
  FrameQueue q(1);
  q.set_backpressure(true);
  q.push(frame(0));
  std::stop_source stop;
  std::jthread producer([&] { q.push(frame(1), stop.get_token()); });
  std::this_thread::sleep_for(kShortTimeout);
  EXPECT_EQ(q.size(), 1u);  // still waiting for room
  stop.request_stop();
  producer.join();
  EXPECT_EQ(q.dropped(), 0u);
  auto e = q.pop(kShortTimeout);
  ASSERT_TRUE(e && e->ok());
  EXPECT_EQ((*e)->sequence, 0u);
}

}  // namespace
}  // namespace omnilux
