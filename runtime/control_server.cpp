#include "runtime/control_server.h"

#include <array>
#include <atomic>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include <boost/asio/dispatch.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/thread_pool.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/http.hpp>
#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "core/enum_names.h"
#include "core/log.h"
#include "runtime/prometheus.h"

namespace omnilux {

namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using error_code = boost::system::error_code;
using Clock = std::chrono::steady_clock;
using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;
using RequestParser = http::request_parser<http::string_body>;

constexpr char kBoundary[] = "omnilux-frame";
// A request line and headers: curl's and browsers' requests take well under a KiB.
constexpr std::uint32_t kHeaderLimit = 8 * 1024;
// A request body: no route reads one; room for a client that sends a little JSON anyway.
constexpr std::uint64_t kBodyLimit = 64 * 1024;
// Threads serving sockets: everything on them is non-blocking, two keep one busy core
// from delaying every connection.
constexpr int kIoThreads = 2;
// Threads calling the handler, which take locks and milliseconds.
constexpr int kWorkThreads = 2;
// Threads encoding images and rendering probes, tens of milliseconds each: apart from
// the handler's, so that consoles loading images do not hold up /status.
constexpr int kImageThreads = 2;
// Connections the kernel queues before they are accepted.
constexpr int kListenBacklog = 128;
// After a refusal, how long the server reads and discards what the client still sends
// before it closes: closing with unread input resets the connection, and the client
// may lose the response.
constexpr std::chrono::milliseconds kLingerTimeout{1000};
// Connections beyond max_connections answered 503 at once (each lingering as above);
// more than these are closed unanswered.
constexpr int kRefusalSlots = 64;
// After a failed accept (out of descriptors), the pause before the next: no busy loop.
constexpr std::chrono::milliseconds kAcceptRetry{100};
// Discarded input read per call while lingering.
constexpr std::size_t kDrainChunk = 4096;

std::shared_ptr<spdlog::logger> logger() {
  static const auto log = module_logger("http");
  return log;
}

enum class Reject : std::size_t {
  kHeaderTimeout,
  kBodyTimeout,
  kHeaderTooLarge,
  kBodyTooLarge,
  kMalformed,
  kUnauthorized,
  kTooManyConnections,
  kTooManyStreams,
  kWriteTimeout,
  kCount
};
constexpr std::size_t kRejectCount = static_cast<std::size_t>(Reject::kCount);
// The reason label of omnilux_http_rejected_total, in the order of Reject.
constexpr std::array<const char*, kRejectCount> kRejectLabels = {
    "header_timeout", "body_timeout",         "header_too_large", "body_too_large", "malformed",
    "unauthorized",   "too_many_connections", "too_many_streams", "write_timeout"};

Response json_response(http::status status, const nlohmann::json& body, unsigned version = 11) {
  Response res(status, version);
  res.set(http::field::content_type, "application/json");
  // Replacing invalid UTF-8 (a path echoed in an error may hold any bytes) rather than throwing.
  res.body() = body.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  return res;
}

Response error_response(http::status status, const std::string& message, unsigned version = 11) {
  return json_response(status, {{"error", message}}, version);
}

std::string_view sv(beast::string_view s) { return {s.data(), s.size()}; }

std::string ms_text(std::chrono::milliseconds ms) { return std::to_string(ms.count()) + " ms"; }

void set_limits(RequestParser& parser) {
  parser.header_limit(kHeaderLimit);
  parser.body_limit(kBodyLimit);
}

// What a refused request gets.
struct Refusal {
  http::status status;
  Reject reason;
  std::string message;
};

bool is_http_error(const error_code& ec) { return ec.category() == http::make_error_code(http::error::bad_method).category(); }

// The refusal for a parser's error; none for a connection's failure or a client that
// closed, which get no answer.
std::optional<Refusal> refusal_for(const error_code& ec) {
  if (ec == http::error::header_limit) {
    return Refusal{http::status::request_header_fields_too_large, Reject::kHeaderTooLarge,
                   "request header over " + std::to_string(kHeaderLimit) + " bytes"};
  }
  if (ec == http::error::body_limit) {
    return Refusal{http::status::payload_too_large, Reject::kBodyTooLarge,
                   "request body over " + std::to_string(kBodyLimit) + " bytes"};
  }
  if (ec == http::error::end_of_stream || ec == http::error::partial_message || !is_http_error(ec)) return std::nullopt;
  return Refusal{http::status::bad_request, Reject::kMalformed, "malformed request: " + ec.message()};
}

// What /stream.mjpg?layer= shows: the composites, the viewport's frames they were made
// from, or one of the map's layers (a still, sent again when the map changes).
enum class StreamLayer : std::size_t { kComposite, kRaw, kCoverage, kShadow, kCount };
inline constexpr EnumNames<StreamLayer, 4> kStreamLayerNames{{{StreamLayer::kComposite, "composite"},
                                                              {StreamLayer::kRaw, "raw"},
                                                              {StreamLayer::kCoverage, "coverage"},
                                                              {StreamLayer::kShadow, "shadow"}}};

// The JPEG of the newest image of one stream layer, encoded once however many clients
// stream it. `key` names the image: the composite's index, or the map's generation.
class JpegCache {
 public:
  explicit JpegCache(int quality) : quality_(quality) {}
  std::shared_ptr<const std::vector<uchar>> encode(const cv::Mat& image, std::uint64_t key) {
    std::lock_guard lock(mutex_);
    if (bytes_ && key_ == key) return bytes_;
    auto bytes = std::make_shared<std::vector<uchar>>();
    cv::imencode(".jpg", image, *bytes, {cv::IMWRITE_JPEG_QUALITY, quality_});
    bytes_ = std::move(bytes);
    key_ = key;
    return bytes_;
  }

 private:
  std::mutex mutex_;
  int quality_;
  std::uint64_t key_ = 0;
  std::shared_ptr<const std::vector<uchar>> bytes_;
};

// The server's counters in the Prometheus text format.
std::string server_metrics(const ControlServerStats& s) {
  PrometheusWriter w;
  w.counter("http_requests_total", "Control API requests read whole and answered.", static_cast<double>(s.requests));
  w.gauge("http_open_connections", "Control API connections being served.", static_cast<double>(s.open_connections));
  w.family("http_rejected_total", "counter", "Control API requests and connections refused or dropped, by reason.");
  const std::array<std::uint64_t, kRejectCount> values = {
      s.header_timeout, s.body_timeout,         s.header_too_large, s.body_too_large, s.malformed,
      s.unauthorized,   s.too_many_connections, s.too_many_streams, s.write_timeout};
  for (std::size_t i = 0; i < kRejectCount; ++i) w.sample(static_cast<double>(values[i]), {{"reason", kRejectLabels[i]}});
  return w.text();
}

// A routed request: the response, or for a stream its header (the parts follow).
struct Routed {
  Response res;
  bool stream = false;
  StreamLayer layer = StreamLayer::kComposite;  // of a stream
  std::optional<Reject> rejected;
};

// What a route needs besides the request: the server's handler, options and counters,
// the gate that lets one probe render at a time, and the map images' PNG.
class MapPngCache;

struct RouteContext {
  ControlHandler& handler;
  const ControlServerOptions& options;
  ControlServerStats stats;
  std::mutex& probe_gate;
  MapPngCache& map_png;
};

// The value of `name` in the target's query ("?a=1&b=2"); none when it is absent.
// Values are taken as they are (no percent-decoding: every parameter is a number or a
// plain name).
std::optional<std::string_view> query_value(std::string_view target, std::string_view name) {
  const std::size_t q = target.find('?');
  if (q == std::string_view::npos) return std::nullopt;
  std::string_view rest = target.substr(q + 1);
  while (!rest.empty()) {
    const std::size_t amp = rest.find('&');
    const std::string_view pair = rest.substr(0, amp);
    const std::size_t eq = pair.find('=');
    if (pair.substr(0, eq) == name) return eq == std::string_view::npos ? std::string_view() : pair.substr(eq + 1);
    if (amp == std::string_view::npos) break;
    rest = rest.substr(amp + 1);
  }
  return std::nullopt;
}

// The query's number `name`, finite; else the reason, naming the endpoint and the parameter.
Result<double> query_number(std::string_view target, std::string_view path, std::string_view name) {
  const std::string where = std::string(path) + ": " + std::string(name);
  const std::optional<std::string_view> text = query_value(target, name);
  if (!text) return fail(ErrorCode::kInvalidArgument, where + " is missing (" + std::string(path) + "?x=X&y=Y)");
  double value = 0;
  const auto [end, ec] = std::from_chars(text->data(), text->data() + text->size(), value);
  if (ec != std::errc() || end != text->data() + text->size() || !std::isfinite(value)) {
    return fail(ErrorCode::kInvalidArgument, where + " must be a finite number, is \"" + std::string(*text) + "\"");
  }
  return value;
}

constexpr std::string_view kMapPrefix = "/map/";
constexpr std::string_view kPngSuffix = ".png";

bool map_path(std::string_view path) {
  return path.size() > kMapPrefix.size() + kPngSuffix.size() && path.starts_with(kMapPrefix) &&
         path.ends_with(kPngSuffix);
}

// Whether a request's target is one the image threads answer (an encoding or a render).
bool image_target(std::string_view target) {
  const std::string_view path = target.substr(0, target.find('?'));
  return map_path(path) || path == "/probe.png" || path == "/snapshot.png";
}

// PNG for people, fast: zlib's fastest level (a map image encodes in a fraction of the
// default's time, a little larger).
const std::vector<int> kPngParams = {cv::IMWRITE_PNG_COMPRESSION, 1};

// A PNG response, with a header saying what it is of.
Response png_bytes_response(const std::vector<uchar>& png, std::string_view header, const std::string& value,
                            unsigned version) {
  Response res(http::status::ok, version);
  res.set(http::field::content_type, "image/png");
  res.set(http::field::cache_control, "no-store");
  res.set(beast::string_view(header.data(), header.size()), value);
  res.body().assign(reinterpret_cast<const char*>(png.data()), png.size());
  return res;
}

Response png_response(const cv::Mat& image, std::string_view header, const std::string& value, unsigned version) {
  std::vector<uchar> png;
  if (!cv::imencode(".png", image, png, kPngParams)) {
    return error_response(http::status::internal_server_error, "PNG encoding failed", version);
  }
  return png_bytes_response(png, header, value, version);
}

// The PNG of each map view, encoded once per map generation however many consoles load
// it (a console loads all of them whenever the map changes).
class MapPngCache {
 public:
  // The PNG of `image`, the view `view` of its generation; null when encoding fails.
  std::shared_ptr<const std::vector<uchar>> encode(MapView view, const MapImage& image) {
    Entry& e = entries_[static_cast<std::size_t>(view)];
    std::lock_guard lock(e.mutex);  // a second console waits for the first's encoding
    if (e.bytes && e.generation == image.generation) return e.bytes;
    auto bytes = std::make_shared<std::vector<uchar>>();
    if (!cv::imencode(".png", image.image, *bytes, kPngParams)) return nullptr;
    e.bytes = std::move(bytes);
    e.generation = image.generation;
    return e.bytes;
  }

 private:
  struct Entry {
    std::mutex mutex;
    std::uint64_t generation = 0;
    std::shared_ptr<const std::vector<uchar>> bytes;
  };
  std::array<Entry, kMapViewNames.size()> entries_;
};

// The status a handler's failure is answered with.
http::status status_of(ErrorCode code) {
  switch (code) {
    case ErrorCode::kNotFound: return http::status::not_found;
    case ErrorCode::kInvalidArgument:
    case ErrorCode::kInvalidInput: return http::status::bad_request;
    case ErrorCode::kUnsupported: return http::status::not_implemented;
    default: return http::status::internal_server_error;
  }
}

// The console's files: a plain name of web_dir (no folder, no dot file), at most this big.
constexpr std::uintmax_t kConsoleFileLimit = 1 << 20;
constexpr std::string_view kConsolePrefix = "/console/";

bool console_path(std::string_view path) { return path.substr(0, kConsolePrefix.size()) == kConsolePrefix; }

std::string_view content_type_of(const std::filesystem::path& file) {
  const std::string ext = file.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".png") return "image/png";
  if (ext == ".svg") return "image/svg+xml";
  return "application/octet-stream";
}

// web_dir's file `name`, or none: a name that is not a plain file name of that folder,
// or a file that is missing, unreadable or over kConsoleFileLimit.
std::optional<std::string> console_file(const std::filesystem::path& web_dir, std::string_view name) {
  if (web_dir.empty() || name.empty() || name.front() == '.' ||
      name.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789._-") != std::string_view::npos) {
    return std::nullopt;
  }
  const std::filesystem::path file = web_dir / std::string(name);
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec) || std::filesystem::file_size(file, ec) > kConsoleFileLimit || ec) {
    return std::nullopt;
  }
  std::ifstream in(file, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  if (!in && !in.eof()) return std::nullopt;
  return bytes.str();
}

// The console's page or one of its files, if the console has it.
std::optional<Response> console_response(std::string_view path, const ControlServerOptions& options, unsigned version) {
  const std::string_view name = path == "/" ? std::string_view("index.html") : path.substr(kConsolePrefix.size());
  std::optional<std::string> bytes = console_file(options.web_dir, name);
  if (!bytes) return std::nullopt;
  Response res(http::status::ok, version);
  res.set(http::field::content_type, std::string(content_type_of(std::string(name))));
  res.set(http::field::cache_control, "no-cache");
  res.body() = std::move(*bytes);
  return res;
}

// The method a path takes; none for an unknown path.
std::optional<http::verb> method_of(std::string_view path, bool images) {
  if (path == "/" || path == "/api" || path == "/status" || path == "/history.json" || path == "/metrics" ||
      path == "/probe.png" || console_path(path) || map_path(path)) {
    return http::verb::get;
  }
  if (path == "/rebuild" || path == "/save") return http::verb::post;
  if (images && (path == "/snapshot.png" || path == "/stream.mjpg")) return http::verb::get;
  return std::nullopt;
}

Response snapshot(ControlHandler& handler, unsigned version) {
  const auto composite = handler.composites().latest();
  if (!composite) return error_response(http::status::service_unavailable, "no composite yet", version);
  return png_response(composite->image, "X-Omnilux-Composite", std::to_string(composite->index), version);
}

Response map_image(ControlHandler& handler, MapPngCache& cache, std::string_view path, unsigned version) {
  const std::string_view name = path.substr(kMapPrefix.size(), path.size() - kMapPrefix.size() - kPngSuffix.size());
  const std::optional<MapView> view = value_of(kMapViewNames, name);
  if (!view) {
    return error_response(http::status::not_found,
                          "no such map image: " + std::string(name) + " (one of " + joined_names(kMapViewNames) + ")",
                          version);
  }
  Result<MapImage> image = handler.map_image(*view);
  if (!image) return error_response(status_of(image.error().code), image.error().message, version);
  const std::shared_ptr<const std::vector<uchar>> png = cache.encode(*view, *image);
  if (!png) return error_response(http::status::internal_server_error, "PNG encoding failed", version);
  return png_bytes_response(*png, "X-Omnilux-Map-Generation", std::to_string(image->generation), version);
}

Response probe(const Request& req, std::string_view path, ControlHandler& handler, std::mutex& gate) {
  const unsigned v = req.version();
  const std::string_view target = sv(req.target());
  const Result<double> x = query_number(target, path, "x");
  if (!x) return error_response(http::status::bad_request, x.error().message, v);
  const Result<double> y = query_number(target, path, "y");
  if (!y) return error_response(http::status::bad_request, y.error().message, v);
  // A probe renders for tens of milliseconds on a thread the other requests share.
  std::unique_lock lock(gate, std::try_to_lock);
  if (!lock) return error_response(http::status::service_unavailable, "a probe is being rendered: try again", v);
  Result<MapProbe> probe = handler.probe(*x, *y);
  if (!probe) return error_response(status_of(probe.error().code), probe.error().message, v);
  const auto& at = probe->probe.at_m;
  Response res = png_response(probe->probe.image, "X-Omnilux-Probe-At", fmt::format("{:.4f},{:.4f},{:.4f}", at[0], at[1], at[2]), v);
  res.set("X-Omnilux-Map-Generation", std::to_string(probe->generation));
  return res;
}

Routed route_known(const Request& req, std::string_view path, RouteContext& context) {
  ControlHandler& handler = context.handler;
  const ControlServerOptions& options = context.options;
  const unsigned v = req.version();
  Routed out;
  if (path == "/" || path == "/api") {
    nlohmann::json endpoints = {"GET /api", "GET /status", "GET /history.json", "GET /metrics", "GET /map/VIEW.png",
                                "GET /probe.png?x=X&y=Y", "POST /rebuild", "POST /save"};
    if (!options.web_dir.empty()) endpoints.push_back("GET /console/FILE");
    if (options.images) {
      endpoints.push_back("GET /snapshot.png");
      endpoints.push_back("GET /stream.mjpg?layer=L");
    }
    out.res = json_response(http::status::ok, {{"service", "omnilux"}, {"endpoints", endpoints}}, v);
  } else if (path == "/status") {
    out.res = json_response(http::status::ok, handler.status(), v);
  } else if (path == "/history.json") {
    out.res = json_response(http::status::ok, handler.history(), v);
  } else if (path == "/metrics") {
    out.res = Response(http::status::ok, v);
    out.res.set(http::field::content_type, "text/plain; version=0.0.4; charset=utf-8");
    out.res.body() = handler.metrics() + server_metrics(context.stats);
  } else if (path == "/rebuild") {
    out.res = json_response(http::status::accepted, handler.request_rebuild(), v);
  } else if (path == "/save") {
    Result<std::vector<std::string>> files = handler.save_composite();
    if (!files) {
      out.res = error_response(files.error().code == ErrorCode::kNotFound ? http::status::conflict
                                                                          : http::status::internal_server_error,
                               files.error().message, v);
    } else {
      out.res = json_response(http::status::ok, {{"files", *files}}, v);
    }
  } else if (map_path(path)) {
    out.res = map_image(handler, context.map_png, path, v);
  } else if (path == "/probe.png") {
    out.res = probe(req, path, handler, context.probe_gate);
  } else if (path == "/snapshot.png") {
    out.res = snapshot(handler, v);
  } else {  // /stream.mjpg: the parts follow, until the connection closes
    const std::string_view name = query_value(sv(req.target()), "layer").value_or("composite");
    const std::optional<StreamLayer> layer = value_of(kStreamLayerNames, name);
    if (!layer) {
      out.res = error_response(http::status::bad_request, "/stream.mjpg: layer must be one of " +
                                                              joined_names(kStreamLayerNames) + ", is \"" +
                                                              std::string(name) + "\"", v);
      return out;
    }
    out.layer = *layer;
    out.stream = true;
    out.res = Response(http::status::ok, v);
    out.res.set(http::field::content_type, std::string("multipart/x-mixed-replace; boundary=") + kBoundary);
    out.res.set(http::field::cache_control, "no-store");
    out.res.keep_alive(false);
  }
  return out;
}

// Answers one whole request: authentication, then the route. Never throws: a handler's
// exception is a 500 with its message.
Routed route(const Request& req, RouteContext& context) {
  const ControlServerOptions& options = context.options;
  const unsigned v = req.version();
  const std::string_view target = sv(req.target());
  const std::string_view path = target.substr(0, target.find('?'));
  Routed out;
  // The console's page and files need no token (the page asks for it); a missing file
  // is a 404, and "/" without a console lists the endpoints as /api does.
  if (req.method() == http::verb::get && (path == "/" || console_path(path))) {
    if (std::optional<Response> page = console_response(path, options, v)) {
      out.res = std::move(*page);
      return out;
    }
    if (console_path(path)) {
      out.res = error_response(http::status::not_found, "no such console file: " + std::string(path), v);
      return out;
    }
  }
  if (!options.token.empty() && !bearer_token_matches(std::string(sv(req[http::field::authorization])), options.token)) {
    out.res = error_response(http::status::unauthorized,
                             "this control API needs \"Authorization: Bearer TOKEN\" with the configured http_token", v);
    out.res.set(http::field::www_authenticate, "Bearer realm=\"omnilux\"");
    out.rejected = Reject::kUnauthorized;
  } else if (const auto method = method_of(path, options.images); !method) {
    out.res = error_response(http::status::not_found, "no such endpoint: " + std::string(path), v);
  } else if (req.method() != *method) {
    out.res = error_response(http::status::method_not_allowed,
                             std::string(path) + " takes " + std::string(sv(http::to_string(*method))), v);
    out.res.set(http::field::allow, http::to_string(*method));
  } else {
    try {
      out = route_known(req, path, context);
    } catch (const std::exception& e) {
      logger()->error("{} {}: {}", std::string(sv(req.method_string())), std::string(path), e.what());
      out.res = error_response(http::status::internal_server_error, e.what(), v);
    } catch (...) {
      logger()->error("{} {}: unknown error", std::string(sv(req.method_string())), std::string(path));
      out.res = error_response(http::status::internal_server_error, "unknown error", v);
    }
  }
  logger()->debug("{} {} -> {}", std::string(sv(req.method_string())), std::string(path), out.res.result_int());
  return out;
}

template <class Message>
std::string serialized(const Message& message) {
  std::ostringstream os;
  os << message;
  return os.str();
}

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

std::string respond_to_request_bytes(std::string_view raw, ControlHandler& handler,
                                     const ControlServerOptions& options) {
  RequestParser parser;
  set_limits(parser);
  parser.eager(true);
  error_code ec;
  std::size_t used = 0;
  bool incomplete = false;
  while (!parser.is_done()) {
    const std::size_t n = parser.put(asio::buffer(raw.data() + used, raw.size() - used), ec);
    used += n;
    if (ec == http::error::need_more) ec = {};
    if (ec) break;
    // The parser takes a header only whole: no progress means the input ends inside it.
    if (!parser.is_done() && (n == 0 || used == raw.size())) {
      incomplete = true;
      break;
    }
  }
  Response res;
  if (!ec && !incomplete) {
    std::mutex probe_gate;
    MapPngCache map_png;
    RouteContext context{handler, options, ControlServerStats{}, probe_gate, map_png};
    Routed routed = route(parser.get(), context);
    if (routed.stream) return serialized(routed.res.base());
    res = std::move(routed.res);
    res.keep_alive(parser.get().keep_alive());
  } else {
    const std::optional<Refusal> refusal = ec ? refusal_for(ec) : std::nullopt;
    res = error_response(refusal ? refusal->status : http::status::bad_request,
                         refusal ? refusal->message
                         : ec    ? "malformed request: " + ec.message()
                                 : std::string("incomplete request"));
    res.keep_alive(false);  // the server closes after a refusal
  }
  res.prepare_payload();
  return serialized(res);
}

struct ControlServer::Impl {
  ControlServerOptions options;
  ControlHandler& handler;
  std::array<JpegCache, static_cast<std::size_t>(StreamLayer::kCount)> jpeg;
  std::mutex probe_gate;
  MapPngCache map_png;
  int port = 0;
  std::atomic<bool> stopping{false};
  std::atomic<int> open{0};       // serving sessions
  std::atomic<int> refusing{0};   // sessions answering 503 at accept
  std::atomic<int> streams{0};
  std::atomic<std::uint64_t> requests{0};
  std::array<std::atomic<std::uint64_t>, kRejectCount> rejected{};

  // Destroyed in stop(), the pools before the context their sessions' sockets live on.
  std::optional<asio::io_context> io;
  std::optional<tcp::acceptor> acceptor;
  std::optional<asio::steady_timer> accept_retry;
  std::optional<asio::thread_pool> work;
  std::optional<asio::thread_pool> images;
  std::vector<std::thread> threads;
  bool accept_failing = false;

  Impl(ControlServerOptions o, ControlHandler& h)
      : options(std::move(o)), handler(h),
        jpeg{JpegCache(options.jpeg_quality), JpegCache(options.jpeg_quality), JpegCache(options.jpeg_quality),
             JpegCache(options.jpeg_quality)} {
    io.emplace(kIoThreads);
    acceptor.emplace(*io);
    accept_retry.emplace(*io);
    work.emplace(kWorkThreads);
    images.emplace(kImageThreads);
  }

  void count(Reject reason) { ++rejected[static_cast<std::size_t>(reason)]; }

  ControlServerStats stats() const {
    auto get = [&](Reject r) { return rejected[static_cast<std::size_t>(r)].load(); };
    ControlServerStats s;
    s.requests = requests.load();
    s.open_connections = static_cast<std::uint64_t>(std::max(0, open.load()));
    s.header_timeout = get(Reject::kHeaderTimeout);
    s.body_timeout = get(Reject::kBodyTimeout);
    s.header_too_large = get(Reject::kHeaderTooLarge);
    s.body_too_large = get(Reject::kBodyTooLarge);
    s.malformed = get(Reject::kMalformed);
    s.unauthorized = get(Reject::kUnauthorized);
    s.too_many_connections = get(Reject::kTooManyConnections);
    s.too_many_streams = get(Reject::kTooManyStreams);
    s.write_timeout = get(Reject::kWriteTimeout);
    return s;
  }

  void accept();
  void admit(tcp::socket socket);
};

namespace {

// One connection. Every operation runs on the socket's strand; a pending operation or
// a task on the work pool holds the session. One deadline timer bounds whatever the
// session waits for (the next request, its header, its body, a write): when it fires,
// the socket's operations are cancelled and the session refuses or closes.
class Session : public std::enable_shared_from_this<Session> {
 public:
  enum class Kind { kServe, kRefuse };

  Session(ControlServer::Impl& server, tcp::socket socket, Kind kind)
      : server_(server), socket_(std::move(socket)), deadline_(socket_.get_executor()),
        pace_(socket_.get_executor()), kind_(kind) {
    ++(kind_ == Kind::kServe ? server_.open : server_.refusing);
  }

  ~Session() {
    --(kind_ == Kind::kServe ? server_.open : server_.refusing);
    if (streaming_) --server_.streams;
  }

  void start() {
    asio::dispatch(socket_.get_executor(), [self = shared_from_this()] {
      if (self->kind_ == Kind::kRefuse) {
        self->refuse({http::status::service_unavailable, Reject::kTooManyConnections,
                      "too many open connections (" + std::to_string(self->server_.options.max_connections) + ")"});
      } else {
        self->read_request();
      }
    });
  }

 private:
  void arm(std::chrono::milliseconds timeout) {
    timed_out_ = false;
    deadline_.expires_after(timeout);
    deadline_.async_wait([self = shared_from_this()](error_code ec) {
      // A wait that completed as the timer was set again belongs to the earlier deadline.
      if (ec || self->deadline_.expiry() > Clock::now()) return;
      self->timed_out_ = true;
      error_code ignored;
      self->socket_.cancel(ignored);
    });
  }

  void disarm() { deadline_.cancel(); }

  void read_request() {
    parser_.emplace();
    set_limits(*parser_);
    if (requests_ == 0 || buffer_.size() > 0) {
      read_header();
      return;
    }
    // Kept alive: wait for the next request's first byte within the idle timeout.
    arm(server_.options.idle_timeout);
    socket_.async_wait(tcp::socket::wait_read, [self = shared_from_this()](error_code ec) {
      if (ec || self->timed_out_) return self->close();
      self->read_header();
    });
  }

  void read_header() {
    arm(server_.options.header_timeout);
    http::async_read_header(socket_, buffer_, *parser_, [self = shared_from_this()](error_code ec, std::size_t) {
      if (self->timed_out_) {
        return self->refuse({http::status::request_timeout, Reject::kHeaderTimeout,
                             "request header not complete within " + ms_text(self->server_.options.header_timeout)});
      }
      if (ec) return self->refuse_or_close(ec);
      if (self->parser_->is_done()) return self->dispatch_request();
      self->arm(self->server_.options.body_timeout);
      http::async_read(self->socket_, self->buffer_, *self->parser_,
                       [self](error_code body_ec, std::size_t) {
                         if (self->timed_out_) {
                           return self->refuse({http::status::request_timeout, Reject::kBodyTimeout,
                                                "request body not complete within " +
                                                    ms_text(self->server_.options.body_timeout)});
                         }
                         if (body_ec) return self->refuse_or_close(body_ec);
                         self->dispatch_request();
                       });
    });
  }

  // The handler's calls off the IO threads; the answer back on the strand.
  void dispatch_request() {
    disarm();
    ++requests_;
    ++server_.requests;
    auto request = std::make_shared<Request>(parser_->release());
    keep_alive_ = request->keep_alive();
    asio::thread_pool& pool = image_target(sv(request->target())) ? *server_.images : *server_.work;
    asio::post(pool, [self = shared_from_this(), request] {
      RouteContext context{self->server_.handler, self->server_.options, self->server_.stats(),
                           self->server_.probe_gate, self->server_.map_png};
      auto routed = std::make_shared<Routed>(route(*request, context));
      asio::post(self->socket_.get_executor(), [self, routed] { self->answer(std::move(*routed)); });
    });
  }

  void answer(Routed routed) {
    if (routed.rejected) server_.count(*routed.rejected);
    if (!routed.stream) return write(std::move(routed.res), !keep_alive_ || server_.stopping);
    if (server_.streams.fetch_add(1) >= server_.options.max_streams) {
      --server_.streams;
      return refuse({http::status::service_unavailable, Reject::kTooManyStreams,
                     "too many open streams (" + std::to_string(server_.options.max_streams) + ")"});
    }
    streaming_ = true;
    layer_ = routed.layer;
    stream_head_ = serialized(routed.res.base());
    arm(server_.options.write_timeout);
    asio::async_write(socket_, asio::buffer(stream_head_), [self = shared_from_this()](error_code ec, std::size_t) {
      if (!self->written(ec)) return;
      // A client that closes is seen at once, not at the next part (which may never come).
      self->drain();
      self->next_part_ = Clock::now();
      self->wait_for_part();
    });
  }

  // After a write: true when it went through; otherwise the connection is closed (and a
  // client that stopped reading counted).
  bool written(const error_code& ec) {
    disarm();
    if (timed_out_) {
      server_.count(Reject::kWriteTimeout);
      logger()->debug("a client stopped reading for {}: dropped", ms_text(server_.options.write_timeout));
    }
    if (timed_out_ || ec) {
      close();
      return false;
    }
    return true;
  }

  void write(Response res, bool then_close) {
    res.keep_alive(!then_close);
    res.prepare_payload();
    response_ = std::make_shared<Response>(std::move(res));
    arm(server_.options.write_timeout);
    http::async_write(socket_, *response_, [self = shared_from_this(), then_close](error_code ec, std::size_t) {
      self->response_.reset();
      if (!self->written(ec)) return;
      if (then_close) return self->linger();
      self->read_request();
    });
  }

  void refuse(const Refusal& refusal) {
    server_.count(refusal.reason);
    logger()->debug("refused: {} {}", static_cast<int>(refusal.status), refusal.message);
    write(error_response(refusal.status, refusal.message), true);
  }

  void refuse_or_close(const error_code& ec) {
    if (const std::optional<Refusal> refusal = refusal_for(ec)) return refuse(*refusal);
    close();
  }

  // The newest image of the stream's layer and its key (a composite's index, a map's
  // generation); an empty image when there is none yet.
  std::pair<cv::Mat, std::uint64_t> newest_image() const {
    if (layer_ == StreamLayer::kComposite || layer_ == StreamLayer::kRaw) {
      const auto composite = server_.handler.composites().latest();
      if (!composite) return {};
      return {layer_ == StreamLayer::kRaw ? composite->raw : composite->image, composite->index};
    }
    Result<MapImage> image =
        server_.handler.map_image(layer_ == StreamLayer::kCoverage ? MapView::kCoverage : MapView::kShadow);
    if (!image) return {};
    return {std::move(image->image), image->generation};
  }

  // Stream parts: at most one a period, each the newest image once it is newer than the
  // last one sent.
  void wait_for_part() {
    pace_.expires_at(next_part_);
    pace_.async_wait([self = shared_from_this()](error_code ec) {
      if (ec || self->server_.stopping) return self->close();
      // Not a structured binding: clang before 16 cannot capture one.
      std::pair<cv::Mat, std::uint64_t> newest = self->newest_image();
      cv::Mat image = std::move(newest.first);
      const std::uint64_t key = newest.second;
      if (image.empty() || key <= self->sent_) {
        self->next_part_ = Clock::now() + self->period();
        return self->wait_for_part();
      }
      asio::post(*self->server_.images, [self, image = std::move(image), key] {
        auto jpeg = self->server_.jpeg[static_cast<std::size_t>(self->layer_)].encode(image, key);
        asio::post(self->socket_.get_executor(), [self, jpeg, key] { self->write_part(std::move(jpeg), key); });
      });
    });
  }

  void write_part(std::shared_ptr<const std::vector<uchar>> jpeg, std::uint64_t index) {
    part_head_ = std::string("--") + kBoundary + "\r\nContent-Type: image/jpeg\r\nContent-Length: " +
                 std::to_string(jpeg->size()) + "\r\n\r\n";
    static constexpr char kPartEnd[] = "\r\n";
    const std::array<asio::const_buffer, 3> part = {asio::buffer(part_head_), asio::buffer(*jpeg),
                                                    asio::buffer(kPartEnd, 2)};
    arm(server_.options.write_timeout);
    asio::async_write(socket_, part, [self = shared_from_this(), jpeg, index](error_code ec, std::size_t) {
      if (!self->written(ec)) return;
      self->sent_ = index;
      self->next_part_ = std::max(self->next_part_ + self->period(), Clock::now());
      self->wait_for_part();
    });
  }

  Clock::duration period() const {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / server_.options.stream_fps));
  }

  // Half-closes, then discards what the client still sends until it closes too or
  // kLingerTimeout passes, so that the response reaches it.
  void linger() {
    error_code ignored;
    socket_.shutdown(tcp::socket::shutdown_send, ignored);
    arm(kLingerTimeout);
    drain();
  }

  void drain() {
    socket_.async_read_some(asio::buffer(drain_), [self = shared_from_this()](error_code ec, std::size_t) {
      if (ec || self->timed_out_) return self->close();
      self->drain();
    });
  }

  void close() {
    disarm();
    pace_.cancel();
    error_code ignored;
    socket_.close(ignored);
  }

  ControlServer::Impl& server_;
  tcp::socket socket_;
  asio::steady_timer deadline_;
  asio::steady_timer pace_;
  const Kind kind_;
  bool timed_out_ = false;
  beast::flat_buffer buffer_;
  std::optional<RequestParser> parser_;
  std::uint64_t requests_ = 0;
  bool keep_alive_ = false;
  std::shared_ptr<Response> response_;  // the response being written
  bool streaming_ = false;
  StreamLayer layer_ = StreamLayer::kComposite;
  std::string stream_head_;
  std::string part_head_;
  Clock::time_point next_part_;
  std::uint64_t sent_ = 0;
  std::array<char, kDrainChunk> drain_{};
};

}  // namespace

void ControlServer::Impl::accept() {
  acceptor->async_accept(asio::make_strand(*io), [this](error_code ec, tcp::socket socket) {
    if (stopping || ec == asio::error::operation_aborted) return;
    if (ec) {
      // Out of descriptors, most likely: try again shortly rather than spin.
      if (!accept_failing) logger()->warn("control API: cannot accept connections: {}", ec.message());
      accept_failing = true;
      accept_retry->expires_after(kAcceptRetry);
      accept_retry->async_wait([this](error_code wait_ec) {
        if (!wait_ec) accept();
      });
      return;
    }
    accept_failing = false;
    admit(std::move(socket));
    accept();
  });
}

// Runs on the acceptor's handler, one at a time: the count cannot grow meanwhile.
void ControlServer::Impl::admit(tcp::socket socket) {
  error_code ignored;
  socket.set_option(tcp::no_delay(true), ignored);
  if (open.load() < options.max_connections) {
    std::make_shared<Session>(*this, std::move(socket), Session::Kind::kServe)->start();
  } else if (refusing.load() < kRefusalSlots) {
    std::make_shared<Session>(*this, std::move(socket), Session::Kind::kRefuse)->start();
  } else {
    count(Reject::kTooManyConnections);
    socket.close(ignored);
  }
}

ControlServer::ControlServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

ControlServer::~ControlServer() { stop(); }

Result<std::unique_ptr<ControlServer>> ControlServer::start(const ControlServerOptions& options,
                                                            ControlHandler& handler) {
  const std::string where = "control API " + options.host + ":" + std::to_string(options.port);
  using std::chrono::milliseconds;
  for (const auto& [name, value] : {std::pair{"header_timeout", options.header_timeout},
                                    std::pair{"body_timeout", options.body_timeout},
                                    std::pair{"idle_timeout", options.idle_timeout},
                                    std::pair{"write_timeout", options.write_timeout}}) {
    if (value <= milliseconds::zero()) return fail(ErrorCode::kInvalidInput, where + ": " + name + " must be positive");
  }
  if (options.max_connections < 1 || options.max_streams < 0 || !(options.stream_fps > 0)) {
    return fail(ErrorCode::kInvalidInput, where + ": max_connections >= 1, max_streams >= 0 and stream_fps > 0 needed");
  }
  if (options.port < 0 || options.port > 65535) return fail(ErrorCode::kInvalidInput, where + ": port not in 0..65535");

  auto impl = std::make_unique<Impl>(options, handler);
  error_code ec;
  tcp::endpoint endpoint;
  const asio::ip::address address = asio::ip::make_address(options.host, ec);
  if (!ec) {
    endpoint = tcp::endpoint(address, static_cast<unsigned short>(options.port));
  } else {
    tcp::resolver resolver(*impl->io);
    const auto found = resolver.resolve(options.host, std::to_string(options.port),
                                        tcp::resolver::passive | tcp::resolver::numeric_service, ec);
    if (ec || found.empty()) return fail(ErrorCode::kIo, where + ": cannot resolve the host: " + ec.message());
    endpoint = found.begin()->endpoint();
  }
  tcp::acceptor& acceptor = *impl->acceptor;
  // SO_REUSEADDR lets a restart bind past the last run's TIME_WAIT connections; it never
  // lets a second server share the port (SO_REUSEPORT would, and is not set).
  if (acceptor.open(endpoint.protocol(), ec) || acceptor.set_option(tcp::acceptor::reuse_address(true), ec) ||
      acceptor.bind(endpoint, ec) || acceptor.listen(kListenBacklog, ec)) {
    return fail(ErrorCode::kIo,
                where + ": cannot bind (address in use, or not an address of this machine): " + ec.message());
  }
  impl->port = acceptor.local_endpoint(ec).port();
  impl->accept();
  Impl* raw = impl.get();
  for (int i = 0; i < kIoThreads; ++i) {
    impl->threads.emplace_back([raw] {
      // A handler's exception ends that handler, never the server.
      for (;;) {
        try {
          raw->io->run();
          return;
        } catch (const std::exception& e) {
          logger()->error("control API: {}", e.what());
        }
      }
    });
  }
  logger()->info("control API listening on http://{}:{}/{}", options.host, raw->port,
                 options.token.empty() ? "" : " (token required)");
  return std::unique_ptr<ControlServer>(new ControlServer(std::move(impl)));
}

int ControlServer::port() const { return impl_->port; }

const ControlServerOptions& ControlServer::options() const { return impl_->options; }

ControlServerStats ControlServer::stats() const { return impl_->stats(); }

void ControlServer::stop() {
  if (!impl_ || impl_->stopping.exchange(true)) return;
  Impl& s = *impl_;
  s.io->stop();
  for (std::thread& t : s.threads) t.join();
  s.threads.clear();
  // Single-threaded from here: the handler calls under way end, then destroying the
  // pools and the context destroys every session their queues held, closing its socket.
  s.accept_retry.reset();
  s.acceptor.reset();
  for (std::optional<asio::thread_pool>* pool : {&s.work, &s.images}) {
    (*pool)->stop();
    (*pool)->join();
    pool->reset();
  }
  s.io.reset();
}

}  // namespace omnilux
