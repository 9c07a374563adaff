# The rig config: its schema over the modules' Options structs, the reader, the printer
# and the key reference; examples/ (rigs) and scenes/ (sim scenes) are installed with it.
omnilux_library(config
  SOURCES
    loader.cpp
    rig_config.cpp
  PUBLIC_LINKS
    omnilux::drivers omnilux::render omnilux::schema)

install(DIRECTORY examples/ DESTINATION ${CMAKE_INSTALL_DATADIR}/omnilux/examples FILES_MATCHING PATTERN "*.toml")
install(DIRECTORY scenes/ DESTINATION ${CMAKE_INSTALL_DATADIR}/omnilux/scenes FILES_MATCHING PATTERN "*.toml")
