// The renderer's box filter on a lamp's edge: looking straight up at a strip lamp with
// square pixels whose edges straddle the lamp's, each pixel's radiance over the lamp's
// is the area of the pixel the lamp covers. The edge pass brings those areas to what
// m × m strata resolve and leaves the pixels away from the edge as the first pass made
// them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "sim/image_renderer.h"
#include "sim/scene_loader.h"
#include "sim/sim_rig.h"

namespace omnilux {
namespace {

// The lab's first lamp: 1.2 m along x, 2.5 cm across, hung at z = 2.25 with a dark
// housing around it.
// Pixels 4 mm square, the grid shifted 0.3 px against the lamp's edges; rows along the
// lamp's middle, far from its ends.
constexpr double kPitchM = 0.004, kPhasePx = 0.3;
constexpr int kColumns = 16, kRows = 6;
// The housing and ceiling around the lamp reflect light of order 1: a thousandth of
// the lamp's level, in units of covered area.
constexpr double kBackgroundArea = 2e-3;
// m × m jittered strata: an edge along a column of them leaves m independent strata
// each inside with some probability p, an area error of σ = sqrt(m p (1 - p)) / m² ≤
// sqrt(m) / (2 m²); three σ plus the background.
constexpr int kEdgeSamples = 16;
constexpr double kRootEdgeSamples = 4;
static_assert(kRootEdgeSamples * kRootEdgeSamples == kEdgeSamples);
constexpr double kRefinedAreaTol = 3 * kRootEdgeSamples / (2 * kEdgeSamples * kEdgeSamples) + kBackgroundArea;
// 2 × 2 jittered samples miss the area by up to a quarter; the edge pass must do at
// least this many times better on average.
constexpr double kMinImprovement = 4.0;

// The lamp's extent across (y) and its centre along (x).
struct Lamp {
  double centre_x = 0, y_min = 0, y_max = 0, green = 0;
};

Lamp first_lamp(const SimScene& scene) {
  for (const EmitterTruth& e : scene.emitters()) {
    if (e.kind != "lamp") continue;
    Lamp lamp{0, e.corners[0].y(), e.corners[0].y(), e.radiance.y()};
    for (const auto& c : e.corners) {
      lamp.centre_x += c.x() / 4;
      lamp.y_min = std::min(lamp.y_min, c.y());
      lamp.y_max = std::max(lamp.y_max, c.y());
    }
    return lamp;
  }
  return {};
}

// The left edge of a column's pixels, in world y.
double column_left(const Lamp& lamp, int column) {
  return (lamp.y_min + lamp.y_max) / 2 + (column - kColumns / 2 + kPhasePx - 0.5) * kPitchM;
}

double covered_area(const Lamp& lamp, int column) {
  const double left = column_left(lamp, column);
  return std::max(0.0, std::min(left + kPitchM, lamp.y_max) - std::max(left, lamp.y_min)) / kPitchM;
}

TEST(RenderRadiance, TheEdgePassGivesTheCoveredAreaOfALampsEdgePixels) {
  SceneOptions scene = builtin_lab_scene();
  scene.lighting = {.bounces = 1, .emitter_samples = 2, .hemisphere_samples = 3, .table_hemisphere_samples = 3,
                    .cell_m = 0.5, .table_cell_m = 0.2, .texel_m = 0.02};
  const SimRig rig(scene);
  const Lamp lamp = first_lamp(rig.scene());
  ASSERT_GT(lamp.green, 0);
  const PixelRayFunction up = [&lamp](const Eigen::Vector2d& px) -> std::optional<Ray> {
    const double x = lamp.centre_x + (px.y() - kRows / 2) * kPitchM;
    const double y = column_left(lamp, 0) + (px.x() + 0.5) * kPitchM;
    return Ray{Eigen::Vector3d(x, y, 2.0), Eigen::Vector3d::UnitZ()};
  };
  RadianceRenderOptions options{.width = kColumns, .height = kRows, .supersampling = 2, .seed = 7};
  const cv::Mat coarse = render_radiance(rig.scene(), up, options);
  options.edge_supersampling = kEdgeSamples;
  const cv::Mat refined = render_radiance(rig.scene(), up, options);

  double coarse_error = 0, refined_error = 0;
  int edge_pixels = 0;
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kColumns; ++x) {
      const double area = covered_area(lamp, x);
      const double coarse_area = coarse.at<cv::Vec3f>(y, x)[1] / lamp.green;
      const double refined_area = refined.at<cv::Vec3f>(y, x)[1] / lamp.green;
      if (area > 0 && area < 1) {
        ++edge_pixels;
        EXPECT_NEAR(refined_area, area, kRefinedAreaTol) << "pixel " << x << ", " << y;
        coarse_error += std::abs(coarse_area - area);
        refined_error += std::abs(refined_area - area);
      } else if (covered_area(lamp, x - 1) == area && covered_area(lamp, x + 1) == area) {
        // Its neighbours wholly on the lamp or wholly off it, as it is: all their first
        // rays agree, so the edge pass leaves it alone.
        EXPECT_EQ(refined.at<cv::Vec3f>(y, x), coarse.at<cv::Vec3f>(y, x)) << "pixel " << x << ", " << y;
      }
    }
  }
  ASSERT_EQ(edge_pixels, 2 * kRows);
  EXPECT_GT(coarse_error, kMinImprovement * refined_error);
}

}  // namespace
}  // namespace omnilux
