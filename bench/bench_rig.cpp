#include "bench/bench_rig.h"

#include "render/torrance_sparrow.h"

namespace omnilux::bench {

namespace {

ObjectOptions object(std::string name, Primitive primitive, std::array<double, 3> position_m,
                     std::array<double, 3> rotation_deg, double scale_m, Material material) {
  ObjectOptions o;
  o.name = std::move(name);
  o.primitive = primitive;
  o.position_m = position_m;
  o.rotation_deg = rotation_deg;
  o.scale_m = scale_m;
  o.material = material;
  return o;
}

}  // namespace

std::vector<ObjectOptions> paper_test_objects(bool all_matte) {
  std::vector<ObjectOptions> options = {
      object("matte-sphere", Primitive::kSphere, {0, 0, 0.05}, {0, 0, 0}, 0.05, matte_material()),
      object("shiny-sphere", Primitive::kSphere, {0.13, 0.04, 0.04}, {0, 0, 0}, 0.04, shiny_metal_material()),
      object("rough-dodecahedron", Primitive::kDodecahedron, {-0.12, 0.06, 0.045}, {0, 0, 20}, 0.045,
             rough_metal_material()),
  };
  if (all_matte) {
    for (auto& o : options) o.material = matte_material();
  }
  return options;
}

std::vector<ObjectOptions> lab_test_objects() {
  return {object("shiny-sphere", Primitive::kSphere, {-0.06, 0.0, 0.04}, {0, 0, 0}, 0.04,
                 {{0.05, 0.05, 0.05}, {0.9, 0.9, 0.9}, 0.05}),
          object("matte-cube", Primitive::kCube, {0.07, 0.02, 0.03}, {0, 0, 30}, 0.03,
                 {{0.7, 0.25, 0.2}, {0, 0, 0}, 0.3})};
}

RigConfig replay_rig(const SceneOptions& scene, const std::filesystem::path& recording,
                     const std::filesystem::path& state_dir, std::vector<ObjectOptions> objects) {
  RigConfig config;
  config.daemon.state_dir = state_dir.string();
  config.daemon.http_listen.clear();
  config.daemon.log_level = "warn";

  // A camera of the recording, as the simulator named and sized it.
  auto replayed = [&](const auto& sim, CameraRole role) {
    CameraOptions c;
    c.name = sim.name;
    c.role = role;
    c.driver = DriverKind::kReplay;
    c.device = recording.string();
    c.pixel_format = sim.pixel_format;
    c.width = sim.width;
    c.height = sim.height;
    return c;
  };
  CameraOptions viewport = replayed(scene.viewport, CameraRole::kViewport);
  viewport.frame_rate_hz = scene.viewport.frame_rate_hz;
  viewport.replay.loop = true;
  config.cameras.push_back(viewport);
  CameraOptions fisheye = replayed(scene.fisheye, CameraRole::kFisheye);
  fisheye.exposures_us = scene.fisheye.exposures_us;
  fisheye.positions = scene.fisheye.positions;
  config.cameras.push_back(fisheye);

  config.board = scene.board.board;
  config.map.ground_height_m = scene.room.min_m[2];
  const TableOptions& t = scene.table;
  config.render.table_extent_m = {t.center_m[0] - t.size_m[0] / 2, t.center_m[1] - t.size_m[1] / 2,
                                  t.center_m[0] + t.size_m[0] / 2, t.center_m[1] + t.size_m[1] / 2};
  config.objects = std::move(objects);
  return config;
}

}  // namespace omnilux::bench
