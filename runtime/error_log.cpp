#include "runtime/error_log.h"

#include "core/log.h"

namespace omnilux {

std::int64_t unix_now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

void ErrorLog::report(const std::string& component, const std::string& message, bool warning) {
  static const auto log = module_logger("daemon");
  if (warning) {
    log->warn("{}: {}", component, message);
  } else {
    log->error("{}: {}", component, message);
  }
  std::lock_guard lock(mutex_);
  entries_.push_back({unix_now_ms(), component, message});
  while (entries_.size() > capacity_) entries_.pop_front();
  ++total_;
}

std::vector<ErrorEntry> ErrorLog::recent() const {
  std::lock_guard lock(mutex_);
  return {entries_.begin(), entries_.end()};
}

std::uint64_t ErrorLog::total() const {
  std::lock_guard lock(mutex_);
  return total_;
}

}  // namespace omnilux
