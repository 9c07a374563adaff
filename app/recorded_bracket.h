// A recording's shutter bracket as HDR merge input, and the response it is merged with.
//
// Frames keep their native depth (a 16-bit bracket is merged at 16 bits): colour as
// B, G, R, Bayer frames as their mosaic with the pattern the pixel format names.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "core/result.h"
#include "drivers/frame.h"
#include "drivers/pixel_format.h"
#include "drivers/recording.h"
#include "pipeline/hdr/hdr_bracket.h"
#include "pipeline/hdr/hdr_merge.h"
#include "pipeline/hdr/hdr_options.h"
#include "pipeline/hdr/response_curve.h"
#include "pipeline/map/fisheye_camera.h"
#include "pipeline/map/map_builder.h"

namespace omnilux {

// The CFA of a Bayer pixel format; nullopt for the others.
std::optional<CfaPattern> cfa_of(PixelFormat format);

struct RecordedBracket {
  std::vector<BracketFrame> frames;  // in manifest order
  CfaPattern cfa = CfaPattern::kNone;
};

// Frames a camera delivered for one bracket, as merge input (`where` names them in
// messages). Fails with kInvalidInput for YUYV (its chroma is subsampled: not a merge
// input), an empty bracket or frames of different formats.
Result<RecordedBracket> bracket_from_frames(const std::vector<Frame>& frames, const std::string& where);

// The bracket of `camera` at capture position `position`. Each frame's exposure is the
// applied one (exposure_us) times its applied gain when that is known: the merged
// radiance is per µs × gain, the same for brackets taken at different gains (C1 and C2
// planned apart). Fails with kInvalidInput naming the manifest when there is no
// such bracket or for YUYV, and with the reader's message when an image is bad. `state`: the light state of a
// recording with a timeline (drivers/recording.h).
Result<RecordedBracket> load_recorded_bracket(const Recording& recording, const std::string& camera,
                                              const std::string& position, int state = 0);

// The response `options` ask for: linear from the sensor levels, recovered from
// `frames` (Debevec & Malik), or read from options.response_file. Channels: 3 for colour
// and CFA frames, 1 for mono. Throws omnilux::Error (kInvalidInput) as recovery and
// the file reader fail.
ResponseCurve response_for(const std::vector<BracketFrame>& frames, const HdrOptions& options);

// One capture position's bracket merged: the capture the map builder takes, and the
// merge's clipped and dark pixel counts.
struct MergedCapture {
  FisheyeCapture capture;
  std::size_t clipped_pixels = 0;
  std::size_t dark_pixels = 0;
};

// `bracket` merged with `curve` into a capture at `camera`'s pose: the one merge of the
// CLI's map command and the daemon's rebuild. `curve` is first taken from
// response_for(bracket) when empty (one camera took every position's bracket, so the
// first one's response serves the others). The image must be of the lens's size (the
// camera's intrinsics, named `lens_source` in the message). Throws omnilux::Error
// (kInvalidInput) naming `where` for a size mismatch, as response_for does.
MergedCapture merge_capture(const RecordedBracket& bracket, const FisheyeCamera& camera, HdrOptions options,
                            std::optional<ResponseCurve>& curve, const std::string& lens_source,
                            const std::string& where);

}  // namespace omnilux
