// omnilux map: builds the radiance map from the fisheye brackets of a recording (HDR
// merge at C1 and C2, then pipeline/map/map_builder) and writes the radiance_map/ folder,
// with timings and statistics per stage and debug images.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "app/recorded_bracket.h"
#include "app/rig_inputs.h"
#include "cli/cli_checks.h"
#include "cli/command.h"
#include "config/loader.h"
#include "core/error.h"
#include "core/json_file.h"
#include "drivers/recording.h"
#include "pipeline/hdr/hdr_merge.h"
#include "pipeline/map/map_builder.h"
#include "pipeline/map/map_debug.h"
#include "pipeline/map/radiance_map_io.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

class MapCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app.add_option("--recording", recording_dir_, "Recording folder with fisheye brackets at C1 and C2")->required();
    app.add_option("--out", out_dir_, "radiance_map/ folder to write")->required();
    app.add_option("--config", config_file_,
                   "Rig config: [map] options and the fisheye camera's intrinsics_file (default: built-in options)");
    app.add_option("--camera", camera_, "Fisheye camera of the recording (default: the one with brackets)");
    app.add_option("--state", state_, "Light state of a recording whose light changes (its timeline): its brackets")
        ->check(within(0, kMaxCliCount));
    app.add_option("--intrinsics", intrinsics_file_,
                   "Fisheye calibration JSON (width, height, f_px, cx, cy, distortion); default: the config's "
                   "intrinsics_file, else the recording's truth/truth.json, else an equidistant lens of --fov-deg");
    app.add_option("--fov-deg", fov_deg_, "Field of view of the equidistant lens assumed when nothing else gives one")
        ->check(within({1, 360, "°"}));
    app.add_option("--response", response_,
                   "Camera response for the HDR merge: linear, recover (Debevec & Malik, from the C1 bracket) "
                   "or a response JSON written by omnilux hdr (default: the config's [hdr], else recover)");
    app.add_flag("--no-debug", no_debug_, "Do not write the debug PNGs");
    app.footer(
        "Writes OUT/mesh.ply, OUT/fev1.exr, OUT/map.json and the debug images debug_fev1.png, debug_fev2.png "
        "(both views tone-mapped), debug_features_fev1.png, "
        "debug_features_fev2.png (features, and matches drawn as lines to the other view's pixel) and "
        "debug_mesh_fev1.png (the stereo mesh over FEV1, green trusted, red contradicted by FEV2).");
  }

  int run() override {
    const Clock::time_point start = Clock::now();
    // Options: the config's, or the defaults.
    MapOptions map_options;
    const CameraOptions* config_camera = nullptr;
    std::optional<RigConfig> config;
    if (!config_file_.empty()) {
      const ConfigLoad load = load_config_file(config_file_);
      if (!load.ok()) {
        std::fputs(load.report().c_str(), stderr);
        return 2;
      }
      config = *load.config;
      map_options = config->map;
    }

    Result<Recording> recording = Recording::open(recording_dir_);
    if (!recording) throw Error(recording.error().code, recording.error().message);
    const RecordingManifest& manifest = recording->manifest();
    const std::string manifest_path = recording->path_of(kManifestFile).string();
    const RecordedCamera& camera = pick_camera(manifest, manifest_path);
    if (config) {
      for (const auto& c : config->cameras) {
        if (c.role == CameraRole::kFisheye && c.name == camera.name) config_camera = &c;
      }
    }
    const FisheyeIntrinsics intrinsics = pick_intrinsics(*recording, camera, config_camera);
    const double read_ms = ms_since(start);

    // HDR merge of both brackets, with one response (the camera's) for both.
    const Clock::time_point merge_start = Clock::now();
    // The config's [hdr] (with paths relative to it), else its defaults (the response
    // recovered, as the daemon does: a recording says nothing of its camera's curve, and
    // a non-linear one merged as linear bends the radiance with the exposure); --response wins.
    HdrOptions hdr_options;
    if (config) {
      hdr_options = config->hdr;
      if (!hdr_options.response_file.empty()) {
        hdr_options.response_file = resolve_config_path(config_file_, hdr_options.response_file).string();
      }
    }
    if (response_) {
      hdr_options.response_file.clear();
      if (*response_ == "recover") {
        hdr_options.response = ResponseMode::kRecover;
      } else if (*response_ == "linear") {
        hdr_options.response = ResponseMode::kLinear;
      } else {
        hdr_options.response = ResponseMode::kFile;
        hdr_options.response_file = *response_;
      }
    }
    switch (hdr_options.response) {
      case ResponseMode::kRecover: response_source_ = "recovered from the C1 bracket"; break;
      case ResponseMode::kLinear: response_source_ = "linear"; break;
      case ResponseMode::kFile: response_source_ = "from " + hdr_options.response_file; break;
    }
    std::optional<FisheyeCapture> captures[2];
    std::size_t clipped[2] = {0, 0}, dark[2] = {0, 0};
    std::optional<ResponseCurve> curve;
    const char* tags[2] = {"C1", "C2"};
    for (int k = 0; k < 2; ++k) {
      const CapturePosition* position = camera.find_position(tags[k]);
      if (position == nullptr) {
        throw Error(ErrorCode::kInvalidInput,
                    manifest_path + ": cameras." + camera.name + ".positions: no position tagged " + tags[k]);
      }
      const RecordedBracket bracket = load_recorded_bracket(*recording, camera.name, tags[k], state_).value();
      const FisheyeCamera posed(intrinsics, CameraPose::from_config(position->position_m, position->rotation_deg));
      MergedCapture merged = merge_capture(bracket, posed, hdr_options, curve, intrinsics_source_,
                                           manifest_path + ": cameras." + camera.name);
      clipped[k] = merged.clipped_pixels;
      dark[k] = merged.dark_pixels;
      captures[k] = std::move(merged.capture);
    }
    const double merge_ms = ms_since(merge_start);

    const fs::path base = config_file_.empty() ? fs::path() : fs::path(config_file_).parent_path();
    const LensFalloff falloff = LensFalloff::from_options(map_options, intrinsics, base);
    MapBuildTrace trace;
    const RadianceMap map = build_radiance_map(*captures[0], *captures[1], map_options, falloff, &trace);

    const Clock::time_point write_start = Clock::now();
    if (Status s = save_radiance_map(out_dir_, map); !s) throw Error(s.error().code, s.error().message);
    if (!no_debug_) write_debug_images(map, trace);
    const double write_ms = ms_since(write_start);

    const MapBuildStats& s = map.stats;
    std::printf("recording  %s: camera %s, %dx%d, intrinsics from %s, response %s\n", recording_dir_.c_str(),
                camera.name.c_str(), intrinsics.width, intrinsics.height, intrinsics_source_.c_str(),
                response_source_.c_str());
    std::printf("%-10s %8.1f ms\n", "read", read_ms);
    std::printf("%-10s %8.1f ms  (clipped pixels %zu / %zu, dark %zu / %zu)\n", "merge", merge_ms, clipped[0],
                clipped[1], dark[0], dark[1]);
    double build_ms = 0;
    for (const auto& [stage, ms] : s.stage_ms) {
      std::printf("%-10s %8.1f ms\n", stage.c_str(), ms);
      build_ms += ms;
    }
    std::printf("%-10s %8.1f ms  (map build %.1f ms, total %.1f ms)\n", "write", write_ms, build_ms,
                ms_since(start));
    std::printf("features   %d / %d (blob points %d / %d)\n", s.features_fev1, s.features_fev2, s.blob_points_fev1,
                s.blob_points_fev2);
    std::printf("matches    %d candidates; decided: unique %d, depth prior %d, nearest pixel %d, mutual best %d, "
                "radiance %d; rejected: ambiguous %d, other lamp %d, parallel %d, behind %d\n",
                s.candidate_pairs, s.matched_unique, s.matched_by_depth_prior, s.matched_by_nearest_pixel,
                s.matched_by_mutual_best, s.matched_by_radiance, s.rejected_ambiguous, s.rejected_other_lamp,
                s.rejected_parallel, s.rejected_behind);
    std::printf("mesh       %d points (%d spikes removed); triangles: %d stereo (%d dropped across occlusion edges), %d "
                "band, %d ground\n",
                s.points, s.spikes_removed, s.triangles_stereo, s.triangles_occlusion_edge, s.triangles_band,
                s.triangles_ground);
    std::printf("confidence %.3f mean over stereo triangles; clipped %.2f %% / %.2f %% of the field\n",
                s.mean_confidence, 100 * s.clipped_fraction_fev1, 100 * s.clipped_fraction_fev2);
    std::printf("lights     %d bright blobs in FEV1, %d without a stereo point; falloff check %+.4f +- %.4f per rad²\n",
                s.bright_blobs_fev1, s.bright_blobs_untriangulated, s.falloff_slope, s.falloff_slope_sigma);
    for (const auto& w : s.warnings) std::printf("warning    %s (%s)\n", w.message.c_str(), w.name.c_str());
    std::printf("wrote      %s\n", out_dir_.c_str());
    return 0;
  }

 private:
  // The fisheye camera: --camera, or the only camera with brackets.
  const RecordedCamera& pick_camera(const RecordingManifest& m, const std::string& manifest_path) const {
    std::string name = camera_;
    if (name.empty()) {
      std::set<std::string> with_brackets;
      for (const RecordedFrame& f : m.frames) {
        if (f.role == FrameRole::kBracket) with_brackets.insert(f.camera);
      }
      if (with_brackets.size() != 1) {
        throw Error(ErrorCode::kInvalidInput, manifest_path + ": frames: " + std::to_string(with_brackets.size()) +
                                                  " cameras have brackets: choose one with --camera");
      }
      name = *with_brackets.begin();
    }
    const RecordedCamera* c = m.find_camera(name);
    if (c == nullptr || c->role != CameraRole::kFisheye) {
      throw Error(ErrorCode::kInvalidInput, manifest_path + ": cameras: no fisheye camera named '" + name + "'");
    }
    return *c;
  }

  // The lens model, from the first source that has one: --intrinsics, the config's
  // intrinsics_file, the recording's truth (a simulated recording knows its lens), or an
  // ideal equidistant lens of --fov-deg centred in the frame.
  FisheyeIntrinsics pick_intrinsics(const Recording& recording, const RecordedCamera& camera,
                                    const CameraOptions* config_camera) {
    fs::path file;
    if (!intrinsics_file_.empty()) {
      file = intrinsics_file_;
    } else if (config_camera != nullptr && !config_camera->intrinsics_file.empty()) {
      file = resolve_config_path(config_file_, config_camera->intrinsics_file);
    }
    if (!file.empty()) {
      intrinsics_source_ = file.string();
      return fisheye_intrinsics_from_json(read_json_file(file).value(), file.string()).value();
    }
    Result<RecordedIntrinsics> recorded = recorded_fisheye_intrinsics(recording, camera.name);
    if (recorded.ok()) {
      intrinsics_source_ = recorded->source;
      return recorded->intrinsics;
    }
    if (recorded.error().code != ErrorCode::kNotFound) throw Error(recorded.error().code, recorded.error().message);
    intrinsics_source_ = "an equidistant lens of " + std::to_string(static_cast<int>(fov_deg_)) + "°";
    return FisheyeIntrinsics::equidistant(camera.width, camera.height, fov_deg_);
  }

  void write_debug_images(const RadianceMap& map, const MapBuildTrace& trace) const {
    write_map_debug(out_dir_, draw_map_debug(map, trace));
  }

  std::string recording_dir_, out_dir_, config_file_, camera_, intrinsics_file_;
  std::optional<std::string> response_;
  int state_ = 0;
  std::string intrinsics_source_, response_source_;
  double fov_deg_ = 180;
  bool no_debug_ = false;
};

}  // namespace

std::unique_ptr<Command> make_map_command() { return std::make_unique<MapCommand>(); }

}  // namespace omnilux
