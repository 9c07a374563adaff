# The default lab scene is built into the binary, so `omnilux sim` runs anywhere.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/scenes/lab.toml OMNILUX_DEFAULT_SCENE_TOML)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS scenes/lab.toml)
configure_file(default_scene.h.in ${PROJECT_BINARY_DIR}/generated/omnilux/default_scene.h @ONLY)

omnilux_library(config
  SOURCES
    loader.cpp
    rig_config.cpp
    scene_loader.cpp
    schema.cpp
    sim_backend.cpp
  PUBLIC_LINKS
    omnilux::drivers omnilux::render omnilux::sim tomlplusplus::tomlplusplus)
if(OMNILUX_HAVE_ARAVIS)
  target_sources(omnilux_config PRIVATE sim_aravis.cpp sim_aravis_merge.cpp)
endif()

install(DIRECTORY examples/ DESTINATION ${CMAKE_INSTALL_DATADIR}/omnilux/examples FILES_MATCHING PATTERN "*.toml")
install(DIRECTORY scenes/ DESTINATION ${CMAKE_INSTALL_DATADIR}/omnilux/scenes FILES_MATCHING PATTERN "*.toml")
