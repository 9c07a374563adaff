#include "runtime/bracket_capture.h"

#include <cmath>
#include <optional>

#include <fmt/format.h>

#include "app/frame_convert.h"
#include "app/recorded_bracket.h"
#include "core/error.h"

namespace omnilux {

ExposureLimits bracket_limits(const CameraOptions& options, const CameraCapabilities& capabilities) {
  ExposureLimits limits;
  if (capabilities.min_exposure_us > 0) limits.min_exposure_us = capabilities.min_exposure_us;
  if (capabilities.max_exposure_us > 0) limits.max_exposure_us = capabilities.max_exposure_us;
  if (options.min_exposure_us > 0) limits.min_exposure_us = options.min_exposure_us;
  if (options.max_exposure_us > 0) limits.max_exposure_us = options.max_exposure_us;
  if (limits.max_exposure_us < limits.min_exposure_us) limits.max_exposure_us = limits.min_exposure_us;
  const double max_gain = options.max_gain > 0 ? options.max_gain : capabilities.max_gain;
  if (capabilities.gain_control && options.gain > 0 && max_gain > options.gain) limits.max_gain = max_gain / options.gain;
  return limits;
}

namespace {

// Frames at `exposures_us` with the gain `factor` times the configured one, which is
// set back afterwards (also when the capture fails).
Result<std::vector<Frame>> capture_at_gain(Camera& camera, const std::vector<double>& exposures_us, double factor,
                                           const BracketOptions& bracket) {
  if (factor == 1) return camera.capture_bracket(exposures_us, bracket);
  const double configured = camera.options().gain;
  if (Status s = camera.set_gain(configured * factor); !s) return s.error();
  Result<std::vector<Frame>> frames = camera.capture_bracket(exposures_us, bracket);
  if (Status s = camera.set_gain(configured); !s && frames.ok()) return s.error();
  return frames;
}

}  // namespace

Result<TakenBracket> take_bracket(Camera& camera, const std::string& tag, BracketPlanning planning,
                                  const BracketOptions& bracket) {
  if (Status s = camera.select_position(tag); !s) return s.error();
  TakenBracket taken;
  std::vector<double> exposures;
  double gain = 1;  // over the configured one
  if (std::optional<std::vector<double>> recorded = camera.recorded_bracket(tag)) {
    exposures = std::move(*recorded);
    taken.source = "recorded";
  } else if (!camera.options().exposures_us.empty()) {
    exposures = camera.options().exposures_us;
    taken.source = "configured";
  } else {
    planning.limits = bracket_limits(camera.options(), camera.capabilities());
    const std::string where = "cameras." + camera.name() + " at " + tag;
    const MeterFn meter = [&](double exposure_us) {
      const ShutterAndGain shot = shutter_and_gain(exposure_us, planning.limits);
      Result<std::vector<Frame>> frames = capture_at_gain(camera, {shot.exposure_us}, shot.gain, bracket);
      if (!frames) throw Error(frames.error().code, frames.error().message);
      const Frame& f = frames->front();
      const RecordedBracket input = bracket_from_frames(*frames, where + ": metering").value();
      // What the frame was taken with, at the configured gain.
      const double gain = f.gain > 0 && camera.options().gain > 0 ? f.gain / camera.options().gain : shot.gain;
      return MeteringFrame{input.frames.front().image, (f.exposure_us > 0 ? f.exposure_us : shot.exposure_us) * gain};
    };
    try {
      if (const auto frame_cfa = cfa_of(camera.configuration().pixel_format)) planning.hdr.cfa = *frame_cfa;
      taken.plan = plan_bracket_for(meter, planning);
    } catch (const Error& e) {
      return fail(e.code(), where + ": planning the bracket: " + e.what());
    }
    exposures = taken.plan->plan.exposures_us;
    gain = taken.plan->plan.gain;
    taken.source = "planned";
  }
  Result<std::vector<Frame>> frames = capture_at_gain(camera, exposures, gain, bracket);
  if (!frames) return frames.error();
  taken.frames = std::move(frames).value();
  return taken;
}

Result<AutoExposedFrame> take_auto_exposed_frame(Camera& camera, const BracketOptions& bracket) {
  const ExposureLimits limits = bracket_limits(camera.options(), camera.capabilities());
  const double streaming = camera.configuration().exposure_us;
  const double first = streaming > 0 ? streaming : std::sqrt(limits.min_exposure_us * limits.max_exposure_us);
  AutoExposedFrame out;
  std::optional<Frame> last;
  const MeterFn meter = [&](double exposure_us) {
    Result<std::vector<Frame>> frames = camera.capture_bracket({exposure_us}, bracket);
    if (!frames) throw Error(frames.error().code, frames.error().message);
    last = std::move(frames->front());
    Result<cv::Mat> bgr = to_bgr8(last->image, last->pixel_format);
    if (!bgr) throw Error(bgr.error().code, bgr.error().message);
    return MeteringFrame{*bgr, last->exposure_us > 0 ? last->exposure_us : exposure_us};
  };
  try {
    // The viewport's frames are taken as sRGB (render/response_lut.h).
    const AutoExposure ae = auto_expose(meter, first, ResponseCurve::srgb(SensorLevels{}, 3), limits);
    out.tried_us = ae.tried_us;
    out.converged = ae.converged;
  } catch (const Error& e) {
    if (e.code() != ErrorCode::kUnsupported || last) {
      return fail(e.code(), "cameras." + camera.name() + ": auto-exposing the board's frame: " + e.what());
    }
    // No exposure control: the next frame as the camera gives it.
    if (camera.state() == CameraState::kStreaming) {
      Result<Frame> frame = camera.next_frame(bracket.frame_timeout);
      if (!frame) return frame.error();
      last = std::move(frame).value();
    }
  }
  if (!last) return fail(ErrorCode::kRuntime, "cameras." + camera.name() + ": no frame of the board");
  out.frame = std::move(*last);
  return out;
}

std::string describe_bracket(const TakenBracket& taken, const std::string& tag) {
  if (taken.frames.empty()) return fmt::format("no bracket at {}", tag);
  std::string text = fmt::format("bracket at {}: {} exposures, {:g} to {:g} us ({}", tag, taken.frames.size(),
                                 taken.frames.front().exposure_us, taken.frames.back().exposure_us, taken.source);
  if (taken.plan) {
    text += fmt::format(" from {} metering frames", taken.plan->metered_us.size());
    const BracketPlan& p = taken.plan->plan;
    if (p.gain > 1) text += fmt::format(", the gain raised {:.2g}x past the longest exposure", p.gain);
    if (p.short_end_limited && p.short_end_unknown) text += "; the shortest exposure still saturates";
    if (p.long_end_limited && p.long_end_unknown) text += "; the longest still leaves black pixels";
    if (p.frames_limited) text += "; steps widened to the frame limit";
  }
  return text + ")";
}

}  // namespace omnilux
