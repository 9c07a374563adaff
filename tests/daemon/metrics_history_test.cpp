#include "runtime/metrics_history.h"

#include <gtest/gtest.h>

namespace omnilux {
namespace {

TEST(MetricsHistory, KeepsTheNewestSamplesOldestFirst) {
  constexpr std::size_t kCapacity = 3;
  MetricsHistory history(kCapacity);
  for (int k = 0; k < 5; ++k) history.record(1000 * k, k, 2 * k, 30, 0);
  const nlohmann::json j = history.json();
  EXPECT_EQ(j["interval_s"], 1);
  ASSERT_EQ(j["samples"].size(), kCapacity);
  EXPECT_EQ(j["samples"][0]["unix_ms"], 2000);
  EXPECT_EQ(j["samples"][2]["unix_ms"], 4000);
  EXPECT_EQ(j["samples"][2]["p99_ms"], 8.0);
}

TEST(MetricsHistory, DropsAreARateAgainstThePreviousSample) {
  MetricsHistory history;
  history.record(0, 1, 2, 30, 100);     // the first: no rate yet
  history.record(2000, 1, 2, 30, 110);  // 10 drops in 2 s
  history.record(3000, 1, 2, 30, 4);    // the total fell (a camera restarted): no rate
  history.record(4000, 1, 2, 30, 7);
  const nlohmann::json s = history.json()["samples"];
  ASSERT_EQ(s.size(), 4u);
  EXPECT_EQ(s[0]["dropped_per_s"], 0.0);
  EXPECT_DOUBLE_EQ(s[1]["dropped_per_s"].get<double>(), 5.0);
  EXPECT_EQ(s[2]["dropped_per_s"], 0.0);
  EXPECT_DOUBLE_EQ(s[3]["dropped_per_s"].get<double>(), 3.0);
}

}  // namespace
}  // namespace omnilux
