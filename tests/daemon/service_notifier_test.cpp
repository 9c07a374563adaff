#include "runtime/service_notifier.h"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace omnilux {
namespace {

// A datagram socket standing in for systemd's notification socket.
class NotifySocket {
 public:
  NotifySocket() {
    path_ = std::filesystem::path(::testing::TempDir()) / ("omnilux-notify-" + std::to_string(::getpid()));
    std::filesystem::remove(path_);
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::snprintf(addr.sun_path, sizeof(addr.sun_path), "%s", path_.c_str());
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
    timeval tv{0, 200'000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
  }
  ~NotifySocket() {
    ::close(fd_);
    std::filesystem::remove(path_);
  }
  std::string path() const { return path_.string(); }
  // Every datagram until none comes for 200 ms.
  std::vector<std::string> drain() {
    std::vector<std::string> out;
    char buf[4096];
    for (;;) {
      const ssize_t n = ::recv(fd_, buf, sizeof(buf), 0);
      if (n <= 0) break;
      out.emplace_back(buf, static_cast<std::size_t>(n));
    }
    return out;
  }

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

TEST(ServiceNotifier, SilentWithoutSystemd) {
  ::unsetenv("NOTIFY_SOCKET");
  ::unsetenv("WATCHDOG_USEC");
  ServiceNotifier n;
  EXPECT_FALSE(n.enabled());
  EXPECT_EQ(n.watchdog_interval().count(), 0);
  n.ready("x");  // nothing to send to: must not fail
  n.watchdog();
}

TEST(ServiceNotifier, ReadyOnceStatusAndRateLimitedWatchdog) {
  NotifySocket socket;
  ::setenv("NOTIFY_SOCKET", socket.path().c_str(), 1);
  ::setenv("WATCHDOG_USEC", "400000", 1);
  ::unsetenv("WATCHDOG_PID");
  ServiceNotifier n;
  ::unsetenv("WATCHDOG_USEC");  // read once; sd_notify reads NOTIFY_SOCKET at every call
  ASSERT_TRUE(n.enabled());
  EXPECT_EQ(n.watchdog_interval(), std::chrono::microseconds(400000));

  n.ready("live");
  n.ready("again");  // only the first counts
  n.status("rebuilding 40%");
  for (int i = 0; i < 50; ++i) n.watchdog();  // one per half interval (200 ms)
  const auto first = socket.drain();
  ASSERT_EQ(first.size(), 3U);
  EXPECT_EQ(first[0], "READY=1\nSTATUS=live");
  EXPECT_EQ(first[1], "STATUS=rebuilding 40%");
  EXPECT_EQ(first[2], "WATCHDOG=1");

  std::this_thread::sleep_for(std::chrono::milliseconds(220));
  n.watchdog();
  n.stopping();
  const auto second = socket.drain();
  ASSERT_EQ(second.size(), 2U);
  EXPECT_EQ(second[0], "WATCHDOG=1");
  EXPECT_EQ(second[1], "STOPPING=1\nSTATUS=stopping");
  ::unsetenv("NOTIFY_SOCKET");
}

}  // namespace
}  // namespace omnilux
