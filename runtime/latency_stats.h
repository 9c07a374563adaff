// Frame latency and rate of the live path: percentiles over a window of recent frames
// (for /status) and a cumulative histogram since start (for /metrics). Thread-safe: the
// compositor thread adds, any thread reads.
#pragma once

#include <array>
#include <cstdint>
#include <mutex>
#include <vector>

namespace omnilux {

struct LatencySummary {
  std::uint64_t count = 0;  // samples since start
  // Over the window of recent samples; 0 when there are none.
  double p50_s = 0;
  double p99_s = 0;
  double max_s = 0;
  // Frames per second over the window's timestamps; 0 with fewer than two.
  double fps = 0;
};

// Upper bounds of the histogram buckets, seconds (Prometheus "le"); +Inf is implied.
inline constexpr std::array<double, 12> kLatencyBucketsS = {0.001, 0.002, 0.005, 0.01, 0.02, 0.033,
                                                           0.05,  0.1,   0.2,   0.5,  1.0,  2.0};

struct LatencyHistogram {
  std::array<std::uint64_t, kLatencyBucketsS.size()> cumulative{};  // samples <= each bound
  std::uint64_t count = 0;
  double sum_s = 0;
};

// Nearest-rank percentile (q in [0, 1]) of `values`, which it reorders; 0 when empty.
double percentile(std::vector<double>& values, double q);

class LatencyStats {
 public:
  // Keeps the most recent `window` samples for the percentiles and the rate (at least 2).
  explicit LatencyStats(std::size_t window = 512);

  // One frame: its latency and when it came out (steady clock, ns).
  void add(double latency_s, std::int64_t out_ns);

  LatencySummary summary() const;
  LatencyHistogram histogram() const;
  void reset();

 private:
  mutable std::mutex mutex_;
  std::size_t window_;
  std::vector<double> latencies_;  // ring buffer of the window
  std::vector<std::int64_t> times_ns_;
  std::size_t next_ = 0;
  LatencyHistogram histogram_;
};

}  // namespace omnilux
