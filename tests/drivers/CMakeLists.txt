omnilux_test(omnilux_drivers_tests
  SOURCES bracket_faults_test.cpp camera_test.cpp frame_queue_test.cpp recording_test.cpp replay_camera_test.cpp
  LINKS omnilux::drivers)

if(OMNILUX_HAVE_V4L2)
  target_sources(omnilux_drivers_tests PRIVATE
    v4l2_camera_test.cpp
    v4l2_device_test.cpp
    v4l2_emulator.cpp)
endif()

if(OMNILUX_HAVE_ARAVIS)
  target_sources(omnilux_drivers_tests PRIVATE aravis_camera_test.cpp)
  # The simulated rig through the GigE Vision fake: needs the sim and the HDR merge.
  omnilux_test(omnilux_aravis_sim_tests SOURCES aravis_sim_test.cpp LINKS omnilux::sim)
endif()

if(OMNILUX_HAVE_LIBCAMERA)
  target_sources(omnilux_drivers_tests PRIVATE libcamera_device_test.cpp)
endif()
