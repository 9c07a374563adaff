// Reading, validating and printing the simulated lab's scene files (config/scenes/*.toml)
// into sim/'s SceneOptions, with the same declarative schemas and FILE:LINE:COL
// diagnostics as rig configs (config/loader.h).
//
// A scene file starts from the default lab (SceneOptions{}): a key it leaves out keeps
// the lab's value, and an array of tables it gives ([[lamps]], [[windows]], [[objects]],
// [[fisheye.positions]]) replaces the lab's list; `lamps = []` removes them all.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/result.h"
#include "schema/schema.h"
#include "sim/scene_options.h"

namespace omnilux {

struct SceneLoad {
  std::optional<SceneOptions> scene;             // set when there is no diagnostic
  std::vector<config::Diagnostic> diagnostics;  // every problem, in file order

  bool ok() const { return scene.has_value(); }
  std::string report() const;  // one line per diagnostic
};

// Parses TOML text and validates it; `file_name` is used in the diagnostics.
SceneLoad parse_scene(std::string_view text, const std::string& file_name);
SceneLoad load_scene_file(const std::filesystem::path& file);
// As a Result (kInvalidInput: every diagnostic, one per line; kNotFound: no such file).
Result<SceneOptions> load_scene(const std::filesystem::path& file);

// The default lab's scene file (config/scenes/lab.toml) as built into the binary, so the
// simulator runs without the source tree or an installed data folder.
std::string_view builtin_lab_scene_text();
inline constexpr const char* kBuiltinLabSceneName = "lab.toml (built in)";
// The built-in lab, parsed. Throws omnilux::Error (kInternal) if it does not parse: the
// build embeds the file a test checks.
SceneOptions builtin_lab_scene();

// The effective scene (defaults filled in) as TOML that parses back equal.
std::string scene_to_toml(const SceneOptions& scene);

// The reference of every scene key, a Markdown table (docs/reference.md's "Scene keys").
std::vector<config::DocRow> scene_reference();
std::string scene_reference_markdown();

}  // namespace omnilux
