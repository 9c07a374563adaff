// The live compositor: per viewport frame, inside the layers' bounds,
//
//   linear = response⁻¹(code)                         (a 256-entry table)
//   out    = (1 - c) · shadow_ratio · linear + c · scale · object_radiance
//   code'  = response(out)                            (a 65536-entry table)
//
// 8-bit in, 8-bit out; outside the bounds the frame is copied. Built once per set of
// layers (on the worker thread), then composite() is const and may run on any number
// of threads at once.
//
// The work is split by what a pixel needs, decided once per set of layers and kept as
// runs along each row of the bounds:
//   copy    no object and a ratio of 1: the frame's codes (nothing to do in place);
//   shadow  no object: ratios are quantised to 1/255 (a relative change of at most 0.2%
//           of the linear value, below the 8-bit code step at every level but the
//           darkest) and response(ratio · response⁻¹(code)) is one lookup in a 256 ×
//           256 table;
//   object  fully covered: the composite is the object alone, whatever the frame, so
//           its codes are encoded once and copied.
// Only the object's rim (0 < coverage < 1) depends on both: those pixels are blended
// in linear float, in plain loops over packed arrays that the compiler vectorises.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "render/layers.h"
#include "render/response_lut.h"

namespace omnilux {

class Compositor {
 public:
  // Throws omnilux::Error (kInvalidArgument) when the layers are inconsistent.
  Compositor(const Layers& layers, ResponseLut response);

  cv::Size size() const { return size_; }
  const cv::Rect& bounds() const { return bounds_; }
  const ResponseLut& response() const { return response_; }
  std::size_t covered_pixels() const { return covered_pixels_; }
  std::size_t rim_pixels() const { return blend_offset_.size(); }

  // `frame` is CV_8UC3 (B, G, R) of the layers' size; `out` is (re)allocated to match
  // and may be `frame` itself (in place). Throws omnilux::Error (kInvalidArgument) for
  // a wrong type or size.
  void composite(const cv::Mat& frame, cv::Mat& out) const;

  // The composite in linear light, CV_32FC3, without re-encoding (EXR outputs).
  cv::Mat composite_linear(const cv::Mat& frame) const;

 private:
  cv::Size size_;
  cv::Rect bounds_;
  ResponseLut response_;
  enum class RunKind : std::uint8_t { kCopy, kShadow, kObject };
  struct Run {
    std::uint32_t begin = 0, end = 0;  // bytes from the bounds' left edge
    RunKind kind = RunKind::kCopy;
  };
  std::vector<Run> runs_;                  // row after row
  std::vector<std::uint32_t> row_runs_;    // bounds.height + 1: each row's first run
  // bounds.area × 3: round(255 · ratio) in shadow runs, the output code in object runs.
  std::vector<std::uint8_t> codes_;
  std::vector<std::uint8_t> shadow_table_;  // 256 × 256: [ratio code][pixel code] → code
  // Rim pixels, structure of arrays: byte offset of the pixel in the frame, then per
  // channel a = (1 - c) · ratio and b = c · scale · radiance.
  std::vector<std::uint32_t> blend_offset_;
  std::vector<float> blend_a_;  // 3 per pixel
  std::vector<float> blend_b_;  // 3 per pixel
  std::size_t covered_pixels_ = 0;
  // Linear layers for composite_linear (within bounds).
  Layers layers_;
};

}  // namespace omnilux
