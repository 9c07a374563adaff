// The web console in a real browser. `omnilux run` on a half-size replay of the simulated
// lab serves it and headless Chromium opens it: the stream and the status show, the map's
// images load once the map is built, a click on the table gives a probe, the layer
// toggles show the layers, a click on "Rebuild now" rebuilds, and a screenshot shows
// the composite with no error banner. With a token (on a tiny recording that builds no
// map), the page asks for it, works with it and says so when an action is refused.
// Skips when Chromium is not installed (scripts/setup-deps installs it).
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>

#include <Eigen/Core>  // before httplib.h, whose <resolv.h> defines _res, a name Eigen uses
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench/bench_rig.h"
#include "config/loader.h"
#include "sim/scene_loader.h"
#include "sim/sim_recording.h"
#include "sim/sim_rig.h"
#include "tests/daemon/child_process.h"
#include "tests/daemon/devtools.h"
#include "tests/daemon/lab_replay.h"
#include "tests/daemon/runtime_fakes.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using testing::eventually;

// The page's first frames and status come after the browser's start and the daemon's
// first composites; a loaded machine takes seconds for either.
constexpr auto kPageTimeout = 60s;
// Composites the page must have shown for the stream to count as running.
constexpr int kStreamFrames = 3;
// The composite's pixels in the screenshot vary (the replayed frame and the objects); a
// blank or missing image is one colour (standard deviation 0).
constexpr double kMinImageStddev = 2.0;
// A build of that lab (calibration, merge, map, render) on a loaded 2-core machine.
constexpr auto kBuildTimeout = 300s;
// The layers as images: coverage is 0 off the objects, the shadow ratio 1 off the
// shadows; JPEG keeps a flat area within a few codes of its value.
constexpr int kJpegFlatCodes = 8;
// The lab's objects cover a small part of its viewport and their shadows a small part of
// the table: most of either layer is its background value.
constexpr double kMinBackgroundShare = 0.5;

// The runtime tests' tiny rig (it builds no map: its recording has no calibration frame)
// with the control API on `port`, `token`, and the stream alone as output.
std::string tiny_rig_toml(const fs::path& recording, const fs::path& work, int port, const std::string& token) {
  RigConfig rig = testing::test_rig(recording, work);
  rig.daemon.http_listen = "127.0.0.1:" + std::to_string(port);
  rig.daemon.http_token = token;
  OutputOptions http;
  http.kind = OutputKind::kHttp;
  http.stream_fps = 10;
  rig.outputs = {http};
  return to_toml(rig);
}

class ConsoleBrowserTest : public ::testing::Test {
 protected:
  void SetUp() override {
    browser_binary_ = testing::chromium_binary();
    if (!browser_binary_) GTEST_SKIP() << "chromium is not installed (scripts/setup-deps installs it)";
    work_ = fs::temp_directory_path() / ("omnilux-console-test-" + std::to_string(::getpid()));
    fs::remove_all(work_);
    fs::create_directories(work_);
    testing::write_test_recording(work_ / "recording");
    port_ = testing::free_port();
  }
  void TearDown() override {
    if (!HasFailure() && !work_.empty()) fs::remove_all(work_);
  }

  // A recording of the lab and a rig that replays it, serving the console on port_.
  void write_lab_rig() {
    testing::LabReplay lab;
    ASSERT_NO_FATAL_FAILURE(testing::write_lab_replay(work_ / "lab", lab));  // beside the tiny recording
    RigConfig& config = lab.config;
    config.daemon.http_listen = "127.0.0.1:" + std::to_string(port_);
    OutputOptions http;
    http.kind = OutputKind::kHttp;
    http.stream_fps = 10;
    config.outputs = {http};
    std::ofstream(work_ / "rig.toml") << to_toml(config);
    table_centre_pixel_ = lab.table_centre_pixel;
    viewport_size_ = cv::Size(config.cameras.front().width, config.cameras.front().height);
  }

  // Starts the daemon on rig.toml (the tiny test rig with `token` unless one is written)
  // and waits for its first composite.
  void start_daemon(const std::string& token) {
    const fs::path config = work_ / "rig.toml";
    if (!fs::exists(config)) std::ofstream(config) << tiny_rig_toml(work_ / "recording", work_, port_, token);
    daemon_.emplace(std::vector<std::string>{OMNILUX_BINARY, "run", "--config", config.string()}, work_ / "run.log");
    ASSERT_TRUE(daemon_->ok());
    ASSERT_TRUE(eventually([&] { return composites(token) > 0; }, kPageTimeout)) << testing::read_all(work_ / "run.log");
  }

  std::optional<nlohmann::json> status(const std::string& token) const {
    httplib::Client client("127.0.0.1", port_);
    client.set_connection_timeout(1s);
    httplib::Headers headers;
    if (!token.empty()) headers.emplace("Authorization", "Bearer " + token);
    auto r = client.Get("/status", headers);
    if (!r || r->status != 200) return std::nullopt;
    return nlohmann::json::parse(r->body);
  }
  std::uint64_t composites(const std::string& token) const {
    const auto s = status(token);
    return s ? (*s)["compositor"]["composites"].get<std::uint64_t>() : 0;
  }
  // Builds that ended, well or not.
  std::uint64_t builds_done(const std::string& token) const {
    const auto s = status(token);
    return s ? (*s)["rebuild"]["builds_ok"].get<std::uint64_t>() + (*s)["rebuild"]["builds_failed"].get<std::uint64_t>()
             : 0;
  }

  // The console open in the browser.
  std::unique_ptr<testing::DevToolsPage> open_console() {
    browser_.emplace(*browser_binary_, work_ / "browser");
    std::unique_ptr<testing::DevToolsPage> page = browser_->page();
    if (!page) return nullptr;
    page->call("Page.enable");
    page->call("Page.navigate", {{"url", "http://127.0.0.1:" + std::to_string(port_) + "/"}});
    return page;
  }

  // Waits for `condition` in the page; while the page loads its elements are missing.
  static bool until(testing::DevToolsPage& page, const std::string& condition) {
    const std::string guarded = "(() => { try { return Boolean(" + condition + "); } catch (e) { return false; } })()";
    return eventually([&] { return page.evaluate(guarded).get<bool>(); }, kPageTimeout);
  }

  void stop_daemon() {
    daemon_->signal(SIGTERM);
    EXPECT_EQ(daemon_->wait_exit(5s), 0);
  }

  // The live image's bounds in the page and the device pixel ratio.
  static nlohmann::json live_rect(testing::DevToolsPage& page) {
    return page.evaluate(
        "(() => { const r = document.getElementById('live-image').getBoundingClientRect();"
        " return {x: r.x, y: r.y, w: r.width, h: r.height, dpr: window.devicePixelRatio}; })()");
  }

  // A screenshot of the page (kept in work_ as `name` for a person), and where the live
  // image is in it.
  std::pair<cv::Mat, cv::Rect> screenshot(testing::DevToolsPage& page, const std::string& name) const {
    const nlohmann::json rect = live_rect(page);
    const nlohmann::json shot = page.call("Page.captureScreenshot", {{"format", "png"}});
    const cv::Mat image = cv::imdecode(testing::base64_decode(shot["data"].get<std::string>()), cv::IMREAD_COLOR);
    if (image.empty()) return {};
    cv::imwrite((work_ / name).string(), image);
    const double dpr = rect["dpr"].get<double>();
    const cv::Rect live = cv::Rect(static_cast<int>(rect["x"].get<double>() * dpr),
                                   static_cast<int>(rect["y"].get<double>() * dpr),
                                   static_cast<int>(rect["w"].get<double>() * dpr),
                                   static_cast<int>(rect["h"].get<double>() * dpr)) &
                          cv::Rect(0, 0, image.cols, image.rows);
    return {image, live};
  }

  std::optional<std::string> browser_binary_;
  fs::path work_;
  int port_ = 0;
  Eigen::Vector2d table_centre_pixel_ = Eigen::Vector2d::Zero();  // the lab's, as the true viewport sees it
  cv::Size viewport_size_;
  std::optional<testing::Process> daemon_;
  std::optional<testing::HeadlessBrowser> browser_;
};

const std::string kStreamRunning =
    "Number(document.getElementById('live-image').dataset.frames || 0) >= " + std::to_string(kStreamFrames);
const std::string kStatusShown =
    "['live', 'degraded'].includes(document.getElementById('rig-state').textContent) && "
    "document.querySelectorAll('#cameras tbody tr').length === 2";

// Share of a grey image's pixels within `codes` of `value`.
double share_near(const cv::Mat& grey, int value, int codes) {
  cv::Mat near;
  cv::inRange(grey, cv::Scalar(std::max(0, value - codes)), cv::Scalar(std::min(255, value + codes)), near);
  return static_cast<double>(cv::countNonZero(near)) / static_cast<double>(grey.total());
}

TEST_F(ConsoleBrowserTest, ShowsTheRigAndItsMapProbesTheTableTogglesTheLayersAndRebuildsOnAClick) {
  ASSERT_NO_FATAL_FAILURE(write_lab_rig());
  ASSERT_NO_FATAL_FAILURE(start_daemon(""));
  auto page = open_console();
  ASSERT_TRUE(page) << testing::read_all(work_ / "browser" / "chromium.log");
  ASSERT_TRUE(until(*page, kStreamRunning)) << page->evaluate("document.body.innerText").dump();
  ASSERT_TRUE(until(*page, kStatusShown)) << page->evaluate("document.body.innerText").dump();
  EXPECT_EQ(page->evaluate("[...document.querySelectorAll('#cameras tbody tr')].map((r) => r.dataset.camera).sort().join()"),
            "fisheye,viewport");

  // The start-up build: the rig goes live with a map, and the page loads its images.
  ASSERT_TRUE(eventually([&] { return builds_done("") >= 1; }, kBuildTimeout));
  ASSERT_EQ((*status(""))["rebuild"]["builds_ok"], 1) << status("")->dump(2);
  EXPECT_TRUE(until(*page, "document.getElementById('rig-state').textContent === 'live'"))
      << page->evaluate("document.getElementById('rig-state').textContent");
  for (const char* image : {"fev1", "fev2", "features", "matches", "mesh", "calibration"}) {
    EXPECT_TRUE(until(*page, std::string("document.getElementById('map-") + image + "').naturalWidth > 0"))
        << image << ": " << page->evaluate(std::string("document.getElementById('map-") + image + "').alt");
  }

  // A click on the table's centre in the live image: a probe from above that point.
  const nlohmann::json rect = live_rect(*page);
  const double at_x = rect["x"].get<double>() + table_centre_pixel_.x() / viewport_size_.width * rect["w"].get<double>();
  const double at_y = rect["y"].get<double>() + table_centre_pixel_.y() / viewport_size_.height * rect["h"].get<double>();
  for (const char* type : {"mousePressed", "mouseReleased"}) {
    page->call("Input.dispatchMouseEvent",
               {{"type", type}, {"x", at_x}, {"y", at_y}, {"button", "left"}, {"clickCount", 1}});
  }
  EXPECT_TRUE(until(*page, "document.getElementById('map-probe').naturalWidth === 2 * document.getElementById('map-probe').naturalHeight"))
      << page->evaluate("document.getElementById('probe-caption').textContent");
  EXPECT_TRUE(until(*page, "document.getElementById('probe-caption').textContent.startsWith('probe at (')"))
      << page->evaluate("document.getElementById('probe-caption').textContent");

  // The layer toggles: coverage is black off the objects and white on them, the shadow
  // ratio white off the shadows and darker in them.
  const auto show_layer = [&](const std::string& name) {
    page->evaluate("document.querySelector('.tabs button[data-layer=\"" + name + "\"]').click()");
    return until(*page, "document.getElementById('live-image').dataset.layer === '" + name +
                            "' && Number(document.getElementById('live-image').dataset.layerFrames) >= 1");
  };
  // The live image of a screenshot, grey.
  const auto live_grey = [&](const std::string& file) {
    auto [image, live] = screenshot(*page, file);
    cv::Mat grey;
    if (live.area() > 0) cv::cvtColor(image(live), grey, cv::COLOR_BGR2GRAY);
    return grey;
  };
  ASSERT_TRUE(show_layer("coverage"));
  const cv::Mat coverage = live_grey("console-coverage.png");
  ASSERT_FALSE(coverage.empty());
  EXPECT_GT(share_near(coverage, 0, kJpegFlatCodes), kMinBackgroundShare) << "see " << work_ / "console-coverage.png";
  EXPECT_GT(share_near(coverage, 255, kJpegFlatCodes), 0.0) << "see " << work_ / "console-coverage.png";
  ASSERT_TRUE(show_layer("shadow"));
  const cv::Mat shadow = live_grey("console-shadow.png");
  ASSERT_FALSE(shadow.empty());
  EXPECT_GT(share_near(shadow, 255, kJpegFlatCodes), kMinBackgroundShare) << "see " << work_ / "console-shadow.png";
  EXPECT_LT(share_near(shadow, 255, kJpegFlatCodes), 1.0) << "see " << work_ / "console-shadow.png";
  ASSERT_TRUE(show_layer("raw"));
  ASSERT_TRUE(show_layer("composite"));

  // Rebuild now: a second build, asked for by the page, that succeeds.
  page->evaluate("document.getElementById('action-rebuild').click()");
  EXPECT_TRUE(until(*page, "document.getElementById('action-result').textContent.startsWith('rebuild requested')"));
  EXPECT_TRUE(eventually(
      [&] {
        const auto s = status("");
        return s && (*s)["rebuild"]["last"].is_object() && (*s)["rebuild"]["last"]["trigger"] == "request" &&
               (*s)["rebuild"]["builds_ok"] == 2;
      },
      kBuildTimeout))
      << status("")->dump(2);
  EXPECT_TRUE(until(*page, "document.getElementById('rebuild-phase').textContent.startsWith('last: ')"));
  // The rebuild kept the calibration, and with it the overlay the page shows.
  {
    httplib::Client client("127.0.0.1", port_);
    auto overlay = client.Get("/map/calibration.png");
    ASSERT_TRUE(overlay);
    EXPECT_EQ(overlay->status, 200) << overlay->body;
    // The rebuild's state (after its relit one), not the first build's.
    EXPECT_EQ(overlay->get_header_value("X-Omnilux-Map-Generation"),
              std::to_string((*status(""))["map"]["generation"].get<std::uint64_t>()));
    EXPECT_NE(overlay->get_header_value("X-Omnilux-Map-Generation"), "1");
  }
  EXPECT_TRUE(page->evaluate("document.getElementById('error-banner').hidden").get<bool>())
      << page->evaluate("document.getElementById('error-banner').textContent");

  // The screenshot shows the composite, with the objects, where the page puts it.
  ASSERT_TRUE(until(*page, "Number(document.getElementById('live-image').dataset.layerFrames) >= " +
                               std::to_string(kStreamFrames)));
  auto [image, live] = screenshot(*page, "console.png");
  ASSERT_FALSE(image.empty());
  ASSERT_GT(live.area(), 0) << live_rect(*page).dump();
  cv::Scalar mean, stddev;
  cv::meanStdDev(image(live), mean, stddev);
  EXPECT_GT(stddev[0] + stddev[1] + stddev[2], kMinImageStddev) << "the live image looks blank; see " << work_ / "console.png";
  EXPECT_GT((*status(""))["compositor"]["with_layers"].get<std::uint64_t>(), 0U);
  stop_daemon();
}

TEST_F(ConsoleBrowserTest, WithATokenThePageAsksForItAndSaysWhenAnActionIsRefused) {
  const std::string token = "s3cret";
  ASSERT_NO_FATAL_FAILURE(start_daemon(token));
  auto page = open_console();
  ASSERT_TRUE(page) << testing::read_all(work_ / "browser" / "chromium.log");
  ASSERT_TRUE(until(*page, "!document.getElementById('token-form').hidden"));

  page->evaluate("document.getElementById('token-input').value = '" + token +
                 "'; document.getElementById('token-form').requestSubmit()");
  ASSERT_TRUE(until(*page, kStreamRunning)) << page->evaluate("document.body.innerText").dump();
  ASSERT_TRUE(until(*page, kStatusShown));
  EXPECT_TRUE(until(*page, "document.getElementById('token-form').hidden"));

  // A wrong token: the action is refused, the page says so, and nothing was asked.
  ASSERT_TRUE(eventually([&] { return builds_done(token) >= 1; }, kPageTimeout));  // the start-up build
  const std::uint64_t before = builds_done(token);
  page->evaluate("document.getElementById('token-input').value = 'wrong';"
                 " document.getElementById('token-form').requestSubmit();"
                 " document.getElementById('action-rebuild').click()");
  EXPECT_TRUE(until(*page, "document.getElementById('action-result').textContent.includes('401')"))
      << page->evaluate("document.getElementById('action-result').textContent");
  EXPECT_TRUE(page->evaluate("document.getElementById('action-result').className.includes('error')").get<bool>());
  EXPECT_EQ(builds_done(token), before);
  stop_daemon();
}

}  // namespace
}  // namespace omnilux
