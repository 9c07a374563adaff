#include "bench/stages.h"

#include "omnilux/build_config.h"

namespace omnilux::bench {

const std::vector<Stage>& stages() {
  static const std::vector<Stage> table = {
      {"calib", "Single-view coplanar calibration: Tsai against OpenCV calibrateCamera (fixed and free principal point)",
       run_calib_bench},
#if OMNILUX_WITH_ARAVIS
      {"capture", "time per shutter bracket through Aravis's fake cameras, with packet loss", run_capture_bench},
#endif
      {"composite", "live compositor per frame against memcpy, 1280x960 and 1920x1080", run_composite_bench},
      {"daemon", "The daemon on a replayed sim rig: live latency p50/p99 at 30 fps with and without the map, with 50 slow HTTP clients, with two web consoles open, /status time, rebuild wall time, a change of light",
       run_daemon_bench},
      {"hdr", "Response recovery and HDR merge against OpenCV's CalibrateDebevec/MergeDebevec and Robertson",
       run_hdr_bench},
      {"map", "Radiance map build: time per stage, match precision/recall, lamp-corner, room-size and table-irradiance errors", run_map_bench},
      {"render", "Irradiance, shading and table shadows per method (uniform dome, importance, distant-env, sh9, budget) against a nu=64 dome", run_render_bench},
      {"scenes", "The hard-case matrix: every scene file through the daemon's pipeline (capture, calibration, merge, "
                 "map, link, layers) against its truth, with each stage's time",
       run_scenes_bench},
      {"sim", "Simulated rig: render time per frame for each camera kind, supersampling against a reference", run_sim_bench},
  };
  return table;
}

}  // namespace omnilux::bench
