// What the benchmarks on the simulated rig share: their virtual test objects and the
// replay rig of a simulated recording, configured as a lab would configure the daemon.
#pragma once

#include <filesystem>
#include <vector>

#include "config/rig_config.h"
#include "render/object_options.h"
#include "sim/scene_options.h"

namespace omnilux::bench {

// Three of the paper's test objects near the board's centre: a matte sphere, a shiny
// metal sphere and a rough metal dodecahedron (all matte with `all_matte`).
std::vector<ObjectOptions> paper_test_objects(bool all_matte = false);

// The two objects of config/examples/lab-replay.toml: a shiny sphere and a matte cube.
std::vector<ObjectOptions> lab_test_objects();

// A replay rig for a recording of `scene` in `recording`: its cameras as the simulator
// named and sized them, the fisheye's positions and bracket, the board, the floor as the
// map's ground, the table's top as the render's table extent, and `objects`.
RigConfig replay_rig(const SceneOptions& scene, const std::filesystem::path& recording,
                     const std::filesystem::path& state_dir, std::vector<ObjectOptions> objects);

}  // namespace omnilux::bench
