// One request to the control API, as bytes off the socket: parsed with the server's
// limits and routed (respond_to_request_bytes). Every input gets one well-formed
// response: a status line with a known code, a Content-Length that is the body's (a
// stream: its header only), and a JSON {"error": ...} body for every error.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "fuzz_input.h"
#include "runtime/control_server.h"

namespace {

using namespace omnilux;

[[noreturn]] void finding(const std::string& what, const std::string& response);

// A handler without a daemon: fixed answers, one small composite.
class FakeHandler : public ControlHandler {
 public:
  FakeHandler() {
    auto c = std::make_shared<Composite>();
    c->image = cv::Mat(4, 6, CV_8UC3, cv::Scalar(10, 20, 30));
    c->index = 1;
    slot_.publish(std::move(c));
  }
  nlohmann::json status() override { return {{"state", "live"}}; }
  std::string metrics() override { return "# TYPE omnilux_up gauge\nomnilux_up 1\n"; }
  nlohmann::json history() override { return {{"interval_s", 1}, {"samples", nlohmann::json::array()}}; }
  nlohmann::json request_rebuild() override { return {{"accepted", true}}; }
  Result<std::vector<std::string>> save_composite() override { return fail(ErrorCode::kNotFound, "no files output"); }
  const CompositeSlot& composites() override { return slot_; }
  Result<MapImage> map_image(MapView view) override {
    if (view != MapView::kFev1) return fail(ErrorCode::kNotFound, "no such image in this map");
    return MapImage{cv::Mat(4, 6, CV_8UC3, cv::Scalar(1, 2, 3)), 1};
  }
  Result<MapProbe> probe(double x, double y) override {
    // The server hands over only finite numbers.
    if (!std::isfinite(x) || !std::isfinite(y)) finding("a probe at a pixel that is not finite", "");
    return MapProbe{ProbePreview{cv::Mat(2, 4, CV_8UC3, cv::Scalar(4, 5, 6)), {0, 0, 0.05}}, 1};
  }

 private:
  CompositeSlot slot_;
};

[[noreturn]] void finding(const std::string& what, const std::string& response) {
  std::fprintf(stderr, "%s in:\n%s\n", what.c_str(), response.substr(0, 2000).c_str());
  std::abort();
}

void check_response(const std::string& response) {
  static const std::set<int> kCodes = {200, 202, 400, 401, 404, 405, 409, 413, 431, 500, 503};
  if (response.rfind("HTTP/1.", 0) != 0 || response.size() < 12) finding("no status line", response);
  const int code = std::atoi(response.substr(9, 3).c_str());
  if (!kCodes.count(code)) finding("an unexpected status " + std::to_string(code), response);
  const std::size_t head_end = response.find("\r\n\r\n");
  if (head_end == std::string::npos) finding("no end of the header", response);
  const std::string head = response.substr(0, head_end + 2);
  const std::string body = response.substr(head_end + 4);
  if (head.find("multipart/x-mixed-replace") != std::string::npos) {
    if (!body.empty()) finding("a stream's header with a body", response);
    return;
  }
  const std::size_t length_at = head.find("\r\nContent-Length: ");
  if (length_at == std::string::npos) finding("no Content-Length", response);
  if (std::strtoull(head.c_str() + length_at + 18, nullptr, 10) != body.size()) finding("a wrong Content-Length", response);
  if (code >= 400) {
    const nlohmann::json error = nlohmann::json::parse(body, nullptr, false);
    if (!error.is_object() || !error.contains("error") || !error["error"].is_string()) {
      finding("an error without a JSON error body", response);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > fuzz::kMaxTextBytes + 1024) return 0;  // a little over the body limit
  static FakeHandler handler;
  // The first byte picks the server's form: with or without images, with or without a
  // token; the rest is the request.
  if (size == 0) return 0;
  ControlServerOptions options;
  options.images = (data[0] & 1) != 0;
  if ((data[0] & 2) != 0) options.token = "fuzz-token";
  const std::string_view raw(reinterpret_cast<const char*>(data) + 1, size - 1);
  check_response(respond_to_request_bytes(raw, handler, options));
  return 0;
}
