// Procedural, seeded paint for the simulated lab's surfaces: posters, a whiteboard, a
// door in its frame, floor and ceiling tiles, wood, facades. Rich in corners, as a real
// lab is, so that the feature detector has something to find.
//
// Every texture is a CV_8UC3 image (B, G, R) of sRGB-coded reflectance, one texel per
// `texel_m`, row 0 at the top: texel (x, y) covers U = x / cols, V = 1 - y / rows of
// the surface it paints (U along the surface's first edge, V along its second, so a wall
// reads upright from inside the room). The same seed paints the same texture.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "sim/scene_options.h"

namespace omnilux {

// A rectangle on a surface, in metres from its U = 0, V = 0 corner: kept free of posters
// (windows in front of the wall, the door).
struct SurfaceRect {
  double u0 = 0, v0 = 0, u1 = 0, v1 = 0;
  bool overlaps(const SurfaceRect& other, double gap) const;
};

struct WallPaint {
  double width_m = 1;
  double height_m = 1;
  WallStyle style = WallStyle::kLab;
  Rgb albedo = {0.5, 0.5, 0.5};
  int posters = 0;
  bool whiteboard = false;
  bool door = false;
  double door_u_m = 0;                // left edge of the door's frame
  std::vector<SurfaceRect> keep_out;  // windows
};

cv::Mat paint_wall(const WallPaint& paint, double texel_m, std::uint64_t seed);
cv::Mat paint_floor(FloorStyle style, double width_m, double depth_m, const Rgb& albedo, double texel_m,
                    std::uint64_t seed);
cv::Mat paint_ceiling(CeilingStyle style, double width_m, double depth_m, const Rgb& albedo, double texel_m,
                      std::uint64_t seed);
// Wood grain along U.
cv::Mat paint_wood(double width_m, double depth_m, const Rgb& albedo, double texel_m, std::uint64_t seed);
// A book cover or a printed box face: the base colour with a label and a band.
cv::Mat paint_label(double width_m, double height_m, const Rgb& albedo, double texel_m, std::uint64_t seed);

// A window's frame: mullions (white) and panes. The albedo texture is black in the
// panes; the returned mask (CV_8UC1) is 255 in the panes, where the daylight shines.
struct WindowPaint {
  cv::Mat albedo;
  cv::Mat emission_mask;
  std::vector<SurfaceRect> panes;  // metres from the U = 0, V = 0 corner
};
WindowPaint paint_window(const WindowOptions& window, double texel_m);

// sRGB encoding of a reflectance (component in [0, 1]) as an 8-bit BGR colour.
cv::Scalar srgb_colour(const Rgb& reflectance);

}  // namespace omnilux
