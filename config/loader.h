// Reading, validating and printing rig configuration files.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "config/rig_config.h"
#include "core/result.h"
#include "schema/schema.h"

namespace omnilux {

namespace config {
// Pieces of the rig schema that the scene schema (sim/scene_loader.h) shares.
const Schema<CapturePosition>& capture_position_schema();
std::vector<std::pair<std::string, PixelFormat>> pixel_format_choices();
}  // namespace config

struct ConfigLoad {
  std::optional<RigConfig> config;        // set when there is no diagnostic
  std::vector<config::Diagnostic> diagnostics;  // every problem, in file order

  bool ok() const { return config.has_value(); }
  // One line per diagnostic.
  std::string report() const;
};

// Parses TOML text and validates it; `file_name` is used in the diagnostics.
ConfigLoad parse_config(std::string_view text, const std::string& file_name);

// Reads a file and parses it; an unreadable file is one diagnostic.
ConfigLoad load_config_file(const std::filesystem::path& file);

// The same, as a Result whose failure message holds every diagnostic, one per line.
Result<RigConfig> load_config(const std::filesystem::path& file);

// The effective configuration (defaults filled in) as TOML that parses back equal.
std::string to_toml(const RigConfig& config);

// The reference of every key: a Markdown table, the one docs/reference.md carries.
std::vector<config::DocRow> config_reference();
std::string config_reference_markdown();

// Resolves a path given in a config file: relative paths are relative to the folder of
// the config file.
std::filesystem::path resolve_config_path(const std::filesystem::path& config_file, const std::string& value);

// The config with every file path in it made absolute against the config file's folder:
// daemon.state_dir, cameras[].device of replay and sim cameras (the other backends name
// devices, not files), cameras[].intrinsics_file, map.flat_field_file, hdr.response_file,
// objects[].mesh_file and outputs[].dir.
RigConfig with_resolved_paths(const RigConfig& config, const std::filesystem::path& config_file);

}  // namespace omnilux
