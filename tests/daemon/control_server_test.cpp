#include "runtime/control_server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <optional>
#include <string_view>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <httplib.h>
#include <opencv2/imgcodecs.hpp>

namespace omnilux {
namespace {

using namespace std::chrono_literals;

// The longest a test waits for something the server owes (an answer, a close, a
// counter): reached only when the test fails, so generous for a loaded machine.
constexpr auto kOwed = 10s;
// How often a test looks at the server's counters while it waits for them.
constexpr auto kPoll = 5ms;

template <class Pred>
bool eventually(Pred done) {
  const auto deadline = std::chrono::steady_clock::now() + kOwed;
  while (!done()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(kPoll);
  }
  return true;
}

// A client on 127.0.0.1 over a plain socket, sending exactly the bytes a test gives.
class RawClient {
 public:
  // `receive_buffer` > 0: SO_RCVBUF, set before connecting (a client that reads little).
  explicit RawClient(int port, int receive_buffer = 0) : fd_(::socket(AF_INET, SOCK_STREAM, 0)) {
    if (receive_buffer > 0) ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof receive_buffer);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<std::uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = fd_ >= 0 && ::connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0;
  }
  ~RawClient() {
    if (fd_ >= 0) ::close(fd_);
  }
  RawClient(const RawClient&) = delete;
  RawClient& operator=(const RawClient&) = delete;

  bool connected() const { return connected_; }

  // False once the server has closed (or reset) the connection.
  bool send(std::string_view bytes) {
    while (!bytes.empty()) {
      const ssize_t n = ::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL);
      if (n <= 0) return false;
      bytes.remove_prefix(static_cast<std::size_t>(n));
    }
    return true;
  }

  // Everything the server sends until it closes the connection (or kOwed passes).
  std::string read_until_closed() { return read_until(""); }

  // What the server sends until `needle` is in it (empty: until it closes), it closes,
  // or kOwed passes.
  std::string read_until(std::string_view needle) {
    return read_until_done([&](const std::string& got) { return !needle.empty() && got.find(needle) != std::string::npos; });
  }

  // What the server sends until done(all of it so far), it closes, or kOwed passes.
  template <class Done>
  std::string read_until_done(Done done) {
    std::string got;
    const auto deadline = std::chrono::steady_clock::now() + kOwed;
    char chunk[4096];
    while (std::chrono::steady_clock::now() < deadline && !done(got)) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(std::chrono::milliseconds(kPoll * 20).count())) <= 0) continue;
      const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
      if (n <= 0) {
        closed_ = true;
        break;
      }
      got.append(chunk, static_cast<std::size_t>(n));
    }
    return got;
  }
  bool closed() const { return closed_; }

 private:
  int fd_;
  bool connected_ = false;
  bool closed_ = false;
};

// Clients that send a request line, then a header one byte at a time, never ending it.
class SlowClients {
 public:
  // One byte per client this often: far slower than any real client sends a header.
  static constexpr auto kByteInterval = 100ms;

  SlowClients(int port, int count) {
    for (int i = 0; i < count; ++i) {
      clients_.push_back(std::make_unique<RawClient>(port));
      clients_.back()->send("GET /status HTTP/1.1\r\nX-Slow: ");
    }
    trickle_ = std::jthread([this](std::stop_token stop) {
      while (!stop.stop_requested()) {
        for (auto& c : clients_) c->send("a");
        std::this_thread::sleep_for(kByteInterval);
      }
    });
  }
  bool all_connected() const {
    for (const auto& c : clients_) {
      if (!c->connected()) return false;
    }
    return true;
  }
  std::vector<std::unique_ptr<RawClient>>& clients() { return clients_; }

 private:
  std::vector<std::unique_ptr<RawClient>> clients_;
  std::jthread trickle_;  // last: stopped and joined before the clients close
};

// The status line's code of a raw response, 0 when there is none.
int status_of(const std::string& response) {
  if (response.rfind("HTTP/1.", 0) != 0 || response.size() < 12) return 0;
  return std::stoi(response.substr(9, 3));
}

class FakeHandler : public ControlHandler {
 public:
  nlohmann::json status() override {
    if (throw_on_status_) throw std::runtime_error("the status broke");
    return {{"state", "running"}, {"frames", frames_.load()}};
  }
  std::string metrics() override { return "# TYPE omnilux_up gauge\nomnilux_up 1\n"; }
  nlohmann::json history() override { return {{"interval_s", 1}, {"samples", nlohmann::json::array()}}; }
  nlohmann::json request_rebuild() override {
    ++rebuilds_;
    return {{"accepted", true}};
  }
  Result<std::vector<std::string>> save_composite() override {
    if (!slot_.latest()) return fail(ErrorCode::kNotFound, "no composite yet");
    return std::vector<std::string>{"/tmp/x.png"};
  }
  const CompositeSlot& composites() override { return slot_; }
  Result<MapImage> map_image(MapView view) override {
    std::lock_guard lock(map_mutex_);
    const cv::Mat& image = views_[static_cast<std::size_t>(view)];
    if (image.empty()) return fail(ErrorCode::kNotFound, "no map yet");
    return MapImage{image, map_generation_};
  }
  Result<MapProbe> probe(double x, double y) override {
    std::lock_guard lock(map_mutex_);
    probed_.emplace_back(x, y);
    if (x > kProbeTableEdgePx) return fail(ErrorCode::kInvalidArgument, "pixel does not see the table");
    return MapProbe{ProbePreview{cv::Mat(8, 16, CV_8UC3, cv::Scalar(1, 2, 3)), {x / 100, y / 100, 0.05}},
                    map_generation_};
  }

  // The fake's probe refuses pixels right of this, as a state refuses one off the table.
  static constexpr double kProbeTableEdgePx = 1000;

  void set_view(MapView view, cv::Mat image, std::uint64_t generation) {
    std::lock_guard lock(map_mutex_);
    views_[static_cast<std::size_t>(view)] = std::move(image);
    map_generation_ = generation;
  }
  std::vector<std::pair<double, double>> probed() {
    std::lock_guard lock(map_mutex_);
    return probed_;
  }

  void publish(std::uint64_t index) {
    publish(index, cv::Mat(24, 32, CV_8UC3, cv::Scalar(10, 20, static_cast<double>(index % 250))));
  }
  void publish(std::uint64_t index, cv::Mat image, cv::Mat raw = {}) {
    auto c = std::make_shared<Composite>();
    c->raw = raw.empty() ? image : std::move(raw);
    c->image = std::move(image);
    c->index = index;
    slot_.publish(std::move(c));
  }

  std::atomic<bool> throw_on_status_{false};
  std::atomic<int> rebuilds_{0};
  std::atomic<int> frames_{0};
  CompositeSlot slot_;

 private:
  std::mutex map_mutex_;
  std::array<cv::Mat, kMapViewNames.size()> views_;
  std::uint64_t map_generation_ = 0;
  std::vector<std::pair<double, double>> probed_;
};

ControlServerOptions local(bool images = true, std::string token = "") {
  ControlServerOptions o;
  o.host = "127.0.0.1";
  o.port = 0;
  o.images = images;
  o.token = std::move(token);
  o.stream_fps = 50;
  return o;
}

TEST(ControlServer, StatusMetricsAndRebuild) {
  FakeHandler handler;
  auto server = ControlServer::start(local(), handler);
  ASSERT_TRUE(server.ok()) << server.error().message;
  httplib::Client client("127.0.0.1", (*server)->port());

  auto status = client.Get("/status");
  ASSERT_TRUE(status);
  EXPECT_EQ(status->status, 200);
  EXPECT_EQ(nlohmann::json::parse(status->body)["state"], "running");
  EXPECT_EQ(status->get_header_value("Content-Type"), "application/json");

  auto history = client.Get("/history.json");
  ASSERT_TRUE(history);
  EXPECT_EQ(history->status, 200);
  EXPECT_EQ(nlohmann::json::parse(history->body)["interval_s"], 1);

  auto metrics = client.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->status, 200);
  EXPECT_NE(metrics->body.find("omnilux_up 1"), std::string::npos);
  EXPECT_EQ(metrics->get_header_value("Content-Type").rfind("text/plain; version=0.0.4", 0), 0U);

  auto rebuild = client.Post("/rebuild");
  ASSERT_TRUE(rebuild);
  EXPECT_EQ(rebuild->status, 202);
  EXPECT_EQ(handler.rebuilds_.load(), 1);

  auto missing = client.Get("/nothing");
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
}

// The console's files in a folder of their own.
class ConsoleFiles {
 public:
  ConsoleFiles() : dir_(std::filesystem::temp_directory_path() / ("omnilux-console-" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(dir_);
    std::ofstream(dir_ / "index.html") << "<!doctype html><title>omnilux</title>";
    std::ofstream(dir_ / "console.js") << "\"use strict\";";
    std::ofstream(dir_ / "console.css") << "body {}";
    std::ofstream(dir_.parent_path() / "outside.txt") << "not the console's";
  }
  ~ConsoleFiles() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
    std::filesystem::remove(dir_.parent_path() / "outside.txt", ec);
  }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
};

TEST(ControlServer, TheConsoleIsServedFromItsFolderAndApiListsTheEndpoints) {
  FakeHandler handler;
  const ConsoleFiles files;
  ControlServerOptions o = local();
  o.web_dir = files.dir();
  auto server = ControlServer::start(o, handler);
  ASSERT_TRUE(server.ok()) << server.error().message;
  httplib::Client client("127.0.0.1", (*server)->port());

  auto page = client.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_EQ(page->get_header_value("Content-Type"), "text/html; charset=utf-8");
  EXPECT_NE(page->body.find("<title>omnilux</title>"), std::string::npos);
  auto script = client.Get("/console/console.js");
  ASSERT_TRUE(script);
  EXPECT_EQ(script->status, 200);
  EXPECT_EQ(script->get_header_value("Content-Type"), "text/javascript; charset=utf-8");
  auto style = client.Get("/console/console.css");
  ASSERT_TRUE(style);
  EXPECT_EQ(style->get_header_value("Content-Type"), "text/css; charset=utf-8");

  // Nothing but a plain file of the folder.
  for (const char* path : {"/console/missing.js", "/console/..%2Foutside.txt", "/console/../outside.txt",
                           "/console/.hidden", "/console/"}) {
    auto r = client.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path;
  }
  auto api = client.Get("/api");
  ASSERT_TRUE(api);
  EXPECT_EQ(api->status, 200);
  const nlohmann::json endpoints = nlohmann::json::parse(api->body)["endpoints"];
  EXPECT_NE(std::find(endpoints.begin(), endpoints.end(), "GET /status"), endpoints.end()) << api->body;
  EXPECT_NE(std::find(endpoints.begin(), endpoints.end(), "GET /console/FILE"), endpoints.end()) << api->body;
}

TEST(ControlServer, WithATokenTheConsoleLoadsAndEverythingElseIsRefused) {
  FakeHandler handler;
  const ConsoleFiles files;
  ControlServerOptions o = local(true, "s3cret");
  o.web_dir = files.dir();
  auto server = ControlServer::start(o, handler);
  ASSERT_TRUE(server.ok()) << server.error().message;
  httplib::Client client("127.0.0.1", (*server)->port());
  for (const char* path : {"/", "/console/console.js"}) {
    auto r = client.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 200) << path;
  }
  for (const char* path : {"/api", "/status", "/metrics", "/snapshot.png"}) {
    auto r = client.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 401) << path;
  }
  auto rebuild = client.Post("/rebuild");
  ASSERT_TRUE(rebuild);
  EXPECT_EQ(rebuild->status, 401);
  EXPECT_EQ(handler.rebuilds_.load(), 0);
  auto status = client.Get("/status", httplib::Headers{{"Authorization", "Bearer s3cret"}});
  ASSERT_TRUE(status);
  EXPECT_EQ(status->status, 200);
}

TEST(ControlServer, WithoutAConsoleTheRootListsTheEndpoints) {
  FakeHandler handler;
  auto server = ControlServer::start(local(), handler);
  ASSERT_TRUE(server.ok()) << server.error().message;
  httplib::Client client("127.0.0.1", (*server)->port());
  auto root = client.Get("/");
  ASSERT_TRUE(root);
  EXPECT_EQ(root->status, 200);
  EXPECT_EQ(nlohmann::json::parse(root->body)["service"], "omnilux");
  auto file = client.Get("/console/console.js");
  ASSERT_TRUE(file);
  EXPECT_EQ(file->status, 404);
}

TEST(ControlServer, SnapshotIs503UntilAFrameThenAPng) {
  FakeHandler handler;
  auto server = ControlServer::start(local(), handler);
  ASSERT_TRUE(server.ok());
  httplib::Client client("127.0.0.1", (*server)->port());
  auto none = client.Get("/snapshot.png");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 503);
  auto save_none = client.Post("/save");
  ASSERT_TRUE(save_none);
  EXPECT_EQ(save_none->status, 409);

  handler.publish(7);
  auto png = client.Get("/snapshot.png");
  ASSERT_TRUE(png);
  ASSERT_EQ(png->status, 200);
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  const cv::Mat decoded = cv::imdecode(cv::Mat(1, static_cast<int>(png->body.size()), CV_8UC1, png->body.data()),
                                       cv::IMREAD_COLOR);
  ASSERT_EQ(decoded.size(), cv::Size(32, 24));
  EXPECT_EQ(decoded.at<cv::Vec3b>(0, 0), cv::Vec3b(10, 20, 7));
  auto saved = client.Post("/save");
  ASSERT_TRUE(saved);
  EXPECT_EQ(saved->status, 200);
}

// The "error" of a JSON error body.
std::string error_text(const std::string& body) { return nlohmann::json::parse(body).value("error", ""); }

cv::Mat decode(const std::string& bytes) {
  return cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data())),
                      cv::IMREAD_COLOR);
}

TEST(ControlServer, MapImagesByNameWithTheirGeneration) {
  FakeHandler handler;
  auto server = ControlServer::start(local(false), handler);
  ASSERT_TRUE(server.ok());
  httplib::Client client("127.0.0.1", (*server)->port());
  auto none = client.Get("/map/fev1.png");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 404);
  EXPECT_NE(none->body.find("no map yet"), std::string::npos) << none->body;

  handler.set_view(MapView::kFev1, cv::Mat(20, 30, CV_8UC3, cv::Scalar(40, 50, 60)), 3);
  auto fev1 = client.Get("/map/fev1.png");
  ASSERT_TRUE(fev1);
  ASSERT_EQ(fev1->status, 200) << fev1->body;
  EXPECT_EQ(fev1->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(fev1->get_header_value("X-Omnilux-Map-Generation"), "3");
  const cv::Mat decoded = decode(fev1->body);
  ASSERT_EQ(decoded.size(), cv::Size(30, 20));
  EXPECT_EQ(decoded.at<cv::Vec3b>(5, 5), cv::Vec3b(40, 50, 60));

  // A generation's images do not change: encoded once, served again as they were.
  handler.set_view(MapView::kFev1, cv::Mat(20, 30, CV_8UC3, cv::Scalar(1, 1, 1)), 3);
  auto again = client.Get("/map/fev1.png");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->body, fev1->body);
  handler.set_view(MapView::kFev1, cv::Mat(20, 30, CV_8UC3, cv::Scalar(1, 1, 1)), 4);
  auto next = client.Get("/map/fev1.png");
  ASSERT_TRUE(next);
  EXPECT_EQ(next->get_header_value("X-Omnilux-Map-Generation"), "4");
  EXPECT_EQ(decode(next->body).at<cv::Vec3b>(5, 5), cv::Vec3b(1, 1, 1));

  auto unknown = client.Get("/map/fev3.png");
  ASSERT_TRUE(unknown);
  EXPECT_EQ(unknown->status, 404);
  EXPECT_NE(unknown->body.find("one of fev1, fev2, features, matches, mesh, calibration, coverage, shadow"),
            std::string::npos)
      << unknown->body;
  for (const char* path : {"/map/.png", "/map/fev1", "/map/fev1.jpg"}) {
    auto r = client.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path;
  }
  auto post = client.Post("/map/fev1.png");
  ASSERT_TRUE(post);
  EXPECT_EQ(post->status, 405);
}

TEST(ControlServer, ProbeTakesAFinitePixelAndSaysWhereItLooksFrom) {
  FakeHandler handler;
  auto server = ControlServer::start(local(false), handler);
  ASSERT_TRUE(server.ok());
  httplib::Client client("127.0.0.1", (*server)->port());
  auto probe = client.Get("/probe.png?x=120.5&y=80");
  ASSERT_TRUE(probe);
  ASSERT_EQ(probe->status, 200) << probe->body;
  EXPECT_EQ(probe->get_header_value("X-Omnilux-Probe-At"), "1.2050,0.8000,0.0500");
  EXPECT_EQ(decode(probe->body).size(), cv::Size(16, 8));
  ASSERT_EQ(handler.probed().size(), 1U);
  EXPECT_EQ(handler.probed()[0], std::make_pair(120.5, 80.0));

  // Each bad query names the parameter; none reaches the handler.
  const std::pair<const char*, const char*> bad[] = {
      {"/probe.png", "x is missing"},
      {"/probe.png?x=1", "y is missing"},
      {"/probe.png?x=abc&y=1", "x must be a finite number, is \"abc\""},
      {"/probe.png?x=1&y=nan", "y must be a finite number, is \"nan\""},
      {"/probe.png?x=inf&y=1", "x must be a finite number"},
      {"/probe.png?x=1e999&y=1", "x must be a finite number"},
      {"/probe.png?x=1px&y=1", "x must be a finite number"},
      {"/probe.png?x=&y=1", "x must be a finite number"}};
  for (const auto& [path, message] : bad) {
    auto r = client.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 400) << path;
    EXPECT_NE(error_text(r->body).find(message), std::string::npos) << path << ": " << r->body;
  }
  EXPECT_EQ(handler.probed().size(), 1U);

  // The state's refusal, as it gave it.
  auto off = client.Get("/probe.png?x=2000&y=1");
  ASSERT_TRUE(off);
  EXPECT_EQ(off->status, 400);
  EXPECT_NE(off->body.find("does not see the table"), std::string::npos) << off->body;
}

TEST(ControlServer, MapImagesAndProbesNeedTheToken) {
  FakeHandler handler;
  handler.set_view(MapView::kFev1, cv::Mat(4, 4, CV_8UC3, cv::Scalar::all(9)), 1);
  auto server = ControlServer::start(local(true, "s3cret"), handler);
  ASSERT_TRUE(server.ok());
  httplib::Client client("127.0.0.1", (*server)->port());
  for (const char* path : {"/map/fev1.png", "/probe.png?x=1&y=1", "/stream.mjpg?layer=raw"}) {
    auto r = client.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 401) << path;
  }
  EXPECT_TRUE(handler.probed().empty());
  auto fev1 = client.Get("/map/fev1.png", httplib::Headers{{"Authorization", "Bearer s3cret"}});
  ASSERT_TRUE(fev1);
  EXPECT_EQ(fev1->status, 200);
}

// The first part of a stream, decoded; empty if none came whole.
cv::Mat first_stream_part(int port, const std::string& target) {
  RawClient client(port);
  if (!client.send("GET " + target + " HTTP/1.1\r\nHost: a\r\n\r\n")) return {};
  // The part's header says how long its JPEG is; done once that much follows it.
  const auto jpeg_at = [](const std::string& got) -> std::optional<std::pair<std::size_t, std::size_t>> {
    const std::size_t at = got.find("Content-Type: image/jpeg\r\nContent-Length: ");
    const std::size_t body = got.find("\r\n\r\n", at);
    if (at == std::string::npos || body == std::string::npos) return std::nullopt;
    const std::size_t length = std::stoul(got.substr(at + 42));
    if (got.size() < body + 4 + length) return std::nullopt;
    return std::make_pair(body + 4, length);
  };
  const std::string got = client.read_until_done([&](const std::string& g) { return jpeg_at(g).has_value(); });
  const auto part = jpeg_at(got);
  if (!part) return {};
  return decode(got.substr(part->first, part->second));
}

TEST(ControlServer, StreamLayersShowTheFrameOrTheMapsLayers) {
  FakeHandler handler;
  auto server = ControlServer::start(local(), handler);
  ASSERT_TRUE(server.ok());
  const int port = (*server)->port();
  const cv::Scalar composite(200, 30, 30), raw(30, 200, 30), coverage(255, 255, 255), shadow(90, 90, 90);
  handler.publish(1, cv::Mat(48, 64, CV_8UC3, composite), cv::Mat(48, 64, CV_8UC3, raw));
  handler.set_view(MapView::kCoverage, cv::Mat(48, 64, CV_8UC3, coverage), 2);
  handler.set_view(MapView::kShadow, cv::Mat(48, 64, CV_8UC3, shadow), 2);

  // JPEG is lossy: a flat colour comes back within a few codes.
  constexpr double kJpegFlatColourTolerance = 4;
  const std::pair<const char*, cv::Scalar> layers[] = {{"/stream.mjpg", composite},
                                                       {"/stream.mjpg?layer=composite", composite},
                                                       {"/stream.mjpg?layer=raw", raw},
                                                       {"/stream.mjpg?layer=coverage", coverage},
                                                       {"/stream.mjpg?layer=shadow", shadow}};
  for (const auto& [target, colour] : layers) {
    const cv::Mat part = first_stream_part(port, target);
    ASSERT_EQ(part.size(), cv::Size(64, 48)) << target;
    const cv::Scalar mean = cv::mean(part);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(mean[c], colour[c], kJpegFlatColourTolerance) << target << " channel " << c;
  }

  httplib::Client client("127.0.0.1", port);
  auto bad = client.Get("/stream.mjpg?layer=depth");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  EXPECT_NE(error_text(bad->body).find("layer must be one of composite, raw, coverage, shadow, is \"depth\""),
            std::string::npos)
      << bad->body;
}

TEST(ControlServer, ImagesOnlyWithAnHttpOutput) {
  FakeHandler handler;
  handler.publish(1);
  auto server = ControlServer::start(local(false), handler);
  ASSERT_TRUE(server.ok());
  httplib::Client client("127.0.0.1", (*server)->port());
  auto png = client.Get("/snapshot.png");
  ASSERT_TRUE(png);
  EXPECT_EQ(png->status, 404);
}

TEST(ControlServer, TokenRequiredWhenConfigured) {
  FakeHandler handler;
  auto server = ControlServer::start(local(true, "s3cret"), handler);
  ASSERT_TRUE(server.ok());
  httplib::Client client("127.0.0.1", (*server)->port());
  auto anonymous = client.Get("/status");
  ASSERT_TRUE(anonymous);
  EXPECT_EQ(anonymous->status, 401);
  EXPECT_EQ(anonymous->get_header_value("WWW-Authenticate").rfind("Bearer", 0), 0U);
  auto wrong = client.Post("/rebuild", httplib::Headers{{"Authorization", "Bearer s3cres"}}, "", "text/plain");
  ASSERT_TRUE(wrong);
  EXPECT_EQ(wrong->status, 401);
  EXPECT_EQ(handler.rebuilds_.load(), 0);
  auto good = client.Get("/status", httplib::Headers{{"Authorization", "Bearer s3cret"}});
  ASSERT_TRUE(good);
  EXPECT_EQ(good->status, 200);
  EXPECT_EQ((*server)->stats().unauthorized, 2U);
  auto metrics = client.Get("/metrics", httplib::Headers{{"Authorization", "Bearer s3cret"}});
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("omnilux_http_rejected_total{reason=\"unauthorized\"} 2\n"), std::string::npos)
      << metrics->body;
}

TEST(BearerToken, ExactMatchOnly) {
  EXPECT_TRUE(bearer_token_matches("Bearer abc", "abc"));
  EXPECT_FALSE(bearer_token_matches("Bearer abcd", "abc"));
  EXPECT_FALSE(bearer_token_matches("bearer abc", "abc"));
  EXPECT_FALSE(bearer_token_matches("Bearer ", ""));  // an empty token never matches
  EXPECT_FALSE(bearer_token_matches("", "abc"));
}

TEST(ControlServer, StreamSendsJpegPartsAndStopEndsItPromptly) {
  FakeHandler handler;
  auto server = ControlServer::start(local(), handler);
  ASSERT_TRUE(server.ok());
  const int port = (*server)->port();

  std::atomic<bool> producing{true};
  std::jthread producer([&] {
    for (std::uint64_t i = 1; producing; ++i) {
      handler.publish(i);
      std::this_thread::sleep_for(10ms);
    }
  });

  std::string received;
  std::atomic<bool> got_two_parts{false};
  std::jthread reader([&] {
    httplib::Client client("127.0.0.1", port);
    client.set_read_timeout(5, 0);
    client.Get("/stream.mjpg", [&](const char* data, std::size_t n) {
      received.append(data, n);
      std::size_t parts = 0;
      for (std::size_t at = received.find("--omnilux-frame"); at != std::string::npos;
           at = received.find("--omnilux-frame", at + 1)) {
        ++parts;
      }
      if (parts >= 3) got_two_parts = true;  // two complete parts and the start of a third
      return true;  // keep reading until the server ends the stream
    });
  });
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (!got_two_parts && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(10ms);
  ASSERT_TRUE(got_two_parts);
  EXPECT_NE(received.find("Content-Type: image/jpeg"), std::string::npos);
  EXPECT_NE(received.find("\xFF\xD8"), std::string::npos);  // JPEG start-of-image

  const auto t0 = std::chrono::steady_clock::now();
  (*server)->stop();
  reader.join();
  // Shutdown has a budget of 2 s for the whole daemon; the server gets well under it.
  constexpr auto kStopBudget = 1500ms;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, kStopBudget);
  producing = false;
}

TEST(ControlServer, WrongMethodIs405UnknownPathIs404AndAHandlerThrowIs500) {
  FakeHandler handler;
  auto server = ControlServer::start(local(), handler);
  ASSERT_TRUE(server.ok());
  httplib::Client client("127.0.0.1", (*server)->port());
  auto post_status = client.Post("/status");
  ASSERT_TRUE(post_status);
  EXPECT_EQ(post_status->status, 405);
  EXPECT_EQ(post_status->get_header_value("Allow"), "GET");
  auto get_rebuild = client.Get("/rebuild");
  ASSERT_TRUE(get_rebuild);
  EXPECT_EQ(get_rebuild->status, 405);
  EXPECT_EQ(handler.rebuilds_.load(), 0);
  auto missing = client.Get("/status/more?x=1");
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
  EXPECT_EQ(nlohmann::json::parse(missing->body)["error"], "no such endpoint: /status/more");

  handler.throw_on_status_ = true;
  auto broken = client.Get("/status");
  ASSERT_TRUE(broken);
  EXPECT_EQ(broken->status, 500);
  EXPECT_EQ(nlohmann::json::parse(broken->body)["error"], "the status broke");
  handler.throw_on_status_ = false;
  auto again = client.Get("/status");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 200);
}

TEST(ControlServer, PipelinedRequestsOnOneConnectionAreAnsweredInOrder) {
  FakeHandler handler;
  auto server = ControlServer::start(local(), handler);
  ASSERT_TRUE(server.ok());
  RawClient client((*server)->port());
  ASSERT_TRUE(client.send("GET /status HTTP/1.1\r\nHost: a\r\n\r\n"
                          "POST /rebuild HTTP/1.1\r\nHost: a\r\nContent-Length: 2\r\n\r\n{}"
                          "GET /metrics HTTP/1.1\r\nHost: a\r\nConnection: close\r\n\r\n"));
  const std::string got = client.read_until_closed();
  EXPECT_TRUE(client.closed());
  const auto status_at = got.find("HTTP/1.1 200");
  const auto rebuild_at = got.find("HTTP/1.1 202");
  const auto metrics_at = got.find("omnilux_up 1");
  ASSERT_NE(status_at, std::string::npos) << got;
  ASSERT_NE(rebuild_at, std::string::npos) << got;
  ASSERT_NE(metrics_at, std::string::npos) << got;
  EXPECT_LT(status_at, rebuild_at);
  EXPECT_LT(rebuild_at, metrics_at);
  EXPECT_EQ(handler.rebuilds_.load(), 1);
  EXPECT_EQ((*server)->stats().requests, 3U);
}

TEST(ControlServer, SlowClientsDoNotHoldTheServerAndAreRefusedAtTheHeaderDeadline) {
  // Slowloris: many clients trickling a header that never ends.
  constexpr int kSlowClients = 50;
  // Long beside a /status answer on loopback (a millisecond; many times that on a loaded
  // machine), short enough for the test to take a couple of seconds.
  constexpr auto kHeaderTimeout = 2000ms;
  FakeHandler handler;
  ControlServerOptions options = local(false);
  options.header_timeout = kHeaderTimeout;
  auto server = ControlServer::start(options, handler);
  ASSERT_TRUE(server.ok());
  const int port = (*server)->port();

  SlowClients slow(port, kSlowClients);
  ASSERT_TRUE(slow.all_connected());
  // Every slow client accepted and being served before the status request.
  ASSERT_TRUE(eventually([&] { return (*server)->stats().open_connections == static_cast<std::uint64_t>(kSlowClients); }));

  httplib::Client client("127.0.0.1", port);
  auto status = client.Get("/status");
  ASSERT_TRUE(status);
  EXPECT_EQ(status->status, 200);
  // ... answered while every slow client was still open.
  EXPECT_EQ((*server)->stats().header_timeout, 0U);

  // At the deadline each slow client gets a 408 and the connection ends.
  for (auto& c : slow.clients()) {
    const std::string got = c->read_until_closed();
    EXPECT_EQ(status_of(got), 408) << got;
    EXPECT_TRUE(c->closed());
  }
  EXPECT_EQ((*server)->stats().header_timeout, static_cast<std::uint64_t>(kSlowClients));
  auto metrics = client.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("omnilux_http_rejected_total{reason=\"header_timeout\"} 50\n"), std::string::npos)
      << metrics->body;
  EXPECT_NE(metrics->body.find("# TYPE omnilux_http_requests_total counter\n"), std::string::npos);
}

TEST(ControlServer, OversizeHeaderIs431OversizeBodyIs413MalformedIs400) {
  FakeHandler handler;
  auto server = ControlServer::start(local(), handler);
  ASSERT_TRUE(server.ok());
  const int port = (*server)->port();
  auto answer = [&](const std::string& request) {
    RawClient c(port);
    c.send(request);
    return c.read_until_closed();
  };
  // Past the 8 KiB header limit.
  const std::string big_header = answer("GET /status HTTP/1.1\r\nX-Big: " + std::string(9000, 'a') + "\r\n\r\n");
  EXPECT_EQ(status_of(big_header), 431) << big_header;
  EXPECT_NE(big_header.find("\"error\""), std::string::npos);
  // Past the 64 KiB body limit, declared and sent: refused at the header, and the body
  // read and dropped so that the answer is not lost to a reset.
  const std::string big_body = answer("POST /rebuild HTTP/1.1\r\nContent-Length: 70000\r\n\r\n" + std::string(70000, 'b'));
  EXPECT_EQ(status_of(big_body), 413) << big_body;
  // Chunked, the limit reached while reading.
  std::string chunked = "POST /rebuild HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n";
  for (int i = 0; i < 20; ++i) chunked += "1000\r\n" + std::string(0x1000, 'c') + "\r\n";
  chunked += "0\r\n\r\n";
  EXPECT_EQ(status_of(answer(chunked)), 413);
  EXPECT_EQ(handler.rebuilds_.load(), 0);

  for (const char* bad : {"NOT AN HTTP REQUEST\r\n\r\n", "GET / FTP/1.1\r\n\r\n", "GET\r\n\r\n",
                                "G@T / HTTP/1.1\r\n\r\n", "GET / HTTP/1.1\r\nNo colon here\r\n\r\n"}) {
    const std::string got = answer(bad);
    EXPECT_EQ(status_of(got), 400) << bad << " -> " << got;
  }
  const ControlServerStats stats = (*server)->stats();
  EXPECT_EQ(stats.header_too_large, 1U);
  EXPECT_EQ(stats.body_too_large, 2U);
  EXPECT_EQ(stats.malformed, 5U);
  EXPECT_EQ(stats.requests, 0U);
}

TEST(ControlServer, ConnectionsBeyondTheCapGet503AndASlotFreedIsTakenAgain) {
  FakeHandler handler;
  ControlServerOptions options = local(false);
  // Longer than the test: the idle clients stay open throughout.
  options.header_timeout = 60s;
  auto server = ControlServer::start(options, handler);
  ASSERT_TRUE(server.ok());
  const int port = (*server)->port();
  const int cap = options.max_connections;
  std::vector<std::unique_ptr<RawClient>> idle;
  for (int i = 0; i < cap; ++i) idle.push_back(std::make_unique<RawClient>(port));
  ASSERT_TRUE(eventually([&] { return (*server)->stats().open_connections == static_cast<std::uint64_t>(cap); }));

  RawClient over(port);
  over.send("GET /status HTTP/1.1\r\nHost: a\r\n\r\n");
  const std::string refused = over.read_until_closed();
  EXPECT_EQ(status_of(refused), 503) << refused;
  EXPECT_TRUE(over.closed());
  EXPECT_EQ((*server)->stats().too_many_connections, 1U);

  idle.pop_back();
  ASSERT_TRUE(eventually([&] { return (*server)->stats().open_connections == static_cast<std::uint64_t>(cap - 1); }));
  RawClient next(port);
  next.send("GET /status HTTP/1.1\r\nHost: a\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(status_of(next.read_until_closed()), 200);
}

TEST(ControlServer, KeptAliveConnectionIsClosedAfterTheIdleTimeout) {
  FakeHandler handler;
  ControlServerOptions options = local(false);
  options.idle_timeout = 200ms;  // the test waits for it to pass
  auto server = ControlServer::start(options, handler);
  ASSERT_TRUE(server.ok());
  RawClient client((*server)->port());
  client.send("GET /status HTTP/1.1\r\nHost: a\r\n\r\n");
  const std::string got = client.read_until_closed();
  EXPECT_EQ(status_of(got), 200);
  EXPECT_TRUE(client.closed());
  const ControlServerStats stats = (*server)->stats();
  EXPECT_EQ(stats.header_timeout, 0U);  // idle is not a refusal
  EXPECT_EQ(stats.requests, 1U);
}

TEST(ControlServer, StreamClientThatStopsReadingIsDroppedAndItsSlotFreed) {
  FakeHandler handler;
  ControlServerOptions options = local();
  options.max_streams = 1;
  // Long beside a part's write to a reading client, short for the test.
  options.write_timeout = 300ms;
  auto server = ControlServer::start(options, handler);
  ASSERT_TRUE(server.ok());
  const int port = (*server)->port();

  // Noise compresses badly: large parts fill the socket buffers within a second.
  std::jthread producer([&](const std::stop_token& stop) {
    cv::RNG rng(7);
    for (std::uint64_t i = 1; !stop.stop_requested(); ++i) {
      cv::Mat noise(480, 640, CV_8UC3);
      rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
      handler.publish(i, noise);
      std::this_thread::sleep_for(10ms);
    }
  });
  // The smallest receive buffer the kernel allows: the client takes nothing.
  constexpr int kTinyReceiveBuffer = 1024;
  RawClient stalled(port, kTinyReceiveBuffer);
  stalled.send("GET /stream.mjpg HTTP/1.1\r\nHost: a\r\n\r\n");
  ASSERT_TRUE(eventually([&] { return (*server)->stats().write_timeout == 1; }));

  // The only stream slot is free again.
  RawClient next(port);
  next.send("GET /stream.mjpg HTTP/1.1\r\nHost: a\r\n\r\n");
  const std::string got = next.read_until("Content-Type: image/jpeg");
  EXPECT_EQ(status_of(got), 200) << got.substr(0, 200);
  EXPECT_NE(got.find("Content-Type: image/jpeg"), std::string::npos);
  EXPECT_EQ((*server)->stats().too_many_streams, 0U);
}

TEST(ControlServer, StopWithSlowClientsOpenReturnsPromptly) {
  constexpr int kSlowClients = 20;
  FakeHandler handler;
  auto server = ControlServer::start(local(false), handler);
  ASSERT_TRUE(server.ok());
  SlowClients slow((*server)->port(), kSlowClients);
  ASSERT_TRUE(eventually([&] { return (*server)->stats().open_connections == static_cast<std::uint64_t>(kSlowClients); }));
  const auto t0 = std::chrono::steady_clock::now();
  (*server)->stop();
  // As in the stream test: well under the daemon's 2 s shutdown budget.
  constexpr auto kStopBudget = 1500ms;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, kStopBudget);
  for (auto& c : slow.clients()) {
    c->read_until_closed();
    EXPECT_TRUE(c->closed());
  }
}

TEST(ControlServer, ASecondServerOnTheSamePortCannotBind) {
  FakeHandler handler;
  auto first = ControlServer::start(local(false), handler);
  ASSERT_TRUE(first.ok());
  ControlServerOptions same = local(false);
  same.port = (*first)->port();
  auto second = ControlServer::start(same, handler);
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.error().code, ErrorCode::kIo);
  EXPECT_NE(second.error().message.find("cannot bind (address in use"), std::string::npos) << second.error().message;
  // Once the first has stopped, the port is free for a restart at once.
  (*first)->stop();
  auto restarted = ControlServer::start(same, handler);
  ASSERT_TRUE(restarted.ok()) << restarted.error().message;
  EXPECT_EQ((*restarted)->port(), same.port);
}

TEST(ControlServer, BadOptionsAreRefused) {
  FakeHandler handler;
  ControlServerOptions options = local(false);
  options.header_timeout = 0ms;
  auto server = ControlServer::start(options, handler);
  ASSERT_FALSE(server.ok());
  EXPECT_EQ(server.error().code, ErrorCode::kInvalidInput);
  EXPECT_NE(server.error().message.find("header_timeout must be positive"), std::string::npos);
}

TEST(RespondToRequestBytes, RoutesOneRequestWithTheServersLimits) {
  FakeHandler handler;
  ControlServerOptions options = local();
  const std::string status = respond_to_request_bytes("GET /status HTTP/1.1\r\nHost: a\r\n\r\n", handler, options);
  EXPECT_EQ(status_of(status), 200);
  EXPECT_NE(status.find("\"state\": \"running\""), std::string::npos);
  EXPECT_EQ(status_of(respond_to_request_bytes("POST /rebuild HTTP/1.1\r\nContent-Length: 2\r\n\r\n{}", handler,
                                               options)),
            202);
  EXPECT_EQ(handler.rebuilds_.load(), 1);
  EXPECT_EQ(status_of(respond_to_request_bytes("GET /status HTTP/1.1\r\nHost:", handler, options)), 400);
  EXPECT_EQ(status_of(respond_to_request_bytes("", handler, options)), 400);
  EXPECT_EQ(status_of(respond_to_request_bytes("\x01\x02\r\n\r\n", handler, options)), 400);
  EXPECT_EQ(status_of(respond_to_request_bytes("GET / HTTP/1.1\r\nX: " + std::string(9000, 'a') + "\r\n\r\n",
                                               handler, options)),
            431);
  EXPECT_EQ(status_of(respond_to_request_bytes("POST /save HTTP/1.1\r\nContent-Length: 999999\r\n\r\n", handler,
                                               options)),
            413);
  const std::string stream = respond_to_request_bytes("GET /stream.mjpg HTTP/1.1\r\n\r\n", handler, options);
  EXPECT_EQ(status_of(stream), 200);
  EXPECT_NE(stream.find("multipart/x-mixed-replace; boundary=omnilux-frame"), std::string::npos);
  options.token = "s3cret";
  EXPECT_EQ(status_of(respond_to_request_bytes("GET /status HTTP/1.1\r\n\r\n", handler, options)), 401);
}

}  // namespace
}  // namespace omnilux
