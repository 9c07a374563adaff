# Benchmarks sit above every module they measure and below the CLI.
omnilux_library(bench
  SOURCES
    bench.cpp
    bench_rig.cpp
    bracket_map.cpp
    calib_bench.cpp
    $<$<BOOL:${OMNILUX_HAVE_ARAVIS}>:capture_bench.cpp>
    composite_bench.cpp
    daemon_bench.cpp
    hdr_bench.cpp
    map_accuracy.cpp
    map_bench.cpp
    render_bench.cpp
    scene_goals.cpp
    scenes_bench.cpp
    sim_bench.cpp
    stages.cpp
  PUBLIC_LINKS
    omnilux::runtime omnilux::sim nlohmann_json::nlohmann_json)
target_compile_definitions(omnilux_bench PRIVATE OMNILUX_BENCH_BUILD_TYPE="${CMAKE_BUILD_TYPE}"
  OMNILUX_SOURCE_SCENES_DIR="${PROJECT_SOURCE_DIR}/config/scenes"
  OMNILUX_INSTALLED_SCENES_DIR="${CMAKE_INSTALL_FULL_DATADIR}/omnilux/scenes")
