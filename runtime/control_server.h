// The control API over HTTP (Boost.Beast on Asio, kept inside the .cpp):
//   GET  /              the web console (web_dir's index.html), else what /api says
//   GET  /api           JSON: the service and its endpoints
//   GET  /console/FILE  the console's scripts and styles (web_dir's FILE)
//   GET  /status        JSON: cameras, rate, latency, drops, map age, rebuilds, errors
//   GET  /history.json  JSON: the live path's last minutes, one sample a second
//   GET  /metrics       Prometheus text format, every name prefixed omnilux_ (the
//                       handler's, then the server's own omnilux_http_* counters)
//   GET  /map/VIEW.png  an image of the map in use (VIEW: kMapViewNames, fev1 ... shadow)
//   GET  /probe.png?x=X&y=Y  a light probe above the table point the viewport pixel (X, Y)
//                       sees, equirectangular and tone-mapped (X-Omnilux-Probe-At: x,y,z m)
//   GET  /snapshot.png  the newest composite (with an [[outputs]] kind = "http")
//   GET  /stream.mjpg[?layer=L]  MJPEG at stream_fps (likewise): L composite (default),
//                       raw (the viewport's frames), coverage or shadow (the map's layers)
//   POST /rebuild       asks for a map rebuild (202)
//   POST /save          writes the newest composite to every files output
// With a token configured every request needs "Authorization: Bearer TOKEN", else 401;
// the console's own files are served without it, so that the page can ask for it.
// Errors are JSON {"error": "..."}. Sockets are served asynchronously by a couple of IO
// threads, every request within deadlines and size limits (ControlServerOptions), so a
// slow or hostile client holds one connection slot and nothing else. The handler's
// methods are called from a small pool of threads of the server's, concurrently.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/map_pipeline.h"
#include "core/result.h"
#include "runtime/composite_slot.h"

namespace omnilux {

// An image of the map state in use, and which generation it is of.
struct MapImage {
  cv::Mat image;  // 8-bit BGR, the state's own pixels: read only
  std::uint64_t generation = 0;
};

struct MapProbe {
  ProbePreview probe;
  std::uint64_t generation = 0;
};

class ControlHandler {
 public:
  virtual ~ControlHandler() = default;
  virtual nlohmann::json status() = 0;
  virtual std::string metrics() = 0;
  // The live path's last minutes (MetricsHistory::json()).
  virtual nlohmann::json history() = 0;
  // {"accepted": true, "pending": ...}; never waits for the build.
  virtual nlohmann::json request_rebuild() = 0;
  // The files written, one per files output; kNotFound before the first composite.
  virtual Result<std::vector<std::string>> save_composite() = 0;
  virtual const CompositeSlot& composites() = 0;
  // kNotFound, saying why, when there is no map state yet or it has no such image.
  virtual Result<MapImage> map_image(MapView view) = 0;
  // MapState::probe_preview of the state in use; kNotFound when there is none yet. It
  // renders: the server lets one run at a time.
  virtual Result<MapProbe> probe(double x, double y) = 0;
};

struct ControlServerOptions {
  std::string host = "127.0.0.1";
  int port = 8480;  // 0: any free port (tests)
  std::string token;  // empty: no authentication
  // The web console's files (index.html and what it loads); empty: no console.
  std::filesystem::path web_dir;
  // /snapshot.png and /stream.mjpg exist only with an http output.
  bool images = false;
  double stream_fps = 15;
  int jpeg_quality = 85;
  int max_streams = 4;  // concurrent /stream.mjpg clients; more get 503

  // Deadlines (tests shorten them). A request's whole header must arrive within
  // header_timeout of its first byte (of the connection, for the first request), else
  // 408 and the connection closes: a client trickling bytes cannot hold a slot longer.
  std::chrono::milliseconds header_timeout{5000};
  // The whole body, after the header; else 408.
  std::chrono::milliseconds body_timeout{5000};
  // A kept-alive connection with no next request within this is closed.
  std::chrono::milliseconds idle_timeout{5000};
  // Each response, and each part of a stream, must be taken by the client within this,
  // else the client is dropped.
  std::chrono::milliseconds write_timeout{5000};
  // Open connections (streams included); one more is answered 503 and closed.
  int max_connections = 64;
};

// Since start: what the server answered, and what it refused, by reason.
struct ControlServerStats {
  std::uint64_t requests = 0;             // requests read whole and routed (any status)
  std::uint64_t open_connections = 0;     // now: sessions being served
  std::uint64_t header_timeout = 0;       // 408: the header did not arrive in time
  std::uint64_t body_timeout = 0;         // 408: the body did not arrive in time
  std::uint64_t header_too_large = 0;     // 431
  std::uint64_t body_too_large = 0;       // 413
  std::uint64_t malformed = 0;            // 400: not an HTTP request the parser takes
  std::uint64_t unauthorized = 0;         // 401
  std::uint64_t too_many_connections = 0; // 503 at accept
  std::uint64_t too_many_streams = 0;     // 503 for /stream.mjpg beyond max_streams
  std::uint64_t write_timeout = 0;        // a client that stopped reading, dropped
};

class ControlServer {
 public:
  // Binds (exclusively: a second server on the same address fails) and starts serving
  // on threads of its own. kIo when the address cannot be bound.
  static Result<std::unique_ptr<ControlServer>> start(const ControlServerOptions& options, ControlHandler& handler);
  ~ControlServer();  // stop()
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  int port() const;
  const ControlServerOptions& options() const;
  ControlServerStats stats() const;
  // Closes every connection, streams included, and stops serving; returns once the
  // handler calls under way have ended.
  void stop();

  struct Impl;

 private:
  explicit ControlServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// True when `header` is "Bearer TOKEN" for this token (compared in constant time).
bool bearer_token_matches(const std::string& header, const std::string& token);

// One request parsed from `raw` with the server's limits and routed synchronously, as
// the server would answer it (a stream: its response header only); the serialized
// response. Bytes after the first request are ignored. For fuzzing and tests.
std::string respond_to_request_bytes(std::string_view raw, ControlHandler& handler,
                                     const ControlServerOptions& options);

}  // namespace omnilux
