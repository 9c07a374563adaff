// An [[outputs]] kind = "window": the newest composite in a GLFW window, windowed or full
// screen on a chosen monitor (GLFW and OpenGL stay inside the .cpp). GLFW wants its calls
// on the process's main thread, so the service loop owns the window and drives it.
// Without GLFW in the build (OMNILUX_WITH_GLFW) open() fails with kUnsupported.
#pragma once

#include <cstdint>
#include <memory>

#include <opencv2/core.hpp>

#include "config/rig_config.h"
#include "core/result.h"
#include "runtime/composite_slot.h"

namespace omnilux {

class WindowOutput {
 public:
  // Opens the window. kUnsupported without GLFW, kRuntime when there is no display or
  // the monitor does not exist.
  static Result<std::unique_ptr<WindowOutput>> open(const OutputOptions& options);
  ~WindowOutput();
  WindowOutput(const WindowOutput&) = delete;
  WindowOutput& operator=(const WindowOutput&) = delete;

  // Main thread: handles window events and draws `composite` when it is newer than the
  // one on show. Returns false once the window was closed.
  bool update(const std::shared_ptr<const Composite>& composite);

  const OutputOptions& options() const;
  std::uint64_t frames_drawn() const;
  // What the window shows now, read back from the framebuffer (BGR8), for tests.
  cv::Mat read_back() const;

  struct Impl;

 private:
  explicit WindowOutput(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// True when the build has GLFW.
bool window_output_available();

}  // namespace omnilux
