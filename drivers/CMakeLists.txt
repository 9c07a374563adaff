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
