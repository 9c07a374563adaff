omnilux_test(omnilux_pipeline_tests
  SOURCES
    tsai_camera_test.cpp
  LINKS omnilux::pipeline)
