#include "sim/scene_options.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>
#include <tuple>

#include "core/checks.h"
#include "core/error.h"
#include "sim/board_print.h"
#include "sim/frame_format.h"

namespace omnilux {
namespace {

class Checker {
 public:
  explicit Checker(Problems& problems) : problems_(problems) {}

  void problem(std::string field, std::string message) { problems_.push_back({std::move(field), std::move(message)}); }

  // Names that recordings, logs and the scene's lists use: one word.
  void word(const std::string& field, const std::string& name) {
    bool ok = !name.empty();
    for (unsigned char ch : name) ok = ok && (std::isalnum(ch) || ch == '_' || ch == '-');
    if (!ok) problem(field, "must be a non-empty word of letters, digits, '_' or '-'");
  }

  // Bounded quantities (core/checks.h): a scene is a room, not a planet.
  template <class Array>
  bool within(const std::string& field, const Array& values, const check::Range& range) {
    return check::numbers(problems_, field, values, range);
  }
  bool number(const std::string& field, double v, const check::Range& range) {
    return check::number(problems_, field, v, range);
  }
  bool integer(const std::string& field, int v, int lo, int hi, std::string_view unit = "") {
    return check::integer(problems_, field, v, lo, hi, unit);
  }
  void nested(const std::string& prefix, const Problems& inner) { append_problems(problems_, prefix, inner); }


 private:
  Problems& problems_;
};

// Inside the box [lo, lo + size] with a tolerance for things flush with a wall.
bool inside(const std::array<double, 3>& p, const std::array<double, 3>& lo, const std::array<double, 3>& size) {
  constexpr double kFlush = 1e-9;
  for (int i = 0; i < 3; ++i) {
    if (p[i] < lo[i] - kFlush || p[i] > lo[i] + size[i] + kFlush) return false;
  }
  return true;
}

// The checks both cameras share.
void check_camera(Checker& c, const std::string& name, PixelFormat format, double frame_rate_hz,
                  const SensorOptions& sensor) {
  c.word("name", name);
  c.number("frame_rate_hz", frame_rate_hz, check::kFrameRateHz);
  if (!sensor_supports(sensor.bit_depth, format)) {
    c.problem("pixel_format", std::string(pixel_format_name(format)) + " needs a sensor deeper than 8 bits");
  }
}

// A camera's exposure range: both ends in range, and in order.
void check_exposure_limits(Checker& c, double min_exposure_us, double max_exposure_us) {
  if (c.number("min_exposure_us", min_exposure_us, check::kPositiveExposureUs) &&
      c.number("max_exposure_us", max_exposure_us, check::kPositiveExposureUs) &&
      !(max_exposure_us >= min_exposure_us)) {
    c.problem("max_exposure_us", "must be at least min_exposure_us");
  }
}

// A lens polynomial's coefficients (distortion in θ, vignetting in ρ², both normalised):
// past ±10 no lens is described, and the fold checks below would test a polynomial that
// overflows between their samples.
constexpr check::Range kLensCoefficient{-10, 10, ""};

// The checks lamps and windows share: a named rectangle posed in the room that emits.
template <class Emitter>
void check_emitter(Checker& c, const Emitter& e) {
  c.word("name", e.name);
  c.within("center_m", e.center_m, check::kCoordinateM);
  c.within("size_m", e.size_m, check::kPositiveLengthM);
  c.within("rotation_deg", e.rotation_deg, check::kAngleDeg);
  c.within("radiance", e.radiance, check::kRadiance);
}

// A list of the scene's named things ([[lamps]], [[windows]], [[objects]]): each valid,
// lamps and windows inside the room, every name unique across the lists.
template <class Item>
void check_list(Checker& c, const std::string& list, const std::vector<Item>& items, const RoomOptions& room,
                std::set<std::string>& names) {
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string field = list + "[" + std::to_string(i) + "]";
    c.nested(field, items[i].validate());
    if constexpr (std::tuple_size_v<decltype(Item::center_m)> == 3) {
      if (!inside(items[i].center_m, room.min_m, room.size_m)) c.problem(field + ".center_m", "is outside the room");
    }
    if (!names.insert(items[i].name).second) c.problem(field + ".name", "\"" + items[i].name + "\" is used twice");
  }
}

// The textures and light maps a scene bakes grow with its size over its cells: bound
// their sides before an allocation of terabytes is asked of OpenCV.
void check_image_sizes(Checker& c, const RoomOptions& room, const TableOptions& table, const LightingOptions& lighting) {
  // 16384 texels a side: 805 MB for one 8-bit RGB texture.
  constexpr double kMaxTexelsPerSide = 16384;
  // Light-map cells per side: each is traced with hemisphere samples per bounce.
  constexpr double kMaxCellsPerSide = 2048;
  const double room_side = *std::max_element(room.size_m.begin(), room.size_m.end());
  const double table_side = std::max(table.size_m[0], table.size_m[1]);
  auto bound = [&](const std::string& field, double side_m, double cell_m, double limit, const char* what) {
    if (side_m / cell_m > limit) {
      c.problem(field, "is too fine for the scene: " + check::format_number(side_m) + " m at " + check::format_number(cell_m) +
                           " m per " + what + " needs more than " + check::format_number(limit) + " per side");
    }
  };
  bound("lighting.texel_m", room_side, lighting.texel_m, kMaxTexelsPerSide, "texel");
  bound("lighting.cell_m", room_side, lighting.cell_m, kMaxCellsPerSide, "cell");
  bound("lighting.table_cell_m", table_side, lighting.table_cell_m, kMaxCellsPerSide, "cell");
  // The table's wood is painted finer than the walls (sim_scene.cpp).
  bound("table.size_m", table_side, std::min(lighting.texel_m, kTableTexelM), kMaxTexelsPerSide, "texel");
}

}  // namespace

Problems RoomOptions::validate() const {
  Problems problems;
  Checker c(problems);
  c.within("min_m", min_m, check::kCoordinateM);
  c.within("size_m", size_m, check::kPositiveLengthM);
  c.within("wall_albedo", wall_albedo, check::kUnitInterval);
  c.within("ceiling_albedo", ceiling_albedo, check::kUnitInterval);
  c.within("floor_albedo", floor_albedo, check::kUnitInterval);
  c.integer("posters", posters, 0, 64);
  return problems;
}

Problems LampOptions::validate() const {
  Problems problems;
  Checker c(problems);
  check_emitter(c, *this);
  if (!(housing_margin_m >= 0 && housing_margin_m < 1)) c.problem("housing_margin_m", "must be in [0, 1) metres");
  return problems;
}

Problems WindowOptions::validate() const {
  Problems problems;
  Checker c(problems);
  check_emitter(c, *this);
  c.integer("pane_columns", pane_columns, 1, 16);
  c.integer("pane_rows", pane_rows, 1, 16);
  if (!(mullion_m >= 0)) {
    c.problem("mullion_m", "must be non-negative");
  } else if (mullion_m * (pane_columns + 1) >= size_m[0] || mullion_m * (pane_rows + 1) >= size_m[1]) {
    c.problem("mullion_m", "the mullions leave no glass");
  }
  return problems;
}

Problems TableOptions::validate() const {
  Problems problems;
  Checker c(problems);
  c.within("center_m", center_m, check::kCoordinateM);
  c.within("size_m", size_m, check::kPositiveLengthM);
  check::number(problems, "thickness_m", thickness_m, check::kPositiveLengthM);
  c.within("albedo", albedo, check::kUnitInterval);
  return problems;
}

Problems SimBoardOptions::validate() const {
  Problems problems;
  Checker c(problems);
  c.nested("", board.validate());
  c.number("margin_m", margin_m, check::kLengthM);
  c.number("dot_albedo", dot_albedo, check::kUnitInterval);
  if (dot_albedo >= board.albedo) c.problem("dot_albedo", "must be darker than the board's white (albedo)");
  if (!(marker_scale >= 1 && marker_scale < 3)) c.problem("marker_scale", "must be in [1, 3)");
  if (board.marker == BoardMarker::kCorner && board.dot_diameter_m * marker_scale >= board.pitch_m) {
    c.problem("marker_scale", "the marker dot would touch its neighbours");
  }
  return problems;
}

Problems BoxOptions::validate() const {
  Problems problems;
  Checker c(problems);
  c.word("name", name);
  c.within("center_m", center_m, check::kCoordinateM);
  c.within("size_m", size_m, check::kPositiveLengthM);
  check::number(problems, "yaw_deg", yaw_deg, check::kAngleDeg);
  c.within("albedo", albedo, check::kUnitInterval);
  return problems;
}

Problems SceneEvent::validate() const {
  Problems problems;
  Checker c(problems);
  if (at_s.has_value() == at_frame.has_value()) {
    c.problem(at_s ? "at_frame" : "at_s", "give exactly one of at_s (seconds) and at_frame (viewport frames)");
  } else if (at_s && !(*at_s > 0 && *at_s <= kMaxTimelineS)) {
    c.problem("at_s", "must be a finite time after the start (> 0 s) of at most 1e7 s");
  } else if (at_frame && *at_frame <= 0) {
    c.problem("at_frame", "must be a viewport frame after the first (> 0)");
  }
  if (target.empty()) c.problem("target", "name the lamp or window that changes");
  const int changes = radiance.has_value() + scale.has_value() + on.has_value();
  if (changes != 1) {
    c.problem(changes == 0 ? "radiance" : (on ? "on" : "scale"), "give exactly one of radiance, scale and on");
  }
  if (radiance) c.within("radiance", *radiance, check::kRadiance);
  if (scale) check::number(problems, "scale", *scale, {0, check::kRadiance.hi, ""});
  return problems;
}

double SceneEvent::time() const { return at_s ? *at_s : at_frame.value_or(0); }

const std::vector<std::pair<std::string, SensorCurve>>& sensor_curve_names() {
  static const std::vector<std::pair<std::string, SensorCurve>> names = {
      {"srgb", SensorCurve::kSrgb},
      {"gamma", SensorCurve::kGamma},
      {"s_curve", SensorCurve::kSCurve},
      {"linear", SensorCurve::kLinear},
  };
  return names;
}

std::string sensor_curve_name(SensorCurve curve) {
  for (const auto& [name, value] : sensor_curve_names()) {
    if (value == curve) return name;
  }
  return "?";
}

Problems ResponseOptions::validate() const {
  Problems problems;
  Checker c(problems);
  if (curve == SensorCurve::kGamma || curve == SensorCurve::kSCurve) c.number("gamma", gamma, {0.2, 5, ""});
  // Below 1 the S-curve stays strictly increasing, so the response can be recovered.
  if (curve == SensorCurve::kSCurve && !(s_strength >= 0 && s_strength < 1)) {
    c.problem("s_strength", "must be in [0, 1)");
  }
  if (!(black_level >= 0 && black_level < 0.5)) c.problem("black_level", "must be in [0, 0.5)");
  return problems;
}

Problems SensorOptions::validate() const {
  Problems problems;
  Checker c(problems);
  c.nested("", response.validate());  // flat in [viewport] / [fisheye]
  if (bit_depth != 8 && bit_depth != 12 && bit_depth != 16) c.problem("bit_depth", "must be 8, 12 or 16");
  check::number(problems, "sensitivity", sensitivity, {0, 1e6, "full scale per radiance unit per second", true});
  check::number(problems, "full_well_e", full_well_e, {0, 1e7, "e⁻", true});
  check::number(problems, "read_noise_e", read_noise_e, {0, 1e6, "e⁻"});
  return problems;
}

Problems ViewportSimOptions::validate() const {
  Problems problems;
  Checker c(problems);
  check_camera(c, name, pixel_format, frame_rate_hz, sensor);
  c.integer("width", width, 8, check::kMaxImageSidePx, "px");
  c.integer("height", height, 8, check::kMaxImageSidePx, "px");
  check::number(problems, "focal_mm", focal_mm, {0, 1000, "mm", true});
  // |κ1| of a real lens is well below 0.1 /mm²; past 1 /mm² the image is no longer a lens's.
  c.number("kappa1_per_mm2", kappa1_per_mm2, {-1, 1, "/mm²"});
  c.number("sx", sx, {0.1, 10, "", false});
  c.within("pixel_size_mm", pixel_size_mm, {0, 1, "mm", true});
  c.within("center_offset_px", center_offset_px, check::kPixelOffsetPx);
  c.within("position_m", position_m, check::kCoordinateM);
  c.within("look_at_m", look_at_m, check::kCoordinateM);
  const double dx = look_at_m[0] - position_m[0];
  const double dy = look_at_m[1] - position_m[1];
  const double dz = look_at_m[2] - position_m[2];
  if (dx * dx + dy * dy < 1e-12 * (1 + dz * dz)) {
    c.problem("look_at_m", "must not be straight above or below position_m (the image's up is undefined)");
  }
  c.number("exposure_us", exposure_us, {0, check::kExposureUs.hi, "µs (0: auto-exposed, then locked)"});
  c.number("calibration_exposure_us", calibration_exposure_us, {0, check::kExposureUs.hi, "µs (0: auto-exposed)"});
  check_exposure_limits(c, min_exposure_us, max_exposure_us);
  check::number(problems, "gain", gain, check::kGain);
  c.integer("supersampling", supersampling, 1, 16);
  c.integer("calibration_supersampling", calibration_supersampling, 1, 32);
  c.integer("edge_supersampling", edge_supersampling, 0, 32);
  c.nested("", sensor.validate());
  // Tsai's κ1 maps undistorted radius r_u to distorted r_d with r_u = r_d(1 + κ1 r_d²),
  // which is monotonic out to the image corner only when 1 + 3κ1 r_d² > 0.
  const double half_w = 0.5 * width * pixel_size_mm[0] / sx + std::abs(center_offset_px[0]) * pixel_size_mm[0];
  const double half_h = 0.5 * height * pixel_size_mm[1] + std::abs(center_offset_px[1]) * pixel_size_mm[1];
  if (1 + 3 * kappa1_per_mm2 * (half_w * half_w + half_h * half_h) <= 0) {
    c.problem("kappa1_per_mm2", "folds the image over itself before the corners (1 + 3κ1r² <= 0)");
  }
  return problems;
}

Problems FisheyeSimOptions::validate() const {
  Problems problems;
  Checker c(problems);
  check_camera(c, name, pixel_format, frame_rate_hz, sensor);
  c.integer("width", width, 8, check::kMaxImageSidePx, "px");
  c.integer("height", height, 8, check::kMaxImageSidePx, "px");
  c.number("fov_deg", fov_deg, {60, 270, "°"});
  c.within("center_offset_px", center_offset_px, check::kPixelOffsetPx);
  if (c.within("distortion", distortion, kLensCoefficient)) {
    // θ_d(θ) must grow over the whole field of view, or two directions image to one radius.
    constexpr int kSteps = 360;
    const double theta_max = 0.5 * fov_deg * std::numbers::pi / 180;
    for (int i = 1; i <= kSteps; ++i) {
      const double t = theta_max * i / kSteps;
      double slope = 1, power = 1;
      int order = 3;
      for (double k : distortion) {
        power *= t * t;
        slope += order * k * power;
        order += 2;
      }
      if (!(slope > 0)) {
        c.problem("distortion", "folds the image over itself at " + check::format_number(t * 180 / std::numbers::pi) +
                                    "° off the axis (θ_d stops growing with θ)");
        break;
      }
    }
  }
  if (c.within("vignetting", vignetting, kLensCoefficient)) {
    // The vignetting factor must stay positive over the image circle, or the truth
    // would ask for a division by zero where nothing is dark.
    for (int i = 0; i <= 100; ++i) {
      const double rho2 = (i / 100.0) * (i / 100.0);
      double v = 1, p = 1;
      for (double a : vignetting) {
        p *= rho2;
        v += a * p;
      }
      if (!(v > 0.01)) {
        c.problem("vignetting", "the factor falls to 1% or below inside the image circle");
        break;
      }
    }
  }
  if (positions.empty()) c.problem("positions", "at least one capture position (C1, C2) is needed");
  std::set<std::string> tags;
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const std::string field = "positions[" + std::to_string(i) + "]";
    if (!is_capture_tag(positions[i].tag)) {
      c.problem(field + ".tag", "must be \"C1\", \"C2\" or a further \"C3\" ... \"C9\"");
    } else if (!tags.insert(positions[i].tag).second) {
      c.problem(field + ".tag", "position " + positions[i].tag + " is given twice");
    }
    c.within(field + ".position_m", positions[i].position_m, check::kCoordinateM);
    c.within(field + ".rotation_deg", positions[i].rotation_deg, check::kAngleDeg);
  }
  check_exposure_limits(c, min_exposure_us, max_exposure_us);
  if (c.number("max_gain", max_gain, check::kGain) && !(max_gain >= gain)) c.problem("max_gain", "must be at least gain");
  for (std::size_t i = 0; i < exposures_us.size(); ++i) {
    if (!c.number("exposures_us[" + std::to_string(i) + "]", exposures_us[i], check::kPositiveExposureUs)) break;
    if (i > 0 && !(exposures_us[i] > exposures_us[i - 1])) {
      c.problem("exposures_us", "must be strictly increasing");
      break;
    }
  }
  check::number(problems, "gain", gain, check::kGain);
  c.integer("supersampling", supersampling, 1, 16);
  c.integer("edge_supersampling", edge_supersampling, 0, 32);
  c.nested("", sensor.validate());
  return problems;
}

Problems LightingOptions::validate() const {
  Problems problems;
  Checker c(problems);
  c.integer("bounces", bounces, 1, 8);
  c.integer("emitter_samples", emitter_samples, 1, 64);
  c.integer("hemisphere_samples", hemisphere_samples, 1, 64);
  c.integer("table_hemisphere_samples", table_hemisphere_samples, 1, 128);
  c.number("cell_m", cell_m, {0.005, 2, "m"});
  c.number("table_cell_m", table_cell_m, {0.002, 0.5, "m"});
  c.number("texel_m", texel_m, {0.001, 0.1, "m"});
  return problems;
}

Problems SceneOptions::validate() const {
  Problems problems;
  Checker c(problems);
  c.word("name", name);
  if (seed < 0) c.problem("seed", "must be non-negative");
  c.integer("frames", frames, 1, kMaxSceneFrames);
  c.nested("room", room.validate());
  c.within("sky.radiance", sky.radiance, check::kRadiance);
  std::set<std::string> names;
  check_list(c, "lamps", lamps, room, names);
  check_list(c, "windows", windows, room, names);
  c.nested("table", table.validate());
  c.nested("board", board.validate());
  check_list(c, "objects", objects, room, names);
  c.nested("viewport", viewport.validate());
  c.nested("fisheye", fisheye.validate());
  c.nested("lighting", lighting.validate());
  for (std::size_t i = 0; i < events.size(); ++i) {
    const std::string field = "events[" + std::to_string(i) + "]";
    c.nested(field, events[i].validate());
    const SceneEvent& e = events[i];
    const bool lamp = std::any_of(lamps.begin(), lamps.end(), [&](const LampOptions& l) { return l.name == e.target; });
    const bool window =
        std::any_of(windows.begin(), windows.end(), [&](const WindowOptions& w) { return w.name == e.target; });
    if (!e.target.empty() && !lamp && !window) {
      c.problem(field + ".target", "no lamp or window named '" + e.target + "'");
    }
    if (e.scale && !check::violation(*e.scale, {0, check::kRadiance.hi, ""})) {
      Rgb before{};
      for (const LampOptions& l : lamps) before = l.name == e.target ? l.radiance : before;
      for (const WindowOptions& w : windows) before = w.name == e.target ? w.radiance : before;
      for (std::size_t k = 0; k < 3; ++k) {
        if (!check::number(problems, field + ".scale", before[k] * *e.scale, check::kRadiance)) break;
      }
    }
    // Times on two clocks would not order.
    if (i > 0 && e.at_s.has_value() != events[0].at_s.has_value() && (e.at_s || e.at_frame)) {
      c.problem(field + (e.at_s ? ".at_s" : ".at_frame"),
                std::string("the events of a scene all use one clock, and events[0] uses ") +
                    (events[0].at_s ? "at_s" : "at_frame"));
    }
  }
  if (!problems.empty()) return problems;

  // Checks across sections, on values already known to be sane.
  const double tx0 = table.center_m[0] - table.size_m[0] / 2, tx1 = table.center_m[0] + table.size_m[0] / 2;
  const double ty0 = table.center_m[1] - table.size_m[1] / 2, ty1 = table.center_m[1] + table.size_m[1] / 2;
  if (tx0 <= room.min_m[0] || ty0 <= room.min_m[1] || tx1 >= room.min_m[0] + room.size_m[0] ||
      ty1 >= room.min_m[1] + room.size_m[1]) {
    c.problem("table.center_m", "the table must stand inside the room");
  }
  if (!(room.min_m[2] < -table.thickness_m)) {
    c.problem("room.min_m", "the floor (z) must lie below the table (its top is z = 0)");
  }
  if (!(room.min_m[2] + room.size_m[2] > 0.5)) c.problem("room.size_m", "the ceiling must be above the table top");
  const Eigen::Vector2d card = BoardPrint(board).half_size();
  const double half_x = card.x(), half_y = card.y();
  if (-half_x < tx0 || half_x > tx1 || -half_y < ty0 || half_y > ty1) {
    c.problem("board", "the board (centred on the world origin) does not fit on the table");
  }
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const BoxOptions& o = objects[i];
    const double r = 0.5 * std::hypot(o.size_m[0], o.size_m[1]);
    const std::string field = "objects[" + std::to_string(i) + "].center_m";
    if (o.center_m[0] - r < tx0 || o.center_m[0] + r > tx1 || o.center_m[1] - r < ty0 || o.center_m[1] + r > ty1) {
      c.problem(field, "the object must stand on the table");
    }
    if (std::abs(o.center_m[0]) < half_x + r && std::abs(o.center_m[1]) < half_y + r) {
      c.problem(field, "the object would stand on the calibration board");
    }
  }
  for (std::size_t i = 0; i < fisheye.positions.size(); ++i) {
    const CapturePosition& p = fisheye.positions[i];
    const std::string field = "fisheye.positions[" + std::to_string(i) + "].position_m";
    if (!(p.position_m[2] > 0)) c.problem(field, "must be above the table top (z > 0)");
    if (!inside(p.position_m, room.min_m, room.size_m)) c.problem(field, "is outside the room");
  }
  if (!inside(viewport.position_m, room.min_m, room.size_m)) c.problem("viewport.position_m", "is outside the room");
  if (viewport.name == fisheye.name) c.problem("fisheye.name", "must differ from viewport.name");
  check_image_sizes(c, room, table, lighting);
  return problems;
}

std::vector<LampOptions> SceneOptions::default_lamps() {
  // Two rows of three strip lamps hung 3 cm below the ceiling (z = 2.28).
  std::vector<LampOptions> lamps;
  const double xs[] = {-1.2, 0.4, 2.0};
  const double ys[] = {-0.45, 1.55};
  int index = 1;
  for (double y : ys) {
    for (double x : xs) {
      LampOptions lamp;
      lamp.name = "lamp" + std::to_string(index++);
      lamp.center_m = {x, y, 2.25};
      lamps.push_back(lamp);
    }
  }
  return lamps;
}

std::vector<WindowOptions> SceneOptions::default_windows() {
  WindowOptions window;
  window.name = "window";
  window.center_m = {1.1, 3.1 - 0.005, 1.35};  // in the wall at y = max, facing -y
  window.rotation_deg = {-90, 0, 0};
  return {window};
}

std::vector<BoxOptions> SceneOptions::default_objects() {
  BoxOptions book;
  book.name = "book";
  book.center_m = {-0.5, 0.42};
  book.size_m = {0.24, 0.17, 0.035};
  book.yaw_deg = 18;
  book.albedo = {0.12, 0.2, 0.5};
  BoxOptions box;
  box.name = "box";
  box.center_m = {0.36, 0.34};
  box.size_m = {0.12, 0.08, 0.10};
  box.yaw_deg = -25;
  box.albedo = {0.6, 0.18, 0.12};
  return {book, box};
}

namespace {

Rgb* radiance_of(SceneOptions& scene, const std::string& name) {
  for (LampOptions& l : scene.lamps) {
    if (l.name == name) return &l.radiance;
  }
  for (WindowOptions& w : scene.windows) {
    if (w.name == name) return &w.radiance;
  }
  return nullptr;
}

}  // namespace

std::vector<SceneState> scene_states(const SceneOptions& scene) {
  SceneState first;
  first.scene = scene;
  first.scene.events.clear();
  std::vector<SceneState> states = {first};
  std::vector<SceneEvent> events = scene.events;
  std::stable_sort(events.begin(), events.end(),
                   [](const SceneEvent& a, const SceneEvent& b) { return a.time() < b.time(); });
  std::optional<double> last_time;
  for (const SceneEvent& e : events) {
    if (e.time() != last_time) {
      SceneState next = states.back();
      next.index = static_cast<int>(states.size());
      next.at_s = e.at_s;
      next.at_frame = e.at_frame;
      states.push_back(std::move(next));
      last_time = e.time();
    }
    Rgb* radiance = radiance_of(states.back().scene, e.target);
    if (!radiance) continue;  // validate() names it
    if (e.radiance) {
      *radiance = *e.radiance;
    } else if (e.scale) {
      for (double& v : *radiance) v *= *e.scale;
    } else if (e.on) {
      *radiance = *e.on ? *radiance_of(first.scene, e.target) : Rgb{0, 0, 0};
    }
  }
  return states;
}

SceneOptions scaled_scene(SceneOptions scene, double factor) {
  if (!(factor > 0) || !std::isfinite(factor)) {
    throw Error(ErrorCode::kInvalidArgument, "size scale must be positive, not " + std::to_string(factor));
  }
  auto scale = [factor](int n) { return std::max(8, static_cast<int>(std::lround(n * factor))); };
  ViewportSimOptions& v = scene.viewport;
  const int w = scale(v.width), h = scale(v.height);
  // Keep the sensor's physical size, so the field of view and the pose stay.
  v.pixel_size_mm = {v.pixel_size_mm[0] * v.width / w, v.pixel_size_mm[1] * v.height / h};
  v.center_offset_px = {v.center_offset_px[0] * w / v.width, v.center_offset_px[1] * h / v.height};
  v.width = w;
  v.height = h;
  FisheyeSimOptions& f = scene.fisheye;
  const int fw = scale(f.width), fh = scale(f.height);
  f.center_offset_px = {f.center_offset_px[0] * fw / f.width, f.center_offset_px[1] * fh / f.height};
  f.width = fw;
  f.height = fh;
  return scene;
}

}  // namespace omnilux
