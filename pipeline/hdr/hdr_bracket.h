// A shutter bracket: frames of one static scene, each with the exposure actually
// applied, and the plain-folder form of one (images plus an exposure list).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/result.h"

namespace omnilux {

struct BracketFrame {
  // CV_8UC1, CV_8UC3, CV_16UC1 or CV_16UC3 (colour is B, G, R); raw CFA frames are
  // single-channel mosaics.
  cv::Mat image;
  double exposure_us = 0;  // the exposure actually applied (metadata), not the requested one
  std::string name;        // file or frame name, for messages
};

// The frames, checked and in order of increasing exposure (stable, so duplicated
// exposures keep their order; shallow copies of the images). Throws
// Error(kInvalidInput) naming the frame when the bracket is empty, a frame is empty,
// of an unsupported type, of another size or type than the first, or has a missing,
// zero, negative or non-finite exposure.
std::vector<BracketFrame> sorted_bracket(const std::vector<BracketFrame>& frames);

// Bits of the frames' container: 8 or 16.
int container_bits(const cv::Mat& image);

// Reads a plain folder. With `exposures.txt`: one `FILENAME SECONDS` per line (as
// OpenCV's samples use; SECONDS may be a fraction such as 1/250; '#' starts a comment).
// Otherwise with `shutter_times.txt`: one time in seconds per line, paired with the
// folder's images in name order. Images keep their bit depth; an alpha channel is
// dropped. Fails with kNotFound / kInvalidInput naming the file and the line.
Result<std::vector<BracketFrame>> read_bracket_folder(const std::filesystem::path& dir);

// Parses "0.004", "1/250", "2.5e-3" (seconds); nullopt unless finite and positive.
std::optional<double> parse_seconds(const std::string& text);

}  // namespace omnilux
