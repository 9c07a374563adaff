// The live path: the compositor's bounded input, its use of the published map, and the
// files output.
#include "runtime/live_compositor.h"

#include <chrono>
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "core/exr_io.h"
#include "runtime/files_output.h"
#include "runtime/light_meter.h"
#include "tests/daemon/runtime_fakes.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using testing::eventually;

Frame grey_frame(std::uint64_t sequence, int value = 100) {
  Frame f;
  f.image = cv::Mat(16, 16, CV_8UC3, cv::Scalar::all(value));
  f.pixel_format = PixelFormat::kBgr8;
  f.width = 16;
  f.height = 16;
  f.sequence = sequence;
  f.timestamp_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
  return f;
}

// A state whose composite takes a while: the compositor lags behind the camera.
class SlowState final : public MapState {
 public:
  Status composite(const cv::Mat& frame, cv::Mat& out) const override {
    std::this_thread::sleep_for(20ms);
    out = frame.clone();
    return {};
  }
  Status save(const fs::path&) const override { return {}; }
  nlohmann::json summary() const override { return nlohmann::json::object(); }
};

class FailingState final : public MapState {
 public:
  Status composite(const cv::Mat& frame, cv::Mat& out) const override {
    out.create(frame.size(), frame.type());
    out.setTo(cv::Scalar::all(7));  // a partial write must not reach the output
    return fail(ErrorCode::kRuntime, "layers do not fit the frame");
  }
  Status save(const fs::path&) const override { return {}; }
  nlohmann::json summary() const override { return nlohmann::json::object(); }
};

struct Live {
  explicit Live(std::size_t capacity, LiveCompositorOptions options = {})
      : queue(capacity), compositor(queue, maps, slot, notifier, errors, options) {}
  FrameQueue queue;
  MapSlot maps;
  CompositeSlot slot;
  ServiceNotifier notifier;
  ErrorLog errors;
  LiveCompositor compositor;
};

TEST(LiveCompositor, DropsTheOldestFramesWhenItLagsAndCountsThem) {
  Live live(2);
  live.maps.publish(std::make_shared<SlowState>(), "build", "test", 0);
  live.compositor.start();
  constexpr int kFrames = 30;
  for (int i = 0; i < kFrames; ++i) {
    live.queue.push(grey_frame(static_cast<std::uint64_t>(i)));
    std::this_thread::sleep_for(2ms);  // a camera ten times faster than the composite
  }
  ASSERT_TRUE(eventually([&] { return live.queue.size() == 0; }));
  std::this_thread::sleep_for(50ms);
  const LiveCompositorStatus s = live.compositor.status();
  EXPECT_GT(s.input_dropped, 0U);
  EXPECT_EQ(s.composites + s.input_dropped, static_cast<std::uint64_t>(kFrames));
  // The newest frame is always the one shown last.
  EXPECT_EQ(live.slot.latest()->frame_sequence, static_cast<std::uint64_t>(kFrames - 1));
}

TEST(LiveCompositor, AppliesTheCurrentMapAndRecompositesTheLastFrameForANewOne) {
  Live live(2);
  live.compositor.start();
  live.queue.push(grey_frame(1));
  ASSERT_TRUE(eventually([&] { return live.slot.latest() != nullptr; }));
  EXPECT_FALSE(live.slot.latest()->with_layers);  // no map yet: the frame as it is
  // No more frames (a stale camera): a new map still shows, on the last frame.
  live.maps.publish(std::make_shared<testing::FakeState>(42), "build", "test", 0);
  ASSERT_TRUE(eventually([&] { return live.slot.latest()->with_layers; }));
  EXPECT_EQ(live.slot.latest()->image.at<cv::Vec3b>(0, 0)[0], 42);
  EXPECT_EQ(live.slot.latest()->frame_sequence, 1U);
  EXPECT_EQ(live.compositor.status().recomposited, 1U);
}

TEST(LiveCompositor, AStateThatFailsShowsTheUntouchedLiveFrame) {
  Live live(2);
  live.maps.publish(std::make_shared<FailingState>(), "build", "test", 0);
  live.compositor.start();
  live.queue.push(grey_frame(1));
  ASSERT_TRUE(eventually([&] { return live.slot.latest() != nullptr; }));
  EXPECT_FALSE(live.slot.latest()->with_layers);
  EXPECT_EQ(live.slot.latest()->image.at<cv::Vec3b>(5, 5)[0], 100);
  EXPECT_EQ(live.compositor.status().failed, 1U);
  EXPECT_EQ(live.errors.total(), 1U);
}

TEST(LiveCompositor, StopsAfterMaxFramesWithTheMap) {
  LiveCompositorOptions o;
  o.max_frames = 3;
  Live live(8, o);
  bool finished = false;
  live.compositor.set_on_finished([&] { finished = true; });
  live.queue.push(grey_frame(0));  // before the map: does not count
  live.compositor.start();
  ASSERT_TRUE(eventually([&] { return live.slot.latest() != nullptr; }));
  live.maps.publish(std::make_shared<testing::FakeState>(9), "build", "test", 0);
  for (int i = 1; i <= 6; ++i) live.queue.push(grey_frame(static_cast<std::uint64_t>(i)));
  live.compositor.join();
  EXPECT_TRUE(finished);
  EXPECT_TRUE(live.compositor.status().finished);
  EXPECT_EQ(live.compositor.status().with_layers, 3U);
}

class FilesOutputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("omnilux-files-test-" + std::to_string(::getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  static std::shared_ptr<const Composite> composite(std::uint64_t index, int value = 128) {
    auto c = std::make_shared<Composite>();
    c->image = cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(value));
    c->index = index;
    return c;
  }
  std::vector<std::string> files() const {
    std::vector<std::string> out;
    if (!fs::exists(dir_)) return out;
    for (const auto& e : fs::directory_iterator(dir_)) out.push_back(e.path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
  }

  fs::path dir_;
};

TEST_F(FilesOutputTest, WritesTheFirstAndEveryNthCompositeAsPng) {
  OutputOptions o;
  o.kind = OutputKind::kFiles;
  o.every_n = 3;
  ErrorLog errors;
  FilesOutput out(o, dir_, errors);
  for (std::uint64_t i = 1; i <= 7; ++i) {
    out.consume(composite(i));
    // Wait for each write, so that none is skipped as busy.
    ASSERT_TRUE(eventually([&] { return out.status().written + out.status().skipped == (i - 1) / 3 + 1; }));
  }
  out.finish(composite(7));
  EXPECT_EQ(files(), (std::vector<std::string>{"composite_000001.png", "composite_000004.png", "composite_000007.png"}));
  const cv::Mat back = cv::imread((dir_ / "composite_000004.png").string());
  EXPECT_EQ(back.at<cv::Vec3b>(3, 3)[1], 128);
  EXPECT_EQ(errors.total(), 0U);
}

TEST_F(FilesOutputTest, FinishWritesTheLastCompositeUnlessItWasWritten) {
  OutputOptions o;
  o.kind = OutputKind::kFiles;
  o.every_n = 100;
  ErrorLog errors;
  FilesOutput out(o, dir_, errors);
  out.consume(composite(1));
  out.consume(composite(2));
  out.finish(composite(2));
  EXPECT_EQ(files(), (std::vector<std::string>{"composite_000001.png", "composite_000002.png"}));
  out.consume(composite(3));  // after finish: ignored
  EXPECT_EQ(files().size(), 2U);
}

TEST_F(FilesOutputTest, ExrIsLinearThroughTheViewportResponse) {
  OutputOptions o;
  o.kind = OutputKind::kFiles;
  o.format = ImageFileFormat::kExr;
  ErrorLog errors;
  FilesOutput out(o, dir_, errors);
  auto c = std::make_shared<Composite>();
  c->image = cv::Mat(4, 4, CV_8UC3, cv::Scalar::all(128));
  c->index = 1;
  auto written = out.write(*c);
  ASSERT_TRUE(written.ok()) << written.error().message;
  auto image = read_exr(*written);
  ASSERT_TRUE(image.ok()) << image.error().message;
  // Half floats carry 11 significant bits.
  constexpr double kHalfRel = 1e-3;
  const double srgb = srgb_to_linear(128 / 255.0);
  EXPECT_NEAR(image->bgr.at<cv::Vec3f>(1, 1)[0], srgb, kHalfRel * srgb);

  auto lut = std::make_shared<std::vector<float>>(256);
  for (int i = 0; i < 256; ++i) (*lut)[static_cast<std::size_t>(i)] = static_cast<float>(i) / 255.0f * 2.0f;
  c->linear_lut = lut;
  c->index = 2;
  written = out.write(*c);
  ASSERT_TRUE(written.ok());
  image = read_exr(*written);
  ASSERT_TRUE(image.ok());
  EXPECT_NEAR(image->bgr.at<cv::Vec3f>(1, 1)[2], 2.0 * 128 / 255.0, kHalfRel * 2.0);
}

}  // namespace
}  // namespace omnilux
