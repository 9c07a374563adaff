// What a recording knows about the rig besides its frames: the fisheye lens a simulated
// recording was rendered with (truth/truth.json) and the viewport's calibration frame
// (the board on the table). `omnilux map` and the daemon on a replayed rig use them
// when the config gives no calibration file.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/result.h"
#include "drivers/camera_options.h"
#include "drivers/recording.h"
#include "pipeline/map/fisheye_camera.h"

namespace omnilux {

// The lens of fisheye camera `camera` from the recording's truth/truth.json, with the
// file it came from. kNotFound when the recording has no truth for that camera;
// kInvalidInput naming the file and field when the truth is malformed.
struct RecordedIntrinsics {
  FisheyeIntrinsics intrinsics;
  std::string source;
};
Result<RecordedIntrinsics> recorded_fisheye_intrinsics(const Recording& recording, const std::string& camera);

// The lens of a fisheye camera of the config: its intrinsics_file, else (a replayed rig)
// the lens the recording was made with, else an ideal equidistant 180° lens centred in
// the configured frame. Fails naming the file or the field.
Result<RecordedIntrinsics> fisheye_lens(const CameraOptions& fisheye);

// A recorded image of the board as 8-bit B, G, R, with the exposure it was recorded at
// (exposure_us × gain, µs; 0 when the recording does not say) and the path of its file
// (the recording's folder / the frame's file, "DIR/frames/viewport/calibration_0000.png"),
// which error messages and reports name it by.
struct BoardImage {
  cv::Mat bgr;
  double exposure = 0;
  std::string source;
};

// The calibration frame of viewport camera `camera` (the board on the table: the world
// pose). kNotFound naming the manifest when there is none.
Result<BoardImage> recorded_calibration_frame(const Recording& recording, const std::string& camera);

// The calibration views of viewport camera `camera` (the board held at different tilts,
// for the intrinsics), in view order (the manifest's); empty when the recording has
// none (recordings made before views, or with `omnilux record --calibration-views 0`).
// Fails naming the file when an image does not load.
Result<std::vector<BoardImage>> recorded_calibration_views(const Recording& recording, const std::string& camera);

// A frame's exposure × gain (µs), the factor its linear values scale with; 0 when the
// frame does not say.
double frame_exposure(double exposure_us, double gain);

}  // namespace omnilux
