#include "sim/sim_recording.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <fmt/format.h>

#include "core/log.h"
#include "drivers/recording_writer.h"
#include "sim/sim_bracket.h"
#include "sim/sim_truth.h"

namespace omnilux {
namespace {

constexpr std::int64_t kSecond = 1'000'000'000;
constexpr std::int64_t kBackgroundStart = 2 * kSecond;  // after the board is lifted off the table
constexpr std::int64_t kFirstBracket = 3 * kSecond;
constexpr std::int64_t kMoveTime = 10 * kSecond;        // moving the fisheye from C1 to C2

std::int64_t period_ns(double rate_hz) { return static_cast<std::int64_t>(std::llround(1e9 / rate_hz)); }

Frame make_frame(const std::string& camera, cv::Mat image, PixelFormat format, double exposure_us, double gain,
                 std::int64_t timestamp_ns, std::uint64_t sequence) {
  Frame f;
  f.width = image.cols;
  f.height = image.rows;
  f.image = std::move(image);
  f.pixel_format = format;
  f.requested_exposure_us = exposure_us;
  f.exposure_us = exposure_us;  // the simulated sensor applies exactly what it is asked
  f.gain = gain;
  f.timestamp_ns = timestamp_ns;
  f.sequence = sequence;
  f.camera = camera;
  return f;
}

// Exposures of `a` that are not in `b`.
std::vector<double> missing_from(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> out;
  for (double e : a) {
    if (std::find(b.begin(), b.end(), e) == b.end() && std::find(out.begin(), out.end(), e) == out.end()) out.push_back(e);
  }
  std::sort(out.begin(), out.end());
  return out;
}

void log_bracket(const SimBracket& bracket, const std::string& tag, const std::string& state) {
  auto log = module_logger("sim");
  if (bracket.planned) {
    log->info("fisheye: bracket of {} exposures at {}{}, {:g} to {:g} us at gain {:g}, planned from {} metering frames{}{}",
              bracket.exposures_us.size(), tag, state, bracket.exposures_us.front(), bracket.exposures_us.back(),
              bracket.gain, bracket.metered_us.size(),
              bracket.plan.short_end_limited && bracket.plan.short_end_unknown ? "; the shortest exposure still saturates" : "",
              bracket.plan.long_end_limited && bracket.plan.long_end_unknown ? "; the longest still leaves black pixels" : "");
  } else {
    log->info("fisheye: bracket of {} exposures at {}{}", bracket.exposures_us.size(), tag, state);
  }
}

// Records one light state's viewport background frames and fisheye brackets with `rig`
// (whose scene has that state's light), on the recording's clock from `origin_ns`.
class StateRecorder {
 public:
  StateRecorder(RecordingWriter& writer, int frames, double live_us) : writer_(writer), frames_(frames), live_us_(live_us) {}

  // The first state also takes the calibration frame, before everything else.
  Status calibration(const SimRig& rig, const SimCalibrationExposure& calibration) {
    const ViewportSimOptions& v = rig.options().viewport;
    Frame frame = make_frame(v.name, rig.viewport_frame(0, {calibration.exposure_us, v.gain}, true, v.pixel_format),
                             v.pixel_format, calibration.exposure_us, v.gain, 0, viewport_sequence_++);
    if (auto added = writer_.add_frame(frame, FrameRole::kCalibration); !added) return added.error();
    return {};
  }

  // Returns the end of the state's frames on the recording's clock.
  Result<std::int64_t> record(const SimRig& rig, int state, std::int64_t origin_ns) {
    const ViewportSimOptions& v = rig.options().viewport;
    const FisheyeSimOptions& f = rig.options().fisheye;
    // Later states' noise apart from the first's, as frames taken later would have.
    const std::uint64_t noise = static_cast<std::uint64_t>(state) * kStateNoiseStride;
    const std::string in_state = state == 0 ? "" : fmt::format(" in light state {}", state);
    for (int i = 0; i < frames_; ++i) {
      Frame frame = make_frame(v.name,
                               rig.viewport_frame(noise + static_cast<std::uint64_t>(i) + 1, {live_us_, v.gain}, false,
                                                  v.pixel_format),
                               v.pixel_format, live_us_, v.gain, origin_ns + kBackgroundStart + i * period_ns(v.frame_rate_hz),
                               viewport_sequence_++);
      if (auto added = writer_.add_frame(frame, FrameRole::kViewport); !added) return added.error();
    }
    module_logger("sim")->info("viewport: {}{} background frames{}", state == 0 ? "calibration frame and " : "", frames_,
                               in_state);

    std::int64_t t = origin_ns + kFirstBracket;
    const auto take = [&](const std::string& tag, double exposure, double gain, std::uint64_t index,
                          FrameRole role) -> Status {
      Frame frame = make_frame(f.name, rig.fisheye_frame(tag, noise + index, {exposure, gain}, f.pixel_format),
                               f.pixel_format, exposure, gain, t, fisheye_sequence_++);
      if (auto added = writer_.add_frame(frame, role, tag); !added) return added.error();
      t += std::max(static_cast<std::int64_t>(std::llround(exposure * 1e3)), period_ns(f.frame_rate_hz));
      return {};
    };
    for (const std::string& tag : rig.position_tags()) {
      const SimBracket bracket = sim_fisheye_bracket(rig, tag);
      // The metering frames the plan took come first, on the same clock.
      for (double metered : bracket.metered_us) {
        t += std::max(static_cast<std::int64_t>(std::llround(metered * 1e3)), period_ns(f.frame_rate_hz));
      }
      // The earlier states' bracket exposures, which a rig that metered the light before
      // the change meters it at.
      std::vector<double>& earlier = earlier_exposures_[tag];
      const std::vector<double> metering = missing_from(earlier, bracket.exposures_us);
      for (std::size_t k = 0; k < metering.size(); ++k) {
        if (Status s = take(tag, metering[k], bracket.gain, kSimMeteringNoiseIndex + k, FrameRole::kMetering); !s) return s.error();
      }
      for (std::size_t k = 0; k < bracket.exposures_us.size(); ++k) {
        if (Status s = take(tag, bracket.exposures_us[k], bracket.gain, k, FrameRole::kBracket); !s) return s.error();
      }
      earlier.insert(earlier.end(), bracket.exposures_us.begin(), bracket.exposures_us.end());
      log_bracket(bracket, tag, in_state);
      if (!metering.empty()) {
        module_logger("sim")->info("fisheye: {} metering frames at {}{} at the earlier states' exposures",
                                   metering.size(), tag, in_state);
      }
      t += kMoveTime;
    }
    return t;
  }

 private:
  static constexpr std::uint64_t kStateNoiseStride = 100'000;
  RecordingWriter& writer_;
  int frames_;
  double live_us_;
  std::uint64_t viewport_sequence_ = 0;
  std::uint64_t fisheye_sequence_ = 0;
  std::map<std::string, std::vector<double>> earlier_exposures_;
};

}  // namespace

Result<RecordingManifest> write_sim_recording(const SimRig& rig, const std::filesystem::path& dir,
                                              const SimRecordingOptions& options) {
  const SceneOptions& o = rig.options();
  const ViewportSimOptions& v = o.viewport;
  const FisheyeSimOptions& f = o.fisheye;
  Result<RecordingWriter> created = RecordingWriter::create(dir, options.created_by);
  if (!created) return created.error();
  RecordingWriter writer = std::move(*created);
  nlohmann::json source = options.source;
  source["scene"] = o.name;
  source["seed"] = o.seed;
  writer.set_source(source);

  RecordedCamera viewport{v.name, CameraRole::kViewport, v.pixel_format, v.width, v.height, v.frame_rate_hz, {}};
  RecordedCamera fisheye{f.name, CameraRole::kFisheye, f.pixel_format, f.width, f.height, f.frame_rate_hz,
                         f.positions};
  if (Status s = writer.add_camera(viewport); !s) return s.error();
  if (Status s = writer.add_camera(fisheye); !s) return s.error();

  const std::vector<SceneState> states = scene_states(o);
  const auto scene_text = [&](const SceneState& state) {
    return options.scene_toml ? options.scene_toml(state.scene) : std::string();
  };
  if (states.size() > 1) {
    if (Status s = writer.begin_state(std::nullopt, std::nullopt, scene_text(states.front())); !s) return s.error();
  }

  auto log = module_logger("sim");
  const int frames = options.frames > 0 ? options.frames : o.frames;
  // The board at the exposure the rig meters for it, which may differ from the live one.
  const SimCalibrationExposure calibration = sim_calibration_exposure(rig);
  // The live exposure is locked in the first state: later states are taken at it too.
  const double live_us = sim_live_exposure_us(rig);
  StateRecorder recorder(writer, frames, live_us);
  if (Status s = recorder.calibration(rig, calibration); !s) return s.error();
  if (calibration.metered) {
    log->info("viewport: calibration frame auto-exposed at {:g} us in {} frames{} (live frames at {:g} us)",
              calibration.exposure_us, calibration.tried_us.size(), calibration.limited ? ", at the camera's limit" : "",
              live_us);
  }
  Result<std::int64_t> end = recorder.record(rig, 0, 0);
  if (!end) return end.error();
  for (std::size_t i = 1; i < states.size(); ++i) {
    const SceneState& state = states[i];
    if (Status s = writer.begin_state(state.at_s, state.at_frame, scene_text(state)); !s) return s.error();
    const SimRig state_rig(state.scene);
    end = recorder.record(state_rig, state.index, *end);
    if (!end) return end.error();
    // What of the truth is cheap once the state's frames are rendered: no calibration
    // frame of its own.
    const std::string folder = fmt::format("states/{}/", state.index);
    if (Status s = writer.add_truth_json(folder + "truth.json", sim_truth_json(state_rig, live_us),
                                         "truth.json of that light state");
        !s) {
      return s.error();
    }
    for (const TruthImage& image : sim_truth_images(state_rig, false)) {
      if (Status s = writer.add_truth_exr(folder + image.name, image.image, image.description + ", in that light state");
          !s) {
        return s.error();
      }
    }
  }

  if (Status s = writer.add_truth_json("truth.json", sim_truth_json(rig),
                                       "cameras, poses, sensors, emitters and their corners, board, table, room");
      !s) {
    return s.error();
  }
  for (const TruthImage& image : sim_truth_images(rig)) {
    if (Status s = writer.add_truth_exr(image.name, image.image, image.description); !s) return s.error();
  }
  for (const TruthBytes& extra : options.extra_truth) {
    if (Status s = writer.add_truth_bytes(extra.name, extra.bytes, extra.description); !s) return s.error();
  }
  if (Status s = writer.finish(); !s) return s.error();
  return writer.manifest();
}

}  // namespace omnilux
