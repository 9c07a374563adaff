// Crash-safe file replacement: a reader (or the next start after a power cut) sees either
// the old content or the new one, never a mix. The content goes to a temporary file in
// the destination's folder, is flushed to disk (fsync), renamed over the destination,
// and the folder is flushed so the rename itself is durable.
#pragma once

#include <filesystem>
#include <span>
#include <string_view>

#include "core/result.h"

namespace omnilux {

// Replaces `path` with `bytes` atomically and durably. Fails with kIo naming the file.
Status write_file_atomically(const std::filesystem::path& path, std::span<const unsigned char> bytes);
Status write_file_atomically(const std::filesystem::path& path, std::string_view text);

// Flushes a file, or a folder's entries, to disk. Fails with kIo naming the path.
Status fsync_path(const std::filesystem::path& path);

// Flushes every regular file below `dir` and every folder including `dir` itself, for a
// folder built under a temporary name before it is renamed into place.
Status fsync_tree(const std::filesystem::path& dir);

// Renames `from` to `to` (replacing a file, or an empty folder) and flushes the parent
// folder of `to`. Both must be on one file system.
Status rename_durably(const std::filesystem::path& from, const std::filesystem::path& to);

}  // namespace omnilux
