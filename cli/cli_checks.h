// CLI11 validators over core/checks.h, so that an option's range reads like a config
// key's: "--frames: must be in [1, 100000], is 0".
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <CLI/CLI.hpp>

#include "core/checks.h"
#include "core/enum_names.h"

namespace omnilux {

// A number in `range`.
CLI::Validator within(const check::Range& range);
// An integer in [lo, hi].
CLI::Validator within(std::int64_t lo, std::int64_t hi, std::string_view unit = "");

// One of an enumeration's names (core/enum_names.h); value_of() then reads it.
template <class E, std::size_t N>
CLI::Validator one_of(const EnumNames<E, N>& table) {
  std::vector<std::string> names;
  for (const EnumName<E>& e : table) names.emplace_back(e.name);
  return CLI::IsMember(names);
}

// "a, b or c": the names for an option's help.
template <class E, std::size_t N>
std::string names_text(const EnumNames<E, N>& table) {
  std::string text;
  for (std::size_t i = 0; i < N; ++i) text += (i == 0 ? "" : i + 1 == N ? " or " : ", ") + std::string(table[i].name);
  return text;
}

// The integer options most commands share.
inline constexpr std::int64_t kMaxCliCount = 1'000'000;

}  // namespace omnilux
