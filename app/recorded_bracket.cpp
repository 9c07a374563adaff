#include "app/recorded_bracket.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/log.h"
#include "pipeline/hdr/hdr_cfa.h"
#include "pipeline/hdr/response_recovery.h"

namespace omnilux {
namespace {

// Applied exposures that differ from the requested ones by more than this are worth a
// note: the merge uses the applied ones either way.
constexpr double kExposureMismatchNote = 0.01;

}  // namespace

std::optional<CfaPattern> cfa_of(PixelFormat format) {
  if (!pixel_format_is_bayer(format)) return std::nullopt;
  return parse_cfa_pattern(bayer_order(format));
}

Result<RecordedBracket> bracket_from_frames(const std::vector<Frame>& frames, const std::string& where) {
  if (frames.empty()) return fail(ErrorCode::kInvalidInput, where + ": the bracket has no frames");
  const PixelFormat format = frames.front().pixel_format;
  if (format == PixelFormat::kYuyv) {
    return fail(ErrorCode::kInvalidInput, where + ": pixel_format: yuyv brackets cannot be merged");
  }
  RecordedBracket out;
  out.cfa = cfa_of(format).value_or(CfaPattern::kNone);
  for (const Frame& f : frames) {
    const std::string name = where + ": frame " + std::to_string(f.sequence);
    if (f.pixel_format != format) {
      return fail(ErrorCode::kInvalidInput, name + ": pixel_format differs from the bracket's first frame");
    }
    cv::Mat bgr = f.image;
    if (f.pixel_format == PixelFormat::kRgb8) cv::cvtColor(f.image, bgr, cv::COLOR_RGB2BGR);
    double exposure_us = f.exposure_us;
    if (f.gain > 0) exposure_us *= f.gain;
    if (f.requested_exposure_us > 0 &&
        std::abs(f.exposure_us / f.requested_exposure_us - 1) > kExposureMismatchNote) {
      module_logger("daemon")->info("{}: applied exposure {} µs, requested {} µs: merging with the applied one",
                                    name, f.exposure_us, f.requested_exposure_us);
    }
    out.frames.push_back({bgr, exposure_us, name});
  }
  return out;
}

Result<RecordedBracket> load_recorded_bracket(const Recording& recording, const std::string& camera,
                                              const std::string& position, int state) {
  const RecordingManifest& m = recording.manifest();
  const std::string where = recording.path_of(kManifestFile).string() + ": ";
  const RecordedCamera* cam = m.find_camera(camera);
  if (cam == nullptr) return fail(ErrorCode::kInvalidInput, where + "cameras: no camera named '" + camera + "'");
  const std::vector<std::size_t> indices = m.frames_of(camera, FrameRole::kBracket, position, state);
  if (indices.empty()) {
    return fail(ErrorCode::kInvalidInput, where + "frames: no bracket of camera '" + camera + "' at position '" +
                                              position + "'" +
                                              (state > 0 ? " in light state " + std::to_string(state) : ""));
  }
  if (cam->pixel_format == PixelFormat::kYuyv) {
    return fail(ErrorCode::kInvalidInput, where + "cameras." + camera + ".pixel_format: yuyv brackets cannot be merged");
  }
  std::vector<Frame> frames;
  for (std::size_t i : indices) {
    const RecordedFrame& f = m.frames[i];
    Result<cv::Mat> image = recording.load_image(f);
    if (!image.ok()) return image.error();
    Frame frame;
    frame.image = *image;
    frame.pixel_format = f.pixel_format;
    frame.width = image->cols;
    frame.height = image->rows;
    frame.requested_exposure_us = f.requested_exposure_us;
    frame.exposure_us = f.exposure_us;
    frame.gain = f.gain;
    frame.sequence = f.sequence;
    frame.camera = camera;
    frames.push_back(std::move(frame));
  }
  Result<RecordedBracket> out = bracket_from_frames(frames, where + "cameras." + camera + " at " + position);
  if (!out.ok()) return out;
  // Messages name the recorded files.
  for (std::size_t k = 0; k < indices.size(); ++k) out->frames[k].name = m.frames[indices[k]].file;
  return out;
}

ResponseCurve response_for(const std::vector<BracketFrame>& frames, const HdrOptions& options) {
  if (frames.empty()) throw Error(ErrorCode::kInvalidInput, "an empty bracket has no response");
  switch (options.response) {
    case ResponseMode::kFile: return load_response(options.response_file).value();
    case ResponseMode::kRecover: return recover_response(frames, options);
    case ResponseMode::kLinear: break;
  }
  const cv::Mat& first = frames.front().image;
  const int channels = options.cfa != CfaPattern::kNone ? 3 : first.channels();
  return ResponseCurve::linear(resolve_levels(options, container_bits(first)), channels);
}

MergedCapture merge_capture(const RecordedBracket& bracket, const FisheyeCamera& camera, HdrOptions options,
                            std::optional<ResponseCurve>& curve, const std::string& lens_source,
                            const std::string& where) {
  options.cfa = bracket.cfa;
  if (!curve) curve = response_for(bracket.frames, options);
  HdrImage image = merge_bracket(bracket.frames, *curve, options);
  const cv::Size lens(camera.intrinsics().width, camera.intrinsics().height);
  if (image.radiance.size() != lens) {
    auto text = [](const cv::Size& s) { return std::to_string(s.width) + "x" + std::to_string(s.height); };
    throw Error(ErrorCode::kInvalidInput, where + ": frames of " + text(image.radiance.size()) + " but the lens (" +
                                              lens_source + ") is " + text(lens));
  }
  return {FisheyeCapture(image.radiance, camera, image.mask), image.clipped_pixels, image.dark_pixels};
}

}  // namespace omnilux
