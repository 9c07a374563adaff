#include "daemon/runtime/control_server.h"

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include <httplib.h>
#include <opencv2/imgcodecs.hpp>

#include "core/log.h"

namespace omnilux {

namespace {

constexpr char kBoundary[] = "omnilux-frame";
// Short, so that stop() is not held up by idle keep-alive connections.
constexpr time_t kKeepAliveTimeoutS = 1;
// Threads serving requests; every open stream holds one.
constexpr int kServerThreads = 8;
// How often a stream checks for shutdown while no new composite comes.
constexpr std::chrono::milliseconds kStreamPoll{200};

std::shared_ptr<spdlog::logger> logger() {
  static const auto log = module_logger("http");
  return log;
}

void reply_json(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.set_content(body.dump(2) + "\n", "application/json");
}

void reply_error(httplib::Response& res, int status, const std::string& message) {
  reply_json(res, status, {{"error", message}});
}

// JPEG of the newest composite, encoded once however many clients stream it.
class JpegCache {
 public:
  explicit JpegCache(int quality) : quality_(quality) {}
  std::shared_ptr<const std::vector<uchar>> encode(const Composite& composite) {
    std::lock_guard lock(mutex_);
    if (bytes_ && index_ == composite.index) return bytes_;
    auto bytes = std::make_shared<std::vector<uchar>>();
    cv::imencode(".jpg", composite.image, *bytes, {cv::IMWRITE_JPEG_QUALITY, quality_});
    bytes_ = std::move(bytes);
    index_ = composite.index;
    return bytes_;
  }

 private:
  std::mutex mutex_;
  int quality_;
  std::uint64_t index_ = 0;
  std::shared_ptr<const std::vector<uchar>> bytes_;
};

}  // namespace

bool bearer_token_matches(const std::string& header, const std::string& token) {
  static const std::string kScheme = "Bearer ";
  if (token.empty() || header.size() != kScheme.size() + token.size() || header.compare(0, kScheme.size(), kScheme) != 0) {
    return false;
  }
  unsigned char diff = 0;
  for (std::size_t i = 0; i < token.size(); ++i) {
    diff |= static_cast<unsigned char>(header[kScheme.size() + i] ^ token[i]);
  }
  return diff == 0;
}

struct ControlServer::Impl {
  ControlServerOptions options;
  ControlHandler& handler;
  httplib::Server server;
  std::jthread thread;
  int port = 0;
  std::atomic<bool> stopping{false};
  std::atomic<int> streams{0};
  JpegCache jpeg;

  Impl(ControlServerOptions o, ControlHandler& h) : options(std::move(o)), handler(h), jpeg(options.jpeg_quality) {}

  void routes() {
    server.new_task_queue = [] { return new httplib::ThreadPool(kServerThreads); };
    server.set_keep_alive_timeout(kKeepAliveTimeoutS);
    server.set_read_timeout(5, 0);
    server.set_payload_max_length(64 * 1024);

    server.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      if (options.token.empty() || bearer_token_matches(req.get_header_value("Authorization"), options.token)) {
        return httplib::Server::HandlerResponse::Unhandled;
      }
      res.set_header("WWW-Authenticate", "Bearer realm=\"omnilux\"");
      reply_error(res, 401, "this control API needs \"Authorization: Bearer TOKEN\" with the configured http_token");
      return httplib::Server::HandlerResponse::Handled;
    });
    server.set_exception_handler([](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
      std::string what = "unknown error";
      try {
        if (ep) std::rethrow_exception(ep);
      } catch (const std::exception& e) {
        what = e.what();
      } catch (...) {
      }
      logger()->error("{} {}: {}", req.method, req.path, what);
      reply_error(res, 500, what);
    });
    server.set_logger([](const httplib::Request& req, const httplib::Response& res) {
      logger()->debug("{} {} -> {}", req.method, req.path, res.status);
    });

    server.Get("/", [this](const httplib::Request&, httplib::Response& res) {
      nlohmann::json endpoints = {"GET /status", "GET /metrics", "POST /rebuild", "POST /save"};
      if (options.images) {
        endpoints.push_back("GET /snapshot.png");
        endpoints.push_back("GET /stream.mjpg");
      }
      reply_json(res, 200, {{"service", "omnilux"}, {"endpoints", endpoints}});
    });
    server.Get("/status", [this](const httplib::Request&, httplib::Response& res) {
      reply_json(res, 200, handler.status());
    });
    server.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(handler.metrics(), "text/plain; version=0.0.4; charset=utf-8");
    });
    server.Post("/rebuild", [this](const httplib::Request&, httplib::Response& res) {
      reply_json(res, 202, handler.request_rebuild());
    });
    server.Post("/save", [this](const httplib::Request&, httplib::Response& res) {
      Result<std::vector<std::string>> files = handler.save_composite();
      if (!files) {
        reply_error(res, files.error().code == ErrorCode::kNotFound ? 409 : 500, files.error().message);
        return;
      }
      reply_json(res, 200, {{"files", *files}});
    });
    if (options.images) {
      server.Get("/snapshot.png", [this](const httplib::Request&, httplib::Response& res) { snapshot(res); });
      server.Get("/stream.mjpg", [this](const httplib::Request&, httplib::Response& res) { stream(res); });
    }
  }

  void snapshot(httplib::Response& res) {
    const auto composite = handler.composites().latest();
    if (!composite) {
      reply_error(res, 503, "no composite yet");
      return;
    }
    std::vector<uchar> png;
    if (!cv::imencode(".png", composite->image, png)) {
      reply_error(res, 500, "PNG encoding failed");
      return;
    }
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Omnilux-Composite", std::to_string(composite->index));
    res.set_content(reinterpret_cast<const char*>(png.data()), png.size(), "image/png");
  }

  void stream(httplib::Response& res) {
    if (streams.fetch_add(1) >= options.max_streams) {
      streams.fetch_sub(1);
      reply_error(res, 503, "too many open streams (" + std::to_string(options.max_streams) + ")");
      return;
    }
    res.set_header("Cache-Control", "no-store");
    const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(1.0 / options.stream_fps));
    auto next = std::make_shared<std::chrono::steady_clock::time_point>(std::chrono::steady_clock::now());
    auto sent = std::make_shared<std::uint64_t>(0);
    res.set_content_provider(
        std::string("multipart/x-mixed-replace; boundary=") + kBoundary,
        [this, period, next, sent](std::size_t, httplib::DataSink& sink) {
          // One part per call; returning false ends the response.
          while (!stopping.load()) {
            if (!sink.is_writable()) return false;
            const auto composite = handler.composites().wait_newer(*sent, kStreamPoll);
            if (!composite) continue;
            std::this_thread::sleep_until(*next);
            *next = std::max(*next + period, std::chrono::steady_clock::now());
            const auto bytes = jpeg.encode(*composite);
            const std::string head = std::string("--") + kBoundary +
                                     "\r\nContent-Type: image/jpeg\r\nContent-Length: " +
                                     std::to_string(bytes->size()) + "\r\n\r\n";
            if (!sink.write(head.data(), head.size()) ||
                !sink.write(reinterpret_cast<const char*>(bytes->data()), bytes->size()) || !sink.write("\r\n", 2)) {
              return false;
            }
            *sent = composite->index;
            return true;
          }
          sink.done();
          return true;
        },
        [this](bool) { streams.fetch_sub(1); });
  }
};

ControlServer::ControlServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

ControlServer::~ControlServer() { stop(); }

Result<std::unique_ptr<ControlServer>> ControlServer::start(const ControlServerOptions& options,
                                                            ControlHandler& handler) {
  auto impl = std::make_unique<Impl>(options, handler);
  impl->routes();
  const std::string where = "control API " + options.host + ":" + std::to_string(options.port);
  if (options.port == 0) {
    impl->port = impl->server.bind_to_any_port(options.host);
    if (impl->port <= 0) return fail(ErrorCode::kIo, where + ": cannot bind");
  } else {
    if (!impl->server.bind_to_port(options.host, options.port)) {
      return fail(ErrorCode::kIo, where + ": cannot bind (address in use, or not an address of this machine)");
    }
    impl->port = options.port;
  }
  Impl* raw = impl.get();
  impl->thread = std::jthread([raw] { raw->server.listen_after_bind(); });
  // stop() before the listener runs would be lost: wait until it does.
  for (int i = 0; i < 200 && !raw->server.is_running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  logger()->info("control API listening on http://{}:{}/{}", options.host, raw->port,
                 options.token.empty() ? "" : " (token required)");
  return std::unique_ptr<ControlServer>(new ControlServer(std::move(impl)));
}

int ControlServer::port() const { return impl_->port; }

const ControlServerOptions& ControlServer::options() const { return impl_->options; }

void ControlServer::stop() {
  if (!impl_ || impl_->stopping.exchange(true)) return;
  impl_->server.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

}  // namespace omnilux
