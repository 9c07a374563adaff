// The simulator's truth: its radiance field is what the simulated cameras see, and the
// true light (sim/truth_lighting.h) meets closed forms under an open sky over black
// walls: the irradiance of a point below a parallel rectangle of uniform radiance, the
// cone a sphere blocks, and a matte point's radiance kd · E / π.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <numbers>

#include "render/light_integrator.h"
#include "render/object_mesh.h"
#include "render/reference_irradiance.h"
#include "sim/random.h"
#include "sim/sim_radiance_field.h"
#include "sim/truth_lighting.h"
#include "tests/sim/tiny_lab.h"

namespace omnilux {
namespace {

constexpr double kSkyRadiance = 1000;

// An open-sky box with black walls: the only light is the sky over the opening, and
// nothing the table top sees reflects (the floor is below its horizon).
SceneOptions black_courtyard() {
  SceneOptions o = scaled_scene(SceneOptions{}, 0.125);
  o.room.ceiling = CeilingStyle::kOpen;
  o.room.walls = WallStyle::kPlain;
  o.room.floor = FloorStyle::kPlain;
  o.room.wall_albedo = {0, 0, 0};
  o.room.floor_albedo = {0, 0, 0};
  o.room.posters = 0;
  o.room.door = false;
  o.sky.radiance = {kSkyRadiance, kSkyRadiance, kSkyRadiance};
  o.lamps.clear();
  o.windows.clear();
  o.objects.clear();
  o.table.albedo = {0, 0, 0};
  o.lighting.cell_m = 0.5;
  o.lighting.hemisphere_samples = 2;
  o.lighting.table_hemisphere_samples = 2;
  o.lighting.table_cell_m = 0.2;
  return o;
}

const SimScene& courtyard() {
  static const SimScene scene(black_courtyard());
  return scene;
}

// Form factor from a point to the rectangle [0, a] × [0, b] in a parallel plane at
// height h with a corner above it (signed in a and b): the classic closed form.
double corner_form_factor(double a, double b, double h) {
  const double x = a / h, y = b / h;
  const double sx = std::sqrt(1 + x * x), sy = std::sqrt(1 + y * y);
  return (x / sx * std::atan(y / sx) + y / sy * std::atan(x / sy)) / (2 * std::numbers::pi);
}

// The sky opening seen from table point p.
double sky_form_factor(const SceneOptions& o, const Eigen::Vector3d& p) {
  const double x0 = o.room.min_m[0] - p.x(), x1 = x0 + o.room.size_m[0];
  const double y0 = o.room.min_m[1] - p.y(), y1 = y0 + o.room.size_m[1];
  const double h = o.room.min_m[2] + o.room.size_m[2] - p.z();
  return corner_form_factor(x1, y1, h) - corner_form_factor(x0, y1, h) - corner_form_factor(x1, y0, h) +
         corner_form_factor(x0, y0, h);
}

VirtualObject ball(const Eigen::Vector3d& centre, double radius) {
  return {"ball", transformed(make_sphere(), radius, Eigen::Matrix3d::Identity(), centre), matte_material()};
}

// Fine strata on the sky (6 m / 256 = 2.3 cm at 2.28 m): the midpoint rule is then good
// to ~1e-5 of E, and a blocked disc of the sky is resolved to a fraction of a percent.
TruthOptions fine_sky() {
  TruthOptions t;
  t.max_strata_per_side = 256;
  return t;
}

TEST(SimRadianceField, SeesWhatTheSimulatorsCamerasSee) {
  const SimScene scene(testing::tiny_lab());
  const SimRadianceField all(scene);
  const SimRadianceField reflected(scene, SimRadianceField::Light::kReflected);
  const sim::RandomStream rng(7);
  std::vector<Ray> rays;
  for (int i = 0; i < 400; ++i) {
    const double z = 2 * rng.uniform(3 * i) - 1, phi = 2 * std::numbers::pi * rng.uniform(3 * i + 1);
    const double r = std::sqrt(1 - z * z);
    rays.push_back(Ray{Eigen::Vector3d(0.1, 0.2, 0.3), Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z)});
  }
  // A ray straight at a lamp's diffuser.
  const EmitterTruth& lamp = scene.emitters().front();
  const Eigen::Vector3d centre = (lamp.corners[0] + lamp.corners[2]) / 2;
  rays.push_back(Ray{Eigen::Vector3d(0, 0, 0.1), (centre - Eigen::Vector3d(0, 0, 0.1)).normalized()});
  std::vector<FieldHit> hits(rays.size());
  std::vector<Eigen::Vector3f> l_all(rays.size()), l_reflected(rays.size());
  all.trace(rays, hits, l_all);
  reflected.trace(rays, hits, l_reflected);
  int surfaces = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const Eigen::Vector3f seen = scene.trace(TraceRay::from(rays[i]), false);
    // The same panel lookup as the cameras': equal to float round-off.
    constexpr float kSameLookup = 1e-5f;
    EXPECT_LE((l_all[i] - seen).norm(), kSameLookup * std::max(1.f, seen.norm())) << i;
    EXPECT_TRUE((l_reflected[i].array() <= l_all[i].array() + kSameLookup).all()) << i;
    surfaces += !hits[i].distant();
  }
  EXPECT_EQ(surfaces, static_cast<int>(rays.size()));  // a closed room
  // At the lamp: the emission is all the difference.
  const Eigen::Vector3f emitted = l_all.back() - l_reflected.back();
  EXPECT_NEAR(emitted.x(), lamp.radiance.x(), 1e-3 * lamp.radiance.x());
}

TEST(TruthLighting, OpenSkyGivesTheRectangleFormFactor) {
  const ObjectScene none({});
  const TruthLighting truth(courtyard(), none, fine_sky());
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.5, 0.3, 0), Eigen::Vector3d(-0.7, 0.5, 0)}) {
    const double expected = std::numbers::pi * kSkyRadiance * sky_form_factor(courtyard().options(), p);
    const Eigen::Vector3d e = truth.table_irradiance(p, Eigen::Vector3d::UnitZ());
    // Midpoint rule over 256 x 256 strata: ~1e-5; the margin covers the float shadow
    // rays grazing the walls' top edges.
    constexpr double kAreaSamplingRel = 1e-3;
    EXPECT_NEAR(e.x(), expected, kAreaSamplingRel * expected) << p.transpose();
  }
}

TEST(TruthLighting, FieldThroughTheDomeAgreesWithTheFormFactor) {
  // The field in the renderer's own integrator: a converged ν = 64 dome.
  const SimRadianceField field(courtyard());
  const ObjectScene none({});
  const LightIntegrator integrator(field, none, 64, {});
  const Eigen::Vector3d p(0.2, -0.1, 0);
  const double expected = std::numbers::pi * kSkyRadiance * sky_form_factor(courtyard().options(), p);
  // Nodes along the opening's rim (0.017 rad apart) count wholly or not at all; over
  // the few hundred of them the errors average to ~0.1% of E.
  constexpr double kDomeRel = 0.01;
  EXPECT_NEAR(integrator.table_irradiance(p, Eigen::Vector3d::UnitZ()).x(), expected, kDomeRel * expected);
}

TEST(TruthLighting, SphereBlocksItsConeOfTheSky) {
  // A sphere of radius r at height h over p blocks the cone of half-angle asin(r/h)
  // about the normal, inside the opening: π L sin² of the irradiance.
  const double r = 0.1, h = 0.3;
  const ObjectScene objects({ball({0, 0, h}, r)});
  const TruthLighting truth(courtyard(), objects, fine_sky());
  const Eigen::Vector3d p(0, 0, 0), n = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d e1 = truth.table_irradiance(p, n);
  const Eigen::Vector3d blocked = truth.blocked_irradiance(p, n);
  const Eigen::Vector3d e2 = truth.irradiance(p, n, true);
  const double expected = std::numbers::pi * kSkyRadiance * (r / h) * (r / h);
  // The blocked disc of the sky (0.8 m across) covers ~4000 strata, resolved to its rim
  // strata (~0.5%); the tessellated sphere is smaller than the true one by its chord
  // sag (5e-4 of r, twice that in area).
  constexpr double kBlockedRel = 0.01;
  EXPECT_NEAR(blocked.x(), expected, kBlockedRel * expected);
  // The blocked part is the same sum as E1 - E2, over the same samples.
  constexpr double kSameSamplesRel = 1e-9;
  EXPECT_NEAR(blocked.x(), e1.x() - e2.x(), kSameSamplesRel * e1.x());
  // Far from the sphere nothing is blocked.
  EXPECT_EQ(truth.blocked_irradiance(Eigen::Vector3d(0.6, 0.3, 0), n).norm(), 0.0);
}

TEST(TruthLighting, MatteTopReflectsKdOverPiTimesE) {
  const double r = 0.1, h = 0.3;
  const ObjectScene objects({ball({0, 0, h}, r)});
  const TruthLighting truth(courtyard(), objects, fine_sky());
  const auto hit = objects.intersect(Ray{Eigen::Vector3d(0, 0, 1), -Eigen::Vector3d::UnitZ()});
  ASSERT_TRUE(hit.has_value());
  const double kd = matte_material().kd[0];
  const double expected = kd / std::numbers::pi * std::numbers::pi * kSkyRadiance * sky_form_factor(courtyard().options(), hit->point);
  // As the form-factor test (the point's normal is the tessellated sphere's, within
  // 1e-3 rad of +z: a cos change of 1e-6).
  constexpr double kAreaSamplingRel = 1e-3;
  EXPECT_NEAR(truth.shade(*hit, Eigen::Vector3d::UnitZ()).x(), expected, kAreaSamplingRel * expected);
}

TEST(TruthLighting, AgreesWithTheReferenceSumOverTheLab) {
  // Two converged estimates of the lab table's irradiance by different means: the
  // truth's emitters by their area plus a dome of the reflected light, and the
  // reference sum over the whole field (render/reference_irradiance.h), which the map's
  // benchmark measures the map with.
  const SimScene scene(testing::tiny_lab());
  const SimRadianceField field(scene);
  const ObjectScene none({});
  const TruthLighting truth(scene, none);
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0.15, 0), Eigen::Vector3d(-0.5, -0.15, 0), Eigen::Vector3d(0.5, 0.45, 0)}) {
    const Eigen::Vector3d expected = truth.table_irradiance(p, n);
    const Eigen::Vector3d e = reference_irradiance(field, p, n);
    // Measured within 0.1 % of E; the margin is for the jitter of the strips' edges
    // and the two ways of cutting the walls (a dome of nodes, a square of cells).
    constexpr double kTwoEstimatesRel = 0.005;
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(e[c], expected[c], kTwoEstimatesRel * expected[c]) << p.transpose();
  }
}

TEST(TruthLighting, RejectsOptionsOutOfRange) {
  const ObjectScene none({});
  TruthOptions bad;
  bad.emitter_spacing_m = 0;
  EXPECT_THROW(TruthLighting(courtyard(), none, bad), Error);
}

}  // namespace
}  // namespace omnilux
