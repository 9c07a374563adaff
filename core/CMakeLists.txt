omnilux_library(core
  SOURCES
    atomic_file.cpp
    checks.cpp
    error.cpp
    exr_io.cpp
    json_file.cpp
    log.cpp
    problem.cpp
    rotation.cpp
    strings.cpp
  PUBLIC_LINKS
    spdlog::spdlog fmt::fmt Eigen3::Eigen ${OpenCV_LIBS} Threads::Threads nlohmann_json::nlohmann_json
  PRIVATE_LINKS
    PkgConfig::SYSTEMD OpenEXR::OpenEXR)
