omnilux_test(omnilux_drivers_tests
  SOURCES camera_test.cpp frame_queue_test.cpp recording_test.cpp replay_camera_test.cpp
  LINKS omnilux::drivers)
