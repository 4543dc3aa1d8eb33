# magheadd, the real-time daemon, is built here once its sources exist (issue: the daemon).
file(GLOB daemon_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(daemon_sources)
  add_executable(magheadd ${daemon_sources})
  target_link_libraries(magheadd PRIVATE maghead_core maghead_lcmtypes spdlog::spdlog yaml-cpp::yaml-cpp
    PkgConfig::SERIALPORT Threads::Threads)
  maghead_set_warnings(magheadd)
  install(TARGETS magheadd RUNTIME DESTINATION bin)
endif()
