// omnilux bench render: irradiance, shading and table shadows by every method of the
// light integrator against a converged reference (the near-field uniform dome at
// ν = 64), with the rays each traced and the time it took.
//
// The scene: the synthetic room of sim/synthetic/map_synthetic.h (checkered walls, one
// ceiling lamp 80 times the white walls) as a radiance map (its faces tessellated at
// kBenchMapCellM with the room's radiance at the vertices), the table top at z = 0 and
// three of the paper's test objects on it: a matte sphere, a shiny metal sphere and a
// rough metal dodecahedron. Points: on every object's surface (irradiance with self-
// and mutual shadowing, and Eq. 15 shading towards a viewport camera) and on the table
// around them (the shadow ratio E2/E1 of Eq. 17).
//
// Rows: uniform-dome for ν in {4, 6, 8, 10, 14, 16, 32}; importance, distant-env and
// sh9 at several coarse ν; budget (render.irradiance_rel_error = 0.01, the methods the
// budget picks). Irradiance does not depend on the material, so the sh9 row's
// irradiance is that of every object's points; its shading only the matte object's.
//
// Then the same objects on the simulated lab (--scene, the default lab when absent),
// against the truth (sim/truth_lighting.h): the radiance map is built by the pipeline
// from the sim rig's fisheye brackets at C1 and C2 (Debevec–Malik response, HDR merge,
// map builder), the layers are rendered from it for the rig's true viewport camera (the
// calibration's error is bench calib's) and composited into a background frame with the
// photometric scale of the board link, and each composite is compared with the truth
// composite of the same frame: psnr_object_db, psnr_shadow_db, shadow_ratio_mae
// (render/composite_metrics.h). Rows that take the true scale or the true radiance field
// instead split the error into the photometric link, the map and the dome.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "bench/bench_rig.h"
#include "bench/bracket_map.h"
#include "bench/stages.h"
#include "pipeline/map/radiance_map.h"
#include "render/composite_metrics.h"
#include "render/compositor.h"
#include "render/layer_renderer.h"
#include "render/map_radiance_field.h"
#include "render/method_choice.h"
#include "render/photometric_link.h"
#include "sim/scene_loader.h"
#include "sim/sim_bracket.h"
#include "sim/sim_radiance_field.h"
#include "sim/sim_rig.h"
#include "sim/synthetic/map_synthetic.h"
#include "sim/truth_lighting.h"

namespace omnilux::bench {
namespace {

// The map's grid: fine against the 0.25 m checker and the 0.8 × 0.35 m lamp.
constexpr double kBenchMapCellM = 0.05;
constexpr int kReferenceFrequency = 64;

RadianceMap synthetic_map(const SyntheticRoom& room) {
  RadianceMap map;
  const Eigen::Vector3d lo = room.min_m, hi = room.max_m;
  // Each face as a grid; triangles wound counter-clockwise seen from inside.
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = 0; side < 2; ++side) {
      const int a = (axis + 1) % 3, b = (axis + 2) % 3;
      const int na = std::max(1, static_cast<int>(std::ceil((hi[a] - lo[a]) / kBenchMapCellM)));
      const int nb = std::max(1, static_cast<int>(std::ceil((hi[b] - lo[b]) / kBenchMapCellM)));
      const int base = static_cast<int>(map.vertices.size());
      for (int j = 0; j <= nb; ++j) {
        for (int i = 0; i <= na; ++i) {
          Eigen::Vector3d p;
          p[axis] = side ? hi[axis] : lo[axis];
          p[a] = lo[a] + (hi[a] - lo[a]) * i / na;
          p[b] = lo[b] + (hi[b] - lo[b]) * j / nb;
          map.vertices.push_back(p);
          const cv::Vec3f bgr = room.radiance_at(p);
          map.vertex_radiance_rgb.emplace_back(bgr[2], bgr[1], bgr[0]);
        }
      }
      for (int j = 0; j < nb; ++j) {
        for (int i = 0; i < na; ++i) {
          const int v00 = base + j * (na + 1) + i, v10 = v00 + 1, v01 = v00 + na + 1, v11 = v01 + 1;
          // (a, b, axis) is right-handed: the grid's normal is +axis; inside the room it
          // must point to +axis on the low face and -axis on the high one.
          if (side == 0) {
            map.triangles.emplace_back(v00, v10, v11);
            map.triangles.emplace_back(v00, v11, v01);
          } else {
            map.triangles.emplace_back(v00, v11, v10);
            map.triangles.emplace_back(v00, v01, v11);
          }
        }
      }
    }
  }
  map.triangle_confidence.assign(map.triangles.size(), 1.f);
  map.triangle_source.assign(map.triangles.size(), TriangleSource::kStereo);
  map.ground_height_m = lo.z();
  return map;
}

std::vector<VirtualObject> bench_objects(bool all_matte) { return build_objects(paper_test_objects(all_matte)); }

struct SurfacePoint {
  ObjectHit hit;
  Eigen::Vector3d view;  // towards the viewport camera
};

const Eigen::Vector3d kCamera(0.0, -0.6, 0.4);

std::vector<SurfacePoint> surface_points(const ObjectScene& scene, int per_object) {
  std::vector<SurfacePoint> points;
  const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
  for (std::size_t k = 0; k < scene.objects().size(); ++k) {
    const BoundingSphere& s = scene.bounds(k);
    for (int i = 0; i < per_object; ++i) {
      const double z = 1 - 2 * (i + 0.5) / per_object, r = std::sqrt(1 - z * z);
      const Eigen::Vector3d d(r * std::cos(golden * i), r * std::sin(golden * i), z);
      const auto hit = scene.intersect(Ray{s.centre + 3 * s.radius * d, -d});
      if (!hit || hit->object != k || hit->point.z() < 1e-3) continue;  // the foot, on the table
      const Eigen::Vector3d view = (kCamera - hit->point).normalized();
      points.push_back({*hit, view});
    }
  }
  return points;
}

std::vector<Eigen::Vector3d> table_points(const ObjectScene& scene, int per_object) {
  std::vector<Eigen::Vector3d> points;
  for (std::size_t k = 0; k < scene.objects().size(); ++k) {
    const BoundingSphere& s = scene.bounds(k);
    for (int i = 0; i < per_object; ++i) {
      const double angle = 2 * std::numbers::pi * i / per_object * 3.7;
      const double rho = s.radius * (1.05 + 3.0 * (i + 0.5) / per_object);
      const Eigen::Vector3d p(s.centre.x() + rho * std::cos(angle), s.centre.y() + rho * std::sin(angle), 0);
      bool inside = false;  // not under an object's foot
      for (std::size_t j = 0; j < scene.objects().size(); ++j) {
        inside |= (p - Eigen::Vector3d(scene.bounds(j).centre.x(), scene.bounds(j).centre.y(), 0)).norm() <
                  0.9 * scene.bounds(j).radius;
      }
      if (!inside) points.push_back(p);
    }
  }
  return points;
}

double rel(const Eigen::Vector3d& e, const Eigen::Vector3d& ref) {
  const double s = ref.maxCoeff();
  return s > 0 ? (e - ref).cwiseAbs().maxCoeff() / s : 0;
}

struct Truth {
  std::vector<Eigen::Vector3d> irradiance, shading;
  std::vector<Eigen::Vector3d> ratio;
};

struct Measured {
  double time_ms = 0;
  double rays_per_point = 0;
  double irradiance_rel_mean = 0, irradiance_rel_max = 0;
  double shading_rel_mean = 0;
  double shadow_ratio_mae = -1;  // < 0: not measured
  double shading_time_ms = 0;
  double table_time_ms = 0;
};

Measured evaluate(const LightIntegrator& integrator, const std::vector<SurfacePoint>& points,
                  const std::vector<Eigen::Vector3d>& table, const Truth& truth, int repeats, bool with_table,
                  const std::vector<bool>& shade_mask) {
  Measured m;
  std::vector<Eigen::Vector3d> e(points.size());
  std::size_t rays = 0;
  m.time_ms = median_time_ms(repeats, [&] {
    rays = 0;
    for (std::size_t i = 0; i < points.size(); ++i) {
      e[i] = integrator.irradiance_by_method(points[i].hit.object, points[i].hit.point, points[i].hit.normal, true, &rays);
    }
  });
  m.rays_per_point = static_cast<double>(rays) / points.size();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const double r = rel(e[i], truth.irradiance[i]);
    m.irradiance_rel_mean += r / points.size();
    m.irradiance_rel_max = std::max(m.irradiance_rel_max, r);
  }
  std::vector<Eigen::Vector3d> s(points.size());
  m.shading_time_ms = median_time_ms(std::max(1, repeats / 2), [&] {
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (shade_mask[i]) s[i] = integrator.shade(points[i].hit, points[i].view);
    }
  });
  int shaded = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!shade_mask[i]) continue;
    m.shading_rel_mean += rel(s[i], truth.shading[i]);
    ++shaded;
  }
  if (shaded) m.shading_rel_mean /= shaded;
  if (with_table) {
    std::vector<Eigen::Vector3d> ratio(table.size());
    m.table_time_ms = median_time_ms(std::max(1, repeats / 2), [&] {
      for (std::size_t i = 0; i < table.size(); ++i) {
        const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
        ratio[i] = shadow_ratio(integrator.table_irradiance(table[i], n), integrator.blocked_irradiance(table[i], n), 0);
      }
    });
    m.shadow_ratio_mae = 0;
    for (std::size_t i = 0; i < table.size(); ++i) {
      m.shadow_ratio_mae += (ratio[i] - truth.ratio[i]).cwiseAbs().mean() / table.size();
    }
  }
  return m;
}

Row make_row(const std::string& method, nlohmann::json params, const Measured& m) {
  params["rays_per_point"] = m.rays_per_point;
  params["shading_time_ms"] = m.shading_time_ms;
  nlohmann::json error = {{"irradiance_rel_mean", m.irradiance_rel_mean},
                          {"irradiance_rel_max", m.irradiance_rel_max},
                          {"shading_rel_mean", m.shading_rel_mean}};
  if (m.shadow_ratio_mae >= 0) {
    error["shadow_ratio_mae"] = m.shadow_ratio_mae;
    params["table_time_ms"] = m.table_time_ms;
  }
  return {method, params, m.time_ms, error};
}

// The sim rig's images per side, against the scene's: the viewport at 640 x 480 keeps a
// truth render of the three objects within a minute on two cores.
constexpr double kSimScale = 0.5;
constexpr double kSimQuickScale = 0.25;

// The pixels one object covers (in the truth or the tested layers) within the image of
// its bounding sphere: the bench's objects stand apart on the table, so each object's
// own PSNR tells which of them the error is.
cv::Mat object_image_mask(const TsaiCamera& viewport, const BoundingSphere& bounds, const Layers& truth,
                          const Layers& tested) {
  const Eigen::Vector2d centre = viewport.project(bounds.centre);
  double radius_px = 0;
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {-1.0, 1.0}) {
      const Eigen::Vector3d edge = bounds.centre + sign * bounds.radius * Eigen::Vector3d::Unit(axis);
      radius_px = std::max(radius_px, (viewport.project(edge) - centre).norm());
    }
  }
  cv::Mat mask(truth.size(), CV_8UC1, cv::Scalar(0));
  cv::circle(mask, cv::Point(static_cast<int>(std::lround(centre.x())), static_cast<int>(std::lround(centre.y()))),
             static_cast<int>(std::ceil(radius_px)) + 1, cv::Scalar(255), cv::FILLED);
  const cv::Mat covered = (truth.coverage > 0) | (tested.coverage > 0);
  return mask & covered;
}

// The radiance map the pipeline builds from the rig's brackets at C1 and C2.
RadianceMap sim_map(const SimRig& rig) {
  MapOptions options;
  options.ground_height_m = rig.options().room.min_m[2];  // the floor
  return map_from_brackets(sim_bracket_frames(rig, "C1"), rig.fisheye_camera("C1"), sim_bracket_frames(rig, "C2"),
                           rig.fisheye_camera("C2"), options);
}

void add_sim_truth_rows(Report& report, const Options& options) {
  SceneOptions scene = options.scene_file.empty() ? builtin_lab_scene() : load_scene(options.scene_file).value();
  scene = scaled_scene(std::move(scene), options.quick ? kSimQuickScale : kSimScale);
  const SimRig rig(scene);
  const TsaiCamera& viewport = rig.viewport_camera();
  const ViewportSimOptions& v = scene.viewport;
  const ResponseLut response = ResponseLut::srgb();
  // The live frame and the board at the exposures the rig takes them at.
  const double live_us = sim_live_exposure_us(rig), board_us = sim_calibration_exposure(rig).exposure_us;
  const cv::Mat frame = rig.viewport_frame(1, {live_us, v.gain}, false, PixelFormat::kBgr8);
  RenderOptions render;

  const auto map_start = std::chrono::steady_clock::now();
  const RadianceMap map = sim_map(rig);
  const double map_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - map_start).count();
  const BoardOptions& board = scene.board.board;
  const Eigen::Vector2d half = board_half_extent_m(board);
  PhotometricLink link =
      photometric_link_from_board(rig.viewport_frame(0, {board_us, v.gain}, true, PixelFormat::kBgr8), response,
                                  viewport, board.albedo, map_board_irradiance(map, half))
          .value();
  for (float& c : link.scale) c = static_cast<float>(c * live_us / board_us);

  TruthOptions truth_options;
  truth_options.viewport_exposure_us = live_us;
  const TruthRender truth = render_truth_layers(rig.scene(), viewport, bench_objects(false), render, truth_options);
  cv::Mat truth_composite;
  Compositor(truth.layers, response).composite(frame, truth_composite);
  const nlohmann::json common = {{"scene", scene.name}, {"viewport_px", std::to_string(v.width) + "x" + std::to_string(v.height)}};
  {
    nlohmann::json params = common;
    params["emitter_samples"] = TruthLighting(rig.scene(), ObjectScene(bench_objects(false))).emitter_samples();
    params["reflected_nu"] = TruthOptions{}.reflected_frequency;
    params["object_pixels"] = truth.stats.object_pixels;
    report.add({"sim-truth", params, truth.stats.seconds * 1e3, nlohmann::json::object()});
    nlohmann::json map_params = common;
    map_params["points"] = map.stats.points;
    report.add({"sim-map-build", map_params, map_ms, nlohmann::json::object()});
  }
  const std::array<float, 3> true_scale = sim_viewport_scale(scene, live_us);

  // One row: layers from `lighting`, composited with `scale`, measured against the truth.
  auto measure = [&](const std::string& method, nlohmann::json params, const LayerLighting& lighting,
                     const ObjectScene& objects, const std::array<float, 3>& scale) {
    RenderStats stats;
    Layers layers = render_layers(lighting, objects, viewport, render, &stats);
    layers.photometric_scale = scale;
    cv::Mat composite;
    Compositor(layers, response).composite(frame, composite);
    const CompositeMetrics m = compare_composites(truth.layers, truth_composite, layers, composite);
    params.update(common);
    params["object_pixels"] = m.object_pixels;
    params["shadow_pixels"] = m.shadow_pixels;
    params["rays"] = stats.rays;
    nlohmann::json error = {{"psnr_object_db", m.psnr_object_db},
                            {"psnr_shadow_db", m.psnr_shadow_db},
                            {"shadow_ratio_mae", m.shadow_ratio_mae}};
    for (std::size_t k = 0; k < objects.objects().size(); ++k) {
      const cv::Mat mask = object_image_mask(viewport, objects.bounds(k), truth.layers, layers);
      error["psnr_" + objects.objects()[k].name + "_db"] = masked_psnr_db(truth_composite, composite, mask, composite_peak(truth_composite));
    }
    report.add({method, params, stats.seconds * 1e3, error});
  };
  const ObjectScene objects(bench_objects(false));
  const std::size_t count = objects.objects().size();
  // The objects' undersides see the table in the frame, through the link.
  const TableOptions& t = scene.table;
  const std::array<double, 4> table_extent = {t.center_m[0] - t.size_m[0] / 2, t.center_m[1] - t.size_m[1] / 2,
                                              t.center_m[0] + t.size_m[0] / 2, t.center_m[1] + t.size_m[1] / 2};
  const MapRadianceField map_field(map, table_patch_from_frame(frame, response, link.scale, viewport, table_extent));
  // The map's radiance is in the recovered response's relative units (anchored at
  // mid-range): only the board link relates it to the viewport, so every map row uses it.
  auto map_rows = [&](IrradianceMethod method, int nu) {
    const LightIntegrator integrator(map_field, objects, nu, std::vector<IrradianceMethod>(count, method));
    measure("sim-map/" + std::string(method_name(method)), {{"nu", nu}, {"scale", "board link"}}, integrator, objects,
            link.scale);
  };
  for (int nu : options.quick ? std::vector<int>{14} : std::vector<int>{8, 14, 20, 32}) {
    map_rows(IrradianceMethod::kUniformDome, nu);
  }
  // Importance's bright part is the map's own pixels at any ν; the dome only sums the dim
  // rest, so a coarse one is the cheap row and ν = 14 the paper's.
  for (int nu : options.quick ? std::vector<int>{3, 14} : std::vector<int>{3, 8, 14}) {
    map_rows(IrradianceMethod::kImportance, nu);
  }
  {
    RenderOptions budget;
    budget.irradiance_rel_error = 0.01;
    const MethodChoice choice = choose_methods(map_field, objects, budget);
    const LightIntegrator integrator(map_field, objects, choice.dome_frequency, choice.methods);
    measure("sim-map/budget", {{"nu", choice.dome_frequency}, {"scale", "board link"}, {"methods", choice.summary}},
            integrator, objects, link.scale);
  }
  // The true field through the same integrator: what the dome alone costs.
  const SimRadianceField true_field(rig.scene());
  for (int nu : options.quick ? std::vector<int>{14} : std::vector<int>{14, 32}) {
    const LightIntegrator integrator(true_field, objects, nu,
                                     std::vector<IrradianceMethod>(count, IrradianceMethod::kUniformDome));
    measure("sim-field/uniform-dome", {{"nu", nu}, {"scale", "true"}}, integrator, objects, true_scale);
  }
  // ... and by importance: beside sim-map/importance, what the map itself costs on the
  // objects. (The true field has no bright patches: the table is lit by the ν dome.)
  {
    const int nu = 14;
    const LightIntegrator integrator(true_field, objects, nu,
                                     std::vector<IrradianceMethod>(count, IrradianceMethod::kImportance));
    measure("sim-field/importance", {{"nu", nu}, {"scale", "true"}}, integrator, objects, true_scale);
  }
}

}  // namespace

Report run_render_bench(const Options& options) {
  Report report("render");
  report.set_plot_error("irradiance_rel_mean");
  const int repeats = options.repeats > 0 ? options.repeats : (options.quick ? 1 : 3);
  const SyntheticRoom room;
  const RadianceMap map = synthetic_map(room);
  const MapRadianceField field(map);
  const ObjectScene scene(bench_objects(false));
  const ObjectScene matte_scene(bench_objects(true));
  const std::vector<SurfacePoint> points = surface_points(scene, options.quick ? 16 : 48);
  const std::vector<Eigen::Vector3d> table = table_points(scene, options.quick ? 8 : 24);
  std::vector<bool> shade_all(points.size(), true), shade_matte(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    shade_all[i] = points[i].hit.normal.dot(points[i].view) > 0.1;  // seen by the camera
    shade_matte[i] = shade_all[i] && points[i].hit.object == 0;
  }

  const std::size_t count = scene.objects().size();
  Truth truth;
  {
    const LightIntegrator reference(field, scene, kReferenceFrequency,
                                    std::vector<IrradianceMethod>(count, IrradianceMethod::kUniformDome));
    for (const SurfacePoint& p : points) {
      truth.irradiance.push_back(reference.irradiance(p.hit.point, p.hit.normal, true));
      truth.shading.push_back(reference.shade(p.hit, p.view));
    }
    for (const Eigen::Vector3d& p : table) {
      const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
      truth.ratio.push_back(shadow_ratio(reference.irradiance(p, n, false), reference.blocked_irradiance(p, n), 0));
    }
  }
  const nlohmann::json common = {{"points", points.size()}, {"table_points", table.size()},
                                 {"reference_nu", kReferenceFrequency}};
  auto params_for = [&](int nu) {
    nlohmann::json p = common;
    p["nu"] = nu;
    p["dome_nodes"] = GeodesicDome::node_count(nu);
    return p;
  };
  auto run = [&](IrradianceMethod method, int nu) {
    const bool sh9 = method == IrradianceMethod::kSh9;
    const ObjectScene& s = sh9 ? matte_scene : scene;
    const LightIntegrator integrator(field, s, nu, std::vector<IrradianceMethod>(count, method));
    const bool table_too = method == IrradianceMethod::kUniformDome || method == IrradianceMethod::kImportance;
    const Measured m = evaluate(integrator, points, table, truth, repeats, table_too, sh9 ? shade_matte : shade_all);
    nlohmann::json params = params_for(nu);
    if (method == IrradianceMethod::kImportance) {
      std::size_t bright = 0;
      for (std::size_t k = 0; k < count; ++k) bright += integrator.bright_patch_count(k);
      params["bright_nu"] = kImportanceBrightFrequency;
      params["dim_nu"] = kImportanceDimFrequency;
      params["bright_patches_per_object"] = static_cast<double>(bright) / count;
    }
    if (sh9) params["shading_points"] = "matte object only";
    report.add(make_row(std::string(method_name(method)), params, m));
  };
  const std::vector<int> uniform_nus = options.quick ? std::vector<int>{4, 8, 14} : std::vector<int>{4, 6, 8, 10, 14, 16, 32};
  for (int nu : uniform_nus) run(IrradianceMethod::kUniformDome, nu);
  for (int nu : options.quick ? std::vector<int>{3, 6} : std::vector<int>{2, 3, 4, 6}) run(IrradianceMethod::kImportance, nu);
  for (int nu : options.quick ? std::vector<int>{8} : std::vector<int>{6, 14, 32}) run(IrradianceMethod::kDistantEnvironment, nu);
  for (int nu : options.quick ? std::vector<int>{8} : std::vector<int>{8, 32}) run(IrradianceMethod::kSh9, nu);

  // The budget: what choose_methods picks for 1%, evaluated the same way.
  RenderOptions render;
  render.irradiance_rel_error = 0.01;
  const auto start = std::chrono::steady_clock::now();
  const MethodChoice choice = choose_methods(field, scene, render);
  const double choice_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  const LightIntegrator chosen(field, scene, choice.dome_frequency, choice.methods);
  const Measured m = evaluate(chosen, points, table, truth, repeats, true, shade_all);
  nlohmann::json params = params_for(choice.dome_frequency);
  params["irradiance_rel_error_budget"] = render.irradiance_rel_error;
  params["choice_ms"] = choice_ms;
  params["budget_met"] = choice.met;
  for (std::size_t k = 0; k < count; ++k) {
    params["methods"][scene.objects()[k].name] = method_name(choice.methods[k]);
    params["estimated_rel_error"][scene.objects()[k].name] = choice.estimated_rel_error[k];
  }
  report.add(make_row("budget", params, m));
  add_sim_truth_rows(report, options);
  return report;
}

}  // namespace omnilux::bench
