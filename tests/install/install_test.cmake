# `cmake --install` of the build, as the package does it (prefix /usr into a staging
# DESTDIR) and as a local install does (its own prefix): the binary, the unit starting
# that binary, the sysusers/tmpfiles snippets and the config land where the service
# expects them (/etc/omnilux under /usr, PREFIX/etc/omnilux otherwise).
#   cmake -DBUILD_DIR=... -DWORK=... -P install_test.cmake
foreach(kind package local)
  set(stage "${WORK}/${kind}")
  file(REMOVE_RECURSE "${stage}")
  if(kind STREQUAL package)
    set(prefix /usr)
    set(root "${stage}")
    set(etc "${stage}/etc")
  else()
    set(prefix "${stage}/prefix")
    set(root "")
    set(etc "${prefix}/etc")
  endif()
  execute_process(COMMAND ${CMAKE_COMMAND} -E env "DESTDIR=${root}" ${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}"
                  RESULT_VARIABLE status OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT status EQUAL 0)
    message(FATAL_ERROR "cmake --install --prefix ${prefix} (DESTDIR '${root}') failed (${status}): ${err}")
  endif()
  foreach(file "${root}${prefix}/bin/omnilux" "${root}${prefix}/lib/systemd/system/omnilux.service"
               "${root}${prefix}/lib/sysusers.d/omnilux.conf" "${root}${prefix}/lib/tmpfiles.d/omnilux.conf"
               "${etc}/omnilux/omnilux.toml" "${root}${prefix}/share/omnilux/examples/lab-replay.toml")
    if(NOT EXISTS "${file}")
      message(FATAL_ERROR "${kind} install: ${file} is missing")
    endif()
  endforeach()
  file(READ "${root}${prefix}/lib/systemd/system/omnilux.service" unit)
  string(FIND "${unit}" "ExecStart=${prefix}/bin/omnilux " at)
  if(at LESS 0)
    message(FATAL_ERROR "${kind} install: the unit does not start ${prefix}/bin/omnilux:\n${unit}")
  endif()
  # @resources is denied as a group; the builder's setpriority() must be let back in after it.
  string(FIND "${unit}" "~@privileged @resources" denied)
  string(FIND "${unit}" "SystemCallFilter=setpriority" allowed)
  if(denied GREATER_EQUAL 0 AND NOT allowed GREATER denied)
    message(FATAL_ERROR "${kind} install: the unit's system call filter blocks the map builder's setpriority()")
  endif()
endforeach()
file(REMOVE_RECURSE "${WORK}")
