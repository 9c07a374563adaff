// The systemd service protocol (sd_notify): READY=1 once the daemon serves (Daemon::start),
// WATCHDOG=1 from the compositor loop, STATUS= lines, RELOADING=1 and STOPPING=1.
// Without $NOTIFY_SOCKET (not started by systemd) every call does nothing.
// Thread-safe; watchdog() is cheap enough to call once per frame.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

namespace omnilux {

class ServiceNotifier {
 public:
  // Reads $NOTIFY_SOCKET and $WATCHDOG_USEC of this process.
  ServiceNotifier();

  bool enabled() const { return enabled_; }
  // Zero when systemd does not watch this process.
  std::chrono::microseconds watchdog_interval() const { return watchdog_interval_; }

  // Sends READY=1 (with `status`) the first time; later calls do nothing.
  void ready(const std::string& status);
  void status(const std::string& text);
  void reloading();
  // READY=1 after a reload.
  void reloaded(const std::string& status);
  void stopping();
  // WATCHDOG=1 when half the interval has passed since the last one.
  void watchdog();

 private:
  void send(const std::string& message);

  bool enabled_ = false;
  std::chrono::microseconds watchdog_interval_{0};
  std::atomic<bool> ready_sent_{false};
  std::atomic<std::int64_t> last_watchdog_ns_{0};
};

}  // namespace omnilux
