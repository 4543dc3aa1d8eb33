add_executable(maghead-dump main.cpp json_lines.cpp)
target_link_libraries(maghead-dump PRIVATE maghead_revision maghead_core maghead_tools_common)
maghead_set_warnings(maghead-dump)
install(TARGETS maghead-dump RUNTIME DESTINATION bin)
