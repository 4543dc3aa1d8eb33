# maghead-monitor: a live table of magheadd's heading and health, optionally against truth.
add_executable(maghead-monitor main.cpp)
target_link_libraries(maghead-monitor PRIVATE maghead_revision maghead_tools_common)
maghead_set_warnings(maghead-monitor)
install(TARGETS maghead-monitor RUNTIME DESTINATION bin)
