// The bad-input suite: what a hostile or careless user hands the binary, one case per
// input, each run as a child process so that a crash is a failed case, not a dead suite.
// Every case names its class: exit 2 with a one-line reason that names the file (or the
// option) and the field, exit 1 for a failure at run time, or exit 0 with a warning for
// a legal input that is often a slip. None may crash, hang, or print a library's own
// exception text.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <regex>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "tests/daemon/child_process.h"
#include "tests/daemon/runtime_fakes.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

// Every case is refused before any real work; a minute is a hang even on a busy machine.
constexpr auto kCaseTimeout = 60s;

enum class Outcome {
  kBadInput,  // exit 2: the input is wrong, and the message says where
  kRunTime,   // exit 1: the input was fine, running failed
  kWarned,    // exit 0: a legal input that is often a slip, and a warning says where
};

int exit_status_of(Outcome outcome) {
  switch (outcome) {
    case Outcome::kBadInput: return 2;
    case Outcome::kRunTime: return 1;
    case Outcome::kWarned: return 0;
  }
  return -1;
}

struct BadInputCase {
  std::string name;   // test name: kind_what
  std::string kind;   // config, scene, cli, bracket, recording, json
  Outcome outcome = Outcome::kBadInput;
  // The arguments after the binary; `work` is the case's own folder, already holding a
  // base config (rig.toml), a small recording (recording/) and whatever `prepare` made.
  std::function<std::vector<std::string>(const fs::path& work)> args;
  std::function<void(const fs::path& work)> prepare;
  // Substrings the one line of the reason must hold (the file or option, the field).
  std::vector<std::string> mentions;
};

// A library's words that must never reach the user on their own.
const std::vector<std::string>& raw_library_texts() {
  static const std::vector<std::string> texts = {"json.exception", "std::bad_alloc", "vector::reserve",
                                                 "terminate called", "Insufficient memory", "Assertion",
                                                 "not in range 0.000000"};
  return texts;
}

// The binary under test: the build's, or another one (an installed package's) named by
// OMNILUX_BINARY.
std::string binary() {
  const char* other = std::getenv("OMNILUX_BINARY");
  return other && *other ? other : OMNILUX_BINARY;
}

std::string base_config(const fs::path& work) {
  const std::string recording = (work / "recording").string();
  return "[daemon]\nstate_dir = \"" + (work / "state").string() +
         "\"\nhttp_listen = \"\"\n\n"
         "[[cameras]]\nname = \"viewport\"\nrole = \"viewport\"\ndriver = \"replay\"\ndevice = \"" +
         recording + "\"\nwidth = 64\nheight = 48\n[cameras.replay]\nloop = true\n\n" +
         "[[cameras]]\nname = \"fisheye\"\nrole = \"fisheye\"\ndriver = \"replay\"\ndevice = \"" + recording +
         "\"\nwidth = 32\nheight = 32\nexposures_us = [1000.0, 4000.0]\n"
         "[[cameras.positions]]\ntag = \"C1\"\nposition_m = [-0.25, 0.3, 0.05]\n"
         "[[cameras.positions]]\ntag = \"C2\"\nposition_m = [0.25, 0.3, 0.05]\n\n"
         "[[objects]]\nname = \"ball\"\nprimitive = \"sphere\"\nposition_m = [0.0, 0.0, 0.04]\nscale_m = 0.04\n\n"
         "[[outputs]]\nkind = \"files\"\ndir = \"" +
         (work / "out").string() + "\"\n";
}

void replace_in(const fs::path& file, const std::string& from, const std::string& to) {
  std::ifstream in(file);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto at = text.find(from);
  ASSERT_NE(at, std::string::npos) << from << " not in " << file;
  text.replace(at, from.size(), to);
  std::ofstream(file, std::ios::trunc) << text;
}

void append_to(const fs::path& file, const std::string& text) { std::ofstream(file, std::ios::app) << text; }

// A config case: the base config changed by `from` -> `to` (or with `extra` appended),
// checked by check-config.
BadInputCase config_case(std::string name, std::string from, std::string to, std::vector<std::string> mentions) {
  BadInputCase c;
  c.name = "config_" + name;
  c.kind = "config";
  c.prepare = [from, to](const fs::path& work) {
    if (from.empty()) append_to(work / "rig.toml", to);
    else replace_in(work / "rig.toml", from, to);
  };
  c.args = [](const fs::path& work) { return std::vector<std::string>{"check-config", (work / "rig.toml").string()}; };
  mentions.insert(mentions.begin(), "rig.toml");
  c.mentions = std::move(mentions);
  return c;
}

// The same config fault, met by `run` (which validates before it opens a camera).
BadInputCase run_case(std::string name, std::string from, std::string to, std::vector<std::string> mentions) {
  BadInputCase c = config_case(std::move(name), std::move(from), std::move(to), std::move(mentions));
  c.name = "run_" + c.name.substr(std::string("config_").size());
  c.args = [](const fs::path& work) {
    return std::vector<std::string>{"run", "--config", (work / "rig.toml").string(), "--frames", "3"};
  };
  return c;
}

BadInputCase cli_case(std::string name, std::vector<std::string> args, std::vector<std::string> mentions) {
  BadInputCase c;
  c.name = "cli_" + name;
  c.kind = "cli";
  c.args = [args](const fs::path& work) {
    std::vector<std::string> out;
    for (const std::string& a : args) out.push_back(std::regex_replace(a, std::regex("WORK"), work.string()));
    return out;
  };
  c.mentions = std::move(mentions);
  return c;
}

// A scene file case: the default lab with one key changed, rendered by `sim` (which
// validates the scene before it renders anything).
BadInputCase scene_case(std::string name, std::string toml, std::vector<std::string> mentions) {
  BadInputCase c;
  c.name = "scene_" + name;
  c.kind = "scene";
  c.prepare = [toml](const fs::path& work) { std::ofstream(work / "scene.toml") << toml; };
  c.args = [](const fs::path& work) {
    return std::vector<std::string>{"sim", "--scene", (work / "scene.toml").string(), "--out",
                                    (work / "sim-out").string()};
  };
  mentions.insert(mentions.begin(), "scene.toml");
  c.mentions = std::move(mentions);
  return c;
}

// A plain bracket folder (images and exposures.txt) for `hdr`.
BadInputCase bracket_case(std::string name, std::string exposures, std::vector<std::string> mentions) {
  BadInputCase c;
  c.name = "bracket_" + name;
  c.kind = "bracket";
  c.prepare = [exposures](const fs::path& work) {
    fs::create_directories(work / "bracket");
    for (int i = 0; i < 3; ++i) {
      const cv::Mat image(16, 16, CV_8UC3, cv::Scalar::all(40 + 60 * i));
      cv::imwrite((work / "bracket" / ("f" + std::to_string(i) + ".png")).string(), image);
    }
    std::ofstream(work / "bracket" / "exposures.txt") << exposures;
  };
  c.args = [](const fs::path& work) {
    return std::vector<std::string>{"hdr", "--bracket", (work / "bracket").string(), "--out",
                                    (work / "fev.exr").string(), "--linear"};
  };
  c.mentions = std::move(mentions);
  return c;
}

// A file case: `prepare` breaks an input file; the command reads it.
BadInputCase file_case(std::string name, std::string kind, std::function<void(const fs::path&)> prepare,
                       std::vector<std::string> args, std::vector<std::string> mentions) {
  BadInputCase c = cli_case(std::move(name), std::move(args), std::move(mentions));
  c.name = kind + "_" + c.name.substr(std::string("cli_").size());
  c.kind = std::move(kind);
  c.prepare = std::move(prepare);
  return c;
}

void write_file(const fs::path& file, const std::string& text) {
  fs::create_directories(file.parent_path());
  std::ofstream(file, std::ios::binary | std::ios::trunc) << text;
}

std::vector<BadInputCase> all_cases() {
  std::vector<BadInputCase> cases;
  const std::string ball = "position_m = [0.0, 0.0, 0.04]";
  const std::string c2 = "position_m = [0.25, 0.3, 0.05]";
  // Numbers that reached Embree, the thread pool or OpenCV unchecked.
  cases.push_back(config_case("object_at_1e300", ball, "position_m = [1e300, 0.0, 0.04]", {"objects[0].position_m[0]"}));
  cases.push_back(config_case("object_at_nan", ball, "position_m = [nan, 0.0, 0.04]", {"objects[0].position_m", "finite"}));
  cases.push_back(config_case("object_at_inf", ball, "position_m = [0.0, inf, 0.04]", {"objects[0].position_m", "finite"}));
  cases.push_back(config_case("render_threads_100000", "", "\n[render]\nthreads = 100000\n", {"render.threads"}));
  cases.push_back(config_case("render_threads_int_max", "", "\n[render]\nthreads = 2147483647\n", {"render.threads"}));
  cases.push_back(config_case("c2_equals_c1", c2, "position_m = [-0.25, 0.3, 0.05]", {"cameras[1].positions[1].position_m", "baseline"}));
  cases.push_back(config_case("c2_at_1e300", c2, "position_m = [1e300, 0.3, 0.05]", {"cameras[1].positions[1].position_m[0]"}));
  cases.push_back(config_case("viewport_100000_square", "width = 64\nheight = 48", "width = 100000\nheight = 100000", {"cameras[0].width"}));
  cases.push_back(config_case("fault_delay_1e300", "[cameras.replay]", "[cameras.faults]\ndelay_frame = 3\ndelay_ms = 1e300\n[cameras.replay]", {"cameras[0].faults.delay_ms"}));
  cases.push_back(config_case("exposure_inf", "exposures_us = [1000.0, 4000.0]", "exposures_us = [1000.0, inf]", {"cameras[1].exposures_us", "finite"}));
  cases.push_back(config_case("exposure_1e300", "exposures_us = [1000.0, 4000.0]", "exposures_us = [1000.0, 1e300]", {"cameras[1].exposures_us[1]"}));
  cases.push_back(config_case("table_extent_1e300", "", "\n[render]\ntable_extent_m = [-1e300, -0.3, 0.8, 0.6]\n", {"render.table_extent_m[0]"}));
  cases.push_back(config_case("frame_rate_1e300", "width = 64\nheight = 48", "width = 64\nheight = 48\nframe_rate_hz = 1e300", {"cameras[0].frame_rate_hz"}));
  cases.push_back(config_case("object_scale_1e300", "scale_m = 0.04", "scale_m = 1e300", {"objects[0].scale_m"}));
  cases.push_back(config_case("rebuild_interval_1e300", "", "\n[map]\nrebuild_interval_s = 1e300\n", {"map.rebuild_interval_s"}));
  // What a rebuild reads, checked by check-config as `run` checks it.
  {
    BadInputCase c = config_case("files_dir_is_a_file", "", "", {"outputs[0].dir", "not a folder"});
    c.prepare = [](const fs::path& work) { std::ofstream(work / "out") << "a file, not a folder\n"; };
    cases.push_back(c);
  }
  cases.push_back(config_case("mesh_file_missing", "primitive = \"sphere\"", "primitive = \"mesh\"\nmesh_file = \"no-such.obj\"",
                              {"no-such.obj", "not found"}));
  cases.push_back(config_case("second_fisheye_other_lens", "[[cameras.positions]]\ntag = \"C2\"",
                              "[[cameras]]\nname = \"fisheye2\"\nrole = \"fisheye\"\ndriver = \"v4l2\"\n"
                              "device = \"/dev/video9\"\nwidth = 48\nheight = 48\nexposures_us = [1000.0, 4000.0]\n"
                              "[[cameras.positions]]\ntag = \"C2\"",
                              {"cameras.fisheye2", "lens"}));
  cases.push_back(config_case("intrinsics_file_missing", "role = \"viewport\"", "role = \"viewport\"\nintrinsics_file = \"no-such.json\"",
                              {"no-such.json"}));
  // The same faults at `run`, which must refuse them before any rebuild can abort.
  cases.push_back(run_case("object_at_1e300", ball, "position_m = [1e300, 0.0, 0.04]", {"objects[0].position_m[0]"}));
  cases.push_back(run_case("render_threads_100000", "", "\n[render]\nthreads = 100000\n", {"render.threads"}));
  // Faults only `run` sees: the folder and the recording.
  {
    BadInputCase c = run_case("files_dir_is_a_file", "", "", {"outputs[0].dir", "not a folder"});
    c.prepare = [](const fs::path& work) { std::ofstream(work / "out") << "a file, not a folder\n"; };
    c.mentions = {"outputs[0].dir", "not a folder"};
    cases.push_back(c);
  }
  cases.push_back(run_case("replay_size_not_recorded", "width = 64\nheight = 48", "width = 640\nheight = 480", {"recorded at 64 x 48", "640 x 480"}));
  cases.back().mentions = {"recorded at 64 x 48", "640 x 480"};

  // Options of the subcommands.
  for (const char* at : {"nan,0,0.1", "inf,0,0.1", "1e300,0,0.1", "1e20,0,0.1"}) {
    std::string name = std::string("probe_at_") + at;
    name = std::regex_replace(name.substr(0, name.find(',')), std::regex("[^A-Za-z0-9_]"), "_");
    cases.push_back(cli_case(name, {"probe", "--map", "WORK/no-map", "--at", at, "--out", "WORK/p.exr"}, {"--at"}));
  }
  for (const char* scale : {"-1", "nan", "1e300"}) {
    cases.push_back(cli_case(std::string("photometric_scale_") + (scale[0] == '-' ? "negative" : scale),
                             {"composite", "--recording", "WORK/recording", "--map", "WORK/no-map", "--config",
                              "WORK/rig.toml", "--out", "WORK/c.png", "--photometric-scale", scale},
                             {"--photometric-scale"}));
  }
  for (const char* gamma : {"inf", "nan", "-2", "1e300"}) {
    cases.push_back(cli_case(std::string("composite_response_") + (gamma[0] == '-' ? "negative" : gamma),
                             {"composite", "--map", "WORK/no-map", "--config", "WORK/rig.toml", "--out", "WORK/c.png",
                              "--response", gamma},
                             {"--response", "gamma"}));
  }
  cases.push_back(cli_case("sim_frames_0", {"sim", "--frames", "0", "--out", "WORK/sim"}, {"--frames", "[1, 10000]"}));
  cases.push_back(cli_case("sim_size_0", {"sim", "--size", "0", "--out", "WORK/sim"}, {"--size"}));
  cases.push_back(cli_case("calibrate_board_100000", {"calibrate", "--image", "WORK/blank.png", "--board", "100000x100000:0.025", "--out", "WORK/v.json"}, {"board.rows"}));
  cases.back().prepare = [](const fs::path& work) {
    cv::imwrite((work / "blank.png").string(), cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(128)));
  };
  cases.push_back(cli_case("record_frames_negative", {"record", "--config", "WORK/rig.toml", "--out", "WORK/rec", "--viewport-frames", "-1"}, {"--viewport-frames"}));

  // Scene files: the lab with one value out of its world.
  const std::string lamp_at = "[[lamps]]\nname = \"strip\"\nsize_m = [1.2, 0.025]\ncenter_m = ";
  const std::string lamp = lamp_at + "[0.0, 0.5, 2.2]\nradiance = ";
  cases.push_back(scene_case("lamp_radiance_1e300", lamp + "[1e300, 1e300, 1e300]\n", {"lamps[0].radiance[0]"}));
  cases.push_back(scene_case("room_1e6_m_wide", "[room]\nsize_m = [1e6, 5.0, 3.0]\n", {"room.size_m[0]"}));
  cases.push_back(scene_case("room_fine_texels", "[room]\nmin_m = [-400.0, -1.9, -0.72]\nsize_m = [800.0, 5.0, 3.0]\n", {"lighting.texel_m"}));
  cases.push_back(scene_case("fisheye_distortion_folds", "[fisheye]\ndistortion = [-0.35]\n", {"fisheye.distortion", "folds"}));
  cases.push_back(scene_case("lamp_at_nan", lamp_at + "[nan, 0.5, 2.2]\nradiance = [5.0, 5.0, 5.0]\n",
                             {"lamps[0].center_m", "finite"}));
  cases.push_back(scene_case("event_scale_1e300",
                             lamp + "[5.0, 5.0, 5.0]\n[[events]]\nat_s = 5.0\ntarget = \"strip\"\nscale = 1e300\n",
                             {"events[0].scale"}));

  // Recordings: the manifest, a frame, the truth the lens is read from.
  const std::vector<std::string> map_args = {"map", "--recording", "WORK/recording", "--out", "WORK/map"};
  cases.push_back(file_case("manifest_truncated", "recording",
                            [](const fs::path& w) {
                              const fs::path m = w / "recording" / "manifest.json";
                              fs::resize_file(m, fs::file_size(m) / 2);
                            },
                            map_args, {"manifest.json"}));
  cases.push_back(file_case("manifest_exposure_1e300", "recording",
                            [](const fs::path& w) {
                              replace_in(w / "recording" / "manifest.json", "\"exposure_us\": 1000.0", "\"exposure_us\": 1e300");
                            },
                            map_args, {"manifest.json", "exposure_us"}));
  cases.push_back(file_case("manifest_width_a_string", "recording",
                            [](const fs::path& w) { replace_in(w / "recording" / "manifest.json", "\"width\": 32", "\"width\": \"32\""); },
                            map_args, {"manifest.json", "width"}));
  cases.push_back(file_case("frame_garbage", "recording",
                            [](const fs::path& w) {
                              for (const auto& e : fs::recursive_directory_iterator(w / "recording" / "frames")) {
                                if (e.path().extension() == ".png" && e.path().string().find("fisheye") != std::string::npos) {
                                  write_file(e.path(), "not a PNG at all");
                                }
                              }
                            },
                            map_args, {".png"}));
  cases.push_back(file_case("truth_lens_a_string", "recording",
                            [](const fs::path& w) {
                              write_file(w / "recording" / "truth" / "truth.json", R"({"version": 1, "fisheye": "a lens"})");
                              replace_in(w / "recording" / "manifest.json", "\"truth\": []",
                                         R"("truth": [{"description": "the lens", "file": "truth/truth.json"}])");
                            },
                            map_args, {"truth.json", "fisheye"}));
  // JSON and text files given to the commands.
  cases.push_back(file_case("map_version_a_string", "json",
                            [](const fs::path& w) { write_file(w / "map" / "map.json", R"({"version": "one"})"); },
                            {"probe", "--map", "WORK/map", "--at", "0,0,0.1", "--out", "WORK/p.exr"},
                            {"map.json", "version"}));
  cases.push_back(file_case("response_format_a_number", "json",
                            [](const fs::path& w) {
                              write_file(w / "response.json", R"({"format": 5})");
                              fs::create_directories(w / "bracket");
                              for (int i = 0; i < 2; ++i) {
                                cv::imwrite((w / "bracket" / ("f" + std::to_string(i) + ".png")).string(),
                                            cv::Mat(16, 16, CV_8UC3, cv::Scalar::all(60 + 80 * i)));
                              }
                              write_file(w / "bracket" / "exposures.txt", "f0.png 0.001\nf1.png 0.004\n");
                            },
                            {"hdr", "--bracket", "WORK/bracket", "--out", "WORK/fev.exr", "--response", "WORK/response.json"},
                            {"response.json", "format"}));
  cases.push_back(file_case("willson_points_garbage", "points",
                            [](const fs::path& w) { write_file(w / "points.txt", "1 2 3 four 5\n"); },
                            {"calibrate", "--points", "WORK/points.txt", "--sensor", "ncx=576,nfx=576,dx=0.023,dy=0.023",
                             "--out", "WORK/v.json"},
                            {"points.txt:1"}));
  cases.push_back(file_case("object_mesh_garbage", "mesh",
                            [](const fs::path& w) {
                              write_file(w / "garbage.ply", "ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n");
                              replace_in(w / "rig.toml", "primitive = \"sphere\"",
                                         "primitive = \"mesh\"\nmesh_file = \"" + (w / "garbage.ply").string() + "\"");
                            },
                            {"run", "--config", "WORK/rig.toml", "--frames", "3"}, {"garbage.ply"}));

  // Plain brackets.
  cases.push_back(bracket_case("file_listed_twice", "f0.png 0.001\nf0.png 0.004\nf2.png 0.016\n", {"exposures.txt:2", "listed twice"}));
  cases.push_back(bracket_case("same_exposure_twice", "f0.png 0.001\nf1.png 0.001\nf2.png 0.016\n",
                               {"bracket", "f0.png and f1.png", "same exposure"}));
  cases.back().outcome = Outcome::kWarned;
  cases.push_back(bracket_case("exposure_nan", "f0.png nan\nf1.png 0.004\n", {"exposures.txt:1"}));
  cases.push_back(bracket_case("exposure_negative", "f0.png -1\nf1.png 0.004\n", {"exposures.txt:1"}));
  return cases;
}

// gtest prints a failing parameter: its name, not its bytes.
void PrintTo(const BadInputCase& c, std::ostream* out) { *out << c.name; }

class BadInput : public ::testing::TestWithParam<BadInputCase> {
 protected:
  void SetUp() override {
    work_ = fs::temp_directory_path() / ("omnilux-bad-input-" + std::to_string(::getpid()) + "-" + GetParam().name);
    fs::remove_all(work_);
    fs::create_directories(work_);
    testing::write_test_recording(work_ / "recording");
    std::ofstream(work_ / "rig.toml") << base_config(work_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(work_);
  }
  fs::path work_;
};

TEST_P(BadInput, IsAnsweredAsItsClassNamingTheFileAndField) {
  const BadInputCase& c = GetParam();
  if (c.prepare) c.prepare(work_);
  ASSERT_FALSE(HasFailure());
  std::vector<std::string> args = c.args(work_);
  args.insert(args.begin(), binary());
  testing::Process process(args, work_ / "output.log");
  ASSERT_TRUE(process.ok());
  const std::optional<int> status = process.wait_exit(kCaseTimeout);
  const std::string output = testing::read_all(work_ / "output.log");
  ASSERT_TRUE(status.has_value()) << c.name << " did not exit within the timeout:\n" << output;
  EXPECT_EQ(*status, exit_status_of(c.outcome)) << output;
  // One line holds every mention: the reason, with its file and field.
  bool one_line = false;
  std::istringstream lines(output);
  for (std::string line; std::getline(lines, line);) {
    bool all = true;
    for (const std::string& m : c.mentions) all = all && line.find(m) != std::string::npos;
    one_line = one_line || all;
  }
  EXPECT_TRUE(one_line) << "no line names all of the expected words; output:\n" << output;
  for (const std::string& raw : raw_library_texts()) {
    EXPECT_EQ(output.find(raw), std::string::npos) << "library text '" << raw << "' reached the user:\n" << output;
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, BadInput, ::testing::ValuesIn(all_cases()),
                         [](const ::testing::TestParamInfo<BadInputCase>& info) { return info.param.name; });

}  // namespace
}  // namespace omnilux
