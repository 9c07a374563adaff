# The simulated lab rig: scenes and their file reader, their light, the rig's cameras and
# sensors, truth, the `sim` camera backend, the Aravis fake cameras fed by a scene, and
# the synthetic inputs with known truth (boards, brackets, maps) of the tests and benches.
# The default lab scene is built into the binary, so `omnilux sim` runs anywhere.
set(_lab_scene ${PROJECT_SOURCE_DIR}/config/scenes/lab.toml)
file(READ ${_lab_scene} OMNILUX_DEFAULT_SCENE_TOML)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_lab_scene})
configure_file(default_scene.h.in ${PROJECT_BINARY_DIR}/generated/omnilux/default_scene.h @ONLY)

omnilux_library(sim
  SOURCES
    board_print.cpp
    calibration_views.cpp
    frame_format.cpp
    image_renderer.cpp
    lighting.cpp
    panel.cpp
    rig_cameras.cpp
    scene_loader.cpp
    scene_options.cpp
    sensor.cpp
    sim_backend.cpp
    sim_bracket.cpp
    sim_camera.cpp
    sim_recording.cpp
    sim_radiance_field.cpp
    sim_rig.cpp
    sim_scene.cpp
    sim_truth.cpp
    textures.cpp
    truth_lighting.cpp
    synthetic/hdr_synthetic.cpp
    synthetic/map_synthetic.cpp
    synthetic/synthetic_board.cpp
  PUBLIC_LINKS
    omnilux::config)
if(OMNILUX_HAVE_ARAVIS)
  target_sources(omnilux_sim PRIVATE sim_aravis.cpp)
endif()
