#include "pipeline/map/lens_falloff.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numbers>

#include "core/error.h"

namespace omnilux {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kFactorTol = 1e-12;  // closed forms evaluated in double
constexpr float kFloatTol = 1e-5f;    // float images, values of order 1

TEST(LensFalloff, Sato1999AgainstHandValues) {
  EXPECT_NEAR(sato1999_falloff(0), 1.0, kFactorTol);
  // θ = 1: (1+1)²·cos³(π/4)·cos 1 = 4·(1/(2√2))·cos 1 = √2·cos 1.
  EXPECT_NEAR(sato1999_falloff(1.0), std::sqrt(2.0) * std::cos(1.0), kFactorTol);
  // θ = 0.5: (1.25)²·(1/1.25)^{3/2}·cos 0.5 = sqrt(1.25)·cos 0.5 = 0.981167132
  EXPECT_NEAR(sato1999_falloff(0.5), 0.981167132, 1e-9);
  // Zero at 90°, negative beyond.
  EXPECT_NEAR(sato1999_falloff(kPi / 2), 0.0, kFactorTol);
  EXPECT_LT(sato1999_falloff(1.7), 0.0);
}

FisheyeCamera small_camera() {
  FisheyeIntrinsics in;
  in.width = 65;
  in.height = 65;
  in.cx = 32;
  in.cy = 32;
  in.f_px = 32 / (kPi / 2);  // 90° at 32 px: the corners are past 90°
  return FisheyeCamera(in);
}

TEST(LensFalloff, CompensationUndoesTheFalloffAndMasksTheRim) {
  const FisheyeCamera cam = small_camera();
  const LensFalloff falloff = LensFalloff::sato1999();
  const cv::Mat response = falloff.response_map(cam);
  // A uniform scene of radiance 2 seen through the lens.
  cv::Mat observed;
  cv::multiply(response, cv::Scalar(2.0), observed);
  const double theta_max = 80 * kPi / 180;
  const MaskedImage out = falloff.compensate(observed, cam, theta_max);
  int valid = 0;
  for (int y = 0; y < 65; ++y) {
    for (int x = 0; x < 65; ++x) {
      const double theta = *cam.theta_of_pixel(Eigen::Vector2d(x, y));
      const bool inside = theta <= theta_max;
      EXPECT_EQ(out.mask.at<uchar>(y, x) != 0, inside) << x << "," << y;
      const float v = out.image.at<float>(y, x);
      EXPECT_TRUE(std::isfinite(v));
      if (inside) {
        EXPECT_NEAR(v, 2.0f, kFloatTol) << x << "," << y;
        ++valid;
      } else {
        EXPECT_EQ(v, 0.0f);
      }
    }
  }
  EXPECT_GT(valid, 0);
}

// The guard: at θ_max beyond 90° the factor passes through zero and turns negative;
// those pixels are masked, not divided.
TEST(LensFalloff, GuardMasksVanishingFactorBeyondNinetyDegrees) {
  const FisheyeCamera cam = small_camera();
  const cv::Mat ones(65, 65, CV_32F, cv::Scalar(1));
  const MaskedImage out = LensFalloff::sato1999().compensate(ones, cam, kPi);
  double max_value = 0;
  cv::minMaxLoc(out.image, nullptr, &max_value);
  EXPECT_TRUE(std::isfinite(max_value));
  EXPECT_LE(max_value, 1.0 / kMinFalloffFactor);
  // The pixel at exactly 90° (factor 0) and one beyond are masked.
  EXPECT_EQ(out.mask.at<uchar>(32, 64), 0);
  EXPECT_EQ(out.mask.at<uchar>(0, 0), 0);
  EXPECT_EQ(out.mask.at<uchar>(32, 32), 255);
}

TEST(LensFalloff, NoneOnlyMasks) {
  const FisheyeCamera cam = small_camera();
  cv::Mat img(65, 65, CV_32FC3, cv::Scalar(0.5, 1.0, 2.0));
  const MaskedImage out = LensFalloff::none().compensate(img, cam, kPi / 4);
  EXPECT_EQ(out.image.at<cv::Vec3f>(32, 32), cv::Vec3f(0.5f, 1.0f, 2.0f));
  EXPECT_EQ(out.image.at<cv::Vec3f>(0, 0), cv::Vec3f(0, 0, 0));
}

TEST(LensFalloff, FlatFieldIsNormalisedAtTheCentre) {
  const FisheyeCamera cam = small_camera();
  // A measured flat field: 200 counts at the centre, falling to 100 at the edge.
  cv::Mat flat(65, 65, CV_16U);
  for (int y = 0; y < 65; ++y) {
    for (int x = 0; x < 65; ++x) {
      const double r = std::hypot(x - 32.0, y - 32.0) / 32.0;
      flat.at<uint16_t>(y, x) = static_cast<uint16_t>(std::lround(200 - 100 * std::min(r, 1.0) * std::min(r, 1.0)));
    }
  }
  const LensFalloff falloff = LensFalloff::flat_field(flat, cam.intrinsics());
  cv::Mat observed;
  flat.convertTo(observed, CV_32F, 3.0 / 200.0);  // radiance 3 through that response
  const MaskedImage out = falloff.compensate(observed, cam, kPi / 2);
  // The centre disc is not exactly flat (a 4 px disc of a parabola), so allow its spread.
  constexpr float kCentreDiscTol = 0.01f;
  EXPECT_NEAR(out.image.at<float>(32, 32), 3.0f, 3.0f * kCentreDiscTol);
  EXPECT_NEAR(out.image.at<float>(32, 50), 3.0f, 3.0f * kCentreDiscTol);
}

TEST(LensFalloff, FlatFieldRejectsBadImages) {
  const FisheyeCamera cam = small_camera();
  EXPECT_THROW(LensFalloff::flat_field(cv::Mat(10, 10, CV_32F, cv::Scalar(1)), cam.intrinsics()), Error);
  EXPECT_THROW(LensFalloff::flat_field(cv::Mat(65, 65, CV_32F, cv::Scalar(0)), cam.intrinsics()), Error);
  MapOptions options;
  options.falloff = FalloffModel::kFlatField;
  options.flat_field_file = "/nonexistent/flat.png";
  try {
    LensFalloff::from_options(options, cam.intrinsics());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidInput);
    EXPECT_NE(std::string(e.what()).find("/nonexistent/flat.png"), std::string::npos);
  }
}

bool bit_identical(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && a.isContinuous() && b.isContinuous() &&
         std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

// A distorted lens (θ by Newton per pixel) and a colour flat field: the table is built
// once and compensates several images exactly as the per-call path does.
TEST(FalloffTable, CompensatesBitForBitAsThePerCallPath) {
  FisheyeIntrinsics in = small_camera().intrinsics();
  in.distortion = {-0.02, 0.003};
  const FisheyeCamera cam(in);
  cv::Mat flat(65, 65, CV_32FC3);
  cv::randu(flat, cv::Scalar::all(0.5), cv::Scalar::all(1.5));
  flat.at<cv::Vec3f>(32, 32) = cv::Vec3f(1, 1, 1);
  for (const LensFalloff& falloff : {LensFalloff::sato1999(), LensFalloff::none(), LensFalloff::flat_field(flat, in)}) {
    const double theta_max = 80 * kPi / 180;
    const FalloffTable table(falloff, cam, theta_max);
    EXPECT_TRUE(bit_identical(table.response(), falloff.response_map(cam)));
    cv::RNG rng(7);  // seeded: the images differ per round, the results never
    for (int round = 0; round < 3; ++round) {
      cv::Mat image(65, 65, CV_32FC3);
      rng.fill(image, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(10));
      const MaskedImage cached = table.compensate(image);
      const MaskedImage fresh = falloff.compensate(image, cam, theta_max);
      EXPECT_TRUE(bit_identical(cached.image, fresh.image)) << round;
      EXPECT_TRUE(bit_identical(cached.mask, fresh.mask)) << round;
      EXPECT_TRUE(bit_identical(cached.mask, table.mask())) << round;
    }
  }
}

TEST(FalloffTable, RejectsImagesOfAnotherSizeOrType) {
  const FalloffTable table(LensFalloff::sato1999(), small_camera(), kPi / 2);
  EXPECT_THROW(table.compensate(cv::Mat(64, 65, CV_32FC3, cv::Scalar::all(1))), Error);
  EXPECT_THROW(table.compensate(cv::Mat(65, 65, CV_8UC3, cv::Scalar::all(1))), Error);
  FisheyeIntrinsics other = small_camera().intrinsics();
  other.width = other.height = 33;
  const LensFalloff flat = LensFalloff::flat_field(cv::Mat(65, 65, CV_32F, cv::Scalar(1)), small_camera().intrinsics());
  EXPECT_THROW(FalloffTable(flat, FisheyeCamera(other), kPi / 2), Error);
}

}  // namespace
}  // namespace omnilux
