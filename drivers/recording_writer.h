// Writes a recording folder (see drivers/recording.h and docs/usage.md's "Recordings"):
// images as they are added, manifest.json last, so a folder without a manifest is an
// unfinished recording. Every addition is checked against the same rules the reader
// applies, so a finished recording always reads back.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>

#include "core/exr_io.h"
#include "core/result.h"
#include "drivers/frame.h"
#include "drivers/recording.h"

namespace omnilux {

class RecordingWriter {
 public:
  // Creates `dir` (and its parents); refuses one that exists and is not empty.
  static Result<RecordingWriter> create(const std::filesystem::path& dir, std::string created_by);

  // Frames' timestamps are stored relative to this steady-clock time (default 0: as
  // given). `omnilux record` sets it to its start; the simulator writes its own clock.
  void set_time_origin(std::int64_t timestamp_ns) { origin_ns_ = timestamp_ns; }
  // Free-form facts about the source (scene, seed, config), an object.
  void set_source(nlohmann::json source);

  // Cameras come before their frames.
  Status add_camera(RecordedCamera camera);
  // Writes the frame's image as frames/CAMERA/ROLE[_POSITION]_NNNN.png and lists it,
  // with its role (and capture position for a bracket frame). Returns the file's
  // relative path. kInvalidArgument when the frame breaks a rule of the manifest.
  Result<std::string> add_frame(const Frame& frame, FrameRole role, const std::string& position = "");

  // Starts the next state of the light (RecordedState): the frames added from now on are
  // its own. The first call starts state 0, before any frame, with neither time; each
  // later one gives exactly one of at_s and at_frame. `scene_toml`, when not empty, is
  // the state's truth and is written as state_scene_file(i). Without a call the
  // recording has no timeline.
  Status begin_state(std::optional<double> at_s, std::optional<std::int64_t> at_frame, std::string_view scene_toml);

  // Ground truth under truth/NAME (NAME relative, may have folders), listed with its
  // description: raw bytes, a JSON document, or a float image as EXR.
  Status add_truth_bytes(const std::string& name, std::string_view bytes, std::string description);
  Status add_truth_json(const std::string& name, const nlohmann::json& value, std::string description);
  Status add_truth_exr(const std::string& name, const ExrImage& image, std::string description,
                       ExrPixelType pixel_type = ExrPixelType::kFloat);

  // Validates everything and writes manifest.json (via a temporary file and a rename).
  Status finish();

  const std::filesystem::path& dir() const { return dir_; }
  const RecordingManifest& manifest() const { return manifest_; }

 private:
  RecordingWriter() = default;
  // Lists `name` as truth after checking it; returns the full path to write.
  Result<std::filesystem::path> list_truth(const std::string& name, std::string description);

  std::filesystem::path dir_;
  RecordingManifest manifest_;
  std::int64_t origin_ns_ = 0;
  std::map<std::string, int> counters_;  // per camera, role and position
};

}  // namespace omnilux
