// omnilux bench scenes: the hard-case matrix. Every scene file of config/scenes/ (or
// the one --scene names) through the whole pipeline as the daemon runs it: the
// simulator records the rig (the calibration frame, background frames, the fisheye's
// brackets at every capture position) into a temporary folder, and the daemon replays
// it — calibration from the board, HDR merge, the radiance map, the photometric link,
// the layers — with three of the paper's test objects on the table.
//
// Two rows per scene, method = the scene's name:
//   params.stage = "map"        room_size_rel, lamp_corner_rel, table_irradiance_rel
//                               (bench/map_accuracy.h; the map's radiance put in the
//                               scene's units by the median ratio of the true radiance
//                               to FEV1's, the fisheye's photometric calibration)
//   params.stage = "composite"  psnr_object_db, psnr_shadow_db, shadow_ratio_mae of a
//                               background frame composited with the daemon's layers
//                               against the same frame composited with the layers of the
//                               scene's true light (sim/truth_lighting.h) for the rig's
//                               true viewport camera
//                               with lamp_corner_rel_off_baseline (the corners more than
//                               kNearBaselineDeg off the C1–C2 baseline) and, when FEV1
//                               clips, clipped_flux_rel
// time_ms is the map's build (merge and map) and the layers' render; every row's params
// carry each stage's time (capture: the recorded brackets on the rig's clock), the
// map's named warnings, the goals it misses and their reasons. A scene the daemon cannot
// build has its message in params.failure and no errors.
//
// A scene whose light the fisheye clips at its shortest exposure (more than
// kClippedShareOfNote of FEV1's) is run as a lab with such a light runs its rig:
// photometrically calibrated once, with that light dimmed ([photometry] sensitivity,
// params.photometry, with the map's errors at the bound for comparison).
//
// A scene whose light changes ([[events]]) runs in its first state, the light as the
// file writes it (params.light_states: how many states it has).
//
// --quick scales the viewport to half its size (the board still calibrates; the layers
// render in a quarter of the time) and keeps the fisheye's.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <thread>
#include <unistd.h>

#include <fmt/format.h>

#include "app/sato_pipeline.h"
#include "bench/bench_rig.h"
#include "bench/map_accuracy.h"
#include "bench/scene_goals.h"
#include "bench/scenes_bench.h"
#include "bench/stages.h"
#include "core/error.h"
#include "pipeline/map/radiance_map_io.h"
#include "render/composite_metrics.h"
#include "render/compositor.h"
#include "render/object_mesh.h"
#include "runtime/daemon.h"
#include "sim/scene_loader.h"
#include "sim/sim_bracket.h"
#include "sim/sim_recording.h"
#include "sim/sim_rig.h"
#include "sim/truth_lighting.h"

namespace omnilux::bench {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// The quick form's viewport, per side: 640 x 480 for the lab's camera, where the board's
// dots are 15 px apart.
constexpr double kQuickViewportScale = 0.5;
// The longest a scene's build may take before the bench gives up on it.
constexpr auto kBuildTimeout = 15min;

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// The viewport scaled by `factor` per side, the pixel pitch with it (the same field of
// view); the fisheye as it is.
SceneOptions with_viewport_scaled(SceneOptions scene, double factor) {
  ViewportSimOptions& v = scene.viewport;
  v.width = std::max(1, static_cast<int>(std::lround(v.width * factor)));
  v.height = std::max(1, static_cast<int>(std::lround(v.height * factor)));
  v.pixel_size_mm = {v.pixel_size_mm[0] / factor, v.pixel_size_mm[1] / factor};
  v.center_offset_px = {v.center_offset_px[0] * factor, v.center_offset_px[1] * factor};
  return scene;
}

// The time the fisheye spent on its brackets on the recording's clock: from each
// position's first frame to the end of its last exposure, summed over the positions
// (moving the camera between them is the operator's).
double capture_ms(const RecordingManifest& manifest) {
  std::map<std::string, std::pair<std::int64_t, std::int64_t>> span;
  for (const RecordedFrame& f : manifest.frames) {
    if (f.role != FrameRole::kBracket) continue;
    const std::int64_t end = f.timestamp_ns + static_cast<std::int64_t>(std::llround(f.exposure_us * 1e3));
    auto [it, fresh] = span.try_emplace(f.camera + "/" + f.position, f.timestamp_ns, end);
    if (!fresh) it->second = {std::min(it->second.first, f.timestamp_ns), std::max(it->second.second, end)};
  }
  double total = 0;
  for (const auto& [key, s] : span) total += 1e-6 * static_cast<double>(s.second - s.first);
  return total;
}

// The daemon's first build on the replayed recording: the published state and the
// build's record, or its failure.
struct Built {
  std::shared_ptr<const MapState> state;
  RebuildRecord record;
};

Built build_with_daemon(const RigConfig& config) {
  RuntimeOptions runtime;
  runtime.load_state = false;
  runtime.startup_rebuild = true;
  RuntimeDependencies dependencies;
  dependencies.make_pipeline = make_sato_pipeline;
  Daemon daemon(config, runtime, dependencies);
  if (Status s = daemon.start(); !s.ok()) throw Error(s.error().code, "the daemon did not start: " + s.error().message);
  const auto deadline = Clock::now() + kBuildTimeout;
  MapBuilderStatus b = daemon.builder_status();
  while (b.builds_ok + b.builds_failed == 0) {
    if (Clock::now() > deadline) throw Error(ErrorCode::kTimeout, "the daemon's first build did not end");
    std::this_thread::sleep_for(50ms);
    b = daemon.builder_status();
  }
  Built built;
  built.record = *b.last;
  if (built.record.ok) {
    const auto published = daemon.maps().current();
    if (published) built.state = published->state;
  }
  daemon.stop();
  return built;
}

// The stage times of a build's summary, in ms, with the capture's.
nlohmann::json stage_times(const nlohmann::json& summary, double capture) {
  nlohmann::json out = {{"capture", capture}};
  const nlohmann::json stages =
      summary.is_object() ? summary.value("stage_ms", nlohmann::json::object()) : nlohmann::json::object();
  for (const char* key : {"calibration", "merge", "map", "photometric_link", "render", "total"}) {
    if (stages.contains(key)) out[key] = stages[key];
  }
  return out;
}

// The share of FEV1's light clipped at the shortest exposure, from a build's summary.
double clipped_share(const MapState& state) {
  const nlohmann::json summary = state.summary();
  const nlohmann::json map = summary.is_object() ? summary.value("map", nlohmann::json::object()) : nlohmann::json();
  return map.is_object() ? map.value("clipped_flux_share_fev1", 0.0) : 0.0;
}

// The lab's photometric calibration of its rig, done once: the scene with every lamp and
// window dimmed to at most kCalibrationRadiance (the lab's strips: nothing clips at the
// fisheye's shortest exposure), built by the daemon, its link's sensitivity.
constexpr double kCalibrationRadiance = 1000;

std::array<double, 3> photometric_calibration(SceneOptions scene, const fs::path& dir) {
  const auto dim = [](Rgb& radiance) {
    const double top = *std::max_element(radiance.begin(), radiance.end());
    if (top > kCalibrationRadiance) {
      for (double& c : radiance) c *= kCalibrationRadiance / top;
    }
  };
  for (LampOptions& lamp : scene.lamps) dim(lamp.radiance);
  for (WindowOptions& window : scene.windows) dim(window.radiance);
  const auto rig = std::make_shared<const SimRig>(scene);
  const Result<RecordingManifest> written = write_sim_recording(*rig, dir / "recording", SimRecordingOptions{});
  if (!written.ok()) throw Error(written.error().code, "bench scenes: " + scene.name + ": " + written.error().message);
  const Built built = build_with_daemon(replay_rig(scene, dir / "recording", dir / "state", paper_test_objects()));
  const std::string what = "bench scenes: " + scene.name + ", dimmed for the photometric calibration: ";
  if (!built.state) throw Error(ErrorCode::kRuntime, what + built.record.error);
  const nlohmann::json link = built.state->summary().value("photometric_link", nlohmann::json::object());
  if (!link.value("calibrates", false)) throw Error(ErrorCode::kRuntime, what + "its link does not calibrate the rig");
  return link.at("sensitivity").get<std::array<double, 3>>();
}

std::vector<std::string> warning_names(const RadianceMap& map) {
  std::vector<std::string> names;
  for (const MapWarning& w : map.stats.warnings) names.push_back(w.name);
  return names;
}

// One scene through the daemon, its two rows added to `report`; a line of the summary.
std::string run_scene(const fs::path& file, const Options& options, const fs::path& work, Report& report) {
  const SceneOptions as_written = load_scene(file.string()).value();
  // A scene whose light changes runs in its first state: the goals hold a map to one
  // light, and a build does not outlast it.
  const std::vector<SceneState> states = scene_states(as_written);
  SceneOptions scene = states.front().scene;
  if (options.quick) scene = with_viewport_scaled(std::move(scene), kQuickViewportScale);
  const std::string name = scene.name;
  const fs::path dir = work / name;
  fs::remove_all(dir);

  auto t = Clock::now();
  const auto rig = std::make_shared<const SimRig>(scene);
  const Result<RecordingManifest> written = write_sim_recording(*rig, dir / "recording", SimRecordingOptions{});
  if (!written.ok()) throw Error(written.error().code, "bench scenes: " + name + ": " + written.error().message);
  const double sim_ms = ms_since(t);

  RigConfig config = replay_rig(scene, dir / "recording", dir / "state", paper_test_objects());
  nlohmann::json params = {{"scene", name},
                           {"file", file.filename().string()},
                           {"viewport_px", fmt::format("{}x{}", scene.viewport.width, scene.viewport.height)},
                           {"fisheye_px", fmt::format("{}x{}", scene.fisheye.width, scene.fisheye.height)},
                           {"positions", scene.fisheye.positions.size()},
                           {"sim_ms", sim_ms}};
  if (states.size() > 1) params["light_states"] = states.size();
  // The map of a state as the daemon saved it, against the scene's truth.
  const double theta_max = config.map.theta_max_deg * std::numbers::pi / 180.0;
  const FisheyeCamera& cam1 = rig->fisheye_camera("C1");
  const Eigen::Vector3d c1 = cam1.pose().position_m, c2 = rig->fisheye_camera("C2").pose().position_m;
  const MapTruth truth = sim_map_truth(rig, cam1, rig->fisheye_camera("C2"), theta_max);
  const auto saved_state = [&](const MapState& state, const fs::path& saved) {
    fs::create_directories(saved);
    if (Status s = state.save(saved); !s.ok()) throw Error(s.error().code, "bench scenes: " + s.error().message);
  };
  const auto map_errors = [&](const RadianceMap& map) {
    const double scale = merged_scale(map.fev1_radiance, rig->fisheye_radiance("C1"), *map.fev1, theta_max);
    const LampCornerError lamp = lamp_corner_rel(map, truth, c1, c2);
    nlohmann::json errors = {{"room_size_rel", room_size_rel(map, truth, c1)},
                             {"lamp_corner_worst_m", std::array<double, 3>{lamp.worst_corner_m.x(), lamp.worst_corner_m.y(),
                                                                            lamp.worst_corner_m.z()}},
                             {"lamp_corner_rel", lamp.worst},
                             {"lamp_corner_rel_median", lamp.median},
                             {"lamp_corner_rel_off_baseline", lamp.worst_off_baseline},
                             {"lamp_corners", lamp.corners},
                             {"lamp_corners_outshone", truth.lamp_corners_outshone},
                             {"table_irradiance_rel", table_irradiance_rel(map, truth, scale)}};
    if (const double clipped = clipped_flux_rel(map, rig->fisheye_radiance("C1"), scale); std::isfinite(clipped)) {
      errors["clipped_flux_rel"] = clipped;
    }
    return errors;
  };

  Built built = build_with_daemon(config);
  if (built.state && clipped_share(*built.state) > kClippedShareOfNote && !config.photometry.calibrated()) {
    // The rig as a lab with such a light runs it: photometrically calibrated. The map at
    // the bound is kept for the comparison.
    saved_state(*built.state, dir / "at_bound");
    const nlohmann::json at_bound = map_errors(load_radiance_map(dir / "at_bound" / "radiance_map").value());
    t = Clock::now();
    config.photometry.sensitivity = photometric_calibration(scene, dir / "photometry");
    params["photometry"] = {{"sensitivity", config.photometry.sensitivity},
                            {"calibration_ms", ms_since(t)},
                            {"at_bound", {{"table_irradiance_rel", at_bound["table_irradiance_rel"]},
                                          {"clipped_flux_rel", at_bound.value("clipped_flux_rel", nlohmann::json())}}}};
    built = build_with_daemon(config);
  }
  params["stage_ms"] = stage_times(built.record.summary, capture_ms(*written));
  if (!built.state) {
    params["failure"] = built.record.error;
    for (const char* stage : {"map", "composite"}) {
      nlohmann::json p = params;
      p["stage"] = stage;
      report.add({name, p, 1000 * built.record.duration_s, nlohmann::json::object()});
    }
    return fmt::format("{:<22} fails: {}\n", name, built.record.error);
  }

  // The state as the daemon saved it: the map and the layers.
  const fs::path saved = dir / "saved";
  saved_state(*built.state, saved);
  const RadianceMap map = load_radiance_map(saved / "radiance_map").value();
  const Layers layers = load_layers(saved / "layers.exr").value();
  nlohmann::json map_error = map_errors(map);
  // Where the worst lamp corner is, a position rather than an error.
  params["lamp_corner_worst_m"] = map_error["lamp_corner_worst_m"];
  map_error.erase("lamp_corner_worst_m");

  // A background frame composited by the daemon's state and by the truth.
  const ViewportSimOptions& v = scene.viewport;
  const double live_us = sim_live_exposure_us(*rig);
  const cv::Mat frame = rig->viewport_frame(1, {live_us, v.gain}, false, PixelFormat::kBgr8);
  cv::Mat composite;
  if (Status s = built.state->composite(frame, composite); !s.ok()) {
    throw Error(s.error().code, "bench scenes: " + name + ": " + s.error().message);
  }
  t = Clock::now();
  TruthOptions truth_options;
  truth_options.viewport_exposure_us = live_us;
  const TruthRender truth_render = render_truth_layers(rig->scene(), rig->viewport_camera(),
                                                       build_objects(config.objects), config.render, truth_options);
  params["truth_ms"] = ms_since(t);
  cv::Mat truth_composite;
  Compositor(truth_render.layers, ResponseLut::srgb()).composite(frame, truth_composite);
  const CompositeMetrics m = compare_composites(truth_render.layers, truth_composite, layers, composite);
  const nlohmann::json composite_error = {{"psnr_object_db", m.psnr_object_db},
                                          {"psnr_shadow_db", m.psnr_shadow_db},
                                          {"shadow_ratio_mae", m.shadow_ratio_mae}};

  nlohmann::json errors = map_error;
  errors.update(composite_error);
  const GoalCheck goals = check_scene_goals(errors, map.stats.warnings);
  params["warnings"] = warning_names(map);
  params["goals_missed"] = goals.missed;
  params["goals_explained"] = goals.explained;
  params["goals_met"] = goals.missed.empty();
  const nlohmann::json stages = params["stage_ms"];
  const auto stage_ms = [&](const char* key) { return stages.value(key, 0.0); };

  nlohmann::json map_params = params;
  map_params["stage"] = "map";
  map_params["points"] = map.stats.points;
  report.add({name, map_params, stage_ms("merge") + stage_ms("map"), map_error});
  nlohmann::json composite_params = params;
  composite_params["stage"] = "composite";
  composite_params["object_pixels"] = m.object_pixels;
  composite_params["shadow_pixels"] = m.shadow_pixels;
  report.add({name, composite_params, stage_ms("render"), composite_error});

  const auto pct = [](double v) { return std::isfinite(v) ? fmt::format("{:.2f} %", 100 * v) : std::string("-"); };
  std::string missed;
  for (const std::string& g : goals.missed) missed += (missed.empty() ? "" : ", ") + g;
  return fmt::format("{:<22} {:>8} {:>9} {:>9} {:>7.1f} {:>7.1f} {:>7.4f}  {:>6.1f} {:>6.1f} {:>6.1f} {:>6.1f} {:>6.1f} "
                     "{:>7.1f}  {}\n",
                     name, pct(map_error["room_size_rel"]), pct(map_error["lamp_corner_rel"]), pct(map_error["table_irradiance_rel"]),
                     m.psnr_object_db, m.psnr_shadow_db, m.shadow_ratio_mae, stage_ms("capture") / 1e3,
                     stage_ms("calibration") / 1e3, stage_ms("merge") / 1e3, stage_ms("map") / 1e3,
                     stage_ms("photometric_link") / 1e3, stage_ms("render") / 1e3,
                     missed.empty() ? "goals met" : "misses " + missed);
}

}  // namespace

fs::path default_scenes_dir() {
  const fs::path source = OMNILUX_SOURCE_SCENES_DIR;
  std::error_code ec;
  return fs::is_directory(source, ec) ? source : fs::path(OMNILUX_INSTALLED_SCENES_DIR);
}

std::vector<fs::path> scene_files(const Options& options) {
  if (!options.scene_file.empty()) return {options.scene_file};
  const fs::path dir = options.scenes_dir.empty() ? default_scenes_dir() : fs::path(options.scenes_dir);
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.path().extension() == ".toml") files.push_back(e.path());
  }
  if (ec || files.empty()) {
    throw Error(ErrorCode::kNotFound, "bench scenes: " + dir.string() + ": no scene files (*.toml)");
  }
  std::sort(files.begin(), files.end());
  return files;
}

Report run_scenes_bench(const Options& options) {
  Report report("scenes");
  report.set_plot_error("table_irradiance_rel");
  const std::vector<fs::path> files = scene_files(options);
  const fs::path work = fs::temp_directory_path() / ("omnilux-bench-scenes-" + std::to_string(::getpid()));
  std::string summary = fmt::format(
      "{:<22} {:>8} {:>9} {:>9} {:>7} {:>7} {:>7}  {:>6} {:>6} {:>6} {:>6} {:>6} {:>7}\n", "scene", "room", "lamp",
      "table E", "obj dB", "shd dB", "ratio", "capt s", "cal s", "mrg s", "map s", "link s", "rend s");
  try {
    for (const fs::path& f : files) summary += run_scene(f, options, work, report);
  } catch (...) {
    fs::remove_all(work);
    throw;
  }
  fs::remove_all(work);
  summary += fmt::format("goals: room size <= {:.0f} %, lamp corners <= {:.0f} %, table irradiance <= {:.0f} %, objects "
                         ">= {:.0f} dB, shadows >= {:.0f} dB, shadow-ratio MAE <= {:.2f}\n",
                         100 * kRoomSizeGoal, 100 * kLampCornerGoal, 100 * kTableIrradianceGoal, kObjectPsnrGoalDb,
                         kShadowPsnrGoalDb, kShadowRatioMaeGoal);
  report.set_summary(summary);
  return report;
}

}  // namespace omnilux::bench
