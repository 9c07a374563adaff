include(GoogleTest)

# omnilux_test(NAME SOURCES ... LINKS ... [TIMEOUT s] [LABELS ...]): one GoogleTest
# executable, its tests registered with ctest one by one. Tests find the source tree
# through OMNILUX_SOURCE_DIR and external data through $OMNILUX_TEST_DATA. The label
# "end-to-end" marks suites that render whole scenes: the sanitizer runs leave them out.
function(omnilux_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LINKS;LABELS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LINKS} GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE OMNILUX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  omnilux_target_defaults(${name})
  if(ARG_LABELS)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}")
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${ARG_TIMEOUT})
  endif()
endfunction()

add_subdirectory(core)
add_subdirectory(drivers)
add_subdirectory(config)
add_subdirectory(bad_input)
add_subdirectory(bench)
add_subdirectory(daemon)
add_subdirectory(pipeline)
add_subdirectory(render)
add_subdirectory(sim)

# The layers: no library includes a folder above it (cmake/layers.cmake), and the check
# that says so fails where one does.
add_test(NAME Layers.NoIncludeRunsUpTheLayers
         COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/cmake/check_layers.cmake)
add_test(NAME Layers.TheCheckNamesEveryIncludeUpTheLayers
         COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/layers-test
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers_test.cmake)

# The installed layout of the service (the package's and a local install's).
add_test(NAME Install.TheServiceFilesLandWhereTheUnitLooks
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/install-test
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/install/install_test.cmake)
