// bench scenes (bench/scenes_bench.cpp): the scene files it runs.
#pragma once

#include <filesystem>
#include <vector>

#include "bench/bench.h"

namespace omnilux::bench {

// config/scenes/ of the source tree this binary was built from when it is there, else
// the installed scenes (share/omnilux/scenes).
std::filesystem::path default_scenes_dir();

// --scene's file, else every *.toml of --scenes (default_scenes_dir()), sorted. Throws
// omnilux::Error (kNotFound) naming the folder when it holds none.
std::vector<std::filesystem::path> scene_files(const Options& options);

}  // namespace omnilux::bench
