#include "render/embree_scene.h"

#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"

namespace omnilux {
namespace {

// Embree intersects in single precision; at distances of a few units the hit distance
// and barycentrics carry errors of a few ulps of 1.
constexpr float kFloatTol = 1e-5f;

// A unit square at height z, split along its diagonal into triangles 0 (lower right)
// and 1 (upper left); wound counter-clockwise seen from above (normal +z).
std::uint32_t add_square(EmbreeScene& scene, float z, float x0 = 0.0f) {
  const std::vector<Eigen::Vector3f> vertices = {
      {x0, 0, z}, {x0 + 1, 0, z}, {x0 + 1, 1, z}, {x0, 1, z}};
  const std::vector<Eigen::Vector3i> triangles = {{0, 1, 2}, {0, 2, 3}};
  return scene.add_triangle_mesh(vertices, triangles);
}

TraceRay up_from(float x, float y, float z = 0.0f) {
  TraceRay r;
  r.origin = {x, y, z};
  r.direction = {0, 0, 1};
  return r;
}

TEST(EmbreeScene, HitReportsDistanceIdsBarycentricsAndNormal) {
  EmbreeScene scene;
  const std::uint32_t low = add_square(scene, 1.0f);
  const std::uint32_t high = add_square(scene, 2.0f);
  EXPECT_EQ(low, 0u);
  EXPECT_EQ(high, 1u);
  scene.commit();

  // (0.75, 0.25) lies in triangle 0 = (v0, v1, v2): p = (1-u-v)·v0 + u·v1 + v·v2 gives
  // x = u + v, y = v, so v = 0.25 and u = 0.5.
  const RayHit hit = scene.intersect(up_from(0.75f, 0.25f));
  ASSERT_TRUE(hit.hit());
  EXPECT_EQ(hit.geometry_id, low);
  EXPECT_EQ(hit.primitive_id, 0u);
  EXPECT_NEAR(hit.t, 1.0f, kFloatTol);
  EXPECT_NEAR(hit.u, 0.5f, kFloatTol);
  EXPECT_NEAR(hit.v, 0.25f, kFloatTol);
  EXPECT_GT(hit.normal.normalized().z(), 1.0f - kFloatTol);

  // (0.25, 0.75) lies in triangle 1 = (v0, v2, v3): x = u, y = u + v.
  const RayHit other = scene.intersect(up_from(0.25f, 0.75f));
  ASSERT_TRUE(other.hit());
  EXPECT_EQ(other.primitive_id, 1u);
  EXPECT_NEAR(other.u, 0.25f, kFloatTol);
  EXPECT_NEAR(other.v, 0.5f, kFloatTol);

  // Starting above the low square, the high one is hit.
  const RayHit above = scene.intersect(up_from(0.5f, 0.5f, 1.5f));
  ASSERT_TRUE(above.hit());
  EXPECT_EQ(above.geometry_id, high);
  EXPECT_NEAR(above.t, 0.5f, kFloatTol);
}

TEST(EmbreeScene, MissAndRayInterval) {
  EmbreeScene scene;
  add_square(scene, 1.0f);
  scene.commit();
  EXPECT_FALSE(scene.intersect(up_from(1.5f, 0.5f)).hit());
  TraceRay short_ray = up_from(0.5f, 0.5f);
  short_ray.t_far = 0.9f;
  EXPECT_FALSE(scene.intersect(short_ray).hit());
  EXPECT_FALSE(scene.occluded(short_ray));
  short_ray.t_far = 1.1f;
  EXPECT_TRUE(scene.occluded(short_ray));
  TraceRay late = up_from(0.5f, 0.5f);
  late.t_near = 1.1f;
  EXPECT_FALSE(scene.occluded(late));
}

TEST(EmbreeScene, DirectionLengthScalesDistance) {
  EmbreeScene scene;
  add_square(scene, 1.0f);
  scene.commit();
  TraceRay r = up_from(0.5f, 0.5f);
  r.direction = {0, 0, 4};
  EXPECT_NEAR(scene.intersect(r).t, 0.25f, kFloatTol);
}

TEST(EmbreeScene, DisabledGeometryIsIgnoredAfterCommit) {
  EmbreeScene scene;
  const std::uint32_t low = add_square(scene, 1.0f);
  const std::uint32_t high = add_square(scene, 2.0f);
  scene.commit();
  scene.set_enabled(low, false);
  EXPECT_FALSE(scene.enabled(low));
  EXPECT_FALSE(scene.committed());
  EXPECT_THROW(scene.intersect(up_from(0.5f, 0.5f)), Error);
  scene.commit();
  const RayHit hit = scene.intersect(up_from(0.5f, 0.5f));
  ASSERT_TRUE(hit.hit());
  EXPECT_EQ(hit.geometry_id, high);
  scene.set_enabled(low, true);
  scene.commit();
  EXPECT_EQ(scene.intersect(up_from(0.5f, 0.5f)).geometry_id, low);
}

TEST(EmbreeScene, StreamsAgreeWithSingleRays) {
  EmbreeScene scene;
  add_square(scene, 1.0f);
  add_square(scene, 1.5f, 1.0f);
  scene.commit();
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> coord(-0.5f, 2.5f);
  std::vector<TraceRay> rays(300);  // more than one chunk, and a partial last one
  for (TraceRay& r : rays) {
    r = up_from(coord(rng), coord(rng));
    r.direction = Eigen::Vector3f(coord(rng) * 0.1f, coord(rng) * 0.1f, 1.0f);
    r.t_far = coord(rng) + 1.0f;
  }
  std::vector<RayHit> hits(rays.size());
  std::vector<std::uint8_t> blocked(rays.size());
  scene.intersect(rays, hits, /*coherent=*/false);
  scene.occluded(rays, blocked, /*coherent=*/true);
  int hit_count = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const RayHit single = scene.intersect(rays[i]);
    EXPECT_EQ(hits[i].geometry_id, single.geometry_id) << i;
    EXPECT_EQ(hits[i].primitive_id, single.primitive_id) << i;
    if (single.hit()) {
      ++hit_count;
      EXPECT_FLOAT_EQ(hits[i].t, single.t) << i;
    }
    EXPECT_EQ(blocked[i] != 0, scene.occluded(rays[i])) << i;
    EXPECT_EQ(blocked[i] != 0, single.hit()) << i;
  }
  // The set must exercise both outcomes to mean anything.
  EXPECT_GT(hit_count, 20);
  EXPECT_LT(hit_count, 280);
}

TEST(EmbreeScene, RejectsBadInput) {
  EmbreeScene scene;
  const std::vector<Eigen::Vector3f> vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const std::vector<Eigen::Vector3i> bad = {{0, 1, 3}};
  EXPECT_THROW(scene.add_triangle_mesh(vertices, bad), Error);
  const std::vector<Eigen::Vector3i> negative = {{0, -1, 2}};
  EXPECT_THROW(scene.add_triangle_mesh(vertices, negative), Error);
  EXPECT_THROW(scene.set_enabled(5, false), Error);
  EXPECT_THROW(scene.intersect(up_from(0, 0)), Error);  // not committed
  std::vector<TraceRay> rays(2);
  std::vector<RayHit> hits(1);
  scene.commit();
  EXPECT_THROW(scene.intersect(rays, hits), Error);
}

TEST(EmbreeScene, EmptySceneMissesEverything) {
  EmbreeScene scene;
  scene.commit();
  EXPECT_EQ(scene.geometry_count(), 0u);
  EXPECT_FALSE(scene.intersect(up_from(0, 0)).hit());
  EXPECT_FALSE(scene.occluded(up_from(0, 0)));
}

TEST(EmbreeScene, TwoScenesShareTheDevice) {
  EmbreeScene a;
  EmbreeScene b;
  add_square(a, 1.0f);
  add_square(b, 3.0f);
  a.commit();
  b.commit();
  EXPECT_NEAR(a.intersect(up_from(0.5f, 0.5f)).t, 1.0f, kFloatTol);
  EXPECT_NEAR(b.intersect(up_from(0.5f, 0.5f)).t, 3.0f, kFloatTol);
  EmbreeScene moved = std::move(a);
  EXPECT_NEAR(moved.intersect(up_from(0.5f, 0.5f)).t, 1.0f, kFloatTol);
}

}  // namespace
}  // namespace omnilux
