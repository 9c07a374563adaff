#include "pipeline/calibration/tsai_calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>

#include <Eigen/Geometry>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "pipeline/calibration/board_layout.h"
#include "pipeline/calibration/tsai_residuals.h"
#include "pipeline/calibration/willson_files.h"
#include "sim/synthetic/synthetic_board.h"
#include "tests/test_data.h"

namespace omnilux {
namespace {

using ::testing::HasSubstr;

// Noise-free points are fitted to rounding: LM stops at a relative step of 1e-14, and
// the f/Tz pair, the worst conditioned, amplifies that by at most ~1e4 at 10° tilt.
constexpr double kExactRelative = 1e-8;

double rotation_angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a * b.transpose()).angle() * 180.0 / 3.14159265358979323846;
}

std::string test_data(const std::string& path) {
  const auto root = testing::test_data_dir();
  return root ? (*root / path).string() : std::string();
}

BoardOptions default_board() { return BoardOptions{}; }

// A 1280 × 960 camera, f = 1400 px, looking at the default board from 0.45 m: the
// board spans about half the image.
TsaiCamera truth_camera(double tilt_deg, double kappa1 = -4e-8, double azimuth_deg = 12.0) {
  TsaiCamera camera = board_viewing_camera(tilt_deg, 0.45, 1400.0, 1280, 960, kappa1, azimuth_deg);
  camera.intrinsics.cx += 11.0;  // the image centre is rarely the middle of the image
  camera.intrinsics.cy -= 7.0;
  return camera;
}

// Sensor constants for the calibration: dx = dy = 1 (f in pixels), centre in the middle.
TsaiIntrinsics pixel_constants(int width = 1280, int height = 960) {
  return TsaiIntrinsics::from_sensor(width, width, 1.0, 1.0, width, height);
}

void expect_matches_truth(const TsaiCamera& estimate, const TsaiCamera& truth, double rel, const std::string& what) {
  const double f = truth.intrinsics.f;
  EXPECT_NEAR(estimate.intrinsics.f, f, rel * f) << what;
  // κ1 in px⁻² is tiny; compare its effect at the image corner (800 px) instead.
  EXPECT_NEAR(estimate.intrinsics.kappa1 * 800 * 800, truth.intrinsics.kappa1 * 800 * 800, rel) << what;
  EXPECT_NEAR(estimate.intrinsics.cx, truth.intrinsics.cx, rel * f) << what;
  EXPECT_NEAR(estimate.intrinsics.cy, truth.intrinsics.cy, rel * f) << what;
  EXPECT_LE(rotation_angle_deg(estimate.R, truth.R), rel * 57.3) << what;
  EXPECT_LE((estimate.T - truth.T).norm(), rel * truth.T.norm()) << what;
}

TEST(TsaiCalibration, RecoversNoiseFreeCoplanarCamerasExactly) {
  for (const double tilt : {10.0, 30.0, 45.0, 60.0, 80.0}) {
    const TsaiCamera truth = truth_camera(tilt);
    const CalibrationPoints points = synthetic_points(truth, board_layout(default_board()), 0.0, 1);
    const TsaiCalibration result = calibrate_tsai(points, pixel_constants());
    ASSERT_TRUE(result.camera) << tilt;
    expect_matches_truth(*result.camera, truth, kExactRelative, "tilt " + std::to_string(tilt));
    EXPECT_LT(result.report.rms_px, 1e-6);
    EXPECT_NEAR(result.report.tilt_deg, tilt, 1e-6);
  }
}

TEST(TsaiCalibration, RecoversStrongBarrelDistortion) {
  // κ1 = -2.5e-7 px⁻²: the image corner (800 px) moves inwards by 14%.
  const TsaiCamera truth = truth_camera(40.0, -2.5e-7);
  const CalibrationPoints points = synthetic_points(truth, board_layout(default_board()), 0.0, 1);
  const TsaiCalibration result = calibrate_tsai(points, pixel_constants());
  ASSERT_TRUE(result.camera);
  expect_matches_truth(*result.camera, truth, kExactRelative, "barrel");
}

TEST(TsaiCalibration, RecoversNoiseFreeNonCoplanarCameraWithScale) {
  TsaiCamera truth = truth_camera(35.0, 6e-8);
  truth.intrinsics.sx = 1.0125;
  std::vector<BoardFeature> features;
  for (const double z : {0.0, 0.04, 0.08}) {
    for (BoardFeature f : board_layout(default_board())) {
      f.world.z() = z;
      features.push_back(f);
    }
  }
  const CalibrationPoints points = synthetic_points(truth, features, 0.0, 1);
  const TsaiCalibration result = calibrate_tsai(points, pixel_constants());
  ASSERT_TRUE(result.camera);
  expect_matches_truth(*result.camera, truth, kExactRelative, "non-coplanar");
  EXPECT_NEAR(result.camera->intrinsics.sx, 1.0125, kExactRelative);
  EXPECT_FALSE(result.report.coplanar);
}

TEST(TsaiCalibration, UncertaintyOfFCoversItsErrorUnderNoise) {
  // 0.3 px noise at 45°: over seeds, f's error stays within 3 reported sigmas, and the
  // sigma itself is near the spread (a wrong covariance would be off by a large factor).
  const TsaiCamera truth = truth_camera(45.0);
  double sum_sq = 0, sum_sigma = 0;
  constexpr int kSeeds = 12;
  TsaiCalibrationOptions free_centre;  // the reported sigmas are the free fit's
  free_centre.centre_prior = CentrePrior::kNone;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const CalibrationPoints points = synthetic_points(truth, board_layout(default_board()), 0.3, seed);
    const TsaiCalibration result = calibrate_tsai(points, pixel_constants(), free_centre);
    ASSERT_TRUE(result.camera);
    const double rel_error = result.camera->intrinsics.f / truth.intrinsics.f - 1.0;
    EXPECT_LE(std::abs(rel_error), 3 * result.report.f_rel_uncertainty + 1e-12) << seed;
    EXPECT_NEAR(result.report.noise_px, 0.3, 0.1) << seed;
    sum_sq += rel_error * rel_error;
    sum_sigma += result.report.f_rel_uncertainty;
  }
  const double spread = std::sqrt(sum_sq / kSeeds), sigma = sum_sigma / kSeeds;
  EXPECT_GT(spread, sigma / 3);  // 12 samples: the spread is within a factor ~1.5 of sigma
  EXPECT_LT(spread, sigma * 3);
}

// The centre prior's sigma in these tests: 1 % of the width, about the 13 px the true
// centre is off the middle.
constexpr double kCentrePriorPx = 12.8;

TsaiCalibrationOptions centre_prior_options(CentrePrior prior = CentrePrior::kSigma) {
  TsaiCalibrationOptions options;
  options.centre_prior = prior;
  if (prior == CentrePrior::kSigma) options.centre_prior_px = kCentrePriorPx;
  return options;
}

TEST(TsaiCalibration, CentrePriorLeavesNoiseFreePointsExact) {
  // No residual noise gives the prior no weight: the points alone decide.
  const TsaiCamera truth = truth_camera(45.0);
  const CalibrationPoints points = synthetic_points(truth, board_layout(default_board()), 0.0, 1);
  const TsaiCalibration result = calibrate_tsai(points, pixel_constants(), centre_prior_options());
  ASSERT_TRUE(result.camera);
  expect_matches_truth(*result.camera, truth, kExactRelative, "centre prior");
  EXPECT_EQ(result.report.centre_prior_px, kCentrePriorPx);
  EXPECT_EQ(result.report.centre_prior, "sigma");
  const TsaiCalibration free = calibrate_tsai(points, pixel_constants(), centre_prior_options(CentrePrior::kNone));
  EXPECT_TRUE(std::isnan(free.report.centre_prior_px));
  EXPECT_EQ(free.report.centre_prior, "");
}

TEST(TsaiCalibration, EstimatedCentrePriorLeavesNoiseFreePointsExact) {
  // The true centre is 13 px off the start and the points determine it exactly: the
  // estimated prior is wide beside the centre's zero covariance and moves nothing.
  const TsaiCamera truth = truth_camera(45.0);
  const CalibrationPoints points = synthetic_points(truth, board_layout(default_board()), 0.0, 1);
  const TsaiCalibration result = calibrate_tsai(points, pixel_constants(), centre_prior_options(CentrePrior::kEstimated));
  ASSERT_TRUE(result.camera);
  expect_matches_truth(*result.camera, truth, kExactRelative, "estimated centre prior");
  EXPECT_EQ(result.report.centre_prior, "estimated");
  // The sigma that best explains a 13 px offset seen without noise is of that size.
  const double offset = std::hypot(truth.intrinsics.cx - pixel_constants().cx, truth.intrinsics.cy - pixel_constants().cy);
  EXPECT_GT(result.report.centre_prior_px, offset / 2);
  EXPECT_LT(result.report.centre_prior_px, offset * 2);
}

TEST(TsaiCalibration, EstimatedCentrePriorHoldsAnOffsetTheNoiseExplains) {
  // The true centre is the start: whatever offset the free fit finds under 1 px noise at
  // 20° is noise, and the estimated prior should shrink it. Over seeds, the centre ends
  // nearer the truth than the free fit's in most draws, and the median error of f drops.
  TsaiCamera truth = truth_camera(20.0);
  truth.intrinsics.cx = pixel_constants().cx;
  truth.intrinsics.cy = pixel_constants().cy;
  constexpr int kSeeds = 9;
  std::vector<double> free_errors, estimated_errors;
  int held = 0, nearer = 0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const CalibrationPoints points = synthetic_points(truth, board_layout(default_board()), 1.0, seed);
    const TsaiCalibration free = calibrate_tsai(points, pixel_constants(), centre_prior_options(CentrePrior::kNone));
    const TsaiCalibration estimated =
        calibrate_tsai(points, pixel_constants(), centre_prior_options(CentrePrior::kEstimated));
    ASSERT_TRUE(free.camera && estimated.camera);
    auto centre_error = [&](const TsaiCamera& c) {
      return std::hypot(c.intrinsics.cx - truth.intrinsics.cx, c.intrinsics.cy - truth.intrinsics.cy);
    };
    if (estimated.report.centre_prior_px == 0) ++held;
    if (centre_error(*estimated.camera) < centre_error(*free.camera)) ++nearer;
    free_errors.push_back(std::abs(free.camera->intrinsics.f / truth.intrinsics.f - 1));
    estimated_errors.push_back(std::abs(estimated.camera->intrinsics.f / truth.intrinsics.f - 1));
  }
  EXPECT_GE(nearer, kSeeds - 1);
  EXPECT_GE(held, kSeeds / 2) << "a noise-only offset should mostly be held at the start";
  std::nth_element(free_errors.begin(), free_errors.begin() + kSeeds / 2, free_errors.end());
  std::nth_element(estimated_errors.begin(), estimated_errors.begin() + kSeeds / 2, estimated_errors.end());
  // Measured: 16.8 % -> 0.98 % (a free centre wanders by tens of pixels here); asked:
  // at least a factor of three.
  constexpr double kRequiredGain = 3.0;
  EXPECT_LT(estimated_errors[kSeeds / 2] * kRequiredGain, free_errors[kSeeds / 2]);
}

TEST(TsaiCalibration, CentrePriorSteadiesFUnderNoise) {
  // 1 px noise, 45° tilt, one view: the free centre wanders by tens of pixels and f with
  // it; a prior of the centre's true spread cuts the median error of f (4 % -> under 1 %
  // in bench calib).
  const TsaiCamera truth = truth_camera(45.0);
  constexpr int kSeeds = 9;
  std::vector<double> free_errors, prior_errors;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const CalibrationPoints points = synthetic_points(truth, board_layout(default_board()), 1.0, seed);
    const TsaiCalibration free = calibrate_tsai(points, pixel_constants(), centre_prior_options(CentrePrior::kNone));
    const TsaiCalibration prior = calibrate_tsai(points, pixel_constants(), centre_prior_options());
    ASSERT_TRUE(free.camera && prior.camera);
    free_errors.push_back(std::abs(free.camera->intrinsics.f / truth.intrinsics.f - 1));
    prior_errors.push_back(std::abs(prior.camera->intrinsics.f / truth.intrinsics.f - 1));
  }
  std::nth_element(free_errors.begin(), free_errors.begin() + kSeeds / 2, free_errors.end());
  std::nth_element(prior_errors.begin(), prior_errors.begin() + kSeeds / 2, prior_errors.end());
  // The prior must at least halve the median error: the bench shows a factor of five.
  constexpr double kRequiredGain = 2.0;
  EXPECT_LT(prior_errors[kSeeds / 2] * kRequiredGain, free_errors[kSeeds / 2]);
}

TEST(TsaiCalibration, CentrePriorOnlyAfterTheFullStageWithAPositiveSigma) {
  const CalibrationPoints points = synthetic_points(truth_camera(45.0), board_layout(default_board()), 0.0, 1);
  TsaiCalibrationOptions after_basic = centre_prior_options();
  after_basic.stages = TsaiStages::kBasic;
  TsaiCalibrationOptions negative = centre_prior_options();
  negative.centre_prior_px = -1;
  TsaiCalibrationOptions sigma_without_sigma_prior = centre_prior_options(CentrePrior::kEstimated);
  sigma_without_sigma_prior.centre_prior_px = 5;
  for (const TsaiCalibrationOptions& options : {after_basic, negative, sigma_without_sigma_prior}) {
    try {
      calibrate_tsai(points, pixel_constants(), options);
      ADD_FAILURE() << "a centre prior of " << options.centre_prior_px << " px was accepted";
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr("centre_prior"));
    }
  }
}

TEST(TsaiCalibration, NearlyFrontoParallelBoardIsIllConditioned) {
  // 0.3°: the linear stage cannot separate f from Tz at all.
  {
    const TsaiCamera truth = truth_camera(0.3);
    const CalibrationPoints points = synthetic_points(truth, board_layout(default_board()), 0.1, 3);
    const TsaiCalibration result = calibrate_tsai(points, pixel_constants());
    EXPECT_EQ(result.report.verdict, CalibrationVerdict::kIllConditioned);
    // The linear stage finds no f, or the optimisation runs to the region's edge from it:
    // either way no camera is returned.
    EXPECT_FALSE(result.camera);
    EXPECT_THAT(result.report.reason,
                ::testing::AnyOf(HasSubstr("f and Tz are inseparable"), HasSubstr("does not determine f and Tz")));
  }
  // 3°: it can, but f's uncertainty under 0.3 px of noise is far beyond 10%.
  {
    const TsaiCamera truth = truth_camera(3.0);
    const CalibrationPoints points = synthetic_points(truth, board_layout(default_board()), 0.3, 3);
    const TsaiCalibration result = calibrate_tsai(points, pixel_constants());
    EXPECT_EQ(result.report.verdict, CalibrationVerdict::kIllConditioned) << result.report.reason;
    EXPECT_THAT(result.report.reason, HasSubstr("f is determined only to"));
  }
}

TEST(TsaiCalibration, ModerateTiltIsWeakAndGoodTiltIsOk) {
  const CalibrationPoints weak = synthetic_points(truth_camera(20.0), board_layout(default_board()), 0.1, 5);
  EXPECT_EQ(calibrate_tsai(weak, pixel_constants()).report.verdict, CalibrationVerdict::kWeak);
  const CalibrationPoints good = synthetic_points(truth_camera(50.0), board_layout(default_board()), 0.1, 5);
  const TsaiCalibration result = calibrate_tsai(good, pixel_constants());
  EXPECT_EQ(result.report.verdict, CalibrationVerdict::kOk) << result.report.reason;
}

TEST(TsaiCalibration, MirroredBoardPutsTheCameraBelowIt) {
  CalibrationPoints points = synthetic_points(truth_camera(45.0), board_layout(default_board()), 0.1, 7);
  TsaiCalibrationOptions above;
  above.camera_side = PlaneSide::kAbove;
  ASSERT_TRUE(calibrate_tsai(points, pixel_constants(), above).camera);
  for (CalibrationPoint& p : points) p.world.y() = -p.world.y();  // left-handed world frame
  // Coplanar points alone cannot tell: the mirror image is a camera below the plane.
  const TsaiCalibration any = calibrate_tsai(points, pixel_constants());
  ASSERT_TRUE(any.camera);
  EXPECT_LT(any.camera->centre().z(), 0.0);
  EXPECT_THAT([&] { (void)calibrate_tsai(points, pixel_constants(), above); },
              ::testing::ThrowsMessage<Error>(HasSubstr("mirrored")));
}

TEST(TsaiCalibration, MirroredNonCoplanarWorldIsAHandednessError) {
  std::vector<BoardFeature> features;
  for (const double z : {0.0, 0.05}) {
    for (BoardFeature f : board_layout(default_board())) {
      f.world.z() = z;
      features.push_back(f);
    }
  }
  CalibrationPoints points = synthetic_points(truth_camera(45.0), features, 0.1, 7);
  for (CalibrationPoint& p : points) p.world.x() = -p.world.x();
  EXPECT_THAT([&] { (void)calibrate_tsai(points, pixel_constants()); },
              ::testing::ThrowsMessage<Error>(HasSubstr("mirrored")));
}

TEST(TsaiCalibration, PointsOutOfOrderAreRejectedOrIllConditioned) {
  CalibrationPoints points = synthetic_points(truth_camera(45.0), board_layout(default_board()), 0.1, 7);
  std::mt19937 rng(11);
  std::vector<Eigen::Vector2d> pixels;
  for (const CalibrationPoint& p : points) pixels.push_back(p.pixel);
  std::shuffle(pixels.begin(), pixels.end(), rng);
  for (size_t i = 0; i < points.size(); ++i) points[i].pixel = pixels[i];
  try {
    const TsaiCalibration result = calibrate_tsai(points, pixel_constants());
    EXPECT_EQ(result.report.verdict, CalibrationVerdict::kIllConditioned);
    EXPECT_THAT(result.report.reason, HasSubstr("correspondences"));
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidInput) << e.what();
  }
}

TEST(TsaiCalibration, RejectsTooFewAndDegeneratePoints) {
  const CalibrationPoints all = synthetic_points(truth_camera(45.0), board_layout(default_board()), 0.0, 1);
  const CalibrationPoints few(all.begin(), all.begin() + 8);
  EXPECT_THAT([&] { (void)calibrate_tsai(few, pixel_constants()); },
              ::testing::ThrowsMessage<Error>(HasSubstr("8 points; coplanar calibration needs at least 11")));
  CalibrationPoints line;
  for (const CalibrationPoint& p : all) {
    if (p.world.y() == 0) line.push_back(p);
  }
  for (const CalibrationPoint& p : all) {
    if (p.world.y() == 0 && line.size() < 12) line.push_back(p);  // 12 points on one line
  }
  EXPECT_THAT([&] { (void)calibrate_tsai(line, pixel_constants()); },
              ::testing::ThrowsMessage<Error>(HasSubstr("degenerate")));
  CalibrationPoints lifted = all;  // coplanar, but not at z = 0: the non-coplanar algorithm refuses
  for (CalibrationPoint& p : lifted) p.world.z() = 0.05;
  EXPECT_THAT([&] { (void)calibrate_tsai(lifted, pixel_constants()); },
              ::testing::ThrowsMessage<Error>(HasSubstr("lie in one plane")));
}

TEST(TsaiResiduals, JetDerivativesMatchFiniteDifferences) {
  // The cubic's derivative comes from one Newton step on Jets: check it, and every
  // other column, against central differences.
  using tsai_detail::kParamCount;
  TsaiCamera camera = truth_camera(40.0, -2.5e-7);
  camera.intrinsics.sx = 1.01;
  const CalibrationPoints points = synthetic_points(camera, board_layout(default_board()), 0.5, 2);
  const tsai_detail::Params p = tsai_detail::params_from_camera(camera);
  std::array<int, kParamCount> all;
  std::array<double, kParamCount> unit;
  for (int i = 0; i < kParamCount; ++i) {
    all[i] = i;
    unit[i] = 1.0;
  }
  for (const TsaiCost cost : {TsaiCost::kImagePixels, TsaiCost::kUndistortedSensor}) {
    const tsai_detail::Residuals<kParamCount> functor(points, camera.intrinsics, p, all, unit, cost);
    using Jet = ceres::Jet<double, kParamCount>;
    std::array<Jet, kParamCount> x;
    for (int i = 0; i < kParamCount; ++i) x[i] = Jet(p[i], i);
    std::vector<Jet> r(functor.NumResiduals());
    functor(x.data(), r.data());
    for (int j = 0; j < kParamCount; ++j) {
      // A step of 1e-6 relative balances truncation (h²) and rounding (eps / h).
      const double h = 1e-6 * std::max(1.0, std::abs(p[j])) * (j == tsai_detail::kKappa1 ? 1e-6 : 1.0);
      std::array<double, kParamCount> plus = p, minus = p;
      plus[j] += h;
      minus[j] -= h;
      Eigen::VectorXd rp(functor.NumResiduals()), rm(functor.NumResiduals());
      functor(plus.data(), rp.data());
      functor(minus.data(), rm.data());
      const Eigen::VectorXd numeric = (rp - rm) / (2 * h);
      // Central differences are good to ~1e-7 of the column's largest entry here.
      const double tolerance = 1e-6 * numeric.cwiseAbs().maxCoeff();
      for (int i = 0; i < functor.NumResiduals(); ++i) {
        EXPECT_NEAR(r[i].v[j], numeric[i], tolerance) << "param " << j << " residual " << i;
      }
    }
  }
}

// Willson's published calibrations of his synthetic data. His MINPACK runs stop early
// in the flat f/Tz valley; where our parameters differ from his, they reach a lower
// value of his own cost function, and refining from his solution lands on ours.
class WillsonReference : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!testing::test_data_dir()) GTEST_SKIP() << testing::kNoTestData;
  }

  // Willson's Photometrics Star I constants and starting centre (initialize_photometrics_parms).
  static TsaiIntrinsics photometrics() {
    TsaiIntrinsics k = TsaiIntrinsics::from_sensor(576, 576, 0.023, 0.023, 576, 384);
    k.cx = 258.0;
    k.cy = 204.0;
    return k;
  }

  void check(const std::string& name) {
    const auto points = load_willson_points(test_data("tsai-willson/" + name + "_cd.dat"));
    ASSERT_TRUE(points.ok()) << points.error().message;
    const auto published = load_willson_camera(test_data("tsai-willson/" + name + "_cpcc.dat"));
    ASSERT_TRUE(published.ok()) << published.error().message;
    // Willson's full optimisation: a free centre.
    TsaiCalibrationOptions willson_cost;
    willson_cost.cost = TsaiCost::kUndistortedSensor;
    willson_cost.centre_prior = CentrePrior::kNone;
    const TsaiCalibration ours = calibrate_tsai(*points, photometrics(), willson_cost);
    ASSERT_TRUE(ours.camera);
    const TsaiCamera& c = *ours.camera;
    const TsaiCamera& w = *published;

    const double our_cost = tsai_cost(c, *points, TsaiCost::kUndistortedSensor);
    const double his_cost = tsai_cost(w, *points, TsaiCost::kUndistortedSensor);
    std::printf("%s, Willson's cost (undistorted sensor, mm²): ours %.10e, Willson's %.10e\n", name.c_str(), our_cost,
                his_cost);
    std::printf("%s: f %.8f vs %.8f, kappa1 %.8e vs %.8e, Cx %.6f vs %.6f, Cy %.6f vs %.6f, Tz %.4f vs %.4f\n",
                name.c_str(), c.intrinsics.f, w.intrinsics.f, c.intrinsics.kappa1, w.intrinsics.kappa1, c.intrinsics.cx,
                w.intrinsics.cx, c.intrinsics.cy, w.intrinsics.cy, c.T.z(), w.T.z());
    const bool reproduces = std::abs(c.intrinsics.f / w.intrinsics.f - 1) < 1e-4 &&
                            std::abs(c.intrinsics.kappa1 / w.intrinsics.kappa1 - 1) < 1e-4 &&
                            std::abs(c.intrinsics.cx / w.intrinsics.cx - 1) < 1e-4 &&
                            std::abs(c.intrinsics.cy / w.intrinsics.cy - 1) < 1e-4 && std::abs(c.T.z() / w.T.z() - 1) < 1e-4;
    if (!reproduces) {
      // Lower by more than rounding: his parameters are not the minimum of his cost.
      EXPECT_LT(our_cost, his_cost * (1 - 1e-6));
      // Refining from his parameters converges to ours: ours is the minimum he was
      // heading for, not a different one.
      TsaiCamera start = w;
      start.intrinsics.width = 576;
      start.intrinsics.height = 384;
      const TsaiCalibration refined = refine_tsai(*points, start, willson_cost);
      ASSERT_TRUE(refined.camera);
      // The valley is flat: f is determined to ~1e-6 by the cost minimum's curvature.
      EXPECT_NEAR(refined.camera->intrinsics.f, c.intrinsics.f, 1e-5 * c.intrinsics.f);
      EXPECT_NEAR(refined.camera->T.z(), c.T.z(), 1e-5 * std::abs(c.T.z()));
      // And the difference from his parameters is within the parameters' own
      // uncertainty (2 sigma), so his data does not tell them apart.
      const CalibrationReport& r = ours.report;
      EXPECT_LE(std::abs(c.intrinsics.f / w.intrinsics.f - 1), 2 * r.f_rel_uncertainty);
      EXPECT_LE(std::abs(c.T.z() / w.T.z() - 1), 2 * r.tz_rel_uncertainty);
      EXPECT_LE(std::abs(c.intrinsics.kappa1 - w.intrinsics.kappa1), 2 * r.kappa1_sigma);
      EXPECT_LE(std::abs(c.intrinsics.cx - w.intrinsics.cx), 2 * r.cx_sigma_px);
      EXPECT_LE(std::abs(c.intrinsics.cy - w.intrinsics.cy), 2 * r.cy_sigma_px);
    }
    // R, Tx and Ty are well determined and match.
    EXPECT_LE(rotation_angle_deg(c.R, w.R), 0.01);
    EXPECT_NEAR(c.T.x(), w.T.x(), 0.5);  // mm, at 2 to 6 m
    EXPECT_NEAR(c.T.y(), w.T.y(), 0.5);
    EXPECT_NEAR(c.intrinsics.sx, w.intrinsics.sx, 1e-5);

    // On the image-plane cost, the default, ours is lower than his too.
    TsaiCalibrationOptions pixel_cost;
    pixel_cost.centre_prior = CentrePrior::kNone;
    const TsaiCalibration pixel = calibrate_tsai(*points, photometrics(), pixel_cost);
    ASSERT_TRUE(pixel.camera);
    const double our_px = tsai_cost(*pixel.camera, *points, TsaiCost::kImagePixels);
    const double his_px = tsai_cost(w, *points, TsaiCost::kImagePixels);
    std::printf("%s, image-plane cost (px²): ours %.10e, Willson's %.10e\n", name.c_str(), our_px, his_px);
    EXPECT_LT(our_px, his_px);
  }
};

TEST_F(WillsonReference, CoplanarFullOptimisation) { check("cc"); }
TEST_F(WillsonReference, NonCoplanarFullOptimisation) { check("ncc"); }

TEST(WillsonFiles, RejectsMalformedLinesNamingFileAndLine) {
  const std::string path = ::testing::TempDir() + "/willson_bad.dat";
  std::FILE* f = std::fopen(path.c_str(), "w");
  ASSERT_NE(f, nullptr);
  std::fputs("1 2 0 100 200\n1 2 0 100\n", f);
  std::fclose(f);
  const auto points = load_willson_points(path);
  ASSERT_FALSE(points.ok());
  EXPECT_EQ(points.error().message, path + ":2: expected five numbers 'xw yw zw Xf Yf'");
}

}  // namespace
}  // namespace omnilux
