#include "render/environment_map.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <optional>

#include <gtest/gtest.h>

#include "core/error.h"
#include "render/geodesic_dome.h"
#include "tests/test_data.h"

namespace omnilux {
namespace {

TEST(LatLong, PixelAndDirectionRoundTrip) {
  const cv::Size size(64, 32);
  for (double row = 0; row < 32; row += 3.7) {
    for (double col = -0.4; col < 63.5; col += 5.3) {
      const Eigen::Vector3d d = latlong_direction({col, row}, size);
      EXPECT_NEAR(d.norm(), 1.0, 1e-12);
      const Eigen::Vector2d p = latlong_pixel(d, size);
      EXPECT_NEAR(p.x(), col, 1e-9);
      EXPECT_NEAR(p.y(), row, 1e-9);
    }
  }
  // Row 0 looks up, the first column's left edge along +x, a quarter turn along +y.
  EXPECT_GT(latlong_direction({0, -0.5}, size).z(), 1 - 1e-12);
  EXPECT_TRUE(latlong_direction({-0.5, 15.5}, size).isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_TRUE(latlong_direction({15.5, 15.5}, size).isApprox(Eigen::Vector3d::UnitY()));
}

TEST(LatLong, PixelSolidAnglesSumToFourPi) {
  const cv::Size size(40, 20);
  double sum = 0;
  for (int r = 0; r < size.height; ++r) sum += latlong_pixel_solid_angle(r, size) * size.width;
  EXPECT_NEAR(sum, 4 * std::numbers::pi, 1e-12);
}

TEST(EnvironmentMap, RejectsWrongShapes) {
  EXPECT_THROW(EnvironmentMap(cv::Mat(10, 10, CV_32FC3)), Error);
  EXPECT_THROW(EnvironmentMap(cv::Mat(10, 20, CV_8UC3)), Error);
}

TEST(EnvironmentMap, ConstantMapProjectsToItsMean) {
  const EnvironmentMap env(cv::Mat(16, 32, CV_32FC3, cv::Scalar(0.5, 1.0, 2.0)));  // B, G, R
  const Sh9 sh = env.sh9();
  const double root = std::sqrt(4 * std::numbers::pi);
  // Y00's constant is rounded to 6 digits (relative 1e-6).
  EXPECT_NEAR(sh.coefficients[0].x(), 2.0 * root, 1e-5);
  EXPECT_NEAR(sh.coefficients[0].z(), 0.5 * root, 1e-5);
  EXPECT_NEAR(env.radiance(Eigen::Vector3d(0.3, -0.2, 0.1)).x(), 2.0f, 1e-6);
  // Bands 1 and 2 vanish: the pixel integrals are exact, only rounding remains.
  for (int k = 1; k < 9; ++k) EXPECT_NEAR(sh.coefficients[k].norm(), 0.0, 1e-9) << kSh9Names[k];
}

// Ramamoorthi & Hanrahan's coefficients are in the frame of their probes, y up; the
// lat-long maps here are read z up (our world frame). Their (x, y, z) is our
// (x, z, -y): a quarter turn about x. Found on the Uffizi probe, whose downsample here
// reproduces the published coefficients to 1% (below), and then used unchanged.
Eigen::Vector3d published_from_ours(const Eigen::Vector3d& d) { return {d.x(), d.z(), -d.y()}; }

// The map's coefficients in the published frame: the environment sampled over a dense
// dome (ν = 64, 40962 nodes, spacing 0.018 rad, finer than the 256-pixel map's 0.025).
Sh9 sh9_in_published_frame(const EnvironmentMap& env) {
  const GeodesicDome dome(64);
  Sh9 sh;
  for (std::size_t i = 0; i < dome.size(); ++i) {
    const Eigen::Vector3d& ours = dome.directions()[i];
    sh.accumulate(published_from_ours(ours), env.radiance(ours).cast<double>(), dome.solid_angles()[i]);
  }
  return sh;
}

Sh9 published(const std::array<Eigen::Vector3d, 9>& c) {
  Sh9 sh;
  sh.coefficients = c;
  return sh;
}

// The probes' exposure is arbitrary: compare after scaling by the ratio of green L00.
void scale_to(Sh9& ours, const Sh9& reference) {
  const double scale = reference.coefficients[0].y() / ours.coefficients[0].y();
  for (auto& c : ours.coefficients) c *= scale;
}

double luminance(const Eigen::Vector3d& rgb) { return 0.2126 * rgb.x() + 0.7152 * rgb.y() + 0.0722 * rgb.z(); }

// The dominant direction: band 1 of the luminance, (L11, L1-1, L10) = (x, y, z).
Eigen::Vector3d dominant_direction(const Sh9& s) {
  return Eigen::Vector3d(luminance(s.coefficients[3]), luminance(s.coefficients[1]), luminance(s.coefficients[2]))
      .normalized();
}

std::optional<std::filesystem::path> probe_file(const char* name) {
  const auto root = testing::test_data_dir();
  if (!root) return std::nullopt;
  return *root / "probes-latlong" / name;
}

TEST(EnvironmentMap, UffiziReproducesThePublishedCoefficients) {
  const auto file = probe_file("uffizi.hdr");
  if (!file) GTEST_SKIP() << testing::kNoTestData;
  const Sh9 reference = published({Eigen::Vector3d(0.3168843, 0.3073441, 0.3495361),
                                   Eigen::Vector3d(0.3711289, 0.3682168, 0.4292092),
                                   Eigen::Vector3d(-0.0034406, -0.0031891, -0.0039797),
                                   Eigen::Vector3d(-0.0084237, -0.0087049, -0.0116718),
                                   Eigen::Vector3d(-0.0190313, -0.0192164, -0.0250836),
                                   Eigen::Vector3d(-0.0110002, -0.0102972, -0.0119522),
                                   Eigen::Vector3d(-0.2787319, -0.2752035, -0.3184335),
                                   Eigen::Vector3d(0.0011448, 0.0009613, 0.0008975),
                                   Eigen::Vector3d(-0.2419374, -0.2410955, -0.2842899)});
  Sh9 ours = sh9_in_published_frame(EnvironmentMap::load(*file));
  scale_to(ours, reference);
  // The downsample loses little of bands 0-2 (their angular scale is ~1 rad against
  // 0.025 rad pixels): every coefficient within 2% of L00.
  constexpr double kTolerance = 0.02 * 0.3073441;
  for (int k = 0; k < 9; ++k) {
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(ours.coefficients[k][c], reference.coefficients[k][c], kTolerance) << kSh9Names[k] << " " << c;
  }
}

TEST(EnvironmentMap, GraceCathedralAgreesInShapeWithThePublishedCoefficients) {
  const auto file = probe_file("grace.hdr");
  if (!file) GTEST_SKIP() << testing::kNoTestData;
  // From sh9_irradiance_coefficients.txt, R, G, B.
  const Sh9 reference = published({Eigen::Vector3d(0.78908, 0.43710, 0.54161), Eigen::Vector3d(0.39499, 0.34989, 0.60488),
                                   Eigen::Vector3d(-0.33974, -0.18236, -0.26940), Eigen::Vector3d(-0.29213, -0.05562, 0.00944),
                                   Eigen::Vector3d(-0.11141, -0.05090, -0.12231), Eigen::Vector3d(-0.26240, -0.22401, -0.47479),
                                   Eigen::Vector3d(-0.15570, -0.09471, -0.14733), Eigen::Vector3d(0.56014, 0.21444, 0.13915),
                                   Eigen::Vector3d(0.21205, -0.05432, -0.30374)});
  Sh9 ours = sh9_in_published_frame(EnvironmentMap::load(*file));
  scale_to(ours, reference);
  // This Grace is a later, high-resolution capture (the README warns), not the 1998
  // probe R&H used: its white balance is warmer (B/G of L00 0.74 against 1.24) and its
  // brightest windows sit higher. What must agree is the shape: a red-dominated mean,
  // a dominant direction in the upper hemisphere near the published one (measured
  // 33° apart), and the same order of directional energy relative to the mean
  // (band 1 measured 1.36×, band 2 1.7× the published ratio).
  EXPECT_GT(ours.coefficients[0].x(), ours.coefficients[0].y());
  EXPECT_GT(ours.coefficients[0].x(), ours.coefficients[0].z());
  const Eigen::Vector3d a = dominant_direction(ours), b = dominant_direction(reference);
  EXPECT_GT(a.y(), 0.5);  // up, in the published frame
  constexpr double kMaxDirectionDeg = 40;
  EXPECT_GT(a.dot(b), std::cos(kMaxDirectionDeg * std::numbers::pi / 180));
  constexpr double kMaxBandRatio = 2.0;  // ours / published, either way
  const auto on = ours.band_norms(), pn = reference.band_norms();
  for (int l = 1; l < 3; ++l) {
    const double ratio = (luminance(on[l]) / luminance(on[0])) / (luminance(pn[l]) / luminance(pn[0]));
    EXPECT_LT(ratio, kMaxBandRatio) << "band " << l;
    EXPECT_GT(ratio, 1 / kMaxBandRatio) << "band " << l;
  }
}

}  // namespace
}  // namespace omnilux
