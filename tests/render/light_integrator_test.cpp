#include "render/light_integrator.h"

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <stop_token>

#include <Eigen/Geometry>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "render/environment_field.h"
#include "render/layer_renderer.h"
#include "render/map_radiance_field.h"
#include "render/method_choice.h"
#include "render/photometric_link.h"
#include "render/probe.h"

namespace omnilux {
namespace {

// A constant sky over the upper hemisphere, black below: a lat-long map.
EnvironmentMap sky(float radiance, int width = 64) {
  cv::Mat m(width / 2, width, CV_32FC3, cv::Scalar(0, 0, 0));
  m.rowRange(0, width / 4).setTo(cv::Scalar(radiance, radiance, radiance));
  return EnvironmentMap(m);
}

EnvironmentMap uniform(float radiance) { return EnvironmentMap(cv::Mat(16, 32, CV_32FC3, cv::Scalar::all(radiance))); }

VirtualObject sphere(const Eigen::Vector3d& centre, double radius, const Material& material) {
  return {"ball", transformed(make_sphere(), radius, Eigen::Matrix3d::Identity(), centre), material};
}

// A closed box room [-2, 2] × [-2, 2] × [-1, 2] with every wall of radiance L: a radiance
// map with vertex radiance only (no FEV1).
RadianceMap box_map(float radiance) {
  RadianceMap map;
  TriangleMesh cube = transformed(make_cube(), 1.0, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  for (auto& v : cube.vertices) {
    v = Eigen::Vector3d(2 * v.x(), 2 * v.y(), 0.5 + 1.5 * v.z());
  }
  map.vertices = cube.vertices;
  // Wound inwards: the room is seen from inside.
  for (const auto& t : cube.triangles) map.triangles.emplace_back(t[0], t[2], t[1]);
  map.vertex_radiance_rgb.assign(map.vertices.size(), Eigen::Vector3f::Constant(radiance));
  map.triangle_confidence.assign(map.triangles.size(), 1.f);
  map.triangle_source.assign(map.triangles.size(), TriangleSource::kStereo);
  map.ground_height_m = -1;
  return map;
}

// The ν = 14 dome's cosine-weighted sum over a hemisphere is within 0.3% of π
// (GeodesicDome tests); a uniform field gives exactly that sum.
constexpr double kDomeQuadrature = 0.005;

TEST(LightIntegrator, UniformFieldGivesPiL) {
  const EnvironmentField field(uniform(2.f));
  const ObjectScene none({});
  const LightIntegrator integrator(field, none, 14, {});
  for (const Eigen::Vector3d& n : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.6, 0, -0.8)}) {
    const Eigen::Vector3d e = integrator.irradiance(Eigen::Vector3d(0.1, 0.2, 0.3), n, true);
    EXPECT_NEAR(e.x() / (2 * std::numbers::pi), 1.0, kDomeQuadrature);
  }
}

TEST(LightIntegrator, NearFieldBoxRoomIsUniformInsideAndDependsOnThePoint) {
  const RadianceMap map = box_map(1.f);
  const MapRadianceField field(map);
  const ObjectScene none({});
  const LightIntegrator integrator(field, none, 14, {});
  // A closed room of uniform radiance: E = πL at every point and normal.
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.5, -1.2, 1.6)}) {
    EXPECT_NEAR(integrator.irradiance(p, Eigen::Vector3d::UnitZ(), false).x() / std::numbers::pi, 1.0, kDomeQuadrature);
  }
  // Brighten the ceiling's corner vertex at (2, 2, 2): a point near it sees more of it
  // than a point far from it (the near field).
  RadianceMap bright = box_map(1.f);
  for (std::size_t i = 0; i < bright.vertices.size(); ++i) {
    if ((bright.vertices[i] - Eigen::Vector3d(2, 2, 2)).norm() < 1e-9) bright.vertex_radiance_rgb[i] *= 50.f;
  }
  const MapRadianceField bright_field(bright);
  const LightIntegrator bright_integrator(bright_field, none, 14, {});
  const double near = bright_integrator.irradiance({1.5, 1.5, 1.5}, Eigen::Vector3d::UnitX(), false).x();
  const double far = bright_integrator.irradiance({-1.5, -1.5, 1.5}, Eigen::Vector3d::UnitX(), false).x();
  EXPECT_GT(near, 1.2 * far);
}

TEST(LightIntegrator, MatteSphereReflectsKdTimesL) {
  const EnvironmentField field(uniform(1.f));
  const ObjectScene scene({sphere({0, 0, 0.5}, 0.1, matte_material())});
  const LightIntegrator integrator(field, scene, 14, {IrradianceMethod::kUniformDome});
  const auto hit = scene.intersect(Ray{Eigen::Vector3d(0, -2, 0.5), Eigen::Vector3d::UnitY()});
  ASSERT_TRUE(hit);
  // Convex: no node above the tangent plane is blocked, up to facets near the horizon
  // of the tessellated sphere (a chord sag of 5e-4 of the radius).
  EXPECT_NEAR(integrator.shade(*hit, -Eigen::Vector3d::UnitY()).x(), 0.8, 0.8 * 0.01);
}

TEST(LightIntegrator, ShadowUnderASphereMatchesTheConeClosedForm) {
  // A sphere of radius r at height h above the table, a uniform sky: at the point below
  // it, the sphere blocks the cone of half-angle asin(r/h) about the normal, whose
  // projected solid angle is π sin² — so E2/E1 = 1 - (r/h)².
  const EnvironmentField field(sky(1.f, 256));
  const double r = 0.1, h = 0.25;
  const ObjectScene scene({sphere({0, 0, h}, r, matte_material())});
  const LightIntegrator integrator(field, scene, 32, {IrradianceMethod::kUniformDome});
  const Eigen::Vector3d p(0, 0, 0), n = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d e1 = integrator.irradiance(p, n, false);
  const Eigen::Vector3d e2 = integrator.irradiance(p, n, true);
  const Eigen::Vector3d blocked = integrator.blocked_irradiance(p, n);
  // The ν = 32 dome resolves the cone's rim to its spacing (0.038 rad at a rim of
  // half-angle 0.41): about 2% of the blocked part.
  const double expected = 1 - (r / h) * (r / h);
  EXPECT_NEAR(e2.x() / e1.x(), expected, 0.02 * (1 - expected));
  // The cone-culled blocked sum is the same sum as E1 - E2.
  EXPECT_NEAR(blocked.x(), e1.x() - e2.x(), 1e-9 * e1.x());
  EXPECT_NEAR(shadow_ratio(e1, blocked, 0).x(), e2.x() / e1.x(), 1e-9);
}

TEST(LightIntegrator, ShadowRatioGuardsVanishingE1) {
  const Eigen::Vector3d ratio = shadow_ratio(Eigen::Vector3d(0, 1e-12, 2), Eigen::Vector3d(0, 1e-12, 1), 1e-9);
  EXPECT_EQ(ratio.x(), 1.0);  // E1 = 0: no light, no shadow
  EXPECT_EQ(ratio.y(), 1.0);  // below the floor
  EXPECT_EQ(ratio.z(), 0.5);
  EXPECT_EQ(shadow_ratio(Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(2, -1, 0.5), 0), Eigen::Vector3d(0, 1, 0.5));
}

TEST(LightIntegrator, DistantMethodsAgreeForADistantField) {
  // An environment map is distant by definition: the centre's view is every point's,
  // so the distant method equals the near-field sum and its error estimate vanishes.
  // SH9 of a smooth sky is within R&H's bound (9% at worst, about 1% for a sky).
  const EnvironmentField field(sky(1.f, 256));
  const Material matte = matte_material();
  const ObjectScene scene({sphere({0, 0, 0.5}, 0.1, matte)});
  const LightIntegrator uniform_dome(field, scene, 14, {IrradianceMethod::kUniformDome});
  const LightIntegrator distant(field, scene, 14, {IrradianceMethod::kDistantEnvironment});
  const LightIntegrator sh9(field, scene, 14, {IrradianceMethod::kSh9});
  EXPECT_LT(distant.distant_environment_error(0), 1e-9);
  for (const Eigen::Vector3d& d : {Eigen::Vector3d(0, -1, 0), Eigen::Vector3d(0, -1, -0.5).normalized()}) {
    const auto hit = scene.intersect(Ray{Eigen::Vector3d(0, 0, 0.5) - 2 * d, d});
    ASSERT_TRUE(hit);
    const double reference = uniform_dome.shade(*hit, -d).x();
    EXPECT_NEAR(distant.shade(*hit, -d).x(), reference, 1e-6 * reference);
    EXPECT_NEAR(sh9.shade(*hit, -d).x(), reference, 0.09 * reference);
  }
  EXPECT_THROW(LightIntegrator(field, ObjectScene({sphere({0, 0, 0.5}, 0.1, shiny_metal_material())}), 4,
                               {IrradianceMethod::kSh9}),
               Error);
}

TEST(LightIntegrator, DistantErrorGrowsWithTheObjectAgainstItsDistance) {
  RadianceMap map = box_map(1.f);
  for (std::size_t i = 0; i < map.vertices.size(); ++i) {
    if (map.vertices[i].z() > 1.9) map.vertex_radiance_rgb[i] *= 20.f;  // a bright ceiling
  }
  const MapRadianceField field(map);
  const ObjectScene small({sphere({0, 0, 0.5}, 0.05, matte_material())});
  const ObjectScene large({sphere({0, 0, 0.5}, 0.8, matte_material())});
  const LightIntegrator a(field, small, 10, {IrradianceMethod::kDistantEnvironment});
  const LightIntegrator b(field, large, 10, {IrradianceMethod::kDistantEnvironment});
  EXPECT_LT(a.distant_environment_error(0), b.distant_environment_error(0));
  EXPECT_LT(a.distant_environment_error(0), 0.05);
}

// The box room with a lamp: a 0.6 m square panel 5 cm below the ceiling, facing down,
// `lamp` times as bright as the walls.
RadianceMap lamp_room(float lamp) {
  RadianceMap map = box_map(1.f);
  const int base = static_cast<int>(map.vertices.size());
  for (const auto& [x, y] : {std::pair{-0.3, -0.3}, std::pair{0.3, -0.3}, std::pair{0.3, 0.3}, std::pair{-0.3, 0.3}}) {
    map.vertices.emplace_back(x + 0.4, y, 1.95);
    map.vertex_radiance_rgb.push_back(Eigen::Vector3f::Constant(lamp));
  }
  // Counter-clockwise seen from below: the normal points down, into the room.
  map.triangles.emplace_back(base, base + 2, base + 1);
  map.triangles.emplace_back(base, base + 3, base + 2);
  map.triangle_confidence.resize(map.triangles.size(), 1.f);
  map.triangle_source.resize(map.triangles.size(), TriangleSource::kStereo);
  return map;
}

TEST(LightIntegrator, ImportanceMatchesTheConvergedDomeWithFewerRays) {
  const RadianceMap map = lamp_room(200.f);
  const MapRadianceField field(map);
  const ObjectScene scene({sphere({0, 0, 0.3}, 0.1, matte_material()), sphere({0.25, 0.1, 0.2}, 0.05, matte_material())});
  const std::vector<IrradianceMethod> uniform(2, IrradianceMethod::kUniformDome);
  const LightIntegrator reference(field, scene, 48, uniform);
  const LightIntegrator importance(field, scene, 4, std::vector<IrradianceMethod>(2, IrradianceMethod::kImportance));
  const LightIntegrator paper(field, scene, 14, uniform);
  EXPECT_GT(importance.bright_patch_count(0), 10u);
  double worst = 0;
  std::size_t importance_rays = 0, paper_rays = 0;
  int points = 0;
  for (const Eigen::Vector3d& d : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0.6, 0.8, 0),
                                   Eigen::Vector3d(0.5, 0.5, 0.7).normalized(), Eigen::Vector3d(-0.3, 0.2, 0.93).normalized()}) {
    const Eigen::Vector3d p = Eigen::Vector3d(0, 0, 0.3) + 0.1 * d;
    const Eigen::Vector3d truth = reference.irradiance(p, d, true);
    const Eigen::Vector3d e = importance.irradiance_by_method(0, p, d, true, &importance_rays);
    paper.irradiance(p, d, true, &paper_rays);
    worst = std::max(worst, std::abs(e.x() - truth.x()) / truth.x());
    ++points;
  }
  // The ν = 48 reference itself resolves the lamp's outline to about 0.3% (its spacing
  // against the panel's angular size); importance adds the coarse dome's error on the
  // dim walls' parallax correction.
  constexpr double kImportanceTolerance = 0.02;
  EXPECT_LT(worst, kImportanceTolerance);
  EXPECT_LT(importance_rays * 4, paper_rays);
}

// A ball 0.15 m from a 0.4 m panel on the wall three times as bright as the room (dim
// light, no bright patch): its side facing the panel sees it over a far larger solid
// angle than the centre does, a parallax importance must trace at the point.
TEST(LightIntegrator, ImportanceCorrectsTheParallaxOfANearPanel) {
  RadianceMap map = box_map(1.f);
  const int base = static_cast<int>(map.vertices.size());
  for (const auto& [y, z] : {std::pair{-0.2, 0.3}, std::pair{0.2, 0.3}, std::pair{0.2, 0.7}, std::pair{-0.2, 0.7}}) {
    map.vertices.emplace_back(1.95, y, z);
    map.vertex_radiance_rgb.push_back(Eigen::Vector3f::Constant(3.f));
  }
  // Wound to face -x, into the room.
  map.triangles.emplace_back(base, base + 2, base + 1);
  map.triangles.emplace_back(base, base + 3, base + 2);
  map.triangle_confidence.resize(map.triangles.size(), 1.f);
  map.triangle_source.resize(map.triangles.size(), TriangleSource::kStereo);
  const MapRadianceField field(map);
  const Eigen::Vector3d centre(1.6, 0, 0.5);
  const ObjectScene scene({sphere(centre, 0.2, matte_material())});
  const LightIntegrator importance(field, scene, 8, {IrradianceMethod::kImportance});
  const LightIntegrator distant(field, scene, 64, {IrradianceMethod::kDistantEnvironment});
  const LightIntegrator reference(field, scene, 64, {IrradianceMethod::kUniformDome});
  EXPECT_EQ(importance.bright_patch_count(0), 0u);
  double worst_importance = 0, worst_distant = 0;
  for (const Eigen::Vector3d& n : {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0.7, 0.7, 0).normalized(),
                                   Eigen::Vector3d(0.6, 0, 0.8)}) {
    const Eigen::Vector3d p = centre + 0.2 * n;
    const double truth = reference.irradiance(p, n, true).x();
    worst_importance = std::max(worst_importance, std::abs(importance.irradiance_by_method(0, p, n, true).x() - truth) / truth);
    worst_distant = std::max(worst_distant, std::abs(distant.irradiance_by_method(0, p, n, true).x() - truth) / truth);
  }
  // The coarse dome at the point traces the panel's parallax: measured within 1.9 %, the
  // ν = 8 dome's spacing (0.15 rad) against the panel's sharp edges.
  constexpr double kParallaxTolerance = 0.03;
  EXPECT_LT(worst_importance, kParallaxTolerance);
  // The centre's view alone is far off there (33 % where the point faces the panel).
  EXPECT_GT(worst_distant, 3 * kParallaxTolerance);
}

TEST(MethodChoice, NoBudgetTakesImportanceAndABudgetPicksTheCheapest) {
  const EnvironmentField field(uniform(1.f));
  // Far apart: neither shadows the other, so SH9 (which has no shadows) is exact too.
  const ObjectScene scene({sphere({0, 0, 0.5}, 0.1, matte_material()), sphere({50, 0, 0.5}, 0.1, shiny_metal_material())});
  RenderOptions options;
  options.dome_frequency = 10;
  const MethodChoice unset = choose_methods(field, scene, options);
  EXPECT_EQ(unset.dome_frequency, 10);
  EXPECT_EQ(unset.methods, std::vector<IrradianceMethod>(2, IrradianceMethod::kImportance));
  // A uniform environment: SH9 is exact for the matte sphere (no ray); for the shiny
  // one importance is exact too and cheapest (a distant field needs no parallax
  // correction, and the other ball, 50 m away, costs a shadow ray or two).
  options.irradiance_rel_error = 0.02;
  const MethodChoice budget = choose_methods(field, scene, options);
  EXPECT_TRUE(budget.met);
  EXPECT_EQ(budget.methods[0], IrradianceMethod::kSh9);
  EXPECT_EQ(budget.methods[1], IrradianceMethod::kImportance);
  EXPECT_LT(budget.rays_per_point[1], 2);
  EXPECT_LE(budget.estimated_rel_error[0], 0.02);
  EXPECT_LE(budget.estimated_rel_error[1], 0.02);
  EXPECT_FALSE(budget.summary.empty());
}

// The budget holds the table's shadow ratio too: the dome's frequency sets its sum.
TEST(MethodChoice, TheBudgetHoldsTheShadowRatioOnTheTable) {
  const RadianceMap map = lamp_room(200.f);
  const MapRadianceField field(map);
  const ObjectScene scene({sphere({0.1, 0.0, 0.1}, 0.1, matte_material())});
  RenderOptions options;
  for (const double budget : {0.05, 0.01}) {
    options.irradiance_rel_error = budget;
    const MethodChoice choice = choose_methods(field, scene, options);
    EXPECT_TRUE(choice.met) << budget;
    EXPECT_GT(choice.table_ratio_error, 0) << budget;  // measured: the ball shadows the table
    EXPECT_LE(choice.table_ratio_error, budget);
    EXPECT_NE(choice.summary.find("table: shadow ratio error"), std::string::npos);
  }
}

TEST(MethodChoice, TheConfiguredMethodWithoutABudget) {
  const EnvironmentField field(uniform(1.f));
  const ObjectScene scene({sphere({0, 0, 0.5}, 0.1, matte_material()), sphere({50, 0, 0.5}, 0.1, shiny_metal_material())});
  RenderOptions options;
  options.dome_frequency = 12;
  options.method = IrradianceMethod::kUniformDome;
  const MethodChoice paper = choose_methods(field, scene, options);
  EXPECT_EQ(paper.dome_frequency, 12);
  EXPECT_EQ(paper.methods, std::vector<IrradianceMethod>(2, IrradianceMethod::kUniformDome));
  // SH9 has no specular lobe: the shiny sphere keeps the uniform dome, and the log says so.
  options.method = IrradianceMethod::kSh9;
  const MethodChoice sh9 = choose_methods(field, scene, options);
  EXPECT_EQ(sh9.methods[0], IrradianceMethod::kSh9);
  EXPECT_EQ(sh9.methods[1], IrradianceMethod::kUniformDome);
  EXPECT_NE(sh9.summary.find("sh9 is for matte objects"), std::string::npos);
  // A budget chooses the method itself, whatever `method` says.
  options.irradiance_rel_error = 0.02;
  EXPECT_TRUE(options.validate().empty());
  RenderOptions unset = options;
  unset.method = RenderOptions{}.method;
  EXPECT_EQ(choose_methods(field, scene, options).methods, choose_methods(field, scene, unset).methods);
}

TEST(PhotometricLink, BoardWhiteOverItsIrradianceGivesTheScale) {
  const TsaiCamera camera = look_at_camera({0, -0.5, 0.5}, {0, 0, 0}, {0, 0, 1}, 300, 320, 240);
  const ResponseLut srgb = ResponseLut::srgb();
  cv::Mat frame(240, 320, CV_8UC3, cv::Scalar(30, 30, 30));
  // The board's outline in the image, white (B, G, R codes) with a few dark dots.
  std::vector<cv::Point> outline;
  for (const auto& [sx, sy] : {std::pair{-1, -1}, std::pair{1, -1}, std::pair{1, 1}, std::pair{-1, 1}}) {
    const Eigen::Vector2d px = camera.project(Eigen::Vector3d(0.1 * sx, 0.1 * sy, 0));
    outline.emplace_back(static_cast<int>(px.x()), static_cast<int>(px.y()));
  }
  cv::fillConvexPoly(frame, outline, cv::Scalar(180, 200, 220));
  const Eigen::Vector2d centre = camera.project(Eigen::Vector3d::Zero());
  cv::circle(frame, cv::Point(static_cast<int>(centre.x()), static_cast<int>(centre.y())), 6, cv::Scalar(10, 10, 10), -1);
  const Eigen::Vector3d e(2, 3, 4);
  const Result<PhotometricLink> link = photometric_link_from_board(frame, srgb, camera, 0.8, BoardIrradiance::uniform({0.1, 0.1}, e));
  ASSERT_TRUE(link.ok()) << link.error().message;
  EXPECT_GT(link->pixels, 1000);
  EXPECT_FLOAT_EQ(link->scale[0], static_cast<float>(srgb.to_linear(220) / (0.8 * 2 / std::numbers::pi)));
  EXPECT_FLOAT_EQ(link->scale[2], static_cast<float>(srgb.to_linear(180) / (0.8 * 4 / std::numbers::pi)));
  // A board outside the image, or no light on it, is bad input.
  EXPECT_FALSE(photometric_link_from_board(frame, srgb, camera, 0.8, BoardIrradiance::uniform({0.1, 0.1}, Eigen::Vector3d::Zero())).ok());
  const TsaiCamera away = look_at_camera({0, -0.5, 0.5}, {0, -1.5, 0.5}, {0, 0, 1}, 300, 320, 240);
  EXPECT_FALSE(photometric_link_from_board(frame, srgb, away, 0.8, BoardIrradiance::uniform({0.1, 0.1}, e)).ok());
}

TEST(Probe, BoxRoomProbeSeesTheWallsAndRoundTrips) {
  const RadianceMap map = box_map(3.f);
  const MapRadianceField field(map);
  const Eigen::Vector3d at(0.5, -0.5, 0.2);
  const ExrImage probe = render_probe(field, at, {.width = 64, .samples_per_axis = 2});
  ASSERT_EQ(probe.bgr.size(), cv::Size(64, 32));
  const ExrPlane* distance = probe.plane("distance_m");
  ASSERT_NE(distance, nullptr);
  double min_value, max_value;
  cv::minMaxLoc(probe.bgr.reshape(1), &min_value, &max_value);
  EXPECT_FLOAT_EQ(static_cast<float>(min_value), 3.f);
  EXPECT_FLOAT_EQ(static_cast<float>(max_value), 3.f);
  // The top row looks (almost) straight up at the ceiling, 1.8 m above: the pixel's
  // rays lean by at most 1/32 of π.
  EXPECT_NEAR(distance->values.at<float>(0, 10), 1.8, 1.8 * (1 / std::cos(std::numbers::pi / 32) - 1) + 1e-4);
  // SH9 of the probe: a uniform environment.
  const Sh9 sh = EnvironmentMap(probe.bgr).sh9();
  EXPECT_NEAR(sh.coefficients[0].x(), 3 * std::sqrt(4 * std::numbers::pi), 1e-4);
  // EXR round trip.
  const auto file = std::filesystem::temp_directory_path() / "omnilux_probe_test.exr";
  ASSERT_TRUE(write_exr(file, probe).ok());
  const Result<ExrImage> back = read_exr(file);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(cv::norm(back->bgr, probe.bgr, cv::NORM_INF), 0);
  ASSERT_NE(back->plane("distance_m"), nullptr);
  EXPECT_EQ(cv::norm(back->plane("distance_m")->values, distance->values, cv::NORM_INF), 0);
  std::filesystem::remove(file);
}

TEST(Probe, MatchesTheEnvironmentItWasRenderedFrom) {
  cv::Mat m(32, 64, CV_32FC3);
  for (int r = 0; r < 32; ++r)
    for (int c = 0; c < 64; ++c) m.at<cv::Vec3f>(r, c) = cv::Vec3f(0.1f * r, 0.05f * c, 1.f);
  const EnvironmentField field{EnvironmentMap(m)};
  const ExrImage probe = render_probe(field, Eigen::Vector3d(1, 2, 3), {.width = 64, .samples_per_axis = 1});
  // One ray per pixel through its centre: the bilinear lookup at a pixel centre is the
  // pixel (columns wrap).
  EXPECT_LT(cv::norm(probe.bgr, m, cv::NORM_INF), 1e-5);
}

TEST(RenderLayers, SphereOnTheTableCoversItsDiscAndCastsAShadow) {
  const EnvironmentField field(sky(1.f, 128));
  const double radius = 0.05;
  const ObjectScene scene({sphere({0, 0, radius}, radius, matte_material())});
  const LightIntegrator integrator(field, scene, 8, {IrradianceMethod::kUniformDome});
  const TsaiCamera camera = look_at_camera({0, -0.6, 0.4}, {0, 0, 0.03}, {0, 0, 1}, 200, 120, 90);
  RenderOptions options;
  options.edge_samples = 4;
  options.threads = 2;
  RenderStats stats;
  const Layers layers = render_layers(integrator, scene, camera, options, &stats);
  layers.check();
  EXPECT_GT(stats.object_pixels, 0u);
  EXPECT_GT(stats.edge_pixels, 0u);
  // Coverage sums to the sphere's projected area: a disc of angular radius
  // asin(r / d) seen from distance d, ≈ π (f r / d)² pixels (the disc is near the
  // image centre, so the pinhole's stretch off-axis is small).
  const double d = (Eigen::Vector3d(0, -0.6, 0.4) - Eigen::Vector3d(0, 0, radius)).norm();
  const double expected = std::numbers::pi * std::pow(200 * std::tan(std::asin(radius / d)), 2);
  EXPECT_NEAR(cv::sum(layers.coverage)[0], expected, 0.05 * expected);
  // Fractional coverage exists only on the rim.
  int partial = 0;
  for (int y = 0; y < layers.coverage.rows; ++y)
    for (int x = 0; x < layers.coverage.cols; ++x) {
      const float c = layers.coverage.at<float>(y, x);
      partial += c > 0 && c < 1;
    }
  EXPECT_GT(partial, 0);
  EXPECT_LT(partial, static_cast<int>(stats.edge_pixels) + 1);
  // The contact point under the sphere is in deep shadow; a far corner of the table is not.
  // Beside the foot, 0.06 m from the sphere's axis: the sphere fills a cone of
  // half-angle asin(0.05 / 0.078) = 40° at 40° elevation, about a quarter of the sky's
  // projected solid angle; a far corner of the table is not shadowed.
  const Eigen::Vector2d beside = camera.project(Eigen::Vector3d(0.06, 0, 0));
  const cv::Vec3f deep = layers.shadow_ratio.at<cv::Vec3f>(static_cast<int>(std::lround(beside.y())),
                                                            static_cast<int>(std::lround(beside.x())));
  EXPECT_LT(deep[1], 0.85f);
  EXPECT_GT(deep[1], 0.5f);
  EXPECT_GT(layers.shadow_ratio.at<cv::Vec3f>(layers.shadow_ratio.rows - 1, 0)[1], 0.97f);
  EXPECT_FALSE(layers.bounds.empty());
}

TEST(RenderLayers, DarkRoomCastsNoShadow) {
  const EnvironmentField field(uniform(0.f));
  const ObjectScene scene({sphere({0, 0, 0.05}, 0.05, matte_material())});
  const LightIntegrator integrator(field, scene, 4, {IrradianceMethod::kUniformDome});
  const TsaiCamera camera = look_at_camera({0, -0.6, 0.4}, {0, 0, 0.03}, {0, 0, 1}, 100, 60, 45);
  const Layers layers = render_layers(integrator, scene, camera, RenderOptions{});
  for (int y = 0; y < layers.shadow_ratio.rows; ++y)
    for (int x = 0; x < layers.shadow_ratio.cols; ++x) {
      const cv::Vec3f s = layers.shadow_ratio.at<cv::Vec3f>(y, x);
      ASSERT_TRUE(std::isfinite(s[0]) && s[0] == 1.f) << x << " " << y;
    }
}

// Lighting that asks the render to stop after `stop_after` shading calls, and counts
// every call: how much work a stop lets through.
class StoppingLighting final : public LayerLighting {
 public:
  StoppingLighting(const LayerLighting& inner, std::stop_source& stop, int stop_after)
      : inner_(inner), stop_(stop), stop_after_(stop_after) {}
  Eigen::Vector3d table_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, std::size_t* rays,
                                   LightSplit* split) const override {
    count();
    return inner_.table_irradiance(p, n, rays, split);
  }
  Eigen::Vector3d blocked_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, std::size_t* rays,
                                     LightSplit* split) const override {
    count();
    return inner_.blocked_irradiance(p, n, rays, split);
  }
  Eigen::Vector3d shade(const ObjectHit& hit, const Eigen::Vector3d& v, std::size_t* rays,
                        LightSplit* split) const override {
    count();
    return inner_.shade(hit, v, rays, split);
  }
  int calls() const { return calls_; }

 private:
  void count() const {
    if (++calls_ == stop_after_) stop_.request_stop();
  }
  const LayerLighting& inner_;
  std::stop_source& stop_;
  int stop_after_;
  mutable std::atomic<int> calls_{0};
};

TEST(RenderLayers, AStopEndsTheRenderWithinARowPerThread) {
  const EnvironmentField field(sky(1.f, 64));
  const ObjectScene scene({sphere({0, 0, 0.05}, 0.05, matte_material())});
  const LightIntegrator integrator(field, scene, 4, {IrradianceMethod::kUniformDome});
  constexpr int kWidth = 160, kHeight = 120;
  const TsaiCamera camera = look_at_camera({0, -0.6, 0.4}, {0, 0, 0.03}, {0, 0, 1}, kWidth, kHeight, 90);
  RenderOptions options;
  options.threads = 2;
  options.edge_samples = 1;
  auto expect_cancelled = [&](const LayerLighting& lighting, const std::stop_token& stop) {
    try {
      (void)render_layers(lighting, scene, camera, options, nullptr, std::nullopt, stop);
      ADD_FAILURE() << "the render ran to its end";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::kCancelled);
    }
  };
  // Stopped before it starts: nothing is shaded.
  std::stop_source before;
  before.request_stop();
  StoppingLighting idle(integrator, before, -1);
  expect_cancelled(idle, before.get_token());
  EXPECT_EQ(idle.calls(), 0);

  // Stopped while shading: each thread finishes the row it is in, one call per pixel at
  // most, and hands out no more rows.
  std::stop_source never;
  StoppingLighting whole(integrator, never, -1);
  (void)render_layers(whole, scene, camera, options, nullptr, std::nullopt, never.get_token());
  // Well before the end, further than the rows in flight from it.
  constexpr int kStopAfter = 600;
  ASSERT_GT(whole.calls(), 2 * (kStopAfter + options.threads * kWidth));
  std::stop_source during;
  StoppingLighting counting(integrator, during, kStopAfter);
  expect_cancelled(counting, during.get_token());
  EXPECT_LE(counting.calls(), kStopAfter + options.threads * kWidth);
}

namespace strip_lamp {

// The box room's ceiling (z = 2) with a tube lamp: a strip 1 m long and 4 cm wide
// (1.2° seen from the table, thinner than the ν = 64 dome's spacing), as a fisheye at
// C1 looking up records it: 256² pixels over 180°, each the mean of 4 × 4 samples.
constexpr float kLampRadiance = 500.f;
constexpr double kHalfLength = 0.5, kHalfWidth = 0.02, kCeiling = 2.0;
const Eigen::Vector3d kC1(0, 0, 0.05);

float ceiling_radiance(const Eigen::Vector3d& origin, const Eigen::Vector3d& d) {
  if (!(d.z() > 0)) return 1.f;
  const Eigen::Vector3d p = origin + (kCeiling - origin.z()) / d.z() * d;
  return std::abs(p.x()) < kHalfLength && std::abs(p.y()) < kHalfWidth ? kLampRadiance : 1.f;
}

RadianceMap map_with_fev1() {
  RadianceMap map = box_map(1.f);
  constexpr int kSide = 256, kSub = 4;
  FisheyeCamera camera(FisheyeIntrinsics::equidistant(kSide, kSide, 180), CameraPose{Eigen::Matrix3d::Identity(), kC1});
  map.fev1_radiance.create(kSide, kSide, CV_32FC3);
  map.fev1_mask.create(kSide, kSide, CV_8UC1);
  for (int y = 0; y < kSide; ++y) {
    for (int x = 0; x < kSide; ++x) {
      double sum = 0;
      int n = 0;
      for (int sy = 0; sy < kSub; ++sy) {
        for (int sx = 0; sx < kSub; ++sx) {
          const auto d = camera.unproject({x - 0.5 + (sx + 0.5) / kSub, y - 0.5 + (sy + 0.5) / kSub});
          if (!d) continue;
          sum += ceiling_radiance(kC1, *d);
          ++n;
        }
      }
      const float v = n > 0 ? static_cast<float>(sum / n) : 0.f;
      map.fev1_radiance.at<cv::Vec3f>(y, x) = cv::Vec3f(v, v, v);
      map.fev1_mask.at<std::uint8_t>(y, x) = n == kSub * kSub ? 255 : 0;
    }
  }
  map.fev1 = camera;
  return map;
}

}  // namespace strip_lamp

namespace board_frame {

constexpr double kAlbedo = 0.8, kDotAlbedo = 0.04;

// The viewport's image of a 20 cm board of dots (a twentieth of the white, on a 2.5 cm
// grid) lit by `e`, its linear values `scale` (R, G, B) times the radiance.
cv::Mat render(const TsaiCamera& camera, const ResponseLut& response, const BoardIrradiance& e,
               const Eigen::Vector3d& scale) {
  cv::Mat frame(camera.intrinsics.height, camera.intrinsics.width, CV_8UC3, cv::Scalar(30, 30, 30));
  for (int y = 0; y < frame.rows; ++y) {
    for (int x = 0; x < frame.cols; ++x) {
      const Ray ray = camera.ray_through_pixel({x, y});
      const Eigen::Vector3d p = ray.at(-ray.origin.z() / ray.direction.z());
      if (std::abs(p.x()) > 0.11 || std::abs(p.y()) > 0.11) continue;
      const bool dot = std::hypot(std::remainder(p.x(), 0.025), std::remainder(p.y(), 0.025)) < 0.006;
      const Eigen::Vector3d linear = scale.cwiseProduct(e.at(p.head<2>())) * (dot ? kDotAlbedo : kAlbedo) / std::numbers::pi;
      for (int c = 0; c < 3; ++c) frame.at<cv::Vec3b>(y, x)[2 - c] = response.encode(static_cast<float>(linear[c]));
    }
  }
  return frame;
}

}  // namespace board_frame

TEST(PhotometricLink, AnUnevenlyLitBoardGivesTheScaleOfEveryPixel) {
  using board_frame::kAlbedo;
  const TsaiCamera camera = look_at_camera({0, -0.5, 0.5}, {0, 0, 0}, {0, 0, 1}, 300, 320, 240);
  const ResponseLut srgb = ResponseLut::srgb();
  // E rises by 40 % from the board's near edge to its far one (a lamp beyond it); the
  // white's radiance follows it.
  BoardIrradiance e;
  e.half_extent_m = {0.1, 0.1};
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i < 3; ++i) e.grid[3 * j + i] = Eigen::Vector3d(2, 3, 4) * (1 + 0.2 * (j - 1));
  }
  const Eigen::Vector3d scale(0.3, 0.25, 0.2);  // R, G, B
  const cv::Mat frame = board_frame::render(camera, srgb, e, scale);
  const Result<PhotometricLink> link = photometric_link_from_board(frame, srgb, camera, kAlbedo, e);
  ASSERT_TRUE(link.ok()) << link.error().message;
  // Half an 8-bit code of sRGB near the white's level (codes 180-230) is 0.4-0.5 % of
  // the linear value; the median over thousands of white pixels is well inside it.
  constexpr double kCodeRounding = 0.005;
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(link->scale[c] / scale[c], 1.0, kCodeRounding) << c;
  EXPECT_GT(link->white_pixels, link->pixels / 2);
  EXPECT_LT(link->white_pixels, link->pixels);
  // The same board taken as lit by its centre's E throughout is off by per cents: the
  // near half covers more pixels.
  const Result<PhotometricLink> flat =
      photometric_link_from_board(frame, srgb, camera, kAlbedo, BoardIrradiance::uniform(e.half_extent_m, e.centre()));
  ASSERT_TRUE(flat.ok());
  EXPECT_GT(std::abs(flat->scale[1] / scale[1] - 1), 4 * kCodeRounding);
  // A board whose white is saturated gives no scale.
  cv::Mat saturated = frame.clone();
  saturated.setTo(cv::Scalar::all(255), saturated > 100);
  EXPECT_FALSE(photometric_link_from_board(saturated, srgb, camera, kAlbedo, e).ok());
}

TEST(PhotometricLink, TheBoardsIrradianceTakesAThinLampFromFev1) {
  using namespace strip_lamp;
  const RadianceMap map = map_with_fev1();
  const MapRadianceField field(map);
  const ObjectScene none({});
  // The map's own converged irradiance: ν = 128 nodes are 0.55° apart, half the strip.
  const LightIntegrator reference(field, none, 128, {});
  const LightIntegrator coarse(field, none, 32, {});
  // The grid is summed with one dome and the centre's threshold and patches.
  const BoardIrradiance board = map_board_irradiance(map, {0.1, 0.1});
  double worst = 0, worst_coarse = 0;
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d p((i - 1) * 0.1, (j - 1) * 0.1, 0);
      const double truth = reference.irradiance(p, Eigen::Vector3d::UnitZ(), false).x();
      worst = std::max(worst, std::abs(board.grid[3 * j + i].x() / truth - 1));
      worst_coarse = std::max(worst_coarse, std::abs(coarse.irradiance(p, Eigen::Vector3d::UnitZ(), false).x() / truth - 1));
    }
  }
  // As for the objects by importance: the margin is the reference's own aliasing.
  constexpr double kAgainstTheReference = 0.01;
  EXPECT_LT(worst, kAgainstTheReference);
  // A ν = 32 dome (what the link used to take) lands on the strip or misses it.
  EXPECT_GT(worst_coarse, 3 * kAgainstTheReference);
}

TEST(PhotometricLink, TheClippedLightsFluxFollowsFromTheRigsSensitivity) {
  using namespace strip_lamp;
  const TsaiCamera camera = look_at_camera({0, -0.5, 0.5}, {0, 0, 0}, {0, 0, 1}, 300, 320, 240);
  const ResponseLut srgb = ResponseLut::srgb();
  const Eigen::Vector2d half(0.1, 0.1);
  const RadianceMap truth = map_with_fev1();
  // The strip saturates FEV1 at a fifth of its radiance: its pixels hold the bound.
  constexpr float kBound = kLampRadiance / 5;
  RadianceMap map = truth;
  map.fev1_radiance = truth.fev1_radiance.clone();
  map.fev1_clipped = cv::Mat::zeros(map.fev1_radiance.size(), CV_8UC1);
  for (int y = 0; y < map.fev1_radiance.rows; ++y) {
    for (int x = 0; x < map.fev1_radiance.cols; ++x) {
      cv::Vec3f& v = map.fev1_radiance.at<cv::Vec3f>(y, x);
      if (v[1] <= kBound) continue;
      v = cv::Vec3f(kBound, kBound, kBound);
      map.fev1_clipped.at<std::uint8_t>(y, x) = 255;
    }
  }
  ASSERT_GT(cv::countNonZero(map.fev1_clipped), 0);
  // The board under the true light, as a rig of known sensitivity sees it.
  const Eigen::Vector3d scale(0.3, 0.25, 0.2);  // R, G, B
  const BoardIrradiance e_true = map_board_irradiance(truth, half);
  const cv::Mat frame = board_frame::render(camera, srgb, e_true, scale);

  const auto [unclipped, clipped] = map_board_irradiance_split(map, half);
  BoardIrradiance at_bound = unclipped;
  for (std::size_t k = 0; k < at_bound.grid.size(); ++k) at_bound.grid[k] += clipped.grid[k];
  // The split is the map's own irradiance; the strip at its bound is a quarter of it.
  const BoardIrradiance e_bound = map_board_irradiance(map, half);
  constexpr double kSumTol = 1e-9;  // relative: one sum against its two parts
  EXPECT_NEAR(at_bound.centre().y() / e_bound.centre().y(), 1, kSumTol);
  EXPECT_GT(clipped.centre().y(), 0.25 * e_bound.centre().y());
  // At the bound the board looks far brighter than the map says: 1.7 times.
  const Result<PhotometricLink> link = photometric_link_from_board(frame, srgb, camera, board_frame::kAlbedo, at_bound);
  ASSERT_TRUE(link.ok()) << link.error().message;
  EXPECT_GT(link->scale[1] / scale[1], 1.6);

  const Eigen::Vector3d f = clipped_flux_factor(*link, scale, unclipped, clipped);
  // One factor for pixels whose truth is 1 to 5 times the bound (the strip's edges are
  // part covered): between the two.
  EXPECT_GT(f.minCoeff(), 1);
  EXPECT_LT(f.maxCoeff(), 5);
  scale_clipped_radiance(map, f);
  const BoardIrradiance e_estimated = map_board_irradiance(map, half);
  // The link's rounding of 8-bit codes (0.5 %, AnUnevenlyLitBoardGivesTheScaleOfEveryPixel)
  // and the one factor for the strip's edge and core spread over the board.
  constexpr double kEstimateTol = 0.02;
  for (std::size_t k = 0; k < e_true.grid.size(); ++k) {
    EXPECT_NEAR(e_estimated.grid[k].y() / e_true.grid[k].y(), 1, kEstimateTol) << k;
    EXPECT_LT(e_bound.grid[k].y() / e_true.grid[k].y(), 0.6) << k;
  }
  // The sensitivity of a link: its scale per µs × gain of the board frame.
  const Eigen::Vector3d sensitivity = link_sensitivity(*link, 2000);
  EXPECT_DOUBLE_EQ(sensitivity.y(), static_cast<double>(link->scale[1]) / 2000);
  EXPECT_EQ(link_sensitivity(*link, 0), Eigen::Vector3d::Zero());  // exposure unknown
}

TEST(LightIntegrator, ImportanceTakesAThinLampsFluxFromFev1sPixels) {
  using namespace strip_lamp;
  const RadianceMap map = map_with_fev1();
  const MapRadianceField field(map);
  const auto patches = field.bright_patches(10.f);
  ASSERT_TRUE(patches.has_value());
  ASSERT_FALSE(patches->empty());
  for (const SurfacePatch& s : *patches) {
    EXPECT_NEAR(s.point.z(), kCeiling, 1e-3);  // traced from C1 to the ceiling
    EXPECT_LT(std::abs(s.point.y()), kHalfWidth + 0.02);
  }
  const ObjectScene scene({sphere({0.2, 0.1, 0.3}, 0.05, matte_material())});
  const LightIntegrator importance(field, scene, 4, {IrradianceMethod::kImportance});
  const LightIntegrator paper(field, scene, 14, {IrradianceMethod::kUniformDome});
  // The map's own converged irradiance: ν = 128 nodes are 0.55° apart, half the strip.
  const LightIntegrator reference(field, scene, 128, {IrradianceMethod::kUniformDome});
  double worst_importance = 0, worst_paper = 0;
  for (const Eigen::Vector3d& d : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(-0.6, -0.3, 0.74).normalized(),
                                   Eigen::Vector3d(0.3, -0.5, 0.81).normalized()}) {
    const Eigen::Vector3d p = Eigen::Vector3d(0.2, 0.1, 0.3) + 0.05 * d;
    const double truth = reference.irradiance(p, d, false).x();
    const double e = importance.irradiance_by_method(0, p, d, false).x();
    worst_importance = std::max(worst_importance, std::abs(e - truth) / truth);
    worst_paper = std::max(worst_paper, std::abs(paper.irradiance(p, d, false).x() - truth) / truth);
  }
  // FEV1's pixels carry the flux the map holds (measured within 0.1 %); the margin is
  // the ν = 128 reference's own aliasing of a strip two nodes wide.
  constexpr double kAgainstTheReference = 0.01;
  EXPECT_LT(worst_importance, kAgainstTheReference);
  // The paper's dome lands on the strip or misses it: tens of per cent.
  EXPECT_GT(worst_paper, 10 * kAgainstTheReference);
}

TEST(LightIntegrator, TheTableByImportanceCastsTheThinLampsShadow) {
  using namespace strip_lamp;
  const RadianceMap map = map_with_fev1();
  const MapRadianceField field(map);
  // A ball 10 cm above the table under the strip: its shadow's umbra and penumbra.
  const ObjectScene scene({sphere({0.1, 0.0, 0.15}, 0.05, matte_material())});
  const LightIntegrator importance(field, scene, 8, {IrradianceMethod::kImportance});
  const LightIntegrator reference(field, scene, 128, {IrradianceMethod::kUniformDome});
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  double worst = 0;
  for (const double y : {0.0, 0.02, 0.04, 0.06}) {
    const Eigen::Vector3d p(0.1, y, 0);
    const Eigen::Vector3d r_ref = shadow_ratio(reference.table_irradiance(p, up), reference.blocked_irradiance(p, up), 0);
    const Eigen::Vector3d r = shadow_ratio(importance.table_irradiance(p, up), importance.blocked_irradiance(p, up), 0);
    worst = std::max(worst, std::abs(r.x() - r_ref.x()));
  }
  // Measured within 0.005 across the umbra (ratio 0.37) and the penumbra; the margin is
  // the ν = 128 reference's own aliasing of the strip, two of its nodes wide.
  constexpr double kRatioTolerance = 0.01;
  EXPECT_LT(worst, kRatioTolerance);
}

TEST(LightIntegrator, AShinySpheresHighlightOfTheThinLampIsItsFev1Flux) {
  using namespace strip_lamp;
  const RadianceMap map = map_with_fev1();
  const MapRadianceField field(map);
  const Eigen::Vector3d centre(0.2, 0.1, 0.3);
  const ObjectScene scene({sphere(centre, 0.05, shiny_metal_material())});
  const LightIntegrator importance(field, scene, 4, {IrradianceMethod::kImportance});
  // ν = 128 nodes are 0.55° apart, against a specular lobe 11° wide (2σ in light space).
  const LightIntegrator reference(field, scene, 128, {IrradianceMethod::kUniformDome});
  const Eigen::Vector3d eye(1.2, 0.1, 0.9);
  double worst = 0;
  int lit = 0;
  // Points whose mirror direction meets the strip, its end, or misses it by a
  // lobe's width: the highlight's peak, its rim and its tail.
  for (const Eigen::Vector3d& target : {Eigen::Vector3d(0.0, 0.0, kCeiling), Eigen::Vector3d(0.3, 0.0, kCeiling),
                                        Eigen::Vector3d(kHalfLength, 0.0, kCeiling),
                                        Eigen::Vector3d(0.2, 0.15, kCeiling), Eigen::Vector3d(-0.3, -0.3, kCeiling)}) {
    const Eigen::Vector3d half = ((target - centre).normalized() + (eye - centre).normalized()).normalized();
    const Eigen::Vector3d aim = centre + 0.05 * half;
    const std::optional<ObjectHit> hit = scene.intersect(Ray{eye, (aim - eye).normalized()});
    ASSERT_TRUE(hit.has_value());
    const Eigen::Vector3d v = (eye - hit->point).normalized();
    const double truth = reference.shade(*hit, v).x();
    const double shaded = importance.shade(*hit, v).x();
    ASSERT_GT(truth, 0);
    worst = std::max(worst, std::abs(shaded - truth) / truth);
    lit += truth > 10 ? 1 : 0;  // the walls alone reflect about 1
  }
  EXPECT_GE(lit, 3);
  // Measured within 0.8 %: the lamp by its FEV1 pixels, the dim rest of the lobe on the
  // ν = 32 dome. The lobe's nodes alone (0.035 rad apart, the strip 0.023 rad wide) were
  // 3-7 % off, the lab's thinner tubes (0.011 rad) much more.
  constexpr double kHighlightTolerance = 0.03;
  EXPECT_LT(worst, kHighlightTolerance);
}

}  // namespace
}  // namespace omnilux
