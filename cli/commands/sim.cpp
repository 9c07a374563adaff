// omnilux sim: render a recording of the simulated lab rig, with ground truth.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>

#include <CLI/CLI.hpp>

#include "cli/cli_checks.h"
#include "cli/command.h"
#include "core/error.h"
#include "core/log.h"
#include "sim/scene_loader.h"
#include "sim/sim_recording.h"
#include "omnilux/build_config.h"

namespace omnilux {
namespace {

class SimCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app.add_option("--scene", scene_file_, "Scene file (TOML); default: the built-in lab (config/scenes/lab.toml)");
    app.add_option("--out", out_dir_, "Recording folder to write (must not exist or be empty)");
    app.add_option("--seed", seed_, "Seed of the textures, the light bake and the noise (overrides the scene's)")
        ->check(within(0, std::numeric_limits<int>::max()));
    app.add_option("--size", size_, "Scale of both cameras' image sizes (0.25: a quarter per side; the field of "
                                    "view and the poses stay)")
        ->check(within({0, 4, "", true}));
    app.add_option("--frames", frames_, "Background viewport frames (overrides the scene's)")
        ->check(within(1, kMaxSceneFrames));
    app.add_flag("--print-scene", print_scene_, "Print the effective scene (defaults filled in) as TOML and exit");
    app.add_flag("--reference", reference_, "Print the reference of every scene key (Markdown) and exit");
    app.footer(
        "Writes manifest.json, frames/ (a calibration frame, background viewport frames, a fisheye bracket at each "
        "capture position) and truth/ (see docs/usage.md, \"Recordings\"); a scene with [[events]] also records "
        "every later state of its light, its truth scene in truth/states/<i>/scene.toml. Exit status: 0 written, 2 "
        "bad scene or usage, 1 failure while rendering or writing.");
  }

  int run() override {
    if (reference_) {
      std::cout << scene_reference_markdown();
      return 0;
    }
    std::string source_name = kBuiltinLabSceneName;
    std::string source_text(builtin_lab_scene_text());
    if (!scene_file_.empty()) {
      std::ifstream in(scene_file_, std::ios::binary);
      if (!in) {
        std::fprintf(stderr, "omnilux sim: %s: cannot read the scene file\n", scene_file_.c_str());
        return 2;
      }
      std::ostringstream text;
      text << in.rdbuf();
      source_name = scene_file_;
      source_text = text.str();
    }
    SceneLoad load = parse_scene(source_text, source_name);
    if (!load.ok()) {
      std::cerr << load.report();
      return 2;
    }
    SceneOptions scene = std::move(*load.scene);
    if (seed_) scene.seed = *seed_;
    if (frames_) scene.frames = *frames_;
    if (size_) scene = scaled_scene(std::move(scene), *size_);
    if (const Problems problems = scene.validate(); !problems.empty()) {
      for (const Problem& p : problems) std::fprintf(stderr, "omnilux sim: %s: %s\n", p.field.c_str(), p.message.c_str());
      return 2;
    }
    if (print_scene_) {
      std::cout << scene_to_toml(scene);
      return 0;
    }
    if (out_dir_.empty()) {
      std::fprintf(stderr, "omnilux sim: --out DIR is required (see --help)\n");
      return 2;
    }

    auto log = module_logger("sim");
    const auto t0 = std::chrono::steady_clock::now();
    const SimRig rig(scene);
    SimRecordingOptions options;
    options.created_by = "omnilux sim " OMNILUX_VERSION;
    options.source = {{"scene_file", source_name}};
    if (size_) options.source["size"] = *size_;
    options.extra_truth.push_back({"scene.toml", scene_to_toml(scene), "the effective scene (defaults filled in)"});
    options.scene_toml = scene_to_toml;
    options.extra_truth.push_back({"scene_source.toml", source_text, "the scene file as read"});
    Result<RecordingManifest> written = write_sim_recording(rig, out_dir_, options);
    if (!written) {
      std::fprintf(stderr, "omnilux sim: %s\n", written.error().message.c_str());
      return exit_status(written.error().code);
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    log->info("wrote {} frames and {} truth files to {} in {:.1f} s", written->frames.size(), written->truth.size(),
              out_dir_, seconds);
    return 0;
  }

 private:
  std::string scene_file_;
  std::string out_dir_;
  std::optional<int> seed_;
  std::optional<double> size_;
  std::optional<int> frames_;
  bool print_scene_ = false;
  bool reference_ = false;
};

}  // namespace

std::unique_ptr<Command> make_sim_command() { return std::make_unique<SimCommand>(); }

}  // namespace omnilux
