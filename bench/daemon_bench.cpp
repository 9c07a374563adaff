// omnilux bench daemon: the whole daemon on a replayed simulated rig — the live
// latency from a frame's arrival to its composite at the viewport's 30 fps, and the wall
// time of a rebuild (calibration kept, HDR merge, stereo map, layers).
//
// The rig is a recording of the scene (the default lab, 1280 × 960 viewport, 1024²
// fisheye) rendered by the simulator into a temporary folder, replayed at its recorded
// rate, with the lab's two test objects on the table. Rows:
//   rebuild           wall time of each map build (the first also calibrates)
//   live-composite    latency p50 (time_ms) and p99 with the map's layers applied
//   live-composite-rebuilding  the same while a rebuild runs beside it
//   live-passthrough  the same daemon without a map: frames shown as they come (the peer:
//                     what conversion, queueing and the sinks cost without compositing)
#include <chrono>
#include <filesystem>
#include <thread>
#include <unistd.h>

#include "bench/bench_rig.h"
#include "bench/stages.h"
#include "config/scene_loader.h"
#include "core/error.h"
#include "daemon/runtime/daemon.h"
#include "daemon/runtime/sato_pipeline.h"
#include "sim/sim_recording.h"
#include "sim/sim_rig.h"

namespace omnilux::bench {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

// The viewport camera's frame rate the latency is measured at.
constexpr double kLiveFps = 30;

void check(const Status& s) {
  if (!s.ok()) throw Error(s.error().code, "bench daemon: " + s.error().message);
}

// Runs the daemon for `seconds` of live frames and returns the compositor's status;
// with `rebuilding`, a start-up rebuild runs beside the live frames all that time.
LiveCompositorStatus run_live(const RigConfig& config, bool load_state, double seconds, bool rebuilding = false) {
  RuntimeOptions runtime;
  runtime.startup_rebuild = rebuilding;
  runtime.load_state = load_state;
  RuntimeDependencies dependencies;
  dependencies.make_pipeline = make_sato_pipeline;
  Daemon daemon(config, runtime, dependencies);
  check(daemon.start());
  if (load_state && !daemon.maps().current()) throw Error(ErrorCode::kRuntime, "bench daemon: the saved map did not load");
  // Opening a recording reads it whole: time from the first composite on.
  const auto first_by = std::chrono::steady_clock::now() + 120s;
  while (daemon.compositor().status().composites == 0) {
    if (std::chrono::steady_clock::now() > first_by) throw Error(ErrorCode::kRuntime, "bench daemon: no frame composited");
    std::this_thread::sleep_for(20ms);
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  const LiveCompositorStatus status = daemon.compositor().status();
  if (rebuilding && !daemon.builder_status().running) {
    throw Error(ErrorCode::kRuntime, "bench daemon: the rebuild ended before the live frames were measured");
  }
  daemon.stop();
  return status;
}

Row live_row(const char* method, const RigConfig& config, const LiveCompositorStatus& s) {
  const CameraOptions& viewport = config.cameras.front();
  return {method,
          {{"width", viewport.width}, {"height", viewport.height}, {"fps", kLiveFps}},
          1000 * s.latency.p50_s,
          {{"latency_p99_ms", 1000 * s.latency.p99_s},
           {"latency_max_ms", 1000 * s.latency.max_s},
           {"fps", s.latency.fps},
           {"composites", s.composites},
           {"with_layers", s.with_layers},
           {"dropped", s.input_dropped}}};
}

}  // namespace

Report run_daemon_bench(const Options& options) {
  Report report("daemon");
  report.set_plot_error("latency_p99_ms");
  SceneOptions scene = options.scene_file.empty() ? builtin_lab_scene() : load_scene(options.scene_file).value();
  const int rebuilds = options.repeats > 0 ? options.repeats : (options.quick ? 1 : 3);
  const double live_seconds = options.quick ? 3 : 10;

  const fs::path work = fs::temp_directory_path() / ("omnilux-bench-daemon-" + std::to_string(::getpid()));
  fs::remove_all(work);
  const SimRig rig(scene);
  const Result<RecordingManifest> written = write_sim_recording(rig, work / "recording", SimRecordingOptions{});
  if (!written.ok()) throw Error(written.error().code, "bench daemon: " + written.error().message);
  RigConfig config = replay_rig(scene, work / "recording", work / "state", lab_test_objects());
  config.cameras.front().frame_rate_hz = kLiveFps;
  const nlohmann::json size_params = {{"viewport", std::to_string(scene.viewport.width) + "x" +
                                                       std::to_string(scene.viewport.height)},
                                      {"fisheye", std::to_string(scene.fisheye.width) + "x" +
                                                      std::to_string(scene.fisheye.height)},
                                      {"objects", config.objects.size()}};

  // Rebuilds: the start-up build, then requested ones; the state of the last is saved.
  {
    RuntimeOptions runtime;
    runtime.load_state = false;
    RuntimeDependencies dependencies;
    dependencies.make_pipeline = make_sato_pipeline;
    Daemon daemon(config, runtime, dependencies);
    check(daemon.start());
    std::uint64_t done = 0;
    for (int k = 0; k < rebuilds; ++k) {
      if (k > 0) daemon.request_rebuild();
      MapBuilderStatus b;
      do {
        std::this_thread::sleep_for(50ms);
        b = daemon.builder_status();
      } while (b.builds_ok + b.builds_failed == done || b.running);
      done = b.builds_ok + b.builds_failed;
      if (!b.last || !b.last->ok) {
        throw Error(ErrorCode::kRuntime, "bench daemon: the build failed: " + (b.last ? b.last->error : ""));
      }
      nlohmann::json params = size_params;
      params["build"] = k;
      params["calibrated"] = k == 0;
      report.add({"rebuild", params, 1000 * b.last->duration_s, {{"stage_ms", b.last->summary.value("stage_ms", nlohmann::json())}}});
      // The state is saved after the map is published; the live rows load it.
      const auto saved_by = std::chrono::steady_clock::now() + 30s;
      while (daemon.builder_status().last->saved_generation == 0 && std::chrono::steady_clock::now() < saved_by) {
        std::this_thread::sleep_for(20ms);
      }
    }
    daemon.stop();
  }

  report.add(live_row("live-composite", config, run_live(config, true, live_seconds)));
  report.add(live_row("live-composite-rebuilding", config, run_live(config, true, live_seconds, true)));
  report.add(live_row("live-passthrough", config, run_live(config, false, live_seconds)));
  fs::remove_all(work);
  return report;
}

}  // namespace omnilux::bench
