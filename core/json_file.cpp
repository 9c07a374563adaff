#include "core/json_file.h"

#include <fstream>

namespace omnilux {

Result<nlohmann::json> read_json_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return fail(ErrorCode::kNotFound, path.string() + ": cannot be read");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    return fail(ErrorCode::kInvalidInput, path.string() + ": " + e.what());
  }
}

}  // namespace omnilux
