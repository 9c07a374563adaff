// The map builder's triggers and failure handling, with a fake rig and a fake pipeline.
#include "runtime/map_builder.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "tests/daemon/runtime_fakes.h"

namespace omnilux {
namespace {

using namespace std::chrono_literals;
using testing::eventually;
using testing::FakeControl;

class FakeRig final : public CaptureRig {
 public:
  Result<std::vector<FisheyeBracket>> capture(const std::stop_token& stop, const ProgressFn& progress) override {
    ++captures;
    progress("capturing", 0.5);
    while (hold_capture) {  // a camera that takes its time, as the daemon's await does
      if (stop.stop_requested()) return fail(ErrorCode::kCancelled, "stopped");
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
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
  std::atomic<bool> hold_capture{false};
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

// A first build (nothing to relight), then a build whose relight `control` steers.
void build_twice(Fixture& f) {
  f.builder.start();
  f.builder.request(MapBuilder::Job::kBuild, "startup");
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_ok == 1 && !f.builder.status().running; }));
  f.control->relight = true;
  f.builder.request(MapBuilder::Job::kBuild, "light");
}

TEST(MapBuilder, AnInterimRelitStateIsPublishedFirstThenReplacedByTheFullOne) {
  Fixture f(no_triggers());
  const auto work = std::filesystem::temp_directory_path() / ("omnilux-builder-test-" + std::to_string(::getpid()));
  std::filesystem::remove_all(work);
  auto store = std::make_shared<StateStore>(work);
  ASSERT_TRUE(store->prepare());
  f.builder.set_store(store);
  f.control->hold_full = true;
  ASSERT_NO_FATAL_FAILURE(build_twice(f));

  ASSERT_TRUE(eventually([&] { return f.maps.current()->generation == 2; }));
  const auto interim = f.maps.current();
  EXPECT_EQ(interim->origin, "relight");
  EXPECT_EQ(interim->trigger, "light");
  EXPECT_TRUE(summary_relit(interim->summary));
  EXPECT_EQ(summary_relit_error(interim->summary), testing::kFakeRelightError);
  MapBuilderStatus running = f.builder.status();
  EXPECT_TRUE(running.running);
  EXPECT_EQ(running.interim_generation, 2U);
  EXPECT_EQ(running.relit, 1U);

  f.control->hold_full = false;
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_ok == 2 && !f.builder.status().running; }));
  const auto full = f.maps.current();
  EXPECT_EQ(full->generation, 3U);
  EXPECT_EQ(full->origin, "build");
  EXPECT_FALSE(summary_relit(full->summary));
  EXPECT_EQ(full->summary["value"], 102);
  const MapBuilderStatus done = f.builder.status();
  ASSERT_TRUE(done.last);
  EXPECT_EQ(done.last->generation, 3U);
  EXPECT_EQ(done.last->interim_generation, 2U);
  ASSERT_TRUE(done.last->relight_estimated_rel_error);
  EXPECT_EQ(*done.last->relight_estimated_rel_error, testing::kFakeRelightError);
  EXPECT_TRUE(done.last->relight_ms);
  EXPECT_EQ(done.interim_generation, 0U);
  EXPECT_GT(done.last->capture_end_ns, 0);
  // Only full states are saved: the two builds, not the interim between them.
  const std::vector<StateGeneration> saved = store->generations();
  ASSERT_EQ(saved.size(), 2U);
  for (const StateGeneration& g : saved) {
    std::ifstream in(g.dir / "fake_state.json");
    const int value = nlohmann::json::parse(in)["value"].get<int>();
    EXPECT_LT(value, testing::kRelitMarkerOffset + 101) << g.dir;
  }
  f.builder.request_stop();
  f.builder.join();
  std::filesystem::remove_all(work);
}

TEST(MapBuilder, ARefusedRelightFallsBackToTheFullBuild) {
  Fixture f(no_triggers());
  f.control->relight_refused = true;
  ASSERT_NO_FATAL_FAILURE(build_twice(f));
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_ok == 2 && !f.builder.status().running; }));
  EXPECT_EQ(f.maps.current()->generation, 2U);
  EXPECT_EQ(f.maps.current()->origin, "build");
  const MapBuilderStatus s = f.builder.status();
  EXPECT_EQ(s.relit, 0U);
  EXPECT_EQ(s.last->interim_generation, 0U);
  EXPECT_FALSE(s.last->relight_ms);
  EXPECT_EQ(f.errors.total(), 0U);  // a refusal is no failure
}

TEST(MapBuilder, AStopDuringTheRelightKeepsTheStateInUse) {
  Fixture f(no_triggers());
  f.control->hold_relight = true;
  ASSERT_NO_FATAL_FAILURE(build_twice(f));
  ASSERT_TRUE(eventually([&] { return f.builder.status().phase == "relight"; }));
  f.builder.request_stop();
  EXPECT_TRUE(f.builder.join_until(std::chrono::steady_clock::now() + 1s));
  EXPECT_EQ(f.maps.current()->generation, 1U);
  EXPECT_EQ(f.builder.status().builds_failed, 0U);
  EXPECT_EQ(f.errors.total(), 0U);
}

TEST(MapBuilder, AStopAfterTheInterimKeepsTheRelitState) {
  Fixture f(no_triggers());
  f.control->hold_full = true;
  ASSERT_NO_FATAL_FAILURE(build_twice(f));
  ASSERT_TRUE(eventually([&] { return f.maps.current()->generation == 2; }));
  f.builder.request_stop();
  EXPECT_TRUE(f.builder.join_until(std::chrono::steady_clock::now() + 1s));
  EXPECT_EQ(f.maps.current()->generation, 2U);
  EXPECT_TRUE(summary_relit(f.maps.current()->summary));
  EXPECT_EQ(f.builder.status().builds_failed, 0U);
  EXPECT_EQ(f.builder.status().builds_ok, 1U);
}

TEST(MapBuilder, AFullBuildFailingAfterTheInterimKeepsTheRelitState) {
  Fixture f(no_triggers());
  f.control->hold_full = true;
  ASSERT_NO_FATAL_FAILURE(build_twice(f));
  ASSERT_TRUE(eventually([&] { return f.maps.current()->generation == 2; }));
  f.control->fail = true;
  f.control->hold_full = false;
  ASSERT_TRUE(eventually([&] { return f.builder.status().builds_failed == 1; }));
  EXPECT_EQ(f.maps.current()->generation, 2U);
  EXPECT_EQ(f.builder.status().last->interim_generation, 2U);
  ASSERT_EQ(f.errors.recent().size(), 1U);
  EXPECT_NE(f.errors.recent().back().message.find("keeping map generation 2 (relit)"), std::string::npos)
      << f.errors.recent().back().message;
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

TEST(MapBuilder, AStopDuringTheCaptureIsPromptAndNotAFailure) {
  Fixture f(no_triggers());
  f.rig.hold_capture = true;
  f.builder.start();
  f.builder.request(MapBuilder::Job::kBuild, "startup");
  ASSERT_TRUE(eventually([&] { return f.builder.status().phase == "capturing"; }));
  f.builder.request_stop();
  EXPECT_TRUE(f.builder.join_until(std::chrono::steady_clock::now() + 1s));
  EXPECT_EQ(f.builder.status().builds_failed, 0U);
  EXPECT_EQ(f.errors.total(), 0U);
}

}  // namespace
}  // namespace omnilux
