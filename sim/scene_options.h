// The simulated lab rig's scene: plain options with defaults and validate(), read from
// a scene file (config/scenes/*.toml) by sim/scene_loader.h.
//
// The default-constructed SceneOptions is the default lab (config/scenes/lab.toml
// spells it out): a 6 × 5 × 3 m room lit by six ceiling strip lamps, a window, posters
// and a door on the walls, a table whose top is the world plane z = 0 with the dot
// board centred on the origin, and the rig of config/examples/lab-replay.toml: a
// 1280 × 960 viewport camera looking obliquely at the table and a 1024 × 1024 fisheye
// looking up from C1 = (-0.25, 0.30, 0.05) and C2 = (0.25, 0.30, 0.05).
//
// Every surface is a Lambertian emitter whose radiance is known (sim/sim_scene.h):
// lamps, windows and the sky emit; every other surface reflects the light it receives
// from the rest of the scene, baked once (sim/lighting.h).
#pragma once

#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/problem.h"
#include "drivers/camera_options.h"
#include "drivers/pixel_format.h"
#include "pipeline/calibration/board_options.h"

namespace omnilux {

using Rgb = std::array<double, 3>;  // linear RGB: a radiance, or a reflectance in [0, 1]

// How the walls, floor and ceiling are painted (sim/textures.h).
enum class WallStyle {
  kLab,        // painted walls with posters, a whiteboard, a door in its frame, skirting
  kPlain,      // uniform paint: no features at all
  kCourtyard,  // building facades: rows of window frames, a door, plaster joints
};
enum class CeilingStyle {
  kTiles,  // suspended-ceiling tiles in a T-bar grid
  kPlain,  // uniform plaster: no features
  kOpen,   // no ceiling: the top of the box is the sky (SkyOptions)
};
enum class FloorStyle { kTiles, kPlain, kPaving };

struct RoomOptions {
  std::array<double, 3> min_m = {-2.6, -1.9, -0.72};  // corner of the floor; z is the floor height
  std::array<double, 3> size_m = {6.0, 5.0, 3.0};
  WallStyle walls = WallStyle::kLab;
  CeilingStyle ceiling = CeilingStyle::kTiles;
  FloorStyle floor = FloorStyle::kTiles;
  Rgb wall_albedo = {0.35, 0.35, 0.33};
  Rgb ceiling_albedo = {0.7, 0.7, 0.68};
  Rgb floor_albedo = {0.25, 0.23, 0.2};
  int posters = 9;    // posters spread over the walls (WallStyle::kLab)
  bool door = true;   // a door in its frame on the wall at y = min
  bool operator==(const RoomOptions&) const = default;
  Problems validate() const;
};

// A rectangular Lambertian emitter: a strip lamp (fluorescent diffuser) or a wall lamp.
// In its own frame the rectangle spans x (length) and y (width) about its centre and
// emits towards -z; rotation_deg = [0, 0, 0] hangs it from a ceiling, shining down.
struct LampOptions {
  std::string name;
  std::array<double, 3> center_m = {0, 0, 0};
  std::array<double, 2> size_m = {1.2, 0.025};
  std::array<double, 3> rotation_deg = {0, 0, 0};  // R = Rz(z)·Ry(y)·Rx(x)
  Rgb radiance = {1000, 980, 930};
  double housing_margin_m = 0.03;  // dark fixture around the emitter, just behind it
  bool operator==(const LampOptions&) const = default;
  Problems validate() const;
};

// A window: a rectangle of panes (emitting the daylight behind them) split by mullions
// (a white frame), just in front of a wall. Frame as LampOptions: it shines towards -z
// of its own frame, so [90, 0, 0] faces +y (a window in the wall at y = min).
struct WindowOptions {
  std::string name;
  std::array<double, 3> center_m = {0, 0, 0};
  std::array<double, 2> size_m = {1.6, 1.2};
  std::array<double, 3> rotation_deg = {90, 0, 0};
  Rgb radiance = {180, 200, 240};  // overcast daylight through tinted glass
  int pane_columns = 2;
  int pane_rows = 2;
  double mullion_m = 0.06;
  bool operator==(const WindowOptions&) const = default;
  Problems validate() const;
};

// The open sky of a room with CeilingStyle::kOpen: a uniform emitter over the opening
// (an overcast sky, no features; the paper's outdoor case).
struct SkyOptions {
  Rgb radiance = {900, 1000, 1200};
  bool operator==(const SkyOptions&) const = default;
};

struct TableOptions {
  std::array<double, 2> center_m = {0.0, 0.15};  // centre of the top in world x, y; the top is z = 0
  std::array<double, 2> size_m = {1.6, 0.9};
  double thickness_m = 0.03;
  Rgb albedo = {0.5, 0.38, 0.26};  // wood
  bool legs = true;
  bool operator==(const TableOptions&) const = default;
  Problems validate() const;
};

// The calibration board lying on the table (only in the calibration frame).
struct SimBoardOptions {
  BoardOptions board;               // pattern, dots, pitch, marker, white albedo
  double margin_m = 0.03;           // white card beyond the outermost dot centres (plus a dot radius)
  double dot_albedo = 0.04;         // the printed black
  double marker_scale = 1.5;        // diameter of the corner marker dot relative to the others
  bool operator==(const SimBoardOptions&) const = default;
  Problems validate() const;
};

// A real object on the table: a box (book, case) standing on z = 0.
struct BoxOptions {
  std::string name;
  std::array<double, 2> center_m = {0, 0};        // world x, y of the centre of its base
  std::array<double, 3> size_m = {0.2, 0.15, 0.05};
  double yaw_deg = 0;                             // rotation about world z
  Rgb albedo = {0.6, 0.2, 0.15};
  bool operator==(const BoxOptions&) const = default;
  Problems validate() const;
};

enum class SensorCurve {
  kSrgb,    // the sRGB transfer function
  kGamma,   // v = x^(1/gamma)
  kSCurve,  // gamma, then blended with a smoothstep of the given strength (a film-like S)
  kLinear,  // v = x (with black_level: a raw sensor)
};

// The names of the curves in scene files and truth: "srgb", "gamma", "s_curve", "linear".
const std::vector<std::pair<std::string, SensorCurve>>& sensor_curve_names();
std::string sensor_curve_name(SensorCurve curve);

// Pixel value v in [0, 1] of a normalised sensor signal x in [0, 1] (1 = saturation):
// v = black_level + (1 - black_level)·curve(x).
struct ResponseOptions {
  SensorCurve curve = SensorCurve::kSrgb;
  double gamma = 2.2;          // kGamma, kSCurve
  double s_strength = 0.5;     // kSCurve: 0 is the plain gamma, 1 the full smoothstep
  double black_level = 0.0;    // fraction of full scale
  bool operator==(const ResponseOptions&) const = default;
  Problems validate() const;
};

// Sensor: signal x = radiance · falloff · exposure · gain · sensitivity, with shot and
// read noise in electrons, clipped at full scale, through the response, quantised.
struct SensorOptions {
  ResponseOptions response;
  int bit_depth = 8;           // 8, 12 or 16 bits per sample
  double sensitivity = 2.5;    // full-scale fraction per radiance unit per second at gain 1
  double full_well_e = 12000;  // electrons at full scale (shot noise)
  double read_noise_e = 4;     // electrons rms
  bool noise = true;           // false: noiseless (the quantisation remains)
  bool operator==(const SensorOptions&) const = default;
  Problems validate() const;
};

// The viewport camera: Tsai's model (f, κ1, image centre, sx, pixel size) at a pose.
struct ViewportSimOptions {
  std::string name = "viewport";  // the camera's name in recordings
  PixelFormat pixel_format = PixelFormat::kRgb8;
  double frame_rate_hz = 30;
  int width = 1280;
  int height = 960;
  double focal_mm = 8.0;
  double kappa1_per_mm2 = 1.5e-3;                  // Tsai's κ1 (distorted = undistorted / (1 + κ1 r²))
  double sx = 1.0;                                 // horizontal scale factor
  std::array<double, 2> pixel_size_mm = {0.00465, 0.00465};
  std::array<double, 2> center_offset_px = {4.5, -3.0};  // image centre minus the image middle
  std::array<double, 3> position_m = {0.0, -0.85, 0.62};
  std::array<double, 3> look_at_m = {0.0, 0.05, 0.0};
  // The live frames' exposure, µs; 0: auto-exposed once on the board (the calibration
  // frame's, sim/sim_bracket.h), then locked.
  double exposure_us = 0;
  // The calibration frame's exposure; 0: auto-exposed on the board as the rig meters it,
  // within the camera's range below.
  double calibration_exposure_us = 0;
  double min_exposure_us = 10;
  double max_exposure_us = 1e6;
  double gain = 1.0;
  int supersampling = 2;              // n × n stratified samples per pixel (box filter)
  int calibration_supersampling = 4;  // the calibration frame: the dots' edges matter
  int edge_supersampling = 8;         // m × m for a pixel on a light's edge (0: none)
  SensorOptions sensor = {.response = {.curve = SensorCurve::kSrgb}, .sensitivity = 3.5};
  bool operator==(const ViewportSimOptions&) const = default;
  Problems validate() const;
};

// The fisheye camera: equidistant r = f·θ, the image circle of `fov_deg` inscribed in
// the image, looking up from each capture position.
struct FisheyeSimOptions {
  std::string name = "fisheye";  // the camera's name in recordings
  PixelFormat pixel_format = PixelFormat::kRgb8;
  double frame_rate_hz = 15;
  int width = 1024;
  int height = 1024;
  double fov_deg = 180;
  std::array<double, 2> center_offset_px = {1.5, -2.0};
  std::vector<double> distortion;  // θ_d = θ(1 + k1θ² + k2θ⁴ + …)
  // Extra vignetting beyond the paper's falloff (Eq. 12): 1 + a1ρ² + a2ρ⁴ + … with
  // ρ = θ / (fov/2). Empty: none.
  std::vector<double> vignetting;
  std::vector<CapturePosition> positions = {{"C1", {-0.25, 0.30, 0.05}, {0, 0, 0}},
                                            {"C2", {0.25, 0.30, 0.05}, {0, 0, 0}}};
  // The bracket of every capture, µs, increasing; empty: the bracket the daemon plans
  // from metering frames (sim/sim_bracket.h), within the exposure limits below.
  std::vector<double> exposures_us;
  double min_exposure_us = 10;   // the camera's shortest exposure (a machine-vision sensor's)
  double max_exposure_us = 1e6;  // ... and its longest
  double gain = 1.0;
  // The camera's highest analogue gain (a machine-vision sensor's 24 dB), which a planned
  // bracket may raise the gain to when its longest exposure is not enough.
  double max_gain = 16.0;
  int supersampling = 2;       // n × n stratified samples per pixel (box filter)
  int edge_supersampling = 8;  // m × m for a pixel on a light's edge (0: none)
  SensorOptions sensor = {.response = {.curve = SensorCurve::kSCurve, .gamma = 2.2, .s_strength = 0.35},
                          .sensitivity = 2.8};
  bool operator==(const FisheyeSimOptions&) const = default;
  Problems validate() const;
};

// Quality of the light bake: stratified samples per lightmap cell.
struct LightingOptions {
  int bounces = 2;              // 1: direct light only; n: n - 1 indirect bounces
  int emitter_samples = 4;      // n × n per emitter for direct light
  int hemisphere_samples = 12;  // n × n cosine-weighted directions for indirect light
  // n × n directions for the table top and the objects on it, whose radiance must agree
  // with the irradiance the rest of the scene gives them (the photometric link).
  int table_hemisphere_samples = 16;
  double cell_m = 0.1;          // lightmap cell of walls, floor and ceiling
  double table_cell_m = 0.02;   // lightmap cell of the table top and the objects on it
  double texel_m = 0.005;       // texture resolution of the painted surfaces
  bool operator==(const LightingOptions&) const = default;
  Problems validate() const;
};

// A change of the light while the rig runs: at one moment, one lamp's or window's
// radiance changes. The moment is on the replay's clock: exactly one of `at_s` (seconds
// from its start) and `at_frame` (viewport frames streamed before it); all the events
// of a scene use the same one. The change is exactly one of `radiance` (the new
// radiance), `scale` (the current radiance times it) and `on` (false: radiance 0; true:
// back to the radiance of the scene as written).
struct SceneEvent {
  std::optional<double> at_s = std::nullopt;
  std::optional<int> at_frame = std::nullopt;
  std::string target;  // the name of a lamp or a window of the scene
  std::optional<Rgb> radiance = std::nullopt;
  std::optional<double> scale = std::nullopt;
  std::optional<bool> on = std::nullopt;
  bool operator==(const SceneEvent&) const = default;
  // The event alone; its target is checked by SceneOptions::validate().
  Problems validate() const;
  // at_s or at_frame, whichever it has.
  double time() const;
};

// Background viewport frames a recording may hold: each is a full render.
inline constexpr int kMaxSceneFrames = 10000;

// The table's wood is painted at this texel (or the walls' texel_m, if finer): the
// viewport sees its grain.
inline constexpr double kTableTexelM = 0.0015;

struct SceneOptions {
  std::string name = "lab";
  std::string description =
      "A 6 x 5 x 3 m lab: six ceiling strip lamps, a window, posters, a whiteboard and a door, a table with a book "
      "and a box, the 9 x 9 dot board.";
  int seed = 1;  // textures, bake and noise; the CLI can override it
  int frames = 8;  // background viewport frames of a recording
  RoomOptions room;
  SkyOptions sky;
  std::vector<LampOptions> lamps = default_lamps();
  std::vector<WindowOptions> windows = default_windows();
  TableOptions table;
  SimBoardOptions board;
  std::vector<BoxOptions> objects = default_objects();
  ViewportSimOptions viewport;
  FisheyeSimOptions fisheye;
  LightingOptions lighting;
  // The light's timeline, in any order; none: the light never changes.
  std::vector<SceneEvent> events;

  bool operator==(const SceneOptions&) const = default;
  // Every problem, including the ones that span sections (the table inside the room,
  // the capture positions above the table top, the board on the table).
  Problems validate() const;

  // The default lab's lamps, window and objects.
  static std::vector<LampOptions> default_lamps();
  static std::vector<WindowOptions> default_windows();
  static std::vector<BoxOptions> default_objects();
};

// One state of the light: state 0 is the scene as written, state i the light after the
// i-th distinct time of its events (events at the same time are one change, applied in
// the order the scene lists them).
struct SceneState {
  int index = 0;
  std::optional<double> at_s;   // states >= 1: when the state begins, on the clock its
  std::optional<int> at_frame;  // events use (the other one is unset)
  // The scene with this state's radiances and no events: a static scene, the state's truth.
  SceneOptions scene;
};

// Every state of the scene's light, in time order; a scene without events has one.
// Expects a scene that validates.
std::vector<SceneState> scene_states(const SceneOptions& scene);

// Scales the image sizes (and the pixel pitch, so the field of view stays) of both
// cameras by `factor`; for quick renders. Throws omnilux::Error for factor <= 0.
SceneOptions scaled_scene(SceneOptions scene, double factor);

}  // namespace omnilux
