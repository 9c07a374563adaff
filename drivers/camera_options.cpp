#include "drivers/camera_options.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <set>

#include "core/checks.h"

namespace omnilux {

const std::vector<std::string>& capture_tags() {
  static const std::vector<std::string> tags = {"C1", "C2", "C3", "C4", "C5", "C6", "C7", "C8", "C9"};
  return tags;
}

bool is_capture_tag(std::string_view tag) {
  return std::find(capture_tags().begin(), capture_tags().end(), tag) != capture_tags().end();
}
namespace {

bool valid_name(const std::string& name) {
  return !name.empty() && std::all_of(name.begin(), name.end(), [](unsigned char c) {
    return std::isalnum(c) || c == '_' || c == '-';
  });
}

}  // namespace

Problems CameraOptions::validate() const {
  Problems problems;
  auto problem = [&](std::string field, std::string message) {
    problems.push_back({std::move(field), std::move(message)});
  };
  if (!valid_name(name)) problem("name", "must be a non-empty word of letters, digits, '_' or '-'");
  check::integer(problems, "width", width, 0, check::kMaxImageSidePx, "px (0: the driver's default)");
  check::integer(problems, "height", height, 0, check::kMaxImageSidePx, "px (0: the driver's default)");
  if ((width == 0) != (height == 0)) problem(width == 0 ? "width" : "height", "set width and height together");
  check::number(problems, "exposure_us", exposure_us, check::kExposureUs);
  check::number(problems, "gain", gain, check::kGain);
  check::number(problems, "frame_rate_hz", frame_rate_hz, check::kFrameRateHz);
  if (centre_prior == "sigma") {
    check::number(problems, "centre_prior_px", centre_prior_px, {0, check::kPixelOffsetPx.hi, "px (a sigma)", true});
  } else if (centre_prior != "estimated" && centre_prior != "none") {
    problem("centre_prior", "must be \"estimated\", \"none\" or \"sigma\"");
  } else if (centre_prior_px != 0) {
    problem("centre_prior_px", "applies only with centre_prior = \"sigma\"");
  }

  for (std::size_t i = 0; i < exposures_us.size(); ++i) {
    if (!check::number(problems, "exposures_us[" + std::to_string(i) + "]", exposures_us[i],
                       check::kPositiveExposureUs)) {
      break;
    }
    if (i > 0 && !(exposures_us[i] > exposures_us[i - 1])) {
      problem("exposures_us", "must be strictly increasing");
      break;
    }
  }

  const bool min_ok = check::number(problems, "min_exposure_us", min_exposure_us, check::kExposureUs);
  const bool max_ok = check::number(problems, "max_exposure_us", max_exposure_us, check::kExposureUs);
  if (min_ok && max_ok && max_exposure_us > 0 && min_exposure_us > max_exposure_us) {
    problem("max_exposure_us", "must be at least min_exposure_us");
  }
  if (check::number(problems, "max_gain", max_gain, {0, check::kGain.hi, "(0: the camera's)"}) && max_gain > 0 &&
      max_gain < gain) {
    problem("max_gain", "must be at least gain");
  }

  check::number(problems, "replay.start_s", replay.start_s, check::kTimelineS);
  const FaultOptions& f = faults;
  for (auto [value, field] : {std::pair{f.drop_frame, "faults.drop_frame"}, {f.corrupt_frame, "faults.corrupt_frame"},
                              {f.disconnect_frame, "faults.disconnect_frame"}, {f.delay_frame, "faults.delay_frame"}}) {
    if (value < -1) problem(field, "must be a frame number (from 0), or -1 for none");
  }
  // A delay past a minute is no late frame but a dead camera: faults.disconnect_frame says that.
  check::number(problems, "faults.delay_ms", f.delay_ms, {0, 60000, "ms"});
  if (f.delay_frame >= 0 && f.delay_ms == 0) problem("faults.delay_ms", "set the delay of faults.delay_frame");
  if (f.exposure_lag_frames < 0) problem("faults.exposure_lag_frames", "must not be negative");
  if (driver != DriverKind::kReplay && (f.any() || replay != ReplayOptions{})) {
    problem(f.any() ? "faults" : "replay", "only the replay driver has these");
  }

  if (role == CameraRole::kFisheye) {
    if (positions.empty()) problem("positions", "a fisheye camera needs at least one capture position (C1, C2)");
  }
  std::set<std::string> tags;
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const std::string field = "positions[" + std::to_string(i) + "]";
    const CapturePosition& p = positions[i];
    if (!is_capture_tag(p.tag)) problem(field + ".tag", "must be \"C1\", \"C2\" or a further \"C3\" ... \"C9\"");
    else if (!tags.insert(p.tag).second) problem(field + ".tag", "position " + p.tag + " is given twice");
    check::numbers(problems, field + ".position_m", p.position_m, check::kCoordinateM);
    check::numbers(problems, field + ".rotation_deg", p.rotation_deg, check::kAngleDeg);
  }
  return problems;
}

}  // namespace omnilux
