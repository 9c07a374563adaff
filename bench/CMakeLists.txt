# Benchmarks sit above every module they measure and below the CLI.
omnilux_library(bench
  SOURCES
    bench.cpp
    bracket_map.cpp
    calib_bench.cpp
    $<$<BOOL:${OMNILUX_HAVE_ARAVIS}>:capture_bench.cpp>
    composite_bench.cpp
    daemon_bench.cpp
    hdr_bench.cpp
    map_bench.cpp
    render_bench.cpp
    sim_bench.cpp
    stages.cpp
  PUBLIC_LINKS
    omnilux::runtime nlohmann_json::nlohmann_json)
target_compile_definitions(omnilux_bench PRIVATE OMNILUX_BENCH_BUILD_TYPE="${CMAKE_BUILD_TYPE}")
