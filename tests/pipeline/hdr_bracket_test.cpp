#include "pipeline/hdr/hdr_bracket.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

#include "core/error.h"
#include "pipeline/hdr/hdr_cfa.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

class BracketFolder : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("omnilux_bracket_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  void image(const std::string& name, const cv::Mat& m) { ASSERT_TRUE(cv::imwrite((dir_ / name).string(), m)); }
  void text(const std::string& name, const std::string& content) { std::ofstream(dir_ / name) << content; }
  fs::path dir_;
};

TEST_F(BracketFolder, ReadsExposuresTxt) {
  image("a.png", cv::Mat(4, 6, CV_8UC3, cv::Scalar::all(10)));
  image("b.png", cv::Mat(4, 6, CV_16UC1, cv::Scalar(1000)));
  image("c.png", cv::Mat(4, 6, CV_8UC4, cv::Scalar::all(20)));
  text("exposures.txt", "# name seconds\na.png 0.004\n\nb.png 1/250   # a comment\nc.png 2.5e-3\n");
  const auto frames = read_bracket_folder(dir_);
  ASSERT_TRUE(frames.ok()) << frames.error().message;
  ASSERT_EQ(frames->size(), 3U);
  EXPECT_EQ((*frames)[0].name, "a.png");
  EXPECT_DOUBLE_EQ((*frames)[0].exposure_us, 4000);
  EXPECT_DOUBLE_EQ((*frames)[1].exposure_us, 4000);
  EXPECT_EQ((*frames)[1].image.type(), CV_16UC1) << "16-bit data keeps its depth";
  EXPECT_EQ((*frames)[2].image.type(), CV_8UC3) << "alpha is dropped";
  EXPECT_DOUBLE_EQ((*frames)[2].exposure_us, 2500);
}

TEST_F(BracketFolder, ReadsShutterTimesInNameOrder) {
  image("img2.png", cv::Mat(4, 6, CV_8UC3, cv::Scalar::all(10)));
  image("img1.png", cv::Mat(4, 6, CV_8UC3, cv::Scalar::all(20)));
  text("shutter_times.txt", "1/8\n1/2\n");
  const auto frames = read_bracket_folder(dir_);
  ASSERT_TRUE(frames.ok()) << frames.error().message;
  ASSERT_EQ(frames->size(), 2U);
  EXPECT_EQ((*frames)[0].name, "img1.png");
  EXPECT_DOUBLE_EQ((*frames)[0].exposure_us, 125000);
  EXPECT_DOUBLE_EQ((*frames)[1].exposure_us, 500000);
}

TEST_F(BracketFolder, ErrorsNameTheFileAndLine) {
  auto error = [&] {
    const auto r = read_bracket_folder(dir_);
    EXPECT_FALSE(r.ok());
    return r.ok() ? std::string() : r.error().message;
  };
  EXPECT_NE(error().find("no exposures.txt"), std::string::npos);
  image("a.png", cv::Mat(4, 6, CV_8UC3, cv::Scalar::all(10)));
  text("exposures.txt", "a.png 0.01\na.png 0\n");
  EXPECT_NE(error().find("exposures.txt:2: exposure '0'"), std::string::npos) << error();
  text("exposures.txt", "a.png\n");
  EXPECT_NE(error().find("exposures.txt:1: expected 'FILENAME SECONDS'"), std::string::npos);
  text("exposures.txt", "a.png -1\n");
  EXPECT_NE(error().find("exposures.txt:1"), std::string::npos);
  text("exposures.txt", "missing.png 0.01\n");
  EXPECT_NE(error().find("missing.png: no such image"), std::string::npos);
  text("exposures.txt", "notes.png 0.01\n");
  text("notes.png", "not an image");
  EXPECT_NE(error().find("notes.png: not a readable image"), std::string::npos);
  text("exposures.txt", "# nothing\n");
  EXPECT_NE(error().find("lists no image"), std::string::npos);
  EXPECT_EQ(read_bracket_folder(dir_ / "absent").error().code, ErrorCode::kNotFound);
}

TEST_F(BracketFolder, ShutterTimesMustMatchTheImages) {
  image("a.png", cv::Mat(4, 6, CV_8UC3, cv::Scalar::all(10)));
  text("shutter_times.txt", "1/8\n1/2\n");
  const auto r = read_bracket_folder(dir_);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("2 times for 1 images"), std::string::npos);
}

TEST(ParseSeconds, AcceptsDecimalsAndFractions) {
  EXPECT_DOUBLE_EQ(*parse_seconds("0.25"), 0.25);
  EXPECT_DOUBLE_EQ(*parse_seconds("1/1024"), 1.0 / 1024);
  EXPECT_DOUBLE_EQ(*parse_seconds("32"), 32.0);
  EXPECT_FALSE(parse_seconds("0"));
  EXPECT_FALSE(parse_seconds("1/0"));
  EXPECT_FALSE(parse_seconds("-1"));
  EXPECT_FALSE(parse_seconds("abc"));
  EXPECT_FALSE(parse_seconds("inf"));
  EXPECT_FALSE(parse_seconds(""));
}

TEST(Cfa, ColoursOfEachPattern) {
  EXPECT_EQ(cfa_colour(CfaPattern::kRg, 0, 0), 2);
  EXPECT_EQ(cfa_colour(CfaPattern::kRg, 1, 1), 0);
  EXPECT_EQ(cfa_colour(CfaPattern::kBg, 0, 0), 0);
  EXPECT_EQ(cfa_colour(CfaPattern::kGb, 0, 1), 0);
  EXPECT_EQ(cfa_colour(CfaPattern::kGr, 1, 0), 0);
  EXPECT_EQ(cfa_colour(CfaPattern::kGr, 0, 1), 2);
  EXPECT_EQ(cfa_colour(CfaPattern::kGr, 0, 0), 1);
  EXPECT_EQ(cfa_colour(CfaPattern::kRg, 3, 2), 1) << "the pattern repeats every two pixels";
}

TEST(Cfa, HalfSizeGathersEachColour) {
  cv::Mat mosaic(4, 4, CV_16UC1);
  for (int y = 0; y < 4; ++y) {
    for (int x = 0; x < 4; ++x) mosaic.at<std::uint16_t>(y, x) = std::uint16_t(100 * cfa_colour(CfaPattern::kGb, y, x) + 1);
  }
  const cv::Mat half = cfa_half_size_bgr(mosaic, CfaPattern::kGb);
  ASSERT_EQ(half.type(), CV_16UC3);
  ASSERT_EQ(half.size(), cv::Size(2, 2));
  EXPECT_EQ(half.at<cv::Vec3w>(1, 1), cv::Vec3w(1, 101, 201));
}

TEST(Cfa, DemosaicReproducesFlatAndLinearFields) {
  // Bilinear interpolation is exact on constant colour and, inside, on linear ramps.
  cv::Mat mosaic(8, 10, CV_32FC1);
  const cv::Vec3f colour(0.5F, 2.0F, 7.0F);
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 10; ++x) mosaic.at<float>(y, x) = colour[cfa_colour(CfaPattern::kRg, y, x)] * (1 + 0.1F * x);
  }
  const cv::Mat out = demosaic_bilinear(mosaic, CfaPattern::kRg);
  ASSERT_EQ(out.type(), CV_32FC3);
  for (int y = 1; y < 7; ++y) {
    for (int x = 1; x < 9; ++x) {
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(out.at<cv::Vec3f>(y, x)[c], colour[c] * (1 + 0.1F * x), 1e-5);
    }
  }
}

}  // namespace
}  // namespace omnilux
