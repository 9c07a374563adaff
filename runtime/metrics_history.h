// The live path's last minutes, one sample a second (latency p50/p99, composites per
// second, frames dropped per second): what the web console charts, from the daemon
// itself, so that no Prometheus is needed to look back.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>

#include <nlohmann/json.hpp>

namespace omnilux {

struct HistorySample {
  std::int64_t unix_ms = 0;
  double p50_ms = 0;
  double p99_ms = 0;
  double fps = 0;
  double dropped_per_s = 0;  // the drivers' queues' and the compositor's, together
};

// Thread-safe: one thread records, any reads.
class MetricsHistory {
 public:
  // Ten minutes at one sample a second.
  static constexpr std::size_t kDefaultCapacity = 600;

  explicit MetricsHistory(std::size_t capacity = kDefaultCapacity) : capacity_(capacity) {}

  // A sample from the counters now: `dropped_total` is the drops since start, whose rate
  // is taken against the previous sample's (0 for the first, and after the total fell:
  // a restarted camera's counters).
  void record(std::int64_t unix_ms, double p50_ms, double p99_ms, double fps, std::uint64_t dropped_total);

  // {"interval_s": 1, "capacity": N, "samples": [{"unix_ms", "p50_ms", "p99_ms", "fps",
  // "dropped_per_s"}, ...]}, oldest first.
  nlohmann::json json() const;

 private:
  const std::size_t capacity_;
  mutable std::mutex mutex_;
  std::deque<HistorySample> samples_;
  std::optional<std::pair<std::int64_t, std::uint64_t>> last_drops_;  // unix_ms, total
};

}  // namespace omnilux
