#include "sim/textures.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace omnilux {
namespace {

double srgb_encode(double linear) {
  linear = std::clamp(linear, 0.0, 1.0);
  return linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1 / 2.4) - 0.055;
}

Rgb scaled(const Rgb& c, double s) { return {c[0] * s, c[1] * s, c[2] * s}; }

// Paints in metres on a texture whose row 0 is the top edge (V = 1).
class Canvas {
 public:
  Canvas(double width_m, double height_m, double texel_m, const Rgb& base)
      : texel_(texel_m),
        height_m_(height_m),
        image_(std::max(1, static_cast<int>(std::ceil(height_m / texel_m))),
               std::max(1, static_cast<int>(std::ceil(width_m / texel_m))), CV_8UC3, srgb_colour(base)) {}

  cv::Point px(double u, double v) const {
    return {static_cast<int>(std::lround(u / texel_)), static_cast<int>(std::lround((height_m_ - v) / texel_))};
  }
  int len(double m) const { return std::max(1, static_cast<int>(std::lround(m / texel_))); }

  void rect(double u0, double v0, double u1, double v1, const Rgb& c) {
    cv::rectangle(image_, px(u0, v1), px(u1, v0) - cv::Point(1, 1), srgb_colour(c), cv::FILLED, cv::LINE_8);
  }
  void frame(double u0, double v0, double u1, double v1, double width, const Rgb& c) {
    rect(u0, v0, u1, v0 + width, c);
    rect(u0, v1 - width, u1, v1, c);
    rect(u0, v0, u0 + width, v1, c);
    rect(u1 - width, v0, u1, v1, c);
  }
  void line(double u0, double v0, double u1, double v1, double width, const Rgb& c) {
    cv::line(image_, px(u0, v0), px(u1, v1), srgb_colour(c), len(width), cv::LINE_AA);
  }
  void disc(double u, double v, double r, const Rgb& c) {
    cv::circle(image_, px(u, v), len(r), srgb_colour(c), cv::FILLED, cv::LINE_AA);
  }
  void ring(double u, double v, double r, double width, const Rgb& c) {
    cv::circle(image_, px(u, v), len(r), srgb_colour(c), len(width), cv::LINE_AA);
  }
  // Text whose cap height is about `height` metres, starting at (u, v) (baseline).
  void text(const std::string& s, double u, double v, double height, const Rgb& c) {
    const double scale = height / texel_ / 22.0;  // Hershey simplex capitals are ~22 units tall at scale 1
    if (scale < 0.15) return;                     // too small to draw legibly at this texel size
    cv::putText(image_, s, px(u, v), cv::FONT_HERSHEY_DUPLEX, scale, srgb_colour(c),
                std::max(1, static_cast<int>(std::lround(scale * 1.6))), cv::LINE_AA);
  }
  // Multiplies by a smooth random field of relative amplitude `amount` and feature size
  // `scale_m` (paint and plaster are never perfectly even).
  void mottle(cv::RNG& rng, double amount, double scale_m) {
    const int gw = std::max(2, static_cast<int>(image_.cols * texel_ / scale_m) + 2);
    const int gh = std::max(2, static_cast<int>(image_.rows * texel_ / scale_m) + 2);
    cv::Mat grid(gh, gw, CV_32F);
    rng.fill(grid, cv::RNG::UNIFORM, 1.0 - amount, 1.0 + amount);
    cv::Mat field;
    cv::resize(grid, field, image_.size(), 0, 0, cv::INTER_CUBIC);
    cv::Mat as_float;
    image_.convertTo(as_float, CV_32FC3);
    cv::Mat field3;
    cv::merge(std::vector<cv::Mat>{field, field, field}, field3);
    cv::multiply(as_float, field3, as_float);
    as_float.convertTo(image_, CV_8UC3);
  }

  cv::Mat& image() { return image_; }

 private:
  double texel_;
  double height_m_;
  cv::Mat image_;
};

Rgb random_colour(cv::RNG& rng, double lo, double hi) {
  return {rng.uniform(lo, hi), rng.uniform(lo, hi), rng.uniform(lo, hi)};
}

// A saturated colour: one strong primary, the others weak.
Rgb vivid_colour(cv::RNG& rng) {
  Rgb c = random_colour(rng, 0.03, 0.25);
  c[rng.uniform(0, 3)] = rng.uniform(0.45, 0.85);
  return c;
}

const std::array<const char*, 16> kWords = {"OPTICS",  "LASER", "SAFETY", "SEMINAR", "VISION", "PHOTON",
                                            "RADIANCE", "LAB 3", "EXIT",   "NOTICE",  "FISHEYE", "HDR",
                                            "PAPER",    "TALK",  "CAUTION", "ROBOTS"};

void paint_poster(Canvas& c, cv::RNG& rng, double u0, double v0, double w, double h) {
  const Rgb bg = rng.uniform(0, 3) == 0 ? Rgb{0.8, 0.8, 0.78} : random_colour(rng, 0.15, 0.7);
  c.rect(u0, v0, u0 + w, v0 + h, bg);
  c.frame(u0, v0, u0 + w, v0 + h, 0.015, {0.05, 0.05, 0.05});
  const double m = 0.05 * std::min(w, h) + 0.02;
  // Title.
  const Rgb ink = bg[0] + bg[1] + bg[2] > 1.2 ? Rgb{0.03, 0.03, 0.05} : Rgb{0.85, 0.85, 0.85};
  const double title_h = std::min(0.12 * h, 0.08);
  c.text(kWords[rng.uniform(0, static_cast<int>(kWords.size()))], u0 + m, v0 + h - m - title_h, title_h, ink);
  // Body: a few blocks, discs, stripes or a chart.
  const int items = rng.uniform(2, 6);
  for (int i = 0; i < items; ++i) {
    const double bw = rng.uniform(0.15, 0.5) * w, bh = rng.uniform(0.08, 0.3) * h;
    const double bu = u0 + m + rng.uniform(0.0, std::max(0.0, w - 2 * m - bw));
    const double bv = v0 + m + rng.uniform(0.0, std::max(0.0, h - 2 * m - title_h - m - bh));
    switch (rng.uniform(0, 4)) {
      case 0:
        c.rect(bu, bv, bu + bw, bv + bh, vivid_colour(rng));
        break;
      case 1:
        c.disc(bu + bw / 2, bv + bh / 2, 0.5 * std::min(bw, bh), vivid_colour(rng));
        break;
      case 2: {
        const int stripes = rng.uniform(3, 8);
        const Rgb s = vivid_colour(rng);
        for (int k = 0; k < stripes; ++k) {
          const double y = bv + (k + 0.5) * bh / stripes;
          c.line(bu, y, bu + bw, y, bh / stripes * 0.4, s);
        }
        break;
      }
      default: {
        // A bar chart.
        const int bars = rng.uniform(3, 7);
        const Rgb s = vivid_colour(rng);
        for (int k = 0; k < bars; ++k) {
          const double x = bu + k * bw / bars;
          c.rect(x, bv, x + 0.7 * bw / bars, bv + rng.uniform(0.2, 1.0) * bh, s);
        }
        c.line(bu, bv, bu + bw, bv, 0.006, ink);
        break;
      }
    }
  }
}

void paint_whiteboard(Canvas& c, cv::RNG& rng, double u0, double v0, double w, double h) {
  c.rect(u0, v0, u0 + w, v0 + h, {0.82, 0.83, 0.84});
  c.frame(u0, v0, u0 + w, v0 + h, 0.025, {0.45, 0.46, 0.48});
  c.rect(u0 + 0.1, v0 - 0.04, u0 + w - 0.1, v0, {0.4, 0.4, 0.42});  // marker tray
  const Rgb markers[] = {{0.05, 0.08, 0.4}, {0.45, 0.04, 0.04}, {0.03, 0.03, 0.03}};
  for (int i = 0; i < 5; ++i) {
    const Rgb ink = markers[rng.uniform(0, 3)];
    const double u = u0 + rng.uniform(0.1, 0.6) * w, v = v0 + rng.uniform(0.2, 0.85) * h;
    if (rng.uniform(0, 2) == 0) {
      c.text(kWords[rng.uniform(0, static_cast<int>(kWords.size()))], u, v, 0.05, ink);
    } else {
      c.ring(u, v, rng.uniform(0.04, 0.12), 0.006, ink);
      c.line(u, v, u + rng.uniform(0.1, 0.3), v + rng.uniform(-0.1, 0.1), 0.006, ink);
    }
  }
}

void paint_door(Canvas& c, double u0, double floor_v) {
  constexpr double kWidth = 0.9, kHeight = 2.05, kFrame = 0.07;
  const Rgb frame_colour = {0.75, 0.75, 0.73}, leaf = {0.32, 0.22, 0.14};
  c.rect(u0, floor_v, u0 + kWidth + 2 * kFrame, floor_v + kHeight + kFrame, frame_colour);
  c.rect(u0 + kFrame, floor_v, u0 + kFrame + kWidth, floor_v + kHeight, leaf);
  // Panels of the leaf, the handle and a kick plate.
  c.frame(u0 + kFrame + 0.12, floor_v + 1.15, u0 + kFrame + kWidth - 0.12, floor_v + 1.9, 0.02, {0.22, 0.15, 0.09});
  c.frame(u0 + kFrame + 0.12, floor_v + 0.3, u0 + kFrame + kWidth - 0.12, floor_v + 0.95, 0.02, {0.22, 0.15, 0.09});
  c.rect(u0 + kFrame, floor_v, u0 + kFrame + kWidth, floor_v + 0.2, {0.55, 0.55, 0.56});
  c.rect(u0 + kFrame + kWidth - 0.14, floor_v + 1.0, u0 + kFrame + kWidth - 0.04, floor_v + 1.04, {0.7, 0.7, 0.7});
  c.disc(u0 + kFrame + kWidth - 0.12, floor_v + 1.02, 0.025, {0.6, 0.6, 0.6});
  // A sign and a light switch beside it.
  c.rect(u0 + kFrame + 0.3, floor_v + 1.55, u0 + kFrame + 0.6, floor_v + 1.7, {0.05, 0.35, 0.1});
  c.text("EXIT", u0 + kFrame + 0.33, floor_v + 1.58, 0.08, {0.85, 0.85, 0.85});
  c.rect(u0 + kWidth + 2 * kFrame + 0.12, floor_v + 1.05, u0 + kWidth + 2 * kFrame + 0.2, floor_v + 1.17,
         {0.8, 0.8, 0.78});
}

void paint_facade(Canvas& c, cv::RNG& rng, double w, double h, const Rgb& albedo) {
  // Storeys 3 m high with a row of windows each; a cornice between storeys.
  constexpr double kStorey = 3.0, kWindowW = 1.1, kWindowH = 1.5, kBay = 2.4;
  const int bays = std::max(1, static_cast<int>(w / kBay));
  const double margin = (w - bays * kBay) / 2;
  for (double floor = 0; floor + kStorey <= h + 1e-9; floor += kStorey) {
    c.rect(0, floor + kStorey - 0.18, w, floor + kStorey - 0.06, scaled(albedo, 1.35));
    for (int b = 0; b < bays; ++b) {
      const double u = margin + b * kBay + (kBay - kWindowW) / 2;
      const double v = floor + 0.9;
      if (floor == 0 && b == bays / 2) {
        c.rect(u - 0.1, 0, u + kWindowW + 0.1, 2.3, {0.25, 0.16, 0.1});  // a door
        c.frame(u - 0.1, 0, u + kWindowW + 0.1, 2.3, 0.06, {0.7, 0.7, 0.68});
        continue;
      }
      c.rect(u, v, u + kWindowW, v + kWindowH, random_colour(rng, 0.03, 0.09));  // dark glass
      c.frame(u, v, u + kWindowW, v + kWindowH, 0.06, {0.75, 0.75, 0.72});
      c.rect(u + kWindowW / 2 - 0.03, v, u + kWindowW / 2 + 0.03, v + kWindowH, {0.75, 0.75, 0.72});
      c.rect(u - 0.05, v - 0.08, u + kWindowW + 0.05, v, scaled(albedo, 1.3));  // sill
    }
  }
}

}  // namespace

cv::Scalar srgb_colour(const Rgb& r) {
  auto code = [](double v) { return std::round(255.0 * srgb_encode(v)); };
  return cv::Scalar(code(r[2]), code(r[1]), code(r[0]));
}

bool SurfaceRect::overlaps(const SurfaceRect& o, double gap) const {
  return u0 < o.u1 + gap && o.u0 < u1 + gap && v0 < o.v1 + gap && o.v0 < v1 + gap;
}

cv::Mat paint_wall(const WallPaint& p, double texel_m, std::uint64_t seed) {
  cv::RNG rng(seed);
  Canvas c(p.width_m, p.height_m, texel_m, p.albedo);
  c.mottle(rng, 0.02, 0.6);
  if (p.style == WallStyle::kPlain) return c.image();
  if (p.style == WallStyle::kCourtyard) {
    paint_facade(c, rng, p.width_m, p.height_m, p.albedo);
    // Plaster joints.
    for (double u = 1.2; u < p.width_m; u += 3.7) c.line(u, 0, u, p.height_m, 0.01, scaled(p.albedo, 0.7));
    return c.image();
  }
  std::vector<SurfaceRect> used = p.keep_out;
  // Skirting board and a power socket every 2 m.
  c.rect(0, 0, p.width_m, 0.08, {0.12, 0.12, 0.12});
  for (double u = 0.7; u + 0.1 < p.width_m; u += 2.0) c.rect(u, 0.28, u + 0.08, 0.36, {0.78, 0.78, 0.76});
  if (p.door) {
    paint_door(c, p.door_u_m, 0.0);
    used.push_back({p.door_u_m - 0.1, 0, p.door_u_m + 1.35, 2.25});
  }
  if (p.whiteboard && p.width_m > 2.6) {
    const double wu = 0.5 * (p.width_m - 1.8);
    SurfaceRect board{wu, 0.9, wu + 1.8, 1.9};
    bool free = true;
    for (const SurfaceRect& r : used) free = free && !board.overlaps(r, 0.1);
    if (free) {
      paint_whiteboard(c, rng, board.u0, board.v0, 1.8, 1.0);
      used.push_back(board);
    }
  }
  for (int i = 0, placed = 0; i < 200 && placed < p.posters; ++i) {
    const double w = rng.uniform(0.35, 0.9), h = w * rng.uniform(0.9, 1.5);
    const double u0 = rng.uniform(0.15, std::max(0.16, p.width_m - w - 0.15));
    const double v0 = rng.uniform(0.9, std::max(0.91, std::min(p.height_m - h - 0.2, 2.3 - h)));
    const SurfaceRect r{u0, v0, u0 + w, v0 + h};
    if (r.u1 > p.width_m - 0.05 || r.v1 > p.height_m - 0.05) continue;
    bool free = true;
    for (const SurfaceRect& q : used) free = free && !r.overlaps(q, 0.12);
    if (!free) continue;
    paint_poster(c, rng, u0, v0, w, h);
    used.push_back(r);
    ++placed;
  }
  return c.image();
}

cv::Mat paint_floor(FloorStyle style, double width_m, double depth_m, const Rgb& albedo, double texel_m,
                    std::uint64_t seed) {
  cv::RNG rng(seed);
  Canvas c(width_m, depth_m, texel_m, albedo);
  if (style == FloorStyle::kPlain) {
    c.mottle(rng, 0.03, 0.8);
    return c.image();
  }
  const bool paving = style == FloorStyle::kPaving;
  const double tw = paving ? 0.6 : 0.4, th = paving ? 0.3 : 0.4, grout = paving ? 0.012 : 0.005;
  for (int row = 0; row * th < depth_m; ++row) {
    const double offset = paving && row % 2 ? tw / 2 : 0.0;
    for (double u = -offset; u < width_m; u += tw) {
      c.rect(u, row * th, u + tw, (row + 1) * th, scaled(albedo, rng.uniform(0.85, 1.15)));
    }
  }
  const Rgb grout_colour = scaled(albedo, 0.45);
  for (int row = 0; row * th < depth_m; ++row) {
    c.line(0, row * th, width_m, row * th, grout, grout_colour);
    const double offset = paving && row % 2 ? tw / 2 : 0.0;
    for (double u = -offset; u < width_m; u += tw) c.line(u, row * th, u, (row + 1) * th, grout, grout_colour);
  }
  c.mottle(rng, 0.04, 0.5);
  return c.image();
}

cv::Mat paint_ceiling(CeilingStyle style, double width_m, double depth_m, const Rgb& albedo, double texel_m,
                      std::uint64_t seed) {
  cv::RNG rng(seed);
  Canvas c(width_m, depth_m, texel_m, albedo);
  if (style != CeilingStyle::kTiles) return c.image();  // plain plaster (kOpen has no ceiling at all)
  constexpr double kTile = 0.6, kBar = 0.024;
  for (double v = 0; v < depth_m; v += kTile) {
    for (double u = 0; u < width_m; u += kTile) {
      c.rect(u, v, u + kTile, v + kTile, scaled(albedo, rng.uniform(0.93, 1.05)));
    }
  }
  const Rgb bar = {0.85, 0.85, 0.84};
  for (double v = 0; v < depth_m; v += kTile) c.rect(0, v - kBar / 2, width_m, v + kBar / 2, bar);
  for (double u = 0; u < width_m; u += kTile) c.rect(u - kBar / 2, 0, u + kBar / 2, depth_m, bar);
  // A smoke detector and a few vents.
  c.disc(width_m * 0.37, depth_m * 0.62, 0.06, {0.85, 0.85, 0.85});
  c.ring(width_m * 0.37, depth_m * 0.62, 0.04, 0.005, {0.3, 0.3, 0.3});
  for (int i = 0; i < 3; ++i) {
    const double u = std::floor(rng.uniform(0.1, 0.9) * width_m / kTile) * kTile;
    const double v = std::floor(rng.uniform(0.1, 0.9) * depth_m / kTile) * kTile;
    c.rect(u + 0.05, v + 0.05, u + kTile - 0.05, v + kTile - 0.05, {0.6, 0.6, 0.6});
    for (double x = u + 0.1; x < u + kTile - 0.1; x += 0.06) c.line(x, v + 0.08, x, v + kTile - 0.08, 0.012, {0.2, 0.2, 0.2});
  }
  return c.image();
}

cv::Mat paint_wood(double width_m, double depth_m, const Rgb& albedo, double texel_m, std::uint64_t seed) {
  cv::RNG rng(seed);
  Canvas c(width_m, depth_m, texel_m, albedo);
  // Grain: thin streaks along U of slightly varying tone.
  for (double v = 0; v < depth_m; v += rng.uniform(0.004, 0.02)) {
    c.line(0, v, width_m, v + rng.uniform(-0.01, 0.01), 0.003, scaled(albedo, rng.uniform(0.9, 1.08)));
  }
  c.mottle(rng, 0.05, 0.3);
  return c.image();
}

cv::Mat paint_label(double width_m, double height_m, const Rgb& albedo, double texel_m, std::uint64_t seed) {
  cv::RNG rng(seed);
  Canvas c(width_m, height_m, texel_m, albedo);
  const double m = 0.12 * std::min(width_m, height_m);
  if (width_m > 0.05 && height_m > 0.05) {
    c.rect(m, height_m * 0.55, width_m - m, height_m - m, {0.8, 0.78, 0.7});
    c.text(kWords[rng.uniform(0, static_cast<int>(kWords.size()))], m * 1.3, height_m * 0.6,
           0.18 * height_m, {0.05, 0.05, 0.05});
  }
  c.rect(0, height_m * 0.15, width_m, height_m * 0.22, scaled(albedo, 0.5));
  return c.image();
}

WindowPaint paint_window(const WindowOptions& w, double texel_m) {
  const Rgb frame = {0.75, 0.75, 0.74};
  Canvas c(w.size_m[0], w.size_m[1], texel_m, frame);
  cv::Mat mask(c.image().size(), CV_8UC1, cv::Scalar(0));
  std::vector<SurfaceRect> panes;
  const double pw = (w.size_m[0] - w.mullion_m * (w.pane_columns + 1)) / w.pane_columns;
  const double ph = (w.size_m[1] - w.mullion_m * (w.pane_rows + 1)) / w.pane_rows;
  for (int i = 0; i < w.pane_columns; ++i) {
    for (int j = 0; j < w.pane_rows; ++j) {
      const double u0 = w.mullion_m + i * (pw + w.mullion_m), v0 = w.mullion_m + j * (ph + w.mullion_m);
      c.rect(u0, v0, u0 + pw, v0 + ph, {0, 0, 0});
      cv::rectangle(mask, c.px(u0, v0 + ph), c.px(u0 + pw, v0) - cv::Point(1, 1), cv::Scalar(255), cv::FILLED);
      panes.push_back({u0, v0, u0 + pw, v0 + ph});
    }
  }
  return {c.image(), mask, panes};
}

}  // namespace omnilux
