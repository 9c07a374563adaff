// Error codes and the exception type of omnilux.
//
// Drivers and the daemon return Result<T> (core/result.h) and never throw across
// threads; pipeline and render may throw omnilux::Error, caught at the stage boundary.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

namespace omnilux {

enum class ErrorCode {
  kInvalidArgument,  // a caller passed something that cannot be right
  kInvalidInput,     // a file, config, image or recording is malformed
  kNotFound,         // a file, device or key does not exist
  kIo,               // reading or writing failed
  kTimeout,          // a device or peer did not answer in time
  kDisconnected,     // a device went away
  kInvalidFrame,     // a frame arrived but cannot be used
  kUnsupported,      // a control, format or feature this backend lacks
  kCancelled,        // stopped on request
  kRuntime,          // anything else that went wrong while running
  kInternal,         // a broken invariant: a bug in omnilux
};

std::string_view error_code_name(ErrorCode code);

// The exit status the CLI uses for an error of this kind (docs/DESIGN.md §8): 2 for bad usage
// or bad input, 1 for failures at run time.
int exit_status(ErrorCode code);

class Error : public std::runtime_error {
 public:
  Error(ErrorCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
  ErrorCode code() const { return code_; }

 private:
  ErrorCode code_;
};

}  // namespace omnilux
