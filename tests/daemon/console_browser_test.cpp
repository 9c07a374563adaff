// The web console in a real browser: `omnilux run` on a small replay recording serves
// it, headless Chromium opens it, the stream and the status show, a click on "Rebuild
// now" reaches the daemon, and a screenshot shows the composite with no error banner;
// with a token, the page asks for it, works with it and says so when an action is
// refused. Skips when Chromium is not installed (scripts/setup-deps installs it).
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>

#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/daemon/child_process.h"
#include "tests/daemon/devtools.h"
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

std::string rig_toml(const fs::path& recording, const fs::path& work, int port, const std::string& token) {
  return "[daemon]\nstate_dir = \"" + (work / "state").string() + "\"\nhttp_listen = \"127.0.0.1:" +
         std::to_string(port) + "\"\nhttp_token = \"" + token +
         "\"\n\n"
         "[[cameras]]\nname = \"viewport\"\nrole = \"viewport\"\ndriver = \"replay\"\ndevice = \"" +
         recording.string() + "\"\nwidth = 64\nheight = 48\n[cameras.replay]\nloop = true\n\n" +
         "[[cameras]]\nname = \"fisheye\"\nrole = \"fisheye\"\ndriver = \"replay\"\ndevice = \"" + recording.string() +
         "\"\nwidth = 32\nheight = 32\nexposures_us = [1000.0, 4000.0]\n"
         "[[cameras.positions]]\ntag = \"C1\"\nposition_m = [-0.25, 0.3, 0.05]\n"
         "[[cameras.positions]]\ntag = \"C2\"\nposition_m = [0.25, 0.3, 0.05]\n\n"
         "[[outputs]]\nkind = \"http\"\nstream_fps = 10\n";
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

  // Starts the daemon with `token` and waits for its first composite.
  void start_daemon(const std::string& token) {
    const fs::path config = work_ / "rig.toml";
    std::ofstream(config) << rig_toml(work_ / "recording", work_, port_, token);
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

  std::optional<std::string> browser_binary_;
  fs::path work_;
  int port_ = 0;
  std::optional<testing::Process> daemon_;
  std::optional<testing::HeadlessBrowser> browser_;
};

const std::string kStreamRunning =
    "Number(document.getElementById('live-image').dataset.frames || 0) >= " + std::to_string(kStreamFrames);
const std::string kStatusShown =
    "['live', 'degraded'].includes(document.getElementById('rig-state').textContent) && "
    "document.querySelectorAll('#cameras tbody tr').length === 2";

TEST_F(ConsoleBrowserTest, ShowsTheStreamAndTheStatusAndRebuildsOnAClick) {
  ASSERT_NO_FATAL_FAILURE(start_daemon(""));
  auto page = open_console();
  ASSERT_TRUE(page) << testing::read_all(work_ / "browser" / "chromium.log");
  ASSERT_TRUE(until(*page, kStreamRunning)) << page->evaluate("document.body.innerText").dump();
  ASSERT_TRUE(until(*page, kStatusShown)) << page->evaluate("document.body.innerText").dump();
  EXPECT_EQ(page->evaluate("[...document.querySelectorAll('#cameras tbody tr')].map((r) => r.dataset.camera).sort().join()"),
            "fisheye,viewport");

  // After the start-up build (this recording has no calibration frame, so it fails and
  // the rig runs without a map): the next build is the click's.
  ASSERT_TRUE(eventually([&] { return builds_done("") >= 1; }, kPageTimeout));
  page->evaluate("document.getElementById('action-rebuild').click()");
  EXPECT_TRUE(until(*page, "document.getElementById('action-result').textContent.startsWith('rebuild requested')"));
  EXPECT_TRUE(eventually(
      [&] {
        const auto s = status("");
        return s && (*s)["rebuild"]["last"].is_object() && (*s)["rebuild"]["last"]["trigger"] == "request";
      },
      kPageTimeout));
  EXPECT_TRUE(until(*page, "document.getElementById('rebuild-phase').textContent.startsWith('last: ')"));
  EXPECT_TRUE(page->evaluate("document.getElementById('error-banner').hidden").get<bool>())
      << page->evaluate("document.getElementById('error-banner').textContent");

  // The screenshot shows the composite where the page puts it.
  const nlohmann::json rect = page->evaluate(
      "(() => { const r = document.getElementById('live-image').getBoundingClientRect();"
      " return {x: r.x, y: r.y, w: r.width, h: r.height, dpr: window.devicePixelRatio}; })()");
  const nlohmann::json shot = page->call("Page.captureScreenshot", {{"format", "png"}});
  const std::vector<unsigned char> png = testing::base64_decode(shot["data"].get<std::string>());
  const cv::Mat image = cv::imdecode(png, cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  cv::imwrite((work_ / "console.png").string(), image);
  const double dpr = rect["dpr"].get<double>();
  const cv::Rect live = cv::Rect(static_cast<int>(rect["x"].get<double>() * dpr), static_cast<int>(rect["y"].get<double>() * dpr),
                                 static_cast<int>(rect["w"].get<double>() * dpr), static_cast<int>(rect["h"].get<double>() * dpr)) &
                        cv::Rect(0, 0, image.cols, image.rows);
  ASSERT_GT(live.area(), 0) << rect.dump();
  cv::Scalar mean, stddev;
  cv::meanStdDev(image(live), mean, stddev);
  EXPECT_GT(stddev[0] + stddev[1] + stddev[2], kMinImageStddev) << "the live image looks blank; see " << work_ / "console.png";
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
