omnilux_library(render
  SOURCES
    compositor.cpp
    embree_scene.cpp
    environment_map.cpp
    geodesic_dome.cpp
    layers.cpp
    object_mesh.cpp
    object_options.cpp
    render_options.cpp
    response_lut.cpp
    spherical_harmonics.cpp
    torrance_sparrow.cpp
  PUBLIC_LINKS
    omnilux::pipeline nlohmann_json::nlohmann_json
  PRIVATE_LINKS
    embree assimp::assimp)
