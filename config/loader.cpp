#include "config/loader.h"

#include "core/log.h"
#include "pipeline/hdr/hdr_cfa.h"

namespace omnilux {

namespace config {

const Schema<CapturePosition>& capture_position_schema() {
  static const Schema<CapturePosition> s = [] {
    Schema<CapturePosition> s;
    s.word(&CapturePosition::tag, "tag", capture_tags(),
           "Which capture position this is: the paper's C1 and C2, or a further one (C3 ...) the map asks for "
           "when a lamp lies along the C1–C2 baseline.");
    s.required();
    s.value(&CapturePosition::position_m, "position_m", "Projection centre in the world (board) frame, metres.");
    s.required();
    s.value(&CapturePosition::rotation_deg, "rotation_deg",
            "Orientation R = Rz(z)·Ry(y)·Rx(x) in degrees; zero looks straight up (+z).");
    return s;
  }();
  return s;
}

std::vector<std::pair<std::string, PixelFormat>> pixel_format_choices() {
  std::vector<std::pair<std::string, PixelFormat>> formats;
  for (const std::string& name : pixel_format_names()) formats.emplace_back(name, *parse_pixel_format(name));
  return formats;
}

}  // namespace config

namespace {

using config::Schema;

const Schema<DaemonOptions>& daemon_schema() {
  static const Schema<DaemonOptions> s = [] {
    Schema<DaemonOptions> s;
    s.value(&DaemonOptions::state_dir, "state_dir",
            "Folder of the last good calibration, radiance map and layers; $STATE_DIRECTORY wins under systemd.");
    s.word(&DaemonOptions::log_level, "log_level", log_level_names(), "Least severe log message written.");
    s.value(&DaemonOptions::http_listen, "http_listen",
            "Control API address HOST:PORT (status, metrics, rebuild); empty disables it.");
    s.value(&DaemonOptions::http_token, "http_token",
            "Bearer token the control API requires; mandatory on a non-loopback address.");
    s.value(&DaemonOptions::web_dir, "web_dir",
            "Folder of the web console's files served at / (index.html, console.js, console.css); empty: "
            "share/omnilux/web beside the binary's folder.");
    return s;
  }();
  return s;
}

bool is_fisheye(const CameraOptions& c) { return c.role == CameraRole::kFisheye; }
bool is_viewport(const CameraOptions& c) { return c.role == CameraRole::kViewport; }
bool is_replay(const CameraOptions& c) { return c.driver == DriverKind::kReplay; }

const Schema<ReplayOptions>& replay_schema() {
  static const Schema<ReplayOptions> s = [] {
    Schema<ReplayOptions> s;
    s.value(&ReplayOptions::loop, "loop", "Start the viewport frames over at the end of the recording.");
    s.value(&ReplayOptions::paced, "paced", "Serve frames at the recorded rate; false: as fast as they are asked for.");
    s.value(&ReplayOptions::start_s, "start_s",
            "Where the replay starts on the light timeline of a recording whose light changes, seconds (the states "
            "timed before it are in force at once); the first replay camera of the recording to open sets it.");
    return s;
  }();
  return s;
}

const Schema<FaultOptions>& fault_schema() {
  static const Schema<FaultOptions> s = [] {
    Schema<FaultOptions> s;
    s.value(&FaultOptions::drop_frame, "drop_frame", "Frame (sequence number from 0) never delivered; -1: none.");
    s.value(&FaultOptions::corrupt_frame, "corrupt_frame", "Frame delivered one row short (a truncated transfer); -1: none.");
    s.value(&FaultOptions::disconnect_frame, "disconnect_frame", "Frame at which the device vanishes; -1: none.");
    s.value(&FaultOptions::delay_frame, "delay_frame", "Frame delivered delay_ms late; -1: none.");
    s.value(&FaultOptions::delay_ms, "delay_ms", "Delay of delay_frame in milliseconds.");
    s.value(&FaultOptions::exposure_lag_frames, "exposure_lag_frames",
            "Frames after an exposure change still taken with the old exposure.");
    return s;
  }();
  return s;
}

const Schema<CameraOptions>& camera_schema() {
  static const Schema<CameraOptions> s = [] {
    Schema<CameraOptions> s;
    s.value(&CameraOptions::name, "name", "Unique name of the camera.");
    s.required();
    s.choice(&CameraOptions::role, "role", kCameraRoleNames,
             "What the camera does: the live viewport, or the fisheye that measures the light.");
    s.required();
    s.choice(&CameraOptions::driver, "driver", kDriverKindNames, "Camera backend.");
    s.required();
    s.value(&CameraOptions::device, "device",
            "Recording folder (replay), scene file (sim), device node (v4l2), device id (aravis, libcamera); "
            "empty: the first found.");
    s.choice(&CameraOptions::pixel_format, "pixel_format", config::pixel_format_choices(),
             "Pixel format to negotiate.");
    s.value(&CameraOptions::width, "width", "Image width in pixels; 0: the driver's default.");
    s.value(&CameraOptions::height, "height", "Image height in pixels; 0: the driver's default.");
    s.value(&CameraOptions::exposure_us, "exposure_us", "Streaming exposure in µs; 0: leave the camera's setting.");
    s.value(&CameraOptions::exposures_us, "exposures_us",
            "Fisheye shutter bracket in µs, strictly increasing; empty: planned from metering frames before each "
            "bracket (a replay takes the recorded one).");
    s.only_if(is_fisheye, "role = \"fisheye\"");
    s.value(&CameraOptions::min_exposure_us, "min_exposure_us",
            "Shortest exposure a bracket is planned with, µs; 0: the camera's.");
    s.only_if(is_fisheye, "role = \"fisheye\"");
    s.value(&CameraOptions::max_exposure_us, "max_exposure_us",
            "Longest exposure a bracket is planned with, µs; 0: the camera's.");
    s.only_if(is_fisheye, "role = \"fisheye\"");
    s.value(&CameraOptions::gain, "gain", "Linear analogue gain.");
    s.value(&CameraOptions::max_gain, "max_gain",
            "Highest gain a planned bracket raises the gain to when its longest exposure leaves the room dark; 0: "
            "the camera's (1 when it does not say).");
    s.only_if(is_fisheye, "role = \"fisheye\"");
    s.value(&CameraOptions::frame_rate_hz, "frame_rate_hz", "Frame rate to request.");
    s.table_array(&CameraOptions::positions, "positions", config::capture_position_schema(),
                  "Capture positions of a fisheye camera ([[cameras.positions]]).");
    s.only_if(is_fisheye, "role = \"fisheye\"");
    s.value(&CameraOptions::intrinsics_file, "intrinsics_file",
            "Calibration JSON of this camera; empty: calibrate from the board at start.");
    s.word(&CameraOptions::centre_prior, "centre_prior", {"estimated", "none", "sigma"},
           "Board calibration: how the image centre is held near the image's middle: a Gaussian prior whose sigma "
           "the board's dots estimate, none (a free centre), or a prior of sigma centre_prior_px.");
    s.only_if(is_viewport, "role = \"viewport\"");
    s.value(&CameraOptions::centre_prior_px, "centre_prior_px",
            "The sigma (px) of centre_prior = \"sigma\", for a lens whose centre is known that well.");
    s.only_if(is_viewport, "role = \"viewport\"");
    s.table(&CameraOptions::replay, "replay", replay_schema(), "How the replay driver serves its recording.");
    s.only_if(is_replay, "driver = \"replay\"");
    s.table(&CameraOptions::faults, "faults", fault_schema(), "Faults the replay driver injects (tests, drills).");
    s.only_if(is_replay, "driver = \"replay\"");
    return s;
  }();
  return s;
}

const Schema<BoardOptions>& board_schema() {
  static const Schema<BoardOptions> s = [] {
    Schema<BoardOptions> s;
    s.choice(&BoardOptions::pattern, "pattern", kBoardPatternNames, "Calibration target on the table.");
    s.value(&BoardOptions::rows, "rows", "Dots (or inner corners) per column.");
    s.value(&BoardOptions::cols, "cols", "Dots (or inner corners) per row.");
    s.value(&BoardOptions::pitch_m, "pitch_m", "Centre-to-centre spacing in metres.");
    s.value(&BoardOptions::dot_diameter_m, "dot_diameter_m", "Dot diameter in metres (circle grids).");
    s.choice(&BoardOptions::marker, "marker", kBoardMarkerNames,
             "How the board's orientation is fixed: by convention (+x the grid direction nearest the image's "
             "right), or by a larger dot at row 0, column 0.");
    s.value(&BoardOptions::marker_diameter_m, "marker_diameter_m",
            "Diameter of the corner marker dot in metres (marker = \"corner\").");
    s.value(&BoardOptions::albedo, "albedo", "Diffuse reflectance of the board's white, for the photometric link.");
    return s;
  }();
  return s;
}

const Schema<HdrOptions>& hdr_schema() {
  static const Schema<HdrOptions> s = [] {
    Schema<HdrOptions> s;
    s.choice(&HdrOptions::response, "response",
             {{"recover", ResponseMode::kRecover}, {"linear", ResponseMode::kLinear}, {"file", ResponseMode::kFile}},
             "Camera response: recovered from each bracket (Debevec & Malik), linear (black and saturation levels "
             "only), or a saved curve.");
    s.value(&HdrOptions::response_file, "response_file", "Response curve JSON (omnilux hdr --save-response).");
    s.only_if([](const HdrOptions& o) { return o.response == ResponseMode::kFile; }, "response = \"file\"");
    s.value(&HdrOptions::lambda, "lambda", "Smoothness weight λ of the response recovery.");
    s.value(&HdrOptions::samples, "samples",
            "Pixel locations sampled for recovery (at least; raised to determine every level).");
    s.value(&HdrOptions::bit_depth, "bit_depth",
            "Significant bits of the samples, LSB-aligned (12 for 12-bit data in 16-bit images); 0: the image's.");
    s.value(&HdrOptions::black_level, "black_level", "Digital number at and below which a sample is black.");
    s.value(&HdrOptions::saturation_level, "saturation_level",
            "Digital number at and above which a sample is saturated; 0: the largest value of bit_depth.");
    s.choice(&HdrOptions::cfa, "cfa", cfa_pattern_names(),
             "Bayer pattern of raw frames (first two pixels of the first row): merged per site, then demosaiced.");
    s.choice(&HdrOptions::merge_weight, "merge_weight", kMergeWeightNames,
             "Merge weight: hat × exposure (shot-noise optimal) or Debevec & Malik's hat.");
    s.value(&HdrOptions::threads, "threads", "Merge threads; 0: all cores.");
    s.value(&HdrOptions::max_step_stops, "max_step_stops", "Bracket planning: largest step between exposures, stops.");
    s.value(&HdrOptions::plan_dark_fraction, "plan_dark_fraction",
            "Bracket planning: the darkest pixel of the longest exposure reaches this fraction of the range.");
    s.value(&HdrOptions::plan_bright_fraction, "plan_bright_fraction",
            "Bracket planning: the brightest pixel of the shortest exposure stays below this fraction of the range.");
    s.value(&HdrOptions::plan_dark_outliers, "plan_dark_outliers",
            "Bracket planning: the share of the region's samples that may stay below the dark level in the "
            "longest exposure (dark holes; 0: none).");
    s.value(&HdrOptions::plan_bright_outliers, "plan_bright_outliers",
            "Bracket planning: the share of the region's samples that may saturate the shortest exposure (glints; "
            "0: none).");
    return s;
  }();
  return s;
}

const Schema<MapOptions>& map_schema() {
  static const Schema<MapOptions> s = [] {
    Schema<MapOptions> s;
    s.value(&MapOptions::feature_count, "feature_count", "Tomasi–Kanade corners per fisheye image.");
    s.value(&MapOptions::feature_quality, "feature_quality", "Corner quality level relative to the best.");
    s.value(&MapOptions::feature_min_distance_px, "feature_min_distance_px", "Minimum spacing of corners in pixels.");
    s.value(&MapOptions::stereo_angle_tol_deg, "stereo_angle_tol_deg",
            "Largest closest-approach distance of two rays, over their range, as an angle.");
    s.value(&MapOptions::min_parallax_deg, "min_parallax_deg", "Matches with less parallax are not triangulated.");
    s.choice(&MapOptions::falloff, "falloff",
             {{"sato1999", FalloffModel::kSato1999}, {"none", FalloffModel::kNone},
              {"flat_field", FalloffModel::kFlatField}},
             "Fisheye lens falloff compensation.");
    s.value(&MapOptions::flat_field_file, "flat_field_file", "Measured flat-field image (falloff = \"flat_field\").");
    s.choice(&MapOptions::falloff_fit, "falloff_fit",
             {{"auto", FalloffFit::kAuto}, {"off", FalloffFit::kOff}, {"always", FalloffFit::kAlways}},
             "A correction of the falloff model fitted from FEV1 against FEV2 over the mesh (exp of a polynomial "
             "in θ²): applied when the falloff check fails (auto), never (off) or always.");
    s.value(&MapOptions::theta_max_deg, "theta_max_deg", "Fisheye pixels beyond this angle off the axis are masked.");
    s.value(&MapOptions::ground_height_m, "ground_height_m", "Height of the floor below the table top (z = 0), metres.");
    s.value(&MapOptions::rebuild_interval_s, "rebuild_interval_s", "Periodic rebuild interval; 0: no periodic rebuild.");
    s.value(&MapOptions::light_change_threshold, "light_change_threshold",
            "Change of the mean log-radiance of a metering frame that triggers a rebuild (0: no metering).");
    return s;
  }();
  return s;
}

bool is_mesh(const ObjectOptions& o) { return o.primitive == Primitive::kMesh; }

const Schema<ObjectOptions>& object_schema() {
  static const Schema<ObjectOptions> s = [] {
    Schema<ObjectOptions> s;
    s.value(&ObjectOptions::name, "name", "Unique name of the object.");
    s.required();
    s.choice(&ObjectOptions::primitive, "primitive",
             {{"sphere", Primitive::kSphere},
              {"cube", Primitive::kCube},
              {"dodecahedron", Primitive::kDodecahedron},
              {"hemisphere", Primitive::kHemisphere},
              {"mesh", Primitive::kMesh}},
             "Built-in shape, or a mesh file.");
    s.value(&ObjectOptions::mesh_file, "mesh_file", "OBJ or PLY file.");
    s.only_if(is_mesh, "primitive = \"mesh\"");
    s.value(&ObjectOptions::position_m, "position_m", "Position in the world (board) frame, metres.");
    s.value(&ObjectOptions::rotation_deg, "rotation_deg", "Orientation R = Rz(z)·Ry(y)·Rx(x) in degrees.");
    s.value(&ObjectOptions::scale_m, "scale_m", "Radius, half edge, or scale of the mesh, metres.");
    s.value_at<std::array<double, 3>>("kd", [](auto& o) -> auto& { return o.material.kd; },
                                      "Diffuse reflectance, linear RGB.");
    s.value_at<std::array<double, 3>>("ks", [](auto& o) -> auto& { return o.material.ks; },
                                      "Specular reflectance, linear RGB.");
    s.value_at<double>("sigma", [](auto& o) -> auto& { return o.material.sigma; },
                       "Surface roughness of the Torrance–Sparrow lobe, radians.");
    return s;
  }();
  return s;
}

const Schema<RenderOptions>& render_schema() {
  static const Schema<RenderOptions> s = [] {
    Schema<RenderOptions> s;
    s.value(&RenderOptions::dome_frequency, "dome_frequency", "Geodesic dome frequency ν (10ν² + 2 nodes).");
    s.value(&RenderOptions::irradiance_rel_error, "irradiance_rel_error",
            "Error budget: the cheapest method meeting it is chosen; 0 uses dome_frequency as is.");
    s.choice(&RenderOptions::method, "method", kIrradianceMethodNames,
             "Irradiance method of every object without an error budget (with one, the budget chooses): "
             "importance (the map's bright parts as measured patches), the paper's uniform dome, the distant "
             "environment, or SH9 (matte objects).");
    s.value(&RenderOptions::edge_samples, "edge_samples", "Rays per viewport pixel on object edges.");
    s.value(&RenderOptions::threads, "threads", "Render threads; 0: all cores.");
    s.value(&RenderOptions::relight, "relight",
            "Keep each full render's light transfer (in memory, not saved) so that a rebuild after a change of the "
            "light's intensities alone shows the layers relit at once, then the full render.");
    s.value(&RenderOptions::table_extent_m, "table_extent_m",
            "The table top [xmin, ymin, xmax, ymax] in the board's frame, metres, as the objects' undersides see it "
            "(from the viewport's frame); all 0: unbounded.");
    return s;
  }();
  return s;
}

bool is_window(const OutputOptions& o) { return o.kind == OutputKind::kWindow; }
bool is_files(const OutputOptions& o) { return o.kind == OutputKind::kFiles; }
bool is_http(const OutputOptions& o) { return o.kind == OutputKind::kHttp; }

const Schema<OutputOptions>& output_schema() {
  static const Schema<OutputOptions> s = [] {
    Schema<OutputOptions> s;
    s.choice(&OutputOptions::kind, "kind", kOutputKindNames, "Where composites go.");
    s.required();
    s.value(&OutputOptions::monitor, "monitor", "Monitor index.");
    s.only_if(is_window, "kind = \"window\"");
    s.value(&OutputOptions::fullscreen, "fullscreen", "Full screen on that monitor.");
    s.only_if(is_window, "kind = \"window\"");
    s.value(&OutputOptions::dir, "dir", "Folder the composites are written to.");
    s.only_if(is_files, "kind = \"files\"");
    s.value(&OutputOptions::every_n, "every_n", "Write every Nth composite.");
    s.only_if(is_files, "kind = \"files\"");
    s.choice(&OutputOptions::format, "format", {{"png", ImageFileFormat::kPng}, {"exr", ImageFileFormat::kExr}},
             "PNG (8-bit) or EXR (linear).");
    s.only_if(is_files, "kind = \"files\"");
    s.value(&OutputOptions::stream_fps, "stream_fps", "Frame rate of /stream.mjpg.");
    s.only_if(is_http, "kind = \"http\"");
    s.value(&OutputOptions::jpeg_quality, "jpeg_quality", "JPEG quality of /stream.mjpg.");
    s.only_if(is_http, "kind = \"http\"");
    return s;
  }();
  return s;
}

const Schema<PhotometryOptions>& photometry_schema() {
  static const Schema<PhotometryOptions> s = [] {
    Schema<PhotometryOptions> s;
    s.value(&PhotometryOptions::sensitivity, "sensitivity",
            "R, G, B: the viewport's linear value per µs × gain of its frame per unit of the fisheye's merged "
            "radiance (itself per µs × gain), as a build with nothing clipped measures it (/status: "
            "map.summary.photometric_link.sensitivity); lets a build whose fisheye saturates at its shortest "
            "exposure estimate the clipped light. All zero: not calibrated.");
    return s;
  }();
  return s;
}

const Schema<RigConfig>& rig_schema() {
  static const Schema<RigConfig> s = [] {
    Schema<RigConfig> s;
    s.table(&RigConfig::daemon, "daemon", daemon_schema(), "The daemon.");
    s.table_array(&RigConfig::cameras, "cameras", camera_schema(), "The rig's cameras ([[cameras]]).");
    s.table(&RigConfig::board, "board", board_schema(), "The calibration board.");
    s.table(&RigConfig::hdr, "hdr", hdr_schema(), "Response recovery, HDR merge and bracket planning.");
    s.table(&RigConfig::map, "map", map_schema(), "The radiance-map build.");
    s.table_array(&RigConfig::objects, "objects", object_schema(), "Virtual objects ([[objects]]).");
    s.table(&RigConfig::render, "render", render_schema(), "The renderer.");
    s.table(&RigConfig::photometry, "photometry", photometry_schema(), "The rig's photometric calibration.");
    s.table_array(&RigConfig::outputs, "outputs", output_schema(), "Outputs ([[outputs]]).");
    return s;
  }();
  return s;
}

}  // namespace

std::string ConfigLoad::report() const { return config::format_diagnostics(diagnostics); }

ConfigLoad parse_config(std::string_view text, const std::string& file_name) {
  ConfigLoad load;
  load.config = config::read_document(rig_schema(), text, file_name, load.diagnostics);
  return load;
}

ConfigLoad load_config_file(const std::filesystem::path& file) {
  ConfigLoad load;
  std::optional<std::string> text = config::read_text_file(file, "file", load.diagnostics);
  return text ? parse_config(*text, file.string()) : load;
}

Result<RigConfig> load_config(const std::filesystem::path& file) {
  ConfigLoad load = load_config_file(file);
  if (!load.ok()) return config::diagnostics_failure(load.diagnostics);
  return std::move(*load.config);
}

std::string to_toml(const RigConfig& config) {
  config::Emitter e;
  rig_schema().write_table(config, "", e);
  return e.text();
}

std::vector<config::DocRow> config_reference() {
  std::vector<config::DocRow> rows;
  rig_schema().document("", rows);
  return rows;
}

std::string config_reference_markdown() { return config::reference_markdown(config_reference()); }

std::filesystem::path resolve_config_path(const std::filesystem::path& config_file, const std::string& value) {
  const std::filesystem::path p(value);
  if (p.empty() || p.is_absolute()) return p;
  return (config_file.parent_path() / p).lexically_normal();
}

RigConfig with_resolved_paths(const RigConfig& config, const std::filesystem::path& config_file) {
  const std::filesystem::path file = std::filesystem::absolute(config_file);
  auto resolve = [&](std::string& value) {
    if (!value.empty()) value = resolve_config_path(file, value).string();
  };
  RigConfig out = config;
  resolve(out.daemon.state_dir);
  resolve(out.daemon.web_dir);
  for (CameraOptions& c : out.cameras) {
    if (c.driver == DriverKind::kReplay || c.driver == DriverKind::kSim) resolve(c.device);
    resolve(c.intrinsics_file);
  }
  resolve(out.map.flat_field_file);
  resolve(out.hdr.response_file);
  for (ObjectOptions& o : out.objects) resolve(o.mesh_file);
  for (OutputOptions& o : out.outputs) {
    if (o.kind == OutputKind::kFiles) resolve(o.dir);
  }
  return out;
}

}  // namespace omnilux
