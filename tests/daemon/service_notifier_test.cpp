#include "runtime/service_notifier.h"

#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "tests/daemon/notify_socket.h"

namespace omnilux {
namespace {

using testing::NotifySocket;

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
