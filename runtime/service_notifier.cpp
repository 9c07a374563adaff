#include "runtime/service_notifier.h"

#include <cstdlib>

#include <systemd/sd-daemon.h>

#include "core/log.h"

namespace omnilux {

namespace {
std::int64_t steady_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

ServiceNotifier::ServiceNotifier() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  enabled_ = socket != nullptr && socket[0] != '\0';
  std::uint64_t usec = 0;
  // > 0 when $WATCHDOG_USEC is set (and $WATCHDOG_PID, if set, is this process).
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_interval_ = std::chrono::microseconds(usec);
}

void ServiceNotifier::send(const std::string& message) {
  if (!enabled_) return;
  const int rc = sd_notify(0, message.c_str());
  if (rc < 0) module_logger("daemon")->warn("sd_notify failed ({}): {}", rc, message);
}

void ServiceNotifier::ready(const std::string& status) {
  if (ready_sent_.exchange(true)) return;
  send("READY=1\nSTATUS=" + status);
}

void ServiceNotifier::status(const std::string& text) { send("STATUS=" + text); }

void ServiceNotifier::reloading() { send("RELOADING=1\nSTATUS=reloading the configuration"); }

void ServiceNotifier::reloaded(const std::string& status) { send("READY=1\nSTATUS=" + status); }

void ServiceNotifier::stopping() { send("STOPPING=1\nSTATUS=stopping"); }

void ServiceNotifier::watchdog() {
  if (!enabled_ || watchdog_interval_.count() == 0) return;
  const std::int64_t now = steady_now_ns();
  const std::int64_t half_ns = watchdog_interval_.count() * 1000 / 2;
  std::int64_t last = last_watchdog_ns_.load();
  if (now - last < half_ns) return;
  // One thread wins the slot; the others skip.
  if (last_watchdog_ns_.compare_exchange_strong(last, now)) send("WATCHDOG=1");
}

}  // namespace omnilux
