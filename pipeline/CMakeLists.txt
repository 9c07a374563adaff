# The method's three stages, one folder each: calibration/ (the board, Tsai's camera and
# its calibration), hdr/ (brackets, the response curve, the merge) and map/ (the fisheye
# model, features, stereo, the mesh and the radiance map, which reads the merged brackets).
omnilux_library(pipeline
  SOURCES
    calibration/board_calibration.cpp
    calibration/board_detection.cpp
    calibration/board_layout.cpp
    calibration/board_options.cpp
    calibration/calibration_report.cpp
    calibration/multiview_calibration.cpp
    calibration/tsai_calibration.cpp
    calibration/tsai_camera.cpp
    calibration/willson_files.cpp
    hdr/auto_exposure.cpp
    hdr/bracket_planner.cpp
    hdr/hdr_bracket.cpp
    hdr/hdr_cfa.cpp
    hdr/hdr_merge.cpp
    hdr/hdr_options.cpp
    hdr/hdr_preview.cpp
    hdr/response_curve.cpp
    hdr/response_recovery.cpp
    map/delaunay.cpp
    map/features.cpp
    map/fisheye_camera.cpp
    map/lens_falloff.cpp
    map/map_builder.cpp
    map/map_debug.cpp
    map/map_lamps.cpp
    map/map_options.cpp
    map/mesh.cpp
    map/radiance_map.cpp
    map/radiance_map_io.cpp
    map/radiance_texture.cpp
    map/stereo.cpp
    map/strip_lamp.cpp
  PUBLIC_LINKS
    omnilux::core nlohmann_json::nlohmann_json
  PRIVATE_LINKS
    Ceres::ceres)
