# The service's files (`cmake --install`) and the Debian package (CPack):
#   /usr/bin/omnilux, /lib/systemd/system/omnilux.service (under the install prefix),
#   sysusers.d and tmpfiles.d snippets, /etc/omnilux/omnilux.toml (the V4L2 example rig).
# The unit names the binary where this install puts it (/usr/bin in the package,
# /usr/local/bin for a default `cmake --install`): rewritten at install time, because
# CPack installs with its own prefix.
install(CODE "
  file(READ \"${PROJECT_SOURCE_DIR}/systemd/omnilux.service\" unit)
  string(REPLACE \"ExecStart=/usr/bin/omnilux \" \"ExecStart=\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}/omnilux \" unit \"\${unit}\")
  file(WRITE \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/lib/systemd/system/omnilux.service\" \"\${unit}\")
  message(STATUS \"Installing: \$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/lib/systemd/system/omnilux.service\")
")
install(FILES systemd/omnilux.sysusers DESTINATION lib/sysusers.d RENAME omnilux.conf)
install(FILES systemd/omnilux.tmpfiles DESTINATION lib/tmpfiles.d RENAME omnilux.conf)
# The config goes to /etc under the /usr prefix (the package) and to PREFIX/etc under
# any other (GNUInstallDirs' rule), decided at install time for the same reason
# (file(INSTALL) puts DESTDIR in front itself).
install(CODE "
  set(etc \"\${CMAKE_INSTALL_PREFIX}/etc\")
  if(CMAKE_INSTALL_PREFIX STREQUAL \"/usr\")
    set(etc /etc)
  endif()
  file(INSTALL \"${PROJECT_SOURCE_DIR}/config/examples/lab-v4l2.toml\" DESTINATION \"\${etc}/omnilux\"
       RENAME omnilux.toml)
")
install(DIRECTORY config/examples/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples FILES_MATCHING PATTERN "*.toml")

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME omnilux)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_CONTACT "omnilux maintainers <maintainers@omnilux.invalid>")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # omnilux_<version>_amd64.deb
set(CPACK_DEBIAN_PACKAGE_SECTION video)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd")
# The config is the operator's: dpkg keeps local edits on upgrade.
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    "${PROJECT_SOURCE_DIR}/systemd/debian/conffiles;${PROJECT_SOURCE_DIR}/systemd/debian/postinst;${PROJECT_SOURCE_DIR}/systemd/debian/prerm;${PROJECT_SOURCE_DIR}/systemd/debian/postrm")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
