#include "runtime/latency_stats.h"

#include <random>

#include <gtest/gtest.h>

namespace omnilux {
namespace {

TEST(Percentile, NearestRankOnKnownValues) {
  std::vector<double> v = {5, 1, 4, 2, 3};
  EXPECT_EQ(percentile(v, 0.5), 3);
  EXPECT_EQ(percentile(v, 0.0), 1);  // rank clamps to the first
  EXPECT_EQ(percentile(v, 1.0), 5);
  std::vector<double> hundred;
  for (int i = 1; i <= 100; ++i) hundred.push_back(i);
  std::shuffle(hundred.begin(), hundred.end(), std::mt19937(7));
  EXPECT_EQ(percentile(hundred, 0.99), 99);
  EXPECT_EQ(percentile(hundred, 0.50), 50);
}

TEST(Percentile, EmptyIsZero) {
  std::vector<double> none;
  EXPECT_EQ(percentile(none, 0.5), 0);
}

TEST(LatencyStats, SummaryOverTheWindowAndRateFromTimestamps) {
  LatencyStats stats(4);
  // 30 fps: 33.3 ms apart. Older samples beyond the window of 4 no longer count.
  const std::int64_t period_ns = 1'000'000'000 / 30;
  stats.add(1.0, 0);  // an outlier that leaves the window
  for (int i = 1; i <= 4; ++i) stats.add(0.010 * i, i * period_ns);
  const LatencySummary s = stats.summary();
  EXPECT_EQ(s.count, 5U);
  EXPECT_DOUBLE_EQ(s.max_s, 0.040);
  EXPECT_DOUBLE_EQ(s.p50_s, 0.020);
  EXPECT_DOUBLE_EQ(s.p99_s, 0.040);
  // Three intervals of 1/30 s between the four frames of the window.
  constexpr double kFpsTol = 1e-6;  // integer nanoseconds of 1/30 s
  EXPECT_NEAR(s.fps, 30.0, kFpsTol);
}

TEST(LatencyStats, NoRateFromOneSampleOrEqualTimes) {
  LatencyStats stats;
  EXPECT_EQ(stats.summary().fps, 0);
  stats.add(0.01, 100);
  EXPECT_EQ(stats.summary().fps, 0);
  stats.add(0.01, 100);  // zero span: the guard keeps it finite
  EXPECT_EQ(stats.summary().fps, 0);
}

TEST(LatencyStats, HistogramIsCumulativeSinceStart) {
  LatencyStats stats(2);
  stats.add(0.0005, 1);
  stats.add(0.015, 2);
  stats.add(5.0, 3);  // beyond every bound: only in +Inf (the count)
  const LatencyHistogram h = stats.histogram();
  EXPECT_EQ(h.count, 3U);
  EXPECT_NEAR(h.sum_s, 5.0155, 1e-12);
  EXPECT_EQ(h.cumulative.front(), 1U);  // le 0.001
  EXPECT_EQ(h.cumulative[4], 2U);       // le 0.02
  EXPECT_EQ(h.cumulative.back(), 2U);   // le 2.0
  stats.reset();
  EXPECT_EQ(stats.histogram().count, 0U);
  EXPECT_EQ(stats.summary().count, 0U);
}

}  // namespace
}  // namespace omnilux
