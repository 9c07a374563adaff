#include "runtime/window_output.h"

#include "core/log.h"
#include "omnilux/build_config.h"

#if OMNILUX_WITH_GLFW
#define GLFW_INCLUDE_NONE
#include <GL/gl.h>
#include <GLFW/glfw3.h>
#endif

namespace omnilux {

#if OMNILUX_WITH_GLFW

namespace {

std::string glfw_error() {
  const char* description = nullptr;
  const int code = glfwGetError(&description);
  return code == GLFW_NO_ERROR ? std::string("no GLFW error") : std::string(description ? description : "unknown");
}

// GLFW is initialised once per process (by the first window) and ends with it.
bool glfw_ready() {
  static const bool ok = [] {
    glfwSetErrorCallback([](int code, const char* description) {
      module_logger("daemon")->debug("GLFW error {}: {}", code, description);
    });
    return glfwInit() == GLFW_TRUE;
  }();
  return ok;
}

}  // namespace

struct WindowOutput::Impl {
  OutputOptions options;
  GLFWwindow* window = nullptr;
  GLuint texture = 0;
  cv::Size texture_size;
  std::uint64_t shown_index = 0;
  std::uint64_t drawn = 0;

  ~Impl() {
    if (window) {
      glfwMakeContextCurrent(window);
      if (texture) glDeleteTextures(1, &texture);
      glfwDestroyWindow(window);
    }
  }

  void draw(const cv::Mat& bgr) {
    glfwMakeContextCurrent(window);
    int width = 0;
    int height = 0;
    glfwGetFramebufferSize(window, &width, &height);
    glViewport(0, 0, width, height);
    glClearColor(0, 0, 0, 1);
    glClear(GL_COLOR_BUFFER_BIT);
    if (!bgr.empty() && width > 0 && height > 0) {
      glEnable(GL_TEXTURE_2D);
      glBindTexture(GL_TEXTURE_2D, texture);
      glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
      cv::Mat rows = bgr.isContinuous() ? bgr : bgr.clone();
      if (texture_size != rows.size()) {
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, rows.cols, rows.rows, 0, GL_BGR, GL_UNSIGNED_BYTE, rows.data);
        texture_size = rows.size();
      } else {
        glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, rows.cols, rows.rows, GL_BGR, GL_UNSIGNED_BYTE, rows.data);
      }
      // Letterboxed: the whole image, its aspect kept, centred.
      const double sx = static_cast<double>(width) / rows.cols;
      const double sy = static_cast<double>(height) / rows.rows;
      const double s = std::min(sx, sy);
      const double w = 2.0 * rows.cols * s / width;
      const double h = 2.0 * rows.rows * s / height;
      glBegin(GL_QUADS);
      // Image row 0 is the top of the window.
      glTexCoord2d(0, 1), glVertex2d(-w / 2, -h / 2);
      glTexCoord2d(1, 1), glVertex2d(w / 2, -h / 2);
      glTexCoord2d(1, 0), glVertex2d(w / 2, h / 2);
      glTexCoord2d(0, 0), glVertex2d(-w / 2, h / 2);
      glEnd();
      glDisable(GL_TEXTURE_2D);
    }
    glFinish();
  }
};

Result<std::unique_ptr<WindowOutput>> WindowOutput::open(const OutputOptions& options) {
  if (!glfw_ready()) return fail(ErrorCode::kRuntime, "window output: GLFW cannot start (no display?): " + glfw_error());
  GLFWmonitor* monitor = nullptr;
  if (options.fullscreen) {
    int count = 0;
    GLFWmonitor** monitors = glfwGetMonitors(&count);
    if (options.monitor >= count) {
      return fail(ErrorCode::kRuntime, "window output: monitor " + std::to_string(options.monitor) + " does not exist (" +
                                           std::to_string(count) + " found)");
    }
    monitor = monitors[options.monitor];
  }
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 2);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 1);
  int width = 1280;
  int height = 960;
  if (monitor) {
    const GLFWvidmode* mode = glfwGetVideoMode(monitor);
    width = mode->width;
    height = mode->height;
  }
  GLFWwindow* window = glfwCreateWindow(width, height, "omnilux", monitor, nullptr);
  if (!window) return fail(ErrorCode::kRuntime, "window output: cannot create a window: " + glfw_error());
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->window = window;
  glfwMakeContextCurrent(window);
  glfwSwapInterval(0);  // never wait for the display: the compositor sets the pace
  glGenTextures(1, &impl->texture);
  glBindTexture(GL_TEXTURE_2D, impl->texture);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  impl->draw(cv::Mat());
  glfwSwapBuffers(window);
  module_logger("daemon")->info("window output: {}x{}{}", width, height,
                                monitor ? " full screen on monitor " + std::to_string(options.monitor) : "");
  return std::unique_ptr<WindowOutput>(new WindowOutput(std::move(impl)));
}

bool WindowOutput::update(const std::shared_ptr<const Composite>& composite) {
  glfwPollEvents();
  if (glfwWindowShouldClose(impl_->window)) return false;
  if (composite && composite->index != impl_->shown_index) {
    impl_->draw(composite->image);
    glfwSwapBuffers(impl_->window);
    impl_->shown_index = composite->index;
    ++impl_->drawn;
  }
  return true;
}

cv::Mat WindowOutput::read_back() const {
  glfwMakeContextCurrent(impl_->window);
  int width = 0;
  int height = 0;
  glfwGetFramebufferSize(impl_->window, &width, &height);
  cv::Mat rgb(height, width, CV_8UC3);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadBuffer(GL_FRONT);
  glReadPixels(0, 0, width, height, GL_BGR, GL_UNSIGNED_BYTE, rgb.data);
  cv::Mat flipped;
  cv::flip(rgb, flipped, 0);  // OpenGL's rows go up
  return flipped;
}

bool window_output_available() { return true; }

#else

struct WindowOutput::Impl {
  OutputOptions options;
};

Result<std::unique_ptr<WindowOutput>> WindowOutput::open(const OutputOptions&) {
  return fail(ErrorCode::kUnsupported, "window output: this omnilux was built without GLFW (OMNILUX_WITH_GLFW)");
}
bool WindowOutput::update(const std::shared_ptr<const Composite>&) { return false; }
cv::Mat WindowOutput::read_back() const { return {}; }
bool window_output_available() { return false; }

#endif

WindowOutput::WindowOutput(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
WindowOutput::~WindowOutput() = default;
const OutputOptions& WindowOutput::options() const { return impl_->options; }
std::uint64_t WindowOutput::frames_drawn() const {
#if OMNILUX_WITH_GLFW
  return impl_->drawn;
#else
  return 0;
#endif
}

}  // namespace omnilux
