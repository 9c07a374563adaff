// omnilux record through the CLI: a replayed recording recorded again reads back frame for
// frame; Aravis's in-process fake camera records through the same path; the sim holds
// the board at the calibration views, which detect at distinct tilts; bad input is exit
// 2 with one line; a camera failing mid-bracket leaves no finished recording.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "app/rig_inputs.h"
#include "cli/progress_bar.h"
#include "drivers/recording.h"
#include "pipeline/calibration/board_detection.h"
#include "sim/calibration_views.h"
#include "sim/rig_cameras.h"
#include "sim/scene_loader.h"
#include "tests/daemon/cli_run.h"
#include "tests/drivers/recording_fixture.h"
#include "tests/sim/tiny_lab.h"
#include "omnilux/build_config.h"

namespace omnilux {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using omnilux::testing::RecordingSpec;
using omnilux::testing::TempDir;

using testing_cli::CliRun;
using testing_cli::run;

void write_file(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

const char* kPositions = R"(
[[cameras.positions]]
tag = "C1"
position_m = [-0.25, 0.3, 0.05]

[[cameras.positions]]
tag = "C2"
position_m = [0.25, 0.3, 0.05]
rotation_deg = [0.0, 0.0, 10.0]
)";

// A viewport and a fisheye camera of `driver` on `device` (relative to the config file,
// as a user writes it), the fisheye at the lab's capture positions; `viewport_keys` and
// `fisheye_keys` are more TOML for each camera.
std::string two_camera_rig(const std::string& driver, const std::string& device, const std::string& viewport_keys,
                           const std::string& fisheye_keys) {
  return fmt::format(R"(
[[cameras]]
name = "viewport"
role = "viewport"
driver = "{0}"
device = "{1}"
{2}

[[cameras]]
name = "fisheye"
role = "fisheye"
driver = "{0}"
device = "{1}"
{3}
{4}
)",
                     driver, device, viewport_keys, fisheye_keys, kPositions);
}

// A rig replaying `recording`.
std::string replay_rig(const std::string& recording, const std::string& fisheye_faults = "",
                       const std::string& exposures = "250.0, 1000.0, 4000.0") {
  return two_camera_rig("replay", recording, "[cameras.replay]\nloop = true\npaced = false",
                        fmt::format("exposures_us = [{}]\n{}", exposures, fisheye_faults));
}

bool same_pixels(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a.reshape(1) != b.reshape(1)) == 0;
}

// A temporary folder holding the fixture's recording in source/ and rig.toml replaying it.
struct ReplayedSource {
  explicit ReplayedSource(const std::string& name) : tmp(name) {
    omnilux::testing::write_recording(source(), RecordingSpec{});
    write_file(tmp.path() / "rig.toml", replay_rig("source"));
  }
  std::filesystem::path source() const { return tmp.path() / "source"; }
  std::filesystem::path out() const { return tmp.path() / "out"; }
  // `omnilux record` of the rig into out/, with `args` after the config and the folder.
  CliRun record(std::vector<std::string> args) const {
    args.insert(args.begin(), {"record", "--config", (tmp.path() / "rig.toml").string(), "--out", out().string()});
    return run(args);
  }
  TempDir tmp;
};

TEST(RecordCommand, RecordingAReplayReadsBackFrameForFrame) {
  const ReplayedSource rig("record-replay");
  const auto source_dir = rig.source();
  const auto out_dir = rig.out();

  const CliRun r = rig.record({"--viewport-frames", "3"});
  ASSERT_EQ(r.status, 0) << r.err;
  // Not a terminal: no progress bar.
  EXPECT_THAT(r.out, Not(HasSubstr("\r")));
  EXPECT_THAT(r.out, HasSubstr("recorded 10 frames of 2 cameras"));

  Result<Recording> source = Recording::open(source_dir);
  Result<Recording> copy = Recording::open(out_dir);
  ASSERT_TRUE(source.ok()) << source.error().message;
  ASSERT_TRUE(copy.ok()) << copy.error().message;
  const RecordingManifest& m = copy->manifest();
  ASSERT_EQ(m.cameras.size(), 2u);
  EXPECT_EQ(m.cameras[1].positions, omnilux::testing::rig_positions());
  EXPECT_EQ(m.cameras[0].pixel_format, PixelFormat::kRgb8);
  EXPECT_EQ(m.cameras[1].pixel_format, PixelFormat::kMono16);

  const std::vector<std::size_t> src_view = source->manifest().frames_of("viewport", FrameRole::kViewport);
  const std::vector<std::size_t> view = m.frames_of("viewport", FrameRole::kViewport);
  ASSERT_EQ(view.size(), 3u);
  for (std::size_t i = 0; i < view.size(); ++i) {
    EXPECT_TRUE(same_pixels(*copy->load_image(m.frames[view[i]]),
                            *source->load_image(source->manifest().frames[src_view[i]])))
        << "viewport frame " << i;
  }
  // The replay loops, so the calibration frame is the first viewport frame again.
  const std::vector<std::size_t> calibration = m.frames_of("viewport", FrameRole::kCalibration);
  ASSERT_EQ(calibration.size(), 1u);
  EXPECT_TRUE(same_pixels(*copy->load_image(m.frames[calibration[0]]),
                          *source->load_image(source->manifest().frames[src_view[0]])));

  for (const char* tag : {"C1", "C2"}) {
    const std::vector<std::size_t> src = source->manifest().frames_of("fisheye", FrameRole::kBracket, tag);
    const std::vector<std::size_t> got = m.frames_of("fisheye", FrameRole::kBracket, tag);
    ASSERT_EQ(got.size(), src.size()) << tag;
    for (std::size_t i = 0; i < got.size(); ++i) {
      const RecordedFrame& g = m.frames[got[i]];
      const RecordedFrame& s = source->manifest().frames[src[i]];
      EXPECT_EQ(g.exposure_us, s.exposure_us) << tag << " " << i;
      EXPECT_EQ(g.requested_exposure_us, s.exposure_us) << tag << " " << i;
      EXPECT_TRUE(same_pixels(*copy->load_image(g), *source->load_image(s))) << tag << " " << i;
    }
  }
}

// A rig of two sim cameras on `scene`, the fisheye taking one exposure per position:
// the viewport is what these tests look at.
std::string sim_rig(const std::string& scene) { return two_camera_rig("sim", scene, "", "exposures_us = [1000.0]"); }

// The board's normal in the camera frame from a homography between the board plane and
// the detected dots, undistorted through the camera that rendered them (the sim's truth):
// H ~ [r1 r2 t], so r1 × r2 is the normal, signed so that the board is in front.
Eigen::Vector3d board_normal(const BoardDetection& detection, const TsaiCamera& camera) {
  std::vector<cv::Point2d> board, image;
  for (const DetectedFeature& f : detection.features) {
    board.emplace_back(f.feature.world.x(), f.feature.world.y());
    const Eigen::Vector2d u = undistort_sensor(camera.sensor_from_pixel(f.pixel), camera.intrinsics.kappa1) /
                              camera.intrinsics.f;
    image.emplace_back(u.x(), u.y());
  }
  const cv::Mat h = cv::findHomography(board, image, 0);
  Eigen::Vector3d h1(h.at<double>(0, 0), h.at<double>(1, 0), h.at<double>(2, 0));
  Eigen::Vector3d h2(h.at<double>(0, 1), h.at<double>(1, 1), h.at<double>(2, 1));
  if (h.at<double>(2, 2) < 0) h1 = -h1, h2 = -h2;  // t_z > 0: in front of the camera
  return h1.normalized().cross(h2.normalized()).normalized();
}

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / std::numbers::pi;
}

// The sim poses the board: 4 views, each with every dot detected, the board's normal
// where the sim held it, their tilts spread over the range; then the board back on the
// table for the calibration frame.
TEST(RecordCommand, SimRecordsCalibrationViewsThatDetectAtDistinctTilts) {
  TempDir tmp("record-sim-views");
  // Half the lab's pixels per side (640 × 480): the dots are tens of pixels apart.
  const SceneOptions scene = omnilux::testing::coarse_lab(0.5);
  write_file(tmp.path() / "scene.toml", scene_to_toml(scene));
  write_file(tmp.path() / "rig.toml", sim_rig("scene.toml"));
  const auto out_dir = tmp.path() / "out";
  constexpr int kViews = 4;
  const CliRun r = run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out", out_dir.string(),
                        "--viewport-frames", "1", "--calibration-views", std::to_string(kViews), "--no-prompt",
                        "--frame-timeout-ms", "120000"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr(fmt::format("recorded {} frames of 2 cameras", 1 + kViews + 1 + 2)));

  Result<Recording> rec = Recording::open(out_dir);
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  const RecordingManifest& m = rec->manifest();
  const std::vector<std::size_t> view_frames = m.frames_of("viewport", FrameRole::kCalibrationView);
  const std::vector<std::size_t> calibration = m.frames_of("viewport", FrameRole::kCalibration);
  ASSERT_EQ(view_frames.size(), static_cast<std::size_t>(kViews));
  ASSERT_EQ(calibration.size(), 1u);
  EXPECT_LT(view_frames.back(), calibration.front());
  EXPECT_GT(view_frames.front(), m.frames_of("viewport", FrameRole::kViewport).back());

  Result<std::vector<BoardImage>> views = recorded_calibration_views(*rec, "viewport");
  ASSERT_TRUE(views.ok()) << views.error().message;
  ASSERT_EQ(views->size(), static_cast<std::size_t>(kViews));

  const TsaiCamera camera = sim_viewport_camera(scene.viewport);
  const BoardPrint print(scene.board);
  const BoardOptions& board = scene.board.board;
  // A homography through 81 refined dot centres across a few hundred pixels fixes the
  // board's normal to about a hundredth of a degree here (the ellipse centroids'
  // perspective bias and the sensor noise); this leaves ten times that.
  constexpr double kNormalTolDeg = 0.2;
  // What a multi-view calibration wants of a few views (the brief's bar): tilts apart.
  constexpr double kMinTiltSpreadDeg = 15;
  std::vector<double> tilts;
  for (int i = 0; i < kViews; ++i) {
    const BoardImage& view = (*views)[i];
    SCOPED_TRACE(view.source);
    EXPECT_THAT(view.source, HasSubstr(fmt::format("calibration_view_{:04}.png", i)));
    EXPECT_GT(view.exposure, 0);
    const BoardDetection detection = detect_board(view.bgr, board);
    ASSERT_EQ(detection.features.size(), static_cast<std::size_t>(board.rows * board.cols));
    const Eigen::Vector3d normal = board_normal(detection, camera);
    const BoardPose truth = calibration_view_pose(camera, print, i);
    EXPECT_LT(angle_deg(normal, camera.R * truth.rotation.col(2)), kNormalTolDeg);
    tilts.push_back(angle_deg(normal, -Eigen::Vector3d::UnitZ()));
    EXPECT_NEAR(tilts.back(), calibration_view_tilt_deg(i), kNormalTolDeg);
  }
  EXPECT_GE(*std::max_element(tilts.begin(), tilts.end()) - *std::min_element(tilts.begin(), tilts.end()),
            kMinTiltSpreadDeg);

  // The calibration frame has the board on the table again: the world frame's normal (+z).
  Result<BoardImage> table = recorded_calibration_frame(*rec, "viewport");
  ASSERT_TRUE(table.ok()) << table.error().message;
  const BoardDetection on_table = detect_board(table->bgr, board);
  ASSERT_EQ(on_table.features.size(), static_cast<std::size_t>(board.rows * board.cols));
  EXPECT_LT(angle_deg(board_normal(on_table, camera), camera.R * Eigen::Vector3d::UnitZ()), kNormalTolDeg);

  // calibrate --recording: the views and the calibration frame together give the sim's
  // lens, and the pose of the board on the table, as a file the daemon loads.
  const auto viewport_json = tmp.path() / "viewport.json";
  const CliRun calibrated = run({"calibrate", "--recording", out_dir.string(), "--out", viewport_json.string()});
  ASSERT_EQ(calibrated.status, 0) << calibrated.err << calibrated.out;
  const Result<TsaiCamera> fitted = load_tsai_camera(viewport_json.string());
  ASSERT_TRUE(fitted.ok()) << fitted.error().message;
  // Rendered, noisy 640 × 480 views: f to half a per cent, the camera's place to 1 %.
  constexpr double kFocalRel = 0.005, kPlaceRel = 0.01;
  EXPECT_NEAR(fitted->focal_px_y(), camera.focal_px_y(), kFocalRel * camera.focal_px_y());
  EXPECT_LT((fitted->centre() - camera.centre()).norm(), kPlaceRel * camera.centre().norm());
  // A recording without enough views is refused with the reason.
  EXPECT_EQ(run({"calibrate", "--recording", (tmp.path() / "nope").string(), "--out", viewport_json.string()}).status,
            2);
}

// A camera that cannot pose the board (a replay here, as a physical camera): with
// --no-prompt the views are taken at the interval (0 s: at once), before the
// calibration frame. A recording without views gives none.
TEST(RecordCommand, ACameraThatDoesNotPoseTheBoardTakesViewsAtTheInterval) {
  const ReplayedSource rig("record-replay-views");
  const auto source_dir = rig.source();
  const auto out_dir = rig.out();
  const CliRun r =
      rig.record({"--viewport-frames", "1", "--calibration-views", "2", "--view-interval-s", "0", "--no-prompt"});
  ASSERT_EQ(r.status, 0) << r.err;
  Result<Recording> source = Recording::open(source_dir);
  Result<Recording> copy = Recording::open(out_dir);
  ASSERT_TRUE(source.ok()) << source.error().message;
  ASSERT_TRUE(copy.ok()) << copy.error().message;
  Result<std::vector<BoardImage>> none = recorded_calibration_views(*source, "viewport");
  ASSERT_TRUE(none.ok()) << none.error().message;
  EXPECT_TRUE(none->empty());
  Result<std::vector<BoardImage>> views = recorded_calibration_views(*copy, "viewport");
  ASSERT_TRUE(views.ok()) << views.error().message;
  ASSERT_EQ(views->size(), 2u);
  EXPECT_EQ((*views)[0].source, (out_dir / "frames/viewport/calibration_view_0000.png").string());
  EXPECT_EQ((*views)[1].source, (out_dir / "frames/viewport/calibration_view_0001.png").string());
  const RecordingManifest& m = copy->manifest();
  EXPECT_LT(m.frames_of("viewport", FrameRole::kCalibrationView).back(),
            m.frames_of("viewport", FrameRole::kCalibration).front());
  // The replay loops its three frames: the views are its frames 1 and 2.
  const std::vector<std::size_t> src_view = source->manifest().frames_of("viewport", FrameRole::kViewport);
  cv::Mat expected;
  cv::cvtColor(*source->load_image(source->manifest().frames[src_view[1]]), expected, cv::COLOR_RGB2BGR);
  EXPECT_TRUE(same_pixels((*views)[0].bgr, expected));
}

TEST(RecordCommand, BadCalibrationViewsOrViewIntervalIsOneLineAndExit2) {
  const ReplayedSource rig("record-bad-views");
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"--calibration-views", "-1"},  {"--calibration-views", "51"},  {"--calibration-views", "2.5"},
      {"--calibration-views", "four"}, {"--view-interval-s", "-1"},    {"--view-interval-s", "601"},
      {"--view-interval-s", "nan"},    {"--view-interval-s", "inf"},   {"--view-interval-s", "3s"},
  };
  for (const auto& [option, value] : bad) {
    SCOPED_TRACE(option + " " + value);
    const CliRun r = rig.record({option, value});
    EXPECT_EQ(r.status, 2);
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_THAT(r.err, HasSubstr(option));
    EXPECT_THAT(r.err, HasSubstr("'" + value + "'"));
    EXPECT_FALSE(std::filesystem::exists(rig.out()));
  }
}

TEST(RecordCommand, BadConfigIsOneLineAndExit2) {
  TempDir tmp("record-bad-config");
  write_file(tmp.path() / "rig.toml", "[[cameras]]\nname = \"v\"\nrole = \"viewport\"\ndriver = \"replay\"\n"
                                      "devise = \"x\"\nwidth = -3\n");
  const CliRun r =
      run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out", (tmp.path() / "out").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("rig.toml:"));
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "out"));
}

TEST(RecordCommand, MissingConfigIsExit2) {
  TempDir tmp("record-no-config");
  const CliRun r = run(
      {"record", "--config", (tmp.path() / "nope.toml").string(), "--out", (tmp.path() / "out").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(RecordCommand, RefusesAFolderThatHoldsSomething) {
  TempDir tmp("record-not-empty");
  omnilux::testing::write_recording(tmp.path() / "source");
  write_file(tmp.path() / "rig.toml", replay_rig("source"));
  write_file(tmp.path() / "out" / "keep.txt", "mine");
  const CliRun r = run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out",
                                (tmp.path() / "out").string(), "--viewport-frames", "1"});
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_THAT(r.err, HasSubstr("out"));
}

TEST(RecordCommand, ARecordingThatEndsIsARuntimeFailure) {
  TempDir tmp("record-ended");
  omnilux::testing::write_recording(tmp.path() / "source");
  std::string rig = replay_rig("source");
  rig.replace(rig.find("loop = true"), 11, "loop = false");
  write_file(tmp.path() / "rig.toml", rig);
  // 3 recorded viewport frames, 5 asked for (and a calibration frame).
  const CliRun r = run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out",
                                (tmp.path() / "out").string(), "--viewport-frames", "5"});
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.err, HasSubstr("the recording ended after 3 frames"));
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "out" / kManifestFile));
}

TEST(RecordCommand, DisconnectMidBracketLeavesNoFinishedRecording) {
  TempDir tmp("record-disconnect");
  omnilux::testing::write_recording(tmp.path() / "source");
  // Frame 1 of the fisheye's stream: the bracket at C1 has one frame when it vanishes.
  write_file(tmp.path() / "rig.toml", replay_rig("source", "[cameras.faults]\ndisconnect_frame = 1\n"));
  const CliRun r = run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out",
                                (tmp.path() / "out").string(), "--viewport-frames", "1"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("camera 'fisheye'"));
  EXPECT_THAT(r.err, HasSubstr("disconnected at frame 1"));
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "out" / kManifestFile));
  // Nothing of the failed bracket was written.
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "out" / "frames" / "fisheye"));
}

// The fake keeps ExposureTime in a float register: read back it is the asked value
// rounded to float (about 6e-8 relative).
constexpr double kRegisterRoundingRel = 1e-6;

TEST(RecordCommand, RecordsAravisFakeCameras) {
  if (!OMNILUX_WITH_ARAVIS) GTEST_SKIP() << "built without Aravis";
  TempDir tmp("record-aravis");
  write_file(tmp.path() / "rig.toml", fmt::format(R"(
[[cameras]]
name = "viewport"
role = "viewport"
driver = "aravis"
device = "Fake_1"
pixel_format = "mono8"
width = 64
height = 48
exposure_us = 2000.0

[[cameras]]
name = "fisheye"
role = "fisheye"
driver = "aravis"
device = "Fake_1"
pixel_format = "mono8"
width = 64
height = 48
exposures_us = [500.0, 2000.0, 8000.0]
{}
)",
                                                  kPositions));
  const auto out_dir = tmp.path() / "out";
  const CliRun r = run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out", out_dir.string(),
                                "--viewport-frames", "2"});
  ASSERT_EQ(r.status, 0) << r.err;
  Result<Recording> rec = Recording::open(out_dir);
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  const RecordingManifest& m = rec->manifest();
  EXPECT_EQ(m.frames_of("viewport", FrameRole::kViewport).size(), 2u);
  EXPECT_EQ(m.frames_of("viewport", FrameRole::kCalibration).size(), 1u);
  for (const char* tag : {"C1", "C2"}) {
    const std::vector<std::size_t> bracket = m.frames_of("fisheye", FrameRole::kBracket, tag);
    ASSERT_EQ(bracket.size(), 3u) << tag;
    const std::vector<double> asked = {500, 2000, 8000};
    for (std::size_t i = 0; i < bracket.size(); ++i) {
      EXPECT_EQ(m.frames[bracket[i]].requested_exposure_us, asked[i]) << tag;
      EXPECT_NEAR(m.frames[bracket[i]].exposure_us, asked[i], kRegisterRoundingRel * asked[i]) << tag;
    }
  }
  // And the recording replays, bracket for bracket.
  write_file(tmp.path() / "replay.toml", replay_rig("out", "", "500.0, 2000.0, 8000.0"));
  const CliRun again = run({"record", "--config", (tmp.path() / "replay.toml").string(), "--out",
                                    (tmp.path() / "again").string(), "--viewport-frames", "2"});
  ASSERT_EQ(again.status, 0) << again.err;
  Result<Recording> copy = Recording::open(tmp.path() / "again");
  ASSERT_TRUE(copy.ok()) << copy.error().message;
  const std::vector<std::size_t> a = m.frames_of("fisheye", FrameRole::kBracket, "C2");
  const std::vector<std::size_t> b = copy->manifest().frames_of("fisheye", FrameRole::kBracket, "C2");
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_TRUE(same_pixels(*rec->load_image(m.frames[a[i]]), *copy->load_image(copy->manifest().frames[b[i]])));
  }
}

TEST(ProgressBar, RendersDoneOfTotal) {
  EXPECT_EQ(ProgressBar::render(0, 10, 10, "start"), "[----------]  0/10  start");
  EXPECT_EQ(ProgressBar::render(5, 10, 10, "half"), "[#####-----]  5/10  half");
  EXPECT_EQ(ProgressBar::render(12, 10, 4, "over"), "[####] 10/10  over");
  EXPECT_EQ(ProgressBar::render(0, 0, 4, "empty"), "[####] 0/0  empty");
}

TEST(ProgressBar, DisabledDrawsNothing) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    ProgressBar bar(f, false, 3);
    bar.advance("a");
    bar.advance("b");
    EXPECT_EQ(bar.done(), 2);
  }
  EXPECT_EQ(std::ftell(f), 0);
  {
    ProgressBar bar(f, true, 2, 4);
    bar.advance("long label");
    bar.advance("x");
  }
  std::rewind(f);
  char buffer[256] = {};
  const std::size_t n = std::fread(buffer, 1, sizeof buffer - 1, f);
  std::fclose(f);
  const std::string drawn(buffer, n);
  // The shorter second label blanks out what the first left behind; one newline at the end.
  EXPECT_EQ(drawn, "\r[##--] 1/2  long label\r[####] 2/2  x         \n");
}

}  // namespace
}  // namespace omnilux
