#include "sim/scene_loader.h"

#include "config/loader.h"
#include "core/error.h"
#include "omnilux/default_scene.h"

namespace omnilux {
namespace {

using config::Schema;

// The sensor's keys sit flat in [viewport] and [fisheye] (their validate() reports them
// under the same names), so that each camera documents its own defaults.
template <class T, class Get>
void sensor_keys(Schema<T>& s, Get sensor) {
  s.template choice_at<SensorCurve>(
      "response", [sensor](auto& o) -> auto& { return sensor(o).response.curve; }, sensor_curve_names(),
      "Response curve from the normalised signal to the pixel value.");
  s.template value_at<double>("gamma", [sensor](auto& o) -> auto& { return sensor(o).response.gamma; },
                              "Gamma of the \"gamma\" and \"s_curve\" responses.");
  s.template value_at<double>("s_strength", [sensor](auto& o) -> auto& { return sensor(o).response.s_strength; },
                              "Blend of the smoothstep into the \"s_curve\" response, in [0, 1).");
  s.template value_at<double>("black_level", [sensor](auto& o) -> auto& { return sensor(o).response.black_level; },
                              "Pixel value of no light, as a fraction of full scale.");
  s.template value_at<int>("bit_depth", [sensor](auto& o) -> auto& { return sensor(o).bit_depth; },
                           "Sensor bits per sample: 8, 12 or 16.");
  s.template value_at<double>("sensitivity", [sensor](auto& o) -> auto& { return sensor(o).sensitivity; },
                              "Full-scale fraction per radiance unit per second at gain 1.");
  s.template value_at<double>("full_well_e", [sensor](auto& o) -> auto& { return sensor(o).full_well_e; },
                              "Electrons at full scale (sets the shot noise).");
  s.template value_at<double>("read_noise_e", [sensor](auto& o) -> auto& { return sensor(o).read_noise_e; },
                              "Read noise, electrons rms.");
  s.template value_at<bool>("noise", [sensor](auto& o) -> auto& { return sensor(o).noise; },
                            "Shot and read noise on; off leaves only the quantisation.");
}

const Schema<RoomOptions>& room_schema() {
  static const Schema<RoomOptions> s = [] {
    Schema<RoomOptions> s;
    s.value(&RoomOptions::min_m, "min_m", "Corner of the room's floor (x, y) and the floor height (z), metres.");
    s.value(&RoomOptions::size_m, "size_m", "Room size along x, y and z, metres.");
    s.choice(&RoomOptions::walls, "walls",
             {{"lab", WallStyle::kLab}, {"plain", WallStyle::kPlain}, {"courtyard", WallStyle::kCourtyard}},
             "Wall paint: posters, whiteboard and door; plain paint; or building facades.");
    s.choice(&RoomOptions::ceiling, "ceiling",
             {{"tiles", CeilingStyle::kTiles}, {"plain", CeilingStyle::kPlain}, {"open", CeilingStyle::kOpen}},
             "Ceiling: tiles in a T-bar grid, plain plaster, or open to the sky ([sky]).");
    s.choice(&RoomOptions::floor, "floor",
             {{"tiles", FloorStyle::kTiles}, {"plain", FloorStyle::kPlain}, {"paving", FloorStyle::kPaving}},
             "Floor: tiles, plain, or paving stones.");
    s.value(&RoomOptions::wall_albedo, "wall_albedo", "Reflectance of the wall paint, linear RGB.");
    s.value(&RoomOptions::ceiling_albedo, "ceiling_albedo", "Reflectance of the ceiling, linear RGB.");
    s.value(&RoomOptions::floor_albedo, "floor_albedo", "Reflectance of the floor, linear RGB.");
    s.value(&RoomOptions::posters, "posters", "Posters spread over the walls (walls = \"lab\").");
    s.value(&RoomOptions::door, "door", "A door in its frame on the wall at y = min (walls = \"lab\").");
    return s;
  }();
  return s;
}

const Schema<SkyOptions>& sky_schema() {
  static const Schema<SkyOptions> s = [] {
    Schema<SkyOptions> s;
    s.value(&SkyOptions::radiance, "radiance", "Radiance of the featureless sky (ceiling = \"open\"), linear RGB.");
    return s;
  }();
  return s;
}

const Schema<LampOptions>& lamp_schema() {
  static const Schema<LampOptions> s = [] {
    Schema<LampOptions> s;
    s.value(&LampOptions::name, "name", "Unique name of the lamp.");
    s.required();
    s.value(&LampOptions::center_m, "center_m", "Centre of the emitting rectangle, metres.");
    s.value(&LampOptions::size_m, "size_m", "Length and width of the emitting rectangle, metres.");
    s.value(&LampOptions::rotation_deg, "rotation_deg",
            "Orientation R = Rz(z)·Ry(y)·Rx(x) in degrees; zero hangs it from the ceiling, shining down.");
    s.value(&LampOptions::radiance, "radiance", "Emitted radiance, linear RGB (the walls reflect about 1).");
    s.value(&LampOptions::housing_margin_m, "housing_margin_m", "Dark fixture around the emitter; 0: none.");
    return s;
  }();
  return s;
}

const Schema<WindowOptions>& window_schema() {
  static const Schema<WindowOptions> s = [] {
    Schema<WindowOptions> s;
    s.value(&WindowOptions::name, "name", "Unique name of the window.");
    s.required();
    s.value(&WindowOptions::center_m, "center_m", "Centre of the window, metres (just in front of its wall).");
    s.value(&WindowOptions::size_m, "size_m", "Width and height, metres.");
    s.value(&WindowOptions::rotation_deg, "rotation_deg",
            "Orientation R = Rz(z)·Ry(y)·Rx(x) in degrees; it shines along its -z, [90, 0, 0] faces +y.");
    s.value(&WindowOptions::radiance, "radiance", "Radiance of the daylight through the panes, linear RGB.");
    s.value(&WindowOptions::pane_columns, "pane_columns", "Panes across.");
    s.value(&WindowOptions::pane_rows, "pane_rows", "Panes down.");
    s.value(&WindowOptions::mullion_m, "mullion_m", "Width of the frame between panes, metres.");
    return s;
  }();
  return s;
}

const Schema<TableOptions>& table_schema() {
  static const Schema<TableOptions> s = [] {
    Schema<TableOptions> s;
    s.value(&TableOptions::center_m, "center_m", "Centre of the top in world x, y; the top is the plane z = 0.");
    s.value(&TableOptions::size_m, "size_m", "Size of the top along x and y, metres.");
    s.value(&TableOptions::thickness_m, "thickness_m", "Thickness of the top, metres.");
    s.value(&TableOptions::albedo, "albedo", "Reflectance of the wood, linear RGB.");
    s.value(&TableOptions::legs, "legs", "Four legs down to the floor.");
    return s;
  }();
  return s;
}

const Schema<SimBoardOptions>& board_schema() {
  static const Schema<SimBoardOptions> s = [] {
    Schema<SimBoardOptions> s;
    s.choice_at<BoardPattern>("pattern", [](auto& o) -> auto& { return o.board.pattern; }, name_choices(kBoardPatternNames),
                              "Printed target.");
    s.value_at<int>("rows", [](auto& o) -> auto& { return o.board.rows; }, "Dots (or inner corners) per column.");
    s.value_at<int>("cols", [](auto& o) -> auto& { return o.board.cols; }, "Dots (or inner corners) per row.");
    s.value_at<double>("pitch_m", [](auto& o) -> auto& { return o.board.pitch_m; },
                       "Centre-to-centre spacing, metres.");
    s.value_at<double>("dot_diameter_m", [](auto& o) -> auto& { return o.board.dot_diameter_m; },
                       "Dot diameter, metres.");
    s.choice_at<BoardMarker>("marker", [](auto& o) -> auto& { return o.board.marker; }, name_choices(kBoardMarkerNames),
                             "A larger dot at row 0, column 0, or none.");
    s.value_at<double>("albedo", [](auto& o) -> auto& { return o.board.albedo; }, "Reflectance of the white card.");
    s.value(&SimBoardOptions::margin_m, "margin_m", "White card beyond the outermost dots, metres.");
    s.value(&SimBoardOptions::dot_albedo, "dot_albedo", "Reflectance of the printed black.");
    s.value(&SimBoardOptions::marker_scale, "marker_scale", "Diameter of the marker dot relative to the others.");
    return s;
  }();
  return s;
}

const Schema<BoxOptions>& object_schema() {
  static const Schema<BoxOptions> s = [] {
    Schema<BoxOptions> s;
    s.value(&BoxOptions::name, "name", "Unique name of the object.");
    s.required();
    s.value(&BoxOptions::center_m, "center_m", "World x, y of the centre of its base (it stands on z = 0).");
    s.value(&BoxOptions::size_m, "size_m", "Size along its own x, y and z, metres.");
    s.value(&BoxOptions::yaw_deg, "yaw_deg", "Rotation about world z, degrees.");
    s.value(&BoxOptions::albedo, "albedo", "Reflectance of its cover, linear RGB.");
    return s;
  }();
  return s;
}

const Schema<SceneEvent>& event_schema() {
  static const Schema<SceneEvent> s = [] {
    Schema<SceneEvent> s;
    s.optional_value(&SceneEvent::at_s, "at_s",
                     "When the light changes: seconds from the start of the replay (> 0); or at_frame.");
    s.optional_value(&SceneEvent::at_frame, "at_frame",
                     "When the light changes: the viewport frame (counted from 0) it first shows in; or at_s.");
    s.value(&SceneEvent::target, "target", "The name of the lamp or window whose light changes.");
    s.required();
    s.optional_value(&SceneEvent::radiance, "radiance", "Its new radiance, linear RGB; or scale, or on.");
    s.optional_value(&SceneEvent::scale, "scale", "Its current radiance times this factor; or radiance, or on.");
    s.optional_value(&SceneEvent::on, "on",
                     "false: switched off (radiance 0); true: back to its radiance in the scene as written.");
    return s;
  }();
  return s;
}

constexpr const char* kEdgeSupersamplingDoc =
    "m × m rays for a pixel whose first rays differ 16-fold (a light's edge); 0: none.";

const Schema<ViewportSimOptions>& viewport_schema() {
  static const Schema<ViewportSimOptions> s = [] {
    Schema<ViewportSimOptions> s;
    s.value(&ViewportSimOptions::name, "name", "The camera's name in recordings.");
    s.choice(&ViewportSimOptions::pixel_format, "pixel_format", config::pixel_format_choices(), "Pixel format of its frames.");
    s.value(&ViewportSimOptions::frame_rate_hz, "frame_rate_hz", "Frame rate, Hz.");
    s.value(&ViewportSimOptions::width, "width", "Image width, pixels.");
    s.value(&ViewportSimOptions::height, "height", "Image height, pixels.");
    s.value(&ViewportSimOptions::focal_mm, "focal_mm", "Tsai's f, millimetres.");
    s.value(&ViewportSimOptions::kappa1_per_mm2, "kappa1_per_mm2", "Tsai's radial distortion κ1, mm⁻².");
    s.value(&ViewportSimOptions::sx, "sx", "Tsai's horizontal scale factor.");
    s.value(&ViewportSimOptions::pixel_size_mm, "pixel_size_mm", "Sensor element size (dx, dy), millimetres.");
    s.value(&ViewportSimOptions::center_offset_px, "center_offset_px", "Image centre minus the image middle, pixels.");
    s.value(&ViewportSimOptions::position_m, "position_m", "Projection centre in the world, metres.");
    s.value(&ViewportSimOptions::look_at_m, "look_at_m", "Point the optical axis goes through; world +z is up.");
    s.value(&ViewportSimOptions::exposure_us, "exposure_us",
            "Exposure of its live (background) frames, µs; 0: auto-exposed once on the board, then locked.");
    s.value(&ViewportSimOptions::calibration_exposure_us, "calibration_exposure_us",
            "Exposure of the calibration frame, µs; 0: auto-exposed on the board, as the rig meters it.");
    s.value(&ViewportSimOptions::min_exposure_us, "min_exposure_us", "The camera's shortest exposure, µs.");
    s.value(&ViewportSimOptions::max_exposure_us, "max_exposure_us", "The camera's longest exposure, µs.");
    s.value(&ViewportSimOptions::gain, "gain", "Linear analogue gain.");
    s.value(&ViewportSimOptions::supersampling, "supersampling", "n × n rays per pixel of the background frames.");
    s.value(&ViewportSimOptions::calibration_supersampling, "calibration_supersampling",
            "n × n rays per pixel of the calibration frame.");
    s.value(&ViewportSimOptions::edge_supersampling, "edge_supersampling", kEdgeSupersamplingDoc);
    sensor_keys(s, [](auto& o) -> auto& { return o.sensor; });
    return s;
  }();
  return s;
}

const Schema<FisheyeSimOptions>& fisheye_schema() {
  static const Schema<FisheyeSimOptions> s = [] {
    Schema<FisheyeSimOptions> s;
    s.value(&FisheyeSimOptions::name, "name", "The camera's name in recordings.");
    s.choice(&FisheyeSimOptions::pixel_format, "pixel_format", config::pixel_format_choices(), "Pixel format of its frames.");
    s.value(&FisheyeSimOptions::frame_rate_hz, "frame_rate_hz", "Frame rate, Hz.");
    s.value(&FisheyeSimOptions::width, "width", "Image width, pixels.");
    s.value(&FisheyeSimOptions::height, "height", "Image height, pixels.");
    s.value(&FisheyeSimOptions::fov_deg, "fov_deg", "Full angle of the image circle, inscribed in the image.");
    s.value(&FisheyeSimOptions::center_offset_px, "center_offset_px", "Image centre minus the image middle, pixels.");
    s.value(&FisheyeSimOptions::distortion, "distortion", "θd = θ(1 + k1θ² + k2θ⁴ + …): [k1, k2, …]; empty: none.");
    s.value(&FisheyeSimOptions::vignetting, "vignetting",
            "Vignetting beyond Eq. 12: 1 + a1ρ² + a2ρ⁴ + …, ρ = θ / (fov/2): [a1, a2, …]; empty: none.");
    s.value(&FisheyeSimOptions::exposures_us, "exposures_us",
            "Shutter bracket of each capture, µs, increasing; empty: the bracket the daemon plans from metering "
            "frames.");
    s.value(&FisheyeSimOptions::min_exposure_us, "min_exposure_us", "The camera's shortest exposure, µs.");
    s.value(&FisheyeSimOptions::max_exposure_us, "max_exposure_us", "The camera's longest exposure, µs.");
    s.value(&FisheyeSimOptions::gain, "gain", "Linear analogue gain.");
    s.value(&FisheyeSimOptions::max_gain, "max_gain",
            "The camera's highest analogue gain, which a planned bracket raises the gain to as far as its longest "
            "exposure needs.");
    s.value(&FisheyeSimOptions::supersampling, "supersampling", "n × n rays per pixel.");
    s.value(&FisheyeSimOptions::edge_supersampling, "edge_supersampling", kEdgeSupersamplingDoc);
    sensor_keys(s, [](auto& o) -> auto& { return o.sensor; });
    s.table_array(&FisheyeSimOptions::positions, "positions", config::capture_position_schema(),
                  "Capture positions C1, C2 ([[fisheye.positions]]).");
    return s;
  }();
  return s;
}

const Schema<LightingOptions>& lighting_schema() {
  static const Schema<LightingOptions> s = [] {
    Schema<LightingOptions> s;
    s.value(&LightingOptions::bounces, "bounces", "Light passes: 1 direct light only, n: n - 1 bounces.");
    s.value(&LightingOptions::emitter_samples, "emitter_samples", "n × n samples per emitter for direct light.");
    s.value(&LightingOptions::hemisphere_samples, "hemisphere_samples", "n × n directions for indirect light.");
    s.value(&LightingOptions::table_hemisphere_samples, "table_hemisphere_samples",
            "n × n directions for the table top and the objects on it.");
    s.value(&LightingOptions::cell_m, "cell_m", "Lightmap cell of walls, floor and ceiling, metres.");
    s.value(&LightingOptions::table_cell_m, "table_cell_m", "Lightmap cell of the table top and its objects, metres.");
    s.value(&LightingOptions::texel_m, "texel_m", "Texture resolution of the painted surfaces, metres.");
    return s;
  }();
  return s;
}

const Schema<SceneOptions>& scene_schema() {
  static const Schema<SceneOptions> s = [] {
    Schema<SceneOptions> s;
    s.value(&SceneOptions::name, "name", "Name of the scene (a word).");
    s.value(&SceneOptions::description, "description", "What the scene is for.");
    s.value(&SceneOptions::seed, "seed", "Seed of the textures, the light bake and the noise; --seed overrides it.");
    s.value(&SceneOptions::frames, "frames", "Background viewport frames of a recording.");
    s.table(&SceneOptions::room, "room", room_schema(), "The room.");
    s.table(&SceneOptions::sky, "sky", sky_schema(), "The sky over an open room.");
    s.table_array(&SceneOptions::lamps, "lamps", lamp_schema(),
                  "Rectangular lamps ([[lamps]]); given, they replace the lab's; lamps = [] for none.");
    s.table_array(&SceneOptions::windows, "windows", window_schema(),
                  "Windows ([[windows]]); given, they replace the lab's.");
    s.table(&SceneOptions::table, "table", table_schema(), "The table whose top is the world plane z = 0.");
    s.table(&SceneOptions::board, "board", board_schema(), "The dot board, on the table in the calibration frame.");
    s.table_array(&SceneOptions::objects, "objects", object_schema(),
                  "Real boxes on the table ([[objects]]); given, they replace the lab's.");
    s.table(&SceneOptions::viewport, "viewport", viewport_schema(), "The viewport camera (Tsai).");
    s.table(&SceneOptions::fisheye, "fisheye", fisheye_schema(), "The fisheye camera (equidistant).");
    s.table(&SceneOptions::lighting, "lighting", lighting_schema(), "Quality of the light bake.");
    s.table_array(&SceneOptions::events, "events", event_schema(),
                  "Changes of the light while the rig runs ([[events]]); events at the same time are one change. "
                  "A recording holds every state of the light; the replay plays them in time.");
    return s;
  }();
  return s;
}

}  // namespace

std::string SceneLoad::report() const { return config::format_diagnostics(diagnostics); }

SceneLoad parse_scene(std::string_view text, const std::string& file_name) {
  SceneLoad load;
  load.scene = config::read_document(scene_schema(), text, file_name, load.diagnostics);
  return load;
}

SceneLoad load_scene_file(const std::filesystem::path& file) {
  SceneLoad load;
  std::optional<std::string> text = config::read_text_file(file, "scene file", load.diagnostics);
  return text ? parse_scene(*text, file.string()) : load;
}

Result<SceneOptions> load_scene(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) {
    return fail(ErrorCode::kNotFound, file.string() + ": no such scene file");
  }
  SceneLoad load = load_scene_file(file);
  if (!load.ok()) return config::diagnostics_failure(load.diagnostics);
  return std::move(*load.scene);
}

std::string_view builtin_lab_scene_text() { return kDefaultSceneToml; }

SceneOptions builtin_lab_scene() {
  SceneLoad load = parse_scene(builtin_lab_scene_text(), kBuiltinLabSceneName);
  if (!load.ok()) throw Error(ErrorCode::kInternal, "the built-in lab scene does not parse: " + load.report());
  return std::move(*load.scene);
}

std::string scene_to_toml(const SceneOptions& scene) {
  config::Emitter e;
  scene_schema().write_table(scene, "", e);
  // An empty array of tables writes no header; say so, or it would read back as the lab's.
  std::string empty;
  if (scene.lamps.empty()) empty += "lamps = []\n";
  if (scene.windows.empty()) empty += "windows = []\n";
  if (scene.objects.empty()) empty += "objects = []\n";
  return empty + e.text();
}

std::vector<config::DocRow> scene_reference() {
  std::vector<config::DocRow> rows;
  scene_schema().document("", rows);
  return rows;
}

std::string scene_reference_markdown() { return config::reference_markdown(scene_reference()); }

}  // namespace omnilux
