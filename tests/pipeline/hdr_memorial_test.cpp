// The real bracket: Debevec's Memorial Church sequence (16 frames, 8-bit, one stop
// apart). No truth exists; omnilux is compared with OpenCV's CalibrateDebevec +
// MergeDebevec on the same images, in the same run (the data's README: OpenCV's
// published curve does not reproduce from these PNGs).
#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/photo.hpp>

#include "hdr_test_support.h"
#include "pipeline/hdr/hdr_merge.h"
#include "pipeline/hdr/response_recovery.h"
#include "tests/test_data.h"

namespace omnilux {
namespace {

// Agreement bars. The two methods differ in weights (OpenCV's triangle gives 0 and 255
// weight 1; omnilux's hat gives them 0) and samples, so per-pixel ratios scatter: the
// middle 80 % of ours/OpenCV, over the median, must lie within this factor either way.
constexpr double kSpreadFactor = 1.35;
// The scans' pedestal: the 1/1024 s frame, dark but for the windows, has 97 % of its
// values in 12..20 and none in 1..11. Values up to it carry no signal.
constexpr double kMemorialBlackLevel = 20;

struct Spread {
  double median = 0, p10 = 0, p90 = 0;  // percentiles of a / b, the last two over the median
};

// Ratios a / b over the samples both give as positive and finite, and `valid` allows.
Spread ratio_spread(const cv::Mat& a, const cv::Mat& b, const cv::Mat& valid) {
  std::vector<double> ratios;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      if (!valid.empty() && valid.at<std::uint8_t>(y, x) != 0) continue;
      const cv::Vec3f u = a.at<cv::Vec3f>(y, x);
      const cv::Vec3f v = b.at<cv::Vec3f>(y, x);
      for (int c = 0; c < 3; ++c) {
        if (std::isfinite(u[c]) && std::isfinite(v[c]) && u[c] > 0 && v[c] > 0) ratios.push_back(double(u[c]) / v[c]);
      }
    }
  }
  Spread s;
  if (ratios.empty()) return s;
  std::sort(ratios.begin(), ratios.end());
  s.median = ratios[ratios.size() / 2];
  s.p10 = ratios[ratios.size() / 10] / s.median;
  s.p90 = ratios[ratios.size() * 9 / 10] / s.median;
  return s;
}

struct OpenCvInputs {
  std::vector<cv::Mat> images;
  std::vector<float> times;  // seconds
};

OpenCvInputs opencv_inputs(const std::vector<BracketFrame>& frames) {
  OpenCvInputs in;
  for (const BracketFrame& f : frames) {
    in.images.push_back(f.image);
    in.times.push_back(float(f.exposure_us * 1e-6));
  }
  return in;
}

std::vector<BracketFrame> memorial() {
  const auto root = testing::test_data_dir();
  if (!root) return {};
  Result<std::vector<BracketFrame>> frames = read_bracket_folder(*root / "hdr-memorial");
  EXPECT_TRUE(frames.ok()) << frames.error().message;
  return frames.ok() ? *frames : std::vector<BracketFrame>{};
}

TEST(HdrMemorial, RecoverAndMergeAgreesWithOpenCv) {
  if (!testing::test_data_dir()) GTEST_SKIP() << testing::kNoTestData;
  const std::vector<BracketFrame> frames = memorial();
  ASSERT_EQ(frames.size(), 16U);
  EXPECT_EQ(frames.front().name, "memorial0061.png");
  EXPECT_DOUBLE_EQ(frames.front().exposure_us, 32e6);
  EXPECT_DOUBLE_EQ(frames.back().exposure_us, 1e6 / 1024);

  RecoveryReport report;
  const ResponseCurve curve = recover_response(frames, HdrOptions{}, &report);
  const HdrImage ours = merge_bracket(frames, curve, HdrOptions{});
  EXPECT_TRUE(testing::finite_non_negative(ours.radiance));

  const OpenCvInputs in = opencv_inputs(frames);
  cv::Mat response, theirs;
  cv::createCalibrateDebevec()->process(in.images, response, in.times);
  cv::createMergeDebevec()->process(in.images, theirs, in.times, response);

  const Spread s = ratio_spread(ours.radiance, theirs, ours.mask);
  RecordProperty("median_ratio", std::to_string(s.median));
  RecordProperty("p10_over_median", std::to_string(s.p10));
  RecordProperty("p90_over_median", std::to_string(s.p90));
  std::printf("memorial: ours/OpenCV median %.4g, p10 %.4f, p90 %.4f of it; %zu clipped, %zu dark pixels\n", s.median,
              s.p10, s.p90, ours.clipped_pixels, ours.dark_pixels);
  const double p10 = s.p10, p90 = s.p90;
  EXPECT_GT(p10, 1 / kSpreadFactor);
  EXPECT_LT(p90, kSpreadFactor);
}

TEST(HdrMemorial, OddAndEvenFramesAgreeBetterThanOpenCvs) {
  // No truth, but a right curve makes the HDR of the odd frames equal that of the even
  // ones (each 2 stops apart, one stop between the two sets): their per-pixel ratio
  // spreads by noise only. Both methods recover from all 16 frames.
  if (!testing::test_data_dir()) GTEST_SKIP() << testing::kNoTestData;
  const std::vector<BracketFrame> frames = memorial();
  ASSERT_EQ(frames.size(), 16U);
  std::vector<BracketFrame> odd, even;
  for (std::size_t i = 0; i < frames.size(); ++i) (i % 2 ? odd : even).push_back(frames[i]);

  HdrOptions options;
  options.black_level = kMemorialBlackLevel;
  const ResponseCurve curve = recover_response(frames, options);
  const Spread ours = ratio_spread(merge_bracket(odd, curve, options).radiance,
                                   merge_bracket(even, curve, options).radiance, cv::Mat());

  const OpenCvInputs all = opencv_inputs(frames), in_odd = opencv_inputs(odd), in_even = opencv_inputs(even);
  cv::Mat response, a, b;
  cv::createCalibrateDebevec()->process(all.images, response, all.times);
  cv::createMergeDebevec()->process(in_odd.images, a, in_odd.times, response);
  cv::createMergeDebevec()->process(in_even.images, b, in_even.times, response);
  const Spread theirs = ratio_spread(a, b, cv::Mat());
  std::printf("memorial odd/even: omnilux p10 %.4f p90 %.4f (median %.4f); OpenCV p10 %.4f p90 %.4f (median %.4f)\n",
              ours.p10, ours.p90, ours.median, theirs.p10, theirs.p90, theirs.median);
  EXPECT_LT(ours.p90 / ours.p10, theirs.p90 / theirs.p10);
  EXPECT_LT(std::abs(std::log(ours.median)), std::abs(std::log(theirs.median)));
}

}  // namespace
}  // namespace omnilux
