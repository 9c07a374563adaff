// The benchmark stages, one function each in bench/<stage>_bench.cpp.
#pragma once

#include "bench/bench.h"

namespace omnilux::bench {

// Single-view Tsai calibration against OpenCV's calibrateCamera (bench/calib_bench.cpp).
Report run_calib_bench(const Options& options);
// Time per shutter bracket through the Aravis backend on Aravis's fake cameras.
Report run_capture_bench(const Options& options);
// bench/composite_bench.cpp: the live compositor against memcpy.
Report run_composite_bench(const Options& options);
Report run_daemon_bench(const Options& options);
// Response recovery and HDR merge against OpenCV's photo module (bench/hdr_bench.cpp).
Report run_hdr_bench(const Options& options);
// The radiance-map build per stage, with its accuracy on a synthetic room.
Report run_map_bench(const Options& options);
// bench/render_bench.cpp: irradiance, shading and shadows by method against a converged dome.
Report run_render_bench(const Options& options);
// bench/scenes_bench.cpp: every scene file through the daemon's pipeline, against its truth.
Report run_scenes_bench(const Options& options);

// bench/sim_bench.cpp: the simulator per camera kind, supersampling against a reference.
Report run_sim_bench(const Options& options);

}  // namespace omnilux::bench
