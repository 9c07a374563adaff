// CLI11 validators over core/checks.h, so that an option's range reads like a config
// key's: "--frames: must be in [1, 100000], is 0".
#pragma once

#include <cstdint>
#include <string_view>

#include <CLI/CLI.hpp>

#include "core/checks.h"

namespace omnilux {

// A number in `range`.
CLI::Validator within(const check::Range& range);
// An integer in [lo, hi].
CLI::Validator within(std::int64_t lo, std::int64_t hi, std::string_view unit = "");

// The integer options most commands share.
inline constexpr std::int64_t kMaxCliCount = 1'000'000;

}  // namespace omnilux
