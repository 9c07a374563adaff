// What a recording knows about the rig besides its frames: the fisheye lens a simulated
// recording was rendered with (truth/truth.json) and the viewport's calibration frame
// (the board on the table). `omnilux map` and the daemon on a replayed rig use them
// when the config gives no calibration file.
#pragma once

#include <string>

#include <opencv2/core/mat.hpp>

#include "core/result.h"
#include "drivers/recording.h"
#include "pipeline/fisheye_camera.h"

namespace omnilux {

// The lens of fisheye camera `camera` from the recording's truth/truth.json, with the
// file it came from. kNotFound when the recording has no truth for that camera;
// kInvalidInput naming the file and field when the truth is malformed.
struct RecordedIntrinsics {
  FisheyeIntrinsics intrinsics;
  std::string source;
};
Result<RecordedIntrinsics> recorded_fisheye_intrinsics(const Recording& recording, const std::string& camera);

// The calibration frame of viewport camera `camera` as 8-bit B, G, R. kNotFound naming
// the manifest when there is none.
Result<cv::Mat> recorded_calibration_frame(const Recording& recording, const std::string& camera);

}  // namespace omnilux
