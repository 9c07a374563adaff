// Options of one camera of the rig: a [[cameras]] entry of the config.
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "core/checks.h"
#include "core/enum_names.h"
#include "core/problem.h"
#include "drivers/pixel_format.h"

namespace omnilux {

enum class CameraRole { kViewport, kFisheye };
inline constexpr EnumNames<CameraRole, 2> kCameraRoleNames{{{CameraRole::kViewport, "viewport"},
                                                            {CameraRole::kFisheye, "fisheye"}}};
inline std::string_view camera_role_name(CameraRole role) { return name_of(kCameraRoleNames, role); }

enum class DriverKind { kReplay, kSim, kV4l2, kAravis, kLibcamera };
inline constexpr EnumNames<DriverKind, 5> kDriverKindNames{{{DriverKind::kReplay, "replay"},
                                                            {DriverKind::kSim, "sim"},
                                                            {DriverKind::kV4l2, "v4l2"},
                                                            {DriverKind::kAravis, "aravis"},
                                                            {DriverKind::kLibcamera, "libcamera"}}};
inline std::string_view driver_kind_name(DriverKind kind) { return name_of(kDriverKindNames, kind); }

// The tags a capture position may have: "C1" ... "C9".
const std::vector<std::string>& capture_tags();
bool is_capture_tag(std::string_view tag);

// Where a fisheye capture is taken: the paper's C1 and C2, and further positions C3 ...
// C9 that the map asks for where two views are weak (a lamp along the C1–C2 baseline).
struct CapturePosition {
  std::string tag;                                // "C1", "C2", "C3", ...
  std::array<double, 3> position_m = {0, 0, 0};   // world (board) frame, metres
  // Orientation of the camera in the world, R = Rz(z)·Ry(y)·Rx(x), degrees. Zero means
  // the optical axis points up (+z of the world), the image x axis along world +x.
  std::array<double, 3> rotation_deg = {0, 0, 0};

  bool operator==(const CapturePosition&) const = default;
};

// How the replay driver serves its recording.
// The longest time a light timeline may name.
inline constexpr double kMaxTimelineS = check::kTimelineS.hi;

struct ReplayOptions {
  bool loop = false;   // start the viewport frames over at the end of the recording
  bool paced = true;   // at the recorded rate; false: as fast as they are asked for
  // Where on the timeline of a recording whose light changes the replay starts, seconds:
  // the states timed before it (at_s) are in force from the start. Taken from the first
  // replay camera of the recording to open (they share one clock).
  double start_s = 0;
  bool operator==(const ReplayOptions&) const = default;
};

// Faults the replay driver injects, for tests and drills. Frames are counted by their
// sequence number within a stream, from 0; -1 disables a fault.
struct FaultOptions {
  int drop_frame = -1;           // never delivered: a gap in the sequence numbers
  int corrupt_frame = -1;        // delivered one row short, as a truncated transfer
  int disconnect_frame = -1;     // the device vanishes instead of delivering it
  int delay_frame = -1;          // delivered delay_ms late
  double delay_ms = 0;
  int exposure_lag_frames = 0;   // frames after an exposure change still taken with the old one

  bool operator==(const FaultOptions&) const = default;
  bool any() const { return *this != FaultOptions{}; }
};

struct CameraOptions {
  std::string name;
  CameraRole role = CameraRole::kViewport;
  DriverKind driver = DriverKind::kReplay;
  // Backend-specific device: a recording folder (replay), a scene file (sim), a device
  // node (v4l2), a device id (aravis), a camera id (libcamera). Empty: the first found.
  std::string device;
  PixelFormat pixel_format = PixelFormat::kRgb8;
  int width = 0;   // 0: the driver's default
  int height = 0;  // 0: the driver's default
  double exposure_us = 0;              // streaming exposure; 0: leave the camera's setting
  // Fisheye bracket, strictly increasing; empty: planned from metering frames before each
  // bracket (a replay takes what was recorded).
  std::vector<double> exposures_us;
  // The range a bracket is planned within, µs; 0: the camera's own (or 10 µs to 1 s
  // when it does not say).
  double min_exposure_us = 0;
  double max_exposure_us = 0;
  double gain = 1.0;                   // linear analogue gain
  // The highest gain a planned bracket may raise the gain to when its longest exposure is
  // not enough (a dim room); 0: the camera's (1, never, when it does not say).
  double max_gain = 0;
  double frame_rate_hz = 30.0;
  std::vector<CapturePosition> positions;  // fisheye only
  std::string intrinsics_file;             // calibration JSON; empty: calibrate at start
  // Viewport calibration from the board: how the image centre is held near the middle of
  // the image (TsaiCalibrationOptions::centre_prior): "estimated", "none" or "sigma",
  // with the sigma (px) of "sigma".
  std::string centre_prior = "estimated";
  double centre_prior_px = 0;
  ReplayOptions replay;                    // replay only
  FaultOptions faults;                     // replay only

  bool operator==(const CameraOptions&) const = default;

  Problems validate() const;
};

}  // namespace omnilux
