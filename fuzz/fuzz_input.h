// What the harnesses share: a scratch folder of this process for the readers that take
// a path, and the inputs' size limit.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace omnilux::fuzz {

// Larger inputs are skipped (scripts/fuzz passes the same -max_len): the readers'
// interesting paths are in a file's first kilobytes, and large inputs slow every run.
inline constexpr std::size_t kMaxTextBytes = 64 * 1024;
inline constexpr std::size_t kMaxBinaryBytes = 256 * 1024;

// /tmp/omnilux-fuzz-PID, made on first use and removed when the process exits normally
// (a crashed run leaves its folder for the post-mortem).
inline const std::filesystem::path& scratch_dir() {
  struct Dir {
    std::filesystem::path path;
    Dir() : path(std::filesystem::temp_directory_path() / ("omnilux-fuzz-" + std::to_string(::getpid()))) {
      std::filesystem::remove_all(path);
      std::filesystem::create_directories(path);
    }
    ~Dir() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Dir dir;
  return dir.path;
}

inline void write_file(const std::filesystem::path& path, const void* data, std::size_t size) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) std::abort();  // the scratch folder is not writable: no run means anything
}

inline void write_file(const std::filesystem::path& path, std::string_view text) {
  write_file(path, text.data(), text.size());
}

// scratch_dir()/relative holding the bytes, replaced; returns its path.
inline std::filesystem::path write_scratch(const std::string& relative, const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path path = scratch_dir() / relative;
  write_file(path, data, size);
  return path;
}

// A reader's failure message is for the user: one line naming the file and the field.
// The JSON library's own text ("[json.exception.type_error.302] type must be number,
// but is string") names neither, so it counts as a finding, unless the input holds it
// (a message may quote the input).
inline constexpr std::string_view kLibraryText = "[json.exception.";

inline void check_message(const std::string& message, std::string_view input) {
  const bool library_text = message.find(kLibraryText) != std::string::npos;
  if (message.empty() || (library_text && input.find(kLibraryText) == std::string::npos)) {
    std::fprintf(stderr, "a failure message the user cannot act on: '%s'\n", message.c_str());
    std::abort();
  }
}

template <class R>
void check_failure(const R& result, const std::uint8_t* data, std::size_t size) {
  if (!result.ok()) check_message(result.error().message, {reinterpret_cast<const char*>(data), size});
}

// A harness's set-up failed: the fixture is wrong, not the input.
[[noreturn]] inline void setup_failed(const std::string& what) {
  std::fprintf(stderr, "fuzz harness set-up failed: %s\n", what.c_str());
  std::abort();
}

}  // namespace omnilux::fuzz
