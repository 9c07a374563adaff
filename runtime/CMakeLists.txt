# The running appliance: the camera workers, the map builder and the live compositor
# threads, saved state, the outputs, the HTTP control API and systemd.
omnilux_library(runtime
  SOURCES
    bracket_capture.cpp
    camera_worker.cpp
    composite_slot.cpp
    control_server.cpp
    daemon.cpp
    error_log.cpp
    files_output.cpp
    latency_stats.cpp
    light_meter.cpp
    live_compositor.cpp
    map_builder.cpp
    map_slot.cpp
    metrics_history.cpp
    prometheus.cpp
    service.cpp
    service_notifier.cpp
    state_store.cpp
    status.cpp
    window_output.cpp
  PUBLIC_LINKS
    omnilux::app nlohmann_json::nlohmann_json
  PRIVATE_LINKS
    Boost::headers PkgConfig::SYSTEMD)
if(OMNILUX_HAVE_GLFW)
  target_link_libraries(omnilux_runtime PRIVATE glfw OpenGL::GL)
endif()
