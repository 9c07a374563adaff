#include "daemon/runtime/state_store.h"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "core/atomic_file.h"
#include "core/log.h"
#include "daemon/runtime/error_log.h"

namespace omnilux {
namespace fs = std::filesystem;

namespace {

constexpr char kStagingPrefix[] = ".staging-";
constexpr char kManifest[] = "state.json";

std::string generation_name(std::uint64_t n) {
  std::ostringstream s;
  s << std::setw(6) << std::setfill('0') << n;
  return s.str();
}

// A generation folder's name: digits only.
std::optional<std::uint64_t> parse_generation(const std::string& name) {
  if (name.empty() || !std::all_of(name.begin(), name.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    return std::nullopt;
  }
  try {
    return std::stoull(name);
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

}  // namespace

StateStore::StateStore(fs::path dir, std::size_t keep) : dir_(std::move(dir)), keep_(std::max<std::size_t>(keep, 1)) {}

fs::path StateStore::choose_dir(const fs::path& configured) {
  // systemd passes StateDirectory= as absolute paths, colon-separated when several.
  if (const char* env = std::getenv("STATE_DIRECTORY"); env != nullptr && env[0] != '\0') {
    std::string first(env);
    first = first.substr(0, first.find(':'));
    if (!first.empty()) return first;
  }
  return configured;
}

Status StateStore::prepare() {
  std::error_code ec;
  fs::create_directories(generations_dir(), ec);
  if (ec) return fail(ErrorCode::kIo, generations_dir().string() + ": cannot create: " + ec.message());
  for (const auto& entry : fs::directory_iterator(generations_dir(), ec)) {
    if (entry.path().filename().string().rfind(kStagingPrefix, 0) == 0) {
      module_logger("daemon")->info("removing the unfinished state save {}", entry.path().string());
      fs::remove_all(entry.path(), ec);
    }
  }
  return {};
}

std::vector<StateGeneration> StateStore::generations() const {
  std::vector<StateGeneration> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(generations_dir(), ec)) {
    const auto number = parse_generation(entry.path().filename().string());
    if (!number || !entry.is_directory(ec)) continue;
    StateGeneration g;
    g.number = *number;
    g.dir = entry.path();
    std::ifstream in(g.dir / kManifest);
    if (in) {
      try {
        const nlohmann::json manifest = nlohmann::json::parse(in);
        g.saved_unix_ms = manifest.value("saved_unix_ms", std::int64_t{0});
        g.meta = manifest.value("meta", nlohmann::json::object());
      } catch (const std::exception&) {
        // Listed anyway: the loader reports why it is unusable.
      }
    }
    out.push_back(std::move(g));
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.number > b.number; });
  return out;
}

Result<StateGeneration> StateStore::save(const std::function<Status(const fs::path&)>& write,
                                         const nlohmann::json& meta) {
  if (Status s = prepare(); !s) return s.error();
  const std::vector<StateGeneration> existing = generations();
  const std::uint64_t number = existing.empty() ? 1 : existing.front().number + 1;
  const fs::path staging = generations_dir() / (kStagingPrefix + generation_name(number) + "-" +
                                                std::to_string(::getpid()));
  std::error_code ec;
  fs::remove_all(staging, ec);
  fs::create_directories(staging, ec);
  if (ec) return fail(ErrorCode::kIo, staging.string() + ": cannot create: " + ec.message());
  auto abandon = [&] { fs::remove_all(staging, ec); };

  if (Status s = write(staging); !s) {
    abandon();
    return s.error();
  }
  StateGeneration g;
  g.number = number;
  g.dir = generations_dir() / generation_name(number);
  g.saved_unix_ms = unix_now_ms();
  g.meta = meta;
  const nlohmann::json manifest = {{"generation", number}, {"saved_unix_ms", g.saved_unix_ms}, {"meta", meta}};
  if (Status s = write_file_atomically(staging / kManifest, manifest.dump(2) + "\n"); !s) {
    abandon();
    return s.error();
  }
  if (Status s = fsync_tree(staging); !s) {
    abandon();
    return s.error();
  }
  if (Status s = rename_durably(staging, g.dir); !s) {
    abandon();
    return s.error();
  }
  // Older generations beyond `keep` go; a failure here costs disk space, not state.
  for (std::size_t i = keep_ - 1; i < existing.size(); ++i) fs::remove_all(existing[i].dir, ec);
  return g;
}

}  // namespace omnilux
