# maghead-replay: a recorded session through the daemon's own estimator, compared with its headings.
add_executable(maghead-replay main.cpp)
target_link_libraries(maghead-replay PRIVATE magheadd_lib maghead_revision maghead_tools_common yaml-cpp::yaml-cpp)
maghead_set_warnings(maghead-replay)
install(TARGETS maghead-replay RUNTIME DESTINATION bin)
