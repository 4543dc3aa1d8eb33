# `make install`: programs into <prefix>/bin (default /usr/local), the configuration into
# /etc/magheadd (kept when it exists), the systemd unit and the udev rule where systemd and udev
# look for local files.
install(FILES ${CMAKE_SOURCE_DIR}/README.md DESTINATION share/doc/magheadd)
install(CODE "
  if(NOT EXISTS \"\$ENV{DESTDIR}/etc/magheadd/magheadd.yaml\")
    file(INSTALL \"${CMAKE_SOURCE_DIR}/config/magheadd.yaml\" DESTINATION \"\$ENV{DESTDIR}/etc/magheadd\")
  else()
    message(STATUS \"Keeping /etc/magheadd/magheadd.yaml\")
  endif()")
install(FILES ${CMAKE_SOURCE_DIR}/config/magheadd.service DESTINATION /etc/systemd/system)
install(FILES ${CMAKE_SOURCE_DIR}/config/99-xsens.rules DESTINATION /etc/udev/rules.d)
