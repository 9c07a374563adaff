// The recent errors of the running daemon, for /status: what failed, where and when.
// Every report is also logged. Thread-safe.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

namespace omnilux {

struct ErrorEntry {
  std::int64_t unix_ms = 0;  // wall clock, for people reading /status
  std::string component;     // "camera viewport", "rebuild", "output files", "config"
  std::string message;
};

class ErrorLog {
 public:
  explicit ErrorLog(std::size_t capacity = 32) : capacity_(capacity) {}

  // Records and logs at error level (warn when `warning`).
  void report(const std::string& component, const std::string& message, bool warning = false);

  // The most recent entries, oldest first.
  std::vector<ErrorEntry> recent() const;
  // Reports since start, including those the window no longer holds.
  std::uint64_t total() const;

 private:
  mutable std::mutex mutex_;
  std::size_t capacity_;
  std::deque<ErrorEntry> entries_;
  std::uint64_t total_ = 0;
};

// Milliseconds since the Unix epoch, now.
std::int64_t unix_now_ms();

}  // namespace omnilux
