omnilux_test(omnilux_render_tests
  SOURCES
    composite_metrics_test.cpp
    compositor_test.cpp
    embree_scene_test.cpp
    environment_map_test.cpp
    geodesic_dome_test.cpp
    light_integrator_test.cpp
    map_radiance_field_test.cpp
    object_mesh_test.cpp
    reference_irradiance_test.cpp
    relight_test.cpp
    spherical_harmonics_test.cpp
    table_patch_test.cpp
    torrance_sparrow_test.cpp
  LINKS omnilux::sim)
