# magheadd: the real-time daemon. Everything but main() is in magheadd_lib so the tests link it.
add_library(magheadd_lib STATIC
  byte_source.cpp
  options.cpp
  system.cpp
  daemon.cpp
  lcm_channel_filter.cpp
  device_link.cpp
  usb_latency.cpp
  lcm_codec.cpp
  estimator_pipeline.cpp
  raw_publisher.cpp
  raw_replay.cpp
  stream_sample.cpp)
target_include_directories(magheadd_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(magheadd_lib PUBLIC maghead_core maghead_settings maghead_wire spdlog::spdlog yaml-cpp::yaml-cpp
  PkgConfig::SERIALPORT Threads::Threads)
maghead_set_warnings(magheadd_lib)

add_executable(magheadd main.cpp)
target_link_libraries(magheadd PRIVATE magheadd_lib maghead_revision)
maghead_set_warnings(magheadd)
install(TARGETS magheadd RUNTIME DESTINATION bin)
