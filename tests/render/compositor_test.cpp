#include "render/compositor.h"

#include <cmath>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"

namespace omnilux {
namespace {

// One code of the 8-bit output: quantising the shadow ratio to 1/255 moves the linear
// value by at most 0.2%, under one code at every level.
constexpr int kCodeTolerance = 1;

cv::Mat random_frame(cv::Size size, unsigned seed) {
  cv::Mat frame(size, CV_8UC3);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> code(0, 255);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width * 3; ++x) frame.ptr<std::uint8_t>(y)[x] = static_cast<std::uint8_t>(code(rng));
  }
  return frame;
}

// The composite computed directly in float, per pixel, as the reference.
cv::Mat reference(const cv::Mat& frame, const Layers& layers, const ResponseLut& lut) {
  cv::Mat out(frame.size(), CV_8UC3);
  for (int y = 0; y < frame.rows; ++y) {
    for (int x = 0; x < frame.cols; ++x) {
      const float c = layers.coverage.at<float>(y, x);
      for (int k = 0; k < 3; ++k) {
        const float lin = lut.to_linear(frame.at<cv::Vec3b>(y, x)[k]);
        const float v = (1 - c) * layers.shadow_ratio.at<cv::Vec3f>(y, x)[k] * lin +
                        c * layers.photometric_scale[2 - k] * layers.object_radiance.at<cv::Vec3f>(y, x)[k];
        out.at<cv::Vec3b>(y, x)[k] = lut.encode(v);
      }
    }
  }
  return out;
}

Layers test_layers(cv::Size size) {
  Layers layers = Layers::empty(size);
  const cv::Point2f centre(size.width * 0.5f, size.height * 0.5f);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      const float r = std::hypot(x - centre.x, y - centre.y);
      layers.coverage.at<float>(y, x) = std::clamp(8.5f - r, 0.f, 1.f);  // a disc with an antialiased rim
      const float s = std::clamp(0.3f + r / 40.f, 0.f, 1.f);           // soft shadow around it
      layers.shadow_ratio.at<cv::Vec3f>(y, x) = cv::Vec3f(s, s * 0.98f, s * 0.95f);
      layers.object_radiance.at<cv::Vec3f>(y, x) = cv::Vec3f(0.2f, 0.5f + x * 0.001f, 0.9f);
    }
  }
  layers.photometric_scale = {0.8f, 0.9f, 1.1f};
  layers.update_bounds();
  return layers;
}

int max_difference(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  double max = 0;
  cv::minMaxLoc(d.reshape(1), nullptr, &max);
  return static_cast<int>(max);
}

TEST(ResponseLut, EncodeInvertsToLinear) {
  for (const ResponseLut& lut : {ResponseLut::srgb(), ResponseLut::gamma(2.2), ResponseLut::linear()}) {
    for (int c = 0; c < 256; ++c) EXPECT_EQ(lut.encode(lut.to_linear(static_cast<std::uint8_t>(c))), c) << lut.name();
    EXPECT_EQ(lut.encode(-1.f), 0);
    EXPECT_EQ(lut.encode(7.f), 255);
    EXPECT_EQ(lut.encode(std::nanf("")), 0);
  }
}

TEST(ResponseLut, FromTableRejectsBadTables) {
  EXPECT_THROW(ResponseLut::from_table(std::vector<double>(10, 0.0)), Error);
  std::vector<double> t(256);
  for (int c = 0; c < 256; ++c) t[c] = c / 255.0;
  t[100] = 0.1;  // below t[99]
  EXPECT_THROW(ResponseLut::from_table(t), Error);
}

TEST(Compositor, EmptyLayersLeaveTheFrame) {
  const cv::Size size(37, 23);
  const cv::Mat frame = random_frame(size, 1);
  const Compositor compositor(Layers::empty(size), ResponseLut::srgb());
  cv::Mat out;
  compositor.composite(frame, out);
  EXPECT_EQ(max_difference(frame, out), 0);
}

TEST(Compositor, MatchesTheDirectComputation) {
  const cv::Size size(64, 48);
  const cv::Mat frame = random_frame(size, 2);
  const Layers layers = test_layers(size);
  ASSERT_FALSE(layers.bounds.empty());
  for (const ResponseLut& lut : {ResponseLut::srgb(), ResponseLut::gamma(2.2)}) {
    const Compositor compositor(layers, lut);
    EXPECT_GT(compositor.covered_pixels(), 0u);
    // The disc's inside is copied as encoded codes; only its rim is blended per frame.
    EXPECT_GT(compositor.rim_pixels(), 0u);
    EXPECT_LT(compositor.rim_pixels(), compositor.covered_pixels());
    cv::Mat out;
    compositor.composite(frame, out);
    EXPECT_LE(max_difference(out, reference(frame, layers, lut)), kCodeTolerance) << lut.name();
    // Outside the bounds the frame is copied.
    cv::Mat outside = cv::Mat::ones(size, CV_8UC1);
    outside(layers.bounds).setTo(0);
    cv::Mat diff;
    cv::absdiff(out, frame, diff);
    cv::Mat channels[3];
    cv::split(diff, channels);
    for (const auto& ch : channels) EXPECT_EQ(cv::countNonZero(ch & outside), 0);
  }
}

TEST(Compositor, InPlaceEqualsOutOfPlace) {
  const cv::Size size(64, 48);
  const cv::Mat frame = random_frame(size, 3);
  const Compositor compositor(test_layers(size), ResponseLut::srgb());
  cv::Mat out;
  compositor.composite(frame, out);
  cv::Mat in_place = frame.clone();
  compositor.composite(in_place, in_place);
  EXPECT_EQ(max_difference(out, in_place), 0);
}

TEST(Compositor, FullCoverageShowsTheObject) {
  const cv::Size size(8, 8);
  Layers layers = Layers::empty(size);
  layers.coverage.setTo(1.f);
  layers.object_radiance.setTo(cv::Scalar(0.25, 0.5, 2.0));
  layers.photometric_scale = {0.5f, 1.f, 2.f};
  layers.update_bounds();
  const ResponseLut lut = ResponseLut::srgb();
  cv::Mat out;
  Compositor(layers, lut).composite(random_frame(size, 4), out);
  const cv::Vec3b p = out.at<cv::Vec3b>(3, 3);
  EXPECT_EQ(p[0], lut.encode(0.25f * 2.f));
  EXPECT_EQ(p[1], lut.encode(0.5f));
  EXPECT_EQ(p[2], 255);  // 2.0 · 0.5 = 1: saturated
}

TEST(Compositor, LinearCompositeAgreesWithTheEncodedOne) {
  const cv::Size size(64, 48);
  const cv::Mat frame = random_frame(size, 5);
  const Compositor compositor(test_layers(size), ResponseLut::srgb());
  cv::Mat out;
  compositor.composite(frame, out);
  const cv::Mat linear = compositor.composite_linear(frame);
  cv::Mat encoded(size, CV_8UC3);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x)
      for (int k = 0; k < 3; ++k) encoded.at<cv::Vec3b>(y, x)[k] = compositor.response().encode(linear.at<cv::Vec3f>(y, x)[k]);
  EXPECT_LE(max_difference(out, encoded), kCodeTolerance);
}

TEST(Compositor, RejectsWrongFrames) {
  const Compositor compositor(Layers::empty({16, 16}), ResponseLut::srgb());
  cv::Mat out;
  EXPECT_THROW(compositor.composite(cv::Mat(15, 16, CV_8UC3), out), Error);
  EXPECT_THROW(compositor.composite(cv::Mat(16, 16, CV_8UC1), out), Error);
}

TEST(Layers, SaveLoadRoundTrip) {
  const std::filesystem::path file = std::filesystem::temp_directory_path() / "omnilux_layers_test.exr";
  const Layers layers = test_layers({32, 24});
  ASSERT_TRUE(save_layers(file, layers).ok());
  Result<Layers> back = load_layers(file);
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(back->bounds, layers.bounds);
  EXPECT_EQ(back->photometric_scale, layers.photometric_scale);
  EXPECT_EQ(cv::norm(back->coverage, layers.coverage, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(back->shadow_ratio, layers.shadow_ratio, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(back->object_radiance, layers.object_radiance, cv::NORM_INF), 0);
  std::filesystem::remove(file);
  std::filesystem::path json = file;
  std::filesystem::remove(json.replace_extension(".json"));
}

}  // namespace
}  // namespace omnilux
