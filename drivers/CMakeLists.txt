omnilux_library(drivers
  SOURCES
    builtin_backends.cpp
    camera.cpp
    camera_options.cpp
    camera_registry.cpp
    frame_png.cpp
    frame_queue.cpp
    pixel_format.cpp
    recording.cpp
    recording_writer.cpp
    replay_camera.cpp
    stream_config.cpp
  PUBLIC_LINKS
    omnilux::core nlohmann_json::nlohmann_json)

# Hardware backends, each built when its OMNILUX_WITH_* option is on.
if(OMNILUX_HAVE_V4L2)
  target_sources(omnilux_drivers PRIVATE
    v4l2/device_io.cpp
    v4l2/v4l2_camera.cpp
    v4l2/v4l2_format.cpp)
endif()
if(OMNILUX_HAVE_ARAVIS)
  target_sources(omnilux_drivers PRIVATE
    aravis/aravis_camera.cpp
    aravis/aravis_fake.cpp)
  target_link_libraries(omnilux_drivers PRIVATE PkgConfig::ARAVIS)
endif()
if(OMNILUX_HAVE_LIBCAMERA)
  target_sources(omnilux_drivers PRIVATE libcamera/libcamera_camera.cpp)
  target_link_libraries(omnilux_drivers PRIVATE PkgConfig::LIBCAMERA)
endif()
