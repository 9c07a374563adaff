#include "core/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <string>

namespace omnilux {
namespace fs = std::filesystem;

namespace {

Failure io_failure(const fs::path& path, const std::string& what, int err) {
  return fail(ErrorCode::kIo, path.string() + ": " + what + ": " + std::strerror(err));
}

// Closes a descriptor on every path out.
class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }
  // Closes now and reports the error close() gives (deferred write errors on NFS).
  int close_now() {
    const int rc = ::close(fd_);
    fd_ = -1;
    return rc;
  }

 private:
  int fd_;
};

fs::path parent_or_dot(const fs::path& path) {
  const fs::path parent = path.parent_path();
  return parent.empty() ? fs::path(".") : parent;
}

}  // namespace

Status fsync_path(const fs::path& path) {
  Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) return io_failure(path, "cannot open to flush", errno);
  if (::fsync(fd.get()) != 0) return io_failure(path, "fsync failed", errno);
  return {};
}

Status fsync_tree(const fs::path& dir) {
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::file_status st = it->symlink_status(ec);
    if (ec) break;
    if (fs::is_regular_file(st) || fs::is_directory(st)) {
      if (Status s = fsync_path(it->path()); !s) return s;
    }
  }
  if (ec) return fail(ErrorCode::kIo, dir.string() + ": cannot list: " + ec.message());
  return fsync_path(dir);
}

Status rename_durably(const fs::path& from, const fs::path& to) {
  if (::rename(from.c_str(), to.c_str()) != 0) {
    return io_failure(to, "cannot rename " + from.string() + " to it", errno);
  }
  return fsync_path(parent_or_dot(to));
}

Status write_file_atomically(const fs::path& path, std::span<const unsigned char> bytes) {
  // Unique per process and call, so concurrent writers never share a temporary.
  static std::atomic<unsigned> counter{0};
  const fs::path temp = parent_or_dot(path) / ("." + path.filename().string() + ".tmp-" +
                                               std::to_string(::getpid()) + "-" + std::to_string(counter++));
  Fd fd(::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644));
  if (fd.get() < 0) return io_failure(temp, "cannot create", errno);
  auto discard = [&temp] { ::unlink(temp.c_str()); };

  std::size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd.get(), bytes.data() + written, bytes.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      discard();
      return io_failure(temp, "write failed", err);
    }
    written += static_cast<std::size_t>(n);
  }
  if (::fsync(fd.get()) != 0) {
    const int err = errno;
    discard();
    return io_failure(temp, "fsync failed", err);
  }
  if (fd.close_now() != 0) {
    const int err = errno;
    discard();
    return io_failure(temp, "close failed", err);
  }
  if (Status s = rename_durably(temp, path); !s) {
    discard();
    return s;
  }
  return {};
}

Status write_file_atomically(const fs::path& path, std::string_view text) {
  return write_file_atomically(
      path, std::span<const unsigned char>(reinterpret_cast<const unsigned char*>(text.data()), text.size()));
}

}  // namespace omnilux
