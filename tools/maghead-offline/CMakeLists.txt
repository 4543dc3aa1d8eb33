add_executable(maghead-offline main.cpp tool_options.cpp input.cpp)
target_link_libraries(maghead-offline PRIVATE maghead_revision maghead_core maghead_settings maghead_tools_common)
maghead_set_warnings(maghead-offline)
install(TARGETS maghead-offline RUNTIME DESTINATION bin)
