// The composite metrics: the regions they measure (object mask, true shadow region) and
// PSNR and MAE values worked out by hand.
#include "render/composite_metrics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"

namespace omnilux {
namespace {

constexpr int kW = 40, kH = 30;

// An object over [5, 15) x [5, 15) and a shadow of ratio `ratio` over [20, 30) x [5, 15).
Layers layers(float ratio) {
  Layers l = Layers::empty({kW, kH});
  l.coverage(cv::Rect(5, 5, 10, 10)).setTo(1.0);
  l.object_radiance(cv::Rect(5, 5, 10, 10)).setTo(cv::Scalar(0.5, 0.5, 0.5));
  l.shadow_ratio(cv::Rect(20, 5, 10, 10)).setTo(cv::Scalar(ratio, ratio, ratio));
  l.update_bounds();
  return l;
}

cv::Mat grey(int code) { return cv::Mat(kH, kW, CV_8UC3, cv::Scalar::all(code)); }

TEST(CompositeMetrics, IdenticalCompositesAreInfinitelyClose) {
  const Layers truth = layers(0.5f);
  const cv::Mat c = grey(100);
  const CompositeMetrics m = compare_composites(truth, c, truth, c);
  EXPECT_EQ(m.object_pixels, 100u);
  EXPECT_EQ(m.shadow_pixels, 100u);
  EXPECT_EQ(m.ratio_pixels, 100u);
  EXPECT_TRUE(std::isinf(m.psnr_object_db));
  EXPECT_TRUE(std::isinf(m.psnr_shadow_db));
  EXPECT_EQ(m.shadow_ratio_mae, 0.0);
}

TEST(CompositeMetrics, PsnrAndMaeOfKnownDifferences) {
  const Layers truth = layers(0.5f), tested = layers(0.53f);
  cv::Mat a = grey(100), b = grey(100);
  b(cv::Rect(5, 5, 10, 10)).setTo(cv::Scalar::all(105));   // 5 codes off on the object
  b(cv::Rect(20, 5, 10, 10)).setTo(cv::Scalar::all(98));   // 2 codes off in the shadow
  b(cv::Rect(0, 20, 10, 10)).setTo(cv::Scalar::all(0));    // outside both regions: ignored
  const CompositeMetrics m = compare_composites(truth, a, tested, b);
  // 20 log10(255 / 5) and 20 log10(255 / 2), to printing precision.
  constexpr double kDb = 1e-9;
  EXPECT_NEAR(m.psnr_object_db, 20 * std::log10(255.0 / 5), kDb);
  EXPECT_NEAR(m.psnr_shadow_db, 20 * std::log10(255.0 / 2), kDb);
  // |0.53 - 0.5| in float.
  constexpr double kFloatRatio = 1e-6;
  EXPECT_NEAR(m.shadow_ratio_mae, 0.03, kFloatRatio);
}

TEST(CompositeMetrics, SpuriousShadowCountsInTheMaeNotTheRegion) {
  const Layers truth = layers(1.0f), tested = layers(0.9f);
  const cv::Mat c = grey(100);
  const CompositeMetrics m = compare_composites(truth, c, tested, c);
  EXPECT_EQ(m.shadow_pixels, 0u);
  EXPECT_TRUE(std::isnan(m.psnr_shadow_db));  // an empty region
  EXPECT_EQ(m.ratio_pixels, 100u);
  constexpr double kFloatRatio = 1e-6;
  EXPECT_NEAR(m.shadow_ratio_mae, 0.1, kFloatRatio);
}

TEST(CompositeMetrics, ShadowFainterThanEpsilonIsNoShadow) {
  const Layers truth = layers(static_cast<float>(1 - kShadowRegionEpsilon / 2));
  const cv::Mat c = grey(100);
  EXPECT_EQ(compare_composites(truth, c, truth, c).shadow_pixels, 0u);
}

TEST(CompositeMetrics, LinearCompositesUsePeakOne) {
  const Layers truth = layers(0.5f);
  const cv::Mat a(kH, kW, CV_32FC3, cv::Scalar::all(0.25)), b(kH, kW, CV_32FC3, cv::Scalar::all(0.26));
  constexpr double kDb = 1e-4;  // float inputs
  EXPECT_NEAR(compare_composites(truth, a, truth, b).psnr_object_db, 20 * std::log10(1 / 0.01), kDb);
}

TEST(CompositeMetrics, MismatchedInputsThrow) {
  const Layers truth = layers(0.5f);
  EXPECT_THROW(compare_composites(truth, grey(1), truth, cv::Mat(kH + 1, kW, CV_8UC3)), Error);
  EXPECT_THROW(compare_composites(truth, grey(1), truth, cv::Mat(kH, kW, CV_32FC3)), Error);
  EXPECT_THROW(compare_composites(truth, cv::Mat(kH, kW, CV_8UC1), truth, cv::Mat(kH, kW, CV_8UC1)), Error);
}

}  // namespace
}  // namespace omnilux
