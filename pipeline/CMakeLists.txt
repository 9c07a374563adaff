omnilux_library(pipeline
  SOURCES
    board_options.cpp
    delaunay.cpp
    features.cpp
    fisheye_camera.cpp
    lens_falloff.cpp
    map_builder.cpp
    map_options.cpp
    mesh.cpp
    radiance_map.cpp
    radiance_texture.cpp
    stereo.cpp
    tsai_camera.cpp
  PUBLIC_LINKS
    omnilux::core nlohmann_json::nlohmann_json)
