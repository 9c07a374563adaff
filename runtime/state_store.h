// The daemon's persisted state: the last good calibration, radiance map and layers, so
// that after a restart the composite is live before the first rebuild ends.
//
// Each save is a new generation, a folder built under a hidden temporary name, flushed to
// disk, then renamed into place (core/atomic_file.h): a generation folder that exists is
// complete, and the newest one is current. A power cut during a save leaves the previous
// generation in charge. The newest `keep` generations stay, so that a generation that no
// longer loads (written by another version, damaged) falls back to the one before.
//
//   STATE_DIR/generations/000042/state.json   {"generation": 42, "saved_unix_ms": ..., "meta": {...}}
//   STATE_DIR/generations/000042/...          what the writer put there
//
// Not thread-safe: one thread (the map builder) saves; loading happens at start.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/result.h"

namespace omnilux {

struct StateGeneration {
  std::uint64_t number = 0;
  std::filesystem::path dir;
  std::int64_t saved_unix_ms = 0;
  nlohmann::json meta;
  // Why its state.json cannot be trusted, naming the file and the field; empty when it
  // can. load_newest() passes such a generation over.
  std::string problem;
};

// The exclusive hold of one daemon on its state folder: an flock (LOCK_EX | LOCK_NB) on
// STATE_DIR/lock, which holds the holder's pid, kept while the object lives. The kernel
// releases it when the process ends, however it ends.
class StateLock {
 public:
  // Creates the folder if needed. kInvalidInput (a configuration problem: two daemons on
  // one folder) naming the folder and the holder's pid when it can be read; kIo when the
  // lock file cannot be opened.
  static Result<StateLock> acquire(const std::filesystem::path& dir);

  StateLock(StateLock&& other) noexcept : fd_(std::exchange(other.fd_, -1)), dir_(std::move(other.dir_)) {}
  StateLock& operator=(StateLock&& other) noexcept;
  StateLock(const StateLock&) = delete;
  StateLock& operator=(const StateLock&) = delete;
  ~StateLock();

  const std::filesystem::path& dir() const { return dir_; }

 private:
  StateLock(int fd, std::filesystem::path dir) : fd_(fd), dir_(std::move(dir)) {}
  int fd_ = -1;
  std::filesystem::path dir_;
};

class StateStore {
 public:
  explicit StateStore(std::filesystem::path dir, std::size_t keep = 2);

  // The state folder to use: the first entry of $STATE_DIRECTORY (set by systemd's
  // StateDirectory=) when set, else `configured` (already resolved against the config).
  static std::filesystem::path choose_dir(const std::filesystem::path& configured);

  const std::filesystem::path& dir() const { return dir_; }

  // Creates the folder and removes temporaries a crash left. Fails with kIo.
  Status prepare();

  // Saves a new generation: `write` fills the given (empty) folder; then `meta` and the
  // generation number go to state.json, everything is flushed and renamed into place,
  // and generations beyond `keep` are removed. A failing `write` leaves no trace.
  Result<StateGeneration> save(const std::function<Status(const std::filesystem::path&)>& write,
                               const nlohmann::json& meta = nlohmann::json::object());

  // The complete generations, newest first, each with its state.json checked (a damaged
  // one is listed with its problem set).
  std::vector<StateGeneration> generations() const;

 private:
  std::filesystem::path generations_dir() const { return dir_ / "generations"; }

  std::filesystem::path dir_;
  std::size_t keep_;
};

// Loads the newest generation that `load` accepts, trying older ones when it fails (each
// failure appended to `rejected`). kNotFound when there is none at all.
template <class T>
Result<T> load_newest(const StateStore& store, const std::function<Result<T>(const StateGeneration&)>& load,
                      std::vector<std::string>* rejected = nullptr) {
  const std::vector<StateGeneration> all = store.generations();
  if (all.empty()) return fail(ErrorCode::kNotFound, store.dir().string() + ": no saved state");
  std::string reasons;
  for (const StateGeneration& g : all) {
    Result<T> r = g.problem.empty() ? load(g) : Result<T>(fail(ErrorCode::kInvalidInput, g.problem));
    if (r.ok()) return r;
    // The folder once: a reason that names a file in it already says where.
    const bool named = r.error().message.rfind(g.dir.string(), 0) == 0;
    if (rejected) rejected->push_back(named ? r.error().message : g.dir.string() + ": " + r.error().message);
    reasons += (reasons.empty() ? "" : "; ") + r.error().message;
  }
  return fail(ErrorCode::kInvalidInput, store.dir().string() + ": no saved generation loads: " + reasons);
}

}  // namespace omnilux
