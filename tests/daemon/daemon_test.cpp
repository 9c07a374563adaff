// The assembled runtime (runtime/daemon.h) on the replay backend with a fake map
// pipeline: start-up build, outputs, persistence, failures, reconnects, the control API,
// reload and bounded shutdown.
#include "runtime/daemon.h"

#include <chrono>
#include <filesystem>

#include <gtest/gtest.h>
#include <httplib.h>

#include "tests/daemon/notify_socket.h"
#include "tests/daemon/runtime_fakes.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using testing::eventually;
using testing::FakeControl;

// The shutdown budget of the service (SIGTERM must end the process within 2 s).
constexpr auto kStopBudget = 2000ms;

class DaemonTest : public ::testing::Test {
 protected:
  void SetUp() override {
    work_ = fs::temp_directory_path() /
            ("omnilux-daemon-test-" + std::to_string(::getpid()) + "-" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(work_);
    fs::create_directories(work_);
    recording_ = work_ / "recording";
    testing::write_test_recording(recording_);
    control_ = std::make_shared<FakeControl>();
  }
  void TearDown() override { fs::remove_all(work_); }

  std::unique_ptr<Daemon> make(const RigConfig& rig, RuntimeOptions options = {}) {
    options.http_port = 0;
    options.metering_interval = 100ms;
    options.camera.backoff_initial = 50ms;
    options.camera.backoff_max = 200ms;
    RuntimeDependencies deps;
    deps.make_pipeline = testing::fake_factory(control_);
    return std::make_unique<Daemon>(rig, options, deps);
  }

  RigConfig rig() const { return testing::test_rig(recording_, work_); }

  // A started daemon whose start-up build waits in kFakePhases[phase] (its reported
  // phase) until release_phase or a stop.
  std::unique_ptr<Daemon> held_in(std::size_t phase) {
    control_->hold_phase = static_cast<int>(phase);
    control_->release_phase = false;
    RuntimeOptions o;
    o.load_state = false;
    auto daemon = make(rig(), o);
    EXPECT_TRUE(daemon->start());
    EXPECT_TRUE(eventually([&] { return daemon->builder_status().phase == testing::kFakePhases[phase]; }));
    return daemon;
  }

  fs::path work_;
  fs::path recording_;
  std::shared_ptr<FakeControl> control_;
};

int marker_of(const Composite& c) { return c.image.at<cv::Vec3b>(0, 0)[0]; }

TEST_F(DaemonTest, RunsToMaxFramesWithTheStartupMapAndWritesOutputsAndState) {
  RuntimeOptions o;
  o.max_frames = 12;
  auto daemon = make(rig(), o);
  ASSERT_TRUE(daemon->start());
  ASSERT_TRUE(daemon->wait_finished(10s));
  EXPECT_EQ(daemon->exit_status(), 0);

  const auto map = daemon->maps().current();
  ASSERT_TRUE(map);
  EXPECT_EQ(map->origin, "build");
  EXPECT_EQ(map->trigger, "startup");
  EXPECT_EQ(control_->captures_seen.load(), 2);  // C1 and C2
  EXPECT_EQ(control_->bracket_frames_seen.load(), 4);
  const auto last = daemon->composites().latest();
  ASSERT_TRUE(last);
  EXPECT_TRUE(last->with_layers);
  EXPECT_EQ(marker_of(*last), 101);
  EXPECT_EQ(last->image.at<cv::Vec3b>(20, 20)[0], 100);  // outside the marker: the live frame
  EXPECT_GE(daemon->compositor().status().with_layers, 12U);

  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(daemon->stop(kStopBudget));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, kStopBudget);

  int pngs = 0;
  for (const auto& e : fs::directory_iterator(work_ / "out")) pngs += e.path().extension() == ".png";
  EXPECT_GE(pngs, 1);
  StateStore store(work_ / "state");
  ASSERT_EQ(store.generations().size(), 1U);
  EXPECT_TRUE(fs::exists(store.generations()[0].dir / "fake_state.json"));
}

// A further capture position (C3) is offered to the pipeline, which takes it only when it
// asks (a lamp along the C1–C2 baseline), through the same camera.
TEST_F(DaemonTest, AFurtherPositionIsTakenOnlyWhenThePipelineAsks) {
  const fs::path recording = work_ / "recording-c3";
  ASSERT_NO_FATAL_FAILURE(testing::write_test_recording(recording, true));
  RigConfig config = testing::test_rig(recording, work_);
  config.cameras[1].positions.push_back(testing::position("C3", 0.0));
  for (const bool ask : {false, true}) {
    SCOPED_TRACE(ask ? "asked" : "not asked");
    control_->ask_extra = ask;
    RuntimeOptions o;
    o.max_frames = 3;
    o.load_state = false;
    auto daemon = make(config, o);
    ASSERT_TRUE(daemon->start());
    ASSERT_TRUE(daemon->wait_finished(10s));
    EXPECT_EQ(control_->captures_seen.load(), 2) << "the build starts from C1 and C2";
    EXPECT_EQ(control_->extra_positions_seen.load(), 1);
    EXPECT_EQ(control_->extra_frames_taken.load(), ask ? static_cast<int>(testing::kBracketUs.size()) : 0);
    EXPECT_TRUE(daemon->stop(kStopBudget));
  }
}

TEST_F(DaemonTest, StartsFromTheSavedStateBeforeTheStartupBuildEnds) {
  {
    RuntimeOptions o;
    o.max_frames = 3;
    auto first = make(rig(), o);
    ASSERT_TRUE(first->start());
    ASSERT_TRUE(first->wait_finished(10s));
  }
  control_->build_ms = 3000;  // the start-up build of the second run is slow
  auto second = make(rig());
  ASSERT_TRUE(second->start());
  ASSERT_TRUE(eventually([&] {
    const auto c = second->composites().latest();
    return c && c->with_layers;
  }));
  EXPECT_EQ(marker_of(*second->composites().latest()), 101);
  EXPECT_EQ(second->maps().current()->origin, "loaded");
  // The live composite did not wait for the build: it has not ended (on a loaded machine
  // the builder thread may not have taken it up yet, so queued counts as well as running).
  const auto build = second->builder_status();
  EXPECT_TRUE(build.running || build.queued);
  EXPECT_EQ(build.builds_ok, 0);
  EXPECT_TRUE(second->stop(kStopBudget));          // and a running build does not hold the exit up
}

TEST_F(DaemonTest, AFailedRebuildKeepsTheLastGoodMapAndIsReported) {
  auto daemon = make(rig());
  ASSERT_TRUE(daemon->start());
  ASSERT_TRUE(eventually([&] { return daemon->builder_status().builds_ok == 1; }));
  control_->fail = true;
  daemon->request_rebuild();
  ASSERT_TRUE(eventually([&] { return daemon->builder_status().builds_failed == 1; }));
  EXPECT_EQ(daemon->maps().current()->generation, 1U);
  const nlohmann::json status = daemon->status();
  EXPECT_EQ(status["rebuild"]["last"]["ok"], false);
  EXPECT_EQ(status["rebuild"]["last"]["trigger"], "request");
  EXPECT_NE(status["rebuild"]["last"]["error"].get<std::string>().find("on purpose"), std::string::npos);
  EXPECT_GE(status["errors"]["total"].get<int>(), 1);
  // The live composite goes on with the kept map.
  const auto before = daemon->composites().latest()->index;
  ASSERT_TRUE(eventually([&] { return daemon->composites().latest()->index > before + 3; }));
  EXPECT_EQ(marker_of(*daemon->composites().latest()), 101);

  control_->throw_ = true;  // an exception is a failure too, not a crash
  daemon->request_rebuild();
  ASSERT_TRUE(eventually([&] { return daemon->builder_status().builds_failed == 2; }));
  EXPECT_EQ(daemon->maps().current()->generation, 1U);
  EXPECT_TRUE(daemon->stop(kStopBudget));
}

// Without any map a bounded run ends: status 1 for a failure at run time, 2 when an
// input file cannot be used, with its reason.
TEST_F(DaemonTest, ABoundedRunWithoutAnyMapEndsWithStatus1Or2ByTheFailure) {
  for (const bool bad_input : {false, true}) {
    SCOPED_TRACE(bad_input ? "bad input" : "run time");
    control_->fail = !bad_input;
    control_->fail_input = bad_input;
    RuntimeOptions o;
    o.max_frames = 5;
    auto daemon = make(rig(), o);
    ASSERT_TRUE(daemon->start());
    ASSERT_TRUE(daemon->wait_finished(10s));
    EXPECT_EQ(daemon->exit_status(), bad_input ? 2 : 1);
    if (bad_input) {
      EXPECT_EQ(daemon->exit_reason(), testing::kFakeBadInput);
    }
    EXPECT_TRUE(daemon->stop(kStopBudget));
  }
}

TEST_F(DaemonTest, ADisconnectedViewportIsRetriedWhileTheLastFrameShowsAsStale) {
  RigConfig r = rig();
  r.cameras[0].faults.disconnect_frame = 8;  // every stream vanishes at its 9th frame
  RuntimeOptions o;
  o.camera.stale_after = 100ms;
  auto daemon = make(r, o);
  ASSERT_TRUE(daemon->start());
  bool seen_stale = false;
  ASSERT_TRUE(eventually([&] {
    for (const CameraWorkerStatus& s : daemon->camera_status()) {
      if (s.name == "viewport" && s.stale && s.link == CameraLink::kReconnecting) seen_stale = true;
    }
    const nlohmann::json status = daemon->status();
    return seen_stale && status["cameras"][1]["reconnects"].get<int>() >= 2;
  }));
  // Composites went on being served (the last frame) and the process is fine.
  EXPECT_TRUE(daemon->composites().latest());
  EXPECT_GE(daemon->errors().total(), 1U);
  EXPECT_TRUE(daemon->stop(kStopBudget));
}

// Under systemd (Type=notify), a rig whose viewport gives no frame must still be
// reported ready, or the unit would be failed and restarted instead of saying why.
TEST_F(DaemonTest, IsReadyForSystemdBeforeAnyFrameComes) {
  testing::NotifySocket socket;
  ::setenv("NOTIFY_SOCKET", socket.path().c_str(), 1);
  RigConfig r = rig();
  r.cameras[0].device = (work_ / "no-such-recording").string();
  auto daemon = make(r);
  ASSERT_TRUE(daemon->start());
  const std::vector<std::string> sent = socket.drain();
  ::unsetenv("NOTIFY_SOCKET");
  ASSERT_FALSE(sent.empty());
  EXPECT_EQ(sent.front(), "READY=1\nSTATUS=started: waiting for the viewport's first frame");
  EXPECT_FALSE(daemon->composites().latest());
  EXPECT_TRUE(daemon->stop(kStopBudget));
}

TEST_F(DaemonTest, ControlApiAnswersWithTheTokenAndRefusesWithout) {
  RigConfig r = rig();
  r.daemon.http_token = "s3cret";
  auto daemon = make(r);
  ASSERT_TRUE(daemon->start());
  ASSERT_TRUE(eventually([&] { return daemon->builder_status().builds_ok == 1; }));
  httplib::Client client("127.0.0.1", daemon->http_port());

  auto refused = client.Get("/status");
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 401);
  EXPECT_EQ(client.Post("/rebuild")->status, 401);

  const httplib::Headers auth = {{"Authorization", "Bearer s3cret"}};
  auto status = client.Get("/status", auth);
  ASSERT_TRUE(status);
  ASSERT_EQ(status->status, 200);
  const nlohmann::json j = nlohmann::json::parse(status->body);
  EXPECT_EQ(j["cameras"].size(), 2U);
  EXPECT_EQ(j["map"]["generation"], 1);
  EXPECT_TRUE(j["compositor"]["latency_ms"].contains("p99"));
  EXPECT_TRUE(j["drops"].contains("compositor_queue"));

  auto metrics = client.Get("/metrics", auth);
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("omnilux_composites_total"), std::string::npos);
  EXPECT_NE(metrics->body.find("omnilux_frame_latency_seconds_bucket"), std::string::npos);
  EXPECT_NE(metrics->body.find("omnilux_camera_connected{camera=\"viewport\"} 1"), std::string::npos);

  auto snapshot = client.Get("/snapshot.png", auth);
  ASSERT_TRUE(snapshot);
  EXPECT_EQ(snapshot->status, 200);
  EXPECT_EQ(snapshot->body.substr(1, 3), "PNG");

  // The live path's history gains a sample a second, with the compositor's figures.
  nlohmann::json samples;
  ASSERT_TRUE(eventually([&] {
    auto history = client.Get("/history.json", auth);
    if (!history || history->status != 200) return false;
    samples = nlohmann::json::parse(history->body)["samples"];
    return samples.size() >= 2 && samples.back()["fps"].get<double>() > 0;
  }));
  EXPECT_LT(samples.front()["unix_ms"].get<std::int64_t>(), samples.back()["unix_ms"].get<std::int64_t>());
  EXPECT_GE(samples.back()["p99_ms"].get<double>(), samples.back()["p50_ms"].get<double>());
  EXPECT_EQ(client.Get("/history.json")->status, 401);

  auto rebuild = client.Post("/rebuild", auth, "", "text/plain");
  ASSERT_TRUE(rebuild);
  EXPECT_EQ(rebuild->status, 202);
  ASSERT_TRUE(eventually([&] { return daemon->builder_status().builds_ok == 2; }));
  EXPECT_EQ(daemon->maps().current()->trigger, "request");
  EXPECT_TRUE(daemon->stop(kStopBudget));
}

TEST_F(DaemonTest, ReloadRestartsOnlyWhatChangedAndKeepsTheConfigOnFailure) {
  auto daemon = make(rig());
  ASSERT_TRUE(daemon->start());
  ASSERT_TRUE(eventually([&] { return daemon->builder_status().builds_ok == 1; }));
  auto viewport_frames = [&] {
    for (const CameraWorkerStatus& s : daemon->camera_status()) {
      if (s.name == "viewport") return s.frames;
    }
    return std::uint64_t{0};
  };
  ASSERT_TRUE(eventually([&] { return viewport_frames() >= 10; }));

  // Objects changed: a re-render, no camera restarted.
  RigConfig next = rig();
  next.objects.push_back(ObjectOptions{});
  next.objects.back().name = "ball";
  const std::uint64_t before = viewport_frames();
  ASSERT_TRUE(daemon->reload(next));
  ASSERT_TRUE(eventually([&] { return daemon->maps().current()->generation == 2; }));
  EXPECT_EQ(daemon->maps().current()->origin, "rerender");
  EXPECT_EQ(control_->rerenders.load(), 1);
  EXPECT_EQ(control_->builds.load(), 1);
  EXPECT_GE(viewport_frames(), before);  // the same worker, still counting

  // The viewport's options changed: that camera alone restarts (its count starts over).
  next.cameras[0].exposure_us = 5000;
  ASSERT_TRUE(daemon->reload(next));
  EXPECT_LT(viewport_frames(), before);
  EXPECT_EQ(daemon->config().cameras[0].exposure_us, 5000);

  // A pipeline that cannot be made for the new config: nothing changes.
  const RigConfig running = daemon->config();
  RigConfig unbuildable = next;
  unbuildable.objects.back().name = testing::kUnbuildableObject;
  EXPECT_FALSE(daemon->reload(unbuildable));
  EXPECT_EQ(daemon->config(), running);
  // A file that does not parse never reaches reload(): recorded, the config stays.
  daemon->reload_failed("rig.toml:3:1: cameras[0].name: required");
  EXPECT_EQ(daemon->config(), running);
  const nlohmann::json status = daemon->status();
  EXPECT_EQ(status["config"]["reloads_failed"], 2);
  EXPECT_NE(status["config"]["last_reload_error"].get<std::string>().find("cameras[0].name"), std::string::npos);
  EXPECT_TRUE(daemon->stop(kStopBudget));
}

// [render] relight is a render option: changing it re-renders (and so keeps, or drops,
// the light transfer), as any of them does.
TEST_F(DaemonTest, ChangingRelightOnReloadReRenders) {
  auto daemon = make(rig());
  ASSERT_TRUE(daemon->start());
  ASSERT_TRUE(eventually([&] { return daemon->builder_status().builds_ok == 1; }));
  RigConfig next = rig();
  next.render.relight = false;
  ASSERT_TRUE(daemon->reload(next));
  ASSERT_TRUE(eventually([&] { return daemon->maps().current()->generation == 2; }));
  EXPECT_EQ(daemon->maps().current()->origin, "rerender");
  EXPECT_EQ(control_->builds.load(), 1);
  EXPECT_TRUE(daemon->stop(kStopBudget));
}

TEST_F(DaemonTest, AFilesOutputChangeOnReloadTakesEffect) {
  auto daemon = make(rig());
  ASSERT_TRUE(daemon->start());
  RigConfig next = rig();
  next.outputs[0].dir = (work_ / "out2").string();
  next.outputs[0].every_n = 1;
  ASSERT_TRUE(daemon->reload(next));
  ASSERT_TRUE(eventually([&] { return fs::exists(work_ / "out2") && !fs::is_empty(work_ / "out2"); }));
  EXPECT_TRUE(daemon->stop(kStopBudget));
}

// A light change relit at once: /status says the map in use is relit and with what error,
// the full build replaces it, and the latency from the capture's end to the first
// composite with each state is measured.
TEST_F(DaemonTest, ARelitStateShowsInStatusAndBothLatenciesAreMeasured) {
  auto daemon = make(rig());
  ASSERT_TRUE(daemon->start());
  auto last_number = [&](const char* key) {
    const nlohmann::json last = daemon->status()["rebuild"]["last"];
    return last.is_object() && last[key].is_number() ? last[key].get<double>() : -1.0;
  };
  // A plain build: a full latency, no relit one.
  ASSERT_TRUE(eventually([&] { return last_number("full_latency_s") > 0; }));
  EXPECT_TRUE(daemon->status()["rebuild"]["last"]["relight_latency_s"].is_null());
  EXPECT_EQ(daemon->status()["map"]["relit"], false);
  EXPECT_TRUE(daemon->status()["map"]["estimated_rel_error"].is_null());

  control_->relight = true;
  control_->hold_full = true;
  daemon->request_rebuild();
  const int relit_marker = 102 + testing::kRelitMarkerOffset;
  ASSERT_TRUE(eventually([&] {
    const auto c = daemon->composites().latest();
    return c && marker_of(*c) == relit_marker;
  }));
  nlohmann::json status = daemon->status();
  EXPECT_EQ(status["map"]["relit"], true);
  EXPECT_EQ(status["map"]["origin"], "relight");
  EXPECT_EQ(status["map"]["estimated_rel_error"], testing::kFakeRelightError);
  EXPECT_EQ(status["rebuild"]["interim_generation"], 2);
  EXPECT_EQ(status["rebuild"]["running"], true);
  EXPECT_NE(daemon->metrics().find("omnilux_map_relit 1"), std::string::npos);

  control_->hold_full = false;
  ASSERT_TRUE(eventually([&] {
    const auto c = daemon->composites().latest();
    return daemon->builder_status().builds_ok == 2 && c && marker_of(*c) == 102 && last_number("full_latency_s") > 0;
  }));
  status = daemon->status();
  EXPECT_EQ(status["map"]["relit"], false);
  EXPECT_EQ(status["map"]["generation"], 3);
  const nlohmann::json last = status["rebuild"]["last"];
  EXPECT_EQ(last["interim_generation"], 2);
  EXPECT_EQ(last["relight_estimated_rel_error"], testing::kFakeRelightError);
  ASSERT_TRUE(last["relight_latency_s"].is_number()) << last.dump();
  EXPECT_GT(last["relight_latency_s"].get<double>(), 0);
  // The full state was released only after the relit one was on show.
  EXPECT_LT(last["relight_latency_s"].get<double>(), last["full_latency_s"].get<double>());
  EXPECT_TRUE(daemon->stop(kStopBudget));
}

TEST_F(DaemonTest, StopIsBoundedWhileABuildRunsAndCamerasStream) {
  control_->build_ms = 30000;
  auto daemon = make(rig());
  ASSERT_TRUE(daemon->start());
  ASSERT_TRUE(eventually([&] { return daemon->builder_status().running; }));
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(daemon->stop(kStopBudget));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, kStopBudget);
}

// Two daemons configured on one state folder: the second refuses to start (a
// configuration problem, exit 2 as a process), naming the folder and the holder.
TEST_F(DaemonTest, ASecondDaemonOnTheSameStateFolderIsRefused) {
  auto first = make(rig());
  ASSERT_TRUE(first->start());
  auto second = make(rig());
  const Status refused = second->start();
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::kInvalidInput);
  EXPECT_EQ(exit_status(refused.error().code), 2);
  EXPECT_NE(refused.error().message.find((work_ / "state").string()), std::string::npos) << refused.error().message;
  EXPECT_NE(refused.error().message.find("(pid " + std::to_string(::getpid()) + ")"), std::string::npos)
      << refused.error().message;
  EXPECT_TRUE(second->stop(kStopBudget));
  EXPECT_TRUE(first->stop(kStopBudget));
  first.reset();  // the folder is free again once its daemon is gone
  auto third = make(rig());
  EXPECT_TRUE(third->start());
  EXPECT_TRUE(third->stop(kStopBudget));
}


// A stop (SIGTERM) in each phase of a rebuild ends the daemon within its budget, the
// build cancelled rather than failed; the test waits on the builder's reported phase.
TEST_F(DaemonTest, AStopInEveryPhaseOfARebuildIsBounded) {
  for (std::size_t phase = 0; phase < testing::kFakePhases.size(); ++phase) {
    SCOPED_TRACE(testing::kFakePhases[phase]);
    auto daemon = held_in(phase);
    if (HasFailure()) return;
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_TRUE(daemon->stop(kStopBudget));
    EXPECT_LT(std::chrono::steady_clock::now() - t0, kStopBudget);
    EXPECT_EQ(daemon->builder_status().builds_failed, 0U);
  }
}

// A reload (SIGHUP) in each phase of a rebuild: a good config is taken (its job queued
// behind the running one), a config the pipeline cannot be made for is refused, and
// the daemon goes on to publish the running build.
TEST_F(DaemonTest, AReloadInEveryPhaseOfARebuildKeepsTheDaemonRunning) {
  for (std::size_t phase = 0; phase < testing::kFakePhases.size(); ++phase) {
    SCOPED_TRACE(testing::kFakePhases[phase]);
    auto daemon = held_in(phase);
    if (HasFailure()) return;
    RigConfig bad = rig();
    bad.objects.push_back(ObjectOptions{});
    bad.objects.back().name = testing::kUnbuildableObject;
    EXPECT_FALSE(daemon->reload(bad));
    EXPECT_EQ(daemon->config(), rig());
    RigConfig good = rig();
    good.objects.push_back(ObjectOptions{});
    good.objects.back().name = "ball";
    EXPECT_TRUE(daemon->reload(good));
    EXPECT_EQ(daemon->config(), good);
    control_->release_phase = true;
    ASSERT_TRUE(eventually([&] { return daemon->builder_status().builds_ok >= 1; }));
    EXPECT_TRUE(daemon->maps().current());
    EXPECT_TRUE(daemon->stop(kStopBudget));
  }
}

}  // namespace
}  // namespace omnilux
