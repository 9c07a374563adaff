#include "pipeline/map/delaunay.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

namespace omnilux {
namespace {

double signed_area2(const std::vector<Eigen::Vector2d>& p, const Eigen::Vector3i& t) {
  const Eigen::Vector2d a = p[t[1]] - p[t[0]], b = p[t[2]] - p[t[0]];
  return a.x() * b.y() - a.y() * b.x();
}

TEST(Delaunay, SquareGivesTwoCounterClockwiseTriangles) {
  const std::vector<Eigen::Vector2d> p = {{0, 0}, {10, 0}, {10, 10}, {0, 10}};
  const auto tris = delaunay_triangulation(p);
  ASSERT_EQ(tris.size(), 2u);
  double area = 0;
  for (const auto& t : tris) {
    EXPECT_GT(signed_area2(p, t), 0);
    area += 0.5 * signed_area2(p, t);
  }
  EXPECT_DOUBLE_EQ(area, 100);
}

TEST(Delaunay, DuplicatesAreMergedIntoTheFirst) {
  const std::vector<Eigen::Vector2d> p = {{0, 0}, {10, 0}, {10, 10}, {0, 10}, {10, 0}, {0, 1e-5}};
  const auto tris = delaunay_triangulation(p);
  ASSERT_EQ(tris.size(), 2u);
  for (const auto& t : tris) {
    for (int k = 0; k < 3; ++k) EXPECT_LT(t[k], 4);  // the later copies never appear
  }
}

TEST(Delaunay, DegenerateSetsGiveNoTriangles) {
  std::vector<Eigen::Vector2d> line;
  for (int i = 0; i < 20; ++i) line.emplace_back(3.0 * i, 2.0 * i + 5);
  EXPECT_TRUE(delaunay_triangulation(line).empty());
  EXPECT_TRUE(delaunay_triangulation({}).empty());
  EXPECT_TRUE(delaunay_triangulation({{1, 1}, {2, 2}}).empty());
  EXPECT_TRUE(delaunay_triangulation({{1, 1}, {1, 1}, {1, 1}, {1, 1}}).empty());
  // A non-finite point is ignored, not fed to Subdiv2D.
  const auto tris = delaunay_triangulation({{0, 0}, {1, 0}, {std::nan(""), 3}, {0, 1}});
  ASSERT_EQ(tris.size(), 1u);
}

TEST(Delaunay, CoCircularGridCoversItsHull) {
  std::vector<Eigen::Vector2d> p;
  for (int y = 0; y < 10; ++y) {
    for (int x = 0; x < 10; ++x) p.emplace_back(100 + 7.0 * x, 200 + 7.0 * y);
  }
  const auto tris = delaunay_triangulation(p);
  EXPECT_EQ(tris.size(), 2u * 9 * 9);
  double area = 0;
  for (const auto& t : tris) {
    EXPECT_GT(signed_area2(p, t), 0);
    area += 0.5 * signed_area2(p, t);
  }
  EXPECT_NEAR(area, 63.0 * 63.0, 1e-6);
  const auto loops = boundary_loops(tris);
  ASSERT_EQ(loops.size(), 1u);
  EXPECT_EQ(loops[0].size(), 36u);  // the grid's perimeter
}

TEST(Delaunay, RandomPointsSatisfyTheEmptyCircleProperty) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(0, 1024);
  std::vector<Eigen::Vector2d> p;
  for (int i = 0; i < 500; ++i) p.emplace_back(u(rng), u(rng));
  const auto tris = delaunay_triangulation(p);
  const auto loops = boundary_loops(tris);
  ASSERT_EQ(loops.size(), 1u);
  // Euler: a triangulation of n points with h on the hull has 2n − 2 − h triangles.
  EXPECT_EQ(tris.size(), 2 * p.size() - 2 - loops[0].size());
  // Subdiv2D works in float: allow a circle test that far inside the circle.
  constexpr double kInCircleTol = 1e-3;
  for (const auto& t : tris) {
    const Eigen::Vector2d a = p[t[0]], b = p[t[1]], c = p[t[2]];
    const double d = 2 * (a.x() * (b.y() - c.y()) + b.x() * (c.y() - a.y()) + c.x() * (a.y() - b.y()));
    const Eigen::Vector2d centre((a.squaredNorm() * (b.y() - c.y()) + b.squaredNorm() * (c.y() - a.y()) + c.squaredNorm() * (a.y() - b.y())) / d,
                                 (a.squaredNorm() * (c.x() - b.x()) + b.squaredNorm() * (a.x() - c.x()) + c.squaredNorm() * (b.x() - a.x())) / d);
    const double r = (a - centre).norm();
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (static_cast<int>(i) == t[0] || static_cast<int>(i) == t[1] || static_cast<int>(i) == t[2]) continue;
      ASSERT_GT((p[i] - centre).norm(), r * (1 - kInCircleTol)) << "point " << i << " inside a circumcircle";
    }
  }
}

}  // namespace
}  // namespace omnilux
