// bench daemon (bench/daemon_bench.cpp): what its rows take from a build's summary.
#pragma once

#include <nlohmann/json.hpp>

namespace omnilux::bench {

// A rebuild row's params from the state's summary: {"stage_ms": {capture, calibration,
// merge, map, photometric_link, relight, render, ...}} as the build timed them, and
// {"render_parts": {"classify": {"rays", "cpu_s"}, ...}} when the render split them.
nlohmann::json build_params(const nlohmann::json& summary);

}  // namespace omnilux::bench
