# The simulated lab rig: scenes, their light, the rig's cameras and sensors, truth, and
# the `sim` camera backend.
omnilux_library(sim
  SOURCES
    board_print.cpp
    calibration_views.cpp
    frame_format.cpp
    image_renderer.cpp
    lighting.cpp
    panel.cpp
    rig_cameras.cpp
    scene_options.cpp
    sensor.cpp
    sim_bracket.cpp
    sim_camera.cpp
    sim_recording.cpp
    sim_radiance_field.cpp
    sim_rig.cpp
    sim_scene.cpp
    sim_truth.cpp
    textures.cpp
    truth_lighting.cpp
  PUBLIC_LINKS
    omnilux::drivers omnilux::render)
