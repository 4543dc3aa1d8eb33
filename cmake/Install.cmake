# `make install` and the Debian package (scripts/build-deb) share these rules.
#   programs              <prefix>/bin
#   man pages             <prefix>/share/man (man/CMakeLists.txt, when help2man is there)
#   README, CHANGELOG     <prefix>/share/doc/magheadd
#   configuration         /etc/magheadd/magheadd.yaml (an existing one is kept)
#   systemd unit, udev    prefix /usr (the package): /lib/systemd/system and /lib/udev/rules.d,
#                         where a distribution's packages put them; any other prefix (make install
#                         to /usr/local): /etc/systemd/system and /etc/udev/rules.d, the admin's.
# Components: "magheadd" (everything above, the default) and "python-lcmtypes", the generated
# Python message types, installed only when asked for:
#   cmake --install build --component python-lcmtypes
set(CMAKE_INSTALL_DEFAULT_COMPONENT_NAME magheadd)
set(MAGHEAD_PYTHON_INSTALL_DIR lib/python3/dist-packages CACHE STRING
  "Where the python-lcmtypes component puts the maghead package, relative to the prefix")

install(FILES ${CMAKE_SOURCE_DIR}/README.md ${CMAKE_SOURCE_DIR}/CHANGELOG.md DESTINATION share/doc/magheadd)
install(CODE "
  if(NOT EXISTS \"\$ENV{DESTDIR}/etc/magheadd/magheadd.yaml\")
    file(INSTALL \"${CMAKE_SOURCE_DIR}/config/magheadd.yaml\" DESTINATION /etc/magheadd)
  else()
    message(STATUS \"Keeping /etc/magheadd/magheadd.yaml\")
  endif()")
# file(INSTALL) puts DESTDIR before an absolute DESTINATION itself; the EXISTS test must add it.
# The unit names the installed magheadd, so it is written at install time, when the prefix is
# known (cmake --install --prefix may differ from the configured one).
install(CODE "
  if(CMAKE_INSTALL_PREFIX STREQUAL \"/usr\")
    set(unit_dir /lib/systemd/system)
    set(udev_dir /lib/udev/rules.d)
  else()
    set(unit_dir /etc/systemd/system)
    set(udev_dir /etc/udev/rules.d)
  endif()
  set(MAGHEAD_BINDIR \"\${CMAKE_INSTALL_PREFIX}/bin\")
  set(MAGHEAD_DOCDIR \"\${CMAKE_INSTALL_PREFIX}/share/doc/magheadd\")
  configure_file(\"${CMAKE_SOURCE_DIR}/config/magheadd.service.in\"
                 \"${CMAKE_BINARY_DIR}/install/magheadd.service\" @ONLY)
  file(INSTALL \"${CMAKE_BINARY_DIR}/install/magheadd.service\" DESTINATION \${unit_dir})
  file(INSTALL \"${CMAKE_SOURCE_DIR}/config/99-xsens.rules\" DESTINATION \${udev_dir})")

install(DIRECTORY ${CMAKE_BINARY_DIR}/lcmtypes/python/maghead DESTINATION ${MAGHEAD_PYTHON_INSTALL_DIR}
  COMPONENT python-lcmtypes EXCLUDE_FROM_ALL FILES_MATCHING PATTERN "*.py")
