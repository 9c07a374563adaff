#include "runtime/latency_stats.h"

#include <algorithm>
#include <cmath>

namespace omnilux {

double percentile(std::vector<double>& values, double q) {
  if (values.empty()) return 0;
  q = std::clamp(q, 0.0, 1.0);
  // Nearest rank: the smallest value with at least q of the samples at or below it.
  const auto n = values.size();
  auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(n)));
  rank = std::clamp<std::size_t>(rank, 1, n);
  auto nth = values.begin() + static_cast<std::ptrdiff_t>(rank - 1);
  std::nth_element(values.begin(), nth, values.end());
  return *nth;
}

LatencyStats::LatencyStats(std::size_t window) : window_(std::max<std::size_t>(window, 2)) {
  latencies_.reserve(window_);
  times_ns_.reserve(window_);
}

void LatencyStats::add(double latency_s, std::int64_t out_ns) {
  std::lock_guard lock(mutex_);
  if (latencies_.size() < window_) {
    latencies_.push_back(latency_s);
    times_ns_.push_back(out_ns);
  } else {
    latencies_[next_] = latency_s;
    times_ns_[next_] = out_ns;
  }
  next_ = (next_ + 1) % window_;
  for (std::size_t i = 0; i < kLatencyBucketsS.size(); ++i) {
    if (latency_s <= kLatencyBucketsS[i]) ++histogram_.cumulative[i];
  }
  ++histogram_.count;
  histogram_.sum_s += latency_s;
}

LatencySummary LatencyStats::summary() const {
  std::vector<double> values;
  std::int64_t first_ns = 0;
  std::int64_t last_ns = 0;
  LatencySummary out;
  {
    std::lock_guard lock(mutex_);
    out.count = histogram_.count;
    values = latencies_;
    if (!times_ns_.empty()) {
      const auto [lo, hi] = std::minmax_element(times_ns_.begin(), times_ns_.end());
      first_ns = *lo;
      last_ns = *hi;
    }
  }
  if (values.empty()) return out;
  out.max_s = *std::max_element(values.begin(), values.end());
  const std::size_t n = values.size();
  out.p50_s = percentile(values, 0.50);
  out.p99_s = percentile(values, 0.99);
  // n frames span n - 1 intervals; the span vanishes for one sample or equal times.
  const double span_s = static_cast<double>(last_ns - first_ns) * 1e-9;
  if (n >= 2 && span_s > 0) out.fps = static_cast<double>(n - 1) / span_s;
  return out;
}

LatencyHistogram LatencyStats::histogram() const {
  std::lock_guard lock(mutex_);
  return histogram_;
}

void LatencyStats::reset() {
  std::lock_guard lock(mutex_);
  latencies_.clear();
  times_ns_.clear();
  next_ = 0;
  histogram_ = {};
}

}  // namespace omnilux
