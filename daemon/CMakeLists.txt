omnilux_library(daemon
  SOURCES
    cli.cpp
    commands/bench.cpp
    commands/check_config.cpp
  PUBLIC_LINKS
    omnilux::bench
  PRIVATE_LINKS
    CLI11::CLI11)

add_executable(omnilux main.cpp)
target_link_libraries(omnilux PRIVATE omnilux::daemon)
omnilux_target_defaults(omnilux)
install(TARGETS omnilux RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
