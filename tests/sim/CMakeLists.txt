omnilux_test(omnilux_sim_tests
  SOURCES
    calibration_views_test.cpp
    image_renderer_test.cpp
    map_hard_cases_test.cpp
    projection_test.cpp
    scene_files_test.cpp
    sim_camera_test.cpp
    scene_events_test.cpp
    sim_recording_test.cpp
    sim_timeline_test.cpp
    truth_lighting_test.cpp
  LINKS omnilux::sim omnilux::config)
