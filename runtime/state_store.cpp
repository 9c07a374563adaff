#include "runtime/state_store.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "core/atomic_file.h"
#include "core/json_file.h"
#include "core/log.h"
#include "runtime/error_log.h"

namespace omnilux {
namespace fs = std::filesystem;

namespace {

constexpr char kStagingPrefix[] = ".staging-";
constexpr char kManifest[] = "state.json";
constexpr char kLockFile[] = "lock";

// The latest saved_unix_ms a manifest may hold: 1 January 3000. Later is a damaged
// number, not a clock.
constexpr std::int64_t kMaxSavedUnixMs = 32'503'680'000'000;
// A pid as the lock file holds it: a few digits, no more.
constexpr std::size_t kMaxPidText = 32;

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

// Why the state.json `file` of generation `number` cannot be trusted, or empty; fills
// `g` from it when it can.
std::string manifest_problem(const fs::path& file, std::uint64_t number, StateGeneration& g) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) {
    return file.string() + (fs::exists(file, ec) ? ": not a regular file" : ": missing");
  }
  Result<nlohmann::json> read = read_json_file(file);
  if (!read) return read.error().message;
  const nlohmann::json& manifest = *read;
  if (!manifest.is_object()) return file.string() + ": not a JSON object";
  const auto field = [&](const char* name) { return file.string() + ": " + name; };
  if (!manifest.contains("generation") || !manifest["generation"].is_number_unsigned()) {
    return field("generation") + ": missing or not a non-negative integer";
  }
  if (manifest["generation"].get<std::uint64_t>() != number) {
    return field("generation") + ": " + manifest["generation"].dump() + " in the folder of generation " +
           std::to_string(number);
  }
  const nlohmann::json& saved = manifest.value("saved_unix_ms", nlohmann::json());
  if (!saved.is_number_integer() || saved.get<std::int64_t>() <= 0 || saved.get<std::int64_t>() > kMaxSavedUnixMs) {
    return field("saved_unix_ms") + ": " + (saved.is_null() ? std::string("missing") : saved.dump()) +
           ", expected milliseconds since 1970 before the year 3000";
  }
  if (manifest.contains("meta") && !manifest["meta"].is_object()) return field("meta") + ": not a JSON object";
  g.saved_unix_ms = saved.get<std::int64_t>();
  g.meta = manifest.value("meta", nlohmann::json::object());
  return {};
}

}  // namespace

Result<StateLock> StateLock::acquire(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return fail(ErrorCode::kIo, dir.string() + ": cannot create the state folder: " + ec.message());
  const fs::path file = dir / kLockFile;
  const int fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return fail(ErrorCode::kIo, file.string() + ": cannot open the state folder's lock: " + std::strerror(errno));
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    char text[kMaxPidText] = {};
    const ssize_t n = ::pread(fd, text, sizeof text - 1, 0);
    ::close(fd);
    if (err != EWOULDBLOCK) {
      return fail(ErrorCode::kIo, file.string() + ": cannot lock the state folder: " + std::strerror(err));
    }
    std::string holder = n > 0 ? std::string(text, static_cast<std::size_t>(n)) : std::string();
    while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
    const bool is_pid = !holder.empty() && std::all_of(holder.begin(), holder.end(), [](char c) { return c >= '0' && c <= '9'; });
    return fail(ErrorCode::kInvalidInput,
                "daemon.state_dir: " + dir.string() + " is in use by another omnilux daemon" +
                    (is_pid ? " (pid " + holder + ")" : std::string()) + ": one state folder serves one daemon");
  }
  // The holder's pid, for the message of the next one that tries.
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
    module_logger("daemon")->debug("{}: cannot write the pid into the lock file", file.string());
  }
  return StateLock(fd, dir);
}

StateLock& StateLock::operator=(StateLock&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    dir_ = std::move(other.dir_);
  }
  return *this;
}

StateLock::~StateLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the flock
}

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
    // Listed anyway: load_newest() passes it over and says why.
    g.problem = manifest_problem(g.dir / kManifest, g.number, g);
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
