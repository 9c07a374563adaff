// Reading a JSON file with the error a user can act on: the file and what is wrong.
#pragma once

#include <filesystem>

#include <nlohmann/json.hpp>

#include "core/result.h"

namespace omnilux {

// kNotFound when the file cannot be opened, kInvalidInput ("FILE: parse error ...") when
// it is not JSON.
Result<nlohmann::json> read_json_file(const std::filesystem::path& path);

}  // namespace omnilux
