#include "core/exr_io.h"

#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <random>

#include <gtest/gtest.h>
#include <ImathBox.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <opencv2/core.hpp>
#include <unistd.h>

namespace omnilux {
namespace {

namespace fs = std::filesystem;

// Half keeps 10 explicit mantissa bits: rounding to nearest is within 2^-11 relative for
// normal values.
constexpr float kHalfRelTol = 1.0F / 2048.0F;

class ExrIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("omnilux_exr_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Radiance-like values over six decades, seeded.
  static cv::Mat random_radiance(int rows, int cols, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> log10_value(-3.0F, 3.0F);
    cv::Mat m(rows, cols, CV_32FC3);
    for (auto& v : cv::Mat_<cv::Vec3f>(m)) {
      for (int c = 0; c < 3; ++c) v[c] = std::pow(10.0F, log10_value(rng));
    }
    return m;
  }

  static std::vector<char> bytes_of(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  static void write_bytes(const fs::path& p, const std::vector<char>& bytes, std::size_t n) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(n));
  }

  fs::path dir_;
};

TEST_F(ExrIo, FloatRoundTripIsExact) {
  ExrImage image;
  image.bgr = random_radiance(37, 53, 1);
  const fs::path file = dir_ / "float.exr";
  ASSERT_TRUE(write_exr(file, image, ExrPixelType::kFloat).ok());
  const Result<ExrImage> back = read_exr(file);
  ASSERT_TRUE(back.ok()) << back.error().message;
  ASSERT_EQ(back->bgr.type(), CV_32FC3);
  ASSERT_EQ(back->bgr.size(), image.bgr.size());
  EXPECT_EQ(cv::norm(back->bgr, image.bgr, cv::NORM_INF), 0.0);
  EXPECT_TRUE(back->planes.empty());
  EXPECT_FALSE(fs::exists(dir_ / ("float.exr.partial-" + std::to_string(::getpid()))));
}

TEST_F(ExrIo, HalfRoundTripWithinHalfPrecision) {
  ExrImage image;
  image.bgr = random_radiance(20, 30, 2);
  const fs::path file = dir_ / "half.exr";
  const Status written = write_exr(file, image, ExrPixelType::kHalf);
  ASSERT_TRUE(written.ok()) << written.error().message;
  const Result<ExrImage> back = read_exr(file);
  ASSERT_TRUE(back.ok()) << back.error().message;
  double worst = 0;
  for (int y = 0; y < image.bgr.rows; ++y) {
    for (int x = 0; x < image.bgr.cols; ++x) {
      for (int c = 0; c < 3; ++c) {
        const float a = image.bgr.at<cv::Vec3f>(y, x)[c];
        const float b = back->bgr.at<cv::Vec3f>(y, x)[c];
        worst = std::max(worst, std::abs(double(b) - a) / a);
      }
    }
  }
  EXPECT_LE(worst, kHalfRelTol);
  EXPECT_GT(worst, 0.0) << "half storage must actually round";
  // Half is smaller on disk than float for the same image.
  ASSERT_TRUE(write_exr(dir_ / "float.exr", image, ExrPixelType::kFloat).ok());
  EXPECT_LT(fs::file_size(file), fs::file_size(dir_ / "float.exr"));
}

TEST_F(ExrIo, HalfSaturatesInsteadOfOverflowingToInfinity) {
  ExrImage image;
  image.bgr = cv::Mat(2, 2, CV_32FC3, cv::Scalar(1e6, 7e4, 1.0));
  const fs::path file = dir_ / "big.exr";
  const Status written = write_exr(file, image, ExrPixelType::kHalf);
  ASSERT_TRUE(written.ok()) << written.error().message;
  const Result<ExrImage> back = read_exr(file);
  ASSERT_TRUE(back.ok());
  const cv::Vec3f v = back->bgr.at<cv::Vec3f>(1, 1);
  EXPECT_EQ(v[0], 65504.0F);
  EXPECT_EQ(v[1], 65504.0F);
  EXPECT_EQ(v[2], 1.0F);
}

TEST_F(ExrIo, MemoryIsBgrAndFileIsRgb) {
  ExrImage image;
  image.bgr = cv::Mat(3, 4, CV_32FC3, cv::Scalar(0.25, 0.5, 2.0));  // B, G, R
  const fs::path file = dir_ / "order.exr";
  ASSERT_TRUE(write_exr(file, image).ok());

  // Read the "R" channel with OpenEXR directly: it must hold memory channel 2.
  Imf::InputFile in(file.c_str());
  const Imath::Box2i w = in.header().dataWindow();
  std::vector<float> red(12);
  Imf::FrameBuffer frame;
  frame.insert("R", Imf::Slice::Make(Imf::FLOAT, red.data(), w, sizeof(float), 4 * sizeof(float)));
  in.setFrameBuffer(frame);
  in.readPixels(w.min.y, w.max.y);
  for (float r : red) EXPECT_EQ(r, 2.0F);
}

TEST_F(ExrIo, ExtraPlanesRoundTripByName) {
  ExrImage image;
  image.bgr = random_radiance(16, 24, 3);
  cv::Mat mask(16, 24, CV_32FC1, cv::Scalar(1.0));
  mask(cv::Rect(0, 0, 5, 16)).setTo(2.0);  // flag values
  cv::Mat weight(16, 24, CV_32FC1);
  cv::randu(weight, 0.0, 1.0);
  image.planes = {{"mask", mask}, {"weight", weight}};
  for (ExrPixelType type : {ExrPixelType::kFloat, ExrPixelType::kHalf}) {
    const fs::path file = dir_ / "planes.exr";
    ASSERT_TRUE(write_exr(file, image, type).ok());
    const Result<ExrImage> back = read_exr(file);
    ASSERT_TRUE(back.ok()) << back.error().message;
    ASSERT_EQ(back->planes.size(), 2U);
    const ExrPlane* m = back->plane("mask");
    const ExrPlane* wt = back->plane("weight");
    ASSERT_NE(m, nullptr);
    ASSERT_NE(wt, nullptr);
    EXPECT_EQ(back->plane("missing"), nullptr);
    // Small integer flags are exact in half too.
    EXPECT_EQ(cv::norm(m->values, mask, cv::NORM_INF), 0.0);
    EXPECT_LE(cv::norm(wt->values, weight, cv::NORM_INF), type == ExrPixelType::kHalf ? kHalfRelTol : 0.0);
  }
}

TEST_F(ExrIo, ReadsAnOffsetDataWindow) {
  // Files from other tools may have a data window that does not start at (0, 0).
  const fs::path file = dir_ / "offset.exr";
  const Imath::Box2i display(Imath::V2i(0, 0), Imath::V2i(9, 9));
  const Imath::Box2i data(Imath::V2i(3, 4), Imath::V2i(6, 5));  // 4 x 2
  Imf::Header header(display, data);
  std::vector<float> values(8);
  for (int i = 0; i < 8; ++i) values[i] = float(i);
  Imf::FrameBuffer frame;
  for (const char* c : {"R", "G", "B"}) {
    header.channels().insert(c, Imf::Channel(Imf::FLOAT));
    frame.insert(c, Imf::Slice::Make(Imf::FLOAT, values.data(), data, sizeof(float), 4 * sizeof(float)));
  }
  {
    Imf::OutputFile out(file.c_str(), header);
    out.setFrameBuffer(frame);
    out.writePixels(2);
  }
  const Result<ExrImage> back = read_exr(file);
  ASSERT_TRUE(back.ok()) << back.error().message;
  ASSERT_EQ(back->bgr.cols, 4);
  ASSERT_EQ(back->bgr.rows, 2);
  EXPECT_EQ(back->bgr.at<cv::Vec3f>(1, 3)[2], 7.0F);
}

TEST_F(ExrIo, MissingFileIsNotFound) {
  const Result<ExrImage> r = read_exr(dir_ / "absent.exr");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kNotFound);
  EXPECT_NE(r.error().message.find("absent.exr"), std::string::npos);
}

TEST_F(ExrIo, NonRgbFileIsInvalidInput) {
  const fs::path file = dir_ / "luminance.exr";
  Imf::Header header(2, 2);
  header.channels().insert("Y", Imf::Channel(Imf::FLOAT));
  std::vector<float> y(4, 1.0F);
  Imf::FrameBuffer frame;
  frame.insert("Y", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(y.data()), sizeof(float), 2 * sizeof(float)));
  {
    Imf::OutputFile out(file.c_str(), header);
    out.setFrameBuffer(frame);
    out.writePixels(2);
  }
  const Result<ExrImage> r = read_exr(file);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidInput);
  EXPECT_NE(r.error().message.find("luminance.exr"), std::string::npos);
  EXPECT_NE(r.error().message.find("'R'"), std::string::npos);
}

TEST_F(ExrIo, NotAnExrFileIsInvalidInput) {
  const fs::path file = dir_ / "text.exr";
  std::ofstream(file) << "this is not an image\n";
  const Result<ExrImage> r = read_exr(file);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidInput);
  EXPECT_NE(r.error().message.find("text.exr"), std::string::npos);
  EXPECT_FALSE(read_exr(dir_).ok()) << "a folder is not an image";
}

TEST_F(ExrIo, TruncatedFilesFailCleanly) {
  ExrImage image;
  image.bgr = random_radiance(64, 48, 4);
  image.planes = {{"mask", cv::Mat(64, 48, CV_32FC1, cv::Scalar(1.0))}};
  const fs::path good = dir_ / "good.exr";
  ASSERT_TRUE(write_exr(good, image).ok());
  const std::vector<char> bytes = bytes_of(good);
  ASSERT_GT(bytes.size(), 100U);
  const fs::path cut = dir_ / "cut.exr";
  // Every cut, from an empty file to one byte short: an error naming the file, never a crash.
  const std::size_t step = std::max<std::size_t>(1, bytes.size() / 97);
  for (std::size_t n = 0; n < bytes.size(); n += step) {
    write_bytes(cut, bytes, n);
    const Result<ExrImage> r = read_exr(cut);
    ASSERT_FALSE(r.ok()) << "a file cut at " << n << " of " << bytes.size() << " bytes was accepted";
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidInput);
    EXPECT_NE(r.error().message.find("cut.exr"), std::string::npos);
  }
}

TEST_F(ExrIo, CorruptBytesNeverCrash) {
  ExrImage image;
  image.bgr = random_radiance(32, 32, 5);
  const fs::path good = dir_ / "good.exr";
  ASSERT_TRUE(write_exr(good, image).ok());
  const std::vector<char> bytes = bytes_of(good);
  const fs::path bad = dir_ / "bad.exr";
  std::mt19937 rng(6);
  std::uniform_int_distribution<std::size_t> pos(0, bytes.size() - 1);
  std::uniform_int_distribution<int> value(0, 255);
  int failures = 0;
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<char> corrupt = bytes;
    for (int k = 0; k < 8; ++k) corrupt[pos(rng)] = static_cast<char>(value(rng));
    write_bytes(bad, corrupt, corrupt.size());
    const Result<ExrImage> r = read_exr(bad);  // must return, whatever it returns
    if (!r.ok()) {
      ++failures;
      EXPECT_NE(r.error().message.find("bad.exr"), std::string::npos);
    } else {
      EXPECT_EQ(r->bgr.type(), CV_32FC3);
    }
  }
  EXPECT_GT(failures, 0) << "some corruption must be detected";
}

TEST_F(ExrIo, WriteRejectsWrongInputs) {
  ExrImage wrong_type;
  wrong_type.bgr = cv::Mat(4, 4, CV_8UC3, cv::Scalar(0));
  EXPECT_EQ(write_exr(dir_ / "a.exr", wrong_type).error().code, ErrorCode::kInvalidArgument);

  ExrImage empty;
  EXPECT_EQ(write_exr(dir_ / "a.exr", empty).error().code, ErrorCode::kInvalidArgument);

  ExrImage bad_plane;
  bad_plane.bgr = cv::Mat(4, 4, CV_32FC3, cv::Scalar(0));
  bad_plane.planes = {{"mask", cv::Mat(3, 4, CV_32FC1, cv::Scalar(0))}};
  EXPECT_EQ(write_exr(dir_ / "a.exr", bad_plane).error().code, ErrorCode::kInvalidArgument);
  bad_plane.planes = {{"R", cv::Mat(4, 4, CV_32FC1, cv::Scalar(0))}};
  EXPECT_EQ(write_exr(dir_ / "a.exr", bad_plane).error().code, ErrorCode::kInvalidArgument);
  bad_plane.planes = {{"m", cv::Mat(4, 4, CV_32FC1)}, {"m", cv::Mat(4, 4, CV_32FC1)}};
  EXPECT_EQ(write_exr(dir_ / "a.exr", bad_plane).error().code, ErrorCode::kInvalidArgument);
  EXPECT_FALSE(fs::exists(dir_ / "a.exr"));
}

TEST_F(ExrIo, UnwritablePathIsIoError) {
  ExrImage image;
  image.bgr = cv::Mat(4, 4, CV_32FC3, cv::Scalar(1));
  const Status s = write_exr(dir_ / "no" / "such" / "dir.exr", image);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kIo);
  EXPECT_NE(s.error().message.find("dir.exr"), std::string::npos);
}

TEST_F(ExrIo, WritesRegionsOfInterest) {
  // A non-continuous view (a crop) is written as what it shows.
  cv::Mat big = random_radiance(20, 20, 7);
  ExrImage image;
  image.bgr = big(cv::Rect(3, 5, 7, 9));
  ASSERT_FALSE(image.bgr.isContinuous());
  const fs::path file = dir_ / "roi.exr";
  ASSERT_TRUE(write_exr(file, image).ok());
  const Result<ExrImage> back = read_exr(file);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(cv::norm(back->bgr, image.bgr, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace omnilux
