// Recordings: what `omnilux sim` and `omnilux record` write and the replay driver reads
// (docs/DESIGN.md §8). A folder with a versioned manifest.json, one lossless PNG per frame in the
// frame's native layout, and optional ground truth under truth/. The schema is in
// docs/usage.md ("Recordings"); kRecordingVersion is the one this build reads and writes.
//
// The reader trusts nothing: every field, every path and every image is checked, and
// the first problem is returned as one line naming the file and the field.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "core/result.h"
#include "drivers/camera_options.h"
#include "drivers/pixel_format.h"

namespace omnilux {

inline constexpr int kRecordingVersion = 1;
inline constexpr const char* kRecordingFormat = "omnilux-recording";
inline constexpr const char* kManifestFile = "manifest.json";

// What a frame is for. Viewport cameras record `viewport` frames (the live background),
// optionally `calibration_view` frames (the board held at different tilts, for the
// camera's intrinsics from several views; all before the calibration frame, in view
// order) and one `calibration` frame (the board on the table: the world pose); fisheye
// cameras record one bracket of `bracket` frames per capture position, and optionally
// `metering` frames there: frames at exposures outside the bracket that a rig reads the
// light at (a later light state's recording has them at its earlier states' bracket
// exposures, so a daemon metering as it did before the change finds them).
enum class FrameRole { kViewport, kCalibrationView, kCalibration, kBracket, kMetering };
std::string_view frame_role_name(FrameRole role);
std::optional<FrameRole> parse_frame_role(std::string_view name);

struct RecordedCamera {
  std::string name;
  CameraRole role = CameraRole::kViewport;
  PixelFormat pixel_format = PixelFormat::kRgb8;
  int width = 0;
  int height = 0;
  double frame_rate_hz = 30.0;
  std::vector<CapturePosition> positions;  // fisheye only: tags and poses of C1, C2

  bool operator==(const RecordedCamera&) const = default;
  const CapturePosition* find_position(const std::string& tag) const;
};

struct RecordedFrame {
  std::string camera;
  FrameRole role = FrameRole::kViewport;
  std::string position;  // bracket and metering frames: the capture position tag; otherwise empty
  double requested_exposure_us = 0;
  double exposure_us = 0;  // applied; bracket frames > 0, others 0 when unknown
  double gain = 0;         // applied; 0 when unknown
  // Nanoseconds on the recording's clock, whose origin is the start of the recording;
  // non-decreasing within each camera's frames of one role (and position).
  std::int64_t timestamp_ns = 0;
  std::uint64_t sequence = 0;  // the device's frame counter; increasing likewise
  PixelFormat pixel_format = PixelFormat::kRgb8;
  int width = 0;
  int height = 0;
  std::string file;  // relative to the recording folder, "frames/viewport/viewport_0000.png"

  bool operator==(const RecordedFrame&) const = default;
};

// A file of ground truth: listed so that nothing in the folder goes unaccounted for;
// its content is for whoever knows it (the simulator, its tests), not for the reader.
struct TruthFile {
  std::string file;  // relative, under truth/
  std::string description;

  bool operator==(const TruthFile&) const = default;
};

// One state of the light of a recording whose light changes while it runs (a simulated
// scene with events, sim/scene_options.h): state 0 is the light at the start, state i
// the light from the i-th change on. Each state's frames are a block of frames[], in
// state order; the calibration frames belong to state 0, and a later state repeats the
// viewport frames and the brackets under its light.
struct RecordedState {
  int index = 0;
  // States >= 1: when the state begins on the replay's clock, exactly one of: seconds
  // from the replay's start, or viewport frames streamed before it (all states alike).
  std::optional<double> at_s;
  std::optional<std::int64_t> at_frame;
  std::string scene;  // its truth, a static scene file under truth/ (state_scene_file()); empty: none
  std::size_t first_frame = 0;  // frames[first_frame, end_frame)
  std::size_t end_frame = 0;

  bool operator==(const RecordedState&) const = default;
};

// Where a simulated recording keeps the truth scene of light state `state`.
std::string state_scene_file(int state);

struct RecordingManifest {
  int version = kRecordingVersion;
  std::string created_by;  // "omnilux record 0.1.0"
  // Free-form facts about where the recording came from (scene file, seed, config):
  // an object, kept as written.
  nlohmann::json source = nlohmann::json::object();
  std::vector<RecordedCamera> cameras;
  std::vector<RecordedFrame> frames;
  std::vector<TruthFile> truth;
  // The states of the light; empty: it never changes (one state of every frame).
  std::vector<RecordedState> timeline;

  bool operator==(const RecordingManifest&) const = default;

  const RecordedCamera* find_camera(const std::string& name) const;
  // Indices into frames of light state `state`, in manifest order. State 0's are what a
  // recording without a timeline has: a reader that knows no timeline sees those.
  std::vector<std::size_t> frames_of(const std::string& camera, FrameRole role, const std::string& position = "",
                                     int state = 0) const;
};

// The manifest's timeline; for a recording without one, its single state of every frame.
std::vector<RecordedState> recorded_timeline(const RecordingManifest& manifest);

// The manifest as JSON, and back. from_json checks structure and types only (unknown
// or missing keys, wrong types); its failure message is "FIELD: what is wrong".
nlohmann::json manifest_to_json(const RecordingManifest& manifest);
Result<RecordingManifest> manifest_from_json(const nlohmann::json& json);

// The rules a manifest obeys, beyond its types: names, roles, positions, sizes and
// formats against the camera, exposures positive and increasing within a bracket,
// sequence and time order, file paths relative, inside the folder, unique, and .png
// for frames, under truth/ for truth; a timeline's states numbered in order, timed on
// one clock in increasing order, their blocks of frames covering frames[] in order,
// their scenes listed truth. Failure message: "FIELD: what is wrong".
Status validate_manifest(const RecordingManifest& manifest);

struct ReadOptions {
  // Decode every image and check it against its frame. Off, only the files' presence and
  // paths are checked, and load_image() reports a bad image when it is read.
  bool verify_images = true;
};

class Recording {
 public:
  // Reads and validates DIR/manifest.json and the files it lists. Failures: kNotFound
  // when DIR or its manifest is missing, kInvalidInput for anything malformed, with
  // "PATH: FIELD: what is wrong" or "PATH: what is wrong" naming the offending file.
  static Result<Recording> open(const std::filesystem::path& dir, const ReadOptions& options = {});

  const std::filesystem::path& dir() const { return dir_; }
  const RecordingManifest& manifest() const { return manifest_; }

  // Decodes a frame's image into its native layout (see pixel_format_cv_type) and
  // checks it; kInvalidInput naming the file when it is truncated, corrupt or does not
  // match the manifest. Safe to call from several threads.
  Result<cv::Mat> load_image(const RecordedFrame& frame) const;
  std::filesystem::path path_of(const std::string& relative_file) const { return dir_ / relative_file; }

 private:
  std::filesystem::path dir_;
  RecordingManifest manifest_;
};

}  // namespace omnilux
