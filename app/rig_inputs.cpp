#include "app/rig_inputs.h"

#include <cmath>

#include "app/frame_convert.h"
#include "core/json_file.h"
#include "pipeline/map/radiance_map_io.h"

namespace omnilux {

Result<RecordedIntrinsics> recorded_fisheye_intrinsics(const Recording& recording, const std::string& camera) {
  for (const TruthFile& t : recording.manifest().truth) {
    if (t.file != "truth/truth.json") continue;
    const std::string path = recording.path_of(t.file).string();
    Result<nlohmann::json> read = read_json_file(path);
    if (!read.ok()) return read.error();
    const nlohmann::json* intrinsics = nullptr;
    try {
      const nlohmann::json* fisheye = json_member(json_object(*read, ""), "", "fisheye");
      if (!fisheye) break;
      const nlohmann::json* name = json_member(*fisheye, "fisheye", "name");
      if (name && json_string(*name, "fisheye.name") != camera) break;
      intrinsics = json_member(*fisheye, "fisheye", "intrinsics");
    } catch (const JsonFieldError& e) {
      return fail(ErrorCode::kInvalidInput, path + ": " + e.text());
    }
    if (!intrinsics) break;
    Result<FisheyeIntrinsics> k = fisheye_intrinsics_from_json(*intrinsics, path + ": fisheye.intrinsics");
    if (!k.ok()) return k.error();
    return RecordedIntrinsics{*k, path};
  }
  return fail(ErrorCode::kNotFound,
              recording.path_of(kManifestFile).string() + ": truth: no lens of fisheye camera '" + camera + "'");
}

Result<RecordedIntrinsics> fisheye_lens(const CameraOptions& fisheye) {
  if (!fisheye.intrinsics_file.empty()) {
    Result<nlohmann::json> json = read_json_file(fisheye.intrinsics_file);
    if (!json.ok()) return json.error();
    Result<FisheyeIntrinsics> k = fisheye_intrinsics_from_json(*json, fisheye.intrinsics_file);
    if (!k.ok()) return k.error();
    return RecordedIntrinsics{*k, fisheye.intrinsics_file};
  }
  if (fisheye.driver == DriverKind::kReplay) {
    Result<Recording> recording = Recording::open(fisheye.device);
    if (!recording.ok()) return recording.error();
    Result<RecordedIntrinsics> k = recorded_fisheye_intrinsics(*recording, fisheye.name);
    if (k.ok() || k.error().code != ErrorCode::kNotFound) return k;
  }
  if (fisheye.width <= 0 || fisheye.height <= 0) {
    return fail(ErrorCode::kInvalidInput,
                "cameras." + fisheye.name + ": give intrinsics_file, or width and height for an ideal lens");
  }
  constexpr double kIdealFovDeg = 180;
  return RecordedIntrinsics{FisheyeIntrinsics::equidistant(fisheye.width, fisheye.height, kIdealFovDeg),
                            "an ideal equidistant 180° lens"};
}

namespace {

Result<BoardImage> board_image(const Recording& recording, const RecordedFrame& f) {
  Result<cv::Mat> image = recording.load_image(f);
  if (!image.ok()) return image.error();
  const std::string source = recording.path_of(f.file).string();
  Result<cv::Mat> bgr = to_bgr8(*image, f.pixel_format);
  if (!bgr.ok()) return fail(bgr.error().code, source + ": " + bgr.error().message);
  return BoardImage{std::move(*bgr), frame_exposure(f.exposure_us, f.gain), source};
}

}  // namespace

Result<BoardImage> recorded_calibration_frame(const Recording& recording, const std::string& camera) {
  const RecordingManifest& m = recording.manifest();
  const std::vector<std::size_t> frames = m.frames_of(camera, FrameRole::kCalibration);
  if (frames.empty()) {
    return fail(ErrorCode::kNotFound, recording.path_of(kManifestFile).string() + ": frames: camera '" + camera +
                                          "' has no calibration frame");
  }
  return board_image(recording, m.frames[frames.front()]);
}

Result<std::vector<BoardImage>> recorded_calibration_views(const Recording& recording, const std::string& camera) {
  const RecordingManifest& m = recording.manifest();
  std::vector<BoardImage> views;
  for (std::size_t i : m.frames_of(camera, FrameRole::kCalibrationView)) {
    Result<BoardImage> view = board_image(recording, m.frames[i]);
    if (!view.ok()) return view.error();
    views.push_back(std::move(view).value());
  }
  return views;
}

double frame_exposure(double exposure_us, double gain) {
  if (!(exposure_us > 0) || !std::isfinite(exposure_us)) return 0;
  return exposure_us * (gain > 0 && std::isfinite(gain) ? gain : 1.0);
}

}  // namespace omnilux
