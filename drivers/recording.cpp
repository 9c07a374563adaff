#include "drivers/recording.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <system_error>

#include <fmt/format.h>

#include "core/checks.h"
#include "drivers/frame_png.h"

namespace omnilux {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// A structural problem while reading the manifest; caught in manifest_from_json.
struct FieldError {
  std::string field;
  std::string message;
};

std::string field_path(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}
std::string index_path(const std::string& parent, std::size_t i) { return parent + "[" + std::to_string(i) + "]"; }

// Reads one JSON object, key by key; throws FieldError naming the field.
class ObjectReader {
 public:
  ObjectReader(const json& j, std::string path) : j_(j), path_(std::move(path)) {
    if (!j_.is_object()) throw FieldError{path_.empty() ? "(top level)" : path_, "must be an object"};
  }

  // Every key must have been read: an unknown key is an error (a typo would otherwise be
  // silently ignored).
  void finish() const {
    for (const auto& [key, value] : j_.items()) {
      if (!read_.count(key)) throw FieldError{field_path(path_, key), "unknown key"};
    }
  }

  const json* optional(const std::string& key) {
    read_.insert(key);
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  const json& required(const std::string& key) {
    const json* v = optional(key);
    if (!v) throw FieldError{field_path(path_, key), "missing"};
    return *v;
  }
  std::string path(const std::string& key) const { return field_path(path_, key); }

  std::string string(const std::string& key, std::optional<std::string> fallback = std::nullopt) {
    const json* v = fallback ? optional(key) : &required(key);
    if (!v) return *fallback;
    if (!v->is_string()) throw FieldError{path(key), "must be a string"};
    return v->get<std::string>();
  }
  double number(const std::string& key, std::optional<double> fallback = std::nullopt) {
    const json* v = fallback ? optional(key) : &required(key);
    if (!v) return *fallback;
    if (!v->is_number()) throw FieldError{path(key), "must be a number"};
    const double d = v->get<double>();
    if (!std::isfinite(d)) throw FieldError{path(key), "must be finite"};
    return d;
  }
  std::int64_t integer(const std::string& key) {
    const json& v = required(key);
    if (!v.is_number_integer()) throw FieldError{path(key), "must be an integer"};
    if (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX)) {
      throw FieldError{path(key), "is too large"};
    }
    return v.get<std::int64_t>();
  }
  std::uint64_t unsigned_integer(const std::string& key) {
    const json& v = required(key);
    if (!v.is_number_integer() || (!v.is_number_unsigned() && v.get<std::int64_t>() < 0)) {
      throw FieldError{path(key), "must be a non-negative integer"};
    }
    return v.get<std::uint64_t>();
  }
  int size(const std::string& key) {
    const std::int64_t v = integer(key);
    if (v <= 0 || v > check::kMaxImageSidePx) {
      throw FieldError{path(key), fmt::format("must be between 1 and {}", check::kMaxImageSidePx)};
    }
    return static_cast<int>(v);
  }
  std::array<double, 3> triple(const std::string& key) {
    const json& v = required(key);
    if (!v.is_array() || v.size() != 3) throw FieldError{path(key), "must be an array of 3 numbers"};
    std::array<double, 3> out{};
    for (std::size_t i = 0; i < 3; ++i) {
      if (!v[i].is_number() || !std::isfinite(v[i].get<double>())) {
        throw FieldError{path(key), "must be an array of 3 finite numbers"};
      }
      out[i] = v[i].get<double>();
    }
    return out;
  }
  const json& array(const std::string& key, bool required_key) {
    static const json kEmpty = json::array();
    const json* v = required_key ? &required(key) : optional(key);
    if (!v) return kEmpty;
    if (!v->is_array()) throw FieldError{path(key), "must be an array"};
    return *v;
  }
  PixelFormat pixel_format(const std::string& key) {
    const std::string name = string(key);
    const std::optional<PixelFormat> f = parse_pixel_format(name);
    if (!f) throw FieldError{path(key), "unknown pixel format '" + name + "'"};
    return *f;
  }

 private:
  const json& j_;
  std::string path_;
  std::set<std::string> read_;
};

CapturePosition position_from_json(const json& j, const std::string& path) {
  ObjectReader r(j, path);
  CapturePosition p;
  p.tag = r.string("tag");
  p.position_m = r.triple("position_m");
  p.rotation_deg = r.triple("rotation_deg");
  r.finish();
  return p;
}

RecordedCamera camera_from_json(const json& j, const std::string& path) {
  ObjectReader r(j, path);
  RecordedCamera c;
  c.name = r.string("name");
  const std::string role = r.string("role");
  const std::optional<CameraRole> parsed = value_of(kCameraRoleNames, role);
  if (!parsed) throw FieldError{r.path("role"), "must be \"viewport\" or \"fisheye\""};
  c.role = *parsed;
  c.pixel_format = r.pixel_format("pixel_format");
  c.width = r.size("width");
  c.height = r.size("height");
  c.frame_rate_hz = r.number("frame_rate_hz");
  const json& positions = r.array("positions", false);
  for (std::size_t i = 0; i < positions.size(); ++i) {
    c.positions.push_back(position_from_json(positions[i], index_path(r.path("positions"), i)));
  }
  r.finish();
  return c;
}

RecordedState state_from_json(const json& j, const std::string& path) {
  ObjectReader r(j, path);
  RecordedState s;
  s.index = static_cast<int>(r.integer("state"));
  if (r.optional("at_s")) s.at_s = r.number("at_s");
  if (r.optional("at_frame")) s.at_frame = r.integer("at_frame");
  s.scene = r.string("scene", "");
  const json& frames = r.required("frames");
  const auto index = [](const json& v) { return v.is_number_integer() && (v.is_number_unsigned() || v.get<std::int64_t>() >= 0); };
  if (!frames.is_array() || frames.size() != 2 || !index(frames[0]) || !index(frames[1])) {
    throw FieldError{r.path("frames"), "must be [first, end]: two frame indices, the state's frames[first] to frames[end - 1]"};
  }
  s.first_frame = frames[0].get<std::size_t>();
  s.end_frame = frames[1].get<std::size_t>();
  r.finish();
  return s;
}

RecordedFrame frame_from_json(const json& j, const std::string& path) {
  ObjectReader r(j, path);
  RecordedFrame f;
  f.camera = r.string("camera");
  const std::string role = r.string("role");
  const std::optional<FrameRole> parsed = parse_frame_role(role);
  if (!parsed) {
    throw FieldError{r.path("role"),
                     "must be \"viewport\", \"calibration_view\", \"calibration\", \"bracket\" or \"metering\""};
  }
  f.role = *parsed;
  f.position = r.string("position", "");
  f.requested_exposure_us = r.number("requested_exposure_us");
  f.exposure_us = r.number("exposure_us");
  f.gain = r.number("gain");
  f.timestamp_ns = r.integer("timestamp_ns");
  f.sequence = r.unsigned_integer("sequence");
  f.pixel_format = r.pixel_format("pixel_format");
  f.width = r.size("width");
  f.height = r.size("height");
  f.file = r.string("file");
  r.finish();
  return f;
}

json position_to_json(const CapturePosition& p) {
  return {{"tag", p.tag}, {"position_m", p.position_m}, {"rotation_deg", p.rotation_deg}};
}

// A path inside the recording as the manifest may name it: relative, forward slashes,
// no "." or ".." components, no empty components.
std::optional<std::string> bad_relative_path(const std::string& file) {
  if (file.empty()) return "is empty";
  if (file.front() == '/' || file.find('\\') != std::string::npos || file.find(':') != std::string::npos) {
    return "must be a relative path with '/' separators";
  }
  std::size_t begin = 0;
  while (begin <= file.size()) {
    const std::size_t end = std::min(file.find('/', begin), file.size());
    const std::string part = file.substr(begin, end - begin);
    if (part == "..") return "leaves the recording folder ('..')";
    if (part.empty() || part == ".") return "must not have empty or '.' components";
    begin = end + 1;
  }
  return std::nullopt;
}

Failure manifest_error(const fs::path& dir, const std::string& field, const std::string& message) {
  return fail(ErrorCode::kInvalidInput, fmt::format("{}: {}: {}", (dir / kManifestFile).string(), field, message));
}

Result<std::vector<std::uint8_t>> read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return fail(ErrorCode::kIo, "cannot read the file");
  std::vector<std::uint8_t> bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (in.bad()) return fail(ErrorCode::kIo, "cannot read the file");
  return bytes;
}

// True when `path` (absolute, canonical) is `root` or below it.
bool is_within(const fs::path& path, const fs::path& root) {
  auto p = path.begin();
  for (auto r = root.begin(); r != root.end(); ++r, ++p) {
    if (p == path.end() || *p != *r) return false;
  }
  return true;
}

}  // namespace

std::string_view frame_role_name(FrameRole role) {
  switch (role) {
    case FrameRole::kViewport: return "viewport";
    case FrameRole::kCalibrationView: return "calibration_view";
    case FrameRole::kCalibration: return "calibration";
    case FrameRole::kBracket: return "bracket";
    case FrameRole::kMetering: return "metering";
  }
  return "?";
}

std::optional<FrameRole> parse_frame_role(std::string_view name) {
  for (FrameRole r :
       {FrameRole::kViewport, FrameRole::kCalibrationView, FrameRole::kCalibration, FrameRole::kBracket,
        FrameRole::kMetering}) {
    if (frame_role_name(r) == name) return r;
  }
  return std::nullopt;
}

const CapturePosition* RecordedCamera::find_position(const std::string& tag) const {
  for (const CapturePosition& p : positions) {
    if (p.tag == tag) return &p;
  }
  return nullptr;
}

const RecordedCamera* RecordingManifest::find_camera(const std::string& name) const {
  for (const RecordedCamera& c : cameras) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

std::string state_scene_file(int state) { return fmt::format("truth/states/{}/scene.toml", state); }

std::vector<RecordedState> recorded_timeline(const RecordingManifest& manifest) {
  if (!manifest.timeline.empty()) return manifest.timeline;
  RecordedState only;
  only.end_frame = manifest.frames.size();
  return {only};
}

std::vector<std::size_t> RecordingManifest::frames_of(const std::string& camera, FrameRole role,
                                                      const std::string& position, int state) const {
  std::vector<std::size_t> out;
  std::size_t first = 0, end = frames.size();
  if (!timeline.empty()) {
    if (state < 0 || static_cast<std::size_t>(state) >= timeline.size()) return out;
    first = std::min(timeline[state].first_frame, frames.size());
    end = std::min(timeline[state].end_frame, frames.size());
  } else if (state != 0) {
    return out;
  }
  for (std::size_t i = first; i < end; ++i) {
    const RecordedFrame& f = frames[i];
    if (f.camera == camera && f.role == role && f.position == position) out.push_back(i);
  }
  return out;
}

// ---- JSON ---------------------------------------------------------------------------------

json manifest_to_json(const RecordingManifest& m) {
  json cameras = json::array();
  for (const RecordedCamera& c : m.cameras) {
    json jc = {{"name", c.name},
               {"role", camera_role_name(c.role)},
               {"pixel_format", pixel_format_name(c.pixel_format)},
               {"width", c.width},
               {"height", c.height},
               {"frame_rate_hz", c.frame_rate_hz}};
    if (!c.positions.empty()) {
      json positions = json::array();
      for (const CapturePosition& p : c.positions) positions.push_back(position_to_json(p));
      jc["positions"] = std::move(positions);
    }
    cameras.push_back(std::move(jc));
  }
  json frames = json::array();
  for (const RecordedFrame& f : m.frames) {
    json jf = {{"camera", f.camera}, {"role", frame_role_name(f.role)}};
    if (!f.position.empty()) jf["position"] = f.position;
    jf["requested_exposure_us"] = f.requested_exposure_us;
    jf["exposure_us"] = f.exposure_us;
    jf["gain"] = f.gain;
    jf["timestamp_ns"] = f.timestamp_ns;
    jf["sequence"] = f.sequence;
    jf["pixel_format"] = pixel_format_name(f.pixel_format);
    jf["width"] = f.width;
    jf["height"] = f.height;
    jf["file"] = f.file;
    frames.push_back(std::move(jf));
  }
  json truth = json::array();
  for (const TruthFile& t : m.truth) truth.push_back({{"file", t.file}, {"description", t.description}});
  json out = json::object();
  out["format"] = kRecordingFormat;
  out["version"] = m.version;
  out["created_by"] = m.created_by;
  out["source"] = m.source;
  out["cameras"] = std::move(cameras);
  out["frames"] = std::move(frames);
  out["truth"] = std::move(truth);
  if (!m.timeline.empty()) {
    json timeline = json::array();
    for (const RecordedState& state : m.timeline) {
      json js = {{"state", state.index}};
      if (state.at_s) js["at_s"] = *state.at_s;
      if (state.at_frame) js["at_frame"] = *state.at_frame;
      if (!state.scene.empty()) js["scene"] = state.scene;
      js["frames"] = {state.first_frame, state.end_frame};
      timeline.push_back(std::move(js));
    }
    out["timeline"] = std::move(timeline);
  }
  return out;
}

Result<RecordingManifest> manifest_from_json(const json& j) {
  try {
    ObjectReader r(j, "");
    RecordingManifest m;
    if (r.string("format") != kRecordingFormat) {
      throw FieldError{"format", std::string("must be \"") + kRecordingFormat + "\""};
    }
    // The version decides how to read the rest: check it before anything else.
    const std::int64_t version = r.integer("version");
    if (version != kRecordingVersion) {
      throw FieldError{"version", fmt::format("unknown recording version {} (this omnilux reads version {})",
                                              version, kRecordingVersion)};
    }
    m.version = static_cast<int>(version);
    m.created_by = r.string("created_by", "");
    if (const json* source = r.optional("source")) {
      if (!source->is_object()) throw FieldError{"source", "must be an object"};
      m.source = *source;
    }
    const json& cameras = r.array("cameras", true);
    for (std::size_t i = 0; i < cameras.size(); ++i) {
      m.cameras.push_back(camera_from_json(cameras[i], index_path("cameras", i)));
    }
    const json& frames = r.array("frames", true);
    for (std::size_t i = 0; i < frames.size(); ++i) {
      m.frames.push_back(frame_from_json(frames[i], index_path("frames", i)));
    }
    const json& truth = r.array("truth", false);
    for (std::size_t i = 0; i < truth.size(); ++i) {
      ObjectReader t(truth[i], index_path("truth", i));
      TruthFile file;
      file.file = t.string("file");
      file.description = t.string("description", "");
      t.finish();
      m.truth.push_back(std::move(file));
    }
    const json& timeline = r.array("timeline", false);
    for (std::size_t i = 0; i < timeline.size(); ++i) m.timeline.push_back(state_from_json(timeline[i], index_path("timeline", i)));
    r.finish();
    return m;
  } catch (const FieldError& e) {
    return fail(ErrorCode::kInvalidInput, e.field + ": " + e.message);
  } catch (const json::exception& e) {
    return fail(ErrorCode::kInvalidInput, std::string("(top level): ") + e.what());
  }
}

// ---- the rules ----------------------------------------------------------------------------

Status validate_manifest(const RecordingManifest& m) {
  auto problem = [](const std::string& field, const std::string& message) -> Status {
    return fail(ErrorCode::kInvalidInput, field + ": " + message);
  };
  if (m.version != kRecordingVersion) return problem("version", "unknown recording version");
  if (m.cameras.empty()) return problem("cameras", "a recording needs at least one camera");

  std::set<std::string> names;
  for (std::size_t i = 0; i < m.cameras.size(); ++i) {
    const std::string path = index_path("cameras", i);
    const RecordedCamera& c = m.cameras[i];
    CameraOptions as_options;  // the same naming and pose rules as the config
    as_options.name = c.name;
    as_options.role = CameraRole::kViewport;  // bracket and positions rules differ here
    as_options.positions = c.positions;
    for (const Problem& p : as_options.validate()) {
      if (p.field == "name" || p.field.rfind("positions", 0) == 0) return problem(path + "." + p.field, p.message);
    }
    if (!names.insert(c.name).second) return problem(path + ".name", "camera '" + c.name + "' is listed twice");
    if (c.width <= 0 || c.height <= 0) return problem(path + ".width", "width and height must be positive");
    if (auto why = check::violation(c.frame_rate_hz, check::kFrameRateHz)) return problem(path + ".frame_rate_hz", *why);
    if (c.role == CameraRole::kViewport && !c.positions.empty()) {
      return problem(path + ".positions", "only fisheye cameras have capture positions");
    }
  }

  // The timeline: the state of each frame, and the states' own rules.
  std::vector<int> state_of(m.frames.size(), 0);
  for (std::size_t i = 0; i < m.timeline.size(); ++i) {
    const std::string path = index_path("timeline", i);
    const RecordedState& s = m.timeline[i];
    if (s.index != static_cast<int>(i)) return problem(path + ".state", fmt::format("must be {} (states count from 0, in order)", i));
    if (i == 0) {
      if (s.at_s || s.at_frame) {
        return problem(path + (s.at_s ? ".at_s" : ".at_frame"), "the first state is the light at the start: it has no time");
      }
      if (s.first_frame != 0) return problem(path + ".frames", "the first state's frames start at frames[0]");
    } else {
      const RecordedState& before = m.timeline[i - 1];
      if (s.at_s.has_value() == s.at_frame.has_value()) {
        return problem(path + ".at_s", "a later state begins at exactly one of at_s (seconds) and at_frame (viewport frames)");
      }
      if (s.at_s && !(*s.at_s > 0 && *s.at_s <= kMaxTimelineS)) {
        return problem(path + ".at_s", "must be after the start (> 0 s) and at most 1e7 s");
      }
      if (s.at_frame && *s.at_frame <= 0) return problem(path + ".at_frame", "must be after the first frame (> 0)");
      if (i > 1 && s.at_s.has_value() != before.at_s.has_value()) {
        return problem(path + (s.at_s ? ".at_s" : ".at_frame"), "the states are timed on one clock, and timeline[1] uses " +
                                                                    std::string(m.timeline[1].at_s ? "at_s" : "at_frame"));
      }
      if (i > 1 && (s.at_s ? !(*s.at_s > *before.at_s) : !(*s.at_frame > *before.at_frame))) {
        return problem(path + (s.at_s ? ".at_s" : ".at_frame"), "must come after the previous state's");
      }
      if (s.first_frame != before.end_frame) {
        return problem(path + ".frames", fmt::format("must start where timeline[{}]'s end, at frames[{}]", i - 1, before.end_frame));
      }
    }
    if (s.end_frame < s.first_frame) return problem(path + ".frames", "ends before it starts");
    if (i + 1 == m.timeline.size() && s.end_frame != m.frames.size()) {
      return problem(path + ".frames", fmt::format("the last state's frames must end with frames[] ({} frames)", m.frames.size()));
    }
    if (!s.scene.empty() && std::none_of(m.truth.begin(), m.truth.end(), [&](const TruthFile& t) { return t.file == s.scene; })) {
      return problem(path + ".scene", "'" + s.scene + "' is not listed in truth[]");
    }
    for (std::size_t f = s.first_frame; f < std::min(s.end_frame, m.frames.size()); ++f) state_of[f] = static_cast<int>(i);
  }

  // Order within each stream: the frames of one camera, role and position in one state.
  struct StreamState {
    std::uint64_t sequence = 0;
    std::int64_t timestamp_ns = 0;
    double exposure_us = 0;
    bool any = false;
  };
  std::map<std::string, StreamState> streams;
  std::set<std::string> files;
  std::map<std::string, int> calibration_frames;
  for (std::size_t i = 0; i < m.frames.size(); ++i) {
    const std::string path = index_path("frames", i);
    const RecordedFrame& f = m.frames[i];
    const RecordedCamera* c = m.find_camera(f.camera);
    if (!c) return problem(path + ".camera", "no camera '" + f.camera + "' in cameras");
    const bool fisheye_role = f.role == FrameRole::kBracket || f.role == FrameRole::kMetering;
    if (c->role == CameraRole::kFisheye && !fisheye_role) {
      return problem(path + ".role", "a fisheye camera records bracket and metering frames");
    }
    if (c->role == CameraRole::kViewport && fisheye_role) {
      return problem(path + ".role", "a viewport camera records viewport, calibration_view and calibration frames");
    }
    if (state_of[i] > 0 && (f.role == FrameRole::kCalibration || f.role == FrameRole::kCalibrationView)) {
      return problem(path + ".role", fmt::format("the calibration frames belong to the first light state, not to timeline[{}]",
                                                 state_of[i]));
    }
    if (fisheye_role) {
      if (f.position.empty()) return problem(path + ".position", "a " + std::string(frame_role_name(f.role)) + " frame needs its capture position");
      if (!c->find_position(f.position)) {
        return problem(path + ".position", "camera '" + c->name + "' has no position '" + f.position + "'");
      }
    } else if (!f.position.empty()) {
      return problem(path + ".position", "only bracket and metering frames have a capture position");
    }
    if (f.role == FrameRole::kCalibration && ++calibration_frames[f.camera] > 1) {
      return problem(path + ".role", "camera '" + f.camera + "' has more than one calibration frame");
    }
    // The views come first; the board then lies on the table for the calibration frame.
    if (f.role == FrameRole::kCalibrationView && calibration_frames[f.camera] > 0) {
      return problem(path + ".role", "camera '" + f.camera +
                                         "': a calibration_view frame after the calibration frame (views come first)");
    }
    if (f.pixel_format != c->pixel_format) {
      return problem(path + ".pixel_format", fmt::format("is {}, camera '{}' records {}", pixel_format_name(f.pixel_format),
                                                          c->name, pixel_format_name(c->pixel_format)));
    }
    if (f.width != c->width || f.height != c->height) {
      return problem(path + ".width", fmt::format("frame is {}x{}, camera '{}' records {}x{}", f.width, f.height,
                                                  c->name, c->width, c->height));
    }
    // A bracket or metering frame's exposure is known; another frame's may be 0 (unknown).
    const check::Range& exposure = fisheye_role ? check::kPositiveExposureUs : check::kExposureUs;
    const char* exposure_note = fisheye_role ? " (a bracket or metering frame)" : " (0: unknown)";
    for (const auto& [key, value] : {std::pair<const char*, double>{"exposure_us", f.exposure_us},
                                     std::pair<const char*, double>{"requested_exposure_us", f.requested_exposure_us}}) {
      if (auto why = check::violation(value, exposure)) return problem(path + "." + key, *why + exposure_note);
    }
    if (f.gain != 0) {
      if (auto why = check::violation(f.gain, check::kGain)) return problem(path + ".gain", *why + " (0: unknown)");
    }
    if (f.timestamp_ns < 0) return problem(path + ".timestamp_ns", "must not be negative");

    StreamState& s =
        streams[fmt::format("{}/{}/{}/{}", f.camera, frame_role_name(f.role), f.position, state_of[i])];
    if (s.any) {
      if (f.sequence <= s.sequence) {
        return problem(path + ".sequence", fmt::format("{} does not follow {} of the same stream", f.sequence,
                                                       s.sequence));
      }
      if (f.timestamp_ns < s.timestamp_ns) {
        return problem(path + ".timestamp_ns", "goes back in time within the same stream");
      }
      if (fisheye_role && !(f.exposure_us > s.exposure_us)) {
        return problem(path + ".exposure_us",
                       fmt::format("{} us does not increase on {} us: a bracket's exposures increase strictly",
                                   f.exposure_us, s.exposure_us));
      }
    }
    s = {f.sequence, f.timestamp_ns, f.exposure_us, true};

    if (std::optional<std::string> bad = bad_relative_path(f.file)) return problem(path + ".file", *bad);
    if (fs::path(f.file).extension() != ".png") return problem(path + ".file", "frames are .png files");
    if (f.file == kManifestFile || f.file.rfind("truth/", 0) == 0) {
      return problem(path + ".file", "frames live outside manifest.json and truth/");
    }
    if (!files.insert(f.file).second) return problem(path + ".file", "'" + f.file + "' is listed twice");
  }
  for (std::size_t i = 0; i < m.truth.size(); ++i) {
    const std::string path = index_path("truth", i) + ".file";
    const std::string& file = m.truth[i].file;
    if (std::optional<std::string> bad = bad_relative_path(file)) return problem(path, *bad);
    if (file.rfind("truth/", 0) != 0) return problem(path, "ground truth lives under truth/");
    if (!files.insert(file).second) return problem(path, "'" + file + "' is listed twice");
  }
  return {};
}

// ---- reading a folder ---------------------------------------------------------------------

Result<Recording> Recording::open(const fs::path& dir, const ReadOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return fail(ErrorCode::kNotFound, dir.string() + ": no recording folder there");
  const fs::path manifest_path = dir / kManifestFile;
  if (!fs::is_regular_file(manifest_path, ec)) {
    return fail(ErrorCode::kNotFound, manifest_path.string() + ": missing (not a recording)");
  }
  Result<std::vector<std::uint8_t>> text = read_bytes(manifest_path);
  if (!text.ok()) return fail(ErrorCode::kIo, manifest_path.string() + ": " + text.error().message);
  json j;
  try {
    j = json::parse(text->begin(), text->end());
  } catch (const json::parse_error& e) {
    return fail(ErrorCode::kInvalidInput, fmt::format("{}: not valid JSON at byte {}", manifest_path.string(), e.byte));
  } catch (const json::exception&) {
    // The parser's other refusal (out_of_range.406): a number beyond a double's range.
    return fail(ErrorCode::kInvalidInput, manifest_path.string() + ": not valid JSON (a number out of range)");
  }
  Result<RecordingManifest> manifest = manifest_from_json(j);
  if (!manifest.ok()) return fail(ErrorCode::kInvalidInput, manifest_path.string() + ": " + manifest.error().message);
  if (Status s = validate_manifest(*manifest); !s.ok()) {
    return fail(ErrorCode::kInvalidInput, manifest_path.string() + ": " + s.error().message);
  }

  Recording rec;
  rec.manifest_ = std::move(*manifest);
  rec.dir_ = dir;
  const fs::path root = fs::canonical(dir, ec);
  if (ec) return fail(ErrorCode::kIo, dir.string() + ": cannot resolve the folder: " + ec.message());

  // Every listed file exists, is a regular file, and resolves inside the folder.
  std::set<fs::path> listed = {root / kManifestFile};
  auto check_listed = [&](const std::string& file, const std::string& field) -> Status {
    const fs::path path = dir / file;
    std::error_code e;
    if (!fs::exists(fs::symlink_status(path, e))) {
      return manifest_error(dir, field, "'" + file + "' is missing");
    }
    const fs::path resolved = fs::weakly_canonical(path, e);
    if (e || !is_within(resolved, root)) {
      return manifest_error(dir, field, "'" + file + "' leaves the recording folder (symlink)");
    }
    if (!fs::is_regular_file(resolved, e)) return manifest_error(dir, field, "'" + file + "' is not a regular file");
    listed.insert(resolved);
    return {};
  };
  for (std::size_t i = 0; i < rec.manifest_.frames.size(); ++i) {
    if (Status s = check_listed(rec.manifest_.frames[i].file, index_path("frames", i) + ".file"); !s) return s.error();
  }
  for (std::size_t i = 0; i < rec.manifest_.truth.size(); ++i) {
    if (Status s = check_listed(rec.manifest_.truth[i].file, index_path("truth", i) + ".file"); !s) return s.error();
  }

  // Nothing else is there: a file nobody listed is a sign of a mixed-up folder.
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    const fs::directory_entry& entry = *it;
    std::error_code e;
    if (entry.is_symlink(e)) {
      const fs::path target = fs::weakly_canonical(entry.path(), e);
      if (e || !is_within(target, root)) {
        return fail(ErrorCode::kInvalidInput, entry.path().string() + ": symlink pointing out of the recording");
      }
      if (fs::is_directory(target, e)) continue;  // not followed; its files are checked where they live
    } else if (entry.is_directory(e)) {
      continue;
    }
    const fs::path resolved = fs::weakly_canonical(entry.path(), e);
    if (!listed.count(resolved)) {
      return fail(ErrorCode::kInvalidInput, entry.path().string() + ": extra file, not listed in manifest.json");
    }
  }
  if (ec) return fail(ErrorCode::kIo, dir.string() + ": cannot list the folder: " + ec.message());

  if (options.verify_images) {
    for (const RecordedFrame& f : rec.manifest_.frames) {
      Result<cv::Mat> image = rec.load_image(f);
      if (!image.ok()) return image.error();
    }
  }
  return rec;
}

Result<cv::Mat> Recording::load_image(const RecordedFrame& frame) const {
  const fs::path path = dir_ / frame.file;
  Result<std::vector<std::uint8_t>> bytes = read_bytes(path);
  if (!bytes.ok()) return fail(ErrorCode::kIo, path.string() + ": " + bytes.error().message);
  Result<cv::Mat> image = decode_frame_png(*bytes, frame.pixel_format, frame.width, frame.height);
  if (!image.ok()) return fail(ErrorCode::kInvalidInput, path.string() + ": " + image.error().message);
  return image;
}

}  // namespace omnilux
