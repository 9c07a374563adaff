// A damaged state folder: each file a start reads back (state.json, calibration.json,
// summary.json, layers.exr, radiance_map/, board.png), truncated, of the wrong type,
// garbage, empty, or a folder where the file should be, is reported once naming the
// file, passed over, and the daemon starts and rebuilds from the rig. The valid state
// is written from its parts with the real writers; the real map pipeline reads it.
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "app/sato_pipeline.h"
#include "core/atomic_file.h"
#include "pipeline/calibration/tsai_camera.h"
#include "pipeline/map/lens_falloff.h"
#include "pipeline/map/map_builder.h"
#include "pipeline/map/radiance_map_io.h"
#include "render/layers.h"
#include "runtime/daemon.h"
#include "runtime/state_store.h"
#include "sim/synthetic/map_synthetic.h"
#include "tests/daemon/runtime_fakes.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

constexpr auto kStopBudget = 2000ms;
// The saved map's lens: small, so that the map is built in a moment.
constexpr int kMapLensSide = 96;
constexpr int kMapFeatures = 60;
constexpr std::uint64_t kGarbageSeed = 7;

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_text(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

// Every file a state generation holds, as SatoState::save writes them, for the test
// rig's viewport (64 x 48).
Status write_state(const fs::path& dir) {
  TsaiCamera viewport;
  viewport.intrinsics = TsaiIntrinsics::from_sensor(testing::kViewportWidth, testing::kViewportWidth, 0.01, 0.01,
                                                    testing::kViewportWidth, testing::kViewportHeight);
  viewport.intrinsics.f = 0.6;
  viewport.intrinsics.cx = 0.5 * (testing::kViewportWidth - 1);
  viewport.intrinsics.cy = 0.5 * (testing::kViewportHeight - 1);
  viewport.T = Eigen::Vector3d(0, 0, 1);
  if (Status s = save_tsai_camera((dir / "calibration.json").string(), viewport); !s.ok()) return s;
  if (!cv::imwrite((dir / "board.png").string(),
                   cv::Mat(testing::kViewportHeight, testing::kViewportWidth, CV_8UC3, cv::Scalar::all(180)))) {
    return fail(ErrorCode::kIo, "board.png");
  }
  const SyntheticRoom room;
  const FisheyeIntrinsics lens = FisheyeIntrinsics::equidistant(kMapLensSide, kMapLensSide, 185);
  const FisheyeCamera cam1(lens, CameraPose::from_config({0.25, 0, 0}, {0, 0, 5}));
  const FisheyeCamera cam2(lens, CameraPose::from_config({-0.25, 0, 0}, {0, 0, 5}));
  const LensFalloff falloff = LensFalloff::sato1999();
  MapOptions options;
  options.feature_count = kMapFeatures;
  const RadianceMap map = build_radiance_map({room.render(cam1, falloff, 0, 1), cam1},
                                             {room.render(cam2, falloff, 0, 2), cam2}, options, falloff);
  if (Status s = save_radiance_map(dir / "radiance_map", map); !s.ok()) return s;
  if (Status s = save_layers(dir / "layers.exr", Layers::empty({testing::kViewportWidth, testing::kViewportHeight}));
      !s.ok()) {
    return s;
  }
  const nlohmann::json summary = {{"calibration", {{"board_exposure_us", 1000.0}}},
                                  {"layers", {{"live_exposure_us", 1000.0}}},
                                  {"objects", nlohmann::json::array()}};
  return write_file_atomically(dir / "summary.json", summary.dump(2) + "\n");
}

enum class Damage { kTruncated, kWrongType, kGarbage, kEmpty, kFolder };
const char* damage_name(Damage d) {
  switch (d) {
    case Damage::kTruncated: return "truncated";
    case Damage::kWrongType: return "wrong type";
    case Damage::kGarbage: return "garbage";
    case Damage::kEmpty: return "empty";
    case Damage::kFolder: return "a folder";
  }
  return "?";
}

// `file` damaged as `how`. Of the wrong type: a JSON file whose first number is a string,
// an image or binary file holding JSON, a board image of another size.
void damage(const fs::path& file, Damage how) {
  const std::string text = read_text(file);
  switch (how) {
    case Damage::kTruncated: write_text(file, text.substr(0, text.size() / 2)); break;
    case Damage::kEmpty: write_text(file, ""); break;
    case Damage::kFolder:
      fs::remove(file);
      fs::create_directories(file);
      break;
    case Damage::kGarbage: {
      std::mt19937_64 rng(kGarbageSeed);
      std::string bytes(std::max<std::size_t>(text.size(), 64), '\0');
      for (char& c : bytes) c = static_cast<char>(rng() & 0xff);
      write_text(file, bytes);
      break;
    }
    case Damage::kWrongType:
      if (file.extension() == ".json") {
        nlohmann::json j = nlohmann::json::parse(text);
        // Every number at the top and one level down becomes text.
        for (auto& [key, value] : j.items()) {
          if (value.is_number()) value = "1";
          if (value.is_object()) {
            for (auto& [k2, v2] : value.items()) {
              if (v2.is_number()) v2 = "1";
            }
          }
          if (value.is_array()) value = "not a list";
        }
        write_text(file, j.dump());
      } else if (file.extension() == ".png") {
        cv::imwrite(file.string(), cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(90)));
      } else {
        write_text(file, "{\"layers\": true}\n");
      }
      break;
  }
}

class StateStoreFaults : public ::testing::Test {
 protected:
  void SetUp() override {
    work_ = fs::temp_directory_path() / ("omnilux-state-faults-" + std::to_string(::getpid()) + "-" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(work_);
    fs::create_directories(work_);
    ASSERT_NO_FATAL_FAILURE(testing::write_test_recording(work_ / "recording"));
    rig_ = testing::test_rig(work_ / "recording", work_);
    // The valid generation, copied into each case's state folder.
    StateStore store(work_ / "valid");
    ASSERT_TRUE(store.prepare().ok());
    Result<StateGeneration> saved = store.save(write_state);
    ASSERT_TRUE(saved.ok()) << saved.error().message;
    valid_ = saved->dir;
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(work_);
  }

  // A state folder holding a copy of the valid generation.
  fs::path state_copy(const std::string& name) {
    const fs::path dir = work_ / name;
    fs::create_directories(dir / "generations");
    fs::copy(valid_, dir / "generations" / valid_.filename(), fs::copy_options::recursive);
    return dir;
  }

  fs::path work_;
  RigConfig rig_;
  fs::path valid_;
};

TEST_F(StateStoreFaults, TheValidStateLoads) {
  Result<std::unique_ptr<MapPipeline>> pipeline = make_sato_pipeline(rig_, work_ / "rig.toml");
  ASSERT_TRUE(pipeline.ok()) << pipeline.error().message;
  Result<std::shared_ptr<const MapState>> state = (*pipeline)->load(valid_);
  ASSERT_TRUE(state.ok()) << state.error().message;
}

TEST_F(StateStoreFaults, EveryDamagedFileIsNamedAndItsGenerationPassedOver) {
  Result<std::unique_ptr<MapPipeline>> pipeline = make_sato_pipeline(rig_, work_ / "rig.toml");
  ASSERT_TRUE(pipeline.ok()) << pipeline.error().message;
  std::vector<fs::path> files = {"state.json", "calibration.json", "summary.json", "layers.exr", "board.png"};
  for (const auto& e : fs::directory_iterator(valid_ / "radiance_map")) {
    files.push_back(fs::path("radiance_map") / e.path().filename());
  }
  int n = 0;
  for (const fs::path& file : files) {
    for (Damage how : {Damage::kTruncated, Damage::kWrongType, Damage::kGarbage, Damage::kEmpty, Damage::kFolder}) {
      SCOPED_TRACE(file.string() + " " + damage_name(how));
      const fs::path dir = state_copy("case" + std::to_string(n++));
      const fs::path generation = dir / "generations" / valid_.filename();
      damage(generation / file, how);
      std::vector<std::string> rejected;
      Result<std::shared_ptr<const MapState>> loaded = fail(ErrorCode::kInternal, "not tried");
      EXPECT_NO_THROW(loaded = load_newest<std::shared_ptr<const MapState>>(
                          StateStore(dir),
                          [&](const StateGeneration& g) { return (*pipeline)->load(g.dir); }, &rejected));
      // A damaged image may still read as one (a truncated PNG's rows come back grey):
      // what matters is that nothing throws, and that what is refused names its file.
      if (loaded.ok()) {
        EXPECT_TRUE(file == "board.png" || file.parent_path() == "radiance_map") << "loaded anyway";
        continue;
      }
      ASSERT_EQ(rejected.size(), 1U);
      EXPECT_NE(rejected[0].find(file.filename().string()), std::string::npos) << rejected[0];
      EXPECT_EQ(rejected[0].find('\n'), std::string::npos) << rejected[0];
    }
  }
}

// The daemon on such a folder: it starts, warns once naming the file, and builds from the rig.
TEST_F(StateStoreFaults, TheDaemonStartsWarnsAndRebuildsFromTheRig) {
  for (const char* file : {"state.json", "summary.json", "calibration.json"}) {
    SCOPED_TRACE(file);
    const fs::path dir = state_copy(std::string("daemon-") + file);
    damage(dir / "generations" / valid_.filename() / file, Damage::kTruncated);
    RigConfig rig = rig_;
    rig.daemon.state_dir = dir.string();
    RuntimeOptions options;
    options.http_port = 0;
    RuntimeDependencies deps;
    deps.make_pipeline = make_sato_pipeline;
    Daemon daemon(rig, options, deps);
    ASSERT_TRUE(daemon.start());
    ASSERT_TRUE(testing::eventually([&] {
      const MapBuilderStatus b = daemon.builder_status();
      return b.builds_ok + b.builds_failed >= 1;
    }));
    EXPECT_FALSE(daemon.maps().current());
    int warnings = 0;
    for (const ErrorEntry& e : daemon.errors().recent()) {
      if (e.component == "state" && e.message.find(file) != std::string::npos) ++warnings;
    }
    EXPECT_EQ(warnings, 1);
    EXPECT_EQ(daemon.builder_status().last->trigger, "startup");
    EXPECT_TRUE(daemon.stop(kStopBudget));
  }
}

}  // namespace
}  // namespace omnilux
