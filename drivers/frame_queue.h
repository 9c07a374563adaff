// The bounded queue between a camera's acquisition thread and its consumer. A full queue
// drops its oldest entry and counts the drop, so a slow consumer always gets the newest
// frames; with backpressure on (a replay served as fast as it is asked for), the
// producer waits for room instead. Entries are frames or per-frame errors (an invalid
// frame); close() ends the stream with a terminal error that pop() returns once the
// queue is drained. Thread-safe: one producer and any number of consumers.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <stop_token>

#include "core/result.h"
#include "drivers/frame.h"

namespace omnilux {

class FrameQueue {
 public:
  explicit FrameQueue(std::size_t capacity);

  // Drops the oldest entry when full (or, with backpressure, waits for room until `stop`
  // is requested, then discards `entry`). Returns false when the queue is closed.
  bool push(Result<Frame> entry, const std::stop_token& stop = {});

  // The oldest entry; the terminal error once closed and drained; nullopt on timeout.
  std::optional<Result<Frame>> pop(std::chrono::nanoseconds timeout);

  // Ends the stream: later pushes are refused, pop() returns `terminal` once drained.
  void close(Failure terminal);
  // Empties the queue and reopens it (for the next start()). Counters are kept.
  void reset();

  void set_backpressure(bool on);
  // At least 1; a smaller capacity drops the oldest entries beyond it (counted).
  void set_capacity(std::size_t capacity);
  std::size_t capacity() const;
  std::size_t size() const;
  std::uint64_t dropped() const;

 private:
  mutable std::mutex mutex_;
  std::size_t capacity_;
  std::condition_variable_any changed_;
  std::deque<Result<Frame>> entries_;
  std::optional<Failure> terminal_;
  bool backpressure_ = false;
  std::uint64_t dropped_ = 0;
};

}  // namespace omnilux
