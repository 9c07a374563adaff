#include "daemon/runtime/control_server.h"

#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>
#include <httplib.h>
#include <opencv2/imgcodecs.hpp>

namespace omnilux {
namespace {

using namespace std::chrono_literals;

class FakeHandler : public ControlHandler {
 public:
  nlohmann::json status() override { return {{"state", "running"}, {"frames", frames_.load()}}; }
  std::string metrics() override { return "# TYPE omnilux_up gauge\nomnilux_up 1\n"; }
  nlohmann::json request_rebuild() override {
    ++rebuilds_;
    return {{"accepted", true}};
  }
  Result<std::vector<std::string>> save_composite() override {
    if (!slot_.latest()) return fail(ErrorCode::kNotFound, "no composite yet");
    return std::vector<std::string>{"/tmp/x.png"};
  }
  const CompositeSlot& composites() override { return slot_; }

  void publish(std::uint64_t index) {
    auto c = std::make_shared<Composite>();
    c->image = cv::Mat(24, 32, CV_8UC3, cv::Scalar(10, 20, static_cast<double>(index % 250)));
    c->index = index;
    slot_.publish(std::move(c));
  }

  std::atomic<int> rebuilds_{0};
  std::atomic<int> frames_{0};
  CompositeSlot slot_;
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

}  // namespace
}  // namespace omnilux
