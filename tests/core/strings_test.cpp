#include "core/strings.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace omnilux {
namespace {

TEST(EditDistance, HandDerivedValues) {
  EXPECT_EQ(edit_distance("", ""), 0u);
  EXPECT_EQ(edit_distance("abc", ""), 3u);
  EXPECT_EQ(edit_distance("kitten", "sitting"), 3u);
  EXPECT_EQ(edit_distance("gain", "gian"), 1u);  // one swap
  EXPECT_EQ(edit_distance("ab", "ba"), 1u);
  EXPECT_EQ(edit_distance("ca", "abc"), 3u);  // optimal string alignment, not full Damerau
  EXPECT_EQ(edit_distance("Gain", "gain"), 0u);  // case-insensitive
}

TEST(ClosestMatch, SuggestsOnlyPlausibleTypos) {
  const std::vector<std::string> keys = {"exposures_us", "exposure_us", "gain", "frame_rate_hz"};
  EXPECT_EQ(closest_match("exposure_uss", keys), "exposure_us");
  EXPECT_EQ(closest_match("gian", keys), "gain");
  EXPECT_EQ(closest_match("colour", keys), std::nullopt);
  EXPECT_EQ(did_you_mean("framerate_hz", keys), ", did you mean 'frame_rate_hz'?");
  EXPECT_EQ(did_you_mean("zzz", keys), "");
}

TEST(Join, Separates) {
  const std::vector<std::string> parts = {"a", "b", "c"};
  EXPECT_EQ(join(parts, ", "), "a, b, c");
  EXPECT_EQ(join(std::vector<std::string>{}, ", "), "");
}

}  // namespace
}  // namespace omnilux
