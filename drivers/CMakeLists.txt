omnilux_library(drivers
  SOURCES
    camera_options.cpp
    pixel_format.cpp
  PUBLIC_LINKS
    omnilux::core)
