// The heavy work the daemon drives, behind two small interfaces so that the runtime
// (threads, triggers, persistence, failures) is tested with fakes and the real method
// plugs in (app/sato_pipeline.h):
//
// - MapState: everything the live composite needs (calibration, radiance map, layers),
//   immutable once built. The map builder publishes a new one with an atomic swap of a
//   std::shared_ptr<const MapState>; the compositor applies whichever is current to
//   each live frame, so the live feed never waits for a rebuild.
// - MapPipeline: builds a MapState from fresh fisheye brackets, re-renders one for a
//   changed config, and loads a saved one. It runs on the map builder's thread and
//   returns failures as results: implementations catch omnilux::Error at this boundary.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <stop_token>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "config/rig_config.h"
#include "core/enum_names.h"
#include "core/result.h"
#include "drivers/frame.h"

namespace omnilux {

// The images a person checks a state by (the console), 8-bit BGR: the two fisheye images
// tone-mapped, the features and matches on each, the stereo mesh over FEV1, the board
// calibration's overlay, and the viewport's layers (object coverage, grey; the shadow
// ratio, clamped to [0, 1]).
enum class MapView { kFev1, kFev2, kFeatures, kMatches, kMesh, kCalibration, kCoverage, kShadow };
inline constexpr EnumNames<MapView, 8> kMapViewNames{{{MapView::kFev1, "fev1"},
                                                      {MapView::kFev2, "fev2"},
                                                      {MapView::kFeatures, "features"},
                                                      {MapView::kMatches, "matches"},
                                                      {MapView::kMesh, "mesh"},
                                                      {MapView::kCalibration, "calibration"},
                                                      {MapView::kCoverage, "coverage"},
                                                      {MapView::kShadow, "shadow"}}};

// A light probe for a person: the radiance map seen from above a table point, as a
// tone-mapped equirectangular image (8-bit BGR, z up, the `probe` export's convention).
struct ProbePreview {
  cv::Mat image;
  std::array<double, 3> at_m = {0, 0, 0};  // where it looks from, world frame
};

class MapState {
 public:
  virtual ~MapState() = default;

  // Compositor thread, once per live frame: composites the virtual objects into the
  // 8-bit BGR frame, writing `out` (allocated to the frame's size; the frame itself is
  // left as it is, since a camera buffer may be shared). Must be cheap (it bounds the
  // live frame rate) and safe to call from one thread while others read the state.
  virtual Status composite(const cv::Mat& frame_bgr8, cv::Mat& out) const = 0;

  // The viewport's 8-bit code -> linear value table (256 entries) for linear outputs
  // (EXR); null: the frames are taken as sRGB.
  virtual std::shared_ptr<const std::vector<float>> linear_lut() const { return nullptr; }

  // Map-builder thread: writes every file load() needs into `dir`, an empty folder.
  virtual Status save(const std::filesystem::path& dir) const = 0;

  // What it was built from and the build's statistics, for /status and the state's
  // manifest: {"calibration": {...}, "map": {...}, "layers": {...}, "stage_ms": {...}}.
  // A relit state's "layers" has "relit": true and "estimated_rel_error".
  virtual nlohmann::json summary() const = 0;

  // Any thread: the image `view` of this state; empty when the state has none (a state
  // calibrated from a file has no calibration overlay, for example). Cheap: made once;
  // the pixels are the state's own, to be read only.
  virtual cv::Mat view(MapView view) const {
    (void)view;
    return {};
  }

  // Any thread (not the compositor's: it renders, tens of milliseconds): the probe above
  // the table point the viewport's pixel (x, y) sees. kInvalidArgument, saying why, for
  // a pixel off the image or one that does not see the table; kUnsupported for a
  // state that cannot.
  virtual Result<ProbePreview> probe_preview(double x, double y) const {
    (void)x;
    (void)y;
    return fail(ErrorCode::kUnsupported, "this map state has no radiance map to probe");
  }
};

// One bracket of a fisheye camera at one of the paper's capture positions.
struct FisheyeBracket {
  std::string camera;         // CameraOptions::name
  CapturePosition position;   // where it was taken ("C1", "C2", ...) and the pose
  std::vector<Frame> bracket;  // one frame per exposure, increasing, tagged as applied
};

struct BuildInput {
  std::vector<FisheyeBracket> captures;         // C1 first, then C2
  std::shared_ptr<const Frame> viewport_frame;  // the newest live frame; null if none yet
  std::string trigger;                          // why: "startup", "interval", "light", "request", "config"
  // Takes a live viewport frame of the board auto-exposed for it, for a calibration from
  // the board (called only then, on the builder's thread); empty: the rig cannot.
  std::function<Result<Frame>()> board_frame;
  // The further capture positions (C3 ...) and how to take a bracket at one, for a map
  // that asks for a third view (a lamp along the C1–C2 baseline); on the builder's thread.
  std::vector<std::string> extra_positions;
  std::function<Result<FisheyeBracket>(const std::string& tag)> capture_extra;
  // How long the brackets at C1 and C2 took, ms: the build's first stage.
  double capture_ms = 0;
  // Publishes a state before build() returns (the layers relit under the new light while
  // the full render runs), as the builder publishes any (a new generation, /status) but
  // not saved: the state build() returns replaces it and is saved. On the builder's
  // thread; empty: the builder takes no early state.
  std::function<void(std::shared_ptr<const MapState>)> publish_interim;
};

// Reports a build's progress: the current phase and the fraction of the whole in [0, 1].
using ProgressFn = std::function<void(const std::string& phase, double fraction)>;

class MapPipeline {
 public:
  virtual ~MapPipeline() = default;

  // Builds a new state from fresh captures. `previous` (null when there is none) is the
  // state in use, whose calibration (and light transfer) may be reused. Returns
  // kCancelled soon after `stop` is requested, whether or not an interim state was
  // published.
  virtual Result<std::shared_ptr<const MapState>> build(const BuildInput& input, const MapState* previous,
                                                        const ProgressFn& progress, const std::stop_token& stop) = 0;

  // The same map and calibration, re-rendered for this pipeline's config (objects or
  // render options changed): no new captures. kUnsupported when the change needs a
  // full build (the board, the map options or the cameras changed).
  virtual Result<std::shared_ptr<const MapState>> rerender(const MapState& previous, const ProgressFn& progress,
                                                           const std::stop_token& stop) = 0;

  // A state saved by MapState::save(). kInvalidInput (naming the file) when it is
  // damaged or does not fit this pipeline's config.
  virtual Result<std::shared_ptr<const MapState>> load(const std::filesystem::path& dir) = 0;
};

// Builds the pipeline of a config; `config_file` resolves its relative paths.
using PipelineFactory = std::function<Result<std::unique_ptr<MapPipeline>>(const RigConfig& config,
                                                                          const std::filesystem::path& config_file)>;

}  // namespace omnilux
