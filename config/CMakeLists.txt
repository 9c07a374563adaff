omnilux_library(config
  SOURCES
    loader.cpp
    rig_config.cpp
    schema.cpp
  PUBLIC_LINKS
    omnilux::drivers omnilux::render tomlplusplus::tomlplusplus)

install(DIRECTORY examples/ DESTINATION ${CMAKE_INSTALL_DATADIR}/omnilux/examples FILES_MATCHING PATTERN "*.toml")
install(DIRECTORY scenes/ DESTINATION ${CMAKE_INSTALL_DATADIR}/omnilux/scenes FILES_MATCHING PATTERN "*.toml")
