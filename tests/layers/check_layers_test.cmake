# cmake -DSOURCE_DIR=<repository> -DWORK=<scratch folder> -P check_layers_test.cmake
#
# The layer check must fail on a tree with an include that runs up the layers (a core/
# header that includes the CLI, a stage that includes a later one, a peer that includes
# its peer) and pass on one whose includes all run down.
cmake_minimum_required(VERSION 3.25)
set(_check ${SOURCE_DIR}/cmake/check_layers.cmake)

function(make_tree root)
  file(REMOVE_RECURSE ${root})
  file(MAKE_DIRECTORY ${root}/cmake)
  file(COPY ${SOURCE_DIR}/cmake/layers.cmake ${_check} DESTINATION ${root}/cmake)
  file(WRITE ${root}/pipeline/map/stereo.cpp "#include \"pipeline/hdr/hdr_merge.h\"\n#include \"core/result.h\"\n")
  file(WRITE ${root}/cli/main.cpp "#include \"runtime/daemon.h\"\n#include <vector>\n")
endfunction()

make_tree(${WORK}/down)
execute_process(COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${WORK}/down -P ${WORK}/down/cmake/check_layers.cmake
                RESULT_VARIABLE _rc ERROR_VARIABLE _err)
if(NOT _rc EQUAL 0)
  message(FATAL_ERROR "the check refused a tree whose includes run down:\n${_err}")
endif()

make_tree(${WORK}/up)
file(WRITE ${WORK}/up/core/log.h "#include \"cli/cli.h\"\n")
file(WRITE ${WORK}/up/pipeline/hdr/hdr_merge.cpp "#include \"pipeline/map/radiance_map.h\"\n")
file(WRITE ${WORK}/up/drivers/camera.cpp "#include \"pipeline/hdr/hdr_merge.h\"\n")
execute_process(COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${WORK}/up -P ${WORK}/up/cmake/check_layers.cmake
                RESULT_VARIABLE _rc ERROR_VARIABLE _err)
if(_rc EQUAL 0)
  message(FATAL_ERROR "the check passed a tree with includes up the layers")
endif()
foreach(_expected "core/log.h: #include \"cli/cli.h\"" "pipeline/hdr/hdr_merge.cpp: #include \"pipeline/map/radiance_map.h\""
                  "drivers/camera.cpp: #include \"pipeline/hdr/hdr_merge.h\"" "3 includes outside their layers")
  string(FIND "${_err}" "${_expected}" _at)
  if(_at LESS 0)
    message(FATAL_ERROR "the check's report does not name '${_expected}':\n${_err}")
  endif()
endforeach()
