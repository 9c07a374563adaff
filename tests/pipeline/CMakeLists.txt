omnilux_test(omnilux_pipeline_tests
  SOURCES
    fisheye_camera_test.cpp
    lens_falloff_test.cpp
    radiance_map_test.cpp
    tsai_camera_test.cpp
  LINKS omnilux::pipeline)
