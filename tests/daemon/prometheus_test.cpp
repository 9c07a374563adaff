#include "runtime/prometheus.h"

#include <array>

#include <gtest/gtest.h>

namespace omnilux {
namespace {

TEST(Prometheus, FamiliesWithHelpTypeAndLabelledSamples) {
  PrometheusWriter w;
  w.family("camera_frames_total", "counter", "Frames delivered.");
  w.sample(12, {{"camera", "viewport"}});
  w.sample(3, {{"camera", "fish\"eye\\1\n"}});
  w.gauge("map_age_seconds", "Age of the map.", 2.5);
  EXPECT_EQ(w.text(),
            "# HELP omnilux_camera_frames_total Frames delivered.\n"
            "# TYPE omnilux_camera_frames_total counter\n"
            "omnilux_camera_frames_total{camera=\"viewport\"} 12\n"
            "omnilux_camera_frames_total{camera=\"fish\\\"eye\\\\1\\n\"} 3\n"
            "# HELP omnilux_map_age_seconds Age of the map.\n"
            "# TYPE omnilux_map_age_seconds gauge\n"
            "omnilux_map_age_seconds 2.5\n");
}

TEST(Prometheus, HistogramEndsWithInfSumAndCount) {
  PrometheusWriter w;
  const std::array<double, 2> bounds = {0.01, 0.1};
  const std::array<std::uint64_t, 2> cumulative = {1, 3};
  w.histogram("latency_seconds", "Latency.", bounds, cumulative, 4, 1.25);
  EXPECT_EQ(w.text(),
            "# HELP omnilux_latency_seconds Latency.\n"
            "# TYPE omnilux_latency_seconds histogram\n"
            "omnilux_latency_seconds_bucket{le=\"0.01\"} 1\n"
            "omnilux_latency_seconds_bucket{le=\"0.1\"} 3\n"
            "omnilux_latency_seconds_bucket{le=\"+Inf\"} 4\n"
            "omnilux_latency_seconds_sum 1.25\n"
            "omnilux_latency_seconds_count 4\n");
}

}  // namespace
}  // namespace omnilux
