// `omnilux map` end to end: a recording of the synthetic room (8-bit RGB brackets of a
// linear sensor at C1 and C2, written with the drivers' RecordingWriter) becomes a
// radiance_map/ folder whose mesh lies on the room's walls.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "drivers/recording_writer.h"
#include "pipeline/map/radiance_map_io.h"
#include "sim/synthetic/map_synthetic.h"
#include "tests/daemon/cli_run.h"
#include "tests/drivers/recording_fixture.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using omnilux::testing::TempDir;

using testing_cli::CliRun;
using testing_cli::run;

constexpr int kSize = 384;        // small enough to render quickly, enough for a few hundred points
constexpr double kFovDeg = 185;   // the synthetic lens: what the test passes as --fov-deg
const std::vector<double> kExposuresUs = {250, 1000, 4000, 16000};
// Sensor signal per unit radiance and second: the lamp (radiance 80) just below full
// scale in the shortest exposure, the dark checker cells well above black in the longest.
constexpr double kSignalPerRadianceSecond = 45;

const std::vector<CapturePosition>& positions() {
  static const std::vector<CapturePosition> p = {{"C1", {0.25, 0.05, 0}, {0, 0, 0}},
                                                 {"C2", {-0.25, -0.05, 0}, {0, 0, 0}}};
  return p;
}

FisheyeCamera camera_at(const CapturePosition& p) {
  return FisheyeCamera(FisheyeIntrinsics::equidistant(kSize, kSize, kFovDeg),
                       CameraPose::from_config(p.position_m, p.rotation_deg));
}

// An 8-bit sensor: code = round(255 · clamp(signal)^(1/gamma)), stored as rgb8; gamma 1
// is a linear one.
Frame bracket_frame(const cv::Mat& hdr_bgr, double exposure_us, std::uint64_t sequence, double gamma) {
  cv::Mat signal = hdr_bgr * (kSignalPerRadianceSecond * exposure_us * 1e-6);
  cv::min(signal, 1.0, signal);
  if (gamma != 1) cv::pow(signal, 1 / gamma, signal);
  cv::Mat bgr8;
  signal.convertTo(bgr8, CV_8UC3, 255.0);  // rounds and saturates
  Frame f;
  f.camera = "fisheye";
  f.pixel_format = PixelFormat::kRgb8;
  f.width = kSize;
  f.height = kSize;
  cv::cvtColor(bgr8, f.image, cv::COLOR_BGR2RGB);
  f.requested_exposure_us = f.exposure_us = exposure_us;
  f.gain = 1;
  f.sequence = sequence;
  f.timestamp_ns = static_cast<std::int64_t>(sequence) * 100'000'000;
  return f;
}

// Writes the recording; `positions_written` lets a test leave C2 out.
void write_room_recording(const fs::path& dir, int positions_written = 2, double gamma = 1) {
  SyntheticRoom room;
  room.supersample = 2;
  auto w = RecordingWriter::create(dir, "map_cli_test");
  ASSERT_TRUE(w.ok()) << w.error().message;
  RecordedCamera cam{"fisheye", CameraRole::kFisheye, PixelFormat::kRgb8, kSize, kSize, 1.0, positions()};
  ASSERT_TRUE(w->add_camera(cam).ok());
  std::uint64_t sequence = 0;
  for (int k = 0; k < positions_written; ++k) {
    const CapturePosition& p = positions()[k];
    const cv::Mat hdr = room.render(camera_at(p), LensFalloff::sato1999(), 0.0, 1);
    for (double e : kExposuresUs) {
      auto file = w->add_frame(bracket_frame(hdr, e, sequence++, gamma), FrameRole::kBracket, p.tag);
      ASSERT_TRUE(file.ok()) << file.error().message;
    }
  }
  ASSERT_TRUE(w->finish().ok());
}

TEST(MapCli, BuildsTheRadianceMapOfARecording) {
  TempDir dir("map-cli");
  const fs::path rec = dir.path() / "room", out = dir.path() / "radiance_map";
  ASSERT_NO_FATAL_FAILURE(write_room_recording(rec));
  const CliRun r = run({"map", "--recording", rec.string(), "--out", out.string(), "--fov-deg",
                        std::to_string(kFovDeg)});
  ASSERT_EQ(r.status, 0) << r.err << r.out;
  for (const char* stage : {"merge", "falloff", "features", "matching", "mesh", "texture", "write"}) {
    EXPECT_NE(r.out.find(std::string(stage) + " "), std::string::npos) << stage << "\n" << r.out;
  }
  EXPECT_NE(r.out.find("nearest pixel"), std::string::npos) << r.out;
  for (const char* file : {"mesh.ply", "fev1.exr", "map.json", "debug_fev1.png", "debug_fev2.png",
                           "debug_features_fev1.png", "debug_features_fev2.png", "debug_mesh_fev1.png"}) {
    EXPECT_TRUE(fs::exists(out / file)) << file;
  }

  const Result<RadianceMap> map = load_radiance_map(out);
  ASSERT_TRUE(map.ok()) << map.error().message;
  EXPECT_EQ(map->fev1->pose().position_m, Eigen::Vector3d(0.25, 0.05, 0));
  EXPECT_EQ(map->fev2->pose().position_m, Eigen::Vector3d(-0.25, -0.05, 0));
  // The merge and the build ran on real structure: a few hundred points, on the walls.
  EXPECT_GT(map->stats.points, 100);
  const SyntheticRoom room;
  std::vector<double> rel;
  for (std::size_t t = 0; t < map->triangles.size(); ++t) {
    if (map->triangle_source[t] != TriangleSource::kStereo) continue;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& v = map->vertices[map->triangles[t][k]];
      rel.push_back(room.surface_distance(v) / (v - map->fev1->pose().position_m).norm());
    }
  }
  ASSERT_FALSE(rel.empty());
  std::nth_element(rel.begin(), rel.begin() + static_cast<std::ptrdiff_t>(rel.size() / 2), rel.end());
  // Half the stereo vertices within 0.5 % of their range from the room's surface: the
  // merged 8-bit brackets localise corners to a fraction of a pixel at this size.
  constexpr double kMedianSurfaceRel = 0.005;
  EXPECT_LT(rel[rel.size() / 2], kMedianSurfaceRel);
  // The texture is the merged radiance with the falloff undone: the lamp is a lamp.
  const auto lamp = map->environment_radiance(Eigen::Vector3d(-0.05 - 0.25, 0.02 - 0.05, 1.9));
  ASSERT_TRUE(lamp.has_value());
  const auto wall = map->environment_radiance(Eigen::Vector3d(1, 0, 0.3));
  ASSERT_TRUE(wall.has_value());
  // Lamp 80 against a wall of at most 0.9 × 1.15: a ratio above 50 even with blur.
  constexpr double kLampOverWall = 50;
  EXPECT_GT(lamp->y(), kLampOverWall * wall->y());
}

// A camera with a curved response (gamma 2.2, as most do that are not machine-vision
// sensors): by default the merge recovers it, and the map's own check (FEV1 against
// FEV2 by their angles off the axis) finds nothing; merged as linear, the radiance
// bends with the pixel value, which falls off with the angle, and the check says so.
TEST(MapCli, RecoversACurvedResponseByDefaultAndTheFalloffCheckCatchesALinearMerge) {
  TempDir dir("map-cli-gamma");
  const fs::path rec = dir.path() / "room";
  constexpr double kGamma = 2.2;
  ASSERT_NO_FATAL_FAILURE(write_room_recording(rec, 2, kGamma));
  const std::string fov = std::to_string(kFovDeg);
  const CliRun recovered = run({"map", "--recording", rec.string(), "--out", (dir.path() / "a").string(), "--fov-deg", fov});
  ASSERT_EQ(recovered.status, 0) << recovered.err << recovered.out;
  EXPECT_NE(recovered.out.find("response recovered"), std::string::npos) << recovered.out;
  EXPECT_EQ(recovered.out.find("falloff_"), std::string::npos) << recovered.out;
  const CliRun linear = run({"map", "--recording", rec.string(), "--out", (dir.path() / "b").string(), "--fov-deg", fov,
                             "--response", "linear"});
  ASSERT_EQ(linear.status, 0) << linear.err << linear.out;
  // Caught as a lens that falls off otherwise, and corrected as one (the message says
  // what else it may be).
  EXPECT_NE(linear.out.find("(falloff_fitted)"), std::string::npos) << linear.out;
}

TEST(MapCli, IntrinsicsFileWinsOverTheDefaultLens) {
  TempDir dir("map-cli-intrinsics");
  const fs::path rec = dir.path() / "room", out = dir.path() / "radiance_map";
  ASSERT_NO_FATAL_FAILURE(write_room_recording(rec));
  const fs::path intrinsics = dir.path() / "fisheye.json";
  {
    const FisheyeIntrinsics in = FisheyeIntrinsics::equidistant(kSize, kSize, kFovDeg);
    std::ofstream(intrinsics) << nlohmann::json{{"model", "equidistant"}, {"width", in.width}, {"height", in.height},
                                                {"f_px", in.f_px},        {"cx", in.cx},       {"cy", in.cy}}
                                     .dump();
  }
  const CliRun r = run({"map", "--recording", rec.string(), "--out", out.string(), "--intrinsics",
                        intrinsics.string(), "--no-debug"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("intrinsics from " + intrinsics.string()), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out / "debug_mesh_fev1.png"));
}

TEST(MapCli, MissingRecordingExitsTwoNamingIt) {
  TempDir dir("map-cli-missing");
  const fs::path rec = dir.path() / "nowhere";
  const CliRun r = run({"map", "--recording", rec.string(), "--out", (dir.path() / "out").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(rec.string()), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(MapCli, RecordingWithoutC2ExitsTwoNamingTheManifest) {
  TempDir dir("map-cli-no-c2");
  const fs::path rec = dir.path() / "room";
  ASSERT_NO_FATAL_FAILURE(write_room_recording(rec, 1));
  const CliRun r = run({"map", "--recording", rec.string(), "--out", (dir.path() / "out").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find((rec / "manifest.json").string() + ": frames: no bracket of camera 'fisheye' at position 'C2'"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(MapCli, CorruptFrameExitsTwoNamingTheFile) {
  TempDir dir("map-cli-corrupt");
  const fs::path rec = dir.path() / "room";
  ASSERT_NO_FATAL_FAILURE(write_room_recording(rec));
  const fs::path victim = rec / "frames" / "fisheye" / "bracket_C2_0001.png";
  ASSERT_TRUE(fs::exists(victim));
  fs::resize_file(victim, 100);
  const CliRun r = run({"map", "--recording", rec.string(), "--out", (dir.path() / "out").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("bracket_C2_0001.png"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(MapCli, BadIntrinsicsFileExitsTwoNamingIt) {
  TempDir dir("map-cli-bad-intrinsics");
  const fs::path rec = dir.path() / "room";
  ASSERT_NO_FATAL_FAILURE(write_room_recording(rec, 2));
  const fs::path intrinsics = dir.path() / "fisheye.json";
  std::ofstream(intrinsics) << R"({"width": 384, "height": 384, "f_px": -1, "cx": 192, "cy": 192})";
  const CliRun r = run({"map", "--recording", rec.string(), "--out", (dir.path() / "out").string(), "--intrinsics",
                        intrinsics.string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(intrinsics.string() + ": f_px"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

}  // namespace
}  // namespace omnilux
