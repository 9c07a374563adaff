#include "pipeline/hdr/hdr_merge.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/error.h"
#include "hdr_test_support.h"
#include "pipeline/hdr/hdr_preview.h"
#include "pipeline/hdr/response_recovery.h"
#include "sim/synthetic/hdr_synthetic.h"

namespace omnilux {
namespace {

using testing::finite_non_negative;
using testing::median_rel_error;

// The accuracy bar: median relative error of merged radiance at most 1 % where
// at least one frame is well exposed.
constexpr double kMergeMedianRelTol = 0.01;
// "Well exposed" for that: the best frame's hat weight is at least this.
constexpr float kWellExposed = 0.2F;

// Ten times the read noise raises the median error by at most this factor: read noise
// matters only in the darkest samples, which the weights discount.
constexpr double kNoisyDarkGrowth = 1.25;

const std::vector<double> kExposuresUs = {250, 1000, 4000, 16000, 64000, 256000};  // 2 stops apart

struct Scene {
  SyntheticCamera camera;
  cv::Mat radiance;
  cv::Mat truth;   // what a perfect merge returns
  cv::Mat weight;  // best hat weight per sample
  std::vector<BracketFrame> frames;
};

Scene make_scene(const SyntheticCamera& camera, std::uint32_t seed, const std::vector<double>& exposures = kExposuresUs,
                 CfaPattern cfa = CfaPattern::kNone, int width = 320, int height = 240) {
  Scene s;
  s.camera = camera;
  s.radiance = synthetic_radiance(width, height, 3.5, 1.0, seed);
  s.truth = synthetic_merge_truth(s.radiance, camera);
  s.weight = best_exposure_weight(s.radiance, exposures, camera);
  s.frames = shoot_bracket(s.radiance, exposures, camera, seed * 1000, cfa);
  return s;
}

// The true response as a curve table, to separate merge error from recovery error.
ResponseCurve true_curve(const SyntheticCamera& camera, int channels) {
  const SensorLevels levels{camera.bit_depth, camera.black_level, double(camera.max_value())};
  const int knots = std::min(256, camera.max_value() + 1);
  std::vector<double> g(knots);
  for (int k = 0; k < knots; ++k) {
    const double z = double(k) * camera.max_value() / (knots - 1);
    g[k] = std::log(std::max(camera.relative_exposure(std::max(z, camera.black_level + 0.5)), 1e-12));
  }
  return ResponseCurve::recovered(levels, std::vector<std::vector<double>>(channels, g));
}

TEST(HdrMerge, RecoveredGammaWithinOnePercentMedian) {
  const Scene s = make_scene(SyntheticCamera{}, 1);
  const ResponseCurve curve = recover_response(s.frames, HdrOptions{});
  const HdrImage hdr = merge_bracket(s.frames, curve, HdrOptions{});
  ASSERT_EQ(hdr.radiance.type(), CV_32FC3);
  ASSERT_EQ(hdr.mask.type(), CV_8UC1);
  EXPECT_TRUE(finite_non_negative(hdr.radiance));
  EXPECT_LE(median_rel_error(hdr.radiance, s.truth, s.weight, kWellExposed), kMergeMedianRelTol);
}

TEST(HdrMerge, SCurveWithinOnePercentMedian) {
  SyntheticCamera camera;
  camera.response = SyntheticResponseKind::kSCurve;
  const Scene s = make_scene(camera, 2);
  const HdrImage hdr = merge_bracket(s.frames, recover_response(s.frames, HdrOptions{}), HdrOptions{});
  EXPECT_LE(median_rel_error(hdr.radiance, s.truth, s.weight, kWellExposed), kMergeMedianRelTol);
}

TEST(HdrMerge, LinearModeTwelveBitsWithBlackLevel) {
  SyntheticCamera camera;
  camera.response = SyntheticResponseKind::kLinear;
  camera.bit_depth = 12;
  camera.black_level = 64;
  const Scene s = make_scene(camera, 3);
  HdrOptions options;
  options.response = ResponseMode::kLinear;
  options.bit_depth = 12;
  options.black_level = 64;
  const SensorLevels levels = resolve_levels(options, 16);
  const HdrImage hdr = merge_bracket(s.frames, ResponseCurve::linear(levels, 3), options);
  EXPECT_TRUE(finite_non_negative(hdr.radiance));
  EXPECT_LE(median_rel_error(hdr.radiance, s.truth, s.weight, kWellExposed), kMergeMedianRelTol);
}

TEST(HdrMerge, BayerMergedPerSiteThenDemosaiced) {
  const Scene s = make_scene(SyntheticCamera{}, 4, kExposuresUs, CfaPattern::kBg);
  HdrOptions options;
  options.cfa = CfaPattern::kBg;
  const HdrImage hdr = merge_bracket(s.frames, recover_response(s.frames, options), options);
  ASSERT_EQ(hdr.radiance.type(), CV_32FC3);
  EXPECT_TRUE(finite_non_negative(hdr.radiance));
  // Bilinear interpolation adds its own error on the scene's edges; the median is over
  // smooth areas mostly, so the same bar applies.
  EXPECT_LE(median_rel_error(hdr.radiance, s.truth, s.weight, kWellExposed), kMergeMedianRelTol);
}

TEST(HdrMerge, SnrWeightsBeatTheHatOnShotNoise) {
  const Scene s = make_scene(SyntheticCamera{}, 14);
  const ResponseCurve curve = true_curve(s.camera, 3);
  HdrOptions hat;
  hat.merge_weight = MergeWeight::kHat;
  const double error_snr = median_rel_error(merge_bracket(s.frames, curve, {}).radiance, s.truth, s.weight, kWellExposed);
  const double error_hat = median_rel_error(merge_bracket(s.frames, curve, hat).radiance, s.truth, s.weight, kWellExposed);
  EXPECT_LT(error_snr, error_hat);
}

TEST(HdrMerge, MonoFramesGiveGreyRadiance) {
  const Scene s = make_scene(SyntheticCamera{}, 5);
  std::vector<BracketFrame> mono = s.frames;
  for (BracketFrame& f : mono) cv::extractChannel(f.image, f.image, 1);
  const HdrImage hdr = merge_bracket(mono, true_curve(s.camera, 1), HdrOptions{});
  std::vector<cv::Mat> bgr;
  cv::split(hdr.radiance, bgr);
  EXPECT_EQ(cv::norm(bgr[0], bgr[1], cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(bgr[2], bgr[1], cv::NORM_INF), 0.0);
  cv::Mat truth_g, weight_g;
  cv::extractChannel(s.truth, truth_g, 1);
  cv::extractChannel(s.weight, weight_g, 1);
  EXPECT_LE(median_rel_error(bgr[1], truth_g, weight_g, kWellExposed), kMergeMedianRelTol);
}

TEST(HdrMerge, ResultDoesNotDependOnThreadsOrOrder) {
  const Scene s = make_scene(SyntheticCamera{}, 6);
  const ResponseCurve curve = true_curve(s.camera, 3);
  HdrOptions one;
  one.threads = 1;
  HdrOptions many;
  many.threads = 7;
  const HdrImage a = merge_bracket(s.frames, curve, one);
  std::vector<BracketFrame> shuffled = {s.frames[4], s.frames[1], s.frames[5], s.frames[0], s.frames[3], s.frames[2]};
  const HdrImage b = merge_bracket(shuffled, curve, many);
  EXPECT_EQ(cv::norm(a.radiance, b.radiance, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.mask, b.mask, cv::NORM_INF), 0.0);
}

// The fused merge against Eq. 6 written out per sample in double precision: float sums
// over a few frames agree to about this.
constexpr double kKernelRelTol = 1e-5;

// Every this many samples of a row one is saturated in all frames, and every other
// this many black in all frames: random samples are almost never weightless in all
// three, and these put weightless samples at every place in the kernel's blocks,
// beside weighted ones.
constexpr int kSaturatedEvery = 7;
constexpr int kBlackEvery = 11;

// Random samples over the whole range (black and saturated included) on a size whose
// sample count is no multiple of the kernel's blocks, so that block tails and groups
// with weightless samples are exercised.
void expect_merge_matches_eq6(int type, const SensorLevels& levels, std::uint32_t seed) {
  const std::vector<double> exposures_us = {1000, 250, 4000};
  cv::RNG rng(seed);
  std::vector<BracketFrame> frames;
  for (const double t : exposures_us) {
    cv::Mat image(5, 37, type);
    rng.fill(image, cv::RNG::UNIFORM, 0, levels.max_value() + 1);
    frames.push_back({image, t, "frame"});
  }
  const int channels = frames[0].image.channels();
  const auto set_sample = [](cv::Mat& m, int y, int i, int value) {
    if (m.depth() == CV_8U) {
      m.ptr<std::uint8_t>(y)[i] = static_cast<std::uint8_t>(value);
    } else {
      m.ptr<std::uint16_t>(y)[i] = static_cast<std::uint16_t>(value);
    }
  };
  for (BracketFrame& f : frames) {
    for (int y = 0; y < f.image.rows; ++y) {
      for (int i = 0; i < f.image.cols * channels; ++i) {
        if (i % kSaturatedEvery == 3) set_sample(f.image, y, i, levels.max_value());
        if (i % kBlackEvery == 5) set_sample(f.image, y, i, 0);
      }
    }
  }
  // A different response per channel, so that a sample merged with another channel's
  // table is caught.
  std::vector<std::vector<double>> g(channels, std::vector<double>(256));
  for (int c = 0; c < channels; ++c) {
    for (int k = 0; k < 256; ++k) g[c][k] = (1 + 0.25 * c) * std::log((k + 1.0) / 128);
  }
  const ResponseCurve curve = ResponseCurve::recovered(levels, g);
  HdrOptions options;
  options.threads = 2;
  const HdrImage hdr = merge_bracket(frames, curve, options);
  const auto sample = [&](const cv::Mat& m, int y, int i) {
    return m.depth() == CV_8U ? double(m.ptr<std::uint8_t>(y)[i]) : double(m.ptr<std::uint16_t>(y)[i]);
  };
  int weighted = 0;
  int forced = 0;
  for (int y = 0; y < hdr.radiance.rows; ++y) {
    for (int i = 0; i < hdr.radiance.cols * channels; ++i) {
      const int c = i % channels;
      double sum_w = 0;
      double sum = 0;
      for (const BracketFrame& f : frames) {
        const double z = sample(f.image, y, i);
        const double x = curve.exposure(c, z);
        const double w = hat_weight(z, levels) * x;  // the default SNR weight
        sum_w += w;
        sum += w * x / (f.exposure_us * 1e-6);
      }
      const float got = hdr.radiance.ptr<float>(y)[(i / channels) * 3 + (channels == 3 ? c : 0)];
      if (sum_w > 0) {
        EXPECT_NEAR(got, sum / sum_w, kKernelRelTol * sum / sum_w) << "row " << y << " sample " << i;
        ++weighted;
      } else {
        EXPECT_NE(hdr.mask.at<std::uint8_t>(y, i / channels), 0) << "row " << y << " sample " << i;
        // The forced ones: black everywhere (set last, so it wins where both apply)
        // takes the longest frame's value (frame 2, 4000 us), saturated everywhere the
        // shortest's (frame 1, 250 us).
        if (i % kSaturatedEvery == 3 || i % kBlackEvery == 5) {
          const int shown = i % kBlackEvery == 5 ? 2 : 1;
          const double z = sample(frames[shown].image, y, i);
          const double expected = curve.exposure(c, z) / (frames[shown].exposure_us * 1e-6);
          EXPECT_NEAR(got, expected, kKernelRelTol * expected) << "row " << y << " sample " << i;
          ++forced;
        }
      }
    }
  }
  EXPECT_GT(weighted, 0);
  EXPECT_GT(forced, 0);
}

TEST(HdrMerge, FusedKernelMatchesEq6PerSample) {
  expect_merge_matches_eq6(CV_8UC3, SensorLevels{8, 0, 255}, 11);
  expect_merge_matches_eq6(CV_8UC1, SensorLevels{8, 0, 255}, 12);
  expect_merge_matches_eq6(CV_16UC3, SensorLevels{12, 64, 4095}, 13);
}

TEST(HdrMerge, SaturatedEverywhereIsClippedWithTheShortestFramesValue) {
  const std::vector<BracketFrame> frames = {{cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(255)), 4000, "long"},
                                            {cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(255)), 1000, "short"}};
  const ResponseCurve curve = ResponseCurve::linear(SensorLevels{8, 0, 255}, 3);
  const HdrImage hdr = merge_bracket(frames, curve, HdrOptions{});
  EXPECT_TRUE(finite_non_negative(hdr.radiance));
  EXPECT_EQ(hdr.clipped_pixels, 64U);
  EXPECT_EQ(hdr.dark_pixels, 0U);
  EXPECT_EQ(cv::countNonZero(hdr.mask == kHdrClipped), 64);
  // X(255) = 2 (linear, anchored at mid = 127.5), over the shortest frame's 1 ms.
  const float expected = float(curve.exposure(0, 255) / 1e-3);
  EXPECT_FLOAT_EQ(hdr.radiance.at<cv::Vec3f>(3, 3)[0], expected);
}

// A bracket with a gap: black in the shorter frames, saturated in the longer ones. No
// frame measured the pixel; the shortest saturated frame's value is the tightest lower
// bound, and both flags say why.
TEST(HdrMerge, AGapInTheBracketIsClippedAndDarkWithTheShortestSaturatedFramesValue) {
  const std::vector<BracketFrame> frames = {{cv::Mat(4, 8, CV_8UC3, cv::Scalar::all(255)), 1e6, "longest"},
                                            {cv::Mat(4, 8, CV_8UC3, cv::Scalar::all(0)), 1000, "shortest"},
                                            {cv::Mat(4, 8, CV_8UC3, cv::Scalar::all(255)), 64000, "middle"}};
  const ResponseCurve curve = ResponseCurve::linear(SensorLevels{8, 0, 255}, 3);
  const HdrImage hdr = merge_bracket(frames, curve, HdrOptions{});
  EXPECT_TRUE(finite_non_negative(hdr.radiance));
  EXPECT_EQ(cv::countNonZero(hdr.mask == (kHdrClipped | kHdrDark)), 32);
  EXPECT_EQ(hdr.clipped_pixels, 32U);
  EXPECT_EQ(hdr.dark_pixels, 32U);
  const float expected = float(curve.exposure(0, 255) / 64e-3);  // the 64 ms frame
  EXPECT_FLOAT_EQ(hdr.radiance.at<cv::Vec3f>(2, 5)[1], expected);
}

TEST(HdrMerge, BlackEverywhereIsDarkAndZero) {
  const std::vector<BracketFrame> frames = {{cv::Mat(8, 8, CV_16UC1, cv::Scalar(10)), 4000, "long"},
                                            {cv::Mat(8, 8, CV_16UC1, cv::Scalar(3)), 1000, "short"}};
  HdrOptions options;
  options.black_level = 16;  // both frames sit below the pedestal
  const ResponseCurve curve = ResponseCurve::linear(resolve_levels(options, 16), 1);
  const HdrImage hdr = merge_bracket(frames, curve, options);
  EXPECT_TRUE(finite_non_negative(hdr.radiance));
  EXPECT_EQ(hdr.dark_pixels, 64U);
  EXPECT_EQ(cv::countNonZero(hdr.mask == kHdrDark), 64);
  EXPECT_EQ(cv::norm(hdr.radiance, cv::NORM_INF), 0.0);
}

TEST(HdrMerge, FlagsInARealBracketAndNeverNanInfOrNegative) {
  // Radiance beyond both ends of the bracket: some pixels clip, some stay black.
  SyntheticCamera camera;
  const cv::Mat radiance = synthetic_radiance(160, 120, 7, 1e-2, 7);
  const auto frames = shoot_bracket(radiance, {1000, 4000, 16000}, camera, 8);
  const HdrImage hdr = merge_bracket(frames, true_curve(camera, 3), HdrOptions{});
  EXPECT_TRUE(finite_non_negative(hdr.radiance));
  EXPECT_GT(hdr.clipped_pixels, 0U);
  EXPECT_GT(hdr.dark_pixels, 0U);
  // Every clipped pixel is saturated in the shortest frame in some channel.
  const cv::Mat shortest = frames[0].image;
  for (int y = 0; y < hdr.mask.rows; ++y) {
    for (int x = 0; x < hdr.mask.cols; ++x) {
      if (hdr.mask.at<std::uint8_t>(y, x) & kHdrClipped) {
        const cv::Vec3b v = shortest.at<cv::Vec3b>(y, x);
        EXPECT_TRUE(v[0] == 255 || v[1] == 255 || v[2] == 255);
      }
    }
  }
}

TEST(HdrMerge, SingleExposureMergesWithAGivenCurve) {
  const Scene s = make_scene(SyntheticCamera{}, 9, {4000});
  const HdrImage hdr = merge_bracket(s.frames, true_curve(s.camera, 3), HdrOptions{});
  EXPECT_TRUE(finite_non_negative(hdr.radiance));
  EXPECT_LE(median_rel_error(hdr.radiance, s.truth, s.weight, 0.5F), 2 * kMergeMedianRelTol)
      << "one noisy frame: the bar of a merged bracket, doubled";
}

TEST(HdrMerge, DuplicatedExposuresAverage) {
  const Scene s = make_scene(SyntheticCamera{}, 10, {4000, 4000, 4000, 4000});
  const HdrImage four = merge_bracket(s.frames, true_curve(s.camera, 3), HdrOptions{});
  const HdrImage one = merge_bracket({s.frames[0]}, true_curve(s.camera, 3), HdrOptions{});
  // Four frames of the same exposure average their noise: the error falls.
  EXPECT_LT(median_rel_error(four.radiance, s.truth, s.weight, 0.5F),
            0.75 * median_rel_error(one.radiance, s.truth, s.weight, 0.5F));
}

TEST(HdrMerge, ActualExposuresNotRequestedOnes) {
  // The camera applied exposures 10 % off the requested ones (as a driver reports in its
  // metadata): merging with the actual ones is accurate, with the requested ones is not.
  const std::vector<double> requested = {1000, 4000, 16000, 64000};
  const std::vector<double> actual = {1100, 3700, 17000, 60000};
  SyntheticCamera camera;
  const cv::Mat radiance = synthetic_radiance(160, 120, 3, 3.0, 11);
  std::vector<BracketFrame> frames = shoot_bracket(radiance, actual, camera, 12);
  const cv::Mat truth = synthetic_merge_truth(radiance, camera);
  const cv::Mat weight = best_exposure_weight(radiance, actual, camera);
  const ResponseCurve curve = true_curve(camera, 3);
  const double with_actual = median_rel_error(merge_bracket(frames, curve, {}).radiance, truth, weight, kWellExposed);
  for (std::size_t k = 0; k < frames.size(); ++k) frames[k].exposure_us = requested[k];
  const double with_requested = median_rel_error(merge_bracket(frames, curve, {}).radiance, truth, weight, kWellExposed);
  EXPECT_LE(with_actual, kMergeMedianRelTol);
  EXPECT_GT(with_requested, 3 * kMergeMedianRelTol);
}

TEST(HdrMerge, NoisyDarkFramesStayAccurateWhereWellExposed) {
  // Ten times the read noise: the dark frames are mostly noise. Their low weights keep
  // them from pulling the radiance where a brighter frame is well exposed.
  SyntheticCamera quiet;
  SyntheticCamera noisy;
  noisy.read_noise_e = 10 * quiet.read_noise_e;
  const Scene a = make_scene(quiet, 13);
  const Scene b = make_scene(noisy, 13);
  const ResponseCurve curve = true_curve(quiet, 3);
  const HdrImage hdr_a = merge_bracket(a.frames, curve, HdrOptions{});
  const HdrImage hdr_b = merge_bracket(b.frames, curve, HdrOptions{});
  EXPECT_TRUE(finite_non_negative(hdr_b.radiance));
  const double error_a = median_rel_error(hdr_a.radiance, a.truth, a.weight, kWellExposed);
  const double error_b = median_rel_error(hdr_b.radiance, b.truth, b.weight, kWellExposed);
  EXPECT_LE(error_b, kNoisyDarkGrowth * error_a) << "quiet " << error_a << ", noisy " << error_b;
}

TEST(HdrMerge, TwelveBitValuesAboveTheirRangeCountAsSaturated) {
  HdrOptions options;
  options.bit_depth = 12;
  const ResponseCurve curve = ResponseCurve::linear(resolve_levels(options, 16), 1);
  cv::Mat a(4, 4, CV_16UC1, cv::Scalar(1000)), b(4, 4, CV_16UC1, cv::Scalar(1000));
  a.at<std::uint16_t>(0, 0) = 50000;  // MSB-aligned data, or garbage: not a 12-bit value
  b.at<std::uint16_t>(0, 0) = 60000;
  const HdrImage hdr = merge_bracket({{a, 1000, "a"}, {b, 2000, "b"}}, curve, options);
  EXPECT_EQ(hdr.mask.at<std::uint8_t>(0, 0), kHdrClipped);
  EXPECT_FLOAT_EQ(hdr.radiance.at<cv::Vec3f>(0, 0)[0], float(curve.exposure(0, 4095) / 1e-3));
  EXPECT_EQ(hdr.mask.at<std::uint8_t>(1, 1), 0);
}

TEST(HdrPreview, TonemapsToEightBitsAndKeepsBlackBlack) {
  const Scene s = make_scene(SyntheticCamera{}, 15);
  const HdrImage hdr = merge_bracket(s.frames, true_curve(s.camera, 3), HdrOptions{});
  const cv::Mat preview = tonemap_preview(hdr.radiance);
  ASSERT_EQ(preview.type(), CV_8UC3);
  ASSERT_EQ(preview.size(), hdr.radiance.size());
  double lo = 0, hi = 0;
  cv::minMaxLoc(preview.reshape(1), &lo, &hi);
  EXPECT_GT(hi - lo, 100) << "the preview uses the 8-bit range";
  const cv::Mat black = tonemap_preview(cv::Mat(4, 4, CV_32FC3, cv::Scalar::all(0)));
  EXPECT_EQ(cv::countNonZero(black.reshape(1)), 0);
  cv::Mat half_black(4, 4, CV_32FC3, cv::Scalar::all(0));
  half_black.row(0).setTo(cv::Scalar::all(5));
  const cv::Mat mixed = tonemap_preview(half_black);
  EXPECT_EQ(cv::countNonZero(mixed.rowRange(1, 4).reshape(1)), 0);
  EXPECT_GT(cv::countNonZero(mixed.row(0).reshape(1)), 0);
}

TEST(HdrMerge, BadBracketsAreClearErrors) {
  const cv::Mat image(8, 8, CV_8UC3, cv::Scalar::all(100));
  const ResponseCurve curve = ResponseCurve::linear(SensorLevels{8, 0, 255}, 3);
  auto message = [&](const std::vector<BracketFrame>& frames) -> std::string {
    try {
      (void)merge_bracket(frames, curve, HdrOptions{});
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::kInvalidInput);
      return e.what();
    }
    return "";
  };
  EXPECT_NE(message({}).find("no frames"), std::string::npos);
  EXPECT_NE(message({{image, 1000, "a.png"}, {cv::Mat(8, 9, CV_8UC3), 2000, "b.png"}}).find("b.png: size"),
            std::string::npos);
  EXPECT_NE(message({{image, 1000, "a.png"}, {image, 0, "zero.png"}}).find("zero.png: exposure_us"),
            std::string::npos);
  EXPECT_NE(message({{image, 1000, "a.png"}, {image, NAN, "nan.png"}}).find("nan.png"), std::string::npos);
  EXPECT_NE(message({{image, -5, "neg.png"}}).find("neg.png"), std::string::npos);
  EXPECT_NE(message({{image, 1000, "a.png"}, {cv::Mat(8, 8, CV_8UC1), 2000, "mono.png"}}).find("pixel type"),
            std::string::npos);
  EXPECT_NE(message({{cv::Mat(8, 8, CV_32FC3), 1000, "float.png"}}).find("unsupported"), std::string::npos);
  EXPECT_NE(message({{cv::Mat(8, 8, CV_8UC1, cv::Scalar(1)), 1000, "mono.png"}}).find("channels"), std::string::npos);
  try {
    (void)merge_bracket({{image, 1000, "a.png"}}, ResponseCurve::linear(SensorLevels{16, 0, 65535}, 3), HdrOptions{});
    FAIL() << "a 16-bit curve does not fit 8-bit frames";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("16-bit"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace omnilux
