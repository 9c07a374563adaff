// Features of HDR fisheye images: the corners of strip lamps (pipeline/map/strip_lamp.h)
// against the true corners of rendered strips, at orientations, widths, skews and phases
// on the pixel grid; no plain corner along a strip; panel lamps keep their outline's
// corners.
#include "pipeline/map/features.h"

#include <array>
#include <cmath>
#include <numbers>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "pipeline/map/strip_lamp.h"

namespace omnilux {
namespace {

constexpr float kWall = 1.0f;
constexpr float kLamp = 1000.0f;
// Sub-samples per pixel side of the test renderer: coverage in steps of 1/256; the
// simulated rig's fisheye renders 2 × 2.
constexpr int kSupersample = 16;
constexpr int kSimSupersample = 2;
// The fit is exact on exact coverage; the renderer's 1/256 steps of it leave ~0.03 px
// (the half-height crossings the fit replaced were off by 0.1–0.4 px).
constexpr double kCornerPx = 0.06;
// Relative noise of a well-exposed merged bracket.
constexpr double kMergeNoise = 0.01;

// A strip of half-length `half_length` along angle `angle` and half-width `half_width`,
// centred at `centre`, whose ends are skewed by `skew` (the end edge runs along
// v + skew·u): its four corners, and an image of it over a uniform wall.
struct Strip {
  std::array<Eigen::Vector2d, 4> corners;
  cv::Mat image;  // CV_32FC3
};

Strip render_strip(const Eigen::Vector2d& centre, double half_length, double half_width, double angle, double skew,
                   int size, int supersample = kSupersample) {
  const Eigen::Vector2d u(std::cos(angle), std::sin(angle)), v(-u.y(), u.x());
  const Eigen::Vector2d e = v + skew * u;
  Eigen::Matrix2d frame;
  frame << u, e;
  const Eigen::Matrix2d to_frame = frame.inverse();
  Strip s;
  s.corners = {centre + half_length * u - half_width * e, centre + half_length * u + half_width * e,
               centre - half_length * u - half_width * e, centre - half_length * u + half_width * e};
  s.image = cv::Mat(size, size, CV_32FC3, cv::Scalar::all(kWall));
  const double reach = half_length + 2 * half_width + 2;
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      if ((Eigen::Vector2d(x, y) - centre).norm() > reach) continue;
      int inside = 0;
      for (int i = 0; i < supersample; ++i) {
        for (int j = 0; j < supersample; ++j) {
          const Eigen::Vector2d p(x - 0.5 + (j + 0.5) / supersample, y - 0.5 + (i + 0.5) / supersample);
          const Eigen::Vector2d st = to_frame * (p - centre);
          inside += std::abs(st.x()) <= half_length && std::abs(st.y()) <= half_width;
        }
      }
      const float value = kWall + (kLamp - kWall) * static_cast<float>(inside) / static_cast<float>(supersample * supersample);
      s.image.at<cv::Vec3f>(y, x) = cv::Vec3f(value, value, value);
    }
  }
  return s;
}

std::vector<Feature> of_kind(const std::vector<Feature>& features, FeatureKind kind) {
  std::vector<Feature> out;
  for (const auto& f : features) {
    if (f.kind == kind) out.push_back(f);
  }
  return out;
}

double nearest(const std::vector<Feature>& features, const Eigen::Vector2d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& f : features) best = std::min(best, (f.pixel - p).norm());
  return best;
}

TEST(StripLamp, CornersAreSubpixelAtAnyOrientationWidthAndPhase) {
  // The lab's tubes are 2–4 px wide in a 1024² fisheye; ends sheared by the lens.
  const MapOptions options;
  for (double angle : {0.0, 0.1, 0.785, 1.2, 2.9}) {
    for (double width : {2.2, 3.7, 6.0}) {
      for (double skew : {0.0, 0.15}) {
        const Eigen::Vector2d centre(100.3 + 0.37 * angle, 99.8 - 0.21 * width);
        const Strip strip = render_strip(centre, 60, width / 2, angle, skew, 200);
        const std::vector<Feature> corners = of_kind(detect_features(strip.image, cv::Mat(), options), FeatureKind::kBlobCorner);
        ASSERT_EQ(corners.size(), 4u) << angle << " " << width << " " << skew;
        for (const auto& c : strip.corners) {
          EXPECT_LT(nearest(corners, c), kCornerPx) << angle << " " << width << " " << skew;
        }
      }
    }
  }
}

TEST(StripLamp, AStripUnderTwoPixelsWideStillHasItsCorners) {
  // The lab's tubes in the simulated rig's 512² fisheye: 1.2–2 px wide, rendered 2 × 2
  // per pixel (coverage in quarters), with a merge's noise. The free fit trades a
  // 1.15 px strip's end skew against its position (0.69 px off); the square end holds.
  const MapOptions options;
  for (double angle : {0.05, 0.4, 1.0, 2.2}) {
    for (double width : {1.15, 1.25, 1.8}) {
      Strip strip = render_strip({100.37, 99.61}, 40, width / 2, angle, 0.0, 200, kSimSupersample);
      cv::Mat noise(strip.image.size(), CV_32FC3);
      cv::RNG rng(11);
      rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(1.0), cv::Scalar::all(kMergeNoise));
      strip.image = strip.image.mul(noise);
      const std::vector<Feature> corners = of_kind(detect_features(strip.image, cv::Mat(), options), FeatureKind::kBlobCorner);
      ASSERT_EQ(corners.size(), 4u) << angle << " " << width;
      // Edges sampled at two points per pixel are known to a quarter of a pixel each way,
      // a corner to about 0.35 px (0.44 measured at worst).
      constexpr double kThinCornerPx = 0.5;
      for (const auto& c : strip.corners) EXPECT_LT(nearest(corners, c), kThinCornerPx) << angle << " " << width;
    }
  }
}

TEST(StripLamp, NoPlainCornerAlongAStrip) {
  // The strip's outline steps from pixel to pixel at a shallow angle: corners of its
  // log-radiance all along it, which would match one another along a baseline.
  const Strip strip = render_strip({100.4, 100.2}, 70, 1.8, 0.05, 0.0, 200);
  const std::vector<Feature> features = detect_features(strip.image, cv::Mat(), MapOptions{});
  const Eigen::Vector2d u(std::cos(0.05), std::sin(0.05));
  for (const auto& f : of_kind(features, FeatureKind::kCorner)) {
    const Eigen::Vector2d d = f.pixel - Eigen::Vector2d(100.4, 100.2);
    const double along = std::abs(d.dot(u)), across = std::abs(d.x() * u.y() - d.y() * u.x());
    // Outside the strip dilated by the corner window (5 px) everywhere.
    constexpr double kClearPx = 5.0;
    EXPECT_TRUE(along > 70 + kClearPx || across > 1.8 + kClearPx) << f.pixel.transpose();
  }
  EXPECT_EQ(of_kind(features, FeatureKind::kBlobCorner).size(), 4u);
}

TEST(StripLamp, AnEndCutByTheMaskGivesNoCorners) {
  const Strip strip = render_strip({100.4, 100.2}, 60, 1.8, 0.3, 0.0, 200);
  // The mask hides everything right of x = 140: the strip's right end is cut.
  cv::Mat mask(strip.image.size(), CV_8U, cv::Scalar(255));
  mask.colRange(140, mask.cols).setTo(0);
  const std::vector<Feature> corners = of_kind(detect_features(strip.image, mask, MapOptions{}), FeatureKind::kBlobCorner);
  ASSERT_EQ(corners.size(), 2u);
  EXPECT_LT(nearest(corners, strip.corners[2]), kCornerPx);
  EXPECT_LT(nearest(corners, strip.corners[3]), kCornerPx);
}

TEST(StripLamp, APanelLampIsNoStrip) {
  // 40 × 24 px: its outline's polygon has four corners well apart.
  const Strip panel = render_strip({100.3, 100.6}, 20, 12, 0.2, 0.0, 200);
  const std::vector<Feature> corners = of_kind(detect_features(panel.image, cv::Mat(), MapOptions{}), FeatureKind::kBlobCorner);
  ASSERT_EQ(corners.size(), 4u);
  // cornerSubPix on the outline: within half a pixel.
  constexpr double kPolygonCornerPx = 0.5;
  for (const auto& c : panel.corners) EXPECT_LT(nearest(corners, c), kPolygonCornerPx);
}

// A long, thin panel (a wall lamp seen far off the fisheye's axis, 100 × 10 px, tilted):
// the outline's simplified polygon puts its corners pixels off; the corners where its
// sides meet are subpixel.
TEST(BlobCorners, ALongPanelsCornersAreWhereItsSidesMeet) {
  // Wider than a strip (kStripMaxWidthPx): its outline's polygon gives the corners.
  const Strip panel = render_strip({100.3, 100.6}, 60, 7, 0.17, 0.0, 200);
  const std::vector<Feature> corners = of_kind(detect_features(panel.image, cv::Mat(), MapOptions{}), FeatureKind::kBlobCorner);
  ASSERT_EQ(corners.size(), 4u);
  constexpr double kSideCornerPx = 0.5;  // sides fitted through pixel centres, then refined on the linear image
  for (const auto& c : panel.corners) EXPECT_LT(nearest(corners, c), kSideCornerPx);
}

// A lamp whose image the field's edge cuts (a lamp low on a wall, at the rim): its own
// corners inside are found, the cut makes none.
TEST(BlobCorners, ALampCutByTheFieldKeepsOnlyItsOwnCorners) {
  const Strip panel = render_strip({100.3, 100.6}, 30, 12, 0.1, 0.0, 200);
  cv::Mat mask(panel.image.size(), CV_8U, cv::Scalar(255));
  // The field ends across the panel, well left of its right side.
  mask.colRange(115, mask.cols).setTo(0);
  const std::vector<Feature> corners = of_kind(detect_features(panel.image, mask, MapOptions{}), FeatureKind::kBlobCorner);
  constexpr double kPolygonCornerPx = 0.5;
  ASSERT_EQ(corners.size(), 2u);
  for (const auto& f : corners) EXPECT_LT(f.pixel.x(), 110) << "a corner where the field cuts the lamp";
  EXPECT_LT(nearest(corners, panel.corners[2]), kPolygonCornerPx);
  EXPECT_LT(nearest(corners, panel.corners[3]), kPolygonCornerPx);
}

// A dim room's merge is noisy (8 % a pixel at the longest exposure the camera has):
// corners are looked for on a smoothed copy, so that most of them are the room's.
TEST(Corners, ANoisyImageGivesTheScenesCornersNotItsNoises) {
  constexpr int kSize = 256, kCell = 32;
  constexpr double kNoise = 0.08;
  cv::Mat image(kSize, kSize, CV_32FC3);
  cv::RNG rng(7);
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      const float level = ((x / kCell + y / kCell) % 2) ? 0.3f : 0.1f;  // a 3:1 checker of dim paint
      image.at<cv::Vec3f>(y, x) = cv::Vec3f::all(level * static_cast<float>(1 + kNoise * rng.gaussian(1.0)));
    }
  }
  MapOptions options;
  options.feature_count = 200;
  const std::vector<Feature> corners = of_kind(detect_features(image, cv::Mat(), options), FeatureKind::kCorner);
  ASSERT_FALSE(corners.empty());
  // The checker's inner corners are at multiples of the cell (minus the half pixel of
  // the pixel grid's edge).
  constexpr double kOnCornerPx = 1.5;
  int on = 0;
  for (const Feature& f : corners) {
    const double dx = std::remainder(f.pixel.x() + 0.5, kCell), dy = std::remainder(f.pixel.y() + 0.5, kCell);
    on += std::hypot(dx, dy) < kOnCornerPx;
  }
  // 7 × 7 inner corners in view; without the smoothing noise corners outnumber them.
  constexpr double kMinShareOnCorners = 0.8;
  EXPECT_GE(static_cast<double>(on) / corners.size(), kMinShareOnCorners) << on << " of " << corners.size();
  EXPECT_GE(on, 40);
}

}  // namespace
}  // namespace omnilux
