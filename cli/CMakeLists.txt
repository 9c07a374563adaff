# The omnilux binary: its subcommands, their options and checks, the progress bar.
omnilux_library(cli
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
target_link_libraries(omnilux PRIVATE omnilux::cli)
omnilux_target_defaults(omnilux)
install(TARGETS omnilux RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
