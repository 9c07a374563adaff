// The control API over HTTP (cpp-httplib, kept inside the .cpp):
//   GET  /status        JSON: cameras, rate, latency, drops, map age, rebuilds, errors
//   GET  /metrics       Prometheus text format, every name prefixed omnilux_
//   GET  /snapshot.png  the newest composite (with an [[outputs]] kind = "http")
//   GET  /stream.mjpg   the composites as MJPEG at stream_fps (likewise)
//   POST /rebuild       asks for a map rebuild (202)
//   POST /save          writes the newest composite to every files output
// With a token configured every request needs "Authorization: Bearer TOKEN", else 401.
// Requests are served on the server's own thread pool; the handler's methods are called
// from those threads concurrently.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/result.h"
#include "daemon/runtime/composite_slot.h"

namespace omnilux {

class ControlHandler {
 public:
  virtual ~ControlHandler() = default;
  virtual nlohmann::json status() = 0;
  virtual std::string metrics() = 0;
  // {"accepted": true, "pending": ...}; never waits for the build.
  virtual nlohmann::json request_rebuild() = 0;
  // The files written, one per files output; kNotFound before the first composite.
  virtual Result<std::vector<std::string>> save_composite() = 0;
  virtual const CompositeSlot& composites() = 0;
};

struct ControlServerOptions {
  std::string host = "127.0.0.1";
  int port = 8480;  // 0: any free port (tests)
  std::string token;  // empty: no authentication
  // /snapshot.png and /stream.mjpg exist only with an http output.
  bool images = false;
  double stream_fps = 15;
  int jpeg_quality = 85;
  int max_streams = 4;  // concurrent /stream.mjpg clients; more get 503
};

class ControlServer {
 public:
  // Binds and starts serving on a thread of its own. kIo when the address cannot be bound.
  static Result<std::unique_ptr<ControlServer>> start(const ControlServerOptions& options, ControlHandler& handler);
  ~ControlServer();  // stop()
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  int port() const;
  const ControlServerOptions& options() const;
  // Ends open streams and stops serving; returns within about a second.
  void stop();

  struct Impl;

 private:
  explicit ControlServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// True when `header` is "Bearer TOKEN" for this token (compared in constant time).
bool bearer_token_matches(const std::string& header, const std::string& token);

}  // namespace omnilux
