#include "drivers/recording_writer.h"

#include <fstream>
#include <system_error>

#include <fmt/format.h>

#include "drivers/frame_png.h"

namespace omnilux {
namespace fs = std::filesystem;

namespace {

Status write_file(const fs::path& path, std::string_view bytes) {
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (ec || !out) return fail(ErrorCode::kIo, path.string() + ": cannot write the file");
  return {};
}

}  // namespace

Result<RecordingWriter> RecordingWriter::create(const fs::path& dir, std::string created_by) {
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) return fail(ErrorCode::kInvalidArgument, dir.string() + ": exists and is not a folder");
    if (!fs::is_empty(dir, ec)) {
      return fail(ErrorCode::kInvalidArgument, dir.string() + ": exists and is not empty; choose a new folder");
    }
  }
  fs::create_directories(dir, ec);
  if (ec) return fail(ErrorCode::kIo, dir.string() + ": cannot create the folder: " + ec.message());
  RecordingWriter w;
  w.dir_ = dir;
  w.manifest_.created_by = std::move(created_by);
  return w;
}

void RecordingWriter::set_source(nlohmann::json source) {
  manifest_.source = source.is_object() ? std::move(source) : nlohmann::json{{"value", std::move(source)}};
}

Status RecordingWriter::add_camera(RecordedCamera camera) {
  manifest_.cameras.push_back(std::move(camera));
  if (Status s = validate_manifest(manifest_); !s.ok()) {
    manifest_.cameras.pop_back();
    return fail(ErrorCode::kInvalidArgument, dir_.string() + ": " + s.error().message);
  }
  return {};
}

Result<std::string> RecordingWriter::add_frame(const Frame& frame, FrameRole role, const std::string& position) {
  RecordedFrame f;
  f.camera = frame.camera;
  f.role = role;
  f.position = position;
  f.requested_exposure_us = frame.requested_exposure_us;
  f.exposure_us = frame.exposure_us;
  f.gain = frame.gain;
  f.timestamp_ns = frame.timestamp_ns - origin_ns_;
  f.sequence = frame.sequence;
  f.pixel_format = frame.pixel_format;
  f.width = frame.width;
  f.height = frame.height;
  // A later light state's frames in a folder of their own; the first state's keep the names
  // of a recording without a timeline.
  const std::size_t state = manifest_.timeline.empty() ? 0 : manifest_.timeline.size() - 1;
  const std::string folder = state == 0 ? f.camera : fmt::format("{}/state_{}", f.camera, state);
  std::string stem = std::string(frame_role_name(role)) + (f.position.empty() ? "" : "_" + f.position);
  int& counter = counters_[folder + "/" + stem];
  f.file = fmt::format("frames/{}/{}_{:04}.png", folder, stem, counter);

  manifest_.frames.push_back(f);
  if (!manifest_.timeline.empty()) manifest_.timeline.back().end_frame = manifest_.frames.size();
  const auto unlist = [this] {
    manifest_.frames.pop_back();
    if (!manifest_.timeline.empty()) manifest_.timeline.back().end_frame = manifest_.frames.size();
  };
  if (Status s = validate_manifest(manifest_); !s.ok()) {
    unlist();
    return fail(ErrorCode::kInvalidArgument, dir_.string() + ": " + s.error().message);
  }
  if (frame.image.cols != frame.width || frame.image.rows != frame.height) {
    unlist();
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("{}: frame {} of camera '{}' says {}x{} but its image is {}x{}", dir_.string(),
                            frame.sequence, frame.camera, frame.width, frame.height, frame.image.cols,
                            frame.image.rows));
  }
  const fs::path path = dir_ / f.file;
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  if (Status s = write_frame_png(path, frame.image, frame.pixel_format); !s.ok()) {
    unlist();
    return s.error();
  }
  ++counter;
  return f.file;
}

Status RecordingWriter::begin_state(std::optional<double> at_s, std::optional<std::int64_t> at_frame,
                                    std::string_view scene_toml) {
  RecordedState state;
  state.index = static_cast<int>(manifest_.timeline.size());
  state.at_s = at_s;
  state.at_frame = at_frame;
  state.first_frame = state.end_frame = manifest_.frames.size();
  if (!scene_toml.empty()) {
    state.scene = state_scene_file(state.index);
    if (Status s = add_truth_bytes(state.scene.substr(std::string_view("truth/").size()), scene_toml,
                                   fmt::format("the scene of light state {}: its truth, a static scene", state.index));
        !s) {
      return s;
    }
  }
  manifest_.timeline.push_back(std::move(state));
  if (Status s = validate_manifest(manifest_); !s.ok()) {
    manifest_.timeline.pop_back();
    return fail(ErrorCode::kInvalidArgument, dir_.string() + ": " + s.error().message);
  }
  return {};
}

Result<fs::path> RecordingWriter::list_truth(const std::string& name, std::string description) {
  manifest_.truth.push_back({"truth/" + name, std::move(description)});
  if (Status s = validate_manifest(manifest_); !s.ok()) {
    manifest_.truth.pop_back();
    return fail(ErrorCode::kInvalidArgument, dir_.string() + ": " + s.error().message);
  }
  return dir_ / manifest_.truth.back().file;
}

Status RecordingWriter::add_truth_bytes(const std::string& name, std::string_view bytes, std::string description) {
  Result<fs::path> path = list_truth(name, std::move(description));
  if (!path.ok()) return path.error();
  if (Status s = write_file(*path, bytes); !s.ok()) {
    manifest_.truth.pop_back();
    return s;
  }
  return {};
}

Status RecordingWriter::add_truth_json(const std::string& name, const nlohmann::json& value, std::string description) {
  return add_truth_bytes(name, value.dump(2) + "\n", std::move(description));
}

Status RecordingWriter::add_truth_exr(const std::string& name, const ExrImage& image, std::string description,
                                      ExrPixelType pixel_type) {
  Result<fs::path> path = list_truth(name, std::move(description));
  if (!path.ok()) return path.error();
  std::error_code ec;
  fs::create_directories(path->parent_path(), ec);
  if (Status s = write_exr(*path, image, pixel_type); !s.ok()) {
    manifest_.truth.pop_back();
    return s;
  }
  return {};
}

Status RecordingWriter::finish() {
  if (Status s = validate_manifest(manifest_); !s.ok()) {
    return fail(ErrorCode::kInvalidArgument, dir_.string() + ": " + s.error().message);
  }
  const fs::path tmp = dir_ / (std::string(kManifestFile) + ".tmp");
  if (Status s = write_file(tmp, manifest_to_json(manifest_).dump(2) + "\n"); !s.ok()) return s;
  std::error_code ec;
  fs::rename(tmp, dir_ / kManifestFile, ec);
  if (ec) return fail(ErrorCode::kIo, (dir_ / kManifestFile).string() + ": cannot write the file: " + ec.message());
  return {};
}

}  // namespace omnilux
