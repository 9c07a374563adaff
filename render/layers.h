// The layers the renderer hands the compositor, per viewport pixel (docs/DESIGN.md §3):
//
//   object_radiance  what the virtual objects send towards the camera, in the radiance
//                    map's units (linear RGB; photometric_scale turns it into the
//                    viewport's linear pixel values)
//   coverage         the fraction of the pixel the objects cover, [0, 1] (antialiased)
//   shadow_ratio     E2 / E1 of the table point the pixel sees (Eq. 17), 1 elsewhere
//
// composite = coverage · scale · object + (1 - coverage) · shadow_ratio · observed,
// in linear light. They change only when the radiance map, the objects or the
// calibration do; a frame only needs the composite inside `bounds`.
#pragma once

#include <array>
#include <filesystem>

#include <opencv2/core.hpp>

#include "core/result.h"

namespace omnilux {

struct Layers {
  cv::Mat object_radiance;  // CV_32FC3, B, G, R
  cv::Mat coverage;         // CV_32FC1
  cv::Mat shadow_ratio;     // CV_32FC3, B, G, R
  // Viewport linear value per unit of map radiance, R, G, B (the photometric link).
  std::array<float, 3> photometric_scale = {1.f, 1.f, 1.f};
  // The pixels where the composite differs from the frame; empty when none does.
  cv::Rect bounds;

  cv::Size size() const { return coverage.size(); }

  // All-transparent layers of this size: coverage 0, shadow ratio 1, empty bounds.
  static Layers empty(cv::Size size);
  // Sets `bounds` to the pixels with coverage above `coverage_tolerance` or a shadow
  // ratio further than `ratio_tolerance` from 1 (a change below half a code value is
  // not worth compositing: 0.5/255 in linear light, for example).
  void update_bounds(float coverage_tolerance = 1e-4f, float ratio_tolerance = 1e-3f);
  // Throws omnilux::Error (kInvalidArgument) when the types or sizes disagree.
  void check() const;
};

// One EXR: the object radiance as R, G, B, with planes "coverage", "shadow.R",
// "shadow.G", "shadow.B"; the photometric scale and bounds in a JSON beside it
// (same name, .json).
Status save_layers(const std::filesystem::path& exr_file, const Layers& layers);
Result<Layers> load_layers(const std::filesystem::path& exr_file);

}  // namespace omnilux
