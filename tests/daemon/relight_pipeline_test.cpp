// The relight path of the real map pipeline, in the daemon, on a half-size replay of the
// simulated lab: a rebuild under the same light relights the layers in use at once
// (an interim state, close to them, not saved), then its full render replaces it; a
// state loaded from disk has no light transfer, so its first rebuild renders in full.
// The states' images and probes, which the console shows, built and loaded.
#include <unistd.h>

#include <chrono>
#include <filesystem>

#include <gtest/gtest.h>

#include "app/frame_convert.h"
#include "app/sato_pipeline.h"
#include "bench/bench_rig.h"
#include "drivers/recording.h"
#include "render/composite_metrics.h"
#include "runtime/daemon.h"
#include "sim/scene_loader.h"
#include "sim/sim_recording.h"
#include "sim/sim_rig.h"
#include "tests/daemon/lab_replay.h"
#include "tests/daemon/runtime_fakes.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using testing::eventually;

// A build (calibration, merge, map, render) on a loaded 2-core machine ends well within this.
constexpr auto kBuildTimeout = 300000ms;
// The same brackets give the same map: every component's scale is 1, so the relit
// layers are the full render's sums regrouped; what is left is float rounding and the
// probes' estimate, far below these.
constexpr double kMaxRelitErrorSameLight = 0.01;
constexpr double kMinRelitAgreementDb = 45;

class RelightPipelineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    work_ = fs::temp_directory_path() / ("omnilux-relight-test-" + std::to_string(::getpid()));
    fs::remove_all(work_);
    testing::LabReplay lab;
    ASSERT_NO_FATAL_FAILURE(testing::write_lab_replay(work_, lab));
    config_ = lab.config;
    table_centre_ = lab.table_centre;
    table_centre_pixel_ = lab.table_centre_pixel;
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(work_);
  }

  std::unique_ptr<Daemon> start(bool load_state) {
    RuntimeOptions runtime;
    runtime.load_state = load_state;
    runtime.http_port = 0;
    RuntimeDependencies dependencies;
    dependencies.make_pipeline = make_sato_pipeline;
    auto daemon = std::make_unique<Daemon>(config_, runtime, dependencies);
    const Status started = daemon->start();
    if (!started) {
      ADD_FAILURE() << started.error().message;
      return nullptr;
    }
    return daemon;
  }

  // Asks for a rebuild after `done` builds and waits for it, holding the interim state
  // it publishes, if any.
  std::shared_ptr<const PublishedMap> rebuild(Daemon& daemon, std::uint64_t done) {
    daemon.request_rebuild();
    std::shared_ptr<const PublishedMap> interim;
    EXPECT_TRUE(eventually(
        [&] {
          const auto current = daemon.maps().current();
          if (current && current->origin == "relight") interim = current;
          const MapBuilderStatus b = daemon.builder_status();
          return b.builds_ok + b.builds_failed > done && !b.running;
        },
        kBuildTimeout));
    return interim;
  }

  cv::Mat viewport_frame() const {
    const Recording recording = Recording::open(work_ / "recording").value();
    const RecordedFrame& f =
        recording.manifest().frames[recording.manifest().frames_of(config_.cameras.front().name, FrameRole::kViewport)[0]];
    return to_bgr8(recording.load_image(f).value(), f.pixel_format).value();
  }

  fs::path work_;
  RigConfig config_;
  Eigen::Vector3d table_centre_;
  Eigen::Vector2d table_centre_pixel_;  // as the true viewport sees it
};

TEST_F(RelightPipelineTest, ARebuildShowsTheRelitLayersFirstAndALoadedStateRendersInFull) {
  std::shared_ptr<const PublishedMap> first;
  {
    auto daemon = start(false);
    ASSERT_TRUE(eventually([&] { return daemon->builder_status().builds_ok == 1; }, kBuildTimeout));
    first = daemon->maps().current();
    const nlohmann::json& layers = first->summary["layers"];
    EXPECT_EQ(layers["relit"], false);
    EXPECT_GT(layers["transfer_bytes"].get<double>(), 0) << layers.dump(2);
    EXPECT_GT(layers["components"].get<int>(), 0) << layers.dump(2);
    for (const char* part : {"classify", "e1_grid", "objects", "table"}) {
      EXPECT_TRUE(layers["parts"][part].contains("cpu_s")) << part << ": " << layers.dump(2);
    }
    EXPECT_GT(first->summary["stage_ms"]["capture"].get<double>(), 0);

    const std::shared_ptr<const PublishedMap> interim = rebuild(*daemon, 1);
    ASSERT_TRUE(interim) << daemon->status()["rebuild"].dump(2);
    const MapBuilderStatus b = daemon->builder_status();
    ASSERT_TRUE(b.last && b.last->ok) << (b.last ? b.last->error : "");
    EXPECT_EQ(interim->generation, 2U);
    EXPECT_EQ(b.last->generation, 3U);
    EXPECT_EQ(b.last->interim_generation, 2U);
    const nlohmann::json& relit = interim->summary["layers"];
    EXPECT_EQ(relit["relit"], true);
    EXPECT_LT(relit["estimated_rel_error"].get<double>(), kMaxRelitErrorSameLight) << relit.dump(2);
    for (const char* key : {"relight_ms", "components", "transfer_bytes"}) EXPECT_TRUE(relit.contains(key)) << key;
    EXPECT_EQ(b.last->summary["relight"]["published"], true) << b.last->summary["relight"].dump(2);
    EXPECT_TRUE(b.last->summary["stage_ms"].contains("relight"));
    // The board image is the first build's: under another light it would link wrongly,
    // so the rebuild keeps the first link (the live exposure is locked: the same scale).
    EXPECT_EQ(b.last->summary["photometric_link"].value("kept_from_generation_before", false), true)
        << b.last->summary["photometric_link"].dump(2);
    EXPECT_EQ(b.last->summary["layers"]["photometric_scale"], layers["photometric_scale"]);
    ASSERT_TRUE(eventually([&] { return daemon->builder_status().last->full_latency_s.has_value(); }));
    const RebuildRecord record = *daemon->builder_status().last;
    ASSERT_TRUE(record.relight_latency_s);
    EXPECT_LT(*record.relight_latency_s, *record.full_latency_s);

    // The relit layers composite a frame as the layers they were relit from do.
    const cv::Mat frame = viewport_frame();
    cv::Mat before, after;
    ASSERT_TRUE(first->state->composite(frame, before));
    ASSERT_TRUE(interim->state->composite(frame, after));
    const cv::Mat everywhere(frame.size(), CV_8UC1, cv::Scalar(255));
    EXPECT_GT(masked_psnr_db(before, after, everywhere, composite_peak(before)), kMinRelitAgreementDb);
    EXPECT_TRUE(daemon->stop());
  }
  // Only the full states were saved.
  EXPECT_EQ(StateStore(work_ / "state").generations().size(), 2U);

  // A restart loads the last full state, which has no transfer: a full render.
  auto daemon = start(true);
  ASSERT_EQ(daemon->maps().current()->origin, "loaded");
  const std::uint64_t startup = 1;  // the start-up build runs too
  ASSERT_TRUE(eventually([&] { return daemon->builder_status().builds_ok >= startup; }, kBuildTimeout));
  const MapBuilderStatus after_startup = daemon->builder_status();
  EXPECT_EQ(after_startup.relit, 0U);
  EXPECT_EQ(after_startup.last->summary["relight"]["published"], false);
  EXPECT_NE(after_startup.last->summary["relight"]["reason"].get<std::string>().find("no light transfer"),
            std::string::npos)
      << after_startup.last->summary["relight"].dump();
  EXPECT_TRUE(daemon->stop());
}

// The board calibration's error at the table, over the viewport's distance to it: the
// point a probe looks from is where the calibrated camera, not the truth, sees the pixel.
constexpr double kProbePointToleranceM = 0.02;

bool all_8bit_colour(const cv::Mat& m) { return !m.empty() && m.type() == CV_8UC3; }

TEST_F(RelightPipelineTest, TheStateShowsItsImagesProbesATablePointAndALoadedStateKeepsThem) {
  std::array<cv::Mat, kMapViewNames.size()> built;
  {
    auto daemon = start(false);
    ASSERT_TRUE(eventually([&] { return daemon->builder_status().builds_ok == 1; }, kBuildTimeout));
    const auto map = daemon->maps().current();
    const cv::Size viewport(config_.cameras.front().width, config_.cameras.front().height);
    for (const auto& [view, name] : kMapViewNames) {
      built[static_cast<std::size_t>(view)] = map->state->view(view);
      const cv::Mat& image = built[static_cast<std::size_t>(view)];
      ASSERT_TRUE(all_8bit_colour(image)) << name;
      const bool of_viewport = view == MapView::kCalibration || view == MapView::kCoverage || view == MapView::kShadow;
      if (of_viewport) {
        EXPECT_EQ(image.size(), viewport) << name;
      }
    }
    // The objects cover some of the viewport and shade some of the table.
    double lo = 0, hi = 0;
    cv::minMaxLoc(built[static_cast<std::size_t>(MapView::kCoverage)].reshape(1), &lo, &hi);
    EXPECT_EQ(lo, 0);
    EXPECT_EQ(hi, 255);
    cv::minMaxLoc(built[static_cast<std::size_t>(MapView::kShadow)].reshape(1), &lo, &hi);
    EXPECT_LT(lo, 255);

    const Eigen::Vector3d centre = table_centre_;
    const Eigen::Vector2d pixel = table_centre_pixel_;
    const Result<MapProbe> probe = daemon->probe(pixel.x(), pixel.y());
    ASSERT_TRUE(probe.ok()) << probe.error().message;
    EXPECT_TRUE(all_8bit_colour(probe->probe.image));
    EXPECT_EQ(probe->probe.image.cols, 2 * probe->probe.image.rows);
    EXPECT_NEAR(probe->probe.at_m[0], centre.x(), kProbePointToleranceM);
    EXPECT_NEAR(probe->probe.at_m[1], centre.y(), kProbePointToleranceM);
    EXPECT_GT(probe->probe.at_m[2], 0);  // above the table, not in it
    EXPECT_GT(cv::mean(probe->probe.image)[1], 0);  // it sees the lit room

    // Off the image, and above the table's plane (the first row looks at the room).
    for (const auto& [x, y] : {std::pair{-1.0, 10.0}, std::pair{10.0, 1e6}, std::pair{viewport.width / 2.0, 0.0}}) {
      const Result<MapProbe> refused = daemon->probe(x, y);
      ASSERT_FALSE(refused.ok()) << x << ", " << y;
      EXPECT_EQ(refused.error().code, ErrorCode::kInvalidArgument) << refused.error().message;
      EXPECT_NE(refused.error().message.find("pixel ("), std::string::npos) << refused.error().message;
    }
    EXPECT_TRUE(daemon->stop());
  }
  // A loaded state shows the same images: the saved ones are lossless.
  auto daemon = start(true);
  ASSERT_EQ(daemon->maps().current()->origin, "loaded");
  for (const auto& [view, name] : kMapViewNames) {
    const Result<MapImage> loaded = daemon->map_image(view);
    ASSERT_TRUE(loaded.ok()) << name << ": " << loaded.error().message;
    EXPECT_EQ(cv::norm(loaded->image, built[static_cast<std::size_t>(view)], cv::NORM_INF), 0) << name;
  }
  EXPECT_TRUE(daemon->stop());
}

}  // namespace
}  // namespace omnilux
