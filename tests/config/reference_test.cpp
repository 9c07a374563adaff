// docs/reference.md's config keys and the options structs stay in step: every key the
// schema knows is documented there, and every documented key exists.
#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "config/loader.h"

namespace omnilux {
namespace {

std::set<std::string> documented_keys_in_reference() {
  std::ifstream in(std::string(OMNILUX_SOURCE_DIR) + "/docs/reference.md");
  std::set<std::string> keys;
  std::string line;
  bool in_reference = false;
  while (std::getline(in, line)) {
    if (line.rfind("#", 0) == 0) in_reference = line == "## Config keys";
    if (!in_reference) continue;
    // Reference rows look like: | `cameras[].exposures_us` | array of numbers | ... |
    if (line.rfind("| `", 0) != 0) continue;
    const auto end = line.find('`', 3);
    if (end != std::string::npos) keys.insert(line.substr(3, end - 3));
  }
  return keys;
}

TEST(ConfigReference, ReferenceDocumentsExactlyTheKnownKeys) {
  std::set<std::string> known;
  for (const auto& row : config_reference()) known.insert(row.key);
  const std::set<std::string> documented = documented_keys_in_reference();
  ASSERT_FALSE(documented.empty()) << "docs/reference.md has no config keys table";
  for (const auto& k : known) {
    EXPECT_TRUE(documented.count(k))
        << k << " is not documented in docs/reference.md (see `omnilux check-config --reference`)";
  }
  for (const auto& k : documented) EXPECT_TRUE(known.count(k)) << k << " is documented but is not a config key";
}

TEST(ConfigReference, ReferenceTableIsTheGeneratedOne) {
  std::ifstream in(std::string(OMNILUX_SOURCE_DIR) + "/docs/reference.md");
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_NE(text.str().find(config_reference_markdown()), std::string::npos)
      << "docs/reference.md's config keys differ from `omnilux check-config --reference`; run scripts/update-docs";
}

TEST(ConfigReference, EveryRowHasTypeDefaultAndMeaning) {
  for (const auto& row : config_reference()) {
    EXPECT_FALSE(row.type.empty()) << row.key;
    EXPECT_FALSE(row.default_value.empty()) << row.key;
    EXPECT_FALSE(row.doc.empty()) << row.key;
  }
}

}  // namespace
}  // namespace omnilux
