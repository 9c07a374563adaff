// The simulated rig's cameras put known 3D points where hand-derived formulas say, and
// its renders show them there: board dots in the viewport's calibration frame, lamp
// centres in the fisheye images.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "sim/board_print.h"
#include "sim/rig_cameras.h"
#include "sim/sim_rig.h"
#include "tests/sim/tiny_lab.h"

namespace omnilux {
namespace {

// Formulas and code agree to rounding; a micro-pixel is far below anything rendered.
constexpr double kFormulaTolPx = 1e-6;

Eigen::Vector3d vec(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }

// Tsai by hand: look-at axes (x = forward × up, y = forward × x, so rows grow
// downwards), Xu = f x/z, the distorted radius solving Xu = Xd (1 + κ1 rd²) by fixed
// point, Xf = Xd sx / dx + Cx with Cx the image middle plus the offset.
Eigen::Vector2d tsai_by_hand(const ViewportSimOptions& o, const Eigen::Vector3d& p) {
  const Eigen::Vector3d c = vec(o.position_m);
  const Eigen::Vector3d z = (vec(o.look_at_m) - c).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  const Eigen::Vector3d d = p - c;
  const double xu = o.focal_mm * d.dot(x) / d.dot(z), yu = o.focal_mm * d.dot(y) / d.dot(z);
  const double ru = std::hypot(xu, yu);
  double rd = ru;
  for (int i = 0; i < 200; ++i) rd = ru / (1 + o.kappa1_per_mm2 * rd * rd);
  const double g = ru > 0 ? rd / ru : 1.0;
  const double cx = 0.5 * (o.width - 1) + o.center_offset_px[0];
  const double cy = 0.5 * (o.height - 1) + o.center_offset_px[1];
  return {g * xu * o.sx / o.pixel_size_mm[0] + cx, g * yu / o.pixel_size_mm[1] + cy};
}

// Equidistant by hand for a camera looking straight up (rotation zero): the camera axes
// are the world's, θ = acos(dz / |d|), r = f θ with f = (min(w, h) / 2) / (fov / 2).
Eigen::Vector2d fisheye_by_hand(const FisheyeSimOptions& o, const CapturePosition& at, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = p - vec(at.position_m);
  const double theta = std::acos(d.z() / d.norm());
  const double phi = std::atan2(d.y(), d.x());
  const double f = 0.5 * std::min(o.width, o.height) / (o.fov_deg * std::numbers::pi / 360);
  const double cx = 0.5 * (o.width - 1) + o.center_offset_px[0];
  const double cy = 0.5 * (o.height - 1) + o.center_offset_px[1];
  return {cx + f * theta * std::cos(phi), cy + f * theta * std::sin(phi)};
}

TEST(SimProjection, ViewportModelMatchesTsaiByHand) {
  const ViewportSimOptions o;  // the lab's
  const TsaiCamera camera = sim_viewport_camera(o);
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.1, -0.1, 0),
                                   Eigen::Vector3d(-0.5, 0.4, 0.05), Eigen::Vector3d(0.7, 0.55, 0)}) {
    const Eigen::Vector2d expected = tsai_by_hand(o, p);
    const Eigen::Vector2d got = camera.project(p);
    EXPECT_NEAR(got.x(), expected.x(), kFormulaTolPx) << p.transpose();
    EXPECT_NEAR(got.y(), expected.y(), kFormulaTolPx) << p.transpose();
  }
}

TEST(SimProjection, FisheyeModelMatchesEquidistantByHand) {
  const FisheyeSimOptions o;
  for (const CapturePosition& at : o.positions) {
    const FisheyeCamera camera = sim_fisheye_camera(o, at.tag);
    for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.4, -0.45, 2.25), Eigen::Vector3d(-1.8, 1.55, 2.25),
                                     Eigen::Vector3d(3.0, 2.0, 0.3), Eigen::Vector3d(-2.5, -1.5, 1.0)}) {
      const Eigen::Vector2d expected = fisheye_by_hand(o, at, p);
      const std::optional<Eigen::Vector2d> got = camera.project_world(p);
      ASSERT_TRUE(got) << at.tag << " " << p.transpose();
      EXPECT_NEAR(got->x(), expected.x(), kFormulaTolPx) << at.tag << " " << p.transpose();
      EXPECT_NEAR(got->y(), expected.y(), kFormulaTolPx) << at.tag << " " << p.transpose();
    }
  }
}

// A small lab that renders in well under a second: a quarter of the pixels per axis.
SceneOptions small_lab() { return testing::coarse_lab(0.25); }

float green(const cv::Mat& bgr, const Eigen::Vector2d& px) {
  return bgr.at<cv::Vec3f>(static_cast<int>(std::lround(px.y())), static_cast<int>(std::lround(px.x())))[1];
}

TEST(SimProjection, BoardDotsAppearWhereTsaiByHandPutsThem) {
  SceneOptions o = small_lab();
  // Full resolution here: the dots must cover several pixels.
  o.viewport = ViewportSimOptions{};
  o.viewport.supersampling = 1;
  o.viewport.calibration_supersampling = 2;
  const SimRig rig(o);
  const cv::Mat& image = rig.viewport_radiance(true);
  const BoardPrint& board = rig.scene().board();
  const double half_pitch = 0.5 * o.board.board.pitch_m;
  int checked = 0;
  for (const Eigen::Vector3d& dot : board.features()) {
    const Eigen::Vector2d centre = tsai_by_hand(o.viewport, dot);
    // Between two dots along x: the white card.
    const Eigen::Vector2d between = tsai_by_hand(o.viewport, dot + Eigen::Vector3d(half_pitch, 0, 0));
    if (std::abs(dot.x() - board.features().back().x()) < 1e-9) continue;  // no neighbour to the right
    // The printed black reflects 0.04 and the white 0.8: the centre is far darker.
    EXPECT_LT(green(image, centre), 0.2f * green(image, between)) << dot.transpose();
    ++checked;
  }
  EXPECT_EQ(checked, o.board.board.rows * (o.board.board.cols - 1));
}

TEST(SimProjection, LampCentresAppearWhereTheEquidistantModelByHandPutsThem) {
  const SceneOptions o = small_lab();
  const SimRig rig(o);
  for (const CapturePosition& at : o.fisheye.positions) {
    const cv::Mat& image = rig.fisheye_radiance(at.tag);
    for (const LampOptions& lamp : o.lamps) {
      const Eigen::Vector2d px = fisheye_by_hand(o.fisheye, at, vec(lamp.center_m));
      // A strip 5 cm wide over 2 m away covers about one pixel at this size: its pixel
      // mixes lamp and ceiling, still tens of times brighter than the ceiling around it.
      const float ceiling = green(image, px + Eigen::Vector2d(0, 6));
      EXPECT_GT(green(image, px), 10.0f * ceiling) << at.tag << " " << lamp.name;
    }
  }
}

}  // namespace
}  // namespace omnilux
