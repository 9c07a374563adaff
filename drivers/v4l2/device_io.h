// The system calls the V4L2 backend makes, behind one seam so that the backend can be
// tested against an emulated capture device. Each method has the contract of the system
// call it is named after: -1 (or MAP_FAILED) with errno set on failure.
#pragma once

#include <cstddef>
#include <memory>

#include <sys/types.h>

namespace omnilux {

class V4l2DeviceIo {
 public:
  virtual ~V4l2DeviceIo() = default;

  virtual int open(const char* path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(std::size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int munmap(void* address, std::size_t length) = 0;
  // poll(2) on one descriptor: returns 1 and sets *revents when it is ready, 0 on timeout.
  virtual int poll(int fd, short events, short* revents, int timeout_ms) = 0;
};

// The real kernel interface.
std::shared_ptr<V4l2DeviceIo> system_v4l2_io();

// ioctl retried while it is interrupted by a signal (EINTR), as every V4L2 client does.
int xioctl(V4l2DeviceIo& io, int fd, unsigned long request, void* arg);

}  // namespace omnilux
