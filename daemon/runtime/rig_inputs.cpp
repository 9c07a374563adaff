#include "daemon/runtime/rig_inputs.h"

#include "core/json_file.h"
#include "daemon/runtime/frame_convert.h"
#include "pipeline/radiance_map_io.h"

namespace omnilux {

Result<RecordedIntrinsics> recorded_fisheye_intrinsics(const Recording& recording, const std::string& camera) {
  for (const TruthFile& t : recording.manifest().truth) {
    if (t.file != "truth/truth.json") continue;
    const std::string path = recording.path_of(t.file).string();
    Result<nlohmann::json> read = read_json_file(path);
    if (!read.ok()) return read.error();
    const nlohmann::json& truth = *read;
    if (!truth.contains("fisheye") || !truth["fisheye"].contains("intrinsics") ||
        truth["fisheye"].value("name", camera) != camera) {
      break;
    }
    Result<FisheyeIntrinsics> k = fisheye_intrinsics_from_json(truth["fisheye"]["intrinsics"], path + ": fisheye.intrinsics");
    if (!k.ok()) return k.error();
    return RecordedIntrinsics{*k, path};
  }
  return fail(ErrorCode::kNotFound,
              recording.path_of(kManifestFile).string() + ": truth: no lens of fisheye camera '" + camera + "'");
}

Result<cv::Mat> recorded_calibration_frame(const Recording& recording, const std::string& camera) {
  const RecordingManifest& m = recording.manifest();
  const std::vector<std::size_t> frames = m.frames_of(camera, FrameRole::kCalibration);
  if (frames.empty()) {
    return fail(ErrorCode::kNotFound, recording.path_of(kManifestFile).string() + ": frames: camera '" + camera +
                                          "' has no calibration frame");
  }
  const RecordedFrame& f = m.frames[frames.front()];
  Result<cv::Mat> image = recording.load_image(f);
  if (!image.ok()) return image.error();
  return to_bgr8(*image, f.pixel_format);
}

}  // namespace omnilux
