omnilux_test(omnilux_pipeline_tests
  SOURCES
    delaunay_test.cpp
    fisheye_camera_test.cpp
    hdr_bracket_planner_test.cpp
    hdr_bracket_test.cpp
    hdr_memorial_test.cpp
    hdr_merge_test.cpp
    lens_falloff_test.cpp
    map_builder_test.cpp
    radiance_map_io_test.cpp
    radiance_map_test.cpp
    response_curve_test.cpp
    response_recovery_test.cpp
    stereo_test.cpp
    tsai_calibration_test.cpp
    tsai_camera_test.cpp
  LINKS omnilux::pipeline Ceres::ceres)
