#include "sim/sim_recording.h"

#include <cmath>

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

  auto log = module_logger("sim");
  std::uint64_t sequence = 0;
  {
    // The board at the exposure the rig meters for it, which may differ from the live one.
    const SimCalibrationExposure calibration = sim_calibration_exposure(rig);
    Frame frame = make_frame(v.name, rig.viewport_frame(0, {calibration.exposure_us, v.gain}, true, v.pixel_format),
                             v.pixel_format, calibration.exposure_us, v.gain, 0, sequence++);
    if (auto added = writer.add_frame(frame, FrameRole::kCalibration); !added) return added.error();
    if (calibration.metered) {
      log->info("viewport: calibration frame auto-exposed at {:g} us in {} frames{} (live frames at {:g} us)",
                calibration.exposure_us, calibration.tried_us.size(),
                calibration.limited ? ", at the camera's limit" : "", sim_live_exposure_us(rig));
    }
  }
  const int frames = options.frames > 0 ? options.frames : o.frames;
  const double live_us = sim_live_exposure_us(rig);
  for (int i = 0; i < frames; ++i) {
    Frame frame = make_frame(v.name,
                             rig.viewport_frame(static_cast<std::uint64_t>(i) + 1, {live_us, v.gain}, false,
                                                v.pixel_format),
                             v.pixel_format, live_us, v.gain, kBackgroundStart + i * period_ns(v.frame_rate_hz),
                             sequence++);
    if (auto added = writer.add_frame(frame, FrameRole::kViewport); !added) return added.error();
  }
  log->info("viewport: calibration frame and {} background frames", frames);

  std::int64_t t = kFirstBracket;
  std::uint64_t fisheye_sequence = 0;
  for (const std::string& tag : rig.position_tags()) {
    const SimBracket bracket = sim_fisheye_bracket(rig, tag);
    // The metering frames come first, on the same clock.
    for (double metered : bracket.metered_us) {
      t += std::max(static_cast<std::int64_t>(std::llround(metered * 1e3)), period_ns(f.frame_rate_hz));
    }
    for (std::size_t k = 0; k < bracket.exposures_us.size(); ++k) {
      const double exposure = bracket.exposures_us[k];
      Frame frame = make_frame(f.name, rig.fisheye_frame(tag, k, {exposure, bracket.gain}, f.pixel_format),
                               f.pixel_format, exposure, bracket.gain, t, fisheye_sequence++);
      if (auto added = writer.add_frame(frame, FrameRole::kBracket, tag); !added) return added.error();
      t += std::max(static_cast<std::int64_t>(std::llround(exposure * 1e3)), period_ns(f.frame_rate_hz));
    }
    if (bracket.planned) {
      log->info("fisheye: bracket of {} exposures at {}, {:g} to {:g} us at gain {:g}, planned from {} metering frames{}{}",
                bracket.exposures_us.size(), tag, bracket.exposures_us.front(), bracket.exposures_us.back(),
                bracket.gain, bracket.metered_us.size(),
                bracket.plan.short_end_limited && bracket.plan.short_end_unknown ? "; the shortest exposure still saturates" : "",
                bracket.plan.long_end_limited && bracket.plan.long_end_unknown ? "; the longest still leaves black pixels" : "");
    } else {
      log->info("fisheye: bracket of {} exposures at {}", bracket.exposures_us.size(), tag);
    }
    t += kMoveTime;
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
