#include "runtime/metrics_history.h"

namespace omnilux {

void MetricsHistory::record(std::int64_t unix_ms, double p50_ms, double p99_ms, double fps,
                            std::uint64_t dropped_total) {
  std::lock_guard lock(mutex_);
  double dropped_per_s = 0;
  if (last_drops_ && unix_ms > last_drops_->first && dropped_total >= last_drops_->second) {
    dropped_per_s = 1e3 * static_cast<double>(dropped_total - last_drops_->second) /
                    static_cast<double>(unix_ms - last_drops_->first);
  }
  last_drops_ = {unix_ms, dropped_total};
  samples_.push_back({unix_ms, p50_ms, p99_ms, fps, dropped_per_s});
  while (samples_.size() > capacity_) samples_.pop_front();
}

nlohmann::json MetricsHistory::json() const {
  std::lock_guard lock(mutex_);
  nlohmann::json samples = nlohmann::json::array();
  for (const HistorySample& s : samples_) {
    samples.push_back({{"unix_ms", s.unix_ms},
                       {"p50_ms", s.p50_ms},
                       {"p99_ms", s.p99_ms},
                       {"fps", s.fps},
                       {"dropped_per_s", s.dropped_per_s}});
  }
  return {{"interval_s", 1}, {"capacity", capacity_}, {"samples", std::move(samples)}};
}

}  // namespace omnilux
