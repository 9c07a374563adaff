omnilux_test(omnilux_bad_input_tests
  SOURCES
    bad_input_test.cpp
  LINKS omnilux::cli)
target_include_directories(omnilux_bad_input_tests PRIVATE ${PROJECT_SOURCE_DIR})
# Every case runs the binary itself.
add_dependencies(omnilux_bad_input_tests omnilux)
target_compile_definitions(omnilux_bad_input_tests PRIVATE OMNILUX_BINARY="$<TARGET_FILE:omnilux>")
