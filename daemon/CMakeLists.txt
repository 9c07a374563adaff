# Two libraries: the runtime (threads, state, outputs, HTTP, systemd, the map pipeline),
# which the daemon benchmark measures and so sits below bench/, and the CLI above bench/.
omnilux_library(runtime
  SOURCES
    runtime/bracket_capture.cpp
    runtime/camera_worker.cpp
    runtime/composite_slot.cpp
    runtime/control_server.cpp
    runtime/daemon.cpp
    runtime/error_log.cpp
    runtime/files_output.cpp
    runtime/frame_convert.cpp
    runtime/latency_stats.cpp
    runtime/light_meter.cpp
    runtime/live_compositor.cpp
    runtime/map_builder.cpp
    runtime/map_slot.cpp
    runtime/prometheus.cpp
    runtime/recorded_bracket.cpp
    runtime/rig_inputs.cpp
    runtime/sato_pipeline.cpp
    runtime/service.cpp
    runtime/service_notifier.cpp
    runtime/state_store.cpp
    runtime/window_output.cpp
  PUBLIC_LINKS
    omnilux::config nlohmann_json::nlohmann_json
  PRIVATE_LINKS
    Boost::headers PkgConfig::SYSTEMD)
if(OMNILUX_HAVE_GLFW)
  target_link_libraries(omnilux_runtime PRIVATE glfw OpenGL::GL)
endif()

omnilux_library(daemon
  SOURCES
    cli.cpp
    cli_checks.cpp
    commands/bench.cpp
    commands/calibrate.cpp
    commands/cameras.cpp
    commands/check_config.cpp
    commands/composite.cpp
    commands/hdr.cpp
    commands/map.cpp
    commands/probe.cpp
    commands/record.cpp
    commands/run.cpp
    commands/sim.cpp
    progress_bar.cpp
  PUBLIC_LINKS
    omnilux::bench omnilux::runtime
  PRIVATE_LINKS
    CLI11::CLI11)

add_executable(omnilux main.cpp)
target_link_libraries(omnilux PRIVATE omnilux::daemon)
omnilux_target_defaults(omnilux)
install(TARGETS omnilux RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
