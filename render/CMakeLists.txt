omnilux_library(render
  SOURCES
    object_options.cpp
    render_options.cpp
  PUBLIC_LINKS
    omnilux::pipeline)
