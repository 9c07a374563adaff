#include "app/frame_convert.h"

#include <gtest/gtest.h>

namespace omnilux {
namespace {

// A flat colour (B, G, R) = (30, 120, 200) as each native layout stores it.
const cv::Vec3b kBgr(30, 120, 200);

cv::Mat bayer(int r_x, int r_y, int depth_scale, int type) {
  // The R site is at (r_x, r_y) of each 2x2 cell, B diagonally opposite, G elsewhere.
  cv::Mat m(8, 8, type);
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 8; ++x) {
      const bool r = (x % 2 == r_x) && (y % 2 == r_y);
      const bool b = (x % 2 != r_x) && (y % 2 != r_y);
      const int v = r ? kBgr[2] : b ? kBgr[0] : kBgr[1];
      if (type == CV_16UC1) {
        m.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(v * depth_scale);
      } else {
        m.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(v);
      }
    }
  }
  return m;
}

void expect_centre_is(const cv::Mat& bgr, const cv::Vec3b& expected) {
  ASSERT_EQ(bgr.type(), CV_8UC3);
  // Demosaicing a flat colour is exact away from the border.
  const cv::Vec3b c = bgr.at<cv::Vec3b>(4, 4);
  EXPECT_EQ(c, expected);
}

TEST(FrameConvert, EveryBayerPatternRecoversTheColour) {
  struct Case {
    PixelFormat f8, f16;
    int r_x, r_y;
  };
  const Case cases[] = {{PixelFormat::kBayerRg8, PixelFormat::kBayerRg16, 0, 0},
                        {PixelFormat::kBayerGr8, PixelFormat::kBayerGr16, 1, 0},
                        {PixelFormat::kBayerGb8, PixelFormat::kBayerGb16, 0, 1},
                        {PixelFormat::kBayerBg8, PixelFormat::kBayerBg16, 1, 1}};
  for (const Case& c : cases) {
    SCOPED_TRACE(pixel_format_name(c.f8));
    auto eight = to_bgr8(bayer(c.r_x, c.r_y, 1, CV_8UC1), c.f8);
    ASSERT_TRUE(eight.ok());
    expect_centre_is(*eight, kBgr);
    auto sixteen = to_bgr8(bayer(c.r_x, c.r_y, 256, CV_16UC1), c.f16);
    ASSERT_TRUE(sixteen.ok());
    expect_centre_is(*sixteen, kBgr);
  }
}

TEST(FrameConvert, RgbMonoAndYuyv) {
  auto rgb = to_bgr8(cv::Mat(8, 8, CV_8UC3, cv::Scalar(kBgr[2], kBgr[1], kBgr[0])), PixelFormat::kRgb8);
  ASSERT_TRUE(rgb.ok());
  expect_centre_is(*rgb, kBgr);

  auto mono16 = to_bgr8(cv::Mat(8, 8, CV_16UC1, cv::Scalar(100 * 256)), PixelFormat::kMono16);
  ASSERT_TRUE(mono16.ok());
  expect_centre_is(*mono16, cv::Vec3b(100, 100, 100));

  // Grey in YUYV: U = V = 128, so B = G = R = 1.164 (Y - 16) in BT.601's video range.
  cv::Mat yuyv(8, 8, CV_8UC2, cv::Scalar(90, 128));
  auto grey = to_bgr8(yuyv, PixelFormat::kYuyv);
  ASSERT_TRUE(grey.ok());
  const cv::Vec3b g = grey->at<cv::Vec3b>(4, 4);
  const double expected = 255.0 / 219.0 * (90 - 16);
  constexpr double kFixedPointTol = 1.0;  // OpenCV's fixed-point conversion rounds
  EXPECT_NEAR(g[0], expected, kFixedPointTol);
  EXPECT_NEAR(g[1], expected, kFixedPointTol);
  EXPECT_NEAR(g[2], expected, kFixedPointTol);
}

TEST(FrameConvert, AMismatchedImageIsAnInvalidFrame) {
  auto r = to_bgr8(cv::Mat(4, 4, CV_8UC1), PixelFormat::kRgb8);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidFrame);
  EXPECT_FALSE(to_bgr8(cv::Mat(), PixelFormat::kMono8).ok());
}

}  // namespace
}  // namespace omnilux
