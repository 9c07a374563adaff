cmake_minimum_required(VERSION 3.25)
project(omnilux
  VERSION 0.1.0
  DESCRIPTION "Measured-light AR compositing daemon for a mounted capture rig"
  LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

include(GNUInstallDirs)
include(CTest)

option(OMNILUX_WERROR "Treat compiler warnings as errors" OFF)
set(OMNILUX_SANITIZE "" CACHE STRING "Sanitizers: empty, 'address;undefined' or 'thread'")
option(OMNILUX_FUZZ "Build the libFuzzer harnesses of fuzz/ (clang only; the fuzz preset)" OFF)
if(OMNILUX_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "OMNILUX_FUZZ needs clang (libFuzzer): configure with the fuzz preset")
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(OmniluxTargets)
include(OmniluxDependencies)

configure_file(cmake/build_config.h.in ${PROJECT_BINARY_DIR}/generated/omnilux/build_config.h @ONLY)

# One library per folder, in link order (cmake/layers.cmake): each may include only the
# folders before it, which the check_layers target verifies on every build.
include(layers)
foreach(_folder IN LISTS OMNILUX_LIBRARY_FOLDERS)
  add_subdirectory(${_folder})
endforeach()
add_custom_target(check_layers ALL
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/cmake/check_layers.cmake
  COMMENT "Checking that no library includes a folder above it"
  VERBATIM)

if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
# The harnesses: libFuzzer binaries with OMNILUX_FUZZ, their corpus replay tests with
# BUILD_TESTING (any compiler).
if(OMNILUX_FUZZ OR BUILD_TESTING)
  add_subdirectory(fuzz)
endif()

install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
# The web console: installed in share/omnilux/web, and copied to the build tree's
# share/omnilux/web, where a daemon run from build/*/bin finds it the same way.
file(GLOB OMNILUX_WEB_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/web/*)
foreach(_web_file IN LISTS OMNILUX_WEB_FILES)
  get_filename_component(_web_name ${_web_file} NAME)
  configure_file(${_web_file} ${PROJECT_BINARY_DIR}/share/omnilux/web/${_web_name} COPYONLY)
endforeach()
install(FILES ${OMNILUX_WEB_FILES} DESTINATION ${CMAKE_INSTALL_DATADIR}/omnilux/web)
# The README links into docs/; the generated benchmark tables link their plots in docs/bench/.
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/docs FILES_MATCHING PATTERN "*.md" PATTERN "*.png")
# A fleet's Grafana dashboard and Prometheus rules (docs/usage.md, "A fleet of rigs").
install(DIRECTORY deploy/ DESTINATION ${CMAKE_INSTALL_DATADIR}/omnilux/deploy)
include(OmniluxPackaging)

omnilux_print_summary()
