#include "sim/sim_bracket.h"

#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "pipeline/hdr/auto_exposure.h"
#include "pipeline/hdr/hdr_cfa.h"
#include "pipeline/hdr/hdr_options.h"
#include "pipeline/map/map_options.h"

namespace omnilux {

SimBracket sim_fisheye_bracket(const SimRig& rig, const std::string& tag) {
  const FisheyeSimOptions& f = rig.options().fisheye;
  SimBracket out;
  const FisheyeCamera& camera = rig.fisheye_camera(tag);
  out.gain = f.gain;
  if (!f.exposures_us.empty()) {
    out.exposures_us = f.exposures_us;
    return out;
  }
  BracketPlanning planning;
  planning.limits = {f.min_exposure_us, f.max_exposure_us, ExposureLimits{}.max_frames, f.max_gain / f.gain};
  planning.roi = camera.field_mask(MapOptions{}.theta_max_deg * std::numbers::pi / 180.0);
  std::uint64_t index = kSimMeteringNoiseIndex;
  const MeterFn meter = [&](double exposure_us) {
    const ShutterAndGain taken = shutter_and_gain(exposure_us, planning.limits);
    // As the merge takes the frames: B, G, R.
    cv::Mat frame = rig.fisheye_frame(tag, index++, {taken.exposure_us, f.gain * taken.gain}, f.pixel_format);
    if (f.pixel_format == PixelFormat::kRgb8) cv::cvtColor(frame, frame, cv::COLOR_RGB2BGR);
    return MeteringFrame{frame, taken.exposure_us * taken.gain};
  };
  if (pixel_format_is_bayer(f.pixel_format)) {
    planning.hdr.cfa = parse_cfa_pattern(bayer_order(f.pixel_format)).value_or(CfaPattern::kNone);
  }
  const MeteredPlan metered = plan_bracket_for(meter, planning);
  out.planned = true;
  out.plan = metered.plan;
  out.exposures_us = metered.plan.exposures_us;
  out.gain = f.gain * metered.plan.gain;
  out.metered_us = metered.metered_us;
  return out;
}

SimCalibrationExposure sim_calibration_exposure(const SimRig& rig) {
  const ViewportSimOptions& v = rig.options().viewport;
  SimCalibrationExposure out;
  if (v.calibration_exposure_us > 0) {
    out.exposure_us = v.calibration_exposure_us;
    return out;
  }
  std::uint64_t index = kSimMeteringNoiseIndex;
  const MeterFn meter = [&](double exposure_us) {
    return MeteringFrame{rig.viewport_frame(index++, {exposure_us, v.gain}, true, PixelFormat::kBgr8), exposure_us};
  };
  // The daemon's viewport response: sRGB, 8 bits.
  const ResponseCurve curve = ResponseCurve::srgb(SensorLevels{}, 3);
  const double first = v.exposure_us > 0 ? v.exposure_us : std::sqrt(v.min_exposure_us * v.max_exposure_us);
  const AutoExposure ae = auto_expose(meter, first, curve, {v.min_exposure_us, v.max_exposure_us, 1});
  out.exposure_us = ae.exposure_us;
  out.metered = true;
  out.tried_us = ae.tried_us;
  out.limited = ae.limited;
  return out;
}

double sim_live_exposure_us(const SimRig& rig) {
  const ViewportSimOptions& v = rig.options().viewport;
  return v.exposure_us > 0 ? v.exposure_us : sim_calibration_exposure(rig).exposure_us;
}

std::vector<BracketFrame> sim_bracket_frames(const SimRig& rig, const std::string& tag) {
  const SimBracket bracket = sim_fisheye_bracket(rig, tag);
  std::vector<BracketFrame> frames;
  for (std::size_t k = 0; k < bracket.exposures_us.size(); ++k) {
    // As the daemon merges them: exposure × gain (app/recorded_bracket.h).
    const double exposure = bracket.exposures_us[k];
    frames.push_back({rig.fisheye_frame(tag, k, {exposure, bracket.gain}, PixelFormat::kBgr8), exposure * bracket.gain,
                      tag + "/" + std::to_string(k)});
  }
  return frames;
}

}  // namespace omnilux
