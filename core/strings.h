// Small string helpers: did-you-mean suggestions for unknown keys and values.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace omnilux {

// Edit distance counting insertions, deletions, substitutions and swaps of neighbours
// (optimal string alignment), ASCII case-insensitive.
std::size_t edit_distance(std::string_view a, std::string_view b);

// The candidate closest to `word`, if it is close enough to be a plausible typo
// (distance at most a third of the word's length, and at least 1).
std::optional<std::string> closest_match(std::string_view word, std::span<const std::string> candidates);

// ", did you mean 'x'?" or the empty string.
std::string did_you_mean(std::string_view word, std::span<const std::string> candidates);

// Joins with a separator: join({"a","b"}, ", ") == "a, b".
std::string join(std::span<const std::string> parts, std::string_view separator);

}  // namespace omnilux
