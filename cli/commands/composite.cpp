// omnilux composite: the virtual objects of a config, shaded by a radiance map and
// casting their shadows, composited into one recorded viewport frame, offline; the
// photometric link is taken from the recording's calibration frame (the board on the
// table) when it has one, else from the frame itself. With --truth (a simulated
// recording) or --truth-scene, the same frame is also composited with the layers of the
// scene's true light, and the composite is measured against it
// (render/composite_metrics.h).
#include <array>
#include <charconv>
#include <cstdio>
#include <optional>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include "app/frame_convert.h"
#include "app/rig_inputs.h"
#include "cli/cli_checks.h"
#include "cli/command.h"
#include "config/loader.h"
#include "core/checks.h"
#include "core/error.h"
#include "drivers/recording.h"
#include "pipeline/map/radiance_map_io.h"
#include "render/composite_metrics.h"
#include "render/compositor.h"
#include "render/layer_renderer.h"
#include "render/object_mesh.h"
#include "render/photometric_link.h"
#include "render/relight.h"
#include "sim/rig_cameras.h"
#include "sim/scene_loader.h"
#include "sim/truth_lighting.h"

namespace omnilux {
namespace {

// A display or camera gamma is about 1.8 to 2.6: past 10, a typo.
constexpr check::Range kGamma{0, 10, "", true};

// --response's text: srgb, linear or a gamma in kGamma.
Result<ResponseLut> response_lut(const std::string& text) {
  if (text == "srgb") return ResponseLut::srgb();
  if (text == "linear") return ResponseLut::linear();
  double gamma = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), gamma);
  if (ec != std::errc() || end != text.data() + text.size()) {
    return fail(ErrorCode::kInvalidArgument, "'" + text + "' is not srgb, linear or a gamma");
  }
  if (auto why = check::violation(gamma, kGamma)) {
    return fail(ErrorCode::kInvalidArgument, "the gamma " + *why);
  }
  return ResponseLut::gamma(gamma);
}

int failed(const Failure& f) {
  std::fprintf(stderr, "omnilux composite: %s\n", f.message.c_str());
  return exit_status(f.code);
}

class CompositeCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app.add_option("--recording", recording_dir_, "Recording folder with viewport frames")->required();
    app.add_option("--map", map_dir_, "radiance_map/ folder (omnilux map --out)")->required();
    app.add_option("--config", config_file_, "Rig config: [[objects]], [render], [board], the viewport camera")
        ->required();
    app.add_option("--out", out_, "Composite to write (PNG)")->required();
    app.add_option("--frame", frame_index_, "Index of the viewport frame in the recording (in its light state)")
        ->check(within(0, kMaxCliCount));
    app.add_option("--state", state_,
                   "Light state of a recording whose light changes: its viewport frames, and with --truth its truth "
                   "(truth/states/N/scene.toml)")
        ->check(within(0, kMaxCliCount));
    app.add_option("--relight-from", relight_from_,
                   "Render the layers with this radiance_map/ folder, then relight them with --map's light "
                   "(render/relight.h) instead of rendering --map: what the daemon shows after a light change");
    app.add_option("--camera", camera_file_,
                   "Viewport calibration JSON (omnilux calibrate); default: the viewport camera's intrinsics_file");
    app.add_option("--layers", layers_file_, "Also write the layers as EXR (object radiance, coverage, shadow ratio)");
    app.add_option("--response", response_, "Viewport response: srgb, linear or a gamma such as 2.2")
        ->default_val("srgb")
        ->check(CLI::Validator(
            [](const std::string& text) {
              Result<ResponseLut> lut = response_lut(text);
              return lut.ok() ? std::string() : lut.error().message;
            },
            "srgb|linear|GAMMA"));
    app.add_option("--photometric-scale", fixed_scale_,
                   "Viewport linear value per unit of map radiance; 0: derive it from the board (default)")
        ->default_val(0.0)
        ->check(within(check::kPhotometricScale));
    app.add_flag("--truth", truth_,
                 "Measure the composite against the truth of a simulated recording (its truth/scene.toml)");
    app.add_option("--truth-scene", truth_scene_,
                   "Measure the composite against the true light of this sim scene file (implies --truth)");
    app.add_option("--truth-out", truth_out_, "Also write the truth composite (PNG); needs --truth or --truth-scene");
    app.add_option("--truth-layers", truth_layers_,
                   "The truth's layers (EXR): read from this file when it exists, else rendered and written to it; "
                   "for repeated measurements of one scene, objects and viewport (delete it when they change)");
    app.footer(
        "With --truth or --truth-scene the frame is also composited with the layers rendered from the scene's "
        "true light, from its own viewport camera, with its true photometric scale, and the composite is compared "
        "with it: psnr_object_db over the pixels the objects cover, psnr_shadow_db over the table pixels the true "
        "shadow darkens by more than 2 %, shadow_ratio_mae where either shadow does.");
  }

  int run() override {
    if (!truth_layers_.empty() && !truth_ && truth_scene_.empty()) {
      std::fprintf(stderr, "omnilux composite: --truth-layers needs --truth or --truth-scene\n");
      return 2;
    }
    if (!truth_out_.empty() && !truth_ && truth_scene_.empty()) {
      std::fprintf(stderr, "omnilux composite: --truth-out needs --truth or --truth-scene\n");
      return 2;
    }
    const Result<RigConfig> config = load_config(config_file_);
    if (!config.ok()) return failed(config.error());
    // The truth scene is read before the render, so that a bad one fails at once.
    std::optional<SceneOptions> truth_scene;
    if (truth_ || !truth_scene_.empty()) {
      if (const int status = load_truth_scene(truth_scene); status != 0) return status;
    }
    const CameraOptions* viewport_options = nullptr;
    for (const CameraOptions& c : config->cameras) {
      if (c.role == CameraRole::kViewport) viewport_options = &c;
    }
    std::string camera_file = camera_file_;
    if (camera_file.empty() && viewport_options && !viewport_options->intrinsics_file.empty()) {
      camera_file = resolve_config_path(config_file_, viewport_options->intrinsics_file).string();
    }
    if (camera_file.empty()) {
      std::fprintf(stderr,
                   "omnilux composite: %s: cameras[].intrinsics_file: the viewport camera has no calibration; give "
                   "--camera (omnilux calibrate writes one)\n",
                   config_file_.c_str());
      return 2;
    }
    const Result<TsaiCamera> camera = load_tsai_camera(camera_file);
    if (!camera.ok()) return failed(camera.error());

    const ResponseLut response = parse_response();
    const Result<Recording> recording = Recording::open(recording_dir_);
    if (!recording.ok()) return failed(recording.error());
    const RecordedFrame* frame_info = nullptr;
    const RecordedFrame* board_info = nullptr;  // the board on the table, for the photometric link
    for (const RecordedCamera& c : recording->manifest().cameras) {
      if (c.role != CameraRole::kViewport) continue;
      const auto frames = recording->manifest().frames_of(c.name, FrameRole::kViewport, "", state_);
      if (frame_index_ < frames.size()) frame_info = &recording->manifest().frames[frames[frame_index_]];
      const auto calibration = recording->manifest().frames_of(c.name, FrameRole::kCalibration);
      if (!calibration.empty()) board_info = &recording->manifest().frames[calibration.front()];
      break;
    }
    if (!frame_info) {
      std::fprintf(stderr, "omnilux composite: %s: manifest.json: no viewport frame %zu\n", recording_dir_.c_str(),
                   frame_index_);
      return 2;
    }
    const Result<cv::Mat> native = recording->load_image(*frame_info);
    if (!native.ok()) return failed(native.error());
    const Result<cv::Mat> frame = to_bgr8(*native, frame_info->pixel_format);
    if (!frame.ok()) return failed(frame.error());
    TsaiCamera viewport = *camera;
    if (viewport.intrinsics.width == 0) {
      viewport.intrinsics.width = frame->cols;
      viewport.intrinsics.height = frame->rows;
    }
    if (viewport.intrinsics.width != frame->cols || viewport.intrinsics.height != frame->rows) {
      std::fprintf(stderr, "omnilux composite: %s: image_size %dx%d, but the frame is %dx%d\n", camera_file.c_str(),
                   viewport.intrinsics.width, viewport.intrinsics.height, frame->cols, frame->rows);
      return 2;
    }

    const Result<RadianceMap> map = load_radiance_map(map_dir_);
    if (!map.ok()) return failed(map.error());
    std::optional<RadianceMap> old_map;
    if (!relight_from_.empty()) {
      Result<RadianceMap> loaded = load_radiance_map(relight_from_);
      if (!loaded.ok()) return failed(loaded.error());
      old_map = std::move(*loaded);
    }
    if (state_ > 0 && fixed_scale_ <= 0 && !old_map) {
      // The board lay on the table in the first light only.
      std::fprintf(stderr,
                   "omnilux composite: --state %d: the calibration frame shows the board in the first light; give "
                   "--relight-from with that light's map, or --photometric-scale\n",
                   state_);
      return 2;
    }
    // The board's light: the map relit from, when there is one.
    const RadianceMap& board_map = old_map ? *old_map : *map;
    std::vector<VirtualObject> objects =
        build_objects(config->objects, std::filesystem::path(config_file_).parent_path());
    std::array<float, 3> scale{};
    if (fixed_scale_ > 0) {
      scale.fill(static_cast<float>(fixed_scale_));
    } else {
      const BoardOptions& board = config->board;
      const Eigen::Vector2d half = board_half_extent_m(board);
      // The recording's calibration frame when it has one (the board is lifted off the
      // table for the others), else the frame itself.
      cv::Mat board_frame = *frame;
      if (board_info) {
        const Result<cv::Mat> native_board = recording->load_image(*board_info);
        if (!native_board.ok()) return failed(native_board.error());
        const Result<cv::Mat> bgr = to_bgr8(*native_board, board_info->pixel_format);
        if (!bgr.ok()) return failed(bgr.error());
        board_frame = *bgr;
      }
      const Result<PhotometricLink> link = photometric_link_from_board(
          board_frame, response, viewport, board.albedo, map_board_irradiance(board_map, half));
      if (!link.ok()) return failed(link.error());
      scale = link->scale;
      // The calibration frame may be metered apart from the live ones: linear values scale
      // with exposure × gain.
      if (board_info) {
        const double board_exposure = frame_exposure(board_info->exposure_us, board_info->gain);
        const double frame_exposure_us = frame_exposure(frame_info->exposure_us, frame_info->gain);
        if (board_exposure > 0 && frame_exposure_us > 0) {
          for (float& c : scale) c = static_cast<float>(c * frame_exposure_us / board_exposure);
        }
      }
      std::printf("photometric link (%s): board white %.4g %.4g %.4g (linear) over %d pixels, E %.4g %.4g %.4g -> "
                  "scale %.4g %.4g %.4g\n",
                  board_info ? "calibration frame" : "this frame",
                  link->board_linear.x(), link->board_linear.y(), link->board_linear.z(), link->pixels,
                  link->board_irradiance.x(), link->board_irradiance.y(), link->board_irradiance.z(), scale[0],
                  scale[1], scale[2]);
    }
    // The objects' undersides see the table as this frame shows it.
    const TablePatch table =
        table_patch_from_frame(*frame, response, scale, viewport, config->render.table_extent_m);
    ViewportRender render;
    if (relight_from_.empty()) {
      render = render_viewport(*map, viewport, std::move(objects), config->render, table);
    } else {
      // The old map's layers, relit with this map's light. The table top is this frame's
      // for both: the transfer keeps which component it is, the relight its new light.
      RenderOptions options = config->render;
      options.relight = true;
      const ViewportRender old_render = render_viewport(*old_map, viewport, std::move(objects), options, table);
      if (!old_render.transfer) {
        std::fprintf(stderr, "omnilux composite: %s: no objects to relight\n", config_file_.c_str());
        return 2;
      }
      Result<RelightResult> relit = relight(*old_render.transfer, *map, table);
      if (!relit.ok()) {
        std::fprintf(stderr, "omnilux composite: %s: the relight does not hold: %s\n", map_dir_.c_str(),
                     relit.error().message.c_str());
        return 1;
      }
      std::printf("relit from %s in %.1f ms over %zu components (%.1f MB): estimated error %.2f %%\n",
                  relight_from_.c_str(), 1000 * relit->seconds, transfer_components(*old_render.transfer),
                  transfer_memory_bytes(*old_render.transfer) / 1e6, 100 * relit->estimated_rel_error);
      render.layers = std::move(relit->layers);
      render.stats = old_render.stats;
      render.choice = old_render.choice;
    }
    render.layers.photometric_scale = scale;
    const Compositor compositor(render.layers, response);
    cv::Mat out;
    compositor.composite(*frame, out);
    if (!cv::imwrite(out_, out)) {
      std::fprintf(stderr, "omnilux composite: %s: cannot write the composite\n", out_.c_str());
      return 1;
    }
    if (!layers_file_.empty()) {
      if (const Status saved = save_layers(layers_file_, render.layers); !saved.ok()) return failed(saved.error());
    }
    std::printf("%s: %dx%d, %zu object pixels, %zu edge pixels, %zu rays, %.2f s (%s)\n", out_.c_str(), out.cols,
                out.rows, render.stats.object_pixels, render.stats.edge_pixels, render.stats.rays,
                render.stats.seconds, render.choice.summary.c_str());
    if (truth_scene) {
      return compare_with_truth(*truth_scene, *config, *frame, frame_info->exposure_us, response, render.layers, out);
    }
    return 0;
  }

 private:
  // The scene of --truth-scene, or the recording's truth/scene.toml for --truth.
  std::filesystem::path truth_scene_file() const {
    if (!truth_scene_.empty()) return truth_scene_;
    if (state_ > 0) return std::filesystem::path(recording_dir_) / "truth" / "states" / std::to_string(state_) / "scene.toml";
    return std::filesystem::path(recording_dir_) / "truth" / "scene.toml";
  }

  int load_truth_scene(std::optional<SceneOptions>& scene) const {
    const std::filesystem::path file = truth_scene_file();
    if (truth_scene_.empty() && !std::filesystem::exists(file)) {
      std::fprintf(stderr, "omnilux composite: %s: no truth scene (not a simulated recording?); give --truth-scene\n",
                   file.c_str());
      return 2;
    }
    SceneLoad load = load_scene_file(file);
    if (!load.ok()) {
      std::fputs(load.report().c_str(), stderr);
      return 2;
    }
    scene = std::move(*load.scene);
    return 0;
  }

  // The same frame composited under the scene's true light, and the metrics against it.
  int compare_with_truth(const SceneOptions& options, const RigConfig& config, const cv::Mat& frame, double exposure_us,
                         const ResponseLut& response, const Layers& tested, const cv::Mat& composite) const {
    const std::filesystem::path scene_file = truth_scene_file();
    const TsaiCamera viewport = sim_viewport_camera(options.viewport);
    if (viewport.intrinsics.width != frame.cols || viewport.intrinsics.height != frame.rows) {
      std::fprintf(stderr, "omnilux composite: %s: viewport.width, height: %dx%d, but the frame is %dx%d\n",
                   scene_file.c_str(), viewport.intrinsics.width, viewport.intrinsics.height, frame.cols, frame.rows);
      return 2;
    }
    const SimScene scene(options);
    // The frame's own exposure (the scene may have auto-exposed its viewport).
    TruthOptions truth_options;
    truth_options.viewport_exposure_us = exposure_us;
    TruthRender truth;
    if (!truth_layers_.empty() && std::filesystem::exists(truth_layers_)) {
      Result<Layers> cached = load_layers(truth_layers_);
      if (!cached.ok()) return failed(cached.error());
      if (cached->size() != frame.size()) {
        std::fprintf(stderr, "omnilux composite: %s: layers of %dx%d, but the frame is %dx%d\n", truth_layers_.c_str(),
                     cached->size().width, cached->size().height, frame.cols, frame.rows);
        return 2;
      }
      truth.layers = std::move(*cached);
    } else {
      truth = render_truth_layers(scene, viewport,
                                  build_objects(config.objects, std::filesystem::path(config_file_).parent_path()),
                                  config.render, truth_options);
      if (!truth_layers_.empty()) {
        if (const Status saved = save_layers(truth_layers_, truth.layers); !saved.ok()) return failed(saved.error());
      }
    }
    cv::Mat truth_composite;
    Compositor(truth.layers, response).composite(frame, truth_composite);
    if (!truth_out_.empty() && !cv::imwrite(truth_out_, truth_composite)) {
      std::fprintf(stderr, "omnilux composite: %s: cannot write the truth composite\n", truth_out_.c_str());
      return 1;
    }
    const CompositeMetrics m = compare_composites(truth.layers, truth_composite, tested, composite);
    std::printf("truth %s: %zu object pixels, %.2f s; psnr_object_db %.2f (%zu pixels), psnr_shadow_db %.2f (%zu "
                "pixels), shadow_ratio_mae %.4f (%zu pixels)\n",
                scene_file.c_str(), truth.stats.object_pixels, truth.stats.seconds, m.psnr_object_db, m.object_pixels,
                m.psnr_shadow_db, m.shadow_pixels, m.shadow_ratio_mae, m.ratio_pixels);
    return 0;
  }

  ResponseLut parse_response() const { return response_lut(response_).value(); }

  std::string recording_dir_;
  std::string map_dir_;
  std::string config_file_;
  std::string out_;
  std::size_t frame_index_ = 0;
  int state_ = 0;
  std::string relight_from_;
  std::string camera_file_;
  std::string layers_file_;
  std::string response_ = "srgb";
  double fixed_scale_ = 0;
  bool truth_ = false;
  std::string truth_scene_;
  std::string truth_out_;
  std::string truth_layers_;
};

}  // namespace

std::unique_ptr<Command> make_composite_command() { return std::make_unique<CompositeCommand>(); }

}  // namespace omnilux
