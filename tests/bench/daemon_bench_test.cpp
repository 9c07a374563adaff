// bench daemon's rows from a build's summary.
#include "bench/daemon_bench.h"

#include <gtest/gtest.h>

namespace omnilux::bench {
namespace {

TEST(DaemonBench, ARebuildRowCarriesTheStagesAndTheRendersParts) {
  const nlohmann::json summary = {
      {"stage_ms", {{"capture", 900.0}, {"calibration", 0.1}, {"merge", 300.0}, {"map", 2000.0},
                    {"photometric_link", 20.0}, {"render", 25000.0}}},
      {"layers", {{"relit", false}, {"parts", {{"table", {{"rays", 10}, {"samples", 5}, {"cpu_s", 1.5}}}}}}}};
  const nlohmann::json params = build_params(summary);
  EXPECT_EQ(params["stage_ms"], summary["stage_ms"]);
  EXPECT_EQ(params["render_parts"]["table"]["cpu_s"], 1.5);
}

TEST(DaemonBench, ASummaryWithoutThemGivesEmptyStagesAndNoParts) {
  for (const nlohmann::json& summary : {nlohmann::json(), nlohmann::json::object(),
                                        nlohmann::json{{"stage_ms", 3}, {"layers", {{"relit", true}}}}}) {
    const nlohmann::json params = build_params(summary);
    EXPECT_EQ(params["stage_ms"], nlohmann::json::object()) << summary.dump();
    EXPECT_FALSE(params.contains("render_parts")) << summary.dump();
  }
}

}  // namespace
}  // namespace omnilux::bench
