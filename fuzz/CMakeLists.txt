# libFuzzer harnesses, one per kind of input the project reads. Each harness source
# defines LLVMFuzzerTestOneInput and nothing else, so that it builds two ways:
#   OMNILUX_FUZZ (the fuzz preset, clang): NAME, a libFuzzer binary (-fsanitize=fuzzer);
#     scripts/fuzz runs them, `cmake --build --preset fuzz --target fuzzers` builds them.
#   BUILD_TESTING (any compiler): NAME_replay, the harness with replay_main.cpp, and the
#     test FuzzCorpusReplay.NAME, which feeds it every file of corpus/NAME and
#     regressions/NAME (the crash reproducers), so that a fixed finding stays fixed.
# A finding not fixed yet waits in open/NAME, replayed by nothing; its fix moves it to
# regressions/NAME.

if(OMNILUX_FUZZ AND NOT TARGET fuzzers)
  add_custom_target(fuzzers)
endif()

# omnilux_add_fuzzer(NAME SOURCE LIBS...)
function(omnilux_add_fuzzer name source)
  set(libs ${ARGN})
  if(OMNILUX_FUZZ)
    add_executable(${name} ${source})
    target_link_libraries(${name} PRIVATE ${libs})
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    omnilux_target_defaults(${name})
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz/bin)
    add_dependencies(fuzzers ${name})
  elseif(BUILD_TESTING)
    add_executable(${name}_replay ${source} ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
    target_link_libraries(${name}_replay PRIVATE ${libs})
    target_include_directories(${name}_replay PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    omnilux_target_defaults(${name}_replay)
    set_target_properties(${name}_replay PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz/bin)
    # A missing folder is an empty one: a harness may have no reproducers yet.
    add_test(NAME FuzzCorpusReplay.${name}
             COMMAND ${name}_replay ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}
                     ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
    set_tests_properties(FuzzCorpusReplay.${name} PROPERTIES TIMEOUT 60 LABELS fuzz)
  endif()
endfunction()

omnilux_add_fuzzer(rig_config_fuzzer rig_config_fuzzer.cpp omnilux::config)
omnilux_add_fuzzer(scene_fuzzer scene_fuzzer.cpp omnilux::sim)
omnilux_add_fuzzer(manifest_fuzzer manifest_fuzzer.cpp omnilux::drivers)
omnilux_add_fuzzer(truth_fuzzer truth_fuzzer.cpp omnilux::runtime)
omnilux_add_fuzzer(willson_points_fuzzer willson_points_fuzzer.cpp omnilux::pipeline)
omnilux_add_fuzzer(willson_camera_fuzzer willson_camera_fuzzer.cpp omnilux::pipeline)
omnilux_add_fuzzer(exposures_fuzzer exposures_fuzzer.cpp omnilux::pipeline)
omnilux_add_fuzzer(response_fuzzer response_fuzzer.cpp omnilux::pipeline)
omnilux_add_fuzzer(state_fuzzer state_fuzzer.cpp omnilux::runtime)
omnilux_add_fuzzer(http_request_fuzzer http_request_fuzzer.cpp omnilux::runtime)
omnilux_add_fuzzer(radiance_map_json_fuzzer radiance_map_json_fuzzer.cpp omnilux::pipeline)
omnilux_add_fuzzer(radiance_map_ply_fuzzer radiance_map_ply_fuzzer.cpp omnilux::pipeline)
omnilux_add_fuzzer(exr_fuzzer exr_fuzzer.cpp omnilux::core)
omnilux_add_fuzzer(object_mesh_fuzzer object_mesh_fuzzer.cpp omnilux::render)
omnilux_add_fuzzer(frame_png_fuzzer frame_png_fuzzer.cpp omnilux::drivers)
