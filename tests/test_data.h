// The external data set of the tests (see ../shared/data's README): its folder is named
// by OMNILUX_TEST_DATA, and tests that need it skip when that is unset or empty.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <optional>

namespace omnilux::testing {

inline constexpr const char* kNoTestData = "OMNILUX_TEST_DATA is not set (or is empty)";

inline std::optional<std::filesystem::path> test_data_dir() {
  const char* root = std::getenv("OMNILUX_TEST_DATA");
  if (root == nullptr || *root == '\0') return std::nullopt;
  return std::filesystem::path(root);
}

}  // namespace omnilux::testing
