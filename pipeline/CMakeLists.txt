omnilux_library(pipeline
  SOURCES
    board_options.cpp
    fisheye_camera.cpp
    lens_falloff.cpp
    map_options.cpp
    radiance_map.cpp
    tsai_camera.cpp
  PUBLIC_LINKS
    omnilux::core nlohmann_json::nlohmann_json)
