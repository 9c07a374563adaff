#include "runtime/light_meter.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

namespace omnilux {
namespace {

// A uniform grey frame whose sRGB value encodes linear radiance L at exposure t.
cv::Mat grey_frame(double linear) {
  const double v = linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1 / 2.4) - 0.055;
  const auto byte = static_cast<unsigned char>(std::lround(v * 255.0));
  return cv::Mat(48, 64, CV_8UC3, cv::Scalar(byte, byte, byte));
}

// 8-bit quantisation of the sRGB value moves the decoded value by up to about 1 %
// (half a code at mid-grey), 0.01 in log units.
constexpr double kQuantisationLogTol = 0.012;

TEST(LightMeter, MeanLogRadianceUndoesTheExposure) {
  // The same radiance at two exposures reads the same; pixel value / exposure is what counts.
  const double radiance = 20.0;  // linear units per second
  const auto a = mean_log_radiance(grey_frame(radiance * 0.010), 10'000, 1.0);
  const auto b = mean_log_radiance(grey_frame(radiance * 0.020), 20'000, 1.0);
  ASSERT_TRUE(a && b);
  EXPECT_NEAR(*a, std::log(radiance), kQuantisationLogTol);
  EXPECT_NEAR(*b, std::log(radiance), kQuantisationLogTol);
  // Twice the gain halves the radiance the same pixels stand for.
  const auto c = mean_log_radiance(grey_frame(radiance * 0.010), 10'000, 2.0);
  ASSERT_TRUE(c);
  EXPECT_NEAR(*c, std::log(radiance / 2), kQuantisationLogTol);
}

TEST(LightMeter, ClippedAndDarkPixelsAreLeftOut) {
  cv::Mat frame = grey_frame(0.2);
  const auto clean = mean_log_radiance(frame, 1000, 1.0);
  // Saturate half the frame and black out a quarter: the reading stays the grey's.
  frame(cv::Rect(0, 0, 32, 48)).setTo(cv::Scalar(255, 255, 255));
  frame(cv::Rect(32, 0, 16, 48)).setTo(cv::Scalar(0, 0, 0));
  const auto masked = mean_log_radiance(frame, 1000, 1.0);
  ASSERT_TRUE(clean && masked);
  // The area-averaging seam mixes at most one column of low-resolution pixels per edge.
  EXPECT_NEAR(*masked, *clean, kQuantisationLogTol);
}

TEST(LightMeter, NoReadingWithoutValidPixelsOrExposure) {
  EXPECT_FALSE(mean_log_radiance(cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(255)), 1000, 1.0));
  EXPECT_FALSE(mean_log_radiance(cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(0)), 1000, 1.0));
  EXPECT_FALSE(mean_log_radiance(grey_frame(0.2), 0, 1.0));   // guard: exposure 0
  EXPECT_FALSE(mean_log_radiance(grey_frame(0.2), 1000, 0));  // guard: gain 0
  EXPECT_FALSE(mean_log_radiance(cv::Mat(), 1000, 1.0));
}

TEST(LightChangeDetector, ReportsAPersistentChangeOnly) {
  LightChangeDetector d(0.2, 2);
  EXPECT_FALSE(d.update(1.0));  // baseline
  EXPECT_FALSE(d.update(1.15));  // within the threshold
  EXPECT_FALSE(d.update(1.5));   // first reading past it: not yet
  EXPECT_FALSE(d.update(1.05));  // back: the streak resets
  EXPECT_FALSE(d.update(0.7));
  EXPECT_TRUE(d.update(0.7));    // two in a row
  d.rebase(0.7);
  EXPECT_FALSE(d.update(0.72));
  EXPECT_EQ(d.baseline(), 0.7);
  d.reset();
  EXPECT_FALSE(d.update(5.0));  // a new baseline, no change
  EXPECT_EQ(d.baseline(), 5.0);
}

TEST(LightChangeDetector, NoisyReadingsOfSteadyLightNeverTrigger) {
  std::mt19937 rng(42);
  std::normal_distribution<double> noise(0.0, 0.03);  // 3 % metering noise
  LightChangeDetector d(0.2, 2);
  for (int i = 0; i < 1000; ++i) EXPECT_FALSE(d.update(2.0 + noise(rng)));
}

}  // namespace
}  // namespace omnilux
