#include "drivers/v4l2/device_io.h"

#include <cerrno>

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

namespace omnilux {
namespace {

class SystemV4l2Io final : public V4l2DeviceIo {
 public:
  int open(const char* path, int flags) override { return ::open(path, flags); }
  int close(int fd) override { return ::close(fd); }
  int ioctl(int fd, unsigned long request, void* arg) override { return ::ioctl(fd, request, arg); }
  void* mmap(std::size_t length, int prot, int flags, int fd, off_t offset) override {
    return ::mmap(nullptr, length, prot, flags, fd, offset);
  }
  int munmap(void* address, std::size_t length) override { return ::munmap(address, length); }
  int poll(int fd, short events, short* revents, int timeout_ms) override {
    pollfd p{fd, events, 0};
    const int n = ::poll(&p, 1, timeout_ms);
    *revents = p.revents;
    return n;
  }
};

}  // namespace

std::shared_ptr<V4l2DeviceIo> system_v4l2_io() {
  static const std::shared_ptr<V4l2DeviceIo> io = std::make_shared<SystemV4l2Io>();
  return io;
}

int xioctl(V4l2DeviceIo& io, int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = io.ioctl(fd, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

}  // namespace omnilux
