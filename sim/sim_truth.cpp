#include "sim/sim_truth.h"

#include <algorithm>
#include <numbers>

#include "pipeline/calibration/tsai_camera.h"
#include "sim/sensor.h"
#include "sim/sim_bracket.h"

namespace omnilux {
namespace {

using nlohmann::json;

json vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }
json vec(const Eigen::Vector2d& v) { return json::array({v.x(), v.y()}); }
json mat(const Eigen::Matrix3d& m) {
  json rows = json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return rows;
}

json sensor_json(const SensorOptions& s) {
  return {{"response",
           {{"curve", sensor_curve_name(s.response.curve)},
            {"gamma", s.response.gamma},
            {"s_strength", s.response.s_strength},
            {"black_level", s.response.black_level},
            {"table", response_table(s.response)}}},
          {"bit_depth", s.bit_depth},
          {"sensitivity", s.sensitivity},
          {"full_well_e", s.full_well_e},
          {"read_noise_e", s.read_noise_e},
          {"noise", s.noise},
          {"signal",
           "x = radiance * lens_factor * exposure_us * 1e-6 * gain * sensitivity, 1 = full scale; "
           "code = round(response(clamp(x + noise, 0, 1)) * (2^bit_depth - 1))"}};
}

// Median over the walls' lightmap cells of the light they reflect (green channel).
double median_wall_radiance(const SimScene& scene) {
  std::vector<double> values;
  for (const Panel& p : scene.panels()) {
    if (p.name.rfind("wall_", 0) != 0 || p.irradiance.empty()) continue;
    for (int r = 0; r < p.irradiance.rows; ++r) {
      for (int c = 0; c < p.irradiance.cols; ++c) {
        values.push_back(p.reflected((c + 0.5) / p.irradiance.cols, 1 - (r + 0.5) / p.irradiance.rows).y());
      }
    }
  }
  if (values.empty()) return 0;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

}  // namespace

json response_table(const ResponseOptions& response) {
  json table = json::array();
  for (int k = 0; k <= 255; ++k) table.push_back({k / 255.0, invert_response(response, k / 255.0)});
  return table;
}

json sim_truth_json(const SimRig& rig, std::optional<double> state_live_exposure_us) {
  const SceneOptions& o = rig.options();
  const SimScene& scene = rig.scene();
  json j;
  j["version"] = kSimTruthVersion;
  j["scene"] = {{"name", o.name}, {"description", o.description}, {"seed", o.seed}};
  j["conventions"] = {
      {"world", "the board frame: the table top is z = 0, the centre of the board the origin, metres"},
      {"radiance", "linear RGB in scene units; every surface is a Lambertian emitter"},
      {"images", "EXR channels R, G, B; pixel centres at integer coordinates, row 0 at the top"}};

  const TsaiCamera& v = rig.viewport_camera();
  json viewport = tsai_camera_to_json(v);
  viewport["name"] = o.viewport.name;
  viewport["position_m"] = vec(v.centre());
  viewport["look_at_m"] = o.viewport.look_at_m;
  viewport["pixel_format"] = pixel_format_name(o.viewport.pixel_format);
  // Of the live frames (0 in the scene: auto-exposed).
  viewport["exposure_us"] = state_live_exposure_us ? *state_live_exposure_us : sim_live_exposure_us(rig);
  viewport["gain"] = o.viewport.gain;
  viewport["sensor"] = sensor_json(o.viewport.sensor);
  viewport["radiance_files"] = {{"background", "viewport_background.exr"}};
  if (!state_live_exposure_us) viewport["radiance_files"]["calibration"] = "viewport_calibration.exr";
  j["viewport"] = viewport;

  json fisheye;
  fisheye["name"] = o.fisheye.name;
  fisheye["pixel_format"] = pixel_format_name(o.fisheye.pixel_format);
  fisheye["model"] = "equidistant: r = f_px * theta_d, theta_d = theta * (1 + k1 theta^2 + k2 theta^4 + ...)";
  fisheye["fov_deg"] = o.fisheye.fov_deg;
  fisheye["falloff"] = "sato1999: sqrt(1 + theta^2) * cos(theta) (the paper's Eq. 12), times the vignetting";
  fisheye["vignetting"] = o.fisheye.vignetting;
  fisheye["vignetting_model"] = "1 + a1 rho^2 + a2 rho^4 + ..., rho = theta / (fov / 2)";
  fisheye["exposures_us"] = o.fisheye.exposures_us;  // empty: planned (the manifest has each bracket)
  fisheye["exposure_limits_us"] = {o.fisheye.min_exposure_us, o.fisheye.max_exposure_us};
  fisheye["gain"] = o.fisheye.gain;
  fisheye["sensor"] = sensor_json(o.fisheye.sensor);
  json positions = json::array();
  for (const std::string& tag : rig.position_tags()) {
    const FisheyeCamera& camera = rig.fisheye_camera(tag);
    const FisheyeIntrinsics& k = camera.intrinsics();
    fisheye["intrinsics"] = {{"width", k.width}, {"height", k.height}, {"f_px", k.f_px},
                             {"cx", k.cx},       {"cy", k.cy},         {"distortion", k.distortion}};
    const auto it = std::find_if(o.fisheye.positions.begin(), o.fisheye.positions.end(),
                                 [&](const CapturePosition& p) { return p.tag == tag; });
    positions.push_back({{"tag", tag},
                         {"position_m", vec(camera.pose().position_m)},
                         {"rotation_deg", it->rotation_deg},
                         {"world_from_camera", mat(camera.pose().world_from_camera)},
                         {"radiance_file", "fisheye_" + tag + ".exr"}});
  }
  fisheye["positions"] = positions;
  j["fisheye"] = fisheye;

  json emitters = json::array();
  for (const EmitterTruth& e : scene.emitters()) {
    json corners = json::array();
    for (const Eigen::Vector3d& c : e.corners) corners.push_back(vec(c));
    emitters.push_back({{"name", e.name},
                        {"kind", e.kind},
                        {"corners_m", corners},
                        {"normal", vec(e.normal)},
                        {"radiance", vec(e.radiance)}});
  }
  j["emitters"] = emitters;

  const BoardOptions& b = o.board.board;
  json features = json::array(), pixels = json::array();
  for (const Eigen::Vector3d& f : scene.board().features()) {
    features.push_back(vec(f));
    pixels.push_back(vec(Eigen::Vector2d(v.project(f))));
  }
  j["board"] = {{"rows", b.rows},
                {"cols", b.cols},
                {"pitch_m", b.pitch_m},
                {"dot_diameter_m", b.dot_diameter_m},
                {"order", "row-major; feature (r, c) at x = (c - (cols-1)/2) pitch, y = ((rows-1)/2 - r) pitch"},
                {"half_size_m", vec(scene.board().half_size())},
                {"features_m", features},
                {"viewport_px", pixels}};

  const Panel& top = scene.table_top();
  j["table"] = {{"min_m", vec(Eigen::Vector2d(top.origin.head<2>()))},
                {"max_m", vec(Eigen::Vector2d((top.origin + top.edge_u + top.edge_v).head<2>()))},
                {"irradiance_file", "table_irradiance.exr"},
                {"radiance", "albedo(x, y) * E(x, y) / pi"}};
  const RoomOptions& r = o.room;
  j["room"] = {{"min_m", r.min_m},
               {"max_m", {r.min_m[0] + r.size_m[0], r.min_m[1] + r.size_m[1], r.min_m[2] + r.size_m[2]}},
               {"floor_z_m", r.min_m[2]}};
  const double wall = median_wall_radiance(scene);
  double lamp = 0;
  for (const LampOptions& l : o.lamps) lamp = std::max(lamp, l.radiance[1]);
  j["lighting"] = {{"cells", scene.bake_stats().cells},
                   {"rays", scene.bake_stats().rays},
                   {"median_wall_radiance", wall},
                   {"brightest_lamp_to_median_wall", wall > 0 ? lamp / wall : 0.0}};
  return j;
}

std::vector<TruthImage> sim_truth_images(const SimRig& rig, bool calibration) {
  std::vector<TruthImage> images;
  images.push_back({"viewport_background.exr", "true radiance of the viewport's background frames",
                    {rig.viewport_radiance(false).clone(), {}}});
  if (calibration) {
    images.push_back({"viewport_calibration.exr", "true radiance of the viewport's calibration frame",
                      {rig.viewport_radiance(true).clone(), {}}});
  }
  for (const std::string& tag : rig.position_tags()) {
    ExrImage image{rig.fisheye_radiance(tag).clone(), {{"lens_factor", rig.fisheye_factor(tag).clone()}}};
    images.push_back({"fisheye_" + tag + ".exr",
                      "true radiance seen by the fisheye at " + tag + ", before the lens; plane lens_factor",
                      std::move(image)});
  }
  images.push_back({"table_irradiance.exr", "irradiance on the table top, row 0 at max y",
                    {rig.scene().table_top().irradiance.clone(), {}}});
  return images;
}

}  // namespace omnilux
