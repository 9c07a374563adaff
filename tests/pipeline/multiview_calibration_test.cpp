#include "pipeline/calibration/multiview_calibration.h"

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "pipeline/calibration/board_calibration.h"
#include "pipeline/calibration/board_layout.h"
#include "pipeline/calibration/tsai_calibration.h"
#include "sim/synthetic/synthetic_board.h"
#include "tests/test_data.h"

namespace omnilux {
namespace {

using ::testing::HasSubstr;

constexpr int kWidth = 1280, kHeight = 960;
constexpr double kFocalPx = 1400, kKappa1 = -4e-8;
// Noise-free views are fitted to rounding; the joint problem is far better conditioned
// than one view's, so a relative 1e-7 is ample.
constexpr double kExactRelative = 1e-7;
// The reported sigma must cover the error: three sigmas over a handful of seeds.
constexpr double kCoverSigmas = 3.0;

TsaiIntrinsics pixel_constants() {
  TsaiIntrinsics k = TsaiIntrinsics::from_sensor(kWidth, kWidth, 1.0, 1.0, kWidth, kHeight);
  k.cx = 0.5 * (kWidth - 1);
  k.cy = 0.5 * (kHeight - 1);
  return k;
}

// One camera, the board at five poses: tilts 20–45°, azimuths around the board.
std::vector<TsaiCamera> poses(double focal_px = kFocalPx) {
  const double tilts[] = {20, 30, 45, 35, 25};
  const double azimuths[] = {0, 70, 150, 220, 300};
  std::vector<TsaiCamera> cameras;
  for (int i = 0; i < 5; ++i) {
    TsaiCamera c = board_viewing_camera(tilts[i], 0.45, focal_px, kWidth, kHeight, kKappa1, azimuths[i]);
    c.intrinsics.cx += 17.0;  // a lens centre off the middle
    c.intrinsics.cy -= 9.0;
    cameras.push_back(c);
  }
  return cameras;
}

std::vector<CalibrationView> views_of(const std::vector<TsaiCamera>& cameras, double noise_px, uint64_t seed) {
  std::vector<CalibrationView> views;
  for (size_t i = 0; i < cameras.size(); ++i) {
    views.push_back({fmt::format("view{}.png", i + 1),
                     synthetic_points(cameras[i], board_layout(BoardOptions{}), noise_px, seed * 100 + i)});
  }
  return views;
}

TEST(MultiViewCalibration, RecoversNoiseFreeIntrinsicsAndEveryPose) {
  const std::vector<TsaiCamera> truth = poses();
  const MultiViewCalibration c = calibrate_views(views_of(truth, 0.0, 1), pixel_constants());
  EXPECT_NEAR(c.intrinsics.f, kFocalPx, kExactRelative * kFocalPx);
  EXPECT_NEAR(c.intrinsics.kappa1 * 800 * 800, kKappa1 * 800 * 800, kExactRelative);
  EXPECT_NEAR(c.intrinsics.cx, truth[0].intrinsics.cx, kExactRelative * kFocalPx);
  EXPECT_NEAR(c.intrinsics.cy, truth[0].intrinsics.cy, kExactRelative * kFocalPx);
  EXPECT_NEAR(c.intrinsics.sx, 1.0, kExactRelative);
  ASSERT_EQ(c.views.size(), truth.size());
  for (size_t i = 0; i < truth.size(); ++i) {
    EXPECT_LT((c.views[i].camera.T - truth[i].T).norm(), kExactRelative * truth[i].T.norm()) << i;
    EXPECT_TRUE(c.views[i].consistent) << i;
  }
  EXPECT_EQ(c.verdict, CalibrationVerdict::kOk) << c.reason;
}

TEST(MultiViewCalibration, UncertaintyOfFCoversItsErrorUnderNoise) {
  constexpr double kNoisePx = 0.5;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    const MultiViewCalibration c = calibrate_views(views_of(poses(), kNoisePx, seed), pixel_constants());
    EXPECT_LE(std::abs(c.intrinsics.f / kFocalPx - 1), kCoverSigmas * c.f_rel_uncertainty) << seed;
    EXPECT_NE(c.verdict, CalibrationVerdict::kIllConditioned) << c.reason;
  }
}

TEST(MultiViewCalibration, NamesAViewOfAnotherCameraAndDropsIt) {
  std::vector<CalibrationView> views = views_of(poses(), 0.2, 3);
  // The first view through another lens: its centre 60 px away, ten times the distortion
  // (a mere change of f a planar view absorbs into its distance).
  std::vector<TsaiCamera> other = poses(1.15 * kFocalPx);
  other[0].intrinsics.cx += 60;
  other[0].intrinsics.kappa1 *= 10;
  views[0] = views_of(other, 0.2, 3)[0];
  views[0].name = "zoomed.png";
  const MultiViewCalibration mixed = calibrate_views(views, pixel_constants());
  EXPECT_EQ(mixed.verdict, CalibrationVerdict::kIllConditioned);
  EXPECT_THAT(mixed.reason, HasSubstr("zoomed.png"));
  MultiViewOptions drop;
  drop.drop_inconsistent = true;
  const MultiViewCalibration kept = calibrate_views(views, pixel_constants(), drop);
  ASSERT_EQ(kept.dropped.size(), 1u);
  EXPECT_EQ(kept.dropped[0].name, "zoomed.png");
  EXPECT_EQ(kept.views.size(), 4u);
  EXPECT_NE(kept.verdict, CalibrationVerdict::kIllConditioned) << kept.reason;
  EXPECT_NEAR(kept.intrinsics.f, kFocalPx, kCoverSigmas * kept.f_rel_uncertainty * kFocalPx);
}

TEST(MultiViewCalibration, BadViewsAreRejectedNamingTheView) {
  const std::vector<CalibrationView> good = views_of(poses(), 0.1, 4);
  auto expect_rejected = [&](std::vector<CalibrationView> views, const std::string& needle) {
    try {
      calibrate_views(views, pixel_constants());
      ADD_FAILURE() << "accepted: " << needle;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr(needle));
    }
  };
  expect_rejected({good[0], good[1]}, "at least 3 views");
  std::vector<CalibrationView> twice = good;
  twice[2].name = twice[1].name;
  expect_rejected(twice, "given twice");
  std::vector<CalibrationView> nan = good;
  nan[2].points[5].pixel.x() = NAN;
  expect_rejected(nan, "view3.png: a point is not a finite number");
  std::vector<CalibrationView> outside = good;
  outside[1].points[0].pixel.x() = 1e9;
  expect_rejected(outside, "view2.png: a point at");
  std::vector<CalibrationView> few = good;
  few[4].points.resize(5);
  expect_rejected(few, "view5.png: 5 points");
}

// Real photographs (OpenCV's circle-grid test images). circles/ holds two 640 × 480
// cameras (views 6–11, f ≈ 420 px, and views 2–5, f ≈ 950 px) and one 3908 × 2602 view.
class RealCircleViews : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto root = testing::test_data_dir();
    if (!root) GTEST_SKIP() << testing::kNoTestData;
    dir_ = *root / "circle-grids" / "circles";
    board_.pattern = BoardPattern::kSymmetricCircles;
    board_.marker = BoardMarker::kNone;
    board_.rows = board_.cols = 7;
    board_.pitch_m = 0.025;
    board_.dot_diameter_m = 0.0125;
  }

  std::vector<BoardImageView> load(const std::vector<int>& ids) const {
    std::vector<BoardImageView> views;
    for (int id : ids) {
      const std::string path = (dir_ / fmt::format("circles{}.png", id)).string();
      views.push_back({fmt::format("circles{}.png", id), cv::imread(path, cv::IMREAD_GRAYSCALE)});
    }
    return views;
  }

  static TsaiIntrinsics constants() {
    TsaiIntrinsics k = TsaiIntrinsics::from_sensor(1, 1, 1, 1, 640, 480);
    k.cx = 319.5;
    k.cy = 239.5;
    return k;
  }

  std::filesystem::path dir_;
  BoardOptions board_;
};

TEST_F(RealCircleViews, MultiViewFIsStableAndEverySingleViewSigmaCoversIt) {
  // Leave-one-out: no single view moves f by more than this (of f); measured 2–6 %.
  constexpr double kMaxLeaveOneOutSpread = 0.10;
  for (const std::vector<int>& camera : {std::vector<int>{6, 7, 8, 9, 10, 11}, std::vector<int>{2, 3, 4, 5}}) {
    const BoardViewsCalibration multi = calibrate_board_views(load(camera), board_, constants(), {}, true, true);
    const MultiViewCalibration& c = multi.calibration;
    EXPECT_NE(c.verdict, CalibrationVerdict::kIllConditioned) << c.reason;
    ASSERT_TRUE(multi.leave_one_out);
    EXPECT_LT(multi.leave_one_out->spread_rel, kMaxLeaveOneOutSpread);
    const double f_ref = c.intrinsics.f;
    // The reference's own uncertainty: the jackknife's over the views, which the real
    // views' scatter shows to be larger than the joint fit's Jacobian says.
    const double ref_sigma = std::max(c.f_rel_uncertainty, multi.leave_one_out->stddev_rel);
    for (const BoardImageView& view : load(camera)) {
      BoardCalibrationOptions options;
      const BoardCalibration single = calibrate_board_image(view.image, board_, constants(), options);
      const CalibrationReport& r = single.calibration.report;
      if (!single.calibration.camera || r.verdict == CalibrationVerdict::kIllConditioned) continue;
      const double error = std::abs(single.calibration.camera->intrinsics.f / f_ref - 1);
      const double sigma = std::hypot(r.f_rel_uncertainty, ref_sigma);
      EXPECT_LE(error, kCoverSigmas * sigma)
          << view.name << ": f " << single.calibration.camera->intrinsics.f << " against " << f_ref << ", ±"
          << 100 * r.f_rel_uncertainty << " % (" << r.reason << ")";
      RecordProperty(view.name + "_sigmas", std::to_string(error / sigma));
    }
  }
}

TEST_F(RealCircleViews, ViewsOfTwoCamerasAreNamedInconsistent) {
  const BoardViewsCalibration mixed = calibrate_board_views(load({2, 3, 4, 5, 6, 7, 8, 9, 10, 11}), board_, constants());
  EXPECT_EQ(mixed.calibration.verdict, CalibrationVerdict::kIllConditioned);
  EXPECT_THAT(mixed.calibration.reason, HasSubstr("do not share the others' intrinsics"));
}

TEST_F(RealCircleViews, AViewOfAnotherImageSizeIsRejectedByName) {
  try {
    calibrate_board_views(load({6, 8, 11, 12}), board_, constants());
    ADD_FAILURE() << "circles12.png (3908 x 2602) was accepted among 640 x 480 views";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("circles12.png: 3908 x 2602 px"));
  }
}

}  // namespace
}  // namespace omnilux
