#include "app/sato_pipeline.h"

#include <chrono>
#include <cmath>
#include <optional>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "app/frame_convert.h"
#include "app/recorded_bracket.h"
#include "app/rig_inputs.h"
#include "core/atomic_file.h"
#include "core/error.h"
#include "core/json_file.h"
#include "core/log.h"
#include "pipeline/calibration/board_calibration.h"
#include "pipeline/calibration/calibration_report.h"
#include "pipeline/hdr/hdr_merge.h"
#include "pipeline/hdr/hdr_preview.h"
#include "pipeline/map/lens_falloff.h"
#include "pipeline/map/map_builder.h"
#include "pipeline/map/map_debug.h"
#include "pipeline/map/radiance_map_io.h"
#include "render/compositor.h"
#include "render/layer_renderer.h"
#include "render/map_radiance_field.h"
#include "render/object_mesh.h"
#include "render/photometric_link.h"
#include "render/probe.h"
#include "render/relight.h"
#include "render/table_patch.h"

namespace omnilux {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Files of a saved state.
constexpr const char* kCalibrationFile = "calibration.json";
constexpr const char* kBoardImageFile = "board.png";
constexpr const char* kMapDir = "radiance_map";
constexpr const char* kLayersFile = "layers.exr";
constexpr const char* kSummaryFile = "summary.json";
constexpr const char* kOverlayFile = "debug_calibration.png";

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

std::string size_text(int width, int height) { return std::to_string(width) + "x" + std::to_string(height); }

// Everything the compositor needs, and what it was built from. Immutable.
struct SatoParts {
  TsaiCamera viewport;
  nlohmann::json calibration;  // the report, and where the calibration came from
  cv::Mat board_image;         // the viewport image of the board (photometric link), BGR8; may be empty
  cv::Mat table_image;         // the viewport frame the objects' undersides see the table in, BGR8; may be empty
  // Exposure × gain (µs) of the board image and of the live frames the layers' scale is
  // for: a board metered apart from the live stream scales by their ratio. 0: not known
  // (taken as equal).
  double board_exposure = 0;
  double live_exposure = 0;
  bool board_taken_now = false;  // the board image is under this build's light (not the state's)
  std::shared_ptr<const RadianceMap> map;
  MapDebugImages debug;        // a loaded state's are what its folder holds
  cv::Mat calibration_overlay;  // of the calibration in use, when it came from the board
  std::array<double, 4> table_extent_m = {0, 0, 0, 0};  // the render's: where a probe may be asked for
  Layers layers;
  std::vector<std::string> object_names;
  nlohmann::json summary;
  // What relight() needs to relight these layers under a new map, and the objects, render
  // options and viewport it holds for; null when the render kept none ([render] relight
  // off, a state loaded from disk: it is never saved).
  std::shared_ptr<const LightTransfer> transfer;
  std::vector<ObjectOptions> transfer_objects;
  RenderOptions transfer_render;
};

class SatoState final : public MapState {
 public:
  SatoState(SatoParts parts, const ResponseLut& response)
      : parts_(std::move(parts)),
        compositor_(parts_.layers, response),
        linear_(std::make_shared<std::vector<float>>(response.to_linear_table().begin(),
                                                     response.to_linear_table().end())),
        views_(make_views(parts_)) {}

  Status composite(const cv::Mat& frame_bgr8, cv::Mat& out) const override {
    try {
      // The compositor addresses the frame as one block (a driver's frame may be a view).
      compositor_.composite(frame_bgr8.isContinuous() ? frame_bgr8 : frame_bgr8.clone(), out);
    } catch (const Error& e) {
      return fail(e.code(), e.what());
    }
    return {};
  }

  std::shared_ptr<const std::vector<float>> linear_lut() const override { return linear_; }

  Status save(const fs::path& dir) const override {
    try {
      const Status calibration = save_tsai_camera((dir / kCalibrationFile).string(), parts_.viewport,
                                                  parts_.calibration);
      if (!calibration.ok()) return calibration;
      if (!parts_.board_image.empty()) write_png(dir / kBoardImageFile, parts_.board_image);
      const Status map = save_radiance_map(dir / kMapDir, *parts_.map);
      if (!map.ok()) return map;
      write_map_debug(dir / kMapDir, parts_.debug);
      if (!parts_.calibration_overlay.empty()) write_png(dir / kMapDir / kOverlayFile, parts_.calibration_overlay);
      const Status layers = save_layers(dir / kLayersFile, parts_.layers);
      if (!layers.ok()) return layers;
      nlohmann::json summary = parts_.summary;
      summary["objects"] = parts_.object_names;
      if (Status s = write_file_atomically(dir / kSummaryFile, summary.dump(2) + "\n"); !s.ok()) return s;
    } catch (const Error& e) {
      return fail(e.code(), e.what());
    }
    return {};
  }

  nlohmann::json summary() const override { return parts_.summary; }

  cv::Mat view(MapView view) const override { return views_[static_cast<std::size_t>(view)]; }

  Result<ProbePreview> probe_preview(double x, double y) const override {
    try {
      Result<Eigen::Vector3d> point = table_point(x, y);
      if (!point) return point.error();
      const Eigen::Vector3d at = *point + Eigen::Vector3d(0, 0, kProbeLiftM);
      const MapRadianceField field(*parts_.map);
      const ExrImage probe = render_probe(field, at, {.width = kProbeWidthPx, .samples_per_axis = 2});
      return ProbePreview{tonemap_preview(probe.bgr), {at.x(), at.y(), at.z()}};
    } catch (const Error& e) {
      return fail(e.code(), e.what());
    } catch (const std::exception& e) {
      return fail(ErrorCode::kInternal, fmt::format("the probe at pixel ({:g}, {:g}) could not be rendered: {}", x, y, e.what()));
    }
  }

  const SatoParts& parts() const { return parts_; }

 private:
  // The probe looks from this far above the table point: the height of a small object's
  // centre, so that the table under it is not a plane through the eye.
  static constexpr double kProbeLiftM = 0.05;
  static constexpr int kProbeWidthPx = 256;

  // The point of the table's plane (z = 0) the viewport's pixel (x, y) sees, inside the
  // table's extent (kUnboundedTableHalfM about the origin for an unbounded table).
  Result<Eigen::Vector3d> table_point(double x, double y) const {
    const int w = parts_.viewport.intrinsics.width, h = parts_.viewport.intrinsics.height;
    const std::string pixel = fmt::format("pixel ({:g}, {:g})", x, y);
    if (!(x >= 0 && x < w && y >= 0 && y < h)) {
      return fail(ErrorCode::kInvalidArgument, fmt::format("{} is off the viewport's {}x{} image", pixel, w, h));
    }
    const Ray ray = parts_.viewport.ray_through_pixel(Eigen::Vector2d(x, y));
    // Rays that graze the plane meet it far away, off any table.
    if (!(ray.direction.z() * ray.origin.z() < 0)) {
      return fail(ErrorCode::kInvalidArgument, pixel + " does not look at the table's plane");
    }
    const Eigen::Vector3d point = ray.at(-ray.origin.z() / ray.direction.z());
    const std::array<double, 4>& e = parts_.table_extent_m;
    const bool unbounded = e == std::array<double, 4>{0, 0, 0, 0};
    const Eigen::Vector2d lo = unbounded ? Eigen::Vector2d::Constant(-kUnboundedTableHalfM) : Eigen::Vector2d(e[0], e[1]);
    const Eigen::Vector2d hi = unbounded ? Eigen::Vector2d::Constant(kUnboundedTableHalfM) : Eigen::Vector2d(e[2], e[3]);
    if (!(point.x() >= lo.x() && point.x() <= hi.x() && point.y() >= lo.y() && point.y() <= hi.y())) {
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("{} sees the table's plane at ({:.3f}, {:.3f}) m, off the table [{:g}, {:g}] x [{:g}, {:g}] m",
                              pixel, point.x(), point.y(), lo.x(), hi.x(), lo.y(), hi.y()));
    }
    return Eigen::Vector3d(point.x(), point.y(), 0);
  }

  static std::array<cv::Mat, kMapViewNames.size()> make_views(const SatoParts& parts) {
    std::array<cv::Mat, kMapViewNames.size()> views;
    const auto set = [&](MapView v, cv::Mat image) { views[static_cast<std::size_t>(v)] = std::move(image); };
    set(MapView::kFev1, parts.debug.fev1.empty() && parts.map ? tonemap_preview(parts.map->fev1_radiance)
                                                              : parts.debug.fev1);
    set(MapView::kFev2, parts.debug.fev2);
    set(MapView::kFeatures, parts.debug.features1);
    set(MapView::kMatches, parts.debug.features2);
    set(MapView::kMesh, parts.debug.wireframe);
    set(MapView::kCalibration, parts.calibration_overlay);
    if (!parts.layers.coverage.empty()) {
      cv::Mat coverage, shadow;
      parts.layers.coverage.convertTo(coverage, CV_8U, 255.0);
      cv::cvtColor(coverage, coverage, cv::COLOR_GRAY2BGR);
      parts.layers.shadow_ratio.convertTo(shadow, CV_8UC3, 255.0);  // saturates: a ratio over 1 is white
      set(MapView::kCoverage, coverage);
      set(MapView::kShadow, shadow);
    }
    return views;
  }

  static void write_png(const fs::path& path, const cv::Mat& image) {
    if (!cv::imwrite(path.string(), image)) throw Error(ErrorCode::kIo, path.string() + ": cannot be written");
  }
  SatoParts parts_;
  Compositor compositor_;
  std::shared_ptr<const std::vector<float>> linear_;
  std::array<cv::Mat, kMapViewNames.size()> views_;
};

class Cancelled {};

// The factor from a frame at exposure `from` to one at `to` (exposure × gain); 1 when
// either is not known.
double exposure_ratio(double to, double from) { return to > 0 && from > 0 ? to / from : 1.0; }

class SatoPipeline final : public MapPipeline {
 public:
  SatoPipeline(RigConfig config, const CameraOptions& viewport, const CameraOptions& fisheye)
      : config_(std::move(config)), viewport_(viewport), fisheye_(fisheye), response_(ResponseLut::srgb()) {}

  // The parts that depend only on the config, built once: the objects (meshes read
  // here, so a bad mesh rejects the config), the fisheye lens and its falloff tables,
  // a response from a file, the viewport's calibration file, every capture position's
  // pose. What a rebuild turns the config into is made here, by the functions the
  // rebuild uses, so that a config no rebuild could use is refused where it is given
  // (at start, on a reload) and the daemon keeps the one it runs on.
  Status prepare() {
    try {
      if (const Problems problems = config_.validate(); !problems.empty()) {
        return fail(ErrorCode::kInvalidInput, problems.front().field + ": " + problems.front().message);
      }
      objects_ = build_objects(config_.objects);
      for (const ObjectOptions& o : config_.objects) object_names_.push_back(o.name);
      const Status lens = pick_lens();
      if (!lens.ok()) return lens;
      // Kept for the whole run: the lens tables are built once, not per rebuild.
      map_builder_.emplace(LensFalloff::from_options(config_.map, intrinsics_));
      if (config_.hdr.response == ResponseMode::kFile) {
        Result<ResponseCurve> curve = load_response(config_.hdr.response_file);
        if (!curve.ok()) return curve.error();
        fixed_curve_ = *curve;
      }
      if (!viewport_.intrinsics_file.empty()) {
        Result<TsaiCamera> camera = configured_viewport();
        if (!camera.ok()) return camera.error();
        fixed_viewport_ = *camera;
      }
      for (const CameraOptions& c : config_.cameras) {
        if (c.role != CameraRole::kFisheye) continue;
        for (const CapturePosition& p : c.positions) {
          if (Result<FisheyeCamera> camera = capture_camera(c.name, p); !camera.ok()) return camera.error();
        }
      }
    } catch (const Error& e) {
      return fail(e.code(), e.what());
    } catch (const std::exception& e) {
      return fail(ErrorCode::kInvalidInput, std::string("the config cannot be prepared for a rebuild: ") + e.what());
    }
    return {};
  }

  Result<std::shared_ptr<const MapState>> build(const BuildInput& input, const MapState* previous,
                                                const ProgressFn& progress, const std::stop_token& stop) override {
    try {
      return build_or_throw(input, dynamic_cast<const SatoState*>(previous), progress, stop);
    } catch (const Error& e) {
      return fail(e.code(), e.what());
    } catch (const Cancelled&) {
      return fail(ErrorCode::kCancelled, "the map build was cancelled");
    } catch (const cv::Exception& e) {
      return fail(ErrorCode::kInternal, std::string("OpenCV: ") + e.what());
    }
  }

  Result<std::shared_ptr<const MapState>> rerender(const MapState& previous, const ProgressFn& progress,
                                                   const std::stop_token& stop) override {
    const auto* state = dynamic_cast<const SatoState*>(&previous);
    if (state == nullptr) return fail(ErrorCode::kUnsupported, "the state in use was not built by this pipeline");
    try {
      SatoParts parts = state->parts();
      parts.summary["stage_ms"] = nlohmann::json::object();
      parts.summary.erase("relight");
      render(parts, table_for(parts), progress, stop, 0.0);
      return std::shared_ptr<const MapState>(make_state(std::move(parts)));
    } catch (const Error& e) {
      return fail(e.code(), e.what());
    } catch (const Cancelled&) {
      return fail(ErrorCode::kCancelled, "the re-render was cancelled");
    }
  }

  Result<std::shared_ptr<const MapState>> load(const fs::path& dir) override {
    try {
      if (Status s = check_saved_files(dir); !s.ok()) return s.error();
      SatoParts parts;
      Result<TsaiCamera> camera = load_tsai_camera((dir / kCalibrationFile).string());
      if (!camera.ok()) return camera.error();
      parts.viewport = *camera;
      if (Status s = check_viewport_size(parts.viewport, (dir / kCalibrationFile).string()); !s.ok()) return s.error();
      parts.calibration = {{"source", (dir / kCalibrationFile).string()}};
      if (Result<cv::Mat> board = read_board_image(dir / kBoardImageFile, parts.viewport); !board.ok()) {
        return board.error();
      } else {
        parts.board_image = std::move(board).value();
      }
      Result<RadianceMap> map = load_radiance_map(dir / kMapDir);
      if (!map.ok()) return map.error();
      parts.map = std::make_shared<const RadianceMap>(std::move(*map));
      // For a person only: an image that does not read is left out.
      parts.debug = read_map_debug(dir / kMapDir);
      if (std::error_code ec; fs::is_regular_file(dir / kMapDir / kOverlayFile, ec)) {
        parts.calibration_overlay = cv::imread((dir / kMapDir / kOverlayFile).string(), cv::IMREAD_COLOR);
      }
      Result<Layers> layers = load_layers(dir / kLayersFile);
      if (!layers.ok()) return layers.error();
      parts.layers = std::move(*layers);
      if (parts.layers.size() != cv::Size(parts.viewport.intrinsics.width, parts.viewport.intrinsics.height)) {
        return fail(ErrorCode::kInvalidInput, (dir / kLayersFile).string() + ": layers of " +
                                                  size_text(parts.layers.size().width, parts.layers.size().height) +
                                                  " for a viewport of " +
                                                  size_text(parts.viewport.intrinsics.width,
                                                            parts.viewport.intrinsics.height));
      }
      const fs::path summary_file = dir / kSummaryFile;
      parts.summary = read_summary(summary_file);
      parts.board_exposure = saved_exposure(parts.summary, summary_file, "calibration", "board_exposure_us");
      parts.live_exposure = saved_exposure(parts.summary, summary_file, "layers", "live_exposure_us");
      parts.object_names = saved_object_names(parts.summary, summary_file);
      parts.summary.erase("objects");
      auto loaded = make_state(std::move(parts));
      // Saved for other objects: the map and calibration still hold, the layers do not.
      if (loaded->parts().object_names != object_names_) return rerender(*loaded, {}, {});
      return std::shared_ptr<const MapState>(loaded);
    } catch (const Error& e) {
      return fail(e.code(), e.what());
    } catch (const nlohmann::json::exception& e) {
      // A reader that let a JSON error through: the state is damaged, whichever file it was.
      return fail(ErrorCode::kInvalidInput, dir.string() + ": a saved file does not read as expected: " + e.what());
    } catch (const cv::Exception& e) {
      return fail(ErrorCode::kInvalidInput, dir.string() + ": a saved image does not read as expected: " + e.what());
    } catch (const std::exception& e) {
      return fail(ErrorCode::kInvalidInput, dir.string() + ": the saved state does not load: " + e.what());
    }
  }

 private:
  // The state of `parts`, for this pipeline's config.
  std::shared_ptr<const SatoState> make_state(SatoParts parts) const {
    parts.table_extent_m = config_.render.table_extent_m;
    return std::make_shared<const SatoState>(std::move(parts), response_);
  }

  Result<std::shared_ptr<const MapState>> build_or_throw(const BuildInput& input, const SatoState* previous,
                                                         const ProgressFn& progress, const std::stop_token& stop) {
    const Clock::time_point start = Clock::now();
    SatoParts parts;
    nlohmann::json stage_ms = nlohmann::json::object();
    if (input.capture_ms > 0) stage_ms["capture"] = input.capture_ms;

    // 1. The viewport's calibration: from the config's file, else kept from the state
    //    in use, else from the board.
    report(progress, "calibration", 0.0, stop);
    Clock::time_point t = Clock::now();
    calibrate(parts, input, previous, stop);
    stage_ms["calibration"] = ms_since(t);

    // 2. HDR merge of the brackets at C1 and C2, with one response for both.
    report(progress, "merge", 0.1, stop);
    t = Clock::now();
    if (input.captures.size() != 2) {
      throw Error(ErrorCode::kInvalidInput, "the map needs brackets at C1 and C2, got " +
                                                std::to_string(input.captures.size()));
    }
    std::vector<FisheyeCapture> captures;
    nlohmann::json merge_stats = nlohmann::json::array();
    std::optional<ResponseCurve> curve = fixed_curve_;
    const auto merge = [&](const FisheyeBracket& capture) {
      const std::string where = "cameras." + capture.camera + " at " + capture.position.tag;
      const RecordedBracket bracket = bracket_from_frames(capture.bracket, where).value();
      MergedCapture merged = merge_capture(bracket, capture_camera(capture.camera, capture.position).value(),
                                           config_.hdr, curve, lens_source_, where);
      merge_stats.push_back({{"position", capture.position.tag},
                             {"frames", capture.bracket.size()},
                             {"clipped_pixels", merged.clipped_pixels},
                             {"dark_pixels", merged.dark_pixels}});
      captures.push_back(std::move(merged.capture));
    };
    for (int k = 0; k < 2; ++k) {
      merge(input.captures[k]);
      report(progress, "merge", 0.1 + 0.1 * (k + 1), stop);
    }
    stage_ms["merge"] = ms_since(t);

    // 3. Omni-directional stereo, mesh and radiance; a lamp along the C1–C2 baseline
    // asks for the rig's further positions, one at a time, while it has no depth.
    report(progress, "map", 0.3, stop);
    t = Clock::now();
    MapBuildTrace trace;
    RadianceMap map = map_builder_->build(captures[0], captures[1], config_.map, &trace);
    for (const std::string& tag : input.extra_positions) {
      if (map.stats.bright_blobs_near_baseline <= map.stats.blobs_by_extra_view || !input.capture_extra) break;
      report(progress, "capture", 0.3, stop);
      module_logger("daemon")->info("a lamp lies along the C1–C2 baseline: taking the bracket at {}", tag);
      const Clock::time_point extra_start = Clock::now();
      Result<FisheyeBracket> bracket = input.capture_extra(tag);
      if (!bracket) {
        if (bracket.error().code == ErrorCode::kCancelled) throw Cancelled();
        module_logger("daemon")->warn("no bracket at {} for the lamps along the baseline: {}", tag,
                                      bracket.error().message);
        break;
      }
      merge(*bracket);
      stage_ms["capture." + tag] = ms_since(extra_start);
      map = map_builder_->build(captures[0], captures[1], config_.map, &trace,
                                std::span<const FisheyeCapture>(captures).subspan(2));
    }
    if (map.triangles.empty()) throw Error(ErrorCode::kRuntime, "the radiance map has no triangles");
    estimate_clipped_flux(map, parts);
    parts.debug = draw_map_debug(map, trace);
    parts.map = std::make_shared<const RadianceMap>(std::move(map));
    stage_ms["map"] = ms_since(t);
    for (const auto& [stage, ms] : parts.map->stats.stage_ms) stage_ms["map." + stage] = ms;

    // 4. The photometric link from the board, then the layers (the objects' undersides
    // see the table in the live frame, through the link).
    t = Clock::now();
    if (input.viewport_frame) {
      parts.live_exposure = frame_exposure(input.viewport_frame->exposure_us, input.viewport_frame->gain);
    } else if (previous != nullptr) {
      parts.live_exposure = previous->parts().live_exposure;
    }
    link_photometry(parts, previous);
    stage_ms["photometric_link"] = ms_since(t);
    if (input.viewport_frame) parts.table_image = viewport_bgr(*input.viewport_frame);
    const std::optional<TablePatch> table = table_for(parts);
    describe_build(parts, stage_ms, merge_stats, input.trigger);

    // 5. The layers in use relit under the new map, published at once, when their
    // transfer still holds; then the full render, which replaces them.
    t = Clock::now();
    const nlohmann::json relit = publish_relit(parts, previous, table, input, stage_ms, progress, stop);
    if (relit.value("published", false)) stage_ms["relight"] = ms_since(t);
    t = Clock::now();
    render(parts, table, progress, stop, 0.6);
    stage_ms["render"] = ms_since(t);
    stage_ms["total"] = ms_since(start);
    describe_build(parts, stage_ms, merge_stats, input.trigger);
    parts.summary["relight"] = relit;
    report(progress, "done", 1.0, stop);
    return std::shared_ptr<const MapState>(make_state(std::move(parts)));
  }

  // The summary's sections of a build: the calibration, the map's own statistics (as its
  // map.json holds them; its stage times are the daemon's stage_ms), the stages, the trigger.
  void describe_build(SatoParts& parts, const nlohmann::json& stage_ms, const nlohmann::json& merge_stats,
                      const std::string& trigger) const {
    parts.summary["calibration"] = parts.calibration;
    nlohmann::json map_summary = stats_to_json(parts.map->stats);
    map_summary.erase("stage_ms");
    map_summary["lens"] = lens_source_;
    map_summary["merge"] = merge_stats;
    parts.summary["map"] = std::move(map_summary);
    parts.summary["stage_ms"] = stage_ms;
    parts.summary["trigger"] = trigger;
    parts.object_names = object_names_;
  }

  // Relights the layers of `previous` under the new map of `parts` (calibrated and linked
  // as the full render will use them) and publishes that state through the builder. Only
  // when its transfer holds for this config; relight()'s refusal (a moved fisheye, moved
  // surfaces, a new lamp) or failure leaves the full render to do it. Returns what
  // happened, for the full state's summary: {"published": bool, "reason": ...}.
  nlohmann::json publish_relit(const SatoParts& parts, const SatoState* previous, const std::optional<TablePatch>& table,
                               const BuildInput& input, nlohmann::json stage_ms, const ProgressFn& progress,
                               const std::stop_token& stop) const {
    const auto skipped = [](const std::string& reason) {
      return nlohmann::json{{"published", false}, {"reason", reason}};
    };
    if (!config_.render.relight) return skipped("[render] relight is off");
    if (!input.publish_interim) return skipped("the builder takes no interim state");
    if (previous == nullptr) return skipped("no state in use");
    const SatoParts& old = previous->parts();
    if (!old.transfer) {
      return skipped("the state in use has no light transfer (loaded from disk, or rendered with relight off)");
    }
    if (old.transfer_objects != config_.objects || !(old.transfer_render == config_.render) ||
        !(old.viewport == parts.viewport)) {
      return skipped("the state in use was rendered for other objects, render options or viewport calibration");
    }
    report(progress, "relight", 0.6, stop);
    Result<RelightResult> relit = fail(ErrorCode::kInternal, "not relit");
    try {
      relit = relight(*old.transfer, *parts.map, table, stop);
    } catch (const Error& e) {
      relit = fail(e.code(), e.what());
    } catch (const cv::Exception& e) {
      relit = fail(ErrorCode::kInternal, std::string("OpenCV: ") + e.what());
    }
    if (!relit) {
      if (relit.error().code == ErrorCode::kCancelled || stop.stop_requested()) throw Cancelled();
      module_logger("daemon")->info("relight refused: {}; full render", relit.error().message);
      return skipped(relit.error().message);
    }
    SatoParts interim = parts;
    const std::array<float, 3> scale = parts.layers.photometric_scale;
    interim.layers = std::move(relit->layers);
    interim.layers.photometric_scale = scale;
    interim.transfer = old.transfer;  // it holds for the new map as it did for the old
    interim.transfer_objects = old.transfer_objects;
    interim.transfer_render = old.transfer_render;
    nlohmann::json scales = nlohmann::json::array();
    for (const Eigen::Vector3d& k : relit->scales) scales.push_back({k[0], k[1], k[2]});
    const nlohmann::json figures = {{"estimated_rel_error", relit->estimated_rel_error},
                                    {"relight_ms", 1000 * relit->seconds},
                                    {"components", transfer_components(*old.transfer)},
                                    {"transfer_bytes", transfer_memory_bytes(*old.transfer)},
                                    {"moved_share", relit->moved_share},
                                    {"new_bright_share", relit->new_bright_share}};
    interim.summary["layers"] = figures;
    interim.summary["layers"]["relit"] = true;
    interim.summary["layers"]["scales"] = scales;
    interim.summary["layers"]["photometric_scale"] = scale;
    interim.summary["layers"]["live_exposure_us"] = parts.live_exposure;
    interim.summary["layers"]["table"] = table ? "the viewport's frame" : "none";
    stage_ms["relight"] = 1000 * relit->seconds;
    interim.summary["stage_ms"] = stage_ms;
    input.publish_interim(make_state(std::move(interim)));
    nlohmann::json out = figures;
    out["published"] = true;
    return out;
  }

  // The board for the photometric link (and the calibration): the recording's
  // calibration frame on a replayed rig, else a live frame auto-exposed for the board,
  // else the newest live frame. Sets the image and its exposure; returns where it is from.
  std::string take_board_image(SatoParts& parts, const BuildInput& input) const {
    if (viewport_.driver == DriverKind::kReplay) {
      const Recording recording = Recording::open(viewport_.device).value();
      BoardImage board = recorded_calibration_frame(recording, viewport_.name).value();
      parts.board_image = std::move(board.bgr);
      parts.board_exposure = board.exposure;
      parts.board_taken_now = true;
      return recording.path_of(kManifestFile).string() + " (calibration frame)";
    }
    if (input.board_frame) {
      Result<Frame> frame = input.board_frame();
      if (frame.ok()) {
        parts.board_image = viewport_bgr(*frame);
        parts.board_exposure = frame_exposure(frame->exposure_us, frame->gain);
        parts.board_taken_now = true;
        return "the live viewport frame " + std::to_string(frame->sequence) + " (auto-exposed for the board)";
      }
      if (frame.error().code == ErrorCode::kCancelled) throw Cancelled();
      module_logger("daemon")->warn("{}; taking the newest live frame for the board", frame.error().message);
    }
    if (input.viewport_frame) {
      parts.board_image = viewport_bgr(*input.viewport_frame);
      parts.board_exposure = frame_exposure(input.viewport_frame->exposure_us, input.viewport_frame->gain);
      parts.board_taken_now = true;
      return "the live viewport frame " + std::to_string(input.viewport_frame->sequence);
    }
    throw Error(ErrorCode::kRuntime,
                "cameras." + viewport_.name + ": no viewport frame yet to calibrate from, and no intrinsics_file");
  }

  // The viewport's calibration from cameras.NAME.intrinsics_file, of the camera's size.
  Result<TsaiCamera> configured_viewport() const {
    Result<TsaiCamera> camera = load_tsai_camera(viewport_.intrinsics_file);
    if (!camera.ok()) return camera.error();
    if (Status s = check_viewport_size(*camera, viewport_.intrinsics_file); !s.ok()) return s.error();
    return camera;
  }

  // The fisheye camera at a capture position: the lens at the position's pose, which
  // must be finite (the stereo's rays and the mesh start from it).
  Result<FisheyeCamera> capture_camera(const std::string& camera, const CapturePosition& position) const {
    const std::string field = "cameras." + camera + ".positions." + position.tag;
    const CameraPose pose = CameraPose::from_config(position.position_m, position.rotation_deg);
    if (!pose.position_m.allFinite()) return fail(ErrorCode::kInvalidInput, field + ".position_m: not finite");
    if (!pose.world_from_camera.allFinite()) return fail(ErrorCode::kInvalidInput, field + ".rotation_deg: not finite");
    try {
      return FisheyeCamera(intrinsics_, pose);
    } catch (const Error& e) {
      return fail(e.code(), field + ": " + lens_source_ + ": " + e.what());
    }
  }

  void calibrate(SatoParts& parts, const BuildInput& input, const SatoState* previous,
                 const std::stop_token& stop) const {
    if (fixed_viewport_) {
      parts.viewport = *fixed_viewport_;
      parts.calibration = {{"source", viewport_.intrinsics_file}};
      if (previous != nullptr && !previous->parts().board_image.empty()) {
        parts.board_image = previous->parts().board_image;
        parts.board_exposure = previous->parts().board_exposure;
      } else {
        parts.calibration["board"] = take_board_image(parts, input);
      }
      parts.calibration["board_exposure_us"] = parts.board_exposure;
      return;
    }
    // Neither the camera nor the board moves: the calibration in use holds.
    if (previous != nullptr && check_viewport_size(previous->parts().viewport, "the state in use").ok()) {
      parts.viewport = previous->parts().viewport;
      parts.calibration = previous->parts().calibration;
      parts.calibration_overlay = previous->parts().calibration_overlay;
      parts.board_image = previous->parts().board_image;
      parts.board_exposure = previous->parts().board_exposure;
      return;
    }
    // The board lies on the table: in the recording's calibration frame when the rig is
    // replayed, else in the live frame at start-up.
    const std::string source = take_board_image(parts, input);
    const cv::Mat& image = parts.board_image;
    TsaiIntrinsics initial = TsaiIntrinsics::from_sensor(1, 1, 1, 1, image.cols, image.rows);
    initial.cx = 0.5 * (image.cols - 1);
    initial.cy = 0.5 * (image.rows - 1);
    BoardCalibration result;
    try {
      BoardCalibrationOptions options;
      options.tsai.centre_prior = centre_prior_from_name(viewport_.centre_prior).value_or(CentrePrior::kEstimated);
      options.tsai.centre_prior_px = viewport_.centre_prior_px;
      options.detection.stop = stop;
      result = calibrate_board_image(image, config_.board, initial, options);
    } catch (const Error& e) {
      if (e.code() == ErrorCode::kCancelled) throw Cancelled();
      throw Error(e.code(), source + ": " + e.what());
    }
    if (stop.stop_requested()) throw Cancelled();
    const CalibrationReport& r = result.calibration.report;
    if (!result.calibration.camera || r.verdict == CalibrationVerdict::kIllConditioned) {
      throw Error(ErrorCode::kInvalidInput, source + ": the calibration is ill-conditioned: " + r.reason);
    }
    parts.viewport = *result.calibration.camera;
    parts.calibration = calibration_report_to_json(r);
    parts.calibration["source"] = source;
    parts.calibration["board_exposure_us"] = parts.board_exposure;
    parts.calibration_overlay = draw_calibration_overlay(image, result, config_.board);
    module_logger("daemon")->info("calibrated the viewport from {}: {} dots, RMS {:.3f} px, {}", source,
                                  r.point_count, r.rms_px, std::string(verdict_name(r.verdict)));
  }

  // The table top the objects' undersides see: the newest live frame (else the board's)
  // through the photometric link of `parts` (set by link_photometry, or the state's).
  std::optional<TablePatch> table_for(const SatoParts& parts) const {
    const bool live_table = !parts.table_image.empty();
    const cv::Mat& table_frame = live_table ? parts.table_image : parts.board_image;
    if (table_frame.empty()) return std::nullopt;
    // The board's frame is at its own exposure: the scale for it is the live one's over
    // their ratio.
    std::array<float, 3> frame_scale = parts.layers.photometric_scale;
    const double ratio = live_table ? 1.0 : exposure_ratio(parts.live_exposure, parts.board_exposure);
    for (float& c : frame_scale) c = static_cast<float>(c / ratio);
    return table_patch_from_frame(table_frame, response_, frame_scale, parts.viewport, config_.render.table_extent_m);
  }

  void render(SatoParts& parts, const std::optional<TablePatch>& table, const ProgressFn& progress,
              const std::stop_token& stop, double from) const {
    report(progress, "render", from, stop);
    const std::array<float, 3> scale = parts.layers.photometric_scale;
    ViewportRender rendered = render_viewport(*parts.map, parts.viewport, objects_, config_.render, table, stop);
    parts.layers = std::move(rendered.layers);
    parts.layers.photometric_scale = scale;
    parts.object_names = object_names_;
    parts.transfer = std::move(rendered.transfer);
    parts.transfer_objects = config_.objects;
    parts.transfer_render = config_.render;
    const auto part = [](const RenderPartStats& p) {
      return nlohmann::json{{"rays", p.rays}, {"samples", p.samples}, {"cpu_s", p.cpu_seconds}};
    };
    const RenderStats& stats = rendered.stats;
    parts.summary["layers"] = {{"relit", false},
                               {"object_pixels", stats.object_pixels},
                               {"edge_pixels", stats.edge_pixels},
                               {"rays", stats.rays},
                               {"seconds", stats.seconds},
                               {"setup_seconds", stats.setup_seconds},
                               {"lattice_mean_pixels", stats.lattice_mean_pixels},
                               {"parts", {{"classify", part(stats.classify)},
                                          {"e1_grid", part(stats.e1_grid)},
                                          {"objects", part(stats.objects)},
                                          {"table", part(stats.table)}}},
                               {"method", rendered.choice.summary},
                               {"budget_met", rendered.choice.met},
                               {"photometric_scale", scale},
                               {"live_exposure_us", parts.live_exposure},
                               {"table", table ? "the viewport's frame" : "none"}};
    if (parts.transfer) {
      parts.summary["layers"]["transfer_bytes"] = transfer_memory_bytes(*parts.transfer);
      parts.summary["layers"]["components"] = transfer_components(*parts.transfer);
    }
    report(progress, "render", from + 0.9 * (1 - from), stop);
  }

  // The flux of the light FEV1 saturates on even at its shortest exposure, when it holds a
  // share worth it: from the board under this light and the rig's photometric
  // sensitivity (render/photometric_link.h). The map's clipped warning says what was done.
  void estimate_clipped_flux(RadianceMap& map, const SatoParts& parts) const {
    if (!(map.stats.clipped_flux_share_fev1 > kClippedShareOfNote)) return;
    // Below this the board is darker than the calibration expects even with the clipped
    // light at its bound: the sensitivity no longer holds (f − 1 is the board's few per
    // cent of repeatability over the clipped share of its light).
    constexpr double kMinFluxFactor = 0.8;
    const PhotometryOptions& photometry = config_.photometry;
    std::string outcome;
    if (!photometry.calibrated()) {
      outcome = "not estimated: the rig has no photometric calibration ([photometry] sensitivity, as a build with "
                "nothing clipped measures it)";
    } else if (parts.board_image.empty() || !parts.board_taken_now) {
      outcome = "not estimated: no image of the board under this light";
    } else if (!(parts.board_exposure > 0)) {
      outcome = "not estimated: the board frame's exposure is not known";
    } else {
      const BoardOptions& board = config_.board;
      const auto [unclipped, clipped] = map_board_irradiance_split(map, board_half_extent_m(board));
      BoardIrradiance at_bound = unclipped;
      for (std::size_t k = 0; k < at_bound.grid.size(); ++k) at_bound.grid[k] += clipped.grid[k];
      const Result<PhotometricLink> link =
          photometric_link_from_board(parts.board_image, response_, parts.viewport, board.albedo, at_bound);
      if (!link.ok()) {
        outcome = "not estimated: " + link.error().message;
      } else {
        const Eigen::Vector3d expected =
            Eigen::Vector3d(photometry.sensitivity[0], photometry.sensitivity[1], photometry.sensitivity[2]) *
            parts.board_exposure;
        const Eigen::Vector3d f = clipped_flux_factor(*link, expected, unclipped, clipped);
        char text[200];
        if (!f.allFinite() || f.minCoeff() < kMinFluxFactor) {
          std::snprintf(text, sizeof text,
                        "not estimated: the board is darker than [photometry] sensitivity expects even with the "
                        "clipped light at its bound (x%.2f): recalibrate it",
                        f.minCoeff());
        } else {
          const Eigen::Vector3d factor = f.cwiseMax(1.0);
          scale_clipped_radiance(map, factor);
          std::snprintf(text, sizeof text,
                        "its flux estimated from the board and [photometry] sensitivity: x%.2f, x%.2f, x%.2f (R, G, B)",
                        factor[0], factor[1], factor[2]);
        }
        outcome = text;
      }
    }
    module_logger("daemon")->info("clipped light ({:.0f} % of FEV1's at its bound): {}",
                                  100 * map.stats.clipped_flux_share_fev1, outcome);
    for (MapWarning& w : map.stats.warnings) {
      if (w.name == map_warning::kClipped) w.message += "; " + outcome;
    }
  }

  // Scale from map radiance to viewport linear values: the board's white against the
  // map's irradiance at the board; kept from the state in use when the board is gone.
  // Records the rig's photometric sensitivity the link shows, for [photometry].
  void link_photometry(SatoParts& parts, const SatoState* previous) const {
    if (previous != nullptr && !parts.board_taken_now) {
      // The board image is of an earlier light: against this map it would link a light
      // that is no longer there (the lamps switched off: the objects as bright as under
      // the old light). The cameras have not changed, so the last link holds, at the live
      // frames' exposure.
      const SatoParts& last = previous->parts();
      const double ratio = exposure_ratio(parts.live_exposure, last.live_exposure);
      parts.layers.photometric_scale = last.layers.photometric_scale;
      for (float& c : parts.layers.photometric_scale) c = static_cast<float>(c * ratio);
      nlohmann::json link = last.summary.value("photometric_link", nlohmann::json::object());
      link["kept_from_generation_before"] = true;
      parts.summary["photometric_link"] = link;
      return;
    }
    const BoardOptions& board = config_.board;
    const Eigen::Vector2d half = board_half_extent_m(board);
    Result<PhotometricLink> link = fail(ErrorCode::kNotFound, "no image of the board");
    if (!parts.board_image.empty()) {
      link = photometric_link_from_board(parts.board_image, response_, parts.viewport, board.albedo,
                                         map_board_irradiance(*parts.map, half));
    }
    if (link.ok()) {
      const MapBuildStats& stats = parts.map->stats;
      const Eigen::Vector3d sensitivity = link_sensitivity(*link, parts.board_exposure);
      // A calibration only from a board under the map's own light, nothing clipped.
      const bool calibrates = parts.board_taken_now && !(stats.clipped_flux_share_fev1 > kClippedShareOfNote) &&
                              sensitivity.minCoeff() > 0;
      parts.summary["photometric_link"] = {{"scale_board", link->scale},
                                           {"board_exposure_us", parts.board_exposure},
                                           {"sensitivity", std::array<double, 3>{sensitivity[0], sensitivity[1],
                                                                                 sensitivity[2]}},
                                           {"calibrates", calibrates}};
      // Linear values scale with exposure × gain: the link read on a board metered apart
      // holds for the live frames by their ratio.
      const double ratio = exposure_ratio(parts.live_exposure, parts.board_exposure);
      for (float& c : link->scale) c = static_cast<float>(c * ratio);
      parts.layers.photometric_scale = link->scale;
      if (ratio != 1) {
        module_logger("daemon")->info("photometric link: the board at {:g} us, the live frames at {:g} us: scale x {:.4g}",
                                      parts.board_exposure, parts.live_exposure, ratio);
      }
    } else if (previous != nullptr) {
      module_logger("daemon")->warn("photometric link: {}; keeping the last scale", link.error().message);
      parts.layers.photometric_scale = previous->parts().layers.photometric_scale;
    } else {
      throw Error(link.error().code, link.error().message);
    }
  }

  Status check_viewport_size(const TsaiCamera& camera, const std::string& source) const {
    const int w = camera.intrinsics.width, h = camera.intrinsics.height;
    if ((viewport_.width != 0 && w != viewport_.width) || (viewport_.height != 0 && h != viewport_.height)) {
      return fail(ErrorCode::kInvalidInput, source + ": calibrated for " + size_text(w, h) + ", but cameras." +
                                                viewport_.name + " is " + size_text(viewport_.width, viewport_.height));
    }
    return {};
  }

  static cv::Mat viewport_bgr(const Frame& frame) { return to_bgr8(frame.image, frame.pixel_format).value(); }

  static void report(const ProgressFn& progress, const char* phase, double fraction, const std::stop_token& stop) {
    if (stop.stop_requested()) throw Cancelled();
    if (progress) progress(phase, fraction);
  }


  static nlohmann::json read_summary(const fs::path& path) {
    nlohmann::json json = read_json_file(path).value();
    if (!json.is_object()) throw Error(ErrorCode::kInvalidInput, path.string() + ": not a JSON object");
    for (const char* section : {"calibration", "map", "layers", "stage_ms"}) {
      if (json.contains(section) && !json[section].is_object()) {
        throw Error(ErrorCode::kInvalidInput, path.string() + ": " + section + ": not a JSON object");
      }
    }
    return json;
  }

  // summary[section][key], an exposure × gain in µs: absent is 0 (not known); present, a
  // finite number in [0, kMaxSavedExposureUs].
  static double saved_exposure(const nlohmann::json& summary, const fs::path& path, const char* section,
                               const char* key) {
    // An hour: no frame of the rig is exposed longer, so more is a damaged number.
    constexpr double kMaxSavedExposureUs = 3.6e9;
    if (!summary.contains(section) || !summary[section].contains(key)) return 0;
    const nlohmann::json& v = summary[section][key];
    if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() < 0 ||
        v.get<double>() > kMaxSavedExposureUs) {
      throw Error(ErrorCode::kInvalidInput, fmt::format("{}: {}.{}: {}, expected µs in [0, {:g}]", path.string(),
                                                        section, key, v.dump(), kMaxSavedExposureUs));
    }
    return v.get<double>();
  }

  static std::vector<std::string> saved_object_names(const nlohmann::json& summary, const fs::path& path) {
    std::vector<std::string> names;
    if (!summary.contains("objects")) return names;
    const nlohmann::json& objects = summary["objects"];
    const auto bad = [&] { return Error(ErrorCode::kInvalidInput, path.string() + ": objects: not a list of names"); };
    if (!objects.is_array()) throw bad();
    for (const nlohmann::json& name : objects) {
      if (!name.is_string()) throw bad();
      names.push_back(name.get<std::string>());
    }
    return names;
  }

  // A saved state holds regular files, and one folder, the radiance map's: anything
  // else where a file should be (a folder, a device) is named before any reader meets it.
  static Status check_saved_files(const fs::path& dir) {
    std::error_code ec;
    for (const char* name : {kCalibrationFile, kLayersFile, kSummaryFile}) {
      if (!fs::exists(dir / name, ec)) return fail(ErrorCode::kInvalidInput, (dir / name).string() + ": missing");
    }
    if (!fs::is_directory(dir / kMapDir, ec)) {
      return fail(ErrorCode::kInvalidInput, (dir / kMapDir).string() + ": not a folder");
    }
    for (const fs::path& folder : {dir, dir / kMapDir}) {
      for (const auto& entry : fs::directory_iterator(folder, ec)) {
        if (entry.path() == dir / kMapDir || entry.is_regular_file(ec)) continue;
        return fail(ErrorCode::kInvalidInput, entry.path().string() + ": not a regular file");
      }
    }
    return {};
  }

  // The saved board image: absent is none; present, a readable 8-bit image of the
  // viewport's size (it is the viewport's view of the board).
  static Result<cv::Mat> read_board_image(const fs::path& path, const TsaiCamera& viewport) {
    std::error_code ec;
    if (!fs::exists(path, ec)) return cv::Mat();
    if (!fs::is_regular_file(path, ec)) return fail(ErrorCode::kInvalidInput, path.string() + ": not a regular file");
    cv::Mat image = cv::imread(path.string(), cv::IMREAD_COLOR);
    if (image.empty()) return fail(ErrorCode::kInvalidInput, path.string() + ": not a readable image");
    const int w = viewport.intrinsics.width, h = viewport.intrinsics.height;
    if ((w > 0 && image.cols != w) || (h > 0 && image.rows != h)) {
      return fail(ErrorCode::kInvalidInput, path.string() + ": image size: " + size_text(image.cols, image.rows) +
                                                ", but the calibration is for " + size_text(w, h));
    }
    return image;
  }

  // The fisheye lens (rig_inputs.h). The map is built with one lens model (its falloff
  // tables, the merge's image size), so a second fisheye camera must have the same lens.
  Status pick_lens() {
    Result<RecordedIntrinsics> lens = fisheye_lens(fisheye_);
    if (!lens.ok()) return lens.error();
    intrinsics_ = lens->intrinsics;
    lens_source_ = lens->source;
    for (const CameraOptions& c : config_.cameras) {
      if (c.role != CameraRole::kFisheye || c.name == fisheye_.name) continue;
      Result<RecordedIntrinsics> other = fisheye_lens(c);
      if (!other.ok()) return other.error();
      if (!(other->intrinsics == intrinsics_)) {
        auto lens_text = [](const RecordedIntrinsics& k) {
          return k.source + ", " + size_text(k.intrinsics.width, k.intrinsics.height);
        };
        return fail(ErrorCode::kInvalidInput, "cameras." + c.name + ": its lens (" + lens_text(*other) +
                                                  ") differs from cameras." + fisheye_.name + "'s (" +
                                                  lens_text(*lens) + "); the map is built with one fisheye lens");
      }
    }
    return {};
  }

  RigConfig config_;
  CameraOptions viewport_, fisheye_;
  ResponseLut response_;  // the viewport's: sRGB
  std::vector<VirtualObject> objects_;
  std::vector<std::string> object_names_;
  FisheyeIntrinsics intrinsics_;
  std::string lens_source_;
  std::optional<RadianceMapBuilder> map_builder_;
  std::optional<ResponseCurve> fixed_curve_;
  std::optional<TsaiCamera> fixed_viewport_;  // from cameras.NAME.intrinsics_file
};

}  // namespace

Result<std::unique_ptr<MapPipeline>> make_sato_pipeline(const RigConfig& config, const std::filesystem::path&) {
  const CameraOptions *viewport = nullptr, *fisheye = nullptr;
  for (const CameraOptions& c : config.cameras) {
    if (c.role == CameraRole::kViewport && viewport == nullptr) viewport = &c;
    if (c.role == CameraRole::kFisheye && fisheye == nullptr) fisheye = &c;
  }
  if (viewport == nullptr) return fail(ErrorCode::kInvalidInput, "cameras: the map pipeline needs a viewport camera");
  if (fisheye == nullptr) return fail(ErrorCode::kInvalidInput, "cameras: the map pipeline needs a fisheye camera");
  auto pipeline = std::make_unique<SatoPipeline>(config, *viewport, *fisheye);
  if (Status s = pipeline->prepare(); !s.ok()) return s.error();
  return std::unique_ptr<MapPipeline>(std::move(pipeline));
}

}  // namespace omnilux
