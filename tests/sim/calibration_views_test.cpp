// The board held in the air for the calibration views: every view of every scene has all
// its dots in view, above the table, facing the camera at its tilt of 20°–45°; the
// views differ; the card is printed, lit and shaded as the table's board; the sim camera
// holds it at a view when asked and lays it back on the table.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "sim/calibration_views.h"
#include "sim/lighting.h"
#include "sim/rig_cameras.h"
#include "sim/scene_loader.h"
#include "sim/sim_camera.h"
#include "sim/sim_rig.h"
#include "tests/sim/tiny_lab.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

constexpr double kDeg = std::numbers::pi / 180;
// As many views as `omnilux record --calibration-views` takes at most.
constexpr int kMaxViews = 50;
// Every dot's rim stays this fraction of the image's smaller side inside the image: the
// detector needs paper around the outer dots, and a lens a little off the model keeps them in.
constexpr double kImageMarginFraction = 0.03;
// The card's lowest corner is at least this far above the table top (a hand-held card,
// clear of the objects' bases and of the board lying there).
constexpr double kTableClearanceM = 0.05;
// The tilt is built from an exact rotation: only rounding separates it from the formula.
constexpr double kTiltRoundingDeg = 1e-9;
// Views in a row differ in the board's normal by at least this (a multi-view
// calibration needs distinct orientations, not the same one twice).
constexpr double kMinNormalChangeDeg = 5;

std::vector<fs::path> scene_files() {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(fs::path(OMNILUX_SOURCE_DIR) / "config" / "scenes")) {
    if (e.path().extension() == ".toml") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) / kDeg;
}

TEST(CalibrationViews, EveryViewOfEverySceneHasAllItsDotsInViewAboveTheTable) {
  const std::vector<fs::path> files = scene_files();
  ASSERT_FALSE(files.empty());
  for (const fs::path& file : files) {
    Result<SceneOptions> scene = load_scene(file);
    ASSERT_TRUE(scene) << scene.error().message;
    const TsaiCamera camera = sim_viewport_camera(scene->viewport);
    const BoardPrint board(scene->board);
    const double w = scene->viewport.width, h = scene->viewport.height;
    const double margin = kImageMarginFraction * std::min(w, h);
    const Eigen::Vector3d optical_axis = camera.R.row(2).transpose();  // the camera's +z in the world
    Eigen::Vector3d previous_normal = Eigen::Vector3d::Zero();
    for (int i = 0; i < kMaxViews; ++i) {
      SCOPED_TRACE(file.stem().string() + " view " + std::to_string(i));
      const BoardPose pose = calibration_view_pose(camera, board, i);
      // A rotation, right-handed: the board keeps its own frame.
      EXPECT_NEAR(pose.rotation.determinant(), 1.0, 1e-12);
      EXPECT_TRUE((pose.rotation.transpose() * pose.rotation).isIdentity(1e-12));
      // The printed face (+z) towards the camera, tilted from the image plane as the formula says.
      const Eigen::Vector3d normal = pose.rotation.col(2);
      EXPECT_GT(normal.dot(camera.centre() - pose.translation), 0);
      const double tilt = angle_deg(normal, -optical_axis);
      EXPECT_NEAR(tilt, calibration_view_tilt_deg(i), kTiltRoundingDeg);
      EXPECT_GE(calibration_view_tilt_deg(i), 20.0);
      EXPECT_LE(calibration_view_tilt_deg(i), 45.0);
      if (i > 0) {
        EXPECT_GT(angle_deg(normal, previous_normal), kMinNormalChangeDeg);
      }
      previous_normal = normal;

      const double r = board.reach();
      const Eigen::Vector3d rims[] = {{r, 0, 0}, {-r, 0, 0}, {0, r, 0}, {0, -r, 0}};
      for (const Eigen::Vector3d& f : board.features()) {
        for (const Eigen::Vector3d& rim : rims) {
          const Eigen::Vector2d px = camera.project(pose.to_world(f + rim));
          ASSERT_TRUE(px.allFinite()) << f.transpose();
          EXPECT_GE(px.x(), margin) << f.transpose();
          EXPECT_LE(px.x(), w - 1 - margin) << f.transpose();
          EXPECT_GE(px.y(), margin) << f.transpose();
          EXPECT_LE(px.y(), h - 1 - margin) << f.transpose();
        }
      }
      const Eigen::Vector2d half = board.half_size();
      for (double sx : {-1.0, 1.0}) {
        for (double sy : {-1.0, 1.0}) {
          const Eigen::Vector3d corner = pose.to_world(Eigen::Vector3d(sx * half.x(), sy * half.y(), 0));
          EXPECT_GT(corner.z(), kTableClearanceM) << corner.transpose();
          // Between the camera and the table: nearer the camera than the table along its ray.
          EXPECT_GT((corner - camera.centre()).dot(optical_axis), 0);
        }
      }
    }
  }
}

TEST(CalibrationViews, AnyFewViewsSpanTheTiltRange) {
  EXPECT_EQ(calibration_view_tilt_deg(0), 20.0);
  EXPECT_EQ(calibration_view_tilt_deg(1), 45.0);
  EXPECT_EQ(calibration_view_tilt_deg(2), 32.5);
  EXPECT_EQ(calibration_view_tilt_deg(3), 26.25);
  EXPECT_THROW(calibration_view_pose(sim_viewport_camera(ViewportSimOptions{}), BoardPrint(SimBoardOptions{}), -1),
               Error);
}

// A quarter of the lab's pixels per side, with the table's lighting samples of the lab:
// the card's light is gathered as finely as the table's.
SceneOptions lit_small_lab() {
  SceneOptions o = testing::coarse_lab(0.25);
  o.lighting.table_hemisphere_samples = LightingOptions{}.table_hemisphere_samples;
  o.lighting.table_cell_m = 0.05;
  return o;
}

float green(const cv::Mat& bgr, const Eigen::Vector2d& px) {
  return bgr.at<cv::Vec3f>(static_cast<int>(std::lround(px.y())), static_cast<int>(std::lround(px.x())))[1];
}

// The card's paper reflects albedo · E / π of the light gathered where it is held, the
// same rule as the board on the table; its dots are the print's black.
TEST(CalibrationViews, TheHeldCardIsPrintedLitAndShadedAsTheTableBoard) {
  const SceneOptions o = lit_small_lab();
  const SimRig rig(o);
  const TsaiCamera& camera = rig.viewport_camera();
  const BoardPrint& board = rig.scene().board();
  const double pitch = o.board.board.pitch_m;
  // The gather's Monte Carlo noise (16 × 16 indirect directions: a few per cent of the
  // indirect part, itself a fraction of the light), the lightmap's interpolation across
  // its 5 cm cells and the pixel's own samples: within 1.5 % of a reference gather here,
  // so well within this.
  constexpr double kShadingRel = 0.04;
  // Printed black over white is 0.04 / 0.8; a dot's centre pixel, blurred a little by
  // the box filter at this size, stays far below a fifth of the paper.
  constexpr float kDotOverPaper = 0.2f;
  constexpr std::uint64_t kReferenceSeed = 99;
  LightingOptions reference = o.lighting;
  reference.table_hemisphere_samples = 48;
  for (int view : {0, 1}) {
    SCOPED_TRACE("view " + std::to_string(view));
    const BoardPose pose = rig.calibration_view_pose(view);
    const cv::Mat& image = rig.viewport_view_radiance(view);
    ASSERT_EQ(image.cols, o.viewport.width);
    int checked = 0;
    for (const Eigen::Vector3d& dot : board.features()) {
      // Paper between a dot and its neighbour along x, diagonally off the grid lines.
      const Eigen::Vector3d paper_board = dot + Eigen::Vector3d(0.5 * pitch, 0.5 * pitch, 0);
      if (std::abs(paper_board.x()) > board.half_size().x() - pitch ||
          std::abs(paper_board.y()) > board.half_size().y() - pitch) {
        continue;
      }
      const Eigen::Vector3d paper = pose.to_world(paper_board);
      const Eigen::Vector3d e = gather_irradiance(rig.scene().panels(), rig.scene().geometry(), paper,
                                                  pose.rotation.col(2), reference, kReferenceSeed);
      const double expected = o.board.board.albedo * e.y() / std::numbers::pi;
      const double seen = green(image, camera.project(paper));
      EXPECT_NEAR(seen, expected, kShadingRel * expected) << dot.transpose();
      EXPECT_LT(green(image, camera.project(pose.to_world(dot))), kDotOverPaper * seen) << dot.transpose();
      ++checked;
    }
    EXPECT_GT(checked, 0);
  }
}

TEST(SimCameraViews, HoldsTheBoardAtEachViewThenLaysItOnTheTable) {
  const SceneOptions scene = testing::tiny_lab();
  constexpr std::chrono::milliseconds kFrameTimeout{20000};  // a first frame renders the scene
  CameraOptions c;
  c.name = "viewport";
  c.role = CameraRole::kViewport;
  c.driver = DriverKind::kSim;
  c.frame_rate_hz = 200;
  Result<std::unique_ptr<Camera>> made = make_sim_camera(c, scene, "tiny lab");
  ASSERT_TRUE(made) << made.error().message;
  Camera& camera = **made;
  ASSERT_TRUE(camera.open_and_configure());
  EXPECT_TRUE(camera.capabilities().poses_board);
  EXPECT_EQ(camera.select_calibration_view(-2).error().code, ErrorCode::kInvalidArgument);
  const std::shared_ptr<const SimRig> rig = SimRig::shared(scene);
  const ExposureSettings settings{camera.configuration().exposure_us, camera.configuration().gain};

  // The frame a camera delivers after a selection, against what the rig renders for it
  // at the same noise: the sim numbers its frames from open(), so compare by content.
  auto next_after = [&](int view) -> cv::Mat {
    EXPECT_TRUE(camera.select_calibration_view(view));
    if (camera.state() != CameraState::kStreaming) {
      EXPECT_TRUE(camera.start());
    }
    // Frames numbered before the selection may still be queued: a bracket frame is taken
    // from frames numbered after its exposure was set, which is after the selection.
    BracketOptions wait;
    wait.frame_timeout = kFrameTimeout;
    Result<std::vector<Frame>> frames = camera.capture_bracket({settings.exposure_us}, wait);
    EXPECT_TRUE(frames) << frames.error().message;
    return frames ? frames->front().image : cv::Mat();
  };
  auto mean_diff = [](const cv::Mat& a, const cv::Mat& b) {
    cv::Mat d;
    cv::absdiff(a, b, d);
    return cv::mean(d.reshape(1))[0];
  };
  const cv::Mat held0 = next_after(0);
  const cv::Mat held1 = next_after(1);
  const cv::Mat table = next_after(Camera::kBoardOnTable);
  camera.close();
  ASSERT_FALSE(held0.empty() || held1.empty() || table.empty());
  // Each frame against the rig's renders of the three placements (at another frame's
  // noise): it is nearest its own, the board's moves being far larger than the noise.
  const std::vector<cv::Mat> renders = {rig->viewport_view_frame(0, 0, settings),
                                        rig->viewport_view_frame(1, 0, settings),
                                        rig->viewport_frame(0, settings, true)};
  const std::vector<cv::Mat> taken = {held0, held1, table};
  for (std::size_t i = 0; i < taken.size(); ++i) {
    for (std::size_t j = 0; j < renders.size(); ++j) {
      if (j != i) {
        EXPECT_LT(mean_diff(taken[i], renders[i]), mean_diff(taken[i], renders[j])) << i << " vs " << j;
      }
    }
  }
}

TEST(SimCameraViews, AFisheyeHasNoViewsAndDoesNotPoseTheBoard) {
  CameraOptions c;
  c.name = "fisheye";
  c.role = CameraRole::kFisheye;
  c.driver = DriverKind::kSim;
  c.exposures_us = {1000};
  c.positions = SceneOptions{}.fisheye.positions;
  Result<std::unique_ptr<Camera>> made = make_sim_camera(c, testing::tiny_lab(), "tiny lab");
  ASSERT_TRUE(made) << made.error().message;
  ASSERT_TRUE((*made)->open());
  EXPECT_FALSE((*made)->capabilities().poses_board);
  EXPECT_EQ((*made)->select_calibration_view(0).error().code, ErrorCode::kUnsupported);
  (*made)->close();
}

}  // namespace
}  // namespace omnilux
