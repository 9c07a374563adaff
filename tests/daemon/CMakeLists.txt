omnilux_test(omnilux_daemon_tests
  SOURCES
    bracket_capture_test.cpp
    calibrate_cli_test.cpp
    cameras_command_test.cpp
    cli_test.cpp
    composite_probe_cli_test.cpp
    console_browser_test.cpp
    control_server_test.cpp
    daemon_test.cpp
    fleet_files_test.cpp
    frame_convert_test.cpp
    hdr_cli_test.cpp
    latency_stats_test.cpp
    light_meter_test.cpp
    live_compositor_test.cpp
    map_builder_test.cpp
    map_cli_test.cpp
    metrics_history_test.cpp
    prometheus_test.cpp
    record_command_test.cpp
    relight_pipeline_test.cpp
    replay_demo_test.cpp
    run_process_test.cpp
    service_notifier_test.cpp
    state_faults_test.cpp
    state_store_test.cpp
  LINKS omnilux::cli PkgConfig::HTTPLIB Boost::headers)
target_include_directories(omnilux_daemon_tests PRIVATE ${PROJECT_SOURCE_DIR})
# The process tests run the binary itself.
add_dependencies(omnilux_daemon_tests omnilux)
target_compile_definitions(omnilux_daemon_tests PRIVATE OMNILUX_BINARY="$<TARGET_FILE:omnilux>"
                                                    OMNILUX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
