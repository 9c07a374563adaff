# Helpers shared by every omnilux target: warnings, sanitizers, include layout.

function(omnilux_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(OMNILUX_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      # GCC 12's -Wmaybe-uninitialized misfires on std::optional and Eigen expressions
      # inlined across headers; it stays a warning, every other warning is an error.
      target_compile_options(${target} PRIVATE -Wno-error=maybe-uninitialized)
    endif()
  endif()
  if(OMNILUX_SANITIZE)
    list(JOIN OMNILUX_SANITIZE "," _san)
    target_compile_options(${target} PRIVATE -fsanitize=${_san} -fno-omit-frame-pointer -fno-sanitize-recover=all)
    target_link_options(${target} PUBLIC -fsanitize=${_san})
    if("thread" IN_LIST OMNILUX_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      # GCC warns (-Wtsan) at each std::atomic_thread_fence, which ThreadSanitizer does
      # not model: Asio's handler fences, inlined into every Beast read of the control API.
      target_compile_options(${target} PRIVATE -Wno-tsan)
    endif()
    get_target_property(_type ${target} TYPE)
    if("thread" IN_LIST OMNILUX_SANITIZE AND _type STREQUAL "EXECUTABLE")
      target_sources(${target} PRIVATE ${PROJECT_SOURCE_DIR}/cmake/tsan_serial_opencv.cpp)
      target_link_libraries(${target} PRIVATE opencv_core)
    endif()
  endif()
endfunction()

# omnilux_library(NAME SOURCES ... [PUBLIC_LINKS ...] [PRIVATE_LINKS ...])
# Declares omnilux_NAME with the repository root as its include root, so headers are
# included as "core/result.h".
function(omnilux_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_LINKS;PRIVATE_LINKS" ${ARGN})
  add_library(omnilux_${name} STATIC ${ARG_SOURCES})
  add_library(omnilux::${name} ALIAS omnilux_${name})
  target_include_directories(omnilux_${name} PUBLIC
    ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/generated)
  target_link_libraries(omnilux_${name} PUBLIC ${ARG_PUBLIC_LINKS} PRIVATE ${ARG_PRIVATE_LINKS})
  set_target_properties(omnilux_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  omnilux_target_defaults(omnilux_${name})
  if(OMNILUX_FUZZ)
    # Coverage feedback for libFuzzer; the harnesses link its runtime (fuzz/CMakeLists.txt).
    target_compile_options(omnilux_${name} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
endfunction()
