# The method as the rig runs it: a config's inputs read (cameras' files, recordings), the
# bracket pair merged, calibrated, mapped and rendered into the layers (sato_pipeline),
# used alike by the CLI's commands and by the daemon's map builder.
omnilux_library(app
  SOURCES
    frame_convert.cpp
    recorded_bracket.cpp
    rig_inputs.cpp
    sato_pipeline.cpp
  PUBLIC_LINKS
    omnilux::config nlohmann_json::nlohmann_json)
