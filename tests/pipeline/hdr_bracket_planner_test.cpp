#include "pipeline/hdr/bracket_planner.h"

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "core/error.h"
#include "sim/synthetic/hdr_synthetic.h"

namespace omnilux {
namespace {

// Step sizes are compared in stops up to rounding of the geometric series.
constexpr double kStopTol = 1e-9;

SyntheticCamera noiseless_linear() {
  SyntheticCamera camera;
  camera.response = SyntheticResponseKind::kLinear;
  camera.read_noise_e = 0;
  camera.full_well_e = 1e12;  // shot noise negligible: the plan's rule is checked exactly
  camera.bit_depth = 16;      // one metering frame spans the test scenes
  return camera;
}

ResponseCurve linear_curve() { return ResponseCurve::linear(SensorLevels{16, 0, 65535}, 3); }

// hdrgen's rule as it stands: every sample counts, none is an outlier.
HdrOptions every_sample() {
  HdrOptions options;
  options.plan_dark_outliers = 0;
  options.plan_bright_outliers = 0;
  return options;
}

// The hdrgen rule on the frames the plan asks for.
// The plan can only be as exact as the metering frame: its darkest and brightest
// samples are rounded to ±0.5 DN, which `meter` gives as relative slack.
void expect_rule_holds(const cv::Mat& radiance, const BracketPlan& plan, const SyntheticCamera& camera,
                       const HdrOptions& options, const cv::Mat& meter) {
  double meter_lo = 0, meter_hi = 0;
  cv::minMaxLoc(meter.reshape(1), &meter_lo, &meter_hi);
  const double slack_lo = 0.5 / std::max(meter_lo, 0.5);
  const double slack_hi = 0.5 / std::max(meter_hi, 0.5);
  ASSERT_FALSE(plan.exposures_us.empty());
  for (std::size_t k = 1; k < plan.exposures_us.size(); ++k) {
    EXPECT_GT(plan.exposures_us[k], plan.exposures_us[k - 1]);
    EXPECT_LE(std::log2(plan.exposures_us[k] / plan.exposures_us[k - 1]), options.max_step_stops + kStopTol);
  }
  double lo = 0, hi = 0;
  cv::minMaxLoc(shoot_frame(radiance, plan.exposures_us.front(), camera, 1).reshape(1), nullptr, &hi);
  cv::minMaxLoc(shoot_frame(radiance, plan.exposures_us.back(), camera, 2).reshape(1), &lo, nullptr);
  EXPECT_LE(hi, std::ceil(options.plan_bright_fraction * camera.max_value() * (1 + slack_hi)))
      << "the shortest frame saturates";
  EXPECT_GE(lo, std::floor(options.plan_dark_fraction * camera.max_value() * (1 - slack_lo)))
      << "the longest frame has black pixels";
}

TEST(BracketPlanner, FollowsHdrgensRule) {
  const SyntheticCamera camera = noiseless_linear();
  const cv::Mat radiance = synthetic_radiance(120, 90, 3.0, 1.0, 1);
  // A metering frame in which nothing clips: the brightest (at most 1000) at s <= 0.9.
  const double metering_us = 900;
  const cv::Mat meter = shoot_frame(radiance, metering_us, camera, 3);
  const HdrOptions options = every_sample();
  const BracketPlan plan = plan_bracket(meter, metering_us, linear_curve(), options, ExposureLimits{});
  EXPECT_FALSE(plan.short_end_unknown || plan.long_end_unknown || plan.short_end_limited || plan.long_end_limited);
  expect_rule_holds(radiance, plan, camera, options, meter);
}

TEST(BracketPlanner, ClippedMeteringConvergesByMeteringAgain) {
  const SyntheticCamera camera = noiseless_linear();
  const cv::Mat radiance = synthetic_radiance(120, 90, 3.0, 1.0, 2);
  const HdrOptions options = every_sample();
  double metering_us = 20000;  // saturates the bright part, blackens nothing
  BracketPlan plan = plan_bracket(shoot_frame(radiance, metering_us, camera, 4), metering_us, linear_curve(), options,
                                  ExposureLimits{});
  EXPECT_TRUE(plan.short_end_unknown);
  int rounds = 0;
  cv::Mat meter;
  while (plan.short_end_unknown && rounds++ < 10) {
    metering_us = plan.exposures_us.front();
    meter = shoot_frame(radiance, metering_us, camera, 5);
    plan = plan_bracket(meter, metering_us, linear_curve(), options, ExposureLimits{});
  }
  EXPECT_FALSE(plan.short_end_unknown);
  EXPECT_LE(rounds, 5);
  expect_rule_holds(radiance, plan, camera, options, meter);
}

TEST(BracketPlanner, BlackMeteringSaysTheLongEndIsUnknown) {
  const SyntheticCamera camera = noiseless_linear();
  const cv::Mat radiance = synthetic_radiance(60, 40, 3.0, 1.0, 3);
  const BracketPlan plan =
      plan_bracket(shoot_frame(radiance, 1, camera, 6), 1, linear_curve(), HdrOptions{}, ExposureLimits{0.5, 1e6, 16});
  EXPECT_TRUE(plan.long_end_unknown);
  EXPECT_GT(plan.exposures_us.back(), 1.0);
}

TEST(BracketPlanner, StaysWithinTheCameraAndSaysSo) {
  const SyntheticCamera camera = noiseless_linear();
  const cv::Mat radiance = synthetic_radiance(60, 40, 5.0, 1.0, 4);  // five decades: more than the limits allow
  const double metering_us = 2000;
  const ExposureLimits limits{500, 50000, 16};
  const BracketPlan plan =
      plan_bracket(shoot_frame(radiance, metering_us, camera, 7), metering_us, linear_curve(), HdrOptions{}, limits);
  EXPECT_GE(plan.exposures_us.front(), limits.min_exposure_us);
  EXPECT_LE(plan.exposures_us.back(), limits.max_exposure_us);
  EXPECT_TRUE(plan.short_end_limited || plan.short_end_unknown);
  EXPECT_TRUE(plan.long_end_limited);

  const BracketPlan few = plan_bracket(shoot_frame(radiance, metering_us, camera, 7), metering_us, linear_curve(),
                                       HdrOptions{}, ExposureLimits{500, 50000, 2});
  EXPECT_EQ(few.exposures_us.size(), 2U);
  EXPECT_TRUE(few.frames_limited);
}

TEST(BracketPlanner, PastTheLongestExposureTheGainRisesAsFarAsTheShortestAllows) {
  const SyntheticCamera camera = noiseless_linear();
  const cv::Mat radiance = synthetic_radiance(120, 90, 3.0, 1.0, 1);  // three decades
  const double metering_us = 900;
  const cv::Mat meter = shoot_frame(radiance, metering_us, camera, 3);
  const HdrOptions options = every_sample();
  const BracketPlan free = plan_bracket(meter, metering_us, linear_curve(), options, ExposureLimits{});
  ASSERT_FALSE(free.long_end_limited);
  ASSERT_GE(free.exposures_us.size(), 2u);
  const double shortest = free.exposures_us.front(), longest = free.exposures_us.back();

  // A camera whose longest exposure is an eighth of what the dark end needs and whose
  // shortest leaves room: the same frames, at an eighth of the exposure and 8x the gain.
  ExposureLimits dim{shortest / 16, longest / 8, 16, 32};
  BracketPlan plan = plan_bracket(meter, metering_us, linear_curve(), options, dim);
  EXPECT_NEAR(plan.gain, 8, 8 * kStopTol);
  EXPECT_FALSE(plan.long_end_limited);
  ASSERT_EQ(plan.exposures_us.size(), free.exposures_us.size());
  for (std::size_t k = 0; k < plan.exposures_us.size(); ++k) {
    EXPECT_NEAR(plan.exposures_us[k] * plan.gain / free.exposures_us[k], 1, kStopTol) << k;
  }

  // The shortest exposure allows only 4x: the gain stops there and the long end is short.
  dim.min_exposure_us = shortest / 4;
  plan = plan_bracket(meter, metering_us, linear_curve(), options, dim);
  EXPECT_NEAR(plan.gain, 4, 4 * kStopTol);
  EXPECT_TRUE(plan.long_end_limited);
  EXPECT_NEAR(plan.exposures_us.front(), dim.min_exposure_us, dim.min_exposure_us * kStopTol);
  EXPECT_NEAR(plan.exposures_us.back(), dim.max_exposure_us, dim.max_exposure_us * kStopTol);

  // The camera's gain allows only 2x.
  dim.min_exposure_us = shortest / 16;
  dim.max_gain = 2;
  plan = plan_bracket(meter, metering_us, linear_curve(), options, dim);
  EXPECT_NEAR(plan.gain, 2, 2 * kStopTol);
  EXPECT_TRUE(plan.long_end_limited);

  // Without gain (the default), the exposure stops at the camera's longest.
  dim.max_gain = 1;
  plan = plan_bracket(meter, metering_us, linear_curve(), options, dim);
  EXPECT_EQ(plan.gain, 1);
  EXPECT_TRUE(plan.long_end_limited);
  dim.max_gain = 0.5;  // a gain below the configured one is no limit
  EXPECT_THROW(plan_bracket(meter, metering_us, linear_curve(), options, dim), Error);
}

TEST(BracketPlanner, AnExposurePastTheLongestIsTakenWithGain) {
  const ExposureLimits limits{10, 1000, 16, 8};
  EXPECT_EQ(shutter_and_gain(500, limits).exposure_us, 500);
  EXPECT_EQ(shutter_and_gain(500, limits).gain, 1);
  EXPECT_EQ(shutter_and_gain(4000, limits).exposure_us, 1000);
  EXPECT_EQ(shutter_and_gain(4000, limits).gain, 4);
  EXPECT_EQ(shutter_and_gain(1e6, limits).gain, 8);  // the camera's most
}

TEST(BracketPlanner, NarrowSceneNeedsOneFrame) {
  const SyntheticCamera camera = noiseless_linear();
  const cv::Mat radiance = synthetic_radiance(60, 40, 0.3, 100.0, 5);  // a factor of two
  const double metering_us = 1000;
  const cv::Mat meter = shoot_frame(radiance, metering_us, camera, 8);
  const BracketPlan plan = plan_bracket(meter, metering_us, linear_curve(), every_sample(), ExposureLimits{});
  ASSERT_EQ(plan.exposures_us.size(), 1U);
  expect_rule_holds(radiance, plan, camera, every_sample(), meter);
}

TEST(BracketPlanner, OnlyTheRegionOfInterestCounts) {
  const SyntheticCamera camera = noiseless_linear();
  cv::Mat radiance(40, 80, CV_32FC3, cv::Scalar::all(100));
  radiance(cv::Rect(60, 0, 20, 40)).setTo(cv::Scalar::all(1e5));  // a lamp outside the region
  cv::Mat roi(40, 80, CV_8UC1, cv::Scalar(0));
  roi(cv::Rect(0, 0, 50, 40)).setTo(255);
  const double metering_us = 1000;
  const cv::Mat meter = shoot_frame(radiance, metering_us, camera, 9);
  const BracketPlan inside = plan_bracket(meter, metering_us, linear_curve(), HdrOptions{}, ExposureLimits{}, roi);
  const BracketPlan whole = plan_bracket(meter, metering_us, linear_curve(), HdrOptions{}, ExposureLimits{});
  EXPECT_FALSE(inside.short_end_unknown);
  EXPECT_TRUE(whole.short_end_unknown);
  EXPECT_GT(inside.exposures_us.front(), 10 * whole.exposures_us.front());
}

// A few hot pixels (a glint) and a few black ones (holes) do not stretch the bracket:
// within the outlier shares they are left out; with none left out they set its ends.
TEST(BracketPlanner, OutliersAtEitherEndAreLeftOut) {
  const SyntheticCamera camera = noiseless_linear();
  cv::Mat radiance = synthetic_radiance(100, 100, 1.0, 10.0, 6);  // one decade from 10
  constexpr int kOutliers = 5;  // of 10000 pixels: 0.05 %, inside the default dark share
  for (int k = 0; k < kOutliers; ++k) {
    radiance.at<cv::Vec3f>(10, 10 + k) = cv::Vec3f::all(1e6);
    radiance.at<cv::Vec3f>(80, 10 + k) = cv::Vec3f::all(0);
  }
  const double metering_us = 10;  // the glint is clipped, the holes black
  const cv::Mat meter = shoot_frame(radiance, metering_us, camera, 10);
  HdrOptions options;
  options.plan_bright_outliers = 2.0 * kOutliers / radiance.total();  // the glint's pixels and then some
  const BracketPlan robust = plan_bracket(meter, metering_us, linear_curve(), options, ExposureLimits{});
  EXPECT_FALSE(robust.short_end_unknown || robust.long_end_unknown);
  const BracketPlan exact = plan_bracket(meter, metering_us, linear_curve(), every_sample(), ExposureLimits{});
  EXPECT_TRUE(exact.short_end_unknown);
  EXPECT_TRUE(exact.long_end_unknown);
  EXPECT_GT(exact.exposures_us.size(), robust.exposures_us.size());
}

// The metered plan takes the frames the manual loop would, from either end of a clip.
TEST(BracketPlanner, MeteredPlanFindsBothEnds) {
  const SyntheticCamera camera = noiseless_linear();
  const cv::Mat radiance = synthetic_radiance(120, 90, 4.0, 1.0, 7);  // four decades: no one frame holds them
  const HdrOptions options = every_sample();
  int shots = 0;
  cv::Mat last_short, last_long;
  double short_us = 1e300, long_us = 0;
  const MeterFn meter = [&](double exposure_us) {
    const cv::Mat frame = shoot_frame(radiance, exposure_us, camera, 20 + shots++);
    if (exposure_us < short_us) short_us = exposure_us, last_short = frame;
    if (exposure_us > long_us) long_us = exposure_us, last_long = frame;
    return MeteringFrame{frame, exposure_us};
  };
  const MeteredPlan metered = plan_bracket_metered(meter, 2000, linear_curve(), options, ExposureLimits{});
  EXPECT_FALSE(metered.plan.short_end_unknown || metered.plan.long_end_unknown);
  EXPECT_EQ(static_cast<int>(metered.metered_us.size()), shots);
  EXPECT_GT(shots, 1);  // 2000 µs clips the bright end of four decades
  EXPECT_LE(shots, kMaxMeterings);
  EXPECT_EQ(metered.metered_us.front(), 2000);
  // The rule holds at both ends, each read from the frame that measured it.
  expect_rule_holds(radiance, metered.plan, camera, options, last_short);
  expect_rule_holds(radiance, metered.plan, camera, options, last_long);
}

// A light the camera's shortest exposure still clips ends the metering at that limit,
// and the plan says both that the end is unknown and that the camera limited it.
TEST(BracketPlanner, MeteredPlanStopsAtTheCamerasLimit) {
  const SyntheticCamera camera = noiseless_linear();
  cv::Mat radiance(40, 40, CV_32FC3, cv::Scalar::all(100));
  radiance(cv::Rect(0, 0, 20, 40)).setTo(cv::Scalar::all(1e9));  // clips at any exposure the camera has
  const ExposureLimits limits{50, 1e6, 16};
  std::vector<double> asked;
  const MeterFn meter = [&](double exposure_us) {
    asked.push_back(exposure_us);
    return MeteringFrame{shoot_frame(radiance, exposure_us, camera, 40 + static_cast<int>(asked.size())), exposure_us};
  };
  const MeteredPlan metered = plan_bracket_metered(meter, 10000, linear_curve(), every_sample(), limits);
  EXPECT_TRUE(metered.plan.short_end_unknown);
  EXPECT_TRUE(metered.plan.short_end_limited);
  EXPECT_EQ(metered.plan.exposures_us.front(), limits.min_exposure_us);
  EXPECT_EQ(asked.back(), limits.min_exposure_us);
  // Each metering is shorter than the last, and none is repeated.
  for (std::size_t k = 1; k < asked.size(); ++k) EXPECT_LT(asked[k], asked[k - 1]);
}

TEST(BracketPlanner, BadInputsAreErrors) {
  const cv::Mat frame(4, 4, CV_16UC3, cv::Scalar::all(100));
  const ResponseCurve curve = linear_curve();
  EXPECT_THROW(plan_bracket(frame, 0, curve, HdrOptions{}, ExposureLimits{}), Error);
  EXPECT_THROW(plan_bracket(frame, 1000, curve, HdrOptions{}, ExposureLimits{100, 10, 4}), Error);
  EXPECT_THROW(plan_bracket(cv::Mat(4, 4, CV_16UC1), 1000, curve, HdrOptions{}, ExposureLimits{}), Error);
  EXPECT_THROW(plan_bracket(frame, 1000, curve, HdrOptions{}, ExposureLimits{}, cv::Mat(4, 4, CV_8UC1, cv::Scalar(0))),
               Error);
  const MeterFn meter = [&](double e) { return MeteringFrame{frame, e}; };
  EXPECT_THROW(plan_bracket_metered(meter, 0, curve, HdrOptions{}, ExposureLimits{}), Error);
  EXPECT_THROW(plan_bracket_metered(meter, std::nan(""), curve, HdrOptions{}, ExposureLimits{}), Error);
  const MeterFn broken = [&](double) { return MeteringFrame{frame, -1}; };
  EXPECT_THROW(plan_bracket_metered(broken, 1000, curve, HdrOptions{}, ExposureLimits{}), Error);
}

}  // namespace
}  // namespace omnilux
