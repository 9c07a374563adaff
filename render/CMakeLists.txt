omnilux_library(render
  SOURCES
    composite_metrics.cpp
    compositor.cpp
    embree_scene.cpp
    environment_field.cpp
    environment_map.cpp
    geodesic_dome.cpp
    layer_renderer.cpp
    layers.cpp
    light_integrator.cpp
    map_radiance_field.cpp
    method_choice.cpp
    object_mesh.cpp
    object_options.cpp
    object_scene.cpp
    photometric_link.cpp
    probe.cpp
    radiance_field.cpp
    render_options.cpp
    response_lut.cpp
    spherical_harmonics.cpp
    table_patch.cpp
    torrance_sparrow.cpp
  PUBLIC_LINKS
    omnilux::pipeline nlohmann_json::nlohmann_json
  PRIVATE_LINKS
    embree assimp::assimp)
