#include "pipeline/hdr/response_recovery.h"

#include <cmath>
#include <set>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "sim/synthetic/hdr_synthetic.h"

namespace omnilux {
namespace {

// The accuracy bar: recovered response within 2 % of truth where well exposed.
constexpr double kResponseRelTol = 0.02;
// "Well exposed": hat weight at least this (8-bit: DN 26 to 229). Below it a level is a
// few DN wide in a steep part of the curve, and quantisation alone moves X by more.
constexpr double kWellExposed = 0.2;

const std::vector<double> kExposuresUs = {250, 1000, 4000, 16000, 64000, 256000};  // 2 stops apart

struct Deviation {
  double worst = 0;  // max |X_rec / X_true - 1| over the well-exposed levels, all channels
  int levels = 0;
};

// The curves share the anchor X(mid) = 1, so they compare without a fitted scale.
Deviation deviation(const ResponseCurve& curve, const SyntheticCamera& camera) {
  Deviation d;
  const SensorLevels& lv = curve.levels();
  const int step = std::max(1, lv.max_value() / 1024);
  for (int c = 0; c < curve.channels(); ++c) {
    for (int z = 0; z <= lv.max_value(); z += step) {
      if (hat_weight(z, lv) < kWellExposed) continue;
      d.worst = std::max(d.worst, std::abs(curve.exposure(c, z) / camera.relative_exposure(z) - 1));
      ++d.levels;
    }
  }
  return d;
}

ResponseCurve recover(const SyntheticCamera& camera, std::uint32_t seed, HdrOptions options = {},
                      CfaPattern cfa = CfaPattern::kNone) {
  const cv::Mat radiance = synthetic_radiance(320, 240, 3.5, 1.0, seed);
  options.cfa = cfa;
  return recover_response(shoot_bracket(radiance, kExposuresUs, camera, seed * 100, cfa), options);
}

TEST(ResponseRecovery, GammaWithinTwoPercent) {
  SyntheticCamera camera;  // gamma 2.2, 8-bit, shot and read noise
  const ResponseCurve curve = recover(camera, 1);
  ASSERT_EQ(curve.channels(), 3);
  const Deviation d = deviation(curve, camera);
  EXPECT_GT(d.levels, 3 * 150);
  EXPECT_LE(d.worst, kResponseRelTol);
}

TEST(ResponseRecovery, SCurveWithinTwoPercent) {
  SyntheticCamera camera;
  camera.response = SyntheticResponseKind::kSCurve;
  const Deviation d = deviation(recover(camera, 2), camera);
  EXPECT_LE(d.worst, kResponseRelTol);
}

TEST(ResponseRecovery, LinearWithBlackLevelTwelveBitsInSixteen) {
  SyntheticCamera camera;
  camera.response = SyntheticResponseKind::kLinear;
  camera.bit_depth = 12;
  camera.black_level = 64;
  HdrOptions options;
  options.bit_depth = 12;
  options.black_level = 64;
  const ResponseCurve curve = recover(camera, 3, options);
  EXPECT_EQ(curve.levels().bit_depth, 12);
  EXPECT_EQ(curve.levels().black_level, 64);
  EXPECT_EQ(curve.levels().saturation_level, 4095);
  EXPECT_LE(deviation(curve, camera).worst, kResponseRelTol);
}

TEST(ResponseRecovery, BayerPerCfaChannel) {
  SyntheticCamera camera;
  const ResponseCurve curve = recover(camera, 4, {}, CfaPattern::kGr);
  ASSERT_EQ(curve.channels(), 3);
  EXPECT_LE(deviation(curve, camera).worst, kResponseRelTol);
}

TEST(ResponseRecovery, AnchoredAtMidRangeAndMonotonic) {
  const ResponseCurve curve = recover(SyntheticCamera{}, 5);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(curve.exposure(c, curve.levels().mid()), 1.0, 1e-12);
    for (int k = 1; k < curve.knots(); ++k) EXPECT_GE(curve.log_exposure()[c][k], curve.log_exposure()[c][k - 1]);
  }
}

TEST(ResponseRecovery, ReportsSamplesAndResiduals) {
  const cv::Mat radiance = synthetic_radiance(200, 150, 3.5, 1.0, 6);
  RecoveryReport report;
  (void)recover_response(shoot_bracket(radiance, kExposuresUs, SyntheticCamera{}, 7), HdrOptions{}, &report);
  EXPECT_GE(report.samples, HdrOptions{}.samples);
  ASSERT_EQ(report.rms_residual.size(), 3U);
  for (double r : report.rms_residual) EXPECT_LT(r, 0.05) << "residuals of a noise-level bracket are small";
}

TEST(ResponseRecovery, WrongExposureTimesAreDetected) {
  // Frames labelled in reverse: brighter frames claim shorter exposures, so g must fall.
  const cv::Mat radiance = synthetic_radiance(200, 150, 3.5, 1.0, 8);
  std::vector<BracketFrame> frames = shoot_bracket(radiance, kExposuresUs, SyntheticCamera{}, 9);
  for (std::size_t k = 0; k < frames.size(); ++k) frames[k].exposure_us = kExposuresUs[frames.size() - 1 - k];
  try {
    (void)recover_response(frames, HdrOptions{});
    FAIL() << "a falling response must be rejected";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidInput);
    EXPECT_NE(std::string(e.what()).find("exposure times"), std::string::npos) << e.what();
  }
}

TEST(ResponseRecovery, OneExposureIsAClearError) {
  const cv::Mat radiance = synthetic_radiance(64, 48, 2, 1.0, 10);
  const auto frames = shoot_bracket(radiance, {4000}, SyntheticCamera{}, 11);
  try {
    (void)recover_response(frames, HdrOptions{});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("two exposures"), std::string::npos) << e.what();
  }
  // Two frames of the same exposure are still one exposure.
  auto twice = shoot_bracket(radiance, {4000, 4000}, SyntheticCamera{}, 12);
  EXPECT_THROW((void)recover_response(twice, HdrOptions{}), Error);
}

TEST(ResponseRecovery, DuplicatedAndUnsortedExposuresGiveTheSameCurve) {
  const cv::Mat radiance = synthetic_radiance(160, 120, 3.5, 1.0, 13);
  const auto frames = shoot_bracket(radiance, kExposuresUs, SyntheticCamera{}, 14);
  const ResponseCurve sorted = recover_response(frames, HdrOptions{});
  std::vector<BracketFrame> shuffled = {frames[3], frames[0], frames[5], frames[1], frames[4], frames[2]};
  EXPECT_EQ(recover_response(shuffled, HdrOptions{}), sorted) << "order must not matter";
  std::vector<BracketFrame> duplicated = frames;
  duplicated.push_back(shoot_bracket(radiance, {kExposuresUs[2]}, SyntheticCamera{}, 99)[0]);
  EXPECT_LE(deviation(recover_response(duplicated, HdrOptions{}), SyntheticCamera{}).worst, kResponseRelTol);
}

TEST(ResponseRecovery, EverythingSaturatedOrBlackIsAClearError) {
  for (int value : {0, 255}) {
    const std::vector<BracketFrame> frames = {{cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(value)), 1000, "a"},
                                              {cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(value)), 4000, "b"}};
    try {
      (void)recover_response(frames, HdrOptions{});
      FAIL() << "value " << value;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("black or saturated"), std::string::npos) << e.what();
    }
  }
  // A noise floor that does not grow with exposure determines no curve either.
  const cv::Mat radiance = synthetic_radiance(64, 48, 1, 1.0, 15);
  EXPECT_THROW((void)recover_response(shoot_bracket(radiance * 1e-9, {1000, 4000, 16000}, SyntheticCamera{}, 16),
                                      HdrOptions{}),
               Error);
}

TEST(ResponseRecovery, CfaNeedsMosaics) {
  const cv::Mat radiance = synthetic_radiance(64, 48, 2, 1.0, 17);
  HdrOptions options;
  options.cfa = CfaPattern::kRg;
  EXPECT_THROW((void)recover_response(shoot_bracket(radiance, {1000, 4000}, SyntheticCamera{}, 18), options), Error);
}

TEST(SampleSelection, AvoidsEdgesAndSpansTheRange) {
  // A staircase of flat steps with sharp edges between them, in one 8-bit frame pair.
  cv::Mat a(100, 200, CV_8UC1), b(100, 200, CV_8UC1);
  for (int x = 0; x < 200; ++x) {
    a.col(x).setTo(10 + (x / 20) * 20);
    b.col(x).setTo(std::min(255, 2 * (10 + (x / 20) * 20)));
  }
  const SensorLevels levels{8, 0, 255};
  const std::vector<cv::Point> points = select_samples({a, b}, 0, levels, 10);
  ASSERT_EQ(points.size(), 10U);
  std::set<int> steps;
  for (const cv::Point& p : points) {
    EXPECT_NE(p.x % 20, 0) << "on an edge at x = " << p.x;
    EXPECT_NE(p.x % 20, 19) << "on an edge at x = " << p.x;
    steps.insert(p.x / 20);
  }
  EXPECT_EQ(steps.size(), 10U) << "one sample per level of the staircase";
}

TEST(SampleSelection, SkipsPixelsNoFrameExposesWell) {
  cv::Mat black(20, 20, CV_8UC1, cv::Scalar(0)), white(20, 20, CV_8UC1, cv::Scalar(255));
  EXPECT_TRUE(select_samples({black, white}, 0, SensorLevels{8, 0, 255}, 50).empty());
}

}  // namespace
}  // namespace omnilux
