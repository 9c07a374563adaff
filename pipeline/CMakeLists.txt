omnilux_library(pipeline
  SOURCES
    board_options.cpp
    map_options.cpp
  PUBLIC_LINKS
    omnilux::core)
