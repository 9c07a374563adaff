#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <random>

#include <fmt/format.h>

#include "drivers/frame_png.h"
#include "drivers/recording.h"
#include "drivers/recording_writer.h"
#include "tests/drivers/recording_fixture.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using omnilux::testing::RecordingSpec;
using omnilux::testing::TempDir;
using omnilux::testing::write_recording;
using ::testing::HasSubstr;

json read_json(const fs::path& file) {
  std::ifstream in(file);
  return json::parse(in);
}

void write_json(const fs::path& file, const json& j) {
  std::ofstream out(file, std::ios::trunc);
  out << j.dump(2);
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_text(const fs::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out << text;
}

bool same_pixels(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

TEST(Recording, ManifestRoundTripsThroughJson) {
  TempDir dir("rec-roundtrip");
  write_recording(dir.path());
  Result<Recording> rec = Recording::open(dir.path());
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  const RecordingManifest& m = rec->manifest();
  EXPECT_EQ(m.version, kRecordingVersion);
  EXPECT_EQ(m.created_by, "omnilux tests");
  EXPECT_EQ(m.source["generator"], "recording_fixture");
  ASSERT_EQ(m.cameras.size(), 2u);
  EXPECT_EQ(m.cameras[1].positions, testing::rig_positions());
  EXPECT_EQ(m.frames.size(), 3u + 1u + 2u * 3u);
  EXPECT_EQ(m.frames_of("fisheye", FrameRole::kBracket, "C2").size(), 3u);
  EXPECT_EQ(m.frames_of("viewport", FrameRole::kCalibration).size(), 1u);
  ASSERT_EQ(m.truth.size(), 1u);
  EXPECT_EQ(m.truth[0].file, "truth/scene.json");

  Result<RecordingManifest> again = manifest_from_json(manifest_to_json(m));
  ASSERT_TRUE(again.ok()) << again.error().message;
  EXPECT_EQ(*again, m);
}

TEST(Recording, CalibrationViewsRoundTripInOrderBeforeTheCalibrationFrame) {
  TempDir dir("rec-views");
  RecordingSpec spec;
  spec.calibration_views = 4;
  write_recording(dir.path(), spec);
  const json written = read_json(dir.path() / kManifestFile);
  Result<Recording> rec = Recording::open(dir.path());
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  const RecordingManifest& m = rec->manifest();
  const std::vector<std::size_t> views = m.frames_of("viewport", FrameRole::kCalibrationView);
  ASSERT_EQ(views.size(), 4u);
  const std::vector<std::size_t> calibration = m.frames_of("viewport", FrameRole::kCalibration);
  ASSERT_EQ(calibration.size(), 1u);
  for (std::size_t i = 0; i < views.size(); ++i) {
    const RecordedFrame& f = m.frames[views[i]];
    EXPECT_EQ(views[i], static_cast<std::size_t>(spec.viewport_frames) + i) << "after the viewport frames, in order";
    EXPECT_LT(views[i], calibration[0]);
    EXPECT_EQ(f.sequence, 50 + i);
    EXPECT_EQ(f.file, fmt::format("frames/viewport/calibration_view_{:04}.png", i));
    EXPECT_EQ(written["frames"][views[i]]["role"], "calibration_view");
    EXPECT_FALSE(written["frames"][views[i]].contains("position"));
    // The images are the fixture's, seeded in the order the frames were written.
    Result<cv::Mat> image = rec->load_image(f);
    ASSERT_TRUE(image.ok()) << image.error().message;
    EXPECT_TRUE(same_pixels(*image, testing::pattern_image(f.pixel_format, f.width, f.height,
                                                           static_cast<int>(views[i]))));
  }
  EXPECT_EQ(parse_frame_role("calibration_view").value_or(FrameRole::kViewport), FrameRole::kCalibrationView);
  EXPECT_EQ(frame_role_name(FrameRole::kCalibrationView), "calibration_view");
  Result<RecordingManifest> again = manifest_from_json(manifest_to_json(m));
  ASSERT_TRUE(again.ok()) << again.error().message;
  EXPECT_EQ(*again, m);
}

// A recording made before calibration views (the fixture's default has none) reads as it
// did: the role is optional.
TEST(Recording, AManifestWithoutViewsStillLoads) {
  TempDir dir("rec-no-views");
  write_recording(dir.path());
  const json written = read_json(dir.path() / kManifestFile);
  for (const json& f : written["frames"]) EXPECT_NE(f["role"], "calibration_view");
  Result<Recording> rec = Recording::open(dir.path());
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  EXPECT_TRUE(rec->manifest().frames_of("viewport", FrameRole::kCalibrationView).empty());
  EXPECT_EQ(rec->manifest().frames_of("viewport", FrameRole::kCalibration).size(), 1u);
}

TEST(Recording, WriterRefusesAViewAfterTheCalibrationFrameOrFromAFisheye) {
  TempDir dir("rec-views-writer");
  Result<RecordingWriter> w = RecordingWriter::create(dir.path(), "test");
  ASSERT_TRUE(w.ok());
  ASSERT_TRUE(w->add_camera({"view", CameraRole::kViewport, PixelFormat::kMono8, 8, 8, 30, {}}).ok());
  ASSERT_TRUE(w->add_camera({"fish", CameraRole::kFisheye, PixelFormat::kMono8, 8, 8, 30, testing::rig_positions()})
                  .ok());
  ASSERT_TRUE(w->add_frame(testing::make_frame("view", PixelFormat::kMono8, 8, 8, 0, 0, 0, 1),
                           FrameRole::kCalibrationView)
                  .ok());
  Result<std::string> fisheye = w->add_frame(testing::make_frame("fish", PixelFormat::kMono8, 8, 8, 0, 0, 100, 2),
                                             FrameRole::kCalibrationView);
  ASSERT_FALSE(fisheye.ok());
  EXPECT_THAT(fisheye.error().message, HasSubstr("frames[1].role: a fisheye camera records bracket and metering frames"));
  Result<std::string> with_position = w->add_frame(
      testing::make_frame("view", PixelFormat::kMono8, 8, 8, 1, 0, 0, 3), FrameRole::kCalibrationView, "C1");
  ASSERT_FALSE(with_position.ok());
  EXPECT_THAT(with_position.error().message,
              HasSubstr("frames[1].position: only bracket and metering frames have a capture position"));
  ASSERT_TRUE(w->add_frame(testing::make_frame("view", PixelFormat::kMono8, 8, 8, 5, 0, 0, 4), FrameRole::kCalibration)
                  .ok());
  Result<std::string> late = w->add_frame(testing::make_frame("view", PixelFormat::kMono8, 8, 8, 6, 0, 0, 5),
                                          FrameRole::kCalibrationView);
  ASSERT_FALSE(late.ok());
  EXPECT_THAT(late.error().message,
              HasSubstr("frames[2].role: camera 'view': a calibration_view frame after the calibration frame"));
  ASSERT_TRUE(w->finish().ok());
  Result<Recording> rec = Recording::open(dir.path());
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  EXPECT_EQ(rec->manifest().frames_of("view", FrameRole::kCalibrationView).size(), 1u);
}

TEST(Recording, EveryPixelFormatRoundTripsBitForBit) {
  for (const std::string& name : pixel_format_names()) {
    SCOPED_TRACE(name);
    const PixelFormat format = *parse_pixel_format(name);
    const cv::Mat image = testing::pattern_image(format, 10, 6, 7);
    Result<std::vector<std::uint8_t>> png = encode_frame_png(image, format);
    ASSERT_TRUE(png.ok()) << png.error().message;
    Result<cv::Mat> back = decode_frame_png(*png, format, 10, 6);
    ASSERT_TRUE(back.ok()) << back.error().message;
    EXPECT_TRUE(same_pixels(image, *back));
  }
  // Colour PNGs carry true colours: an rgb8 frame and the same scene as bgr8 give the
  // same file.
  cv::Mat rgb(2, 2, CV_8UC3, cv::Scalar(255, 10, 0));  // red in R, G, B order
  cv::Mat bgr(2, 2, CV_8UC3, cv::Scalar(0, 10, 255));
  EXPECT_EQ(*encode_frame_png(rgb, PixelFormat::kRgb8), *encode_frame_png(bgr, PixelFormat::kBgr8));
}

TEST(Recording, ImagesReadBackAsWritten) {
  TempDir dir("rec-images");
  RecordingSpec spec;
  spec.viewport_format = PixelFormat::kBayerGr8;
  spec.fisheye_format = PixelFormat::kBayerBg16;
  write_recording(dir.path(), spec);
  Result<Recording> rec = Recording::open(dir.path());
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  int seed = 0;
  for (const RecordedFrame& f : rec->manifest().frames) {
    Result<cv::Mat> image = rec->load_image(f);
    ASSERT_TRUE(image.ok()) << image.error().message;
    EXPECT_TRUE(same_pixels(*image, testing::pattern_image(f.pixel_format, f.width, f.height, seed++))) << f.file;
  }
}

TEST(Recording, WriterRefusesWhatTheReaderWouldReject) {
  TempDir dir("rec-writer");
  Result<RecordingWriter> w = RecordingWriter::create(dir.path(), "test");
  ASSERT_TRUE(w.ok());
  ASSERT_TRUE(w->add_camera({"fish", CameraRole::kFisheye, PixelFormat::kMono8, 8, 8, 30, testing::rig_positions()})
                  .ok());
  Status twice = w->add_camera({"fish", CameraRole::kViewport, PixelFormat::kMono8, 8, 8, 30, {}});
  ASSERT_FALSE(twice.ok());
  EXPECT_THAT(twice.error().message, HasSubstr("cameras[1].name: camera 'fish' is listed twice"));

  Frame f = testing::make_frame("fish", PixelFormat::kMono8, 8, 8, 0, 0, 1000, 1);
  ASSERT_TRUE(w->add_frame(f, FrameRole::kBracket, "C1").ok());
  f.sequence = 1;
  Result<std::string> same_exposure = w->add_frame(f, FrameRole::kBracket, "C1");
  ASSERT_FALSE(same_exposure.ok());
  EXPECT_THAT(same_exposure.error().message, HasSubstr("frames[1].exposure_us: 1000 us does not increase"));
  Result<std::string> no_position = w->add_frame(f, FrameRole::kBracket, "C3");
  ASSERT_FALSE(no_position.ok());
  EXPECT_THAT(no_position.error().message, HasSubstr("camera 'fish' has no position 'C3'"));
  EXPECT_FALSE(w->add_truth_bytes("../escape", "x", "").ok());
  ASSERT_TRUE(w->finish().ok());
  EXPECT_TRUE(Recording::open(dir.path()).ok());

  Result<RecordingWriter> again = RecordingWriter::create(dir.path(), "test");
  ASSERT_FALSE(again.ok());
  EXPECT_THAT(again.error().message, HasSubstr("exists and is not empty"));
}

// One way of breaking a valid recording, and the error the reader must give.
struct Corruption {
  std::string name;
  std::function<void(const fs::path& dir)> apply;
  std::string expected;  // a part of the message, after the recording folder
};

void edit_manifest(const fs::path& dir, const std::function<void(json&)>& edit) {
  json j = read_json(dir / kManifestFile);
  edit(j);
  write_json(dir / kManifestFile, j);
}

std::vector<Corruption> corruptions() {
  const std::string viewport0 = "frames/viewport/viewport_0000.png";
  return {
      {"missing file", [=](const fs::path& d) { fs::remove(d / viewport0); },
       "manifest.json: frames[0].file: 'frames/viewport/viewport_0000.png' is missing"},
      {"extra file", [](const fs::path& d) { write_text(d / "frames" / "stray.png", "x"); },
       "frames/stray.png: extra file, not listed in manifest.json"},
      {"frame size differs from its camera",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][1]["width"] = 32; }); },
       "manifest.json: frames[1].width: frame is 32x12, camera 'viewport' records 16x12"},
      {"frame format differs from its camera",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][2]["pixel_format"] = "mono8"; }); },
       "manifest.json: frames[2].pixel_format: is mono8, camera 'viewport' records rgb8"},
      {"image size differs from the manifest",
       [=](const fs::path& d) {
         ASSERT_TRUE(write_frame_png(d / viewport0, testing::pattern_image(PixelFormat::kRgb8, 16, 11, 0),
                                     PixelFormat::kRgb8)
                         .ok());
       },
       "viewport_0000.png: image is 16x11, 3 channel(s) of 8 bit, the manifest says 16x12 rgb8"},
      {"image format differs from the manifest",
       [=](const fs::path& d) {
         ASSERT_TRUE(write_frame_png(d / viewport0, testing::pattern_image(PixelFormat::kMono16, 16, 12, 0),
                                     PixelFormat::kMono16)
                         .ok());
       },
       "viewport_0000.png: image is 16x12, 1 channel(s) of 16 bit, the manifest says 16x12 rgb8 (3 channel(s) of 8 bit)"},
      {"non-positive exposure",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][4]["exposure_us"] = 0.0; }); },
       "manifest.json: frames[4].exposure_us: must be in (0, 1e+08] µs, is 0 (a bracket or metering frame)"},
      {"exposure beyond any sensor",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][4]["exposure_us"] = 1e300; }); },
       "manifest.json: frames[4].exposure_us: must be in (0, 1e+08] µs, is 1e+300"},
      {"gain beyond any sensor",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][1]["gain"] = 1e300; }); },
       "manifest.json: frames[1].gain: must be in (0, 10000]"},
      {"frame rate beyond any camera",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["cameras"][0]["frame_rate_hz"] = 1e300; }); },
       "manifest.json: cameras[0].frame_rate_hz: must be in (0, 1000] Hz, is 1e+300"},
      {"non-increasing exposures",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][6]["exposure_us"] = 500.0; }); },
       "manifest.json: frames[6].exposure_us: 500 us does not increase on 1000 us"},
      {"path with ..",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][0]["file"] = "frames/../../x.png"; }); },
       "manifest.json: frames[0].file: leaves the recording folder ('..')"},
      {"absolute path",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["truth"][0]["file"] = "/etc/passwd"; }); },
       "manifest.json: truth[0].file: must be a relative path with '/' separators"},
      {"listed symlink pointing out",
       [=](const fs::path& d) {
         const fs::path outside = d.parent_path() / (d.filename().string() + "-outside.png");
         fs::copy_file(d / viewport0, outside, fs::copy_options::overwrite_existing);
         fs::remove(d / viewport0);
         fs::create_symlink(outside, d / viewport0);
       },
       "manifest.json: frames[0].file: 'frames/viewport/viewport_0000.png' leaves the recording folder (symlink)"},
      {"unlisted symlink pointing out",
       [](const fs::path& d) { fs::create_directory_symlink("/tmp", d / "frames" / "elsewhere"); },
       "frames/elsewhere: symlink pointing out of the recording"},
      {"unknown manifest version", [](const fs::path& d) { edit_manifest(d, [](json& j) { j["version"] = 7; }); },
       "manifest.json: version: unknown recording version 7 (this omnilux reads version 1)"},
      {"unknown key",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][3]["exposure"] = 1.0; }); },
       "manifest.json: frames[3].exposure: unknown key"},
      {"missing key",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][3].erase("sequence"); }); },
       "manifest.json: frames[3].sequence: missing"},
      {"wrong type",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["cameras"][0]["width"] = "16"; }); },
       "manifest.json: cameras[0].width: must be an integer"},
      {"not JSON", [](const fs::path& d) { write_text(d / kManifestFile, "{\"format\": "); },
       "manifest.json: not valid JSON at byte"},
      {"truncated image",
       [=](const fs::path& d) {
         const std::string png = read_text(d / viewport0);
         write_text(d / viewport0, png.substr(0, png.size() / 2));
       },
       "viewport_0000.png: truncated PNG (no IEND chunk at the end)"},
      {"corrupt image",
       [=](const fs::path& d) {
         std::string png = read_text(d / viewport0);
         png[png.size() / 2] = static_cast<char>(png[png.size() / 2] ^ 0x5a);
         write_text(d / viewport0, png);
       },
       "viewport_0000.png: corrupt PNG (it does not decode)"},
      {"bracket frame without position",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][4].erase("position"); }); },
       "manifest.json: frames[4].position: a bracket frame needs its capture position"},
      {"unknown role",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][0]["role"] = "calibration_views"; }); },
       "manifest.json: frames[0].role: must be \"viewport\", \"calibration_view\", \"calibration\", \"bracket\" or "
       "\"metering\""},
      {"calibration view of a fisheye",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][5]["role"] = "calibration_view"; }); },
       "manifest.json: frames[5].role: a fisheye camera records bracket and metering frames"},
      {"calibration view after the calibration frame",
       [](const fs::path& d) {
         edit_manifest(d, [](json& j) {
           j["frames"][2]["role"] = "calibration";
           j["frames"][3]["role"] = "calibration_view";
         });
       },
       "manifest.json: frames[3].role: camera 'viewport': a calibration_view frame after the calibration frame"},
      {"sequence going back",
       [](const fs::path& d) { edit_manifest(d, [](json& j) { j["frames"][2]["sequence"] = 0; }); },
       "manifest.json: frames[2].sequence: 0 does not follow 1 of the same stream"},
  };
}

TEST(Recording, EachCorruptionIsRejectedWithItsMessage) {
  for (const Corruption& c : corruptions()) {
    SCOPED_TRACE(c.name);
    TempDir dir("rec-corrupt");
    write_recording(dir.path());
    ASSERT_TRUE(Recording::open(dir.path()).ok());
    c.apply(dir.path());
    Result<Recording> rec = Recording::open(dir.path());
    ASSERT_FALSE(rec.ok());
    EXPECT_EQ(rec.error().code, ErrorCode::kInvalidInput);
    EXPECT_THAT(rec.error().message, HasSubstr(c.expected));
    EXPECT_THAT(rec.error().message, HasSubstr(dir.path().string()));  // names the file
    EXPECT_EQ(rec.error().message.find('\n'), std::string::npos);      // one line
    std::error_code ec;
    fs::remove(dir.path().parent_path() / (dir.path().filename().string() + "-outside.png"), ec);
  }
}

TEST(Recording, ATimelineSplitsTheFramesIntoLightStates) {
  TempDir dir("rec-timeline");
  RecordingSpec spec;
  spec.later_states = 1;  // at viewport frame 2
  write_recording(dir.path(), spec);
  Result<Recording> rec = Recording::open(dir.path());
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  const RecordingManifest& m = rec->manifest();
  const std::vector<RecordedState> timeline = recorded_timeline(m);
  ASSERT_EQ(timeline.size(), 2u);
  EXPECT_EQ(timeline[0].index, 0);
  EXPECT_FALSE(timeline[0].at_s || timeline[0].at_frame);
  EXPECT_EQ(timeline[0].scene, "truth/states/0/scene.toml");
  EXPECT_EQ(timeline[0].first_frame, 0u);
  EXPECT_EQ(timeline[0].end_frame, 10u);  // 3 viewport, the calibration frame, 2 brackets of 3
  EXPECT_EQ(timeline[1].at_frame, 2);
  EXPECT_EQ(timeline[1].scene, state_scene_file(1));
  EXPECT_EQ(timeline[1].end_frame, m.frames.size());
  EXPECT_EQ(read_text(dir.path() / timeline[1].scene), "name = \"later\"\n");
  // State 0 is what a reader that knows no timeline sees, with the names it always had.
  const std::vector<std::size_t> first = m.frames_of("viewport", FrameRole::kViewport);
  ASSERT_EQ(first.size(), 3u);
  EXPECT_EQ(m.frames[first[0]].file, "frames/viewport/viewport_0000.png");
  const std::vector<std::size_t> later = m.frames_of("viewport", FrameRole::kViewport, "", 1);
  ASSERT_EQ(later.size(), 3u);
  EXPECT_EQ(m.frames[later[0]].file, "frames/viewport/state_1/viewport_0000.png");
  EXPECT_EQ(m.frames_of("fisheye", FrameRole::kBracket, "C2", 1).size(), 3u);
  EXPECT_TRUE(m.frames_of("viewport", FrameRole::kCalibration, "", 1).empty());
  EXPECT_TRUE(m.frames_of("viewport", FrameRole::kViewport, "", 2).empty());

  Result<RecordingManifest> again = manifest_from_json(manifest_to_json(m));
  ASSERT_TRUE(again.ok()) << again.error().message;
  EXPECT_EQ(*again, m);
}

TEST(Recording, WithoutATimelineTheRecordingIsOneStateOfEveryFrame) {
  TempDir dir("rec-one-state");
  write_recording(dir.path());
  Result<Recording> rec = Recording::open(dir.path());
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  EXPECT_FALSE(read_json(dir.path() / kManifestFile).contains("timeline"));
  const std::vector<RecordedState> timeline = recorded_timeline(rec->manifest());
  ASSERT_EQ(timeline.size(), 1u);
  EXPECT_EQ(timeline[0].end_frame, rec->manifest().frames.size());
  EXPECT_TRUE(timeline[0].scene.empty());
}

TEST(Recording, EachBadTimelineIsRejectedWithItsField) {
  const auto timeline = [](const std::function<void(json&)>& edit) {
    return [edit](const fs::path& d) { edit_manifest(d, [&](json& j) { edit(j["timeline"]); }); };
  };
  const std::vector<Corruption> bad = {
      {"states out of order", timeline([](json& t) { t[1]["state"] = 2; }),
       "manifest.json: timeline[1].state: must be 1 (states count from 0, in order)"},
      {"a time for the first state", timeline([](json& t) { t[0]["at_s"] = 1.0; }),
       "manifest.json: timeline[0].at_s: the first state is the light at the start: it has no time"},
      {"two times", timeline([](json& t) { t[1]["at_s"] = 3.0; }),
       "manifest.json: timeline[1].at_s: a later state begins at exactly one of at_s (seconds) and at_frame"},
      {"no time", timeline([](json& t) { t[1].erase("at_frame"); }),
       "manifest.json: timeline[1].at_s: a later state begins at exactly one of at_s (seconds) and at_frame"},
      {"frame 0", timeline([](json& t) { t[1]["at_frame"] = 0; }),
       "manifest.json: timeline[1].at_frame: must be after the first frame (> 0)"},
      {"a time that is not a number", timeline([](json& t) { t[1].erase("at_frame"), t[1]["at_s"] = "soon"; }),
       "manifest.json: timeline[1].at_s: must be a number"},
      {"a gap between the states", timeline([](json& t) { t[1]["frames"] = {11, 19}; }),
       "manifest.json: timeline[1].frames: must start where timeline[0]'s end, at frames[10]"},
      {"frames left over", timeline([](json& t) { t[1]["frames"] = {10, 18}; }),
       "manifest.json: timeline[1].frames: the last state's frames must end with frames[] (19 frames)"},
      {"frames not a pair", timeline([](json& t) { t[1]["frames"] = 10; }),
       "manifest.json: timeline[1].frames: must be [first, end]"},
      {"a scene not listed", timeline([](json& t) { t[1]["scene"] = "truth/other.toml"; }),
       "manifest.json: timeline[1].scene: 'truth/other.toml' is not listed in truth[]"},
      {"an unknown key", timeline([](json& t) { t[1]["when"] = "later"; }), "manifest.json: timeline[1].when: unknown key"},
      {"a calibration frame in a later state",
       timeline([](json& t) {
         t[0]["frames"] = {0, 3};
         t[1]["frames"] = {3, 19};
       }),
       "manifest.json: frames[3].role: the calibration frames belong to the first light state, not to timeline[1]"},
      {"not an array", [](const fs::path& d) { edit_manifest(d, [](json& j) { j["timeline"] = 1; }); },
       "manifest.json: timeline: must be an array"},
  };
  for (const Corruption& c : bad) {
    SCOPED_TRACE(c.name);
    TempDir dir("rec-bad-timeline");
    RecordingSpec spec;
    spec.later_states = 1;
    write_recording(dir.path(), spec);
    ASSERT_TRUE(Recording::open(dir.path()).ok());
    c.apply(dir.path());
    Result<Recording> rec = Recording::open(dir.path());
    ASSERT_FALSE(rec.ok());
    EXPECT_EQ(rec.error().code, ErrorCode::kInvalidInput);
    EXPECT_THAT(rec.error().message, HasSubstr(c.expected));
    EXPECT_THAT(rec.error().message, HasSubstr(dir.path().string()));
    EXPECT_EQ(rec.error().message.find('\n'), std::string::npos);
  }
}

TEST(Recording, WriterRefusesABadState) {
  TempDir dir("rec-bad-state");
  Result<RecordingWriter> w = RecordingWriter::create(dir.path(), "test");
  ASSERT_TRUE(w.ok());
  ASSERT_TRUE(w->add_camera({"viewport", CameraRole::kViewport, PixelFormat::kMono8, 8, 8, 30, {}}).ok());
  Status timed_first = w->begin_state(5.0, std::nullopt, "");
  ASSERT_FALSE(timed_first.ok());
  EXPECT_THAT(timed_first.error().message, HasSubstr("timeline[0].at_s: the first state is the light at the start"));
  ASSERT_TRUE(w->begin_state(std::nullopt, std::nullopt, "").ok());
  ASSERT_TRUE(w->begin_state(5.0, std::nullopt, "").ok());
  Status backwards = w->begin_state(4.0, std::nullopt, "");
  ASSERT_FALSE(backwards.ok());
  EXPECT_THAT(backwards.error().message, HasSubstr("timeline[2].at_s: must come after the previous state's"));
  Status other_clock = w->begin_state(std::nullopt, 100, "");
  ASSERT_FALSE(other_clock.ok());
  EXPECT_THAT(other_clock.error().message, HasSubstr("timeline[2].at_frame: the states are timed on one clock"));
}

TEST(Recording, MissingFolderOrManifestIsNotFound) {
  TempDir dir("rec-missing");
  EXPECT_EQ(Recording::open(dir.path()).error().code, ErrorCode::kNotFound);
  fs::create_directories(dir.path());
  Result<Recording> empty = Recording::open(dir.path());
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.error().code, ErrorCode::kNotFound);
  EXPECT_THAT(empty.error().message, HasSubstr("manifest.json: missing (not a recording)"));
}

// Truncating any file anywhere, or flipping any byte, must give a result (most often an
// error), never a crash or a hang (ctest's timeout catches hangs).
TEST(Recording, TruncatedAndFlippedFilesNeverCrashTheReader) {
  TempDir pristine("rec-fuzz-src");
  RecordingSpec spec;
  spec.viewport_frames = 1;
  spec.exposures_us = {500, 2000};
  write_recording(pristine.path(), spec);
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(pristine.path())) {
    if (e.is_regular_file()) files.push_back(fs::relative(e.path(), pristine.path()));
  }
  ASSERT_GE(files.size(), 7u);

  std::mt19937 rng(20240611);  // fixed seed: the same flips on every run
  constexpr int kFlipsPerFile = 12;
  int opened = 0;
  int rejected = 0;
  for (const fs::path& file : files) {
    const std::string original = read_text(pristine.path() / file);
    std::vector<std::string> variants;
    // size - 2: the manifest ends in a newline whose loss changes nothing.
    for (std::size_t cut : {std::size_t{0}, std::size_t{1}, original.size() / 3, original.size() / 2,
                            original.size() - 2}) {
      variants.push_back(original.substr(0, cut));
    }
    std::uniform_int_distribution<std::size_t> where(0, original.size() - 1);
    std::uniform_int_distribution<int> bit(0, 7);
    for (int i = 0; i < kFlipsPerFile; ++i) {
      std::string flipped = original;
      flipped[where(rng)] ^= static_cast<char>(1 << bit(rng));
      variants.push_back(flipped);
    }
    for (std::size_t v = 0; v < variants.size(); ++v) {
      TempDir dir("rec-fuzz");
      fs::copy(pristine.path(), dir.path(), fs::copy_options::recursive);
      write_text(dir.path() / file, variants[v]);
      Result<Recording> rec = Recording::open(dir.path());
      if (rec.ok()) {
        ++opened;
        // A variant that opens must still serve every image or say why not.
        for (const RecordedFrame& f : rec->manifest().frames) (void)rec->load_image(f);
      } else {
        ++rejected;
        EXPECT_EQ(rec.error().message.find('\n'), std::string::npos) << rec.error().message;
      }
      // A truncated file is always noticed, except the truth, which is opaque.
      if (v < 5 && file.string().rfind("truth/", 0) != 0) {
        EXPECT_FALSE(rec.ok()) << file << " truncated to " << variants[v].size() << " bytes was accepted";
      }
    }
  }
  EXPECT_GT(rejected, opened);  // the checks bite: most damage is caught
}

}  // namespace
}  // namespace omnilux
