// The map builder's triggers and failure handling, with a fake rig and a fake pipeline.
#include "daemon/runtime/map_builder.h"

#include <atomic>
#include <chrono>

#include <gtest/gtest.h>

#include "tests/daemon/runtime_fakes.h"

namespace omnilux {
namespace {

using namespace std::chrono_literals;
using testing::eventually;
using testing::FakeControl;

class FakeRig final : public CaptureRig {
 public:
  Result<std::vector<FisheyeBracket>> capture(const std::stop_token&, const ProgressFn& progress) override {
    ++captures;
    progress("capturing", 0.5);
    if (fail_capture) return fail(ErrorCode::kDisconnected, "camera 'fisheye' is reconnecting");
    return std::vector<FisheyeBracket>(2);
  }
  std::optional<double> meter(const std::stop_token&) override {
    ++meterings;
    return reading.load();
  }
  std::shared_ptr<const Frame> viewport_frame() override { return nullptr; }

  std::atomic<int> captures{0};
  std::atomic<int> meterings{0};
  std::atomic<double> reading{1.0};
  std::atomic<bool> fail_capture{false};
};

struct Fixture {
  explicit Fixture(MapBuilderOptions options) : builder(rig, maps, errors, notifier, options) {
    builder.set_pipeline(std::make_shared<testing::FakePipeline>(control));
  }
  std::shared_ptr<FakeControl> control = std::make_shared<FakeControl>();
  FakeRig rig;
  MapSlot maps;
  ErrorLog errors;
  ServiceNotifier notifier;
  MapBuilder builder;
};

MapBuilderOptions no_triggers() {
  MapBuilderOptions o;
  o.rebuild_interval_s = 0;
  o.light_change_threshold = 0;
  return o;
}

TEST(MapBuilder, ARequestBuildsAndPublishesTheNextGeneration) {
  Fixture f(no_triggers());
  f.builder.start();
  f.builder.request(MapBuilder::Job::kBuild, "startup");
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_ok == 1; }));
  const auto map = f.maps.current();
  ASSERT_TRUE(map);
  EXPECT_EQ(map->generation, 1U);
  EXPECT_EQ(map->summary["value"], 101);
  EXPECT_EQ(f.builder.status().last->trigger, "startup");
  EXPECT_EQ(f.builder.status().last->kind, "build");
}

TEST(MapBuilder, RequestsDuringABuildQueueOneMore) {
  Fixture f(no_triggers());
  f.control->build_ms = 300;
  f.builder.start();
  f.builder.request(MapBuilder::Job::kBuild, "startup");
  ASSERT_TRUE(eventually([&] { return f.builder.status().running; }));
  for (int i = 0; i < 5; ++i) f.builder.request(MapBuilder::Job::kBuild, "request");
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_ok == 2 && !f.builder.status().running; }));
  std::this_thread::sleep_for(400ms);  // longer than a build: a third would have started
  EXPECT_EQ(f.control->builds.load(), 2);
}

TEST(MapBuilder, TheIntervalTriggersRebuilds) {
  MapBuilderOptions o = no_triggers();
  o.rebuild_interval_s = 0.05;
  Fixture f(o);
  f.builder.start();
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_ok >= 3; }));
  EXPECT_EQ(f.builder.status().last->trigger, "interval");
}

TEST(MapBuilder, AChangeOfLightTriggersARebuild) {
  MapBuilderOptions o = no_triggers();
  o.light_change_threshold = 0.2;
  o.metering_interval = 20ms;
  o.light_confirmations = 2;
  Fixture f(o);
  f.builder.start();
  f.builder.request(MapBuilder::Job::kBuild, "startup");
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_ok == 1; }));
  // Readings within the threshold: no rebuild.
  f.rig.reading = 1.1;
  const int before = f.rig.meterings.load();
  ASSERT_TRUE(eventually([&] { return f.rig.meterings.load() >= before + 5; }));
  EXPECT_EQ(f.builder.status().builds_ok, 1U);
  // The light moved by more than the threshold.
  f.rig.reading = 2.0;
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_ok == 2; }));
  EXPECT_EQ(f.builder.status().last->trigger, "light");
  ASSERT_TRUE(f.builder.status().light_baseline);
  EXPECT_DOUBLE_EQ(*f.builder.status().light_baseline, 2.0);  // re-based on the new map's light
}

TEST(MapBuilder, AFailedCaptureOrBuildKeepsTheMapAndCounts) {
  Fixture f(no_triggers());
  f.builder.start();
  f.builder.request(MapBuilder::Job::kBuild, "startup");
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_ok == 1; }));
  f.rig.fail_capture = true;
  f.builder.request(MapBuilder::Job::kBuild, "request");
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_failed == 1; }));
  EXPECT_NE(f.builder.status().last->error.find("reconnecting"), std::string::npos);
  f.rig.fail_capture = false;
  f.control->throw_ = true;
  f.builder.request(MapBuilder::Job::kBuild, "request");
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_failed == 2; }));
  EXPECT_NE(f.builder.status().last->error.find("exploded"), std::string::npos);
  EXPECT_EQ(f.maps.current()->generation, 1U);
  EXPECT_EQ(f.builder.status().last_ok->generation, 1U);
  EXPECT_EQ(f.errors.total(), 2U);
}

TEST(MapBuilder, AReRenderWithoutAMapBecomesABuild) {
  Fixture f(no_triggers());
  f.builder.start();
  f.builder.request(MapBuilder::Job::kRerender, "config");
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_ok == 1; }));
  EXPECT_EQ(f.builder.status().last->kind, "build");
  f.builder.request(MapBuilder::Job::kRerender, "config");
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_ok == 2; }));
  EXPECT_EQ(f.builder.status().last->kind, "rerender");
  EXPECT_EQ(f.maps.current()->summary["value"], 102);  // the built 101, re-rendered
  EXPECT_EQ(f.rig.captures.load(), 1);                  // no new brackets for a re-render
}

TEST(MapBuilder, StopCancelsARunningBuildPromptly) {
  Fixture f(no_triggers());
  f.control->build_ms = 60000;
  f.builder.start();
  f.builder.request(MapBuilder::Job::kBuild, "startup");
  ASSERT_TRUE(eventually([&] { return f.builder.status().running; }));
  f.builder.request_stop();
  EXPECT_TRUE(f.builder.join_until(std::chrono::steady_clock::now() + 1s));
  EXPECT_EQ(f.builder.status().builds_failed, 0U);  // a cancel is not a failure
  EXPECT_EQ(f.errors.total(), 0U);
}

}  // namespace
}  // namespace omnilux
