omnilux_library(core
  SOURCES
    atomic_file.cpp
    error.cpp
    exr_io.cpp
    log.cpp
    problem.cpp
    rotation.cpp
    strings.cpp
  PUBLIC_LINKS
    spdlog::spdlog fmt::fmt Eigen3::Eigen ${OpenCV_LIBS} Threads::Threads
  PRIVATE_LINKS
    PkgConfig::SYSTEMD OpenEXR::OpenEXR)
